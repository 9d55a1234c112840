// Errors as values at module boundaries, for the engine and the scheduler alike.
//
// A Status is either ok or carries a code and a human-readable message that names what failed
// and why. Result<T> holds a value or a non-ok Status. Neither throws.
#pragma once

#include <optional>
#include <string>
#include <utility>

namespace base {

enum class StatusCode {
  kOk = 0,
  kInvalidArgument,  // bad input: the message names the field and the reason
  kNotFound,
  kAlreadyExists,
  kCorruption,  // a file failed its checksum or structural checks
  kIOError,
  kFailedPrecondition,
  kResourceExhausted,  // a step cap was hit, a limit exceeded
  kAborted,            // cancelled or interrupted on request
  kInternal,           // NaN, blow-up, an invariant broken
};

class [[nodiscard]] Status {
 public:
  Status() = default;
  Status(StatusCode code, std::string message) : code_(code), message_(std::move(message)) {}

  static Status Ok() { return {}; }
  static Status InvalidArgument(std::string m) {
    return {StatusCode::kInvalidArgument, std::move(m)};
  }
  static Status NotFound(std::string m) { return {StatusCode::kNotFound, std::move(m)}; }
  static Status AlreadyExists(std::string m) { return {StatusCode::kAlreadyExists, std::move(m)}; }
  static Status Corruption(std::string m) { return {StatusCode::kCorruption, std::move(m)}; }
  static Status IOError(std::string m) { return {StatusCode::kIOError, std::move(m)}; }
  static Status FailedPrecondition(std::string m) {
    return {StatusCode::kFailedPrecondition, std::move(m)};
  }
  static Status ResourceExhausted(std::string m) {
    return {StatusCode::kResourceExhausted, std::move(m)};
  }
  static Status Aborted(std::string m) { return {StatusCode::kAborted, std::move(m)}; }
  static Status Internal(std::string m) { return {StatusCode::kInternal, std::move(m)}; }

  bool ok() const { return code_ == StatusCode::kOk; }
  StatusCode code() const { return code_; }
  const std::string& message() const { return message_; }
  std::string ToString() const;

 private:
  StatusCode code_ = StatusCode::kOk;
  std::string message_;
};

const char* StatusCodeName(StatusCode code);
// The code StatusCodeName gives that name; nullopt for any other text.
std::optional<StatusCode> StatusCodeFromName(const std::string& name);

template <class T>
class [[nodiscard]] Result {
 public:
  Result(T value) : value_(std::move(value)) {}          // NOLINT: implicit by design
  Result(Status status) : status_(std::move(status)) {}  // NOLINT: implicit by design

  bool ok() const { return status_.ok(); }
  const Status& status() const { return status_; }
  T& value() & { return *value_; }
  const T& value() const& { return *value_; }
  T&& value() && { return std::move(*value_); }
  T* operator->() { return &*value_; }
  const T* operator->() const { return &*value_; }
  T& operator*() & { return *value_; }
  const T& operator*() const& { return *value_; }

 private:
  Status status_;
  std::optional<T> value_;
};

}  // namespace base

#define GS_RETURN_IF_ERROR(expr)             \
  do {                                       \
    ::base::Status _gs_status = (expr);      \
    if (!_gs_status.ok()) return _gs_status; \
  } while (0)
