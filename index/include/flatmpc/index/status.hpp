// Call errors, kept apart from solver outcomes (see qp_solver.hpp).
//
// A function that can fail because of its input (a file, a configuration, a
// client's request) returns Result<T>: either a value or an Error with a
// machine-readable code and one human-readable line. Nothing here throws.
#pragma once

#include <string>
#include <utility>
#include <variant>

namespace flatmpc::index {

enum class ErrorCode {
  kInvalidArgument,  // a caller passed something out of contract
  kBadConfig,        // a configuration file or object is malformed or invalid
  kIo,               // a file could not be opened, read or written
  kCorrupt,          // a file was read but its content is not acceptable
  kUnsupported,      // a valid request for something not available
};

const char* to_string(ErrorCode code);

struct Error {
  ErrorCode code = ErrorCode::kInvalidArgument;
  std::string message;  // one line, no trailing newline
};

template <typename T>
class Result {
 public:
  Result(T value) : data_(std::move(value)) {}      // NOLINT: implicit on purpose
  Result(Error error) : data_(std::move(error)) {}  // NOLINT

  bool ok() const { return std::holds_alternative<T>(data_); }
  explicit operator bool() const { return ok(); }

  // Preconditions: ok() for value(), !ok() for error().
  const T& value() const& { return std::get<T>(data_); }
  T& value() & { return std::get<T>(data_); }
  T&& value() && { return std::get<T>(std::move(data_)); }
  const Error& error() const { return std::get<Error>(data_); }

 private:
  std::variant<T, Error> data_;
};

// For calls that return nothing but may fail.
struct Ok {};
using Status = Result<Ok>;

inline Error make_error(ErrorCode code, std::string message) {
  return Error{code, std::move(message)};
}

}  // namespace flatmpc::index
