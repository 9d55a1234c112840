"""A `grainsweep serve` over HTTP (scheduler/api/server.h lists the routes), with urllib.

Every reply is JSON; an error reply is {"error": "..."}, raised as a GrainsweepError with that
message and the HTTP status. A token, when given, goes in an Authorization: Bearer header
(reads need none on loopback).
"""

import json
import os
import socket
import urllib.error
import urllib.parse
import urllib.request

from . import files
from .errors import GrainsweepError


class Server:
    def __init__(self, url, token=None, timeout=60.0, data_dir=None):
        self.url = url.rstrip("/")
        self.token = token
        self.timeout = timeout
        self.data_dir = None if data_dir is None else os.fspath(data_dir)

    def get(self, route, **query):
        url = self.url + route
        if query:
            url += "?" + urllib.parse.urlencode(query)
        request = urllib.request.Request(url, headers={"Accept": "application/json"})
        if self.token:
            request.add_header("Authorization", f"Bearer {self.token}")
        try:
            with urllib.request.urlopen(request, timeout=self.timeout) as reply:
                body = reply.read()
        except urllib.error.HTTPError as e:
            raise GrainsweepError(_error_message(e), status=e.code) from None
        except (socket.timeout, TimeoutError):
            raise GrainsweepError(f"GET {url}: no answer within {self.timeout} s") from None
        except urllib.error.URLError as e:
            raise GrainsweepError(f"GET {url}: cannot reach the server: {e.reason}") from None
        try:
            return json.loads(body)
        except ValueError:
            raise GrainsweepError(f"GET {url}: the reply is not JSON: {body[:200]!r}") from None

    def campaigns(self):
        return self.get("/api/campaigns")

    def export(self, campaign_id):
        return self.get(f"/api/campaigns/{int(campaign_id)}/results", format="json")

    def fits(self, campaign_id):
        return self.get(f"/api/campaigns/{int(campaign_id)}/fits")

    def job_h5_path(self, job_id):
        """The path of done shear job `job_id`'s job.h5 once its bytes match the SHA-256 and
        size the server recorded with its result."""
        job = self.get(f"/api/jobs/{int(job_id)}")
        files.require_done_shear(job_id, job.get("kind"), job.get("state"))
        recorded = [f for f in self.get(f"/api/jobs/{int(job_id)}/files").get("files", [])
                    if f.get("name") == "job.h5"]
        if not recorded:
            raise GrainsweepError(f"job {job_id} has no job.h5 recorded with its result")
        path = self._local_path(job_id, recorded[0]["path"])
        files.check_digest(job_id, path, recorded[0].get("sha256"), recorded[0].get("bytes"))
        return path

    def _local_path(self, job_id, recorded):
        if os.path.isabs(recorded):
            return recorded
        if self.data_dir is None:
            raise GrainsweepError(
                f"job {job_id}'s job.h5 is recorded as {recorded}, relative to the server's "
                "data directory (its --data), which the API does not say: pass "
                "Client(url, data_dir=...) naming that directory as this machine sees it")
        return files.inside(self.data_dir, recorded)


def _error_message(e):
    body = e.read()
    try:
        doc = json.loads(body)
        if isinstance(doc, dict) and isinstance(doc.get("error"), str):
            return doc["error"]
    except ValueError:
        pass
    text = body.decode("utf-8", "replace").strip()
    return text[:500] if text else e.reason
