#include <cctype>
#include <cerrno>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <random>
#include <unistd.h>

#include "surfelwave/io.h"

namespace surfelwave {

std::string lowerCaseExtension(const std::string& path) {
  std::string ext = std::filesystem::path(path).extension().string();
  for (char& ch : ext) ch = static_cast<char>(std::tolower(static_cast<unsigned char>(ch)));
  return ext;
}

Result<std::string> readFile(const std::string& path) {
  std::error_code ec;
  if (!std::filesystem::exists(path, ec)) return Status(ErrorCode::kFileNotFound, path + ": no such file");
  if (std::filesystem::is_directory(path, ec)) return Status(ErrorCode::kFileRead, path + ": is a directory");
  FILE* f = std::fopen(path.c_str(), "rb");
  if (!f) return Status(ErrorCode::kFileRead, path + ": cannot open: " + std::strerror(errno));
  std::string bytes;
  const auto size = std::filesystem::file_size(path, ec);
  if (!ec) bytes.resize(size);
  const std::size_t got = ec ? 0 : std::fread(bytes.data(), 1, bytes.size(), f);
  // A file that is not a regular file, or that changed size while read, is read to its end.
  if (ec || got != bytes.size()) {
    bytes.resize(got);
    char chunk[65536];
    for (std::size_t n; (n = std::fread(chunk, 1, sizeof chunk, f)) > 0;) bytes.append(chunk, n);
  }
  const bool failed = std::ferror(f) != 0;
  std::fclose(f);
  if (failed) return Status(ErrorCode::kFileRead, path + ": read failed");
  return bytes;
}

Status writeFileAtomic(const std::string& path, const std::string& bytes) {
  namespace fs = std::filesystem;
  const fs::path target(path);
  // Unique per process so concurrent writers of the same target never share a temporary.
  const std::string tmp = (target.parent_path() / ("." + target.filename().string() + ".tmp" +
                                                   std::to_string(::getpid())))
                              .string();
  FILE* f = std::fopen(tmp.c_str(), "wb");
  if (!f) return Status(ErrorCode::kFileWrite, path + ": cannot create " + tmp + ": " + std::strerror(errno));
  const bool written = std::fwrite(bytes.data(), 1, bytes.size(), f) == bytes.size();
  const bool flushed = std::fflush(f) == 0;
  const bool closed = std::fclose(f) == 0;
  if (!written || !flushed || !closed) {
    std::remove(tmp.c_str());
    return Status(ErrorCode::kFileWrite, path + ": write failed: " + std::strerror(errno));
  }
  std::error_code ec;
  fs::rename(tmp, target, ec);
  if (ec) {
    std::remove(tmp.c_str());
    return Status(ErrorCode::kFileWrite, path + ": cannot rename temporary file: " + ec.message());
  }
  return Status();
}

}  // namespace surfelwave
