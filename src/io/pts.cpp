// Expe binary point set reader (.pts, "[Expe/PointSet/Binary/0.1]", as written by Expe and read
// by MeshLab): a text header of "property NAME BYTES" lines, "nofpoints N" and "data", then N
// little-endian records with the properties in header order.
#include <bit>
#include <charconv>
#include <cmath>
#include <cstring>
#include <limits>
#include <string>
#include <string_view>
#include <vector>

#include "surfelwave/io.h"
#include "util/little_endian.h"

namespace surfelwave {
namespace {

enum class PtsField { kPosition, kRadius, kNormal, kColorRgba, kColorRgb, kSkip };

struct PtsProperty {
  std::string name;
  PtsField field;
  std::size_t bytes;
  std::size_t offset;  // within the record
};

inline bool isBlank(char c) { return c == ' ' || c == '\t' || c == '\r' || c == '\v' || c == '\f'; }

std::string_view trim(std::string_view s) {
  while (!s.empty() && isBlank(s.front())) s.remove_prefix(1);
  while (!s.empty() && isBlank(s.back())) s.remove_suffix(1);
  return s;
}

std::string_view nextWord(std::string_view& s) {
  s = trim(s);
  std::size_t n = 0;
  while (n < s.size() && !isBlank(s[n])) ++n;
  std::string_view word = s.substr(0, n);
  s.remove_prefix(n);
  return word;
}

bool parseCount(std::string_view tok, uint64_t& out) {
  auto [ptr, ec] = std::from_chars(tok.data(), tok.data() + tok.size(), out);
  return !tok.empty() && ec == std::errc() && ptr == tok.data() + tok.size();
}

std::string shortText(std::string_view t) {
  std::string out;
  for (char c : t.substr(0, 40)) out.push_back(static_cast<unsigned char>(c) < 32 ? '?' : c);
  if (t.size() > 40) out += "...";
  return out;
}

inline float loadFloat(const uint8_t* p) {
  return std::bit_cast<float>(loadU32(p));
}

}  // namespace

Result<Mesh> readPts(const std::string& path, ReadReport* report) {
  if (report) {
    *report = ReadReport{};
    report->format = "pts";
  }
  Result<std::string> bytes = readFile(path);
  if (!bytes.ok()) return bytes.status();
  const std::string& text = *bytes;
  if (text.empty()) return Status(ErrorCode::kEmptyFile, path + ": empty file (0 bytes)");

  std::vector<PtsProperty> properties;
  std::size_t record_size = 0;
  uint64_t count = 0;
  bool has_count = false;
  bool has_data = false;
  std::vector<std::string> warnings;
  std::size_t pos = 0;
  std::size_t line_no = 0;
  auto at = [&](std::size_t line) { return path + ":" + std::to_string(line) + ": "; };

  while (pos < text.size() && !has_data) {
    std::size_t nl = text.find('\n', pos);
    if (nl == std::string::npos) nl = text.size();
    std::string_view line = trim(std::string_view(text).substr(pos, nl - pos));
    pos = nl + 1;
    ++line_no;
    if (line_no == 1) {
      if (line.substr(0, 22) != "[Expe/PointSet/Binary/")
        return Status(ErrorCode::kBadHeader, at(1) + "not an Expe binary point set (expected "
                                                     "'[Expe/PointSet/Binary/0.1]', found '" +
                                                     shortText(line) + "')");
      if (line != "[Expe/PointSet/Binary/0.1]") warnings.push_back("unknown version " + std::string(line));
      continue;
    }
    if (line.empty()) continue;
    std::string_view rest = line;
    const std::string_view keyword = nextWord(rest);
    if (keyword == "property") {
      const std::string name(nextWord(rest));
      const std::string_view size_tok = nextWord(rest);
      uint64_t size = 0;
      if (name.empty() || !parseCount(size_tok, size) || size == 0 || size > 65536 || !trim(rest).empty())
        return Status(ErrorCode::kBadHeader, at(line_no) + "bad property line '" + shortText(line) +
                                                 "' (expected 'property NAME BYTES')");
      for (const PtsProperty& p : properties)
        if (p.name == name) return Status(ErrorCode::kBadHeader, at(line_no) + "property '" + name + "' repeated");
      PtsField field = PtsField::kSkip;
      auto expect = [&](std::size_t wanted) {
        return size == wanted ? Status()
                              : Status(ErrorCode::kUnsupported, at(line_no) + "property '" + name + "' has " +
                                                                    std::to_string(size) + " bytes, expected " +
                                                                    std::to_string(wanted));
      };
      Status st;
      if (name == "position") {
        field = PtsField::kPosition;
        st = expect(12);
      } else if (name == "normal") {
        field = PtsField::kNormal;
        st = expect(12);
      } else if (name == "radius") {
        field = PtsField::kRadius;
        st = expect(4);
      } else if (name == "color") {
        field = size == 3 ? PtsField::kColorRgb : PtsField::kColorRgba;
        if (size != 3) st = expect(4);
      }
      if (!st.ok()) return st;
      properties.push_back({name, field, static_cast<std::size_t>(size), record_size});
      record_size += size;
    } else if (keyword == "nofpoints") {
      if (!parseCount(nextWord(rest), count) || !trim(rest).empty())
        return Status(ErrorCode::kBadHeader, at(line_no) + "bad point count line '" + shortText(line) + "'");
      has_count = true;
    } else if (keyword == "data") {
      has_data = true;
    } else {
      return Status(ErrorCode::kBadHeader, at(line_no) + "unknown header line '" + shortText(line) + "'");
    }
  }
  if (!has_data) return Status(ErrorCode::kTruncated, path + ": header has no 'data' line");
  if (!has_count) return Status(ErrorCode::kBadHeader, path + ": header has no 'nofpoints' line");
  bool has_position = false;
  for (const PtsProperty& p : properties) has_position |= p.field == PtsField::kPosition;
  if (!has_position) return Status(ErrorCode::kMissingProperty, path + ": no 'position' property");

  const std::size_t data_offset = std::min(pos, text.size());
  const std::size_t left = text.size() - data_offset;
  if (count > std::numeric_limits<uint32_t>::max())
    return Status(ErrorCode::kCountTooLarge, path + ": nofpoints " + std::to_string(count) +
                                                 " is larger than 2^32-1");
  if (count > left / record_size)
    return Status(ErrorCode::kTruncated,
                  path + ": " + std::to_string(count) + " points of " + std::to_string(record_size) +
                      " bytes need " + std::to_string(count * record_size) + " bytes from offset " +
                      std::to_string(data_offset) + ", but the file ends at byte " + std::to_string(text.size()) +
                      " (" + std::to_string(left / record_size) + " complete records)");
  if (count == 0) return Status(ErrorCode::kEmptyFile, path + ": nofpoints is 0");
  if (left > count * record_size)
    warnings.push_back(std::to_string(left - count * record_size) + " bytes after the last point ignored");

  Mesh mesh;
  SurfelSet& s = mesh.vertices;
  const std::size_t n = static_cast<std::size_t>(count);
  s.position.resize(n);
  for (const PtsProperty& p : properties) {
    if (p.field == PtsField::kNormal) s.normal.resize(n);
    if (p.field == PtsField::kRadius) s.radius.resize(n);
    if (p.field == PtsField::kColorRgb || p.field == PtsField::kColorRgba) s.color.resize(n);
  }
  const uint8_t* base = reinterpret_cast<const uint8_t*>(text.data()) + data_offset;
  for (std::size_t i = 0; i < n; ++i) {
    const uint8_t* rec = base + i * record_size;
    for (const PtsProperty& p : properties) {
      const uint8_t* q = rec + p.offset;
      switch (p.field) {
        case PtsField::kPosition:
        case PtsField::kNormal: {
          const Eigen::Vector3d v(loadFloat(q), loadFloat(q + 4), loadFloat(q + 8));
          if (!v.allFinite())
            return Status(ErrorCode::kNonFinite, path + ": point " + std::to_string(i) + " (byte offset " +
                                                     std::to_string(data_offset + i * record_size + p.offset) +
                                                     ") has a non-finite " + p.name);
          (p.field == PtsField::kPosition ? s.position : s.normal)[i] = v;
          break;
        }
        case PtsField::kRadius: {
          const double r = loadFloat(q);
          if (!std::isfinite(r))
            return Status(ErrorCode::kNonFinite, path + ": point " + std::to_string(i) + " (byte offset " +
                                                     std::to_string(data_offset + i * record_size + p.offset) +
                                                     ") has a non-finite radius");
          s.radius[i] = r;
          break;
        }
        case PtsField::kColorRgb:
        case PtsField::kColorRgba:
          s.color[i] = Eigen::Vector3f(q[0], q[1], q[2]) / 255.f;
          break;
        case PtsField::kSkip: break;
      }
    }
  }

  if (report) {
    report->vertex_records = n;
    for (const PtsProperty& p : properties) {
      if (p.field == PtsField::kSkip) report->ignored_properties.push_back(p.name);
      if (p.field == PtsField::kColorRgba) report->ignored_properties.push_back("color.alpha");
    }
    report->warnings = std::move(warnings);
  }
  return mesh;
}

}  // namespace surfelwave
