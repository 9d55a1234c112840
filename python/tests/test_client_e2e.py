"""grainsweep.Client against the real binaries: a campaign of the fake runner (grainsweep-fake
run, jobs of 20 ms) and a second one left pending, read through Client(database file) and
Client(URL of a grainsweep-fake serve); and one real engine job (N = 64, one amplitude, 1 + 1
cycles, about a second) whose job.h5 is opened through both. $GRAINSWEEP_BIN and
$GRAINSWEEP_FAKE_BIN name the binaries (ctest sets them)."""

import json
import math
import os
import shutil
import subprocess
import tempfile
import unittest
from unittest import mock

import pandas as pd

from grainsweep import Client, GrainsweepError, UnknownColumn
from processes import Serve, binaries, run

GS, GS_FAKE = binaries()

DONE_SPEC = {
    "name": "py-done",
    "grid": {"pressure_hat": [1e-3, 2e-3],
             "gamma0_eff": {"logspace": {"from": 1e-5, "to": 1e-1, "num": 6}},
             "omega_hat_over_2pi": [1e-3], "mu": [1.0]},
    "system": {"N": 64, "seeds": [1]},
    "protocol": {"cycles_discard": 1, "cycles_average": 1},
}
PENDING_SPEC = dict(DONE_SPEC, name="py-pending",
                    grid=dict(DONE_SPEC["grid"], pressure_hat=[4e-3],
                              gamma0_eff=[1e-4, 1e-3, 1e-2]))
ENGINE_SPEC = {
    "name": "py-engine",
    "grid": {"pressure_hat": [1e-3], "gamma0_eff": [1e-4], "omega_hat_over_2pi": [1e-3],
             "mu": [1.0]},
    "system": {"N": 64, "seeds": [1]},
    "protocol": {"cycles_discard": 1, "cycles_average": 1},
}


def write_spec(directory, spec):
    path = os.path.join(directory, spec["name"] + ".json")
    with open(path, "w") as f:
        json.dump(spec, f)
    return path


def dtypes(frame, columns):
    return {c: str(frame[c].dtype) for c in columns}


@unittest.skipUnless(GS and GS_FAKE, "set GRAINSWEEP_BIN and GRAINSWEEP_FAKE_BIN")
class FakeCampaigns(unittest.TestCase):
    """Campaign 1 (12 shear jobs, done) and campaign 2 (3 shear jobs, pending)."""

    @classmethod
    def setUpClass(cls):
        cls.tmp = tempfile.TemporaryDirectory()
        d = cls.tmp.name
        cls.db, cls.data = os.path.join(d, "campaigns.db"), os.path.join(d, "data")
        run(GS_FAKE, "run", write_spec(d, DONE_SPEC), "--db", cls.db, "--data", cls.data,
            "--workers", "2")
        run(GS_FAKE, "submit", write_spec(d, PENDING_SPEC), "--db", cls.db)
        cls.serve = Serve(GS_FAKE, cls.db, cls.data)
        cls.local = Client(cls.db, binary=GS_FAKE, data_dir=cls.data)
        cls.remote = Client(cls.serve.url, data_dir=cls.data)

    @classmethod
    def tearDownClass(cls):
        cls.serve.stop()
        cls.tmp.cleanup()

    def both(self):
        return [("database", self.local), ("server", self.remote)]

    def test_campaigns_are_typed_and_counted(self):
        for how, client in self.both():
            with self.subTest(how):
                c = client.campaigns()
                self.assertEqual(list(c["id"]), [1, 2])
                self.assertEqual(list(c["name"]), ["py-done", "py-pending"])
                self.assertEqual(c.loc[0, "state"], "done")
                self.assertEqual(c.loc[1, "state"], "pending")
                self.assertEqual(c.loc[0, "jobs_total"], 14)
                self.assertEqual(c.loc[0, "shear_jobs_done"], 12)
                self.assertEqual(c.loc[1, "shear_jobs_pending"], 3)
                self.assertEqual(c.loc[0, "progress"], 1.0)
                self.assertEqual(
                    dtypes(c, ["id", "name", "state", "cancelled", "progress", "eta_s",
                               "jobs_done", "shear_jobs_total", "running_unheld", "created_at"]),
                    {"id": "Int64", "name": "string", "state": "string", "cancelled": "boolean",
                     "progress": "float64", "eta_s": "float64", "jobs_done": "Int64",
                     "shear_jobs_total": "Int64", "running_unheld": "Int64",
                     "created_at": "datetime64[ns, UTC]"})

    def test_campaigns_are_equal_through_both_but_for_the_readers_own_column(self):
        local, remote = self.local.campaigns(), self.remote.campaigns()
        self.assertEqual(list(local["running_unheld"]), [0, 0])
        self.assertTrue(remote["running_unheld"].isna().all())
        pd.testing.assert_frame_equal(local.drop(columns="running_unheld"),
                                      remote.drop(columns="running_unheld"))

    def test_results_are_typed_with_missing_values_missing(self):
        for how, client in self.both():
            with self.subTest(how):
                done, pending = client.results(1), client.results(2)
                self.assertEqual(len(done), 12)
                self.assertEqual(len(pending), 3)
                for t in (done, pending):
                    self.assertEqual(
                        dtypes(t, ["job_id", "key", "state", "N", "seed", "cycles_discard",
                                   "cycles_discarded", "pressure_hat", "gamma0_eff", "dt",
                                   "storage_modulus", "storage_modulus_err"]),
                        {"job_id": "Int64", "key": "string", "state": "string", "N": "Int64",
                         "seed": "Int64", "cycles_discard": "Int64", "cycles_discarded": "Int64",
                         "pressure_hat": "float64", "gamma0_eff": "float64", "dt": "float64",
                         "storage_modulus": "float64", "storage_modulus_err": "float64"})
                self.assertEqual(set(done["state"]), {"done"})
                self.assertFalse(done["storage_modulus"].isna().any())
                self.assertTrue(done["cycles_discarded"].isna().all())
                self.assertEqual(set(pending["state"]), {"pending"})
                self.assertTrue(pending["storage_modulus"].isna().all())
                self.assertEqual(list(pending["cycles_discard"]), [1, 1, 1])
                self.assertTrue(done["job_id"].is_monotonic_increasing)
                self.assertEqual(done.attrs, {"campaign_id": 1, "name": "py-done"})

    def test_results_are_equal_through_both(self):
        for campaign in (1, 2):
            with self.subTest(campaign=campaign):
                pd.testing.assert_frame_equal(self.local.results(campaign),
                                              self.remote.results(campaign))

    def test_find_compares_floats_with_a_relative_tolerance(self):
        for how, client in self.both():
            with self.subTest(how):
                rows = client.find(1, pressure_hat=1e-3)
                self.assertEqual(len(rows), 6)
                self.assertTrue((rows["pressure_hat"] == 0.001).all())
                self.assertEqual(len(client.find(1, pressure_hat=1e-3 * (1 + 5e-13))), 6)
                self.assertEqual(len(client.find(1, pressure_hat=1e-3 * (1 + 1e-9))), 0)
                self.assertEqual(len(client.find(1, pressure_hat=2e-3, state="done", N=64)), 6)
                one = client.find(1, pressure_hat=2e-3, gamma0_eff=1e-5)
                self.assertEqual(len(one), 1)
                self.assertAlmostEqual(one["gamma0_over_pressure"].iloc[0], 0.005, places=15)
                self.assertEqual(len(client.find(1, gamma0_eff=[1e-5, 1e-1])), 4)
                self.assertEqual(len(client.find(2, storage_modulus=None)), 3)
        pd.testing.assert_frame_equal(self.local.find(1, pressure_hat=1e-3),
                                      self.remote.find(1, pressure_hat=1e-3))

    def test_find_names_an_unknown_column_and_lists_the_columns(self):
        for how, client in self.both():
            with self.subTest(how):
                with self.assertRaises(UnknownColumn) as caught:
                    client.find(1, presure_hat=1e-3)
                message = str(caught.exception)
                self.assertIn("no column presure_hat", message)
                self.assertIn("job_id, key, state, N, seed, mu, pressure_hat, gamma0_eff", message)
                self.assertIsInstance(caught.exception, GrainsweepError)

    def test_fits_are_the_groups_fits(self):
        local, remote = self.local.fits(1), self.remote.fits(1)
        self.assertEqual(local, remote)
        self.assertEqual(len(local), 1)
        group = local[0]
        self.assertEqual((group["mu"], group["omega_hat_over_2pi"], group["N"]), (1.0, 1e-3, 64))
        self.assertTrue(math.isfinite(group["beta_prime"]["value"]))
        self.assertTrue(math.isfinite(group["beta_prime"]["error"]))

    def test_an_unknown_campaign_is_an_error_with_the_message_of_each_side(self):
        with self.assertRaises(GrainsweepError) as caught:
            self.local.results(99)
        self.assertEqual(caught.exception.message, "campaign 99 does not exist")
        self.assertEqual(caught.exception.exit_code, 2)
        with self.assertRaises(GrainsweepError) as caught:
            self.remote.results(99)
        self.assertEqual(caught.exception.message, "campaign 99 does not exist")
        self.assertEqual(caught.exception.status, 404)
        self.assertEqual(str(caught.exception), "campaign 99 does not exist (HTTP 404)")

    def test_job_h5_of_a_job_not_done_says_so(self):
        job = int(self.local.results(2)["job_id"].iloc[0])
        for how, client in self.both():
            with self.subTest(how):
                with self.assertRaisesRegex(GrainsweepError,
                                            f"job {job} is pending, not done: it has no job.h5"):
                    client.job_h5(job)

    def test_job_h5_of_the_fake_runner_is_verified_then_refused_as_not_hdf5(self):
        job = int(self.local.results(1)["job_id"].iloc[0])
        for how, client in self.both():
            with self.subTest(how):
                with self.assertRaisesRegex(GrainsweepError, "is not a readable HDF5 file"):
                    client.job_h5(job)

    def test_a_missing_data_directory_is_named(self):
        client = Client(self.db, binary=GS_FAKE)  # default: grainsweep-data beside the database
        job = int(client.results(1)["job_id"].iloc[0])
        expected = os.path.join(self.tmp.name, "grainsweep-data")
        with self.assertRaisesRegex(GrainsweepError, f"no data directory at {expected}"):
            client.job_h5(job)

    def test_the_binary_comes_from_the_environment_else_the_path(self):
        empty = os.path.join(self.tmp.name, "empty-bin")
        os.makedirs(empty, exist_ok=True)
        with mock.patch.dict(os.environ, {"PATH": empty, "GRAINSWEEP_BIN": GS_FAKE}):
            self.assertEqual(len(Client(self.db).results(1)), 12)
        with mock.patch.dict(os.environ, {"PATH": empty}):
            os.environ.pop("GRAINSWEEP_BIN", None)
            with self.assertRaises(GrainsweepError) as caught:
                Client(self.db)
            for named in ("binary=", "$GRAINSWEEP_BIN", "$PATH"):
                self.assertIn(named, str(caught.exception))
        with mock.patch.dict(os.environ, {"GRAINSWEEP_BIN": os.path.join(empty, "nothing")}):
            with self.assertRaisesRegex(GrainsweepError, r"\$GRAINSWEEP_BIN names .*nothing"):
                Client(self.db)

    def test_a_server_that_is_not_there_is_an_error(self):
        with self.assertRaisesRegex(GrainsweepError, "cannot reach the server"):
            Client("http://127.0.0.1:1", timeout=5).campaigns()


@unittest.skipUnless(GS and GS_FAKE, "set GRAINSWEEP_BIN and GRAINSWEEP_FAKE_BIN")
class EngineJob(unittest.TestCase):
    """One real engine job: its job.h5 is HDF5, opened through both clients once verified."""

    @classmethod
    def setUpClass(cls):
        cls.tmp = tempfile.TemporaryDirectory()
        d = cls.tmp.name
        cls.db = os.path.join(d, "grainsweep.db")
        cls.data = os.path.join(d, "grainsweep-data")  # where Client(db) looks by default
        run(GS, "run", write_spec(d, ENGINE_SPEC), "--db", cls.db, "--data", cls.data,
            "--workers", "1")
        cls.serve = Serve(GS, cls.db, cls.data)
        cls.local = Client(cls.db, binary=GS)
        cls.remote = Client(cls.serve.url, data_dir=cls.data)
        cls.job = int(cls.local.results(1)["job_id"].iloc[0])

    @classmethod
    def tearDownClass(cls):
        cls.serve.stop()
        cls.tmp.cleanup()

    def damaged_copy(self, name):
        """A copy of the data directory whose job.h5 has one byte changed (same size)."""
        copy = os.path.join(self.tmp.name, name)
        shutil.copytree(self.data, copy)
        key = self.local.results(1)["key"].iloc[0]
        path = os.path.join(copy, "jobs", key, "job.h5")
        with open(path, "r+b") as f:
            f.seek(os.path.getsize(path) // 2)
            byte = f.read(1)
            f.seek(-1, os.SEEK_CUR)
            f.write(bytes([byte[0] ^ 0xFF]))
        return copy, path

    def test_results_of_the_engine_are_equal_through_both(self):
        t = self.local.results(1)
        self.assertEqual(len(t), 1)
        self.assertEqual(t["cycles_discarded"].iloc[0], 1)
        self.assertGreater(t["storage_modulus"].iloc[0], 0)
        pd.testing.assert_frame_equal(t, self.remote.results(1))

    def test_job_h5_opens_read_only_through_both(self):
        for how, client in (("database", self.local), ("server", self.remote)):
            with self.subTest(how):
                with client.job_h5(self.job) as f:
                    self.assertEqual(f.mode, "r")
                    self.assertEqual(int(f.attrs["N"]), 64)
                    self.assertIn("series/gamma", f)
                    self.assertIn("moduli", f)

    def test_job_h5_of_a_server_needs_its_data_directory(self):
        with self.assertRaisesRegex(GrainsweepError, r"relative to the server's data directory.*"
                                    r"data_dir="):
            Client(self.serve.url).job_h5(self.job)

    def test_job_h5_of_a_preparation_is_refused(self):
        prep = self.job - 1  # the campaign's preparation comes first
        with self.assertRaisesRegex(GrainsweepError, "only shear jobs have a job.h5"):
            self.remote.job_h5(prep)
        with self.assertRaisesRegex(GrainsweepError, "only shear jobs have a job.h5"):
            self.local.job_h5(prep)

    def test_a_damaged_job_h5_is_not_opened(self):
        copy, _ = self.damaged_copy("damaged")
        with self.assertRaisesRegex(GrainsweepError, "job.h5 damaged"):
            Client(self.db, binary=GS, data_dir=copy).job_h5(self.job)
        with self.assertRaisesRegex(GrainsweepError, "not the file recorded with its result"):
            Client(self.serve.url, data_dir=copy).job_h5(self.job)

    def test_a_verified_file_is_trusted_until_it_changes(self):
        copy = os.path.join(self.tmp.name, "changed-later")
        shutil.copytree(self.data, copy)
        client = Client(self.db, binary=GS, data_dir=copy)
        key = client.results(1)["key"].iloc[0]
        with mock.patch("grainsweep.database.subprocess.run", wraps=subprocess.run) as ran:
            client.job_h5(self.job, campaign_id=1).close()
            self.assertEqual([c.args[0][1] for c in ran.call_args_list], ["export", "verify"])
            ran.reset_mock()
            client.job_h5(self.job).close()
            self.assertEqual(ran.call_count, 0)
        with open(os.path.join(copy, "jobs", key, "job.h5"), "ab") as f:
            f.write(b"\0")
        with self.assertRaisesRegex(GrainsweepError, "job.h5 damaged"):
            client.job_h5(self.job)


if __name__ == "__main__":
    unittest.main()
