-- grainsweep job store, version 3: the protocol part of a job spec (everything but the
-- physical point) is stored once in `protocols` and shared by the jobs that use it; a job's
-- flat spec is its point columns plus its protocol. Rows written before keep params_json.
CREATE TABLE protocols (
  id   INTEGER PRIMARY KEY,
  json TEXT NOT NULL UNIQUE   -- the job spec without N, seed, mu, pressure_hat, gamma0_eff,
                              -- omega_hat_over_2pi
);

ALTER TABLE jobs ADD COLUMN protocol_id INTEGER REFERENCES protocols (id);

-- Pending preparations, found first by the claim without walking pending shear jobs.
CREATE INDEX jobs_pending_preps ON jobs (id) WHERE state = 'pending' AND kind = 'prep';
DROP INDEX jobs_by_state;     -- jobs_by_state_id (state, id) serves every state lookup
