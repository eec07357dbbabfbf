// Geomview OFF reader (ASCII): OFF, COFF, NOFF and CNOFF headers, counts on the header line or
// the next, '#' comments, per-vertex colours (0..255 integers or 0..1 floats) and normals,
// polygons fan-triangulated (a trailing face colour is ignored). One record per line.
#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <limits>
#include <string>
#include <string_view>
#include <vector>

#include "surfelwave/io.h"

namespace surfelwave {
namespace {

inline bool isBlank(char c) { return c == ' ' || c == '\t' || c == '\r' || c == '\v' || c == '\f'; }

struct LineReader {
  const std::string& text;
  std::size_t pos = 0;
  std::size_t line = 0;

  // The next line with something before its '#', without the comment; false at the end.
  bool next(std::string_view& out) {
    while (pos < text.size()) {
      std::size_t nl = text.find('\n', pos);
      if (nl == std::string::npos) nl = text.size();
      const char* s = text.data() + pos;
      const char* e = text.data() + nl;
      pos = nl + 1;
      ++line;
      const char* hash = static_cast<const char*>(std::memchr(s, '#', static_cast<std::size_t>(e - s)));
      if (hash) e = hash;
      while (s < e && isBlank(*s)) ++s;
      while (e > s && isBlank(e[-1])) --e;
      if (s < e) {
        out = std::string_view(s, static_cast<std::size_t>(e - s));
        return true;
      }
    }
    return false;
  }
  std::size_t bytesLeft() const { return pos < text.size() ? text.size() - pos : 0; }
};

struct Tokens {
  const char* p;
  const char* end;
  explicit Tokens(std::string_view s) : p(s.data()), end(s.data() + s.size()) {}
  bool done() {
    while (p < end && isBlank(*p)) ++p;
    return p == end;
  }
  std::string_view next() {
    done();
    const char* s = p;
    while (p < end && !isBlank(*p)) ++p;
    return {s, static_cast<std::size_t>(p - s)};
  }
};

bool parseDouble(std::string_view tok, double& out) {
  const char* s = tok.data();
  const char* e = s + tok.size();
  if (s < e && *s == '+' && s + 1 < e && s[1] != '-') ++s;
  auto [ptr, ec] = std::from_chars(s, e, out);
  if (ec == std::errc::result_out_of_range) {
    out = std::strtod(std::string(s, e).c_str(), nullptr);
    return ptr == e;
  }
  return ec == std::errc() && ptr == e;
}

template <class Int>
bool parseInt(std::string_view tok, Int& out) {
  const char* s = tok.data();
  const char* e = s + tok.size();
  if (s < e && *s == '+') ++s;
  auto [ptr, ec] = std::from_chars(s, e, out);
  return ec == std::errc() && ptr == e && s < e;
}

std::string shortToken(std::string_view t) {
  if (t.size() > 40) return std::string(t.substr(0, 40)) + "...";
  return std::string(t);
}

}  // namespace

Result<Mesh> readOff(const std::string& path, ReadReport* report) {
  if (report) {
    *report = ReadReport{};
    report->format = "off";
  }
  Result<std::string> bytes = readFile(path);
  if (!bytes.ok()) return bytes.status();
  const std::string& text = *bytes;
  if (text.empty()) return Status(ErrorCode::kEmptyFile, path + ": empty file (0 bytes)");

  LineReader reader{text};
  auto at = [&](std::size_t line) { return path + ":" + std::to_string(line) + ": "; };
  std::string_view line;
  if (!reader.next(line)) return Status(ErrorCode::kEmptyFile, path + ": no OFF header (only comments)");

  Tokens header(line);
  const std::string_view keyword = header.next();
  bool has_color = false;
  bool has_normal = false;
  if (keyword == "OFF") {
  } else if (keyword == "COFF") {
    has_color = true;
  } else if (keyword == "NOFF") {
    has_normal = true;
  } else if (keyword == "CNOFF" || keyword == "NCOFF") {
    has_color = has_normal = true;
  } else if (keyword.size() >= 3 && keyword.substr(keyword.size() - 3) == "OFF") {
    return Status(ErrorCode::kUnsupported, at(reader.line) + "OFF variant '" + shortToken(keyword) +
                                               "' is not supported (OFF, COFF, NOFF, CNOFF are)");
  } else {
    return Status(ErrorCode::kBadHeader, at(reader.line) + "expected OFF, COFF, NOFF or CNOFF, found '" +
                                             shortToken(keyword) + "'");
  }
  if (!header.done()) {
    Tokens probe = header;
    if (probe.next() == "BINARY")
      return Status(ErrorCode::kUnsupported, at(reader.line) + "binary OFF is not supported");
  }
  Tokens counts = header;
  if (counts.done()) {
    if (!reader.next(line)) return Status(ErrorCode::kTruncated, path + ": file ends before the vertex/face counts");
    counts = Tokens(line);
  }
  const std::size_t counts_line = reader.line;
  uint64_t nums[3] = {0, 0, 0};
  int n_counts = 0;
  while (!counts.done()) {
    const std::string_view tok = counts.next();
    if (n_counts == 3 || !parseInt(tok, nums[n_counts]))
      return Status(ErrorCode::kBadHeader, at(counts_line) + "bad counts: expected 'V F E', found '" +
                                               shortToken(tok) + "'");
    ++n_counts;
  }
  if (n_counts < 2)
    return Status(ErrorCode::kBadHeader, at(counts_line) + "expected vertex and face counts 'V F E'");
  const uint64_t nv = nums[0];
  const uint64_t nf = nums[1];
  // Each vertex needs at least "0 0 0\n" (plus 3 per extra number), each face at least "0\n".
  const uint64_t vertex_bytes = 6 + (has_color ? 6 : 0) + (has_normal ? 6 : 0);
  const uint64_t left = reader.bytesLeft();
  if (nv > std::numeric_limits<uint32_t>::max() || nf > std::numeric_limits<uint32_t>::max() ||
      nv * vertex_bytes + nf * 2 > left + 2)
    return Status(ErrorCode::kCountTooLarge, at(counts_line) + std::to_string(nv) + " vertices and " +
                                                 std::to_string(nf) + " faces cannot fit in the " +
                                                 std::to_string(left) + " bytes that follow");
  if (nv == 0) return Status(ErrorCode::kEmptyFile, at(counts_line) + "the file declares 0 vertices");

  Mesh mesh;
  std::vector<Eigen::Vector3d>& position = mesh.vertices.position;
  position.reserve(nv);
  if (has_normal) mesh.vertices.normal.reserve(nv);
  if (has_color) mesh.vertices.color.reserve(nv);
  bool fractional_colors = false;
  float max_color = 0.f;
  std::size_t lines_with_extra = 0;

  for (uint64_t i = 0; i < nv; ++i) {
    if (!reader.next(line))
      return Status(ErrorCode::kTruncated, path + ": file ends after " + std::to_string(i) + " of " +
                                               std::to_string(nv) + " vertices (line " +
                                               std::to_string(reader.line) + ")");
    Tokens t(line);
    const int wanted = 3 + (has_normal ? 3 : 0);
    double v[6];
    for (int k = 0; k < wanted; ++k) {
      if (t.done())
        return Status(ErrorCode::kBadToken, at(reader.line) + "vertex " + std::to_string(i) + " has " +
                                                std::to_string(k) + " numbers, expected " +
                                                std::to_string(wanted + (has_color ? 3 : 0)));
      const std::string_view tok = t.next();
      if (!parseDouble(tok, v[k]))
        return Status(ErrorCode::kBadToken, at(reader.line) + "vertex " + std::to_string(i) + ": '" +
                                                shortToken(tok) + "' is not a number");
      if (!std::isfinite(v[k]))
        return Status(ErrorCode::kNonFinite, at(reader.line) + "vertex " + std::to_string(i) + " has '" +
                                                 shortToken(tok) + "'");
    }
    position.emplace_back(v[0], v[1], v[2]);
    if (has_normal) {
      Eigen::Vector3d nrm(v[3], v[4], v[5]);
      const double len = nrm.norm();
      if (len > 0) nrm /= len;
      mesh.vertices.normal.push_back(nrm);
    }
    if (has_color) {
      double rgba[4];
      int k = 0;
      for (; k < 4 && !t.done(); ++k) {
        const std::string_view tok = t.next();
        if (!parseDouble(tok, rgba[k]) || !std::isfinite(rgba[k]))
          return Status(ErrorCode::kBadToken, at(reader.line) + "vertex " + std::to_string(i) + " colour: '" +
                                                  shortToken(tok) + "' is not a number");
        if (tok.find_first_of(".eE") != std::string_view::npos) fractional_colors = true;
      }
      if (k < 3)
        return Status(ErrorCode::kBadToken, at(reader.line) + "vertex " + std::to_string(i) + " has " +
                                                std::to_string(k) + " colour components, expected 3 or 4");
      const Eigen::Vector3f rgb(static_cast<float>(rgba[0]), static_cast<float>(rgba[1]),
                                static_cast<float>(rgba[2]));
      max_color = std::max(max_color, rgb.maxCoeff());
      mesh.vertices.color.push_back(rgb);
    }
    if (!t.done()) ++lines_with_extra;
  }
  if (has_color) {
    const float scale = (fractional_colors && max_color <= 1.f) ? 1.f : 1.f / 255.f;
    for (Eigen::Vector3f& c : mesh.vertices.color) c = (c * scale).cwiseMax(0.f).cwiseMin(1.f);
  }

  mesh.triangles.reserve(nf);
  std::size_t degenerate = 0;
  std::vector<uint32_t> corners;
  for (uint64_t f = 0; f < nf; ++f) {
    if (!reader.next(line))
      return Status(ErrorCode::kTruncated, path + ": file ends after " + std::to_string(f) + " of " +
                                               std::to_string(nf) + " faces (line " + std::to_string(reader.line) +
                                               ")");
    Tokens t(line);
    const std::string_view count_tok = t.next();
    uint32_t n = 0;
    if (!parseInt(count_tok, n))
      return Status(ErrorCode::kBadToken, at(reader.line) + "face " + std::to_string(f) + ": '" +
                                              shortToken(count_tok) + "' is not a corner count");
    corners.clear();
    for (uint32_t k = 0; k < n; ++k) {
      if (t.done())
        return Status(ErrorCode::kBadToken, at(reader.line) + "face " + std::to_string(f) + " has " +
                                                std::to_string(k) + " of its " + std::to_string(n) + " indices");
      const std::string_view tok = t.next();
      int64_t index = 0;
      if (!parseInt(tok, index))
        return Status(ErrorCode::kBadToken, at(reader.line) + "face " + std::to_string(f) + ": '" +
                                                shortToken(tok) + "' is not a vertex index");
      if (index < 0 || static_cast<uint64_t>(index) >= nv)
        return Status(ErrorCode::kIndexOutOfRange, at(reader.line) + "face " + std::to_string(f) +
                                                       ": vertex index " + std::to_string(index) +
                                                       " is out of range (" + std::to_string(nv) + " vertices)");
      corners.push_back(static_cast<uint32_t>(index));
    }
    if (n < 3) {
      ++degenerate;
      continue;
    }
    for (uint32_t k = 1; k + 1 < n; ++k) mesh.triangles.push_back({corners[0], corners[k], corners[k + 1]});
  }

  if (report) {
    report->vertex_records = nv;
    report->faces_read = nf;
    report->triangles = mesh.triangles.size();
    if (lines_with_extra > 0)
      report->warnings.push_back(std::to_string(lines_with_extra) + " vertex lines have extra numbers (ignored)");
    if (degenerate > 0)
      report->warnings.push_back(std::to_string(degenerate) + " faces with fewer than 3 corners skipped");
  }
  return mesh;
}

}  // namespace surfelwave
