#include "spec/json_text.h"

#include <cstddef>
#include <string_view>
#include <utility>

namespace gs::spec_internal {
namespace {

using nlohmann::json;

// Builds the document like nlohmann's own DOM parser, but records errors instead of throwing
// (so that both parse_error and the out_of_range of an overflowing number carry a position)
// and tracks the path of each value to name repeated keys.
class Builder {
 public:
  explicit Builder(std::vector<Problem>& problems) : problems_(problems) {}

  json Take() { return std::move(root_); }

  bool null() { return Put(nullptr); }
  bool boolean(bool v) { return Put(v); }
  bool number_integer(json::number_integer_t v) { return Put(v); }
  bool number_unsigned(json::number_unsigned_t v) { return Put(v); }
  bool number_float(json::number_float_t v, const json::string_t&) { return Put(v); }
  bool string(json::string_t& v) { return Put(std::move(v)); }
  bool binary(json::binary_t& v) { return Put(json::binary(std::move(v))); }
  bool start_object(std::size_t) { return Open(json::object()); }
  bool start_array(std::size_t) { return Open(json::array()); }
  bool end_object() { return Close(); }
  bool end_array() { return Close(); }

  bool key(json::string_t& k) {
    Frame& top = stack_.back();
    top.key_path = top.path.empty() ? k : top.path + "." + k;
    if (top.node->contains(k)) {
      problems_.push_back({top.key_path, "repeated key; give each field once"});
    }
    top.slot = &(*top.node)[k];
    return true;
  }

  bool parse_error(std::size_t position, const std::string& token, const json::exception& e) {
    std::string reason = "invalid JSON at byte " + std::to_string(position) + ": ";
    if (e.id == 406) {
      reason += "the number " + token + " does not fit in a double";
    } else {
      reason += WithoutPrefix(e.what());
    }
    problems_.push_back({"", std::move(reason)});
    return false;
  }

 private:
  struct Frame {
    json* node;
    std::string path;
    std::string key_path;  // objects: the path of the current key
    json* slot = nullptr;  // objects: where the current key's value goes
  };

  static std::string WithoutPrefix(std::string_view what) {
    const std::size_t close = what.find("] ");
    return std::string(close == std::string_view::npos ? what : what.substr(close + 2));
  }

  // Where the next value goes, and its path.
  std::pair<json*, std::string> Target(json&& value) {
    if (stack_.empty()) {
      root_ = std::move(value);
      return {&root_, ""};
    }
    Frame& top = stack_.back();
    if (top.node->is_array()) {
      std::string path = top.path + "[" + std::to_string(top.node->size()) + "]";
      top.node->push_back(std::move(value));
      return {&top.node->back(), std::move(path)};
    }
    *top.slot = std::move(value);
    return {top.slot, top.key_path};
  }

  bool Put(json&& value) {
    Target(std::move(value));
    return true;
  }

  bool Open(json&& container) {
    auto [node, path] = Target(std::move(container));
    stack_.push_back({node, std::move(path), "", nullptr});
    return true;
  }

  bool Close() {
    stack_.pop_back();
    return true;
  }

  std::vector<Problem>& problems_;
  json root_;
  std::vector<Frame> stack_;
};

}  // namespace

std::optional<json> ParseJsonText(const std::string& text, std::vector<Problem>& problems) {
  Builder builder(problems);
  bool ok = false;
  try {
    ok = json::sax_parse(text, &builder);
  } catch (const json::exception& e) {
    // The SAX interface reports errors through parse_error; this is for anything it does not.
    problems.push_back({"", std::string("invalid JSON: ") + e.what()});
    return std::nullopt;
  }
  if (!ok) return std::nullopt;
  return builder.Take();
}

}  // namespace gs::spec_internal
