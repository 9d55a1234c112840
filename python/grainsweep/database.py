"""A database file, read through the grainsweep command line: `status --db F --json`,
`export ID --db F --format json`, `fits ID --db F --json` and `verify ID --db F --data D --json`.

The binary does every read, so the C++ side's integrity checks apply (a result whose digest
does not match is served by no view) and no SQL lives in Python. A failed command is raised as
a GrainsweepError with its message and exit status.

job.h5: the job's row of its campaign's export gives its state and key, hence its file
(DATA/jobs/<key>/job.h5); `verify` of that campaign checks the file against the digest
recorded in the database before it is opened. One verify covers every done job of the
campaign: a later job_h5 of any of them trusts, without a command, a file whose size,
modification time and inode are still those seen when it was verified (a job whose result is
withdrawn has its files set aside, so that its file is not that one), and looks again otherwise.
"""

import json
import os
import re
import shutil
import subprocess

from . import files
from .errors import GrainsweepError


def find_binary(binary=None):
    """binary=, else $GRAINSWEEP_BIN, else grainsweep on $PATH."""
    for named, source in ((binary, "binary="), (os.environ.get("GRAINSWEEP_BIN"),
                                                 "$GRAINSWEEP_BIN")):
        if named:
            found = shutil.which(os.fspath(named))
            if found is None:
                raise GrainsweepError(f"{source} names {named}, which is not an executable file")
            return found
    found = shutil.which("grainsweep")
    if found is None:
        raise GrainsweepError(
            "no grainsweep binary to read the database with: pass Client(db, binary=PATH), set "
            "$GRAINSWEEP_BIN, or put grainsweep on $PATH (e.g. build/release/grainsweep)")
    return found


_PREFIX = re.compile(r"^grainsweep[\w-]* [\w-]+: ")


class Database:
    def __init__(self, db, binary=None, data_dir=None, timeout=600.0):
        self.db = os.fspath(db)
        self.binary = find_binary(binary)
        self.timeout = timeout
        # The CLI's --data defaults to grainsweep-data in the directory it ran in; a database is
        # most often made there, so beside the database is where its data directory is looked for.
        self.data_dir = (os.path.join(os.path.dirname(os.path.abspath(self.db)), "grainsweep-data")
                         if data_dir is None else os.fspath(data_dir))
        self._verified = {}  # job_id -> (its job.h5, the file's identity when verify passed it)

    def run(self, *args, ok=(0,)):
        command = [self.binary, *args]
        try:
            done = subprocess.run(command, capture_output=True, timeout=self.timeout)
        except subprocess.TimeoutExpired:
            raise GrainsweepError(f"{' '.join(command)}: no end within {self.timeout} s") from None
        except OSError as e:
            raise GrainsweepError(f"cannot run {self.binary}: {e}") from None
        if done.returncode not in ok:
            text = done.stderr.decode("utf-8", "replace").strip()
            raise GrainsweepError(_PREFIX.sub("", text) or f"{' '.join(command)} exited "
                                  f"{done.returncode}", exit_code=done.returncode)
        try:
            return json.loads(done.stdout)
        except ValueError:
            raise GrainsweepError(f"{' '.join(command)} printed no JSON: "
                                  f"{done.stdout[:200]!r}") from None

    def campaigns(self):
        return self.run("status", "--db", self.db, "--json")

    def export(self, campaign_id):
        return self.run("export", str(int(campaign_id)), "--db", self.db, "--format", "json")

    def fits(self, campaign_id):
        return self.run("fits", str(int(campaign_id)), "--db", self.db, "--json")

    def job_h5_path(self, job_id, campaign_ids):
        """The verified path of done shear job `job_id`'s job.h5, the job looked for in the
        exports of `campaign_ids` (an iterable of ids, in order)."""
        seen = self._verified.get(job_id)
        if seen is not None and _identity(seen[0]) == seen[1]:
            return seen[0]
        campaign_id, row, rows = self._find_row(job_id, campaign_ids)
        files.require_done_shear(job_id, "shear", row.get("state"))
        if not os.path.isdir(self.data_dir):
            raise GrainsweepError(
                f"no data directory at {self.data_dir} (the --data of the run or serve that "
                "made the jobs; the command line's default is grainsweep-data in the directory "
                "it ran in): pass Client(db, data_dir=...)")
        self._verify(campaign_id, job_id, rows)
        return files.job_h5_of_key(self.data_dir, row.get("key"))

    def _find_row(self, job_id, campaign_ids):
        for campaign_id in campaign_ids:
            rows = self.export(campaign_id)["rows"]
            for row in rows:
                if row.get("job_id") == job_id:
                    return campaign_id, row, rows
        raise GrainsweepError(f"job {job_id} is no shear job of a campaign in {self.db} "
                              "(only shear jobs have a job.h5)")

    # `rows`, the campaign's export read before verify ran: every job done in it was checked.
    def _verify(self, campaign_id, job_id, rows):
        report = self.run("verify", str(int(campaign_id)), "--db", self.db, "--data",
                          self.data_dir, "--json", ok=(0, 1))
        if report.get("database") != "ok":
            raise GrainsweepError(f"{self.db}: {report.get('database')}")
        problems = [p for p in report.get("problems", []) if p.get("job_id") == job_id]
        if problems:
            raise GrainsweepError(
                f"job {job_id}'s files do not match their record, job.h5 is not opened: "
                + "; ".join(f"{p.get('file')} {p.get('problem')}: {p.get('detail')}"
                            for p in problems))
        damaged = {p.get("job_id") for p in report.get("problems", [])}
        for row in rows:
            if row.get("state") == "done" and row.get("job_id") not in damaged:
                path = files.job_h5_of_key(self.data_dir, row.get("key"))
                identity = _identity(path)
                if identity is not None:
                    self._verified[row["job_id"]] = (path, identity)


def _identity(path):
    try:
        s = os.stat(path)
    except OSError:
        return None
    return (s.st_size, s.st_mtime_ns, s.st_ino, s.st_dev)
