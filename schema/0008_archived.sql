-- grainsweep job store, version 8: a campaign can be archived, hidden from the listings (the
-- CLI's status, GET /api/campaigns and so the status page) with every job and result kept:
-- jobs are shared between campaigns, so none is deleted with a campaign.
ALTER TABLE campaigns ADD COLUMN archived INTEGER NOT NULL DEFAULT 0 CHECK (archived IN (0, 1));
