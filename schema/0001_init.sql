-- grainsweep job store, version 1.
-- Forward-only: a released migration is never edited; a change is a new numbered file.
-- Times are Unix seconds (REAL). JSON columns hold UTF-8 JSON text.

-- A campaign is one submitted sweep spec. The same name and spec submitted again is the same
-- campaign (UNIQUE(name, spec_canonical)).
CREATE TABLE campaigns (
  id             INTEGER PRIMARY KEY,
  name           TEXT    NOT NULL,
  spec_canonical TEXT    NOT NULL,               -- the spec, keys sorted, as identity
  spec_json      TEXT    NOT NULL,               -- the spec as submitted
  cancelled      INTEGER NOT NULL DEFAULT 0 CHECK (cancelled IN (0, 1)),
  created_at     REAL    NOT NULL,
  updated_at     REAL    NOT NULL,
  UNIQUE (name, spec_canonical)
);

-- A job is a preparation (one prepared packing) or a shear run. Identified by its content key:
-- a job shared by two campaigns is one row linked twice in campaign_jobs.
CREATE TABLE jobs (
  id                 INTEGER PRIMARY KEY,
  kind               TEXT    NOT NULL CHECK (kind IN ('prep', 'shear')),
  key                TEXT    NOT NULL UNIQUE,
  params_json        TEXT    NOT NULL,           -- the flat job spec (a representative for prep)
  prep_job_id        INTEGER REFERENCES jobs (id),
  n                  INTEGER NOT NULL,
  seed               INTEGER NOT NULL,
  mu                 REAL    NOT NULL,
  pressure_hat       REAL    NOT NULL,
  gamma0_eff         REAL    NOT NULL,
  omega_hat_over_2pi REAL    NOT NULL,
  state              TEXT    NOT NULL DEFAULT 'pending'
                     CHECK (state IN ('pending', 'running', 'done', 'failed', 'cancelled')),
  attempts           INTEGER NOT NULL DEFAULT 0, -- attempts started (an interrupted one is refunded)
  max_attempts       INTEGER NOT NULL DEFAULT 3 CHECK (max_attempts >= 1),
  interruptions      INTEGER NOT NULL DEFAULT 0, -- leases lost to a dead or stopped owner
  lease_owner        TEXT,                       -- hostname:pid:start-time while running
  lease_expires_at   REAL,
  cancel_requested   INTEGER NOT NULL DEFAULT 0 CHECK (cancel_requested IN (0, 1)),
  progress           REAL    NOT NULL DEFAULT 0, -- 0..1 of the whole job
  stage              TEXT    NOT NULL DEFAULT '',
  steps_per_s        REAL    NOT NULL DEFAULT 0,
  eta_s              REAL,
  checkpoint         TEXT,                       -- path of the latest checkpoint, once there is one
  error              TEXT,                       -- reason of the last failed attempt
  created_at         REAL    NOT NULL,
  started_at         REAL,                       -- first start
  attempt_started_at REAL,                       -- start of the current attempt
  finished_at        REAL,
  run_seconds        REAL    NOT NULL DEFAULT 0, -- wall time over all attempts
  CHECK (kind = 'shear' OR prep_job_id IS NULL),
  CHECK (state <> 'running' OR lease_owner IS NOT NULL)
);
CREATE INDEX jobs_by_state ON jobs (state, kind, id);
CREATE INDEX jobs_by_prep ON jobs (prep_job_id);
CREATE INDEX jobs_by_owner ON jobs (lease_owner) WHERE state = 'running';

CREATE TABLE campaign_jobs (
  campaign_id INTEGER NOT NULL REFERENCES campaigns (id) ON DELETE CASCADE,
  job_id      INTEGER NOT NULL REFERENCES jobs (id) ON DELETE CASCADE,
  PRIMARY KEY (campaign_id, job_id)
) WITHOUT ROWID;
CREATE INDEX campaign_jobs_by_job ON campaign_jobs (job_id, campaign_id);

-- One row per done shear job: result.json as stored plus indexed copies of the moduli.
CREATE TABLE results (
  job_id                   INTEGER PRIMARY KEY REFERENCES jobs (id) ON DELETE CASCADE,
  result_json              TEXT NOT NULL,
  storage_modulus          REAL,
  loss_modulus             REAL,
  storage_modulus_err      REAL,
  loss_modulus_err         REAL,
  storage_modulus_h1       REAL,
  loss_modulus_h1          REAL,
  phi_mean                 REAL,
  z_mean                   REAL,
  mu_macro                 REAL,
  coupled_stress_ratio_max REAL,
  created_at               REAL NOT NULL
);

-- Collapse fits per (campaign, (mu, omega, N) group), computed when a group's jobs finish.
CREATE TABLE fits (
  id                 INTEGER PRIMARY KEY,
  campaign_id        INTEGER NOT NULL REFERENCES campaigns (id) ON DELETE CASCADE,
  group_key          TEXT    NOT NULL,
  mu                 REAL    NOT NULL,
  omega_hat_over_2pi REAL    NOT NULL,
  n                  INTEGER NOT NULL,
  status             TEXT    NOT NULL CHECK (status IN ('final', 'provisional', 'cannot_fit')),
  fit_json           TEXT    NOT NULL,
  job_ids_json       TEXT    NOT NULL,           -- the done jobs the fit used, ascending
  created_at         REAL    NOT NULL,
  UNIQUE (campaign_id, group_key)
);

-- Every state change, with its reason.
CREATE TABLE events (
  id          INTEGER PRIMARY KEY,
  at          REAL    NOT NULL,
  job_id      INTEGER REFERENCES jobs (id) ON DELETE CASCADE,
  campaign_id INTEGER REFERENCES campaigns (id) ON DELETE CASCADE,
  from_state  TEXT,
  to_state    TEXT    NOT NULL,
  reason      TEXT    NOT NULL,
  owner       TEXT
);
CREATE INDEX events_by_job ON events (job_id, id);
CREATE INDEX events_by_campaign ON events (campaign_id, id);
