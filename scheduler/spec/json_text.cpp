#include "spec/json_text.h"

#include <algorithm>
#include <cstddef>
#include <string>
#include <utility>

#include "base/text.h"
#include "spec/checks.h"

namespace gs::spec_internal {
namespace {

using nlohmann::json;

constexpr std::size_t kMaxTokenShown = 40;

std::string WithoutPrefix(std::string_view what) {
  const std::size_t close = what.find("] ");
  return std::string(close == std::string_view::npos ? what : what.substr(close + 2));
}

// The library's message quotes the token read so far ("last read: '...'"): raw input, as long
// as the token and possibly not UTF-8. Only its end, where the error is, is kept, escaped.
std::string SafeLibraryMessage(const json::exception& e) {
  std::string message = WithoutPrefix(e.what());
  constexpr std::string_view kLastRead = "; last read: '";
  const std::size_t at = message.find(kLastRead);
  if (at == std::string::npos)
    return IsUtf8(message) ? base::CutToChars(message, 400) : "syntax error";
  // The token ends at the last "'; expected ..." (the library's), or at the closing quote.
  const std::size_t from = at + kLastRead.size();
  std::size_t end = message.rfind("'; expected");
  if (end == std::string::npos || end < from)
    end = message.ends_with('\'') ? message.size() - 1 : message.size();
  std::string_view token = std::string_view(message).substr(from, end - from);
  const std::string tail = message.substr(std::min(message.size(), end + 1));
  std::string shown;
  if (token.size() > kMaxTokenShown) {
    // Back up to a character boundary so that the excerpt does not start mid-character.
    std::size_t start = token.size() - kMaxTokenShown;
    while (start > 0 && (static_cast<unsigned char>(token[start]) & 0xC0) == 0x80) --start;
    token = token.substr(start);
    shown = "…";
  }
  shown += Quote(token, kMaxTokenShown + 4);
  std::string head = message.substr(0, at);
  if (!IsUtf8(head)) head = "syntax error";  // never expected: the library writes ASCII
  return head + "; last read: " + shown + (IsUtf8(tail) ? base::CutToChars(tail, 200) : "");
}

// Builds the document like nlohmann's own DOM parser, but records errors instead of throwing
// (so that both parse_error and the out_of_range of an overflowing number carry a position),
// refuses deep nesting, and tracks the path of each value to name repeated keys and errors.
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
    top.key_path = Member(top.path, k);
    top.awaiting_value = true;
    if (top.node->contains(k)) {
      problems_.push_back(
          {base::CutToChars(top.key_path, kMaxFieldShown), "repeated key; give each field once"});
    }
    top.slot = &(*top.node)[k];
    return true;
  }

  bool parse_error(std::size_t position, const std::string& token, const json::exception& e) {
    std::string reason;
    if (e.id == 406) {
      reason = "invalid JSON at byte " + std::to_string(position) + ": the number " +
               base::CutToChars(token, kMaxTokenShown) + " does not fit in a double";
    } else if (std::string_view(e.what()).find("ill-formed UTF-8") != std::string_view::npos) {
      reason = "invalid UTF-8 at byte " + std::to_string(position) +
               ": a string holds bytes that are not UTF-8 (the document must be UTF-8 text)";
    } else {
      reason = "invalid JSON at byte " + std::to_string(position) + ": " + SafeLibraryMessage(e);
    }
    problems_.push_back({base::CutToChars(CurrentPath(), kMaxFieldShown), std::move(reason)});
    return false;
  }

 private:
  struct Frame {
    json* node;
    std::string path;
    std::string key_path;         // objects: the path of the current key
    json* slot = nullptr;         // objects: where the current key's value goes
    bool awaiting_value = false;  // objects: a key was read, its value not yet
  };

  // The path of the value being read (or of the object whose key is being read).
  std::string CurrentPath() const {
    if (stack_.empty()) return "";
    const Frame& top = stack_.back();
    if (top.node->is_array()) return Element(top.path, top.node->size());
    return top.awaiting_value ? top.key_path : top.path;
  }

  // Where the next value goes, and its path.
  std::pair<json*, std::string> Target(json&& value) {
    if (stack_.empty()) {
      root_ = std::move(value);
      return {&root_, ""};
    }
    Frame& top = stack_.back();
    if (top.node->is_array()) {
      std::string path = Element(top.path, top.node->size());
      top.node->push_back(std::move(value));
      return {&top.node->back(), std::move(path)};
    }
    *top.slot = std::move(value);
    top.awaiting_value = false;
    return {top.slot, top.key_path};
  }

  bool Put(json&& value) {
    Target(std::move(value));
    return true;
  }

  bool Open(json&& container) {
    if (stack_.size() >= kMaxJsonDepth) {
      problems_.push_back({base::CutToChars(CurrentPath(), kMaxFieldShown),
                           "nesting deeper than " + std::to_string(kMaxJsonDepth) +
                               " levels of arrays and objects (a spec has at most 4)"});
      return false;
    }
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

std::optional<json> ParseJsonText(std::string_view text, std::vector<Problem>& problems) {
  Builder builder(problems);
  bool ok = false;
  try {
    ok = json::sax_parse(text, &builder);
  } catch (const json::exception& e) {
    // The SAX interface reports errors through parse_error; this is for anything it does not.
    problems.push_back({"", "invalid JSON: " + SafeLibraryMessage(e)});
    return std::nullopt;
  }
  if (!ok) return std::nullopt;
  return builder.Take();
}

}  // namespace gs::spec_internal

namespace gs {

std::optional<nlohmann::json> ReadJsonText(std::string_view text, std::vector<Problem>& problems) {
  return spec_internal::ParseJsonText(text, problems);
}

}  // namespace gs
