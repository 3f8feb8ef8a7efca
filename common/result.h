// Result<T>: a value or an error message, for paths where exceptions are not used.
//
//   Result<PostureSet> r = ReadPostureCsv(path);
//   if (!r) return Error(r.error());     // the message names file, line, column
//   use(*r);
#pragma once

#include <optional>
#include <string>
#include <utility>

namespace tensorcal {

struct Error {
  std::string message;
  explicit Error(std::string m) : message(std::move(m)) {}
};

template <typename T>
class [[nodiscard]] Result {
 public:
  Result(T value) : value_(std::move(value)) {}      // NOLINT: implicit by design
  Result(Error e) : error_(std::move(e.message)) {}  // NOLINT
  explicit operator bool() const { return value_.has_value(); }
  bool ok() const { return value_.has_value(); }
  T& operator*() { return *value_; }
  const T& operator*() const { return *value_; }
  T* operator->() { return &*value_; }
  const T* operator->() const { return &*value_; }
  T& value() { return *value_; }
  const std::string& error() const { return error_; }

 private:
  std::optional<T> value_;
  std::string error_;
};

// A Result without a value: ok or an error.
class [[nodiscard]] Status {
 public:
  Status() = default;
  Status(Error e) : error_(std::move(e.message)), ok_(false) {}  // NOLINT
  static Status Ok() { return {}; }
  explicit operator bool() const { return ok_; }
  bool ok() const { return ok_; }
  const std::string& error() const { return error_; }

 private:
  std::string error_;
  bool ok_ = true;
};

}  // namespace tensorcal
