-- grainsweep job store, version 7: each stored result carries the SHA-256 of its own text, so
-- that a changed digit anywhere in it (not only in the indexed moduli) is an integrity error
-- when it is served, exported or fitted, not a number. NULL for results stored before version
-- 7: those are checked by their indexed moduli only, as before.
ALTER TABLE results ADD COLUMN result_sha256 TEXT CHECK (result_sha256 IS NULL OR length(result_sha256) = 64);
