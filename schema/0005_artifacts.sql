-- grainsweep job store, version 5: the files a finished job left, with their SHA-256 and size,
-- so that a damaged, missing or substituted file is noticed (grainsweep verify) and never
-- trusted. Paths are relative to the data directory, so that the directory may move. Runner
-- notices (a checkpoint fallback, files set aside) are events with to_state 'notice'.
CREATE TABLE artifacts (
  job_id     INTEGER NOT NULL REFERENCES jobs (id) ON DELETE CASCADE,
  name       TEXT    NOT NULL,   -- result.json, job.h5, manifest, prepared.state, prepared.h5
  path       TEXT    NOT NULL,
  sha256     TEXT    NOT NULL CHECK (length(sha256) = 64),
  bytes      INTEGER NOT NULL CHECK (bytes >= 0),
  created_at REAL    NOT NULL,
  PRIMARY KEY (job_id, name)
) WITHOUT ROWID;
-- Notices are few among the events: found newest first without walking the others.
CREATE INDEX events_notices ON events (id) WHERE to_state = 'notice';
