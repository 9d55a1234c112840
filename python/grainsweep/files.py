"""A job's files on this machine: where they are, whether they may be read, and job.h5 opened.

A job's files live in the data directory at jobs/<job-key>/ (docs/files.md); only a done
shear job has a job.h5, and it is read only once its bytes are those recorded with the job's
result (the rule of the C++ side: a damaged file is never read).
"""

import hashlib
import os
import re

from .errors import GrainsweepError

_KEY = re.compile(r"[0-9A-Za-z_-]{1,128}")


def require_done_shear(job_id, kind, state):
    if kind is not None and kind != "shear":
        raise GrainsweepError(f"job {job_id} is a {kind} job: only shear jobs have a job.h5")
    if state != "done":
        raise GrainsweepError(f"job {job_id} is {state}, not done: it has no job.h5 yet")


def inside(data_dir, relative):
    """data_dir/relative, refusing a relative path that climbs out of data_dir."""
    parts = relative.replace("\\", "/").split("/")
    if os.path.isabs(relative) or ".." in parts:
        raise GrainsweepError(f"recorded path {relative!r} is not inside the data directory")
    return os.path.join(data_dir, *parts)


def job_h5_of_key(data_dir, key):
    if not _KEY.fullmatch(key or ""):
        raise GrainsweepError(f"job key {key!r} names no folder")
    return os.path.join(data_dir, "jobs", key, "job.h5")


def sha256_of(path):
    digest = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def check_digest(job_id, path, sha256, size):
    """Raises unless the file at `path` has this SHA-256 and size (those recorded)."""
    try:
        found_size = os.stat(path).st_size
        found = sha256_of(path)
    except FileNotFoundError:
        raise GrainsweepError(f"job {job_id}'s job.h5 is not at {path} (wrong data_dir?)") from None
    except OSError as e:
        raise GrainsweepError(f"job {job_id}'s job.h5 at {path} cannot be read: {e}") from None
    if found != sha256 or (size is not None and found_size != size):
        raise GrainsweepError(
            f"job {job_id}'s job.h5 at {path} is not the file recorded with its result "
            f"(recorded SHA-256 {sha256}, {size} bytes; found {found}, {found_size} bytes): "
            "it is damaged or another job's, and is not opened")


def open_h5(job_id, path):
    try:
        import h5py
    except ImportError:
        raise GrainsweepError(
            "job_h5 needs h5py (Debian: apt install python3-h5py; else pip install h5py)") from None
    try:
        return h5py.File(path, "r")
    except OSError as e:
        raise GrainsweepError(f"job {job_id}'s job.h5 at {path} is not a readable HDF5 file: {e}") \
            from None
