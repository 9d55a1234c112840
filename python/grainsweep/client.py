"""Client: grainsweep's campaigns, results and fits as pandas objects.

    Client("http://127.0.0.1:8321", token=None)   # a grainsweep serve, over HTTP
    Client("runs/grainsweep.db", binary=None)      # a database file, through the grainsweep binary

Both read the same documents (the server's routes are the command line's --json views), so
they give equal frames for the same campaign. Every failure is a GrainsweepError.
"""

import os

from . import files, tables
from .database import Database
from .server import Server


class Client:
    """Reads one grainsweep database, directly or through its server.

    url_or_db_path: "http://..." or "https://..." for a `grainsweep serve`; anything else is
        the path of a database file.
    token: the server's bearer token (only for a URL; reads need none on loopback).
    binary: the grainsweep executable for a database file; default $GRAINSWEEP_BIN, else
        grainsweep on $PATH.
    data_dir: where the jobs' files are, as this machine sees them (job_h5). For a database
        file the default is grainsweep-data beside it (the command line's --data default,
        grainsweep-data in the directory it ran in, when that was the database's); a server's
        recorded paths are relative to its --data, which its API does not say, so job_h5 of a
        URL needs data_dir.
    timeout: seconds for one HTTP request or one command.
    """

    def __init__(self, url_or_db_path, token=None, binary=None, data_dir=None, timeout=None):
        target = os.fspath(url_or_db_path)
        if target.startswith(("http://", "https://")):
            if binary is not None:
                raise ValueError("binary= is for a database file, not a server URL")
            self._source = Server(target, token=token, timeout=timeout or 60.0,
                                  data_dir=data_dir)
        else:
            if token is not None:
                raise ValueError("token= is for a server URL, not a database file")
            self._source = Database(target, binary=binary, data_dir=data_dir,
                                    timeout=timeout or 600.0)
        self.target = target

    def __repr__(self):
        return f"Client({self.target!r})"

    def campaigns(self):
        """A DataFrame, a row per campaign: id, name, state, cancelled, progress, eta_s, the job
        counts jobs_{total,pending,running,done,failed,cancelled} and shear_jobs_...,
        running_unheld (from a database file only), created_at, updated_at (UTC)."""
        return tables.campaigns_frame(self._source.campaigns())

    def results(self, campaign_id):
        """The campaign's export table (scheduler/service/export.h): a row per shear job, done
        or not, in job-id order; job_id is a column. Integers Int64, text string, reals
        float64 with NaN where there is no value (a job not done, a quantity not measured, a
        result that failed its integrity check). attrs: campaign_id, name."""
        return tables.results_frame(self._source.export(campaign_id))

    def find(self, campaign_id, **where):
        """The rows of results(campaign_id) whose columns equal the given values, e.g.
        find(1, pressure_hat=1e-3, state="done"): floats within a relative 1e-12, None for a
        missing value, a list for any of its values. UnknownColumn for a column the table does
        not have (the message lists those it has)."""
        return tables.select(self.results(campaign_id), where)

    def fits(self, campaign_id):
        """The campaign's fits, as `grainsweep fits ID --json` and GET /api/campaigns/ID/fits
        give them: a list of dicts, one per fit group (mu, omega_hat_over_2pi, N), each with
        status, beta_prime and beta_double_prime ({"value", "error", "status", ...}), g_res,
        bending_point, loss_peak, ... pandas.json_normalize(fits) makes it a flat table."""
        return self._source.fits(campaign_id)

    def job_h5(self, job_id, campaign_id=None):
        """h5py.File, read-only, of done shear job `job_id`'s job.h5, once its bytes match the
        SHA-256 and size recorded with its result. A GrainsweepError when the job is not done,
        not a shear job, or its file is missing or damaged. For a database file the job is
        looked for in campaign_id's export (default: every campaign's, until found)."""
        job_id = int(job_id)
        if isinstance(self._source, Server):
            path = self._source.job_h5_path(job_id)
        else:
            path = self._source.job_h5_path(job_id, self._campaign_ids(campaign_id))
        return files.open_h5(job_id, path)

    # A generator: a job_h5 of a file verified already lists no campaign.
    def _campaign_ids(self, campaign_id):
        if campaign_id is not None:
            yield int(campaign_id)
            return
        for c in self._source.campaigns().get("campaigns", []):
            yield c["id"]
