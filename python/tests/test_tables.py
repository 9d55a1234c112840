"""The frames of grainsweep.tables built from documents in the shape grainsweep serves, and
find()'s selection: types per column, missing values, tolerance, errors."""

import unittest

import numpy as np
import pandas as pd

from grainsweep import GrainsweepError, UnknownColumn
from grainsweep import tables


def export(columns, rows):
    return {"campaign_id": 7, "name": "t", "columns": columns, "rows": rows}


class ResultsFrame(unittest.TestCase):
    def test_types_are_export_h_s_per_column_not_guessed_from_the_values(self):
        doc = export(["job_id", "key", "state", "pressure_hat", "cycles_discarded", "extra_text",
                      "storage_modulus"],
                     [{"job_id": 3, "key": "ab", "state": "done", "pressure_hat": 1e-3,
                       "cycles_discarded": None, "extra_text": "x", "storage_modulus": 1},
                      {"job_id": 4, "key": "cd", "state": "pending", "pressure_hat": 2e-3,
                       "cycles_discarded": None, "extra_text": None, "storage_modulus": None}])
        t = tables.results_frame(doc)
        self.assertEqual(list(t.columns), doc["columns"])
        self.assertEqual({c: str(t[c].dtype) for c in t.columns},
                         {"job_id": "Int64", "key": "string", "state": "string",
                          "pressure_hat": "float64", "cycles_discarded": "Int64",
                          "extra_text": "string", "storage_modulus": "float64"})
        self.assertTrue(t["cycles_discarded"].isna().all())
        self.assertEqual(t["storage_modulus"].iloc[0], 1.0)
        self.assertTrue(np.isnan(t["storage_modulus"].iloc[1]))
        self.assertTrue(pd.isna(t["extra_text"].iloc[1]))
        self.assertEqual(t.attrs, {"campaign_id": 7, "name": "t"})

    def test_an_empty_campaign_has_its_columns_typed(self):
        t = tables.results_frame(export(["job_id", "state", "mu"], []))
        self.assertEqual(len(t), 0)
        self.assertEqual([str(d) for d in t.dtypes], ["Int64", "string", "float64"])

    def test_a_non_integer_in_an_integer_column_is_named(self):
        with self.assertRaisesRegex(GrainsweepError, "column N: values that are not Int64"):
            tables.results_frame(export(["N"], [{"N": 64.5}]))

    def test_a_document_that_is_not_an_export_is_refused(self):
        with self.assertRaisesRegex(GrainsweepError, "not a campaign export"):
            tables.results_frame({"results": []})


class CampaignsFrame(unittest.TestCase):
    def test_no_campaign_is_an_empty_typed_frame(self):
        c = tables.campaigns_frame({"campaigns": []})
        self.assertEqual(len(c), 0)
        self.assertEqual(str(c["id"].dtype), "Int64")
        self.assertEqual(str(c["created_at"].dtype), "datetime64[ns, UTC]")

    def test_counts_are_flattened_and_times_are_utc(self):
        c = tables.campaigns_frame({"campaigns": [{
            "id": 1, "name": "a", "state": "running", "cancelled": False, "progress": 0.5,
            "eta_s": None, "created_at": 0.0, "updated_at": 60.5,
            "jobs": {"total": 4, "done": 2}, "shear_jobs": {"total": 3, "done": 2}}]})
        self.assertEqual(c.loc[0, "jobs_total"], 4)
        self.assertTrue(pd.isna(c.loc[0, "jobs_pending"]))
        self.assertEqual(c.loc[0, "shear_jobs_done"], 2)
        self.assertEqual(c.loc[0, "updated_at"], pd.Timestamp("1970-01-01 00:01:00.5", tz="UTC"))


class Select(unittest.TestCase):
    def setUp(self):
        self.t = tables.results_frame(export(
            ["job_id", "state", "pressure_hat", "cycles_discarded"],
            [{"job_id": 1, "state": "done", "pressure_hat": sum([1e-4] * 10),
              "cycles_discarded": 3},
             {"job_id": 2, "state": "done", "pressure_hat": 2e-3, "cycles_discarded": None},
             {"job_id": 3, "state": "failed", "pressure_hat": None, "cycles_discarded": 4}]))

    def ids(self, **where):
        return list(tables.select(self.t, where)["job_id"])

    def test_floats_match_within_a_relative_1e_12(self):
        self.assertNotEqual(sum([1e-4] * 10), 1e-3)
        self.assertEqual(self.ids(pressure_hat=1e-3), [1])
        self.assertEqual(self.ids(pressure_hat=1e-3 * (1 + 0.9e-12)), [1])
        self.assertEqual(self.ids(pressure_hat=1e-3 * (1 + 2e-12)), [])

    def test_every_condition_holds(self):
        self.assertEqual(self.ids(state="done", pressure_hat=2e-3), [2])
        self.assertEqual(self.ids(state="done", pressure_hat=5e-3), [])
        self.assertEqual(self.ids(), [1, 2, 3])

    def test_none_finds_missing_values_and_a_list_any_of_its_values(self):
        self.assertEqual(self.ids(pressure_hat=None), [3])
        self.assertEqual(self.ids(cycles_discarded=None), [2])
        self.assertEqual(self.ids(cycles_discarded=3), [1])
        self.assertEqual(self.ids(state=["failed", "done"], cycles_discarded=[4, 3]), [1, 3])
        self.assertEqual(self.ids(pressure_hat=[1e-3, None]), [1, 3])

    def test_unknown_columns_are_named_with_the_columns_there_are(self):
        with self.assertRaises(UnknownColumn) as caught:
            tables.select(self.t, {"presure_hat": 1e-3, "gamma": 1})
        self.assertEqual(str(caught.exception),
                         "no column presure_hat, gamma in the results; the columns are: "
                         "job_id, state, pressure_hat, cycles_discarded")
        self.assertIsInstance(caught.exception, LookupError)


if __name__ == "__main__":
    unittest.main()
