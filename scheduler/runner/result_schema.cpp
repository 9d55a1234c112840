#include "runner/result_schema.h"

#include <regex.h>

#include <cmath>
#include <sstream>
#include <string_view>

namespace gs {
namespace {

using nlohmann::json;

std::string Shown(const json& v) {
  std::string text = v.dump(-1, ' ', false, json::error_handler_t::replace);
  if (text.size() > 80) text = text.substr(0, 77) + "...";
  return text;
}

std::string NumberText(double x) {
  std::ostringstream out;
  out << x;
  return out.str();
}

bool HasType(const json& v, std::string_view type) {
  if (type == "object") return v.is_object();
  if (type == "array") return v.is_array();
  if (type == "string") return v.is_string();
  if (type == "boolean") return v.is_boolean();
  if (type == "null") return v.is_null();
  if (type == "integer") return v.is_number_integer();
  if (type == "number") return v.is_number() && std::isfinite(v.get<double>());
  return false;
}

// A schema's "pattern", read as a POSIX extended regular expression (the patterns used are of
// the subset that ECMA-262, which JSON Schema names, and POSIX read alike: anchors, classes,
// counts). A pattern that does not compile matches nothing.
bool Matches(const std::string& pattern, const std::string& text) {
  regex_t re;
  if (regcomp(&re, pattern.c_str(), REG_EXTENDED | REG_NOSUB) != 0) return false;
  const bool found =
      text.find('\0') == std::string::npos && regexec(&re, text.c_str(), 0, nullptr, 0) == 0;
  regfree(&re);
  return found;
}

class Checker {
 public:
  explicit Checker(const json& root) : root_(root) {}

  base::Status Check(const json& schema, const json& v, const std::string& where) const {
    if (depth_ > 32) return base::Status::Internal("the schema nests too deep");
    const json& s = Resolve(schema);
    if (s.is_boolean()) {
      if (s.get<bool>()) return base::Status::Ok();
      return Fail(where, "is not allowed");
    }
    if (auto it = s.find("anyOf"); it != s.end()) {
      base::Status first = base::Status::Ok();
      for (const json& branch : *it) {
        base::Status b = Nested(branch, v, where);
        if (b.ok()) return b;
        if (first.ok()) first = b;
      }
      return first;
    }
    if (auto it = s.find("type"); it != s.end()) {
      bool any = false;
      if (it->is_string()) any = HasType(v, it->get<std::string>());
      for (const json& t : it->is_array() ? *it : json::array()) {
        any = any || HasType(v, t.get<std::string>());
      }
      if (!any) return Fail(where, Shown(v) + " is not of type " + Shown(*it));
    }
    if (v.is_number()) GS_RETURN_IF_ERROR(CheckNumber(s, v.get<double>(), where));
    if (v.is_string()) GS_RETURN_IF_ERROR(CheckString(s, v.get<std::string>(), where));
    if (v.is_array()) GS_RETURN_IF_ERROR(CheckArray(s, v, where));
    if (v.is_object()) GS_RETURN_IF_ERROR(CheckObject(s, v, where));
    return base::Status::Ok();
  }

 private:
  const json& Resolve(const json& schema) const {
    auto ref = schema.is_object() ? schema.find("$ref") : schema.end();
    if (ref == schema.end()) return schema;
    const std::string path = ref->get<std::string>();
    return root_.at(json::json_pointer(path.substr(1)));
  }

  base::Status Nested(const json& schema, const json& v, const std::string& where) const {
    ++depth_;
    base::Status s = Check(schema, v, where);
    --depth_;
    return s;
  }

  static base::Status Fail(const std::string& where, const std::string& why) {
    return base::Status::InvalidArgument(where + ": " + why);
  }

  static base::Status CheckNumber(const json& s, double x, const std::string& where) {
    if (auto it = s.find("minimum"); it != s.end() && x < it->get<double>()) {
      return Fail(where, NumberText(x) + " is below the minimum " + NumberText(it->get<double>()));
    }
    if (auto it = s.find("exclusiveMinimum"); it != s.end() && x <= it->get<double>()) {
      return Fail(where, NumberText(x) + " is not above " + NumberText(it->get<double>()));
    }
    if (auto it = s.find("maximum"); it != s.end() && x > it->get<double>()) {
      return Fail(where, NumberText(x) + " is above the maximum " + NumberText(it->get<double>()));
    }
    return base::Status::Ok();
  }

  static base::Status CheckString(const json& s, const std::string& text,
                                  const std::string& where) {
    if (auto it = s.find("minLength"); it != s.end() && text.size() < it->get<std::size_t>()) {
      return Fail(where, "is shorter than " + it->dump() + " characters");
    }
    if (auto it = s.find("maxLength"); it != s.end() && text.size() > it->get<std::size_t>()) {
      return Fail(where, "is longer than " + it->dump() + " characters");
    }
    if (auto it = s.find("pattern"); it != s.end()) {
      const std::string pattern = it->get<std::string>();
      if (!Matches(pattern, text)) return Fail(where, Shown(text) + " does not match " + pattern);
    }
    return base::Status::Ok();
  }

  base::Status CheckArray(const json& s, const json& v, const std::string& where) const {
    if (auto it = s.find("maxItems"); it != s.end() && v.size() > it->get<std::size_t>()) {
      return Fail(where, "has more than " + it->dump() + " items");
    }
    if (auto it = s.find("items"); it != s.end()) {
      for (std::size_t i = 0; i < v.size(); ++i) {
        GS_RETURN_IF_ERROR(Nested(*it, v[i], where + "[" + std::to_string(i) + "]"));
      }
    }
    return base::Status::Ok();
  }

  base::Status CheckObject(const json& s, const json& v, const std::string& where) const {
    if (auto it = s.find("maxProperties"); it != s.end() && v.size() > it->get<std::size_t>()) {
      return Fail(where, "has more than " + it->dump() + " keys");
    }
    if (auto it = s.find("required"); it != s.end()) {
      for (const json& key : *it) {
        if (!v.contains(key.get<std::string>())) {
          return Fail(where, "lacks the required key " + key.get<std::string>());
        }
      }
    }
    const json none = json::object();
    auto props_it = s.find("properties");
    const json& props = props_it == s.end() ? none : *props_it;
    auto extra = s.find("additionalProperties");
    for (const auto& [key, value] : v.items()) {
      const std::string at = where + "." + key;
      if (auto p = props.find(key); p != props.end()) {
        GS_RETURN_IF_ERROR(Nested(*p, value, at));
      } else if (extra != s.end()) {
        if (extra->is_boolean() && !extra->get<bool>()) {
          return Fail(where, "has the unknown key " + Shown(json(key)));
        }
        GS_RETURN_IF_ERROR(Nested(*extra, value, at));
      }
    }
    return base::Status::Ok();
  }

  const json& root_;
  mutable int depth_ = 0;
};

}  // namespace

const nlohmann::json& ResultSchema() {
  static const json schema = [] {
    for (const base::EmbeddedFile& f : kResultSchemaFiles) {
      if (std::string_view(f.name) == "result.schema.json") return json::parse(f.text);
    }
    return json(false);
  }();
  return schema;
}

base::Status CheckJsonSchema(const nlohmann::json& schema, const nlohmann::json& doc,
                             const std::string& where) {
  return Checker(schema).Check(schema, doc, where);
}

base::Status CheckResultSchema(const nlohmann::json& result) {
  return CheckJsonSchema(ResultSchema(), result, "result");
}

}  // namespace gs
