#!/usr/bin/env python3
"""schema/result.schema.json read by Python's jsonschema, as a second reader of the file that
runner/result_schema.cpp reads: the schema is valid draft 2020-12, every committed engine result
validates, and the departures the C++ reader refuses are refused here too."""
import copy
import json
import pathlib
import sys

import jsonschema

root = pathlib.Path(sys.argv[1])
schema = json.loads((root / "schema/result.schema.json").read_text())
jsonschema.Draft202012Validator.check_schema(schema)
validator = jsonschema.Draft202012Validator(schema)
results = sorted((root / "tests/data/result").glob("*.json"))
assert results, "no committed results"
for path in results:
    doc = json.loads(path.read_text())
    errors = list(validator.iter_errors(doc))
    assert not errors, f"{path.name}: {errors[0].message}"
    for key, value in [("storage_modulus", 1e308), ("phi_mean", 1.2), ("=HYPERLINK(1)", 1),
                       ("z_mean", -1), ("job_key", "../x")]:
        bad = copy.deepcopy(doc)
        bad[key] = value
        assert list(validator.iter_errors(bad)), f"{key} = {value} validates in Python"
print(f"{len(results)} result(s) valid; 5 departures each refused")
