#include "surfelwave/status.h"

namespace surfelwave {

const char* errorCodeName(ErrorCode code) {
  switch (code) {
    case ErrorCode::kOk: return "ok";
    case ErrorCode::kFileNotFound: return "file_not_found";
    case ErrorCode::kFileRead: return "file_read";
    case ErrorCode::kFileWrite: return "file_write";
    case ErrorCode::kUnknownFormat: return "unknown_format";
    case ErrorCode::kEmptyFile: return "empty_file";
    case ErrorCode::kTruncated: return "truncated";
    case ErrorCode::kBadHeader: return "bad_header";
    case ErrorCode::kBadToken: return "bad_token";
    case ErrorCode::kNonFinite: return "non_finite";
    case ErrorCode::kIndexOutOfRange: return "index_out_of_range";
    case ErrorCode::kCountTooLarge: return "count_too_large";
    case ErrorCode::kUnsupported: return "unsupported";
    case ErrorCode::kMissingProperty: return "missing_property";
    case ErrorCode::kInvalidArgument: return "invalid_argument";
    case ErrorCode::kDisconnected: return "disconnected";
    case ErrorCode::kNotGenusZero: return "not_genus_0";
    case ErrorCode::kCorruptStream: return "corrupt_stream";
    case ErrorCode::kNewerVersion: return "newer_version";
    case ErrorCode::kStreamMismatch: return "stream_mismatch";
  }
  return "unknown";
}

std::string Status::toString() const {
  if (ok()) return "ok";
  return "error " + std::to_string(static_cast<int>(code_)) + " (" + errorCodeName(code_) + "): " + message_;
}

}  // namespace surfelwave
