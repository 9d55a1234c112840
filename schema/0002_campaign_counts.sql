-- grainsweep job store, version 2: job counts per campaign kept by triggers, so that a
-- campaign's status costs a few rows however many jobs it has; indexes for state-filtered pages
-- and the queue depth.

CREATE TABLE campaign_job_counts (
  campaign_id INTEGER NOT NULL REFERENCES campaigns (id) ON DELETE CASCADE,
  kind        TEXT    NOT NULL CHECK (kind IN ('prep', 'shear')),
  state       TEXT    NOT NULL,
  n           INTEGER NOT NULL CHECK (n >= 0),
  PRIMARY KEY (campaign_id, kind, state)
) WITHOUT ROWID;

ALTER TABLE campaigns ADD COLUMN first_started_at REAL;  -- first start of any of its jobs

INSERT INTO campaign_job_counts (campaign_id, kind, state, n)
  SELECT cj.campaign_id, j.kind, j.state, COUNT(*)
  FROM campaign_jobs cj JOIN jobs j ON j.id = cj.job_id
  GROUP BY cj.campaign_id, j.kind, j.state;

UPDATE campaigns SET first_started_at = (
  SELECT MIN(j.started_at) FROM campaign_jobs cj JOIN jobs j ON j.id = cj.job_id
  WHERE cj.campaign_id = campaigns.id);

CREATE TRIGGER campaign_jobs_counted AFTER INSERT ON campaign_jobs
BEGIN
  INSERT INTO campaign_job_counts (campaign_id, kind, state, n)
    SELECT NEW.campaign_id, kind, state, 1 FROM jobs WHERE id = NEW.job_id
    ON CONFLICT (campaign_id, kind, state) DO UPDATE SET n = n + 1;
END;

-- A job that had started already (shared with an older campaign) starts the new one's clock.
CREATE TRIGGER campaign_jobs_started AFTER INSERT ON campaign_jobs
  WHEN (SELECT started_at FROM jobs WHERE id = NEW.job_id) IS NOT NULL
BEGIN
  UPDATE campaigns SET first_started_at = (SELECT started_at FROM jobs WHERE id = NEW.job_id)
    WHERE id = NEW.campaign_id AND first_started_at IS NULL;
END;

CREATE TRIGGER campaign_jobs_uncounted AFTER DELETE ON campaign_jobs
BEGIN
  UPDATE campaign_job_counts SET n = n - 1
    WHERE campaign_id = OLD.campaign_id AND state = (SELECT state FROM jobs WHERE id = OLD.job_id)
      AND kind = (SELECT kind FROM jobs WHERE id = OLD.job_id);
END;

CREATE TRIGGER jobs_state_counted AFTER UPDATE OF state ON jobs WHEN OLD.state <> NEW.state
BEGIN
  UPDATE campaign_job_counts SET n = n - 1
    WHERE kind = OLD.kind AND state = OLD.state
      AND campaign_id IN (SELECT campaign_id FROM campaign_jobs WHERE job_id = OLD.id);
  INSERT INTO campaign_job_counts (campaign_id, kind, state, n)
    SELECT campaign_id, NEW.kind, NEW.state, 1 FROM campaign_jobs WHERE job_id = NEW.id
    ON CONFLICT (campaign_id, kind, state) DO UPDATE SET n = n + 1;
END;

CREATE TRIGGER jobs_first_start AFTER UPDATE OF started_at ON jobs
  WHEN OLD.started_at IS NULL AND NEW.started_at IS NOT NULL
BEGIN
  UPDATE campaigns SET first_started_at = NEW.started_at
    WHERE first_started_at IS NULL
      AND id IN (SELECT campaign_id FROM campaign_jobs WHERE job_id = NEW.id);
END;

-- Pages of one state in id order, and the runnable shear jobs of done preparations.
CREATE INDEX jobs_by_state_id ON jobs (state, id);
DROP INDEX jobs_by_prep;
DROP INDEX jobs_by_owner;  -- running jobs are found through jobs_by_state
CREATE INDEX jobs_by_prep_state ON jobs (prep_job_id, state);
-- The jobs of one fit group (mu, Omega, N).
CREATE INDEX jobs_by_group ON jobs (mu, omega_hat_over_2pi, n, kind, state);
