// PLY reader and writer: ascii and binary little/big endian 1.0, every PLY scalar type.
// Reading maps the vertex property aliases (nx/normal_x, red/r/diffuse_red, radius/scale) onto a
// SurfelSet and keeps every other scalar as an extra property in its on-disk type; faces are
// fan-triangulated, tristrips split with alternating winding; other elements are parsed and skipped.
// Every count is checked against the size of the input before anything is sized from it.

#include <algorithm>
#include <array>
#include <bit>
#include <charconv>
#include <cmath>
#include <cstring>
#include <limits>
#include <optional>
#include <string_view>
#include <unordered_set>

#include "surfelwave/io.h"

namespace surfelwave {
namespace {

static_assert(sizeof(Eigen::Vector3d) == 3 * sizeof(double) && sizeof(Eigen::Vector3f) == 3 * sizeof(float));

enum class PlyFormat { kAscii, kBinaryLittleEndian, kBinaryBigEndian };

struct PlyProperty {
  std::string name;
  ScalarType type = ScalarType::kFloat32;  // the value type; of a list, the index type
  ScalarType count_type = ScalarType::kUInt8;
  bool is_list = false;
};

struct PlyElement {
  std::string name;
  uint64_t count = 0;
  std::size_t line = 0;
  std::vector<PlyProperty> properties;
};

struct PlyHeader {
  PlyFormat format = PlyFormat::kAscii;
  std::vector<PlyElement> elements;
  std::size_t data_offset = 0;
  std::size_t data_line = 1;  // line number of the first data byte
};

bool isFloatType(ScalarType t) { return t == ScalarType::kFloat32 || t == ScalarType::kFloat64; }

std::optional<ScalarType> parseTypeName(std::string_view s) {
  struct Entry {
    std::string_view name;
    ScalarType type;
  };
  static constexpr Entry kTypes[] = {
      {"char", ScalarType::kInt8},     {"int8", ScalarType::kInt8},       {"uchar", ScalarType::kUInt8},
      {"uint8", ScalarType::kUInt8},   {"short", ScalarType::kInt16},     {"int16", ScalarType::kInt16},
      {"ushort", ScalarType::kUInt16}, {"uint16", ScalarType::kUInt16},   {"int", ScalarType::kInt32},
      {"int32", ScalarType::kInt32},   {"uint", ScalarType::kUInt32},     {"uint32", ScalarType::kUInt32},
      {"float", ScalarType::kFloat32}, {"float32", ScalarType::kFloat32}, {"double", ScalarType::kFloat64},
      {"float64", ScalarType::kFloat64}};
  for (const Entry& e : kTypes)
    if (s == e.name) return e.type;
  return std::nullopt;
}

double integerMin(ScalarType t) {
  switch (t) {
    case ScalarType::kInt8: return -128.0;
    case ScalarType::kInt16: return -32768.0;
    case ScalarType::kInt32: return -2147483648.0;
    default: return 0.0;
  }
}

double integerMax(ScalarType t) {
  switch (t) {
    case ScalarType::kInt8: return 127.0;
    case ScalarType::kUInt8: return 255.0;
    case ScalarType::kInt16: return 32767.0;
    case ScalarType::kUInt16: return 65535.0;
    case ScalarType::kInt32: return 2147483647.0;
    case ScalarType::kUInt32: return 4294967295.0;
    default: return 0.0;
  }
}

// Out-of-range values become infinities instead of undefined behaviour.
float toFloat(double v) {
  constexpr double kMax = std::numeric_limits<float>::max();
  if (v > kMax) return std::numeric_limits<float>::infinity();
  if (v < -kMax) return -std::numeric_limits<float>::infinity();
  return static_cast<float>(v);
}

bool isWhitespace(char c) { return c == ' ' || c == '\t' || c == '\n' || c == '\r' || c == '\v' || c == '\f'; }

std::string_view trimRight(std::string_view s) {
  while (!s.empty() && isWhitespace(s.back())) s.remove_suffix(1);
  return s;
}

std::vector<std::string_view> splitWords(std::string_view s) {
  std::vector<std::string_view> words;
  std::size_t i = 0;
  while (i < s.size()) {
    while (i < s.size() && isWhitespace(s[i])) ++i;
    const std::size_t start = i;
    while (i < s.size() && !isWhitespace(s[i])) ++i;
    if (i > start) words.push_back(s.substr(start, i - start));
  }
  return words;
}

std::string quoted(std::string_view s) {
  constexpr std::size_t kMaxShown = 40;
  std::string out = "'";
  out.append(s.substr(0, kMaxShown));
  if (s.size() > kMaxShown) out += "...";
  return out + "'";
}

// --- binary loads and stores -------------------------------------------------------------------

template <class U, bool kSwap>
U loadRaw(const uint8_t* p) {
  U u;
  std::memcpy(&u, p, sizeof(U));
  if constexpr (kSwap) {
    if constexpr (sizeof(U) == 2) u = __builtin_bswap16(u);
    if constexpr (sizeof(U) == 4) u = __builtin_bswap32(u);
    if constexpr (sizeof(U) == 8) u = __builtin_bswap64(u);
  }
  return u;
}

template <bool kSwap>
double loadScalar(const uint8_t* p, ScalarType t) {
  switch (t) {
    case ScalarType::kInt8: return static_cast<int8_t>(p[0]);
    case ScalarType::kUInt8: return p[0];
    case ScalarType::kInt16: return static_cast<int16_t>(loadRaw<uint16_t, kSwap>(p));
    case ScalarType::kUInt16: return loadRaw<uint16_t, kSwap>(p);
    case ScalarType::kInt32: return static_cast<int32_t>(loadRaw<uint32_t, kSwap>(p));
    case ScalarType::kUInt32: return loadRaw<uint32_t, kSwap>(p);
    case ScalarType::kFloat32: return std::bit_cast<float>(loadRaw<uint32_t, kSwap>(p));
    case ScalarType::kFloat64: return std::bit_cast<double>(loadRaw<uint64_t, kSwap>(p));
  }
  return 0.0;
}

// Only for integer types (list counts and indices; the header rejects float ones).
template <bool kSwap>
int64_t loadInteger(const uint8_t* p, ScalarType t) {
  switch (t) {
    case ScalarType::kInt8: return static_cast<int8_t>(p[0]);
    case ScalarType::kUInt8: return p[0];
    case ScalarType::kInt16: return static_cast<int16_t>(loadRaw<uint16_t, kSwap>(p));
    case ScalarType::kUInt16: return loadRaw<uint16_t, kSwap>(p);
    case ScalarType::kInt32: return static_cast<int32_t>(loadRaw<uint32_t, kSwap>(p));
    case ScalarType::kUInt32: return loadRaw<uint32_t, kSwap>(p);
    default: return 0;
  }
}

template <class U, bool kSwap>
void storeRaw(uint8_t* p, U u) {
  if constexpr (kSwap) {
    if constexpr (sizeof(U) == 2) u = __builtin_bswap16(u);
    if constexpr (sizeof(U) == 4) u = __builtin_bswap32(u);
    if constexpr (sizeof(U) == 8) u = __builtin_bswap64(u);
  }
  std::memcpy(p, &u, sizeof(U));
}

// Rounds to nearest and clamps to the type's range; NaN becomes 0.
int64_t toInteger(double v, ScalarType t) {
  if (std::isnan(v)) return 0;
  v = std::clamp(v, integerMin(t), integerMax(t));
  return static_cast<int64_t>(std::llround(v));
}

template <bool kSwap>
void storeScalar(uint8_t* p, ScalarType t, double v) {
  switch (t) {
    case ScalarType::kInt8:
    case ScalarType::kUInt8: p[0] = static_cast<uint8_t>(toInteger(v, t)); return;
    case ScalarType::kInt16:
    case ScalarType::kUInt16: storeRaw<uint16_t, kSwap>(p, static_cast<uint16_t>(toInteger(v, t))); return;
    case ScalarType::kInt32:
    case ScalarType::kUInt32: storeRaw<uint32_t, kSwap>(p, static_cast<uint32_t>(toInteger(v, t))); return;
    case ScalarType::kFloat32: storeRaw<uint32_t, kSwap>(p, std::bit_cast<uint32_t>(toFloat(v))); return;
    case ScalarType::kFloat64: storeRaw<uint64_t, kSwap>(p, std::bit_cast<uint64_t>(v)); return;
  }
}

template <class T, bool kSwap>
T loadAs(const uint8_t* p) {
  if constexpr (sizeof(T) == 1) {
    return static_cast<T>(p[0]);
  } else if constexpr (sizeof(T) == 2) {
    return std::bit_cast<T>(loadRaw<uint16_t, kSwap>(p));
  } else if constexpr (sizeof(T) == 4) {
    return std::bit_cast<T>(loadRaw<uint32_t, kSwap>(p));
  } else {
    return std::bit_cast<T>(loadRaw<uint64_t, kSwap>(p));
  }
}

// --- ascii tokens ------------------------------------------------------------------------------

enum class TokenError { kNone, kNotANumber, kOutOfRange };

// Whether an out-of-range decimal is too small (underflow, read as zero) rather than too large.
bool isUnderflow(std::string_view tok) {
  const std::size_t e = tok.find_first_of("eE");
  if (e != std::string_view::npos) return e + 1 < tok.size() && tok[e + 1] == '-';
  for (char c : tok) {
    if (c == '.') break;
    if (c >= '1' && c <= '9') return false;
  }
  return true;
}

template <class F>
TokenError parseFloating(std::string_view tok, F& out) {
  const char* first = tok.data();
  const char* last = tok.data() + tok.size();
  if (first != last && *first == '+' && last - first > 1 && first[1] != '-' && first[1] != '+') ++first;
  const auto [ptr, ec] = std::from_chars(first, last, out, std::chars_format::general);
  if (ptr != last) return TokenError::kNotANumber;
  if (ec == std::errc::result_out_of_range) {
    if (!isUnderflow(tok)) return TokenError::kOutOfRange;
    out = (*first == '-') ? -F(0) : F(0);
    return TokenError::kNone;
  }
  return ec == std::errc() ? TokenError::kNone : TokenError::kNotANumber;
}

TokenError parseAsciiValue(std::string_view tok, ScalarType t, double& out) {
  if (t == ScalarType::kFloat32) {
    float f = 0;
    const TokenError err = parseFloating(tok, f);
    out = f;
    return err;
  }
  if (t == ScalarType::kFloat64) return parseFloating(tok, out);
  const char* first = tok.data();
  const char* last = tok.data() + tok.size();
  if (first != last && *first == '+' && last - first > 1 && first[1] != '-') ++first;
  int64_t i = 0;
  const auto [ptr, ec] = std::from_chars(first, last, i);
  if (ptr == last && ec == std::errc()) {
    out = static_cast<double>(i);
  } else {
    // Integral tokens written as decimals, e.g. "255.000".
    double d = 0;
    if (parseFloating(tok, d) != TokenError::kNone || !std::isfinite(d)) {
      return (ptr == last && ec == std::errc::result_out_of_range) ? TokenError::kOutOfRange : TokenError::kNotANumber;
    }
    if (d != std::trunc(d)) return TokenError::kNotANumber;
    out = d;
  }
  if (out < integerMin(t) || out > integerMax(t)) return TokenError::kOutOfRange;
  return TokenError::kNone;
}

// --- header ------------------------------------------------------------------------------------

class HeaderParser {
 public:
  HeaderParser(const std::string& name, const uint8_t* data, std::size_t size) : name_(name), data_(data), size_(size) {}

  Result<PlyHeader> parse() {
    std::string_view line;
    if (!nextLine(line) || trimRight(line) != "ply")
      return Status(ErrorCode::kUnknownFormat, name_ + ": not a PLY file (the first line is not 'ply')");
    PlyHeader header;
    bool have_format = false;
    std::unordered_set<std::string> element_names;
    std::unordered_set<std::string> property_names;  // of the current element
    while (true) {
      if (!nextLine(line))
        return fail(ErrorCode::kTruncated, "the header ends without end_header");
      const std::vector<std::string_view> words = splitWords(line);
      if (words.empty()) continue;
      const std::string_view keyword = words[0];
      if (keyword == "comment" || keyword == "obj_info") continue;
      if (keyword == "end_header") {
        if (words.size() != 1) return fail(ErrorCode::kBadHeader, "unexpected words after end_header");
        break;
      }
      if (keyword == "format") {
        if (have_format) return fail(ErrorCode::kBadHeader, "a second format line");
        if (words.size() != 3) return fail(ErrorCode::kBadHeader, "expected 'format ENCODING 1.0'");
        if (words[1] == "ascii") {
          header.format = PlyFormat::kAscii;
        } else if (words[1] == "binary_little_endian") {
          header.format = PlyFormat::kBinaryLittleEndian;
        } else if (words[1] == "binary_big_endian") {
          header.format = PlyFormat::kBinaryBigEndian;
        } else {
          return fail(ErrorCode::kBadHeader, "unknown format " + quoted(words[1]));
        }
        if (words[2] != "1.0") return fail(ErrorCode::kBadHeader, "unsupported PLY version " + quoted(words[2]));
        have_format = true;
        continue;
      }
      if (keyword == "element") {
        if (words.size() != 3) return fail(ErrorCode::kBadHeader, "expected 'element NAME COUNT'");
        PlyElement element;
        element.name = std::string(words[1]);
        element.line = line_;
        const char* last = words[2].data() + words[2].size();
        const auto [ptr, ec] = std::from_chars(words[2].data(), last, element.count);
        if (ptr == last && ec == std::errc::result_out_of_range)
          return fail(ErrorCode::kCountTooLarge, "element " + element.name + " count " + quoted(words[2]) + " is too large");
        if (ptr != last || ec != std::errc())
          return fail(ErrorCode::kBadHeader, "element " + element.name + " count " + quoted(words[2]) + " is not a number");
        if (!element_names.insert(element.name).second)
          return fail(ErrorCode::kBadHeader, "a second element " + quoted(element.name));
        property_names.clear();
        header.elements.push_back(std::move(element));
        continue;
      }
      if (keyword == "property") {
        if (header.elements.empty()) return fail(ErrorCode::kBadHeader, "property before any element");
        PlyElement& element = header.elements.back();
        PlyProperty property;
        if (words.size() >= 2 && words[1] == "list") {
          if (words.size() != 5) return fail(ErrorCode::kBadHeader, "expected 'property list COUNTTYPE INDEXTYPE NAME'");
          const std::optional<ScalarType> count_type = parseTypeName(words[2]);
          const std::optional<ScalarType> index_type = parseTypeName(words[3]);
          if (!count_type) return fail(ErrorCode::kBadHeader, "unknown type " + quoted(words[2]));
          if (!index_type) return fail(ErrorCode::kBadHeader, "unknown type " + quoted(words[3]));
          if (isFloatType(*count_type))
            return fail(ErrorCode::kBadHeader, "list " + quoted(words[4]) + " has a non-integer count type");
          property.is_list = true;
          property.count_type = *count_type;
          property.type = *index_type;
          property.name = std::string(words[4]);
        } else {
          if (words.size() != 3) return fail(ErrorCode::kBadHeader, "expected 'property TYPE NAME'");
          const std::optional<ScalarType> type = parseTypeName(words[1]);
          if (!type) return fail(ErrorCode::kBadHeader, "unknown type " + quoted(words[1]));
          property.type = *type;
          property.name = std::string(words[2]);
        }
        if (!property_names.insert(property.name).second)
          return fail(ErrorCode::kBadHeader, "a second property " + quoted(property.name) + " in element " + element.name);
        element.properties.push_back(std::move(property));
        continue;
      }
      return fail(ErrorCode::kBadHeader, "unknown header keyword " + quoted(keyword));
    }
    if (!have_format) return fail(ErrorCode::kBadHeader, "no format line");
    if (header.elements.empty()) return Status(ErrorCode::kEmptyFile, name_ + ": the header declares no elements");
    header.data_offset = pos_;
    header.data_line = line_ + 1;
    return header;
  }

 private:
  bool nextLine(std::string_view& out) {
    if (pos_ >= size_) return false;
    const void* nl = std::memchr(data_ + pos_, '\n', size_ - pos_);
    const std::size_t end = nl ? static_cast<std::size_t>(static_cast<const uint8_t*>(nl) - data_) : size_;
    out = std::string_view(reinterpret_cast<const char*>(data_) + pos_, end - pos_);
    pos_ = nl ? end + 1 : size_;
    ++line_;
    return true;
  }

  Status fail(ErrorCode code, const std::string& what) const {
    return Status(code, name_ + ": header line " + std::to_string(line_) + ": " + what);
  }

  const std::string& name_;
  const uint8_t* data_;
  std::size_t size_;
  std::size_t pos_ = 0;
  std::size_t line_ = 0;
};

// --- body --------------------------------------------------------------------------------------

// Where a scalar value goes: a strided double or float array, or nowhere.
struct FieldTarget {
  double* d = nullptr;
  float* f = nullptr;
  std::size_t stride = 1;
  bool finite = false;  // NaN and Inf are errors
  bool used() const { return d != nullptr || f != nullptr; }
  void store(uint64_t i, double v) const {
    if (d) {
      d[i * stride] = v;
    } else {
      f[i * stride] = toFloat(v);
    }
  }
};

// Values of one property in `count` consecutive records into target entries first.. first+count-1.
template <class T, bool kSwap>
void copyColumnAs(const uint8_t* src, std::size_t record_bytes, std::size_t count, const FieldTarget& t,
                  std::size_t first) {
  const std::size_t stride = t.stride;
  if (t.d) {
    double* out = t.d + first * stride;
    for (std::size_t i = 0; i < count; ++i) out[i * stride] = static_cast<double>(loadAs<T, kSwap>(src + i * record_bytes));
  } else {
    float* out = t.f + first * stride;
    for (std::size_t i = 0; i < count; ++i)
      out[i * stride] = toFloat(static_cast<double>(loadAs<T, kSwap>(src + i * record_bytes)));
  }
}

template <bool kSwap>
void copyColumn(ScalarType type, const uint8_t* src, std::size_t record_bytes, std::size_t count,
                const FieldTarget& t, std::size_t first) {
  switch (type) {
    case ScalarType::kInt8: return copyColumnAs<int8_t, kSwap>(src, record_bytes, count, t, first);
    case ScalarType::kUInt8: return copyColumnAs<uint8_t, kSwap>(src, record_bytes, count, t, first);
    case ScalarType::kInt16: return copyColumnAs<int16_t, kSwap>(src, record_bytes, count, t, first);
    case ScalarType::kUInt16: return copyColumnAs<uint16_t, kSwap>(src, record_bytes, count, t, first);
    case ScalarType::kInt32: return copyColumnAs<int32_t, kSwap>(src, record_bytes, count, t, first);
    case ScalarType::kUInt32: return copyColumnAs<uint32_t, kSwap>(src, record_bytes, count, t, first);
    case ScalarType::kFloat32: return copyColumnAs<float, kSwap>(src, record_bytes, count, t, first);
    case ScalarType::kFloat64: return copyColumnAs<double, kSwap>(src, record_bytes, count, t, first);
  }
}

// Only for double targets (the ones that must be finite).
bool allFinite(const FieldTarget& t, std::size_t first, std::size_t count) {
  bool ok = true;
  const double* v = t.d + first * t.stride;
  for (std::size_t i = 0; i < count; ++i) ok &= std::isfinite(v[i * t.stride]);
  return ok;
}

// Turns face or tristrip index lists into triangles, one index at a time.
struct IndexSink {
  bool strips = false;
  uint64_t vertex_count = 0;
  std::vector<std::array<uint32_t, 3>>* triangles = nullptr;
  std::size_t polygons = 0;  // faces, or strips (runs between restarts)
  std::size_t short_polygons = 0;
  uint64_t n = 0;  // indices so far in this polygon or run
  uint64_t k = 0;  // triangles so far in this run
  uint32_t first = 0;
  uint32_t prev = 0;

  void beginRecord() {
    n = 0;
    k = 0;
    if (!strips) ++polygons;
  }
  void endRecord() {
    if (!strips && n < 3) ++short_polygons;
  }
  bool add(int64_t index) {
    if (strips && index == -1) {
      n = 0;
      k = 0;
      return true;
    }
    if (index < 0 || static_cast<uint64_t>(index) >= vertex_count) return false;
    const uint32_t v = static_cast<uint32_t>(index);
    if (strips) {
      if (n == 0) ++polygons;
      if (n >= 2) {
        if (first != prev && prev != v && first != v) {
          triangles->push_back(k % 2 == 0 ? std::array<uint32_t, 3>{first, prev, v}
                                          : std::array<uint32_t, 3>{prev, first, v});
        }
        ++k;
      }
      first = prev;
      prev = v;
    } else {
      if (n == 0) {
        first = v;
      } else if (n >= 2) {
        triangles->push_back({first, prev, v});
      }
      prev = v;
    }
    ++n;
    return true;
  }
};

// What the body reader does with one element.
struct ElementPlan {
  std::vector<FieldTarget> targets;  // one per property
  int index_property = -1;           // the vertex_indices list of a face or tristrips element
  IndexSink* sink = nullptr;
};

struct ColorChannel {
  int property = -1;
  ScalarType type = ScalarType::kUInt8;
};

class BodyParser {
 public:
  BodyParser(const std::string& name, const uint8_t* data, std::size_t size, const PlyHeader& header)
      : name_(name), data_(data), size_(size), header_(header), pos_(header.data_offset), line_(header.data_line) {}

  Result<Mesh> parse(ReadReport* report_out) {
    const bool ascii = header_.format == PlyFormat::kAscii;
    report_.format = ascii ? "ply-ascii"
                     : header_.format == PlyFormat::kBinaryLittleEndian ? "ply-binary-le"
                                                                        : "ply-binary-be";
    const PlyElement* vertex = nullptr;
    for (const PlyElement& e : header_.elements) {
      if (e.name == "vertex") vertex = &e;
      if (Status s = checkElementCount(e); !s.ok()) return s;
    }
    if (!vertex) return Status(ErrorCode::kMissingProperty, name_ + ": no vertex element");
    vertex_count_ = vertex->count;

    IndexSink face_sink;
    IndexSink strip_sink;
    face_sink.triangles = strip_sink.triangles = &mesh_.triangles;
    face_sink.vertex_count = strip_sink.vertex_count = vertex_count_;
    strip_sink.strips = true;

    for (const PlyElement& e : header_.elements) {
      ElementPlan plan;
      plan.targets.resize(e.properties.size());
      if (&e == vertex) {
        if (Status s = planVertex(e, plan); !s.ok()) return s;
      } else if (e.name == "face" || e.name == "tristrips") {
        if (Status s = planIndices(e, plan, e.name == "face" ? &face_sink : &strip_sink); !s.ok()) return s;
      } else {
        for (const PlyProperty& p : e.properties) report_.ignored_properties.push_back(e.name + "." + p.name);
      }
      if (e.properties.empty() || e.count == 0) continue;
      Status s;
      if (ascii) {
        s = readAsciiElement(e, plan);
      } else if ((header_.format == PlyFormat::kBinaryBigEndian) == (std::endian::native == std::endian::little)) {
        s = readBinaryElement<true>(e, plan);
      } else {
        s = readBinaryElement<false>(e, plan);
      }
      if (!s.ok()) return s;
      if (&e == vertex) scaleColors();
    }

    if (face_sink.short_polygons > 0)
      report_.warnings.push_back("face: skipped " + std::to_string(face_sink.short_polygons) +
                                 " polygons with fewer than 3 vertices");
    warnAboutTrailingData();
    report_.vertex_records = static_cast<std::size_t>(vertex_count_);
    report_.faces_read = face_sink.polygons + strip_sink.polygons;
    report_.triangles = mesh_.triangles.size();
    if (report_out) *report_out = std::move(report_);
    return std::move(mesh_);
  }

 private:
  Status fail(ErrorCode code, const std::string& what) const { return Status(code, name_ + ": " + what); }

  std::string at(std::size_t offset, std::size_t line) const {
    return header_.format == PlyFormat::kAscii ? "line " + std::to_string(line)
                                               : "byte offset " + std::to_string(offset);
  }

  std::string recordName(const PlyElement& e, uint64_t i) const {
    return "element " + e.name + " record " + std::to_string(i) + " of " + std::to_string(e.count);
  }

  // The least bytes one record can take: scalars and list counts in binary, two per token in ascii.
  uint64_t minimalRecordBytes(const PlyElement& e) const {
    uint64_t bytes = 0;
    for (const PlyProperty& p : e.properties) {
      if (header_.format == PlyFormat::kAscii) {
        bytes += 2;
      } else {
        bytes += scalarTypeSize(p.is_list ? p.count_type : p.type);
      }
    }
    return bytes;
  }

  Status checkElementCount(const PlyElement& e) const {
    const uint64_t per_record = minimalRecordBytes(e);
    if (per_record == 0 || e.count <= size_ / per_record) return Status();
    return fail(ErrorCode::kCountTooLarge,
                "header line " + std::to_string(e.line) + ": element " + e.name + " declares " +
                    std::to_string(e.count) + " records of at least " + std::to_string(per_record) +
                    " bytes, more than the " + std::to_string(size_) + " bytes of the file");
  }

  // A list of n items of item_bytes each starting at the cursor. Counts beyond the whole file are
  // implausible; counts beyond what is left mean the data was cut.
  Status checkListCount(const PlyElement& e, uint64_t i, const PlyProperty& p, uint64_t n, uint64_t item_bytes,
                        std::size_t line) const {
    const uint64_t need = n * item_bytes;
    if (need > size_)
      return fail(ErrorCode::kCountTooLarge, recordName(e, i) + " property " + p.name + ": list count " +
                                                 std::to_string(n) + " is larger than the file can hold (" +
                                                 at(pos_, line) + ")");
    if (header_.format != PlyFormat::kAscii && need > size_ - pos_)
      return fail(ErrorCode::kTruncated, "truncated: " + recordName(e, i) + " property " + p.name + ": list of " +
                                             std::to_string(n) + " needs " + std::to_string(need) +
                                             " bytes, the data ends at byte offset " + std::to_string(size_));
    return Status();
  }

  Status planVertex(const PlyElement& e, ElementPlan& plan) {
    static constexpr std::array<std::string_view, 3> kAxisNames = {"x", "y", "z"};
    static constexpr std::array<std::array<std::string_view, 3>, 3> kNormalNames = {
        {{"nx", "normal_x", ""}, {"ny", "normal_y", ""}, {"nz", "normal_z", ""}}};
    static constexpr std::array<std::array<std::string_view, 3>, 3> kColorNames = {
        {{"red", "r", "diffuse_red"}, {"green", "g", "diffuse_green"}, {"blue", "b", "diffuse_blue"}}};
    auto matches = [](const std::array<std::string_view, 3>& names, const std::string& s) {
      return std::find(names.begin(), names.end(), std::string_view(s)) != names.end() && !s.empty();
    };
    std::array<int, 3> position = {-1, -1, -1};
    std::array<int, 3> normal = {-1, -1, -1};
    std::array<int, 3> color = {-1, -1, -1};
    int radius = -1;
    std::vector<int> extras;
    for (int i = 0; i < static_cast<int>(e.properties.size()); ++i) {
      const PlyProperty& p = e.properties[i];
      if (p.is_list) {
        report_.ignored_properties.push_back("vertex." + p.name);
        continue;
      }
      if (p.name == "alpha" || p.name == "diffuse_alpha" || p.name == "a") {
        report_.ignored_properties.push_back("vertex." + p.name);
        continue;
      }
      bool claimed = false;
      for (int axis = 0; axis < 3 && !claimed; ++axis) {
        if (p.name == kAxisNames[axis]) {
          position[axis] = i;
          claimed = true;
        } else if (matches(kNormalNames[axis], p.name) && normal[axis] < 0) {
          normal[axis] = i;
          claimed = true;
        } else if (matches(kColorNames[axis], p.name) && color[axis] < 0) {
          const bool usable = p.type == ScalarType::kUInt8 || p.type == ScalarType::kUInt16 || isFloatType(p.type);
          if (usable) {
            color[axis] = i;
          } else {
            report_.warnings.push_back("vertex." + p.name + " has type " + scalarTypeName(p.type) +
                                       ", not a colour type; kept as an extra property");
            extras.push_back(i);
          }
          claimed = true;
        }
      }
      if (claimed) continue;
      if ((p.name == "radius" || p.name == "scale") && radius < 0) {
        radius = i;
        continue;
      }
      extras.push_back(i);
    }
    for (int axis = 0; axis < 3; ++axis) {
      if (position[axis] < 0)
        return fail(ErrorCode::kMissingProperty, "element vertex has no property " + std::string(kAxisNames[axis]) +
                                                     " (header line " + std::to_string(e.line) + ")");
    }
    auto keepWhole = [&](std::array<int, 3>& group, const char* what) {
      const int present = static_cast<int>(std::count_if(group.begin(), group.end(), [](int v) { return v >= 0; }));
      if (present == 0 || present == 3) return present == 3;
      std::string names;
      for (int v : group) {
        if (v < 0) continue;
        extras.push_back(v);
        names += " " + e.properties[v].name;
      }
      report_.warnings.push_back(std::string("vertex has only some ") + what + " channels (" + names.substr(1) +
                                 "); kept as extra properties");
      group = {-1, -1, -1};
      return false;
    };
    const bool has_normals = keepWhole(normal, "normal");
    const bool has_colors = keepWhole(color, "colour");
    std::sort(extras.begin(), extras.end());

    const std::size_t n = static_cast<std::size_t>(e.count);
    SurfelSet& s = mesh_.vertices;
    s.position.resize(n);
    if (has_normals) s.normal.resize(n);
    if (has_colors) s.color.resize(n);
    if (radius >= 0) s.radius.resize(n);
    s.extra.resize(extras.size());
    for (std::size_t k = 0; k < extras.size(); ++k) {
      const PlyProperty& p = e.properties[extras[k]];
      s.extra[k].name = p.name;
      s.extra[k].type = p.type;
      s.extra[k].values.resize(n);
    }
    if (n == 0) return Status();
    auto finiteIfFloat = [&](int i) { return isFloatType(e.properties[i].type); };
    for (int axis = 0; axis < 3; ++axis) {
      plan.targets[position[axis]] = {s.position.data()->data() + axis, nullptr, 3, finiteIfFloat(position[axis])};
      if (has_normals)
        plan.targets[normal[axis]] = {s.normal.data()->data() + axis, nullptr, 3, finiteIfFloat(normal[axis])};
      if (has_colors) {
        plan.targets[color[axis]] = {nullptr, s.color.data()->data() + axis, 3, false};
        colors_[axis] = {color[axis], e.properties[color[axis]].type};
      }
    }
    if (radius >= 0) plan.targets[radius] = {s.radius.data(), nullptr, 1, finiteIfFloat(radius)};
    for (std::size_t k = 0; k < extras.size(); ++k) plan.targets[extras[k]] = {s.extra[k].values.data(), nullptr, 1, false};
    return Status();
  }

  Status planIndices(const PlyElement& e, ElementPlan& plan, IndexSink* sink) {
    for (int i = 0; i < static_cast<int>(e.properties.size()); ++i) {
      const PlyProperty& p = e.properties[i];
      const bool is_indices = p.is_list && (p.name == "vertex_indices" || p.name == "vertex_index");
      if (is_indices && plan.index_property < 0) {
        if (isFloatType(p.type))
          return fail(ErrorCode::kBadHeader, "element " + e.name + " property " + p.name +
                                                 " has a non-integer index type " + scalarTypeName(p.type));
        plan.index_property = i;
        plan.sink = sink;
      } else {
        report_.ignored_properties.push_back(e.name + "." + p.name);
      }
    }
    if (plan.index_property >= 0) {
      // Reserve only what the bytes could really hold as triangles.
      const uint64_t triangle_bytes = header_.format == PlyFormat::kAscii ? 8 : 13;
      mesh_.triangles.reserve(mesh_.triangles.size() +
                              static_cast<std::size_t>(std::min<uint64_t>(e.count, (size_ - pos_) / triangle_bytes)));
    }
    return Status();
  }

  void scaleColors() {
    if (colors_[0].property < 0) return;
    std::vector<Eigen::Vector3f>& color = mesh_.vertices.color;
    float float_max = 0.0f;
    for (int c = 0; c < 3; ++c) {
      if (!isFloatType(colors_[c].type)) continue;
      for (const Eigen::Vector3f& v : color) float_max = std::max(float_max, v[c]);
    }
    if (float_max > 1.0f) {
      char text[32];
      const std::to_chars_result r = std::to_chars(text, text + sizeof text, float_max);
      report_.warnings.push_back("vertex colours are floats up to " + std::string(text, r.ptr) + "; read as 0..255");
    }
    for (int c = 0; c < 3; ++c) {
      float divisor = 1.0f;
      if (colors_[c].type == ScalarType::kUInt8) divisor = 255.0f;
      if (colors_[c].type == ScalarType::kUInt16) divisor = 65535.0f;
      if (isFloatType(colors_[c].type) && float_max > 1.0f) divisor = 255.0f;
      if (divisor == 1.0f) continue;
      for (Eigen::Vector3f& v : color) v[c] /= divisor;
    }
  }

  Status nonFinite(const PlyElement& e, uint64_t i, const PlyProperty& p, double v, std::size_t offset,
                   std::size_t line) const {
    return fail(ErrorCode::kNonFinite, e.name + " " + std::to_string(i) + " property " + p.name + " is " +
                                           (std::isnan(v) ? "NaN" : "infinite") + " (" + at(offset, line) + ")");
  }

  Status badIndex(const PlyElement& e, uint64_t i, int64_t index, std::size_t offset, std::size_t line) const {
    const std::string what = e.name == "face" ? "face " + std::to_string(i) : e.name + " record " + std::to_string(i);
    if (index < 0)
      return fail(ErrorCode::kIndexOutOfRange,
                  what + ": negative vertex index " + std::to_string(index) + " (" + at(offset, line) + ")");
    return fail(ErrorCode::kIndexOutOfRange, what + ": vertex index " + std::to_string(index) + " out of range (" +
                                                 std::to_string(vertex_count_) + " vertices) (" + at(offset, line) + ")");
  }

  template <bool kSwap>
  Status readBinaryElement(const PlyElement& e, const ElementPlan& plan) {
    const bool fixed = std::none_of(e.properties.begin(), e.properties.end(), [](const PlyProperty& p) { return p.is_list; });
    if (fixed) return readBinaryFixed<kSwap>(e, plan);
    for (uint64_t i = 0; i < e.count; ++i) {
      for (std::size_t k = 0; k < e.properties.size(); ++k) {
        const PlyProperty& p = e.properties[k];
        const std::size_t bytes = scalarTypeSize(p.is_list ? p.count_type : p.type);
        if (size_ - pos_ < bytes)
          return fail(ErrorCode::kTruncated, "truncated: " + recordName(e, i) + " property " + p.name +
                                                 ": data ends at byte offset " + std::to_string(size_));
        if (!p.is_list) {
          const FieldTarget& t = plan.targets[k];
          if (t.used()) {
            const double v = loadScalar<kSwap>(data_ + pos_, p.type);
            if (t.finite && !std::isfinite(v)) return nonFinite(e, i, p, v, pos_, 0);
            t.store(i, v);
          }
          pos_ += bytes;
          continue;
        }
        const int64_t n = loadInteger<kSwap>(data_ + pos_, p.count_type);
        if (n < 0)
          return fail(ErrorCode::kBadToken, recordName(e, i) + " property " + p.name + ": negative list count " +
                                                std::to_string(n) + " (byte offset " + std::to_string(pos_) + ")");
        pos_ += bytes;
        const std::size_t item = scalarTypeSize(p.type);
        if (Status s = checkListCount(e, i, p, static_cast<uint64_t>(n), item, 0); !s.ok()) return s;
        if (static_cast<int>(k) == plan.index_property) {
          IndexSink& sink = *plan.sink;
          sink.beginRecord();
          for (int64_t j = 0; j < n; ++j) {
            const std::size_t offset = pos_ + static_cast<std::size_t>(j) * item;
            int64_t index = loadInteger<kSwap>(data_ + offset, p.type);
            if (sink.strips && p.type == ScalarType::kUInt32 && index == 0xFFFFFFFFll) index = -1;
            if (!sink.add(index)) return badIndex(e, i, index, offset, 0);
          }
          sink.endRecord();
        }
        pos_ += static_cast<std::size_t>(n) * item;
      }
    }
    return Status();
  }

  template <bool kSwap>
  Status readBinaryFixed(const PlyElement& e, const ElementPlan& plan) {
    struct Field {
      std::size_t offset;
      ScalarType type;
      FieldTarget target;
      int property;
    };
    std::vector<Field> fields;
    std::size_t record_bytes = 0;
    for (std::size_t k = 0; k < e.properties.size(); ++k) {
      if (plan.targets[k].used())
        fields.push_back({record_bytes, e.properties[k].type, plan.targets[k], static_cast<int>(k)});
      record_bytes += scalarTypeSize(e.properties[k].type);
    }
    const uint64_t available = (size_ - pos_) / record_bytes;
    const uint64_t n = std::min<uint64_t>(e.count, available);
    // Column by column over blocks of records that stay in cache: one type switch per block.
    constexpr uint64_t kBlock = 2048;
    const uint8_t* base = data_ + pos_;
    for (uint64_t first = 0; first < n && !fields.empty(); first += kBlock) {
      const std::size_t count = static_cast<std::size_t>(std::min(kBlock, n - first));
      const uint8_t* block = base + first * record_bytes;
      bool bad = false;
      for (const Field& f : fields) {
        copyColumn<kSwap>(f.type, block + f.offset, record_bytes, count, f.target, static_cast<std::size_t>(first));
        if (f.target.finite) bad = bad || !allFinite(f.target, static_cast<std::size_t>(first), count);
      }
      if (!bad) continue;
      for (std::size_t i = 0; i < count; ++i) {
        for (const Field& f : fields) {
          if (!f.target.finite) continue;
          const double v = f.target.d[(first + i) * f.target.stride];
          if (!std::isfinite(v))
            return nonFinite(e, first + i, e.properties[f.property], v, pos_ + (first + i) * record_bytes + f.offset, 0);
        }
      }
    }
    if (n < e.count) {
      const std::size_t record_start = pos_ + static_cast<std::size_t>(n) * record_bytes;
      std::size_t offset = 0;
      std::string property;
      for (const PlyProperty& p : e.properties) {
        offset += scalarTypeSize(p.type);
        if (record_start + offset > size_) {
          property = p.name;
          break;
        }
      }
      return fail(ErrorCode::kTruncated, "truncated: " + recordName(e, n) + " property " + property +
                                             ": data ends at byte offset " + std::to_string(size_));
    }
    pos_ += static_cast<std::size_t>(n) * record_bytes;
    return Status();
  }

  bool nextToken(std::string_view& token) {
    const char* text = reinterpret_cast<const char*>(data_);
    while (pos_ < size_ && isWhitespace(text[pos_])) {
      if (text[pos_] == '\n') ++line_;
      ++pos_;
    }
    if (pos_ >= size_) return false;
    const std::size_t start = pos_;
    while (pos_ < size_ && !isWhitespace(text[pos_])) ++pos_;
    token = std::string_view(text + start, pos_ - start);
    token_line_ = line_;
    return true;
  }

  Status asciiValue(const PlyElement& e, uint64_t i, const PlyProperty& p, ScalarType type, double& v) {
    std::string_view token;
    if (!nextToken(token))
      return fail(ErrorCode::kTruncated, "truncated: " + recordName(e, i) + " property " + p.name +
                                             ": data ends at line " + std::to_string(token_line_));
    const TokenError err = parseAsciiValue(token, type, v);
    if (err == TokenError::kNone) return Status();
    return fail(ErrorCode::kBadToken, "line " + std::to_string(line_) + ": " + recordName(e, i) + " property " +
                                          p.name + ": " + quoted(token) +
                                          (err == TokenError::kOutOfRange ? " is out of range for " : " is not a valid ") +
                                          scalarTypeName(type));
  }

  Status readAsciiElement(const PlyElement& e, const ElementPlan& plan) {
    for (uint64_t i = 0; i < e.count; ++i) {
      for (std::size_t k = 0; k < e.properties.size(); ++k) {
        const PlyProperty& p = e.properties[k];
        double v = 0;
        if (!p.is_list) {
          if (Status s = asciiValue(e, i, p, p.type, v); !s.ok()) return s;
          const FieldTarget& t = plan.targets[k];
          if (t.used()) {
            if (t.finite && !std::isfinite(v)) return nonFinite(e, i, p, v, 0, line_);
            t.store(i, v);
          }
          continue;
        }
        if (Status s = asciiValue(e, i, p, p.count_type, v); !s.ok()) return s;
        if (v < 0)
          return fail(ErrorCode::kBadToken, "line " + std::to_string(line_) + ": " + recordName(e, i) + " property " +
                                                p.name + ": negative list count " + std::to_string(static_cast<int64_t>(v)));
        const uint64_t n = static_cast<uint64_t>(v);
        if (Status s = checkListCount(e, i, p, n, 2, line_); !s.ok()) return s;
        const bool indices = static_cast<int>(k) == plan.index_property;
        if (indices) plan.sink->beginRecord();
        for (uint64_t j = 0; j < n; ++j) {
          if (Status s = asciiValue(e, i, p, p.type, v); !s.ok()) return s;
          if (!indices) continue;
          int64_t index = static_cast<int64_t>(v);
          if (plan.sink->strips && p.type == ScalarType::kUInt32 && index == 0xFFFFFFFFll) index = -1;
          if (!plan.sink->add(index)) return badIndex(e, i, index, 0, line_);
        }
        if (indices) plan.sink->endRecord();
      }
    }
    return Status();
  }

  void warnAboutTrailingData() {
    if (header_.format == PlyFormat::kAscii) {
      std::string_view token;
      if (nextToken(token))
        report_.warnings.push_back("data after the last element ignored (from line " + std::to_string(line_) + ")");
    } else if (pos_ < size_) {
      report_.warnings.push_back(std::to_string(size_ - pos_) + " bytes after the last element ignored");
    }
  }

  const std::string& name_;
  const uint8_t* data_;
  std::size_t size_;
  const PlyHeader& header_;
  std::size_t pos_;
  std::size_t line_;
  std::size_t token_line_ = line_ - 1;  // of the last token read; at first, the end_header line
  uint64_t vertex_count_ = 0;
  std::array<ColorChannel, 3> colors_;
  Mesh mesh_;
  ReadReport report_;
};

// --- writer ------------------------------------------------------------------------------------

struct OutField {
  std::string name;
  ScalarType type;
  const double* d = nullptr;  // strided source, or
  const float* f = nullptr;   // colour channel, written as round(c * 255)
  std::size_t stride = 1;
  double value(std::size_t i) const {
    if (d) return d[i * stride];
    const double c = static_cast<double>(f[i * stride]) * 255.0;
    return std::isnan(c) ? 0.0 : std::clamp(std::round(c), 0.0, 255.0);
  }
};

bool fitsFloat(double v) { return std::isnan(v) || static_cast<double>(toFloat(v)) == v; }

std::vector<OutField> outputFields(const SurfelSet& s, const PlyWriteOptions& options) {
  ScalarType position_type = ScalarType::kFloat32;
  if (options.precision == PositionPrecision::kDouble) {
    position_type = ScalarType::kFloat64;
  } else if (options.precision == PositionPrecision::kAuto) {
    const bool all_fit = std::all_of(s.position.begin(), s.position.end(), [](const Eigen::Vector3d& p) {
      return fitsFloat(p.x()) && fitsFloat(p.y()) && fitsFloat(p.z());
    });
    if (!all_fit) position_type = ScalarType::kFloat64;
  }
  std::vector<OutField> fields;
  static const char* const kAxes[3] = {"x", "y", "z"};
  static const char* const kNormals[3] = {"nx", "ny", "nz"};
  static const char* const kColors[3] = {"red", "green", "blue"};
  for (int a = 0; a < 3; ++a)
    fields.push_back({kAxes[a], position_type, s.position.empty() ? nullptr : s.position.data()->data() + a, nullptr, 3});
  if (s.hasNormals())
    for (int a = 0; a < 3; ++a)
      fields.push_back({kNormals[a], ScalarType::kFloat32, s.normal.data()->data() + a, nullptr, 3});
  if (s.hasColors())
    for (int a = 0; a < 3; ++a) fields.push_back({kColors[a], ScalarType::kUInt8, nullptr, s.color.data()->data() + a, 3});
  if (s.hasRadii()) fields.push_back({"radius", ScalarType::kFloat32, s.radius.data(), nullptr, 1});
  for (const ExtraProperty& p : s.extra) fields.push_back({p.name, p.type, p.values.data(), nullptr, 1});
  return fields;
}

std::string headerText(const std::vector<OutField>& fields, std::size_t vertices, std::size_t triangles,
                       const PlyWriteOptions& options) {
  std::string h = "ply\nformat ";
  switch (options.encoding) {
    case PlyEncoding::kAscii: h += "ascii"; break;
    case PlyEncoding::kBinaryLittleEndian: h += "binary_little_endian"; break;
    case PlyEncoding::kBinaryBigEndian: h += "binary_big_endian"; break;
  }
  h += " 1.0\ncomment generated by surfelwave\n";
  for (std::string c : options.comments) {
    std::replace_if(c.begin(), c.end(), [](char ch) { return ch == '\n' || ch == '\r'; }, ' ');
    h += "comment " + c + "\n";
  }
  h += "element vertex " + std::to_string(vertices) + "\n";
  for (const OutField& f : fields) h += std::string("property ") + scalarTypeName(f.type) + " " + f.name + "\n";
  if (triangles > 0) h += "element face " + std::to_string(triangles) + "\nproperty list uchar int vertex_indices\n";
  return h + "end_header\n";
}

template <bool kSwap>
void encodeBinaryBody(const std::vector<OutField>& fields, std::size_t n,
                      const std::vector<std::array<uint32_t, 3>>& triangles, std::string& out) {
  std::size_t record_bytes = 0;
  for (const OutField& f : fields) record_bytes += scalarTypeSize(f.type);
  const std::size_t start = out.size();
  out.resize(start + n * record_bytes + triangles.size() * 13);
  uint8_t* p = reinterpret_cast<uint8_t*>(out.data()) + start;
  for (std::size_t i = 0; i < n; ++i) {
    for (const OutField& f : fields) {
      storeScalar<kSwap>(p, f.type, f.value(i));
      p += scalarTypeSize(f.type);
    }
  }
  for (const std::array<uint32_t, 3>& t : triangles) {
    *p++ = 3;
    for (uint32_t v : t) {
      storeRaw<uint32_t, kSwap>(p, v);
      p += 4;
    }
  }
}

void appendAsciiValue(ScalarType type, double v, std::string& out) {
  char buffer[64];
  std::to_chars_result r;
  if (type == ScalarType::kFloat32) {
    r = std::to_chars(buffer, buffer + sizeof buffer, static_cast<double>(toFloat(v)), std::chars_format::general, 9);
  } else if (type == ScalarType::kFloat64) {
    r = std::to_chars(buffer, buffer + sizeof buffer, v, std::chars_format::general, 17);
  } else {
    r = std::to_chars(buffer, buffer + sizeof buffer, toInteger(v, type));
  }
  out.append(buffer, r.ptr);
}

void encodeAsciiBody(const std::vector<OutField>& fields, std::size_t n,
                     const std::vector<std::array<uint32_t, 3>>& triangles, std::string& out) {
  out.reserve(out.size() + n * fields.size() * 10 + triangles.size() * 24);
  for (std::size_t i = 0; i < n; ++i) {
    for (std::size_t k = 0; k < fields.size(); ++k) {
      if (k > 0) out += ' ';
      appendAsciiValue(fields[k].type, fields[k].value(i), out);
    }
    out += '\n';
  }
  for (const std::array<uint32_t, 3>& t : triangles) {
    out += '3';
    for (uint32_t v : t) {
      out += ' ';
      appendAsciiValue(ScalarType::kInt32, static_cast<double>(static_cast<int32_t>(v)), out);
    }
    out += '\n';
  }
}

}  // namespace

Result<Mesh> readPlyFromMemory(const std::string& name, const uint8_t* data, std::size_t size, ReadReport* report) {
  if (size == 0 || data == nullptr) return Status(ErrorCode::kEmptyFile, name + ": empty file");
  Result<PlyHeader> header = HeaderParser(name, data, size).parse();
  if (!header.ok()) return header.status();
  return BodyParser(name, data, size, *header).parse(report);
}

Result<Mesh> readPly(const std::string& path, ReadReport* report) {
  Result<std::string> bytes = readFile(path);
  if (!bytes.ok()) return bytes.status();
  return readPlyFromMemory(path, reinterpret_cast<const uint8_t*>(bytes->data()), bytes->size(), report);
}

std::string encodePly(const SurfelSet& surfels, const std::vector<std::array<uint32_t, 3>>& triangles,
                      const PlyWriteOptions& options) {
  assert(surfels.consistent());
  const std::vector<OutField> fields = outputFields(surfels, options);
  const std::size_t n = surfels.size();
  std::string out = headerText(fields, n, triangles.size(), options);
  constexpr bool kLittleHost = std::endian::native == std::endian::little;
  switch (options.encoding) {
    case PlyEncoding::kAscii: encodeAsciiBody(fields, n, triangles, out); break;
    case PlyEncoding::kBinaryLittleEndian: encodeBinaryBody<!kLittleHost>(fields, n, triangles, out); break;
    case PlyEncoding::kBinaryBigEndian: encodeBinaryBody<kLittleHost>(fields, n, triangles, out); break;
  }
  return out;
}

Status writePly(const std::string& path, const SurfelSet& surfels, const PlyWriteOptions& options) {
  return writeFileAtomic(path, encodePly(surfels, {}, options));
}

Status writePlyMesh(const std::string& path, const SurfelSet& vertices,
                    const std::vector<std::array<uint32_t, 3>>& triangles, const PlyWriteOptions& options) {
  return writeFileAtomic(path, encodePly(vertices, triangles, options));
}

}  // namespace surfelwave
