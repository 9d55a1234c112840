// What a shear job's result.json may hold: schema/result.schema.json, embedded in the binary,
// with the bounds that the physics allows stated in it. The daemon checks every result a worker
// reports against it (and `verify` every stored one), so that a number out of any physical range,
// a key nobody defined (which would reach the exports' headers) or a value of the wrong type is
// refused before it is recorded.
//
// The checker reads the subset of JSON Schema (2020-12) that the file uses: type (one or a list),
// properties, required, additionalProperties (false or a schema), items, minimum, maximum,
// exclusiveMinimum, minLength, maxLength, maxItems, maxProperties, pattern (read as a POSIX
// extended regular expression, regcomp(3)), anyOf and local $ref ("#/$defs/..."). Debian 12
// packages no C++ JSON Schema validator; a test checks the file with Python's jsonschema too, so
// that the two readings agree.
#pragma once

#include <nlohmann/json.hpp>
#include <string>

#include "base/embedded_file.h"
#include "base/status.h"

namespace gs {

extern const base::EmbeddedFiles kResultSchemaFiles;

// The embedded schema, parsed once.
const nlohmann::json& ResultSchema();

// Ok, or kInvalidArgument naming the first place that does not validate
// ("result.storage_modulus: 1e+308 is above the maximum 100").
base::Status CheckResultSchema(const nlohmann::json& result);

// `doc` against any schema of the subset above (tests use small ones).
base::Status CheckJsonSchema(const nlohmann::json& schema, const nlohmann::json& doc,
                             const std::string& where);

}  // namespace gs
