// Wavefront OBJ reader: v (with the common "v x y z r g b" colour extension), vt, vn and f in
// every corner syntax, negative indices, fan-triangulated polygons, line continuation; the
// map_Kd texture of the material used (from mtllib) is loaded when it is a PNG.
#include <algorithm>
#include <array>
#include <cctype>
#include <charconv>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <limits>
#include <string>
#include <string_view>
#include <vector>

#include "surfelwave/io.h"

namespace surfelwave {
namespace {

namespace fs = std::filesystem;

inline bool isBlank(char c) { return c == ' ' || c == '\t' || c == '\r' || c == '\v' || c == '\f'; }

struct Cursor {
  const char* p;
  const char* end;
  void skipBlank() {
    while (p < end && isBlank(*p)) ++p;
  }
  bool atEnd() {
    skipBlank();
    return p == end || *p == '#';
  }
  std::string_view token() {
    skipBlank();
    const char* s = p;
    while (p < end && !isBlank(*p)) ++p;
    return {s, static_cast<std::size_t>(p - s)};
  }
  std::string_view peekToken() const {
    Cursor copy = *this;
    return copy.token();
  }
  std::string_view rest() {
    skipBlank();
    const char* e = end;
    while (e > p && isBlank(e[-1])) --e;
    return {p, static_cast<std::size_t>(e - p)};
  }
};

enum class NumberResult { kOk, kEnd, kBad };

inline bool endsToken(const char* q, const char* end) { return q == end || isBlank(*q) || *q == '#'; }

NumberResult parseNumber(Cursor& c, double& out) {
  if (c.atEnd()) return NumberResult::kEnd;
  const char* s = c.p;
  if (*s == '+' && s + 1 < c.end && s[1] != '-') ++s;
  auto [ptr, ec] = std::from_chars(s, c.end, out);
  if (ec == std::errc::result_out_of_range) {
    // Overflow or underflow: let strtod give the limit value (inf is rejected by the caller).
    std::string copy(s, static_cast<std::size_t>(ptr - s));
    out = std::strtod(copy.c_str(), nullptr);
  } else if (ec != std::errc()) {
    return NumberResult::kBad;
  }
  if (!endsToken(ptr, c.end)) return NumberResult::kBad;
  c.p = ptr;
  return NumberResult::kOk;
}

std::string shortToken(std::string_view t) {
  if (t.size() > 40) return std::string(t.substr(0, 40)) + "...";
  return std::string(t);
}

std::string lowerAscii(std::string_view s) {
  std::string out(s);
  for (char& ch : out) ch = static_cast<char>(std::tolower(static_cast<unsigned char>(ch)));
  return out;
}

struct Material {
  std::string name;
  std::string map_kd;  // as written
  fs::path folder;     // of the .mtl
};

// Options of map_Kd that take arguments, and how many (o, s, t take 1 to 3).
int mapOptionArgs(std::string_view opt) {
  if (opt == "-blendu" || opt == "-blendv" || opt == "-cc" || opt == "-clamp" || opt == "-boost" ||
      opt == "-texres" || opt == "-imfchan" || opt == "-type" || opt == "-bm")
    return 1;
  if (opt == "-mm") return 2;
  if (opt == "-o" || opt == "-s" || opt == "-t") return 3;
  return -1;
}

// The file name of a map_Kd line after its options.
std::string mapFileName(Cursor c) {
  for (;;) {
    std::string_view next = c.peekToken();
    if (next.size() < 2 || next[0] != '-') break;
    const int args = mapOptionArgs(next);
    if (args < 0) break;
    c.token();
    const bool numeric = next == "-o" || next == "-s" || next == "-t";
    for (int i = 0; i < args; ++i) {
      if (numeric) {
        Cursor probe = c;
        double value;
        if (parseNumber(probe, value) != NumberResult::kOk) break;
        c = probe;
      } else {
        c.token();
      }
    }
  }
  return std::string(c.rest());
}

void readMtl(const fs::path& mtl_path, std::vector<Material>& materials, std::vector<std::string>& warnings) {
  Result<std::string> bytes = readFile(mtl_path.string());
  if (!bytes.ok()) {
    warnings.push_back("material library " + mtl_path.string() + " not read: " + bytes.status().message());
    return;
  }
  const std::string& text = *bytes;
  const fs::path folder = mtl_path.parent_path();
  Material* current = nullptr;
  std::size_t pos = 0;
  while (pos < text.size()) {
    std::size_t nl = text.find('\n', pos);
    if (nl == std::string::npos) nl = text.size();
    Cursor c{text.data() + pos, text.data() + nl};
    pos = nl + 1;
    if (c.atEnd()) continue;
    const std::string keyword = lowerAscii(c.token());
    if (keyword == "newmtl") {
      materials.push_back({std::string(c.rest()), "", folder});
      current = &materials.back();
    } else if (keyword == "map_kd" && current) {
      current->map_kd = mapFileName(c);
    }
  }
}

struct Corner {
  int64_t v, vt, vn;  // 0-based, -1 when absent
};

struct IndexBound {
  int64_t max = -1;
  std::size_t line = 0;
  void note(int64_t index, std::size_t at) {
    if (index > max) {
      max = index;
      line = at;
    }
  }
};

class ObjParser {
 public:
  ObjParser(const std::string& path, const std::string& text) : path_(path), text_(text) {}

  Status parse();
  Mesh& mesh() { return mesh_; }
  std::vector<std::string>& warnings() { return warnings_; }
  std::size_t facesRead() const { return faces_read_; }
  std::size_t vertexRecords() const { return mesh_.vertices.position.size(); }

 private:
  Status parseLine(Cursor c);
  Status parseVertex(Cursor& c);
  Status parseFace(Cursor& c);
  Status resolveIndex(int64_t raw, std::size_t count, IndexBound& bound, const char* what, int64_t& out);
  Status badToken(std::string_view keyword, std::string_view tok) const {
    return Status(ErrorCode::kBadToken, where() + "'" + std::string(keyword) + "' line: '" + shortToken(tok) +
                                            "' is not a number");
  }
  std::string where() const { return path_ + ":" + std::to_string(line_) + ": "; }
  Status finish();
  void loadTexture();

  const std::string& path_;
  const std::string& text_;
  std::size_t line_ = 0;
  Mesh mesh_;
  std::vector<std::string> warnings_;
  std::vector<Eigen::Vector3f> colors_;
  std::size_t colored_vertices_ = 0;
  float max_color_ = 0.f;
  std::size_t faces_read_ = 0;
  std::size_t degenerate_faces_ = 0;
  bool all_uv_ = true;
  bool any_uv_ = false;
  bool all_vn_ = true;
  bool any_vn_ = false;
  IndexBound v_bound_, vt_bound_, vn_bound_;
  std::vector<Corner> corners_;
  std::vector<std::string> mtllibs_;
  std::vector<std::string> used_materials_;
  std::size_t unknown_lines_ = 0;
  std::string first_unknown_;
};

Status ObjParser::parse() {
  const char* data = text_.data();
  const std::size_t size = text_.size();
  std::size_t pos = 0;
  std::size_t physical = 0;
  std::string joined;
  while (pos < size) {
    std::size_t nl = text_.find('\n', pos);
    if (nl == std::string::npos) nl = size;
    ++physical;
    line_ = physical;
    const char* s = data + pos;
    const char* e = data + nl;
    pos = nl + 1;
    while (e > s && isBlank(e[-1])) --e;
    if (e > s && e[-1] == '\\') {
      joined.assign(s, e - 1);
      while (pos < size) {
        nl = text_.find('\n', pos);
        if (nl == std::string::npos) nl = size;
        ++physical;
        const char* s2 = data + pos;
        const char* e2 = data + nl;
        pos = nl + 1;
        while (e2 > s2 && isBlank(e2[-1])) --e2;
        joined.push_back(' ');
        if (e2 > s2 && e2[-1] == '\\') {
          joined.append(s2, e2 - 1);
          continue;
        }
        joined.append(s2, e2);
        break;
      }
      s = joined.data();
      e = s + joined.size();
    }
    Status st = parseLine(Cursor{s, e});
    if (!st.ok()) return st;
  }
  return finish();
}

Status ObjParser::parseLine(Cursor c) {
  if (c.atEnd()) return Status();
  const std::string_view keyword = c.token();
  if (keyword == "v") return parseVertex(c);
  if (keyword == "f") return parseFace(c);
  if (keyword == "vt") {
    double uvw[3] = {0, 0, 0};
    int n = 0;
    for (; n < 3; ++n) {
      const NumberResult r = parseNumber(c, uvw[n]);
      if (r == NumberResult::kEnd) break;
      if (r == NumberResult::kBad) return badToken(keyword, c.peekToken());
    }
    if (n == 0) return Status(ErrorCode::kBadToken, where() + "'vt' line has no coordinates");
    if (!c.atEnd()) return badToken(keyword, c.peekToken());
    if (!std::isfinite(uvw[0]) || !std::isfinite(uvw[1]))
      return Status(ErrorCode::kNonFinite, where() + "'vt' has a non-finite coordinate");
    mesh_.uv.emplace_back(uvw[0], uvw[1]);
    return Status();
  }
  if (keyword == "vn") {
    double xyz[3];
    for (int i = 0; i < 3; ++i) {
      const NumberResult r = parseNumber(c, xyz[i]);
      if (r == NumberResult::kBad) return badToken(keyword, c.peekToken());
      if (r == NumberResult::kEnd)
        return Status(ErrorCode::kBadToken, where() + "'vn' line needs 3 numbers, found " + std::to_string(i));
    }
    if (!c.atEnd()) return badToken(keyword, c.peekToken());
    if (!std::isfinite(xyz[0]) || !std::isfinite(xyz[1]) || !std::isfinite(xyz[2]))
      return Status(ErrorCode::kNonFinite, where() + "'vn' has a non-finite coordinate");
    mesh_.corner_normal_pool.emplace_back(xyz[0], xyz[1], xyz[2]);
    return Status();
  }
  if (keyword == "usemtl") {
    std::string name(c.rest());
    if (std::find(used_materials_.begin(), used_materials_.end(), name) == used_materials_.end())
      used_materials_.push_back(std::move(name));
    return Status();
  }
  if (keyword == "mtllib") {
    std::string rest(c.rest());
    if (!rest.empty()) mtllibs_.push_back(std::move(rest));
    return Status();
  }
  if (keyword == "g" || keyword == "o" || keyword == "s" || keyword == "l" || keyword == "p") return Status();
  if (unknown_lines_++ == 0) first_unknown_ = shortToken(keyword);
  return Status();
}

Status ObjParser::parseVertex(Cursor& c) {
  double values[7];
  int n = 0;
  for (; n < 7; ++n) {
    const NumberResult r = parseNumber(c, values[n]);
    if (r == NumberResult::kEnd) break;
    if (r == NumberResult::kBad) return badToken("v", c.peekToken());
  }
  if (n < 3) return Status(ErrorCode::kBadToken, where() + "'v' line needs 3 coordinates, found " + std::to_string(n));
  if (!c.atEnd()) return badToken("v", c.peekToken());
  if (!std::isfinite(values[0]) || !std::isfinite(values[1]) || !std::isfinite(values[2]))
    return Status(ErrorCode::kNonFinite, where() + "vertex " + std::to_string(mesh_.vertices.position.size() + 1) +
                                             " has a non-finite coordinate");
  if (mesh_.vertices.position.size() >= std::numeric_limits<uint32_t>::max())
    return Status(ErrorCode::kCountTooLarge, where() + "more than 2^32-1 vertices");
  mesh_.vertices.position.emplace_back(values[0], values[1], values[2]);
  if (n >= 6) {
    if (!std::isfinite(values[3]) || !std::isfinite(values[4]) || !std::isfinite(values[5]))
      return Status(ErrorCode::kNonFinite, where() + "vertex colour is not finite");
    if (colors_.size() + 1 < mesh_.vertices.position.size())
      colors_.resize(mesh_.vertices.position.size() - 1, Eigen::Vector3f::Zero());
    const Eigen::Vector3f rgb(static_cast<float>(values[3]), static_cast<float>(values[4]),
                              static_cast<float>(values[5]));
    colors_.push_back(rgb);
    max_color_ = std::max(max_color_, rgb.maxCoeff());
    ++colored_vertices_;
  } else if (!colors_.empty()) {
    colors_.push_back(Eigen::Vector3f::Zero());
  }
  return Status();
}

Status ObjParser::resolveIndex(int64_t raw, std::size_t count, IndexBound& bound, const char* what, int64_t& out) {
  if (raw > 0) {
    if (raw > static_cast<int64_t>(std::numeric_limits<uint32_t>::max()))
      return Status(ErrorCode::kIndexOutOfRange, where() + what + " index " + std::to_string(raw) + " is out of range");
    out = raw - 1;
    bound.note(out, line_);
    return Status();
  }
  if (raw < 0 && -raw <= static_cast<int64_t>(count)) {
    out = static_cast<int64_t>(count) + raw;
    return Status();
  }
  return Status(ErrorCode::kIndexOutOfRange, where() + what + " index " + std::to_string(raw) +
                                                 (raw == 0 ? " (OBJ indices start at 1)"
                                                           : " is out of range (" + std::to_string(count) +
                                                                 " defined so far)"));
}

Status ObjParser::parseFace(Cursor& c) {
  ++faces_read_;
  corners_.clear();
  bool face_uv = true;
  bool face_vn = true;
  while (!c.atEnd()) {
    const std::string_view tok = c.token();
    const char* p = tok.data();
    const char* e = p + tok.size();
    int64_t raw[3] = {0, 0, 0};
    bool has[3] = {false, false, false};
    for (int k = 0; k < 3; ++k) {
      if (k > 0) {
        if (p == e) break;
        if (*p != '/') return Status(ErrorCode::kBadToken, where() + "'f' line: bad corner '" + shortToken(tok) + "'");
        ++p;
        if (k == 1 && p < e && *p == '/') continue;  // v//vn
      }
      if (p < e && *p == '+') ++p;
      auto [ptr, ec] = std::from_chars(p, e, raw[k]);
      if (ec != std::errc() || ptr == p)
        return Status(ErrorCode::kBadToken, where() + "'f' line: bad corner '" + shortToken(tok) + "'");
      p = ptr;
      has[k] = true;
    }
    if (p != e) return Status(ErrorCode::kBadToken, where() + "'f' line: bad corner '" + shortToken(tok) + "'");
    Corner corner{-1, -1, -1};
    Status st = resolveIndex(raw[0], mesh_.vertices.position.size(), v_bound_, "vertex", corner.v);
    if (!st.ok()) return st;
    if (has[1]) {
      st = resolveIndex(raw[1], mesh_.uv.size(), vt_bound_, "texture coordinate", corner.vt);
      if (!st.ok()) return st;
    } else {
      face_uv = false;
    }
    if (has[2]) {
      st = resolveIndex(raw[2], mesh_.corner_normal_pool.size(), vn_bound_, "normal", corner.vn);
      if (!st.ok()) return st;
    } else {
      face_vn = false;
    }
    corners_.push_back(corner);
  }
  if (corners_.size() < 3) {
    ++degenerate_faces_;
    return Status();
  }
  any_uv_ |= face_uv;
  any_vn_ |= face_vn;
  if (!face_uv && all_uv_) {
    all_uv_ = false;
    mesh_.corner_uv.clear();
    mesh_.corner_uv.shrink_to_fit();
  }
  if (!face_vn && all_vn_) {
    all_vn_ = false;
    mesh_.corner_normal.clear();
    mesh_.corner_normal.shrink_to_fit();
  }
  const Corner& c0 = corners_[0];
  for (std::size_t i = 1; i + 1 < corners_.size(); ++i) {
    const Corner& c1 = corners_[i];
    const Corner& c2 = corners_[i + 1];
    mesh_.triangles.push_back(
        {static_cast<uint32_t>(c0.v), static_cast<uint32_t>(c1.v), static_cast<uint32_t>(c2.v)});
    if (all_uv_)
      mesh_.corner_uv.push_back(
          {static_cast<uint32_t>(c0.vt), static_cast<uint32_t>(c1.vt), static_cast<uint32_t>(c2.vt)});
    if (all_vn_)
      mesh_.corner_normal.push_back(
          {static_cast<uint32_t>(c0.vn), static_cast<uint32_t>(c1.vn), static_cast<uint32_t>(c2.vn)});
  }
  return Status();
}

Status ObjParser::finish() {
  const std::size_t nv = mesh_.vertices.position.size();
  if (nv == 0) return Status(ErrorCode::kEmptyFile, path_ + ": no vertices ('v' lines)");
  auto checkBound = [&](const IndexBound& bound, std::size_t count, const char* what) {
    if (bound.max >= 0 && static_cast<std::size_t>(bound.max) >= count)
      return Status(ErrorCode::kIndexOutOfRange, path_ + ":" + std::to_string(bound.line) + ": " + what + " index " +
                                                     std::to_string(bound.max + 1) + " is out of range (file has " +
                                                     std::to_string(count) + ")");
    return Status();
  };
  Status st = checkBound(v_bound_, nv, "vertex");
  if (!st.ok()) return st;
  st = checkBound(vt_bound_, mesh_.uv.size(), "texture coordinate");
  if (!st.ok()) return st;
  st = checkBound(vn_bound_, mesh_.corner_normal_pool.size(), "normal");
  if (!st.ok()) return st;

  if (mesh_.triangles.empty()) {
    mesh_.corner_uv.clear();
    mesh_.corner_normal.clear();
  } else {
    if (!all_uv_ && any_uv_)
      warnings_.push_back("some faces have no texture coordinates; per-corner uv dropped");
    if (!all_vn_ && any_vn_) warnings_.push_back("some faces have no normals; per-corner normals dropped");
  }
  if (colored_vertices_ == nv) {
    if (max_color_ > 1.f) {
      for (Eigen::Vector3f& c : colors_) c /= 255.f;
      warnings_.push_back("vertex colours above 1 read as 0..255");
    }
    mesh_.vertices.color = std::move(colors_);
  } else if (colored_vertices_ > 0) {
    warnings_.push_back(std::to_string(colored_vertices_) + " of " + std::to_string(nv) +
                        " vertices have colours; colours dropped");
  }
  if (degenerate_faces_ > 0)
    warnings_.push_back(std::to_string(degenerate_faces_) + " faces with fewer than 3 corners skipped");
  if (unknown_lines_ > 0)
    warnings_.push_back(std::to_string(unknown_lines_) + " lines with unsupported keywords ignored (first: '" +
                        first_unknown_ + "')");
  loadTexture();
  return Status();
}

void ObjParser::loadTexture() {
  if (mtllibs_.empty()) return;
  const fs::path folder = fs::path(path_).parent_path();
  std::vector<Material> materials;
  for (const std::string& lib : mtllibs_) {
    std::error_code ec;
    if (fs::exists(folder / lib, ec)) {
      readMtl(folder / lib, materials, warnings_);
      continue;
    }
    // "mtllib a.mtl b.mtl" names several files.
    Cursor c{lib.data(), lib.data() + lib.size()};
    bool any = false;
    while (!c.atEnd()) {
      const fs::path one = folder / std::string(c.token());
      if (fs::exists(one, ec)) {
        readMtl(one, materials, warnings_);
        any = true;
      }
    }
    if (!any) warnings_.push_back("material library " + (folder / lib).string() + " not found");
  }
  const Material* chosen = nullptr;
  std::size_t textured_used = 0;
  for (const std::string& name : used_materials_) {
    for (const Material& m : materials) {
      if (m.name == name && !m.map_kd.empty()) {
        if (!chosen) chosen = &m;
        if (m.map_kd != chosen->map_kd) ++textured_used;
        break;
      }
    }
  }
  if (textured_used > 0)
    warnings_.push_back(std::to_string(textured_used + 1) + " textured materials are used; only " + chosen->map_kd +
                        " is loaded");
  if (!chosen) {
    for (const Material& m : materials) {
      if (!m.map_kd.empty()) {
        chosen = &m;
        break;
      }
    }
  }
  if (!chosen) return;
  std::error_code ec;
  fs::path texture = chosen->folder / chosen->map_kd;
  if (!fs::exists(texture, ec) && chosen->map_kd.find('\\') != std::string::npos) {
    std::string slashed = chosen->map_kd;
    std::replace(slashed.begin(), slashed.end(), '\\', '/');
    if (fs::exists(chosen->folder / slashed, ec)) texture = chosen->folder / slashed;
  }
  mesh_.texture_path = texture.lexically_normal().string();
  if (!fs::exists(texture, ec)) {
    warnings_.push_back("texture " + mesh_.texture_path + " (map_Kd of '" + chosen->name + "') not found");
    return;
  }
  if (lowerCaseExtension(texture.string()) != ".png") {
    warnings_.push_back("texture " + mesh_.texture_path + " is not a PNG; not loaded");
    return;
  }
  Result<Image> image = readPng(mesh_.texture_path);
  if (!image.ok()) {
    warnings_.push_back("texture not loaded: " + image.status().message());
    return;
  }
  mesh_.texture = std::move(*image);
}

}  // namespace

Result<Mesh> readObj(const std::string& path, ReadReport* report) {
  if (report) {
    *report = ReadReport{};
    report->format = "obj";
  }
  Result<std::string> bytes = readFile(path);
  if (!bytes.ok()) return bytes.status();
  if (bytes->empty()) return Status(ErrorCode::kEmptyFile, path + ": empty file (0 bytes)");
  ObjParser parser(path, *bytes);
  Status st = parser.parse();
  if (!st.ok()) return st;
  Mesh& mesh = parser.mesh();
  if (report) {
    report->vertex_records = parser.vertexRecords();
    report->faces_read = parser.facesRead();
    report->triangles = mesh.triangles.size();
    report->warnings = std::move(parser.warnings());
  }
  return std::move(mesh);
}

}  // namespace surfelwave
