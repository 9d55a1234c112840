-- grainsweep job store, version 6: adaptive amplitudes (the sweep spec's "refine"). A round is
-- what one fit of a complete group decided: the jobs it added, or why refinement ended. It is
-- written in the transaction that stores that fit, numbered per group, so that a crash neither
-- loses nor repeats one. A job a round added says why in its link to the campaign.
CREATE TABLE refine_rounds (
  campaign_id INTEGER NOT NULL REFERENCES campaigns (id) ON DELETE CASCADE,
  group_key   TEXT    NOT NULL,
  round       INTEGER NOT NULL CHECK (round >= 1),
  fit_jobs    INTEGER NOT NULL,  -- shear jobs of the fit the round read
  jobs_added  INTEGER NOT NULL,  -- shear jobs it linked to the campaign
  why_done    TEXT,              -- NULL while refining; "target reached", "budget spent", ...
  created_at  REAL    NOT NULL,
  PRIMARY KEY (campaign_id, group_key, round)
) WITHOUT ROWID;
ALTER TABLE campaign_jobs ADD COLUMN refine_round INTEGER;  -- NULL: a job of the spec's grid
ALTER TABLE campaign_jobs ADD COLUMN reason TEXT;
