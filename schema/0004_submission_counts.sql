-- grainsweep job store, version 4: a submission counts its campaign's jobs once, in the same
-- transaction, instead of per linked row. Rows enter campaign_jobs only through a submission;
-- the per-row triggers made a 100 000-job submission 25% slower. Deletion and state changes keep
-- their triggers.
DROP TRIGGER campaign_jobs_counted;
DROP TRIGGER campaign_jobs_started;
