"""DataFrames of the documents grainsweep serves, and the row selection of Client.find.

The documents are the same whether they come from `grainsweep serve` or from the command line
on a database file, so the frames built here are equal for the same campaign.

Column types (pandas extension types, so that a missing value stays missing):
  - the export table (`export --format json`, GET /api/campaigns/ID/results?format=json;
    scheduler/service/export.h lists its columns): job_id, N, seed, cycles_discard,
    cycles_average, samples_per_cycle and cycles_discarded are Int64; key and state are
    string; every other column (parameters, measured quantities and their _err) is float64,
    NaN where the table has no value. These types are export.h's, fixed per column rather
    than guessed from the values, so that a column has the same type in every campaign
    (cycles_discarded is empty in a campaign without "auto", integral in one with it). A
    column export.h does not name is string if it holds text, else float64.
  - the campaign list: see CAMPAIGN_COLUMNS.
"""

import math

import numpy as np
import pandas as pd

from .errors import GrainsweepError, UnknownColumn

INTEGER_COLUMNS = frozenset(
    ["job_id", "N", "seed", "cycles_discard", "cycles_average", "samples_per_cycle",
     "cycles_discarded"])
TEXT_COLUMNS = frozenset(["key", "state"])

# (column, dtype, how to read it from one campaign of {"campaigns": [...]}).
_COUNTS = ("total", "pending", "running", "done", "failed", "cancelled")
CAMPAIGN_COLUMNS = (
    [("id", "Int64", ("id",)), ("name", "string", ("name",)), ("state", "string", ("state",)),
     ("cancelled", "boolean", ("cancelled",)), ("progress", "float64", ("progress",)),
     ("eta_s", "float64", ("eta_s",))]
    + [(f"jobs_{c}", "Int64", ("jobs", c)) for c in _COUNTS]
    + [(f"shear_jobs_{c}", "Int64", ("shear_jobs", c)) for c in _COUNTS]
    # Only a reader of the database says it (a server holds its running jobs): <NA> from one.
    + [("running_unheld", "Int64", ("running_unheld",)),
       ("created_at", "datetime", ("created_at",)), ("updated_at", "datetime", ("updated_at",))])


def _dig(doc, path):
    for key in path:
        if not isinstance(doc, dict):
            return None
        doc = doc.get(key)
    return doc


def _typed(name, values, dtype):
    try:
        if dtype == "float64":
            return np.array([np.nan if v is None else float(v) for v in values], dtype="float64")
        if dtype == "datetime":
            seconds = pd.array(values, dtype="Float64")
            return pd.to_datetime(seconds, unit="s", utc=True)
        return pd.array(values, dtype=dtype)
    except (TypeError, ValueError) as e:
        raise GrainsweepError(f"column {name}: values that are not {dtype}: {e}") from None


def campaigns_frame(doc):
    """One row per campaign of {"campaigns": [...]}, with the columns of CAMPAIGN_COLUMNS."""
    campaigns = doc.get("campaigns") if isinstance(doc, dict) else None
    if not isinstance(campaigns, list):
        raise GrainsweepError("not a campaign list: expected {\"campaigns\": [...]}")
    data = {name: _typed(name, [_dig(c, path) for c in campaigns], dtype)
            for name, dtype, path in CAMPAIGN_COLUMNS}
    return pd.DataFrame(data, columns=[name for name, _, _ in CAMPAIGN_COLUMNS])


def _export_dtype(name, values):
    if name in INTEGER_COLUMNS:
        return "Int64"
    if name in TEXT_COLUMNS or any(isinstance(v, str) for v in values):
        return "string"
    return "float64"


def results_frame(doc):
    """The export table of {"campaign_id", "name", "columns", "rows"}: a row per shear job, in
    job-id order, columns in the table's order, typed as the module says. attrs holds
    campaign_id and name."""
    if not (isinstance(doc, dict) and isinstance(doc.get("columns"), list)
            and isinstance(doc.get("rows"), list)):
        raise GrainsweepError('not a campaign export: expected {"columns": [...], "rows": [...]}')
    columns, rows = doc["columns"], doc["rows"]
    data = {}
    for name in columns:
        values = [row.get(name) if isinstance(row, dict) else None for row in rows]
        data[name] = _typed(name, values, _export_dtype(name, values))
    frame = pd.DataFrame(data, columns=columns)
    frame.attrs["campaign_id"] = doc.get("campaign_id")
    frame.attrs["name"] = doc.get("name")
    return frame


RELATIVE_TOLERANCE = 1e-12


def _matches(column, value):
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return column.isna()
    if isinstance(value, (list, tuple, set, frozenset)):
        mask = pd.Series(False, index=column.index)
        for v in value:
            mask |= _matches(column, v)
        return mask
    if column.dtype == "float64" and isinstance(value, (int, float, np.number)) \
            and not isinstance(value, bool):
        # A parameter written 1e-3 in a spec is not always the double 0.001 after arithmetic.
        return pd.Series(np.isclose(column.to_numpy(), float(value), rtol=RELATIVE_TOLERANCE,
                                    atol=0.0), index=column.index)
    return (column == value).fillna(False).astype(bool)


def select(frame, where):
    """The rows of `frame` whose columns equal the values of `where` (all of them): floats
    within a relative 1e-12, None (or NaN) a missing value, a list/tuple/set any of its
    values. UnknownColumn names a column the frame does not have, and lists those it has."""
    unknown = [name for name in where if name not in frame.columns]
    if unknown:
        raise UnknownColumn(
            f"no column {', '.join(unknown)} in the results; the columns are: "
            + ", ".join(frame.columns))
    mask = pd.Series(True, index=frame.index)
    for name, value in where.items():
        mask &= _matches(frame[name], value)
    return frame[mask]
