// The Python module `surfelwave`: the public API on numpy arrays (pybind11). Like the CLI it is a
// shell: it turns dicts of arrays into SurfelSets and back, a failed Status into surfelwave.Error,
// and reports into dicts with the keys of the CLI's --json output. The GIL is released while the
// library works, so Python threads (and Dask) run calls side by side.
#include <omp.h>
#include <pybind11/eval.h>
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>
#include <pybind11/stl/filesystem.h>

#include <chrono>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "surfelwave/codec.h"
#include "surfelwave/generate.h"
#include "surfelwave/geodesic.h"
#include "surfelwave/io.h"
#include "surfelwave/mapping.h"
#include "surfelwave/metrics.h"
#include "surfelwave/prep.h"
#include "surfelwave/render.h"

namespace py = pybind11;
namespace sw = surfelwave;

namespace {

// ---- Errors ----

// A failed Status on its way to Python, where it becomes surfelwave.Error.
struct StatusError {
  sw::Status status;
};

void check(const sw::Status& status) {
  if (!status.ok()) throw StatusError{status};
}

template <class T>
T take(sw::Result<T>&& result) {
  check(result.status());
  return std::move(result).value();
}

constexpr const char* kErrorClassSource = R"(
class Error(RuntimeError):
    """A failure the library reported: `code` is its stable error number (e.g. 202), `code_name`
    its stable name (e.g. "truncated"; see surfelwave.ERROR_CODES) and `message` the library's text,
    which names the file, element and byte offset at fault where there is one."""

    def __init__(self, message, code=0, code_name="unknown"):
        super().__init__(message)
        self.message = message
        self.code = code
        self.code_name = code_name

    def __str__(self):
        return f"error {self.code} ({self.code_name}): {self.message}"

    def __reduce__(self):
        return (type(self), (self.message, self.code, self.code_name))
)";

// surfelwave.Error, created once and kept for the life of the process.
py::handle errorClass(py::module_* m = nullptr) {
  static py::handle error;
  if (m) {
    py::dict scope;
    scope["__name__"] = m->attr("__name__");
    py::exec(kErrorClassSource, scope);
    error = py::object(scope["Error"]).release();
  }
  return error;
}

// ---- Arrays in ----

py::array asArray(py::handle value) { return py::module_::import("numpy").attr("asarray")(value); }

std::string shapeText(const py::array& a) {
  std::string s = "(";
  for (py::ssize_t d = 0; d < a.ndim(); ++d) s += (d ? ", " : "") + std::to_string(a.shape(d));
  return s + (a.ndim() == 1 ? ",)" : ")");
}

std::string dtypeText(const py::array& a) { return py::str(a.dtype()).cast<std::string>(); }

// `value` as a C-contiguous float64 array of shape (rows, 3), or (rows,) when cols == 0; rows < 0
// accepts any count. Real dtypes convert; anything else is a TypeError, a wrong shape a ValueError.
py::array_t<double, py::array::c_style> realArray(py::handle value, const std::string& name, py::ssize_t rows,
                                                  int cols) {
  py::array a = asArray(value);
  const char kind = a.dtype().kind();
  if (kind != 'f' && kind != 'i' && kind != 'u')
    throw py::type_error(name + ": expected an array of real numbers, got dtype " + dtypeText(a));
  const bool shape_ok = cols == 0 ? a.ndim() == 1 && (rows < 0 || a.shape(0) == rows)
                                  : a.ndim() == 2 && a.shape(1) == cols && (rows < 0 || a.shape(0) == rows);
  if (!shape_ok) {
    const std::string n = rows < 0 ? "N" : std::to_string(rows);
    throw py::value_error(name + ": expected shape " + (cols == 0 ? "(" + n + ",)" : "(" + n + ", 3)") + ", got " +
                          shapeText(a));
  }
  py::array_t<double, py::array::c_style> out = py::array_t<double, py::array::c_style | py::array::forcecast>(a);
  const double* v = out.data();
  for (py::ssize_t i = 0; i < out.size(); ++i)
    if (!std::isfinite(v[i]))
      throw py::value_error(name + (cols ? ": row " : ": entry ") + std::to_string(cols ? i / cols : i) +
                            " is not finite");
  return out;
}

std::vector<Eigen::Vector3d> vectorRows(py::handle value, const std::string& name, py::ssize_t rows) {
  py::array_t<double, py::array::c_style> a = realArray(value, name, rows, 3);
  std::vector<Eigen::Vector3d> out(std::size_t(a.shape(0)));
  const double* v = a.data();
  for (std::size_t i = 0; i < out.size(); ++i) out[i] = {v[3 * i], v[3 * i + 1], v[3 * i + 2]};
  return out;
}

// uint8 (0..255, read as c / 255 like the PLY reader) or floats in 0..1.
std::vector<Eigen::Vector3f> colorRows(py::handle value, py::ssize_t rows) {
  py::array a = asArray(value);
  const char kind = a.dtype().kind();
  const bool bytes = kind == 'u' && a.itemsize() == 1;
  if (!bytes && kind != 'f')
    throw py::type_error("colors: expected uint8 (0..255) or floats (0..1), got dtype " + dtypeText(a));
  py::array_t<double, py::array::c_style> c = realArray(a, "colors", rows, 3);
  std::vector<Eigen::Vector3f> out(std::size_t(c.shape(0)));
  const double* v = c.data();
  for (std::size_t i = 0; i < out.size(); ++i)
    for (int k = 0; k < 3; ++k) {
      const double x = v[3 * i + std::size_t(k)];
      if (!bytes && !(x >= 0.0 && x <= 1.0))
        throw py::value_error("colors: float colours must lie in [0, 1]; row " + std::to_string(i) + " has " +
                              std::to_string(x));
      out[i][k] = bytes ? float(x) / 255.0f : float(x);
    }
  return out;
}

sw::ScalarType scalarTypeOf(const py::array& a) {
  const char kind = a.dtype().kind();
  const auto size = a.itemsize();
  if (kind == 'i' && size == 1) return sw::ScalarType::kInt8;
  if (kind == 'u' && size == 1) return sw::ScalarType::kUInt8;
  if (kind == 'i' && size == 2) return sw::ScalarType::kInt16;
  if (kind == 'u' && size == 2) return sw::ScalarType::kUInt16;
  if (kind == 'i' && size == 4) return sw::ScalarType::kInt32;
  if (kind == 'u' && size == 4) return sw::ScalarType::kUInt32;
  if (kind == 'f' && size == 4) return sw::ScalarType::kFloat32;
  return sw::ScalarType::kFloat64;
}

bool isMapping(py::handle value) {
  return py::isinstance(value, py::module_::import("collections.abc").attr("Mapping"));
}

const char* const kSurfelKeys = "positions, normals, colors, radii, extra, faces";

// A dict of arrays (see the module docstring) as a SurfelSet; "faces" is ignored here.
sw::SurfelSet surfelsFromDict(py::handle surfels, const std::string& what = "surfels") {
  if (!isMapping(surfels))
    throw py::type_error(what + ": expected a dict with 'positions' (N, 3) and optionally 'normals', 'colors', "
                                "'radii', 'extra'; got " + py::str(py::type::of(surfels)).cast<std::string>());
  py::dict d = py::dict(py::reinterpret_borrow<py::object>(surfels));
  for (auto [key, value] : d) {
    const std::string k = py::str(key);
    if (k != "positions" && k != "normals" && k != "colors" && k != "radii" && k != "extra" && k != "faces")
      throw py::value_error(what + ": unknown key '" + k + "' (expected " + kSurfelKeys + ")");
  }
  if (!d.contains("positions") || d["positions"].is_none())
    throw py::value_error(what + ": needs 'positions', an (N, 3) array");
  sw::SurfelSet s;
  s.position = vectorRows(d["positions"], "positions", -1);
  const auto n = py::ssize_t(s.position.size());
  auto present = [&](const char* key) { return d.contains(key) && !d[key].is_none(); };
  if (present("normals")) s.normal = vectorRows(d["normals"], "normals", n);
  if (present("colors")) s.color = colorRows(d["colors"], n);
  if (present("radii")) {
    py::array_t<double, py::array::c_style> r = realArray(d["radii"], "radii", n, 0);
    s.radius.assign(r.data(), r.data() + r.size());
    for (std::size_t i = 0; i < s.radius.size(); ++i)
      if (s.radius[i] < 0.0) throw py::value_error("radii: entry " + std::to_string(i) + " is negative");
  }
  if (present("extra")) {
    if (!isMapping(d["extra"]))
      throw py::type_error("extra: expected a dict of name -> (N,) array");
    for (auto [key, value] : py::dict(d["extra"])) {
      const std::string name = py::str(key);
      py::array a = asArray(value);
      py::array_t<double, py::array::c_style> v = realArray(a, "extra['" + name + "']", n, 0);
      s.setExtra({name, scalarTypeOf(a), std::vector<double>(v.data(), v.data() + v.size())});
    }
  }
  return s;
}

// The dict's "faces" (M, 3) as triangles, each index naming one of n vertices.
std::vector<std::array<uint32_t, 3>> facesFromDict(py::handle surfels, std::size_t n) {
  py::dict d = py::dict(py::reinterpret_borrow<py::object>(surfels));
  if (!d.contains("faces") || d["faces"].is_none()) return {};
  py::array a = asArray(d["faces"]);
  if (a.dtype().kind() != 'i' && a.dtype().kind() != 'u')
    throw py::type_error("faces: expected an integer array, got dtype " + dtypeText(a));
  if (a.ndim() != 2 || a.shape(1) != 3) throw py::value_error("faces: expected shape (M, 3), got " + shapeText(a));
  py::array_t<int64_t, py::array::c_style> f = py::array_t<int64_t, py::array::c_style | py::array::forcecast>(a);
  std::vector<std::array<uint32_t, 3>> out(std::size_t(f.shape(0)));
  const int64_t* v = f.data();
  for (std::size_t t = 0; t < out.size(); ++t)
    for (int k = 0; k < 3; ++k) {
      const int64_t index = v[3 * t + std::size_t(k)];
      if (index < 0 || uint64_t(index) >= n)
        throw py::value_error("faces: face " + std::to_string(t) + " names vertex " + std::to_string(index) + " of " +
                              std::to_string(n));
      out[t][std::size_t(k)] = uint32_t(index);
    }
  return out;
}

// ---- Arrays out ----

py::array_t<double> vectorArray(const std::vector<Eigen::Vector3d>& rows) {
  py::array_t<double> a({py::ssize_t(rows.size()), py::ssize_t(3)});
  double* out = a.mutable_data();
  for (std::size_t i = 0; i < rows.size(); ++i)
    for (int k = 0; k < 3; ++k) out[3 * i + std::size_t(k)] = rows[i][k];
  return a;
}

py::array numpyArrayOf(const std::vector<double>& values, sw::ScalarType type) {
  py::array_t<double> doubles(py::ssize_t(values.size()), values.data());
  const char* dtype = "float64";
  switch (type) {
    case sw::ScalarType::kInt8: dtype = "int8"; break;
    case sw::ScalarType::kUInt8: dtype = "uint8"; break;
    case sw::ScalarType::kInt16: dtype = "int16"; break;
    case sw::ScalarType::kUInt16: dtype = "uint16"; break;
    case sw::ScalarType::kInt32: dtype = "int32"; break;
    case sw::ScalarType::kUInt32: dtype = "uint32"; break;
    case sw::ScalarType::kFloat32: dtype = "float32"; break;
    case sw::ScalarType::kFloat64: break;
  }
  return doubles.attr("astype")(dtype);
}

py::dict surfelsToDict(const sw::SurfelSet& s, const std::vector<std::array<uint32_t, 3>>* faces = nullptr) {
  py::dict d;
  d["positions"] = vectorArray(s.position);
  if (s.hasNormals()) d["normals"] = vectorArray(s.normal);
  if (s.hasColors()) {
    py::array_t<float> c({py::ssize_t(s.size()), py::ssize_t(3)});
    float* out = c.mutable_data();
    for (std::size_t i = 0; i < s.size(); ++i)
      for (int k = 0; k < 3; ++k) out[3 * i + std::size_t(k)] = s.color[i][k];
    d["colors"] = c;
  }
  if (s.hasRadii()) d["radii"] = py::array_t<double>(py::ssize_t(s.size()), s.radius.data());
  if (!s.extra.empty()) {
    py::dict extra;
    for (const sw::ExtraProperty& p : s.extra) extra[py::str(p.name)] = numpyArrayOf(p.values, p.type);
    d["extra"] = extra;
  }
  if (faces && !faces->empty()) {
    py::array_t<int64_t> f({py::ssize_t(faces->size()), py::ssize_t(3)});
    int64_t* out = f.mutable_data();
    for (std::size_t t = 0; t < faces->size(); ++t)
      for (int k = 0; k < 3; ++k) out[3 * t + std::size_t(k)] = (*faces)[t][std::size_t(k)];
    d["faces"] = f;
  }
  return d;
}

// A number for a report: the CLI's JSON writes a non-finite one as null, this gives None.
py::object number(double value) { return std::isfinite(value) ? py::object(py::float_(value)) : py::none(); }

py::dict stagesDict(const std::vector<sw::StageTime>& stages) {
  py::dict d;
  for (const sw::StageTime& t : stages) d[py::str(t.stage)] = t.ms;
  return d;
}

void warn(const std::string& message) {
  if (PyErr_WarnEx(PyExc_UserWarning, message.c_str(), 1) != 0) throw py::error_already_set();
}

void warnAll(const std::string& path, const sw::ReadReport& report) {
  for (const std::string& w : report.warnings) warn(path + ": " + w);
}

// ---- Options ----

void checkThreads(std::optional<int> threads) {
  if (threads && *threads < 1) throw py::value_error("threads: must be at least 1, got " + std::to_string(*threads));
}

// OpenMP threads of the calling thread for one call (the results do not depend on it).
class ThreadCount {
 public:
  explicit ThreadCount(std::optional<int> threads) {
    if (!threads) return;
    saved_ = omp_get_max_threads();
    omp_set_num_threads(*threads);
  }
  ~ThreadCount() {
    if (saved_ > 0) omp_set_num_threads(saved_);
  }
  ThreadCount(const ThreadCount&) = delete;
  ThreadCount& operator=(const ThreadCount&) = delete;

 private:
  int saved_ = 0;
};

double millisecondsSince(std::chrono::steady_clock::time_point start) {
  return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count();
}

template <class T>
T choice(const std::string& name, const std::string& value, std::initializer_list<std::pair<const char*, T>> options) {
  std::string names;
  for (const auto& [text, v] : options) {
    if (value == text) return v;
    names += (names.empty() ? "" : ", ") + std::string("'") + text + "'";
  }
  throw py::value_error(name + ": expected one of " + names + ", got '" + value + "'");
}

// ---- The functions ----

// What `read(path, &report)` returns, read with the GIL released; the reader's warnings go to
// Python's warnings.
template <class Read>
auto readWarned(const std::filesystem::path& file, Read&& read) {
  const std::string path = file.string();
  sw::ReadReport report;
  auto result = [&] {
    py::gil_scoped_release release;
    return read(path, &report);
  }();
  auto value = take(std::move(result));
  warnAll(path, report);
  return value;
}

py::dict pyRead(const std::filesystem::path& file) {
  const sw::Mesh m = readWarned(file, [](const std::string& path, sw::ReadReport* report) { return sw::readMesh(path, report); });
  return surfelsToDict(m.vertices, &m.triangles);
}

py::dict pyLoadSurfels(const std::filesystem::path& file) {
  const sw::SurfelSet s =
      readWarned(file, [](const std::string& path, sw::ReadReport* report) { return sw::loadSurfels(path, report); });
  return surfelsToDict(s);
}

void pyWrite(const std::filesystem::path& path, py::object surfels, bool faces, const std::string& encoding,
             const std::string& precision, const std::vector<std::string>& comments) {
  const sw::SurfelSet s = surfelsFromDict(surfels);
  const std::vector<std::array<uint32_t, 3>> triangles =
      faces ? facesFromDict(surfels, s.size()) : std::vector<std::array<uint32_t, 3>>{};
  sw::PlyWriteOptions options;
  options.encoding = choice<sw::PlyEncoding>("encoding", encoding,
                                             {{"binary", sw::PlyEncoding::kBinaryLittleEndian},
                                              {"binary_big_endian", sw::PlyEncoding::kBinaryBigEndian},
                                              {"ascii", sw::PlyEncoding::kAscii}});
  options.precision = choice<sw::PositionPrecision>("precision", precision,
                                                    {{"auto", sw::PositionPrecision::kAuto},
                                                     {"float", sw::PositionPrecision::kFloat},
                                                     {"double", sw::PositionPrecision::kDouble}});
  options.comments = comments;
  py::gil_scoped_release release;
  check(triangles.empty() ? sw::writePly(path.string(), s, options)
                         : sw::writePlyMesh(path.string(), s, triangles, options));
}

py::dict pyGenerate(const std::string& shape, std::size_t count, uint64_t seed, int resolution) {
  if (count < 1) throw py::value_error("count: must be at least 1");
  if (resolution < 1) throw py::value_error("resolution: must be at least 1");
  sw::SurfelSet s;
  {
    py::gil_scoped_release release;
    const sw::Mesh mesh = take(sw::generateMesh(shape, resolution));
    s = take(sw::surfelize(mesh, {.count = count, .seed = seed}));
  }
  return surfelsToDict(s);
}

py::tuple pyCompress(py::object surfels, py::object positions, py::object normals, py::object colors, py::object radii,
                     std::optional<double> bpp, std::optional<std::size_t> bytes, std::optional<double> max_error,
                     bool color, bool joint_color, double color_weight, std::optional<double> color_share,
                     double color_importance, std::optional<int> color_level_offset, std::optional<double> snap_plane, std::size_t refs, std::optional<int> level_offset, bool trim_holes,
                     bool drop_outliers, bool refine_hint, bool allow_folds, const std::string& frames, double area_warp,
                     bool fit_cells, const std::string& optimize, py::object sphere, bool map_quality,
                     std::optional<int> threads) {
  checkThreads(threads);
  const auto start = std::chrono::steady_clock::now();
  sw::SurfelSet s;
  if (!surfels.is_none()) {
    if (!positions.is_none() || !normals.is_none() || !colors.is_none() || !radii.is_none())
      throw py::value_error("compress: give either a surfels dict or positions=, normals=, ... arrays, not both");
    s = surfelsFromDict(surfels);
  } else {
    py::dict d;
    d["positions"] = positions;
    d["normals"] = normals;
    d["colors"] = colors;
    d["radii"] = radii;
    s = surfelsFromDict(d);
  }
  if (int(bpp.has_value()) + int(bytes.has_value()) + int(max_error.has_value()) > 1)
    throw py::value_error("compress: give at most one of bpp=, bytes=, max_error=");
  sw::CompressOptions options;
  if (bpp && !(*bpp > 0.0)) throw py::value_error("bpp: must be positive");
  if (bytes && *bytes == 0) throw py::value_error("bytes: must be positive");
  if (max_error && !(*max_error > 0.0)) throw py::value_error("max_error: must be positive");
  if (!(color_weight > 0.0)) throw py::value_error("color_weight: must be positive");
  if (color_share && !(*color_share >= 0.0 && *color_share < 1.0)) throw py::value_error("color_share: must be in [0, 1)");
  if (!(color_importance >= 0.0)) throw py::value_error("color_importance: must not be negative");
  if (color_level_offset && (*color_level_offset < 0 || *color_level_offset > 2))
    throw py::value_error("color_level_offset: must be 0, 1, 2 or None (automatic)");
  if (snap_plane && !(*snap_plane > 0.0 && std::isfinite(*snap_plane)))
    throw py::value_error("snap_plane: must be positive or None (automatic)");
  if (refs < 3) throw py::value_error("refs: must be at least 3");
  options.bits_per_surfel = bpp.value_or(0.0);
  options.bytes = bytes.value_or(0);
  options.max_error = max_error.value_or(0.0);
  options.color = color;
  options.joint_color = joint_color;
  options.color_weight = color_weight;
  options.color_share = color_share.value_or(-1.0);
  options.color_importance = color_importance;
  options.color_level_offset = color_level_offset;
  options.snap_plane_factor = snap_plane;
  options.level_offset = level_offset;  // None: chosen per file
  options.mapping.references = refs;
  options.trim_holes = trim_holes;
  options.drop_outliers = drop_outliers;
  options.refine_hint = refine_hint;
  options.allow_folds = allow_folds;
  options.measure_map_quality = map_quality;
  if (!(area_warp >= 0.0 && area_warp <= 1.0)) throw py::value_error("area_warp must be 0..1 (radians)");
  options.area_warp = area_warp;
  options.fit_cells = fit_cells;
  options.frames = choice<sw::DetailFrames>(
      "frames", frames,
      {{"auto", sw::DetailFrames::kAuto}, {"local", sw::DetailFrames::kLocal}, {"xyz", sw::DetailFrames::kXyz}});
  options.optimize = choice<sw::Optimize>(
      "optimize", optimize,
      {{"balanced", sw::Optimize::kBalanced}, {"d2", sw::Optimize::kD2}, {"e-rms", sw::Optimize::kErms}});
  if (!sphere.is_none()) options.sphere = vectorRows(sphere, "sphere", py::ssize_t(s.size()));

  sw::CompressReport report;
  std::vector<uint8_t> file;
  {
    py::gil_scoped_release release;
    ThreadCount thread_count(threads);
    file = take(sw::compress(s, options, &report));
  }
  py::dict r;
  r["surfels_in"] = report.surfels_in;
  r["level"] = report.level;
  r["grid_vertices"] = report.grid_vertices;
  r["channels"] = report.channels;
  r["bytes"] = report.bytes;
  r["header_bytes"] = report.header_bytes;
  r["bits_per_surfel"] = report.bits_per_surfel;
  r["planes"] = report.planes;
  r["mapping_error_rms"] = number(report.mapping.mapping_error_rms);
  r["folded_fraction"] = number(report.mapping.folded_fraction);
  r["resample_fallback"] = report.resample_fallback;
  r["cell_fit_vertices"] = report.cell_fit_vertices;
  r["cell_fit_shift_dbb"] = report.cell_fit_shift_dbb;
  r["local_frames"] = report.local_frames;
  r["flipped_grid_fraction"] = number(report.flipped_grid_fraction);
  r["area_warp_steps"] = report.area_warp_steps;
  r["area_warp_halvings"] = report.area_warp_halvings;
  r["area_warp_used"] = report.area_warp_used;
  r["area_spread_before"] = number(report.area_spread_before);
  r["area_spread_after"] = number(report.area_spread_after);
  r["trimmed_vertices"] = report.trimmed_vertices;
  r["trim_mask_bytes"] = report.trim_mask_bytes;
  r["snapped_vertices"] = report.snapped_vertices;
  r["snap_mask_bytes"] = report.snap_mask_bytes;
  r["outlier_vertices"] = report.outlier_vertices;
  r["outlier_mask_bytes"] = report.outlier_mask_bytes;
  r["level_trials"] = report.level_trials;
  r["refine"] = report.refine;
  r["split_color"] = report.split_color;
  if (report.split_color) {
    r["color_share"] = number(report.color_share);
    r["color_level"] = report.color_level;
    r["geometry_stream_bytes"] = report.geometry_stream_bytes;
    r["color_stream_bytes"] = report.color_stream_bytes;
    r["split_trials"] = report.split_trials;
    r["split_distortion"] = number(report.split_distortion);
    r["geometry_d2_loss_db"] = number(report.geometry_d2_loss_db);
  }
  r["stages"] = stagesDict(report.stages);
  if (!report.mapping.steps.empty()) r["map_steps"] = stagesDict(report.mapping.steps);
  r["ms"] = millisecondsSince(start);
  if (max_error) {
    r["e_rms_dbb"] = number(report.e_rms);
    r["max_error_met"] = report.max_error_met;
    r["rate_search_steps"] = report.rate_search_steps;
  }
  return py::make_tuple(py::bytes(reinterpret_cast<const char*>(file.data()), file.size()), r);
}

py::tuple pyDecompress(py::buffer data, std::optional<std::size_t> max_bytes, std::optional<int> level,
                       bool keep_outliers, bool keep_gaps, bool mesh_splats, std::optional<std::size_t> max_surfels,
                       std::optional<int> threads) {
  checkThreads(threads);
  const auto start = std::chrono::steady_clock::now();
  const py::buffer_info info = data.request();
  if (info.ndim != 1 || info.itemsize != 1 || (info.size > 1 && info.strides[0] != 1))
    throw py::type_error("data: expected bytes (or a contiguous buffer of bytes)");
  const std::vector<uint8_t> stream(static_cast<const uint8_t*>(info.ptr),
                                    static_cast<const uint8_t*>(info.ptr) + info.size);
  sw::DecompressOptions options;
  if (max_bytes) {
    if (*max_bytes == 0) throw py::value_error("max_bytes: must be positive");
    options.max_bytes = *max_bytes;
  }
  if (level) {
    if (*level < 0) throw py::value_error("level: must be non-negative");
    options.level = *level;
  }
  if (max_surfels) {
    if (*max_surfels == 0) throw py::value_error("max_surfels: must be positive");
    options.max_surfels = *max_surfels;
  }
  options.keep_outliers = keep_outliers;
  options.keep_gaps = keep_gaps;
  options.mesh_splats = mesh_splats;
  sw::DecompressReport report;
  sw::DecodedSurface decoded;
  {
    py::gil_scoped_release release;
    ThreadCount thread_count(threads);
    decoded = take(sw::decompress(stream.data(), stream.size(), options, &report));
  }
  py::dict r;
  r["surfels_out"] = decoded.surfels.size();
  r["surfels_in"] = report.surfels_in;
  r["coded_level"] = report.coded_level;
  r["level"] = report.level;
  r["bytes_read"] = report.bytes_read;
  r["truncated"] = report.truncated;
  r["masks_cut"] = report.masks_cut;
  r["complete"] = report.complete;
  r["planes_completed"] = report.planes_completed;
  r["trimmed_vertices"] = report.trimmed_vertices;
  r["hole_mask_level"] = report.hole_mask_level;
  r["hole_mask_deferred"] = report.hole_mask_deferred;
  r["outlier_vertices"] = report.outlier_vertices;
  r["snapped_vertices"] = report.snapped_vertices;
  r["gap_vertices"] = report.gap_vertices;
  r["stages"] = stagesDict(report.stages);
  r["ms"] = millisecondsSince(start);
  return py::make_tuple(surfelsToDict(decoded.surfels, &decoded.mesh.triangles), r);
}

py::dict pyError(py::object reference, py::object test, std::optional<double> peak, bool own_normals, bool per_point,
                 std::optional<int> threads) {
  checkThreads(threads);
  const auto start = std::chrono::steady_clock::now();
  const sw::SurfelSet ref = surfelsFromDict(reference, "reference");
  const sw::SurfelSet tst = surfelsFromDict(test, "test");
  if (peak && !(*peak > 0.0)) throw py::value_error("peak: must be positive");
  sw::PointMetrics points;
  sw::MlsError mls;
  {
    py::gil_scoped_release release;
    ThreadCount thread_count(threads);
    points = take(sw::pointMetrics(
        ref, tst, {.peak = peak.value_or(0.0), .d2_normals = own_normals ? sw::D2Normals::kOwn : sw::D2Normals::kTransferred}));
    mls = take(sw::mlsError(ref, tst));
  }
  const double d_bb = mls.d_bb;
  py::dict r;
  r["e_rms_dbb"] = number(mls.e_rms);
  r["d1_psnr"] = number(points.d1_psnr);
  r["d2_psnr"] = number(points.d2_psnr);
  r["d1_psnr_ref_to_test"] = number(points.d1_psnr_ref_to_test);
  r["d1_psnr_test_to_ref"] = number(points.d1_psnr_test_to_ref);
  r["d2_psnr_ref_to_test"] = number(points.d2_psnr_ref_to_test);
  r["d2_psnr_test_to_ref"] = number(points.d2_psnr_test_to_ref);
  r["hausdorff_dbb"] = number(points.hausdorff / d_bb);
  r["y_psnr"] = number(points.y_psnr);
  r["yuv_psnr"] = number(points.yuv_psnr);
  r["y_psnr_ref_to_test"] = number(points.y_psnr_ref_to_test);
  r["y_psnr_test_to_ref"] = number(points.y_psnr_test_to_ref);
  r["yuv_psnr_ref_to_test"] = number(points.yuv_psnr_ref_to_test);
  r["yuv_psnr_test_to_ref"] = number(points.yuv_psnr_test_to_ref);
  r["peak"] = number(points.peak);
  r["d2_normals"] = own_normals ? "own" : "transferred";
  r["d_bb"] = number(d_bb);
  r["mls_ref_to_test"] = number(mls.ref_to_test);
  r["mls_test_to_ref"] = number(mls.test_to_ref);
  r["ms"] = millisecondsSince(start);
  if (per_point) {
    py::array_t<double> e(py::ssize_t(mls.per_point_test.size()));
    for (std::size_t i = 0; i < mls.per_point_test.size(); ++i) e.mutable_data()[i] = mls.per_point_test[i] / d_bb;
    r["per_point"] = e;
  }
  return r;
}

// The surfels with normals and radii (estimated when absent, as the CLI's reader does) and their graph.
struct GraphInput {
  sw::SurfelSet surfels;
  sw::SurfelGraph graph;
};

GraphInput surfelGraph(py::handle surfels, double radius_scale, double max_angle, bool strict) {
  GraphInput in{surfelsFromDict(surfels), {}};
  if (!(radius_scale > 0.0)) throw py::value_error("radius_scale: must be positive");
  sw::SurfelGraphOptions options;
  options.radius_scale = radius_scale;
  options.max_normal_angle_deg = max_angle;
  options.components = strict ? sw::ComponentPolicy::kError : sw::ComponentPolicy::kBridge;
  sw::SurfelGraphReport report;
  {
    py::gil_scoped_release release;
    check(sw::completeAttributes(in.surfels));
    in.graph = take(sw::buildSurfelGraph(in.surfels, options, &report));
  }
  if (report.components > 1)
    warn("the surfel graph has " + std::to_string(report.components) + " components (largest " +
         std::to_string(report.component_sizes[0]) + " surfels); joined by " + std::to_string(report.bridges) +
         " bridges");
  return in;
}

uint32_t surfelIndex(int64_t index, std::size_t n, const char* name) {
  if (index < 0 || uint64_t(index) >= n)
    throw py::index_error(std::string(name) + ": surfel index " + std::to_string(index) + " out of range (0.." +
                          std::to_string(int64_t(n) - 1) + ")");
  return uint32_t(index);
}

py::array_t<double> pyGeodesicDistances(py::object surfels, int64_t source, bool refine, double radius_scale,
                                        double max_angle, bool strict) {
  GraphInput in = surfelGraph(surfels, radius_scale, max_angle, strict);
  const uint32_t s = surfelIndex(source, in.surfels.size(), "source");
  py::array_t<double> out(py::ssize_t(in.surfels.size()));
  double* d = out.mutable_data();
  {
    py::gil_scoped_release release;
    if (refine) {
      sw::RefinedGeodesicSolver solver(in.surfels, in.graph);
      const std::span<const double> distances = solver.run(s);
      std::copy(distances.begin(), distances.end(), d);
    } else {
      sw::DijkstraSolver solver(in.graph);
      const std::span<const double> distances = solver.run(s);
      std::copy(distances.begin(), distances.end(), d);
    }
  }
  return out;
}

py::tuple pyGeodesicPath(py::object surfels, int64_t source, int64_t target, bool refine, double radius_scale,
                         double max_angle, bool strict) {
  GraphInput in = surfelGraph(surfels, radius_scale, max_angle, strict);
  const uint32_t s = surfelIndex(source, in.surfels.size(), "source");
  const uint32_t t = surfelIndex(target, in.surfels.size(), "target");
  sw::SurfacePath path;
  {
    py::gil_scoped_release release;
    path = take(sw::shortestPath(in.surfels, in.graph, s, t, refine));
  }
  return py::make_tuple(vectorArray(path.points), path.length);
}

py::tuple pyMapToSphere(py::object surfels, std::size_t refs, bool baseline, bool keep_folds, const std::string& scale,
                        double barrier_weight, bool refit_scale, std::optional<int> threads) {
  checkThreads(threads);
  const auto start = std::chrono::steady_clock::now();
  sw::SurfelSet s = surfelsFromDict(surfels);
  if (refs < 3) throw py::value_error("refs: must be at least 3");
  if (!(barrier_weight > 0.0)) throw py::value_error("barrier_weight: must be positive");
  sw::MappingOptions options;
  options.references = refs;
  options.baseline = baseline;
  options.remove_folds = !keep_folds;
  options.fold_free.barrier_weight = barrier_weight;
  options.fold_free.refit_scale = refit_scale;
  options.mds.scale = choice<sw::GeodesicScale>("scale", scale,
                                                {{"fitted", sw::GeodesicScale::kFitted},
                                                 {"farthest-pair", sw::GeodesicScale::kFarthestPair},
                                                 {"median", sw::GeodesicScale::kMedianEccentricity}});
  sw::MappingReport report;
  sw::SphereMap map;
  {
    py::gil_scoped_release release;
    ThreadCount thread_count(threads);
    check(sw::completeAttributes(s));
    map = take(sw::mapToSphere(s, options, &report));
  }
  py::dict stress;
  for (const sw::StressStep& step : report.mds.stress) stress[py::str(step.step)] = step.stress;
  py::list fold_free_steps;
  for (const sw::StressStep& step : report.fold_free.stress) {
    stress[py::str("fold_free_" + step.step)] = step.stress;
    py::dict d;
    d["step"] = step.step;
    d["stress"] = number(step.stress);
    d["ms"] = step.ms;
    d["newton_steps"] = step.newton_steps;
    fold_free_steps.append(d);
  }
  py::dict r;
  r["refs"] = report.references;
  r["mapping_error_rms"] = number(report.mapping_error_rms);
  r["folded_fraction"] = number(report.folded_fraction);
  r["folded_before_repair"] = number(report.fold_free.folded_before);
  r["stress"] = stress;
  r["fold_free_steps"] = fold_free_steps;
  r["scale"] = number(map.scale);
  r["coverage"] = number(report.mds.coverage);
  const sw::SurfelTopology& topology = report.topology;
  py::dict t;
  t["genus"] = topology.largest_piece.genus;
  t["euler_characteristic"] = topology.largest_piece.euler;
  t["boundary_loops"] = topology.largest_piece.boundary_loops;
  t["triangulation_pieces"] = topology.pieces;
  t["triangles"] = topology.triangles;
  t["split_surfels"] = topology.split_surfels;
  t["coverage"] = number(topology.coverage);
  r["topology"] = t;
  r["steps"] = stagesDict(report.steps);
  r["ms"] = millisecondsSince(start);
  r["mapping_error"] = py::array_t<double>(py::ssize_t(map.error.per_surfel.size()), map.error.per_surfel.data());
  return py::make_tuple(vectorArray(map.sphere), r);
}

py::array_t<uint8_t> pyRender(py::object surfels, std::optional<std::filesystem::path> path,
                              std::pair<double, double> view, std::pair<int, int> size, const std::string& color,
                              std::optional<std::string> attribute, std::optional<std::pair<double, double>> range,
                              bool legend, std::optional<std::string> legend_title) {
  const sw::SurfelSet s = surfelsFromDict(surfels);
  using Coloring = sw::RenderOptions::Coloring;
  sw::RenderOptions options;
  options.coloring = choice<Coloring>("color", color,
                                      {{"auto", Coloring::kAuto},
                                       {"color", Coloring::kColor},
                                       {"attr", Coloring::kAttribute},
                                       {"normal", Coloring::kNormal},
                                       {"shading", Coloring::kShading}});
  if (options.coloring == Coloring::kAttribute && !attribute)
    throw py::value_error("color='attr' needs attribute=NAME (a key of the surfels' 'extra')");
  options.width = size.first;
  options.height = size.second;
  options.azimuth_deg = view.first;
  options.elevation_deg = view.second;
  options.attribute = attribute.value_or("");
  if (range) {
    if (!(range->first < range->second)) throw py::value_error("range: must be (MIN, MAX) with MIN < MAX");
    options.attribute_min = range->first;
    options.attribute_max = range->second;
  }
  options.legend = legend;
  options.legend_title = legend_title.value_or("");
  sw::Image image;
  {
    py::gil_scoped_release release;
    image = take(sw::renderSurfels(s, options));
    if (path) check(sw::writePng(path->string(), image));
  }
  py::array_t<uint8_t> out({py::ssize_t(image.height), py::ssize_t(image.width), py::ssize_t(3)});
  std::memcpy(out.mutable_data(), image.rgb.data(), image.rgb.size());
  return out;
}

py::dict errorCodes() {
  py::dict d;
  for (int code = 0; code < 1000; ++code) {
    const char* name = sw::errorCodeName(static_cast<sw::ErrorCode>(code));
    if (std::strcmp(name, "unknown") != 0) d[py::str(name)] = code;
  }
  return d;
}

constexpr const char* kModuleDoc = R"(Compression of textured surfaces given as surfel sets, by spherical wavelets.

Surfels are a dict of numpy arrays, one row per surfel (N of them); a key is present exactly when
the set has that attribute:
  positions  (N, 3) float64, input units (required)
  normals    (N, 3) float64, unit length
  colors     (N, 3) float32, linear RGB in [0, 1] (what the library holds; 8-bit on disk).
             As input, uint8 0..255 is also accepted and read as c / 255, as the PLY reader does.
  radii      (N,)   float64, input units
  extra      {name: (N,) array}: further per-surfel properties, carried through, written in their
             dtype (int8..uint32, float32; any other real dtype as float64)
  faces      (M, 3) int64 vertex indices (read of a mesh, decompress); ignored where surfels are wanted
Input arrays of any real dtype are converted; a wrong shape or a non-finite value raises ValueError,
a wrong kind of dtype TypeError. Failures the library reports raise surfelwave.Error (a RuntimeError)
with the library's stable .code and .code_name (ERROR_CODES lists them).
Reports are dicts with the keys of the CLI's --json output for the same command; a value the CLI
writes as null (not defined, e.g. y_psnr without colours) is None.
The heavy calls release the GIL; `threads=` sets their OpenMP threads (default: all cores). The
results never depend on the thread count.)";

}  // namespace

PYBIND11_MODULE(surfelwave, m) {
  py::options options;
  options.disable_function_signatures();  // each docstring starts with its own, in Python syntax
  m.doc() = kModuleDoc;
  m.attr("__version__") = SURFELWAVE_VERSION;
  py::handle error_class = errorClass(&m);
  m.attr("Error") = error_class;
  py::register_exception_translator([](std::exception_ptr p) {
    try {
      if (p) std::rethrow_exception(p);
    } catch (const StatusError& e) {
      py::object instance = py::reinterpret_borrow<py::object>(errorClass())(
          e.status.message(), int(e.status.code()), sw::errorCodeName(e.status.code()));
      PyErr_SetObject(errorClass().ptr(), instance.ptr());
    }
  });
  m.attr("ERROR_CODES") = errorCodes();
  m.attr("SHAPES") = py::tuple(py::cast(sw::generatedShapeNames()));

  using namespace pybind11::literals;

  m.def("read", &pyRead, "path"_a, R"(read(path) -> dict

Reads a PLY (ascii or binary, any scalar types), OBJ (+ MTL texture), OFF or Expe .pts file as it is:
the vertices' attributes that the file has, and "faces" (M, 3) when it has polygons (fan-triangulated).
Nothing is estimated (see load_surfels). Reader warnings become UserWarnings. Cost: one pass over the file.)");

  m.def("load_surfels", &pyLoadSurfels, "path"_a, R"(load_surfels(path) -> dict

Reads any supported file as surfels, as the CLI does with its inputs: a mesh becomes one surfel per used
vertex (normals from the faces, radius longest incident edge / sqrt(3), colour from vertex colours or the
texture), and missing normals (PCA of 16 neighbours, oriented) and radii (6th-neighbour distance) are
estimated. No "faces" key. Cost: O(N log N).)");

  m.def("write", &pyWrite, "path"_a, "surfels"_a, py::kw_only(), "faces"_a = true, "encoding"_a = "binary",
        "precision"_a = "auto", "comments"_a = std::vector<std::string>{}, R"(write(path, surfels, *, faces=True, encoding="binary", precision="auto", comments=())

Writes surfels as PLY: x y z, nx ny nz (float), red green blue (uchar, round(c * 255)), radius (float),
then each extra property in its dtype; with the dict's "faces" (unless faces=False) also a face element.
encoding: "binary" (little-endian), "binary_big_endian" or "ascii". precision: positions as float or double;
"auto" writes double only where float would lose bits. Written under a temporary name, then renamed.
write(path, read(path)) reproduces every array exactly.)");

  m.def("generate", &pyGenerate, "shape"_a = "blob", py::kw_only(), "count"_a = 20000, "seed"_a = 1,
        "resolution"_a = 160, R"(generate(shape="blob", *, count=20000, seed=1, resolution=160) -> dict

An analytic coloured test surface (what `surfelwave generate` writes, before the PLY rounds it to float):
`count` blue-noise surfels on the mesh of `shape` (one of SHAPES: sphere (radius 1), ellipsoid, blob
(genus 0), torus (genus 1), two-spheres) with `resolution` latitude rings. Deterministic for a seed.
Cost: O(resolution^2 + count log count).)");

  m.def("compress", &pyCompress, "surfels"_a = py::none(), py::kw_only(), "positions"_a = py::none(),
        "normals"_a = py::none(), "colors"_a = py::none(), "radii"_a = py::none(), "bpp"_a = py::none(),
        "bytes"_a = py::none(), "max_error"_a = py::none(), "color"_a = true, "joint_color"_a = false, "color_weight"_a = 0.1,
        "color_share"_a = py::none(), "color_importance"_a = 0.01, "color_level_offset"_a = py::none(), "snap_plane"_a = py::none(), "refs"_a = 100,
        "level_offset"_a = py::none(), "trim_holes"_a = true, "drop_outliers"_a = true, "refine_hint"_a = true, "allow_folds"_a = false, "frames"_a = "auto",
        "area_warp"_a = 0.2, "fit_cells"_a = true, "optimize"_a = "balanced", "sphere"_a = py::none(), "map_quality"_a = false, "threads"_a = py::none(),
        R"(compress(surfels=None, *, positions=None, normals=None, colors=None, radii=None, bpp=None, bytes=None, max_error=None, color=True, joint_color=False, color_weight=0.1, color_share=None, color_importance=0.01, color_level_offset=None, snap_plane=None, refs=100, level_offset=None, trim_holes=True, drop_outliers=True, refine_hint=True, allow_folds=False, frames="auto", area_warp=0.2, fit_cells=True, optimize="balanced", sphere=None, map_quality=False, threads=None) -> (bytes, dict)

Compresses one connected genus-0 surface to a .sfw stream, byte for byte what `surfelwave compress`
writes for the same surfels and options (the CLI flag of each option: --bpp, --bytes, --max-error,
--no-color, --color-weight, --refs, --level-offset, --no-trim, --keep-outliers (drop_outliers=False), --allow-folds, --local-frames/--xyz-details,
--area-warp, --no-cell-fit (fit_cells=False), --optimize, --map-quality).
The surfels come as a dict or as positions=, normals=, ... arrays; missing normals and radii are estimated.
Rate, at most one of: bpp (bits per input surfel, header included: a file of floor(bpp * N / 8) bytes),
bytes (a file of at most this many bytes), max_error (the smallest file whose decoded E_RMS, d_bb units,
is at most this; about 10 decodes). None of them: the stream runs to full precision.
frames: "auto" codes geometry details in local frames and in x, y, z and keeps the closer, file and
quarter prefix together (twice the time), "local" or "xyz" one of them. level_offset: the grid level relative to the first with more
vertices than surfels; None chooses it per file among -2, -1, 0, +1 (three or four trial files).
color_level_offset: the colour grid this many levels (0..2) finer than the geometry's; None: with the
automatic split, 1 is also tried where the colour stream holds a bit per grid vertex, and the better kept.
snap_plane (--snap-plane): refining the geometry to a finer colour grid, snap the new vertices farther than
this many nearest-surfel radii off its tangent plane; None: 0.5, and with the automatic split 2 is tried too.
sphere: an (N, 3) map from map_to_sphere to reuse.
Every prefix of the stream decodes (decompress(max_bytes=...)).
The report has the keys of `compress --json` (surfels_in, level, level_trials, grid_vertices, channels, bytes,
header_bytes, bits_per_surfel, planes, mapping_error_rms (None unless map_quality), folded_fraction, resample_fallback,
cell_fit_vertices, cell_fit_shift_dbb, local_frames, flipped_grid_fraction (None unless map_quality), area_warp_steps, area_warp_halvings, area_warp_used, area_spread_before, area_spread_after, trimmed_vertices, trim_mask_bytes, snapped_vertices, snap_mask_bytes, outlier_vertices, outlier_mask_bytes, split_color (with it
color_share, color_level, geometry_stream_bytes, color_stream_bytes, split_trials, split_distortion, geometry_d2_loss_db), stages {stage: ms},
map_steps {step: ms} (when the map was made here), ms; with
max_error also e_rms_dbb, max_error_met, rate_search_steps); not peak_rss_mb.
Raises surfelwave.Error: invalid_argument (fewer than 32 surfels), disconnected, not_genus_0.
Cost: dominated by the spherical map, O(refs * N log N); seconds for 10^4 surfels.)");

  m.def("decompress", &pyDecompress, "data"_a, py::kw_only(), "max_bytes"_a = py::none(), "level"_a = py::none(),
        "keep_outliers"_a = false, "keep_gaps"_a = false, "mesh_splats"_a = false, "max_surfels"_a = py::none(),
        "threads"_a = py::none(),
        R"(decompress(data, *, max_bytes=None, level=None, keep_outliers=False, keep_gaps=False, mesh_splats=False, max_surfels=None, threads=None) -> (dict, dict)

Decodes a .sfw stream or any prefix of one (max_bytes: decode only that many bytes; a shorter prefix
gives a coarser surface). Gives one surfel per kept grid vertex: positions, normals, radii, colors if
coded, and "faces", the grid triangles among them (outward). level: the output grid level; above the
coded one the surface is refined by butterfly subdivision, without the new vertices on edges that span
a gap (longer than twice the median), and a geometry-only file's coded levels lose the uncoded vertices
on such edges where most are uncoded (keep_gaps=True keeps both). keep_outliers: keep the vertices the file's
outlier mask drops (decoded vertices far off the input). Normals are fitted to the nearest decoded points
and radii are at most the distance to the sixth nearest; mesh_splats=True takes both from the grid mesh
alone. The report has the keys of
`decompress --json` (surfels_out, surfels_in, coded_level, level, bytes_read, truncated, masks_cut,
complete, planes_completed, trimmed_vertices, hole_mask_level, hole_mask_deferred, outlier_vertices, snapped_vertices, gap_vertices, stages, ms). Memory-safe on any bytes: a damaged stream raises
surfelwave.Error (corrupt_stream, truncated, newer_version, ...). Cost: O(grid vertices); the header
sets them, up to 10,485,762 (level 10): max_surfels refuses (count_too_large) a file whose grids have
more vertices, before building them.)");

  m.def("error", &pyError, "reference"_a, "test"_a, py::kw_only(), "peak"_a = py::none(), "own_normals"_a = false,
        "per_point"_a = false, "threads"_a = py::none(),
        R"(error(reference, test, *, peak=None, own_normals=False, per_point=False, threads=None) -> dict

The error of `test` (e.g. decoded surfels) against `reference`, as `surfelwave error --json`:
e_rms_dbb (the paper's MLS surface error, d_bb units), d1_psnr, d2_psnr (pc_error, dB, symmetric; d1_psnr_ref_to_test, d1_psnr_test_to_ref, d2_psnr_ref_to_test,
d2_psnr_test_to_ref each way; peak = the
reference's box diagonal unless given, input units), hausdorff_dbb, y_psnr and yuv_psnr (dB, the
symmetric values) and y_psnr_ref_to_test, y_psnr_test_to_ref, yuv_psnr_ref_to_test, yuv_psnr_test_to_ref
(each way; all None unless both have colours), peak, d2_normals, d_bb, mls_ref_to_test and mls_test_to_ref
(input units), ms. D2 of reference -> test projects onto the reference's normals transferred to the test
points, as pc_error does ("transferred"); own_normals=True uses the test's own ("own"). per_point=True adds
"per_point": (M,) MLS distance of each test surfel, d_bb units (what `error --per-point` writes).
Needs normals on both sets. Cost: k-d trees and MLS projections, O((N + M) log(N + M)).)");

  m.def("geodesic_distances", &pyGeodesicDistances, "surfels"_a, "source"_a, py::kw_only(), "refine"_a = false,
        "radius_scale"_a = 1.0, "max_angle"_a = 95.0, "strict"_a = false,
        R"(geodesic_distances(surfels, source, *, refine=False, radius_scale=1.0, max_angle=95.0, strict=False) -> ndarray

(N,) float64 geodesic distances (input units) from surfel `source` to every surfel, along the extended
spheres-of-influence graph (edges between surfels whose spheres of radius_scale * radius meet and whose
normals differ by less than max_angle degrees); inf where unreachable. refine=True removes most of the
graph's zig-zag error (fast-marching updates over tangent fans). Missing normals and radii are estimated.
A graph that falls apart is bridged with a UserWarning, or with strict=True raises surfelwave.Error
(disconnected). Cost: O(N log N) for the graph, one Dijkstra run O(E + N log N).)");

  m.def("geodesic_path", &pyGeodesicPath, "surfels"_a, "source"_a, "target"_a, py::kw_only(), "refine"_a = false,
        "radius_scale"_a = 1.0, "max_angle"_a = 95.0, "strict"_a = false,
        R"(geodesic_path(surfels, source, target, *, refine=False, radius_scale=1.0, max_angle=95.0, strict=False) -> (ndarray, float)

A shortest path from surfel `source` to surfel `target`: its points (K, 3) in order, input units, and
its length. The graph path, straightened on the surface when refine=True. Options as geodesic_distances.)");

  m.def("map_to_sphere", &pyMapToSphere, "surfels"_a, py::kw_only(), "refs"_a = 100, "baseline"_a = false,
        "keep_folds"_a = false, "scale"_a = "fitted", "barrier_weight"_a = sw::FoldFreeOptions{}.barrier_weight,
        "refit_scale"_a = false, "threads"_a = py::none(),
        R"(map_to_sphere(surfels, *, refs=100, baseline=False, keep_folds=False, scale="fitted", barrier_weight=0.01, refit_scale=False, threads=None) -> (ndarray, dict)

Maps a genus-0 surfel set onto the unit sphere (dense spherical MDS of `refs` farthest-point references,
then fold removal unless keep_folds): (N, 3) unit vectors, one per surfel, as `surfelwave map` writes in
u_x u_y u_z, and a report with the keys of `map --json` (refs, mapping_error_rms, folded_fraction,
folded_before_repair, stress, fold_free_steps [{step, stress, ms, newton_steps}], scale, coverage,
topology {genus, euler_characteristic, boundary_loops, triangulation_pieces, triangles, split_surfels, coverage},
steps {step: ms}, ms) plus "mapping_error" (N,), eq. 3 per surfel.
scale: "fitted", "farthest-pair" or "median"; refit_scale: as `map --refit-scale` (the report's scale is then
the refitted one). baseline: the paper's Table 4 baseline. Missing normals
and radii are estimated. Cost: refs Dijkstra runs and O(refs * N) per MDS sweep.)");

  m.def("render", &pyRender, "surfels"_a, "path"_a = py::none(), py::kw_only(), "view"_a = std::pair{30.0, 20.0},
        "size"_a = std::pair{800, 800}, "color"_a = "auto", "attribute"_a = py::none(), "range"_a = py::none(),
        "legend"_a = true, "legend_title"_a = py::none(),
        R"(render(surfels, path=None, *, view=(30, 20), size=(800, 800), color="auto", attribute=None, range=None, legend=True, legend_title=None) -> ndarray

Renders surfels as z-buffered elliptical splats, orthographic, on white: an (height, width, 3) uint8 image,
also written to `path` as PNG when given. view: (azimuth, elevation) of the camera in degrees; size:
(width, height) in pixels. color: "auto", "color", "attr" (the extra property `attribute` through a
colour map, with a legend; range (MIN, MAX) fixes its ends), "normal" or "shading".
Cost: O(N + covered pixels).)");

}
