// schema/result.schema.json and its reader (runner/result_schema.h): a result the engine wrote
// validates; every kind of departure the daemon must refuse is refused, naming the place; the
// subset of JSON Schema the reader takes behaves as the standard says (Python's jsonschema reads
// the same file in the ResultSchemaPython test, tests/unit/result_schema_check.py).
#include "runner/result_schema.h"

#include <gtest/gtest.h>

#include <fstream>
#include <sstream>

namespace gs {
namespace {

using nlohmann::json;

json EngineResult() {
  std::ifstream in(std::string(GS_SOURCE_DIR) + "/tests/data/result/engine_n64.json");
  std::stringstream text;
  text << in.rdbuf();
  return json::parse(text.str());
}

base::Status Check(const json& doc) {
  return CheckResultSchema(doc);
}

TEST(ResultSchema, AResultTheEngineWroteValidates) {
  const json r = EngineResult();
  ASSERT_TRUE(r.is_object());
  base::Status s = Check(r);
  EXPECT_TRUE(s.ok()) << s.ToString();
}

TEST(ResultSchema, DeparturesAreRefusedNamingThePlace) {
  struct Case {
    const char* pointer;
    json value;
    const char* says;
  };
  const std::vector<Case> cases = {
      {"/storage_modulus", 1e308, "result.storage_modulus: 1e+308 is above the maximum 100"},
      {"/loss_modulus", -1e308, "below the minimum"},
      {"/storage_modulus", "0.03", "is not of type"},
      {"/storage_modulus", nullptr, "is not of type"},
      {"/phi_mean", 1.2, "result.phi_mean"},
      {"/z_mean", 13, "result.z_mean"},
      {"/storage_modulus_err", -1e-3, "result.storage_modulus_err"},
      {"/job_key", "../../etc", "does not match"},
      {"/N", 64.5, "result.N"},
      {"/cycles_averaged", 0, "result.cycles_averaged"},
      {"/per_cycle/storage_modulus/0", 1e300, "result.per_cycle.storage_modulus[0]"},
      {"/units/moduli", 5, "result.units.moduli"},
  };
  for (const Case& c : cases) {
    json r = EngineResult();
    r[json::json_pointer(c.pointer)] = c.value;
    base::Status s = Check(r);
    EXPECT_EQ(s.code(), base::StatusCode::kInvalidArgument) << c.pointer;
    EXPECT_NE(s.message().find(c.says), std::string::npos) << s.message();
  }
}

TEST(ResultSchema, UnknownAndMissingKeysAreRefused) {
  for (const char* key : {"=HYPERLINK(\"x\")", "a,b\nc", "group/inner", "fake"}) {
    json r = EngineResult();
    r[key] = 1;
    base::Status s = Check(r);
    EXPECT_NE(s.message().find("unknown key"), std::string::npos) << key << ": " << s.message();
  }
  json nested = EngineResult();
  nested["per_cycle"]["=cmd"] = json::array({1});
  EXPECT_NE(Check(nested).message().find("result.per_cycle: has the unknown key"),
            std::string::npos);
  for (const char* key : {"job_key", "storage_modulus", "loss_modulus", "pressure_hat"}) {
    json r = EngineResult();
    r.erase(key);
    EXPECT_NE(Check(r).message().find(std::string("lacks the required key ") + key),
              std::string::npos)
        << key;
  }
}

TEST(JsonSchemaSubset, EachKeywordHoldsAsTheStandardSays) {
  const json schema = json::parse(R"({
    "type": "object", "additionalProperties": false, "required": ["a"],
    "properties": {
      "a": {"$ref": "#/$defs/small"},
      "b": {"anyOf": [{"type": "string", "maxLength": 3}, {"type": "null"}]},
      "c": {"type": "array", "maxItems": 2, "items": {"type": "integer", "minimum": 0}},
      "d": {"type": "string", "pattern": "^[0-9a-f]{4}$"},
      "e": {"type": "number", "exclusiveMinimum": 0},
      "f": {"type": "object", "maxProperties": 1, "additionalProperties": {"type": "boolean"}}
    },
    "$defs": {"small": {"type": "number", "minimum": -1, "maximum": 1}}})");
  const auto ok = [&](const char* text) {
    return CheckJsonSchema(schema, json::parse(text), "doc").ok();
  };
  EXPECT_TRUE(ok(R"({"a": 0.5})"));
  EXPECT_TRUE(ok(R"({"a": 1, "b": null, "c": [0, 3], "d": "00af", "e": 1e-9, "f": {"x": true}})"));
  EXPECT_FALSE(ok(R"({})"));
  EXPECT_FALSE(ok(R"({"a": 2})"));
  EXPECT_FALSE(ok(R"({"a": 0, "z": 1})"));
  EXPECT_FALSE(ok(R"({"a": 0, "b": "long"})"));
  EXPECT_FALSE(ok(R"({"a": 0, "b": 5})"));
  EXPECT_FALSE(ok(R"({"a": 0, "c": [1, 2, 3]})"));
  EXPECT_FALSE(ok(R"({"a": 0, "c": [-1]})"));
  EXPECT_FALSE(ok(R"({"a": 0, "c": [1.5]})"));
  EXPECT_FALSE(ok(R"({"a": 0, "d": "00AF"})"));
  EXPECT_FALSE(ok(R"({"a": 0, "e": 0})"));
  EXPECT_FALSE(ok(R"({"a": 0, "f": {"x": 1}})"));
  EXPECT_FALSE(ok(R"({"a": 0, "f": {"x": true, "y": false}})"));
  EXPECT_FALSE(ok(R"([])"));
}

}  // namespace
}  // namespace gs
