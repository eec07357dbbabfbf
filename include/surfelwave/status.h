// Status and Result<T>: how the library reports failure. Nothing is thrown across the API.
// Error codes are stable numbers: a code once released keeps its meaning.
#pragma once

#include <cassert>
#include <optional>
#include <string>
#include <utility>

namespace surfelwave {

enum class ErrorCode : int {
  kOk = 0,
  // 1xx: the file system.
  kFileNotFound = 100,
  kFileRead = 101,
  kFileWrite = 102,
  // 2xx: bytes that do not parse.
  kUnknownFormat = 200,     // extension or magic not recognised
  kEmptyFile = 201,         // zero bytes, or a header with no data
  kTruncated = 202,         // the data ends before the header says it should
  kBadHeader = 203,         // a header line that is malformed or unknown
  kBadToken = 204,          // a token that is not the number its property needs
  kNonFinite = 205,         // NaN or Inf where a finite value is required
  kIndexOutOfRange = 206,   // a face or list index that names no vertex
  kCountTooLarge = 207,     // a count larger than the file can hold
  kUnsupported = 208,       // valid but not supported (e.g. a texture format)
  kMissingProperty = 209,   // a required property is absent (e.g. no x y z)
  // 3xx: the caller asked for something impossible.
  kInvalidArgument = 300,
  // 4xx: the surface is not what the method needs.
  kDisconnected = 400,      // the surfels fall apart into several pieces
  kNotGenusZero = 401,      // a handle or tunnel (or a map that cannot be made fold-free)
  // 5xx: compressed streams.
  kCorruptStream = 500,     // a checksum mismatch or a value no encoder writes
  kNewerVersion = 501,      // written by a newer major version of the format
  kStreamMismatch = 502,    // a stream made for another tree, grid or channel count
};

// A short stable identifier for a code, e.g. "truncated".
const char* errorCodeName(ErrorCode code);

class [[nodiscard]] Status {
 public:
  Status() = default;  // ok
  Status(ErrorCode code, std::string message) : code_(code), message_(std::move(message)) {}

  static Status okStatus() { return Status(); }

  bool ok() const { return code_ == ErrorCode::kOk; }
  ErrorCode code() const { return code_; }
  const std::string& message() const { return message_; }
  // "error 202 (truncated): <message>"
  std::string toString() const;

 private:
  ErrorCode code_ = ErrorCode::kOk;
  std::string message_;
};

template <class T>
class [[nodiscard]] Result {
 public:
  Result(T value) : value_(std::move(value)) {}  // NOLINT: implicit by design
  Result(Status status) : status_(std::move(status)) { assert(!status_.ok()); }  // NOLINT

  bool ok() const { return status_.ok(); }
  const Status& status() const { return status_; }

  T& value() & { assert(ok()); return *value_; }
  const T& value() const& { assert(ok()); return *value_; }
  T&& value() && { assert(ok()); return std::move(*value_); }
  T* operator->() { return &value(); }
  const T* operator->() const { return &value(); }
  T& operator*() & { return value(); }
  const T& operator*() const& { return value(); }

 private:
  Status status_;
  std::optional<T> value_;
};

}  // namespace surfelwave
