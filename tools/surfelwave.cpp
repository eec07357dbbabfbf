// The surfelwave command line: the only code that parses argv, prints, or exits.
// Exit codes: 0 success, 1 the work failed (the message names the cause), 2 bad usage.
#include <CLI/CLI.hpp>
#include <omp.h>

#include <algorithm>
#include <atomic>
#include <cctype>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <map>
#include <mutex>
#include <optional>
#include <string>
#include <thread>

#include "json.h"
#include "surfelwave/codec.h"
#include "surfelwave/generate.h"
#include "surfelwave/geodesic.h"
#include "surfelwave/mapping.h"
#include "surfelwave/metrics.h"
#include "surfelwave/io.h"
#include "surfelwave/prep.h"
#include "surfelwave/render.h"

#ifdef __linux__
#include <malloc.h>
#include <sys/mman.h>
#include <unistd.h>
#endif

namespace sw = surfelwave;
using surfelwave::cli::JsonObject;

namespace {

constexpr int kExitFailure = 1;
constexpr int kExitUsage = 2;

int fail(const sw::Status& status) {
  std::fprintf(stderr, "surfelwave: %s\n", status.toString().c_str());
  return kExitFailure;
}

int usage(const std::string& message) {
  std::fprintf(stderr, "surfelwave: %s\n", message.c_str());
  return kExitUsage;
}

double millisecondsSince(std::chrono::steady_clock::time_point start) {
  return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count();
}

struct OutputOptions {
  bool ascii = false;
  bool big_endian = false;
  bool double_precision = false;
  bool json = false;

  void addTo(CLI::App* command) {
    command->add_flag("--ascii", ascii, "Write ASCII PLY (default: binary little-endian)");
    command->add_flag("--big-endian", big_endian, "Write binary big-endian PLY");
    command->add_flag("--double", double_precision, "Write positions as double (default: double only when float would lose bits)");
    command->add_flag("--json", json, "Print a JSON report on stdout");
  }
  sw::PlyWriteOptions ply() const {
    sw::PlyWriteOptions options;
    options.encoding = ascii ? sw::PlyEncoding::kAscii
                             : (big_endian ? sw::PlyEncoding::kBinaryBigEndian : sw::PlyEncoding::kBinaryLittleEndian);
    if (double_precision) options.precision = sw::PositionPrecision::kDouble;
    return options;
  }
};

sw::Status checkPlyOutput(const std::string& path) {
  if (sw::lowerCaseExtension(path) != ".ply")
    return sw::Status(sw::ErrorCode::kInvalidArgument, path + ": output must be a .ply file");
  return sw::Status();
}

std::vector<std::string> attributeNames(const sw::SurfelSet& s) {
  std::vector<std::string> names = {"position"};
  if (s.hasNormals()) names.push_back("normal");
  if (s.hasColors()) names.push_back("color");
  if (s.hasRadii()) names.push_back("radius");
  for (const sw::ExtraProperty& p : s.extra) names.push_back(p.name);
  return names;
}

std::string joined(const std::vector<std::string>& items) {
  std::string s;
  for (const std::string& item : items) s += (s.empty() ? "" : " ") + item;
  return s.empty() ? "-" : s;
}

JsonObject reportJson(const sw::ReadReport& report) {
  JsonObject j;
  j.add("format", report.format)
      .add("vertex_records", report.vertex_records)
      .add("triangles", report.triangles)
      .add("unreferenced_dropped", report.unreferenced_dropped)
      .add("ignored_properties", report.ignored_properties)
      .add("warnings", report.warnings);
  return j;
}

void printWarnings(const sw::ReadReport& report) {
  for (const std::string& w : report.warnings) std::fprintf(stderr, "surfelwave: warning: %s\n", w.c_str());
}

// Reads a mesh and, when given, replaces its texture by `texture_path`.
sw::Result<sw::Mesh> readMeshWithTexture(const std::string& path, const std::string& texture_path,
                                         sw::ReadReport& report) {
  sw::Result<sw::Mesh> mesh = sw::readMesh(path, &report);
  if (!mesh.ok() || texture_path.empty()) return mesh;
  sw::Result<sw::Image> texture = sw::readPng(texture_path);
  if (!texture.ok()) return texture.status();
  if (mesh->corner_uv.empty())
    return sw::Status(sw::ErrorCode::kInvalidArgument, path + ": --texture given but the mesh has no texture coordinates");
  mesh->texture = std::move(*texture);
  mesh->texture_path = texture_path;
  return mesh;
}

// `info` of a .sfw file: what its header and masks say, checked by decoding it.
int runInfoStream(const std::string& path, bool json) {
  const auto start = std::chrono::steady_clock::now();
  sw::Result<std::string> bytes = sw::readFile(path);
  if (!bytes.ok()) return fail(bytes.status());
  sw::DecompressReport r;
  sw::Result<sw::DecodedSurface> decoded =
      sw::decompress(reinterpret_cast<const uint8_t*>(bytes->data()), bytes->size(), {}, &r);
  if (!decoded.ok()) return fail(sw::Status(decoded.status().code(), path + ": " + decoded.status().message()));
  const std::string version = std::to_string(r.format_major) + "." + std::to_string(r.format_minor);
  const double bpp = r.surfels_in > 0 ? 8.0 * double(bytes->size()) / double(r.surfels_in) : 0.0;
  const char* color = !r.color ? "none" : r.split_color ? "split" : "joint";
  if (json) {
    JsonObject j;
    j.add("file", path)
        .add("format_version", version)
        .add("bytes", bytes->size())
        .add("surfels_in", r.surfels_in)
        .add("bits_per_surfel", bpp)
        .add("coded_level", r.coded_level)
        .add("level", r.level)
        .add("color", std::string(color))
        .add("color_share", r.color_share)
        .add("color_level", r.color_level)
        .add("local_frames", r.local_frames)
        .add("geometry_stream_bytes", r.geometry_stream_bytes)
        .add("color_stream_bytes", r.color_stream_bytes)
        .add("trimmed_vertices", r.trimmed_vertices)
        .add("hole_mask_level", r.hole_mask_level)
        .add("hole_mask_deferred", r.hole_mask_deferred)
        .add("snapped_vertices", r.snapped_vertices)
        .add("outlier_vertices", r.outlier_vertices)
        .add("truncated", r.truncated)
        .add("complete", r.complete)
        .add("planes_completed", r.planes_completed)
        .add("surfels_out", decoded->surfels.size())
        .add("ms", millisecondsSince(start));
    std::printf("%s\n", j.str().c_str());
    return 0;
  }
  std::printf("file            %s (surfelwave stream, format %s)\n", path.c_str(), version.c_str());
  std::printf("bytes           %zu  (%.4g bits per input surfel)\n", bytes->size(), bpp);
  std::printf("input surfels   %zu\n", r.surfels_in);
  std::printf("grid level      %d  (geometry details in %s)\n", r.coded_level, r.local_frames ? "local frames" : "x, y, z");
  if (r.split_color)
    std::printf("colour          a stream of its own on level %d, %.3g of the stream bytes (geometry %zu B, colour %zu B)\n",
                r.color_level, r.color_share, r.geometry_stream_bytes, r.color_stream_bytes);
  else
    std::printf("colour          %s\n", r.color ? "joint with the geometry (one KLT, one stream)" : "none");
  std::string hole_mask;
  if (r.hole_mask_level >= 0)
    hole_mask = " (hole mask on level " + std::to_string(r.hole_mask_level) +
                (r.hole_mask_deferred ? ", deferred" : "") + ")";
  std::printf("masks           %zu vertices trimmed%s, %zu snapped, %zu outliers dropped\n", r.trimmed_vertices,
              hole_mask.c_str(), r.snapped_vertices, r.outlier_vertices);
  if (r.truncated)
    std::printf("stream          cut: a prefix of a longer file, %d bit-planes whole\n", r.planes_completed);
  else if (r.complete)
    std::printf("stream          whole, every coded bit-plane (%d)\n", r.planes_completed);
  else
    std::printf("stream          whole, %d bit-planes and part of the next (the budget ended there)\n", r.planes_completed);
  // Split colour on a finer grid decodes to that grid, the geometry refined to it; the hint adds a level.
  const int grid_level = r.split_color ? std::max(r.coded_level, r.color_level) : r.coded_level;
  const char* why = r.level > grid_level    ? (r.split_color ? ", one finer than the colour's, as the file's refinement hint asks"
                                                             : ", one finer than coded, as the file's refinement hint asks")
                    : r.level > r.coded_level ? ", the colour's: the geometry refined to it"
                                              : "";
  std::printf("decodes to      %zu surfels (level %d%s)\n", decoded->surfels.size(), r.level, why);
  return 0;
}

int runInfo(const std::string& path, const std::string& texture_path, bool json) {
  if (sw::lowerCaseExtension(path) == ".sfw") return runInfoStream(path, json);
  const auto start = std::chrono::steady_clock::now();
  sw::ReadReport report;
  sw::Result<sw::Mesh> mesh = readMeshWithTexture(path, texture_path, report);
  if (!mesh.ok()) return fail(mesh.status());
  sw::Result<sw::SurfelSet> surfels = sw::meshToSurfels(*mesh, &report);
  if (!surfels.ok()) return fail(surfels.status());
  if (sw::Status s = sw::completeAttributes(*surfels, &report); !s.ok()) return fail(s);
  const sw::BoundingBox box = sw::boundingBox(surfels->position);
  const double spacing = sw::medianSpacing(*surfels);
  printWarnings(report);
  // The topology: a mesh's from its faces, a point set's from a local triangulation over its
  // surfel graph (whose pieces are counted before any bridging).
  const bool from_faces = mesh->hasFaces();
  sw::MeshTopology faces;
  sw::SurfelTopology points;
  sw::SurfelGraphReport graph_report;
  if (from_faces) {
    faces = sw::meshTopology(*mesh);
  } else if (surfels->size() >= 4) {
    sw::SurfelGraphOptions graph_options;
    graph_options.components = sw::ComponentPolicy::kBridge;
    sw::Result<sw::SurfelGraph> graph = sw::buildSurfelGraph(*surfels, graph_options, &graph_report);
    if (!graph.ok()) return fail(graph.status());
    points = sw::surfelTopology(*surfels, *graph);
  }
  const sw::MeshTopology& topology = from_faces ? faces : points.largest_piece;
  const std::size_t pieces = from_faces ? faces.components : graph_report.components;
  if (json) {
    JsonObject j;
    j.add("file", path)
        .add("surfels", surfels->size())
        .add("attributes", attributeNames(*surfels))
        .add("estimated", report.estimated)
        .add("bbox_min", std::vector<double>{box.min.x(), box.min.y(), box.min.z()})
        .add("bbox_max", std::vector<double>{box.max.x(), box.max.y(), box.max.z()})
        .add("d_bb", box.diagonal())
        .add("spacing_median", spacing)
        .add("topology", JsonObject()
                             .add("source", from_faces ? "faces" : "local triangulation")
                             .add("genus", topology.genus)
                             .add("euler_characteristic", static_cast<int>(topology.euler))
                             .add("boundary_loops", topology.boundary_loops)
                             .add("pieces", pieces)
                             .add("triangulation_pieces", from_faces ? faces.components : points.pieces)
                             .add("coverage", from_faces ? 1.0 : points.coverage))
        .add("read", reportJson(report))
        .add("ms", millisecondsSince(start));
    std::printf("%s\n", j.str().c_str());
    return 0;
  }
  std::printf("file            %s (%s)\n", path.c_str(), report.format.c_str());
  std::printf("surfels         %zu", surfels->size());
  if (report.unreferenced_dropped) std::printf("  (%zu unreferenced vertices dropped)", report.unreferenced_dropped);
  std::printf("\n");
  if (report.triangles) std::printf("triangles       %zu\n", report.triangles);
  std::printf("attributes      %s\n", joined(attributeNames(*surfels)).c_str());
  std::printf("estimated       %s\n", joined(report.estimated).c_str());
  if (!report.ignored_properties.empty()) std::printf("ignored         %s\n", joined(report.ignored_properties).c_str());
  std::printf("bbox min        %.9g %.9g %.9g\n", box.min.x(), box.min.y(), box.min.z());
  std::printf("bbox max        %.9g %.9g %.9g\n", box.max.x(), box.max.y(), box.max.z());
  std::printf("d_bb            %.9g\n", box.diagonal());
  std::printf("spacing median  %.9g  (%.4g d_bb)\n", spacing, box.diagonal() > 0 ? spacing / box.diagonal() : 0.0);
  if (from_faces)
    std::printf("topology        %s (from the faces)\n", sw::describeTopology(faces).c_str());
  else if (surfels->size() >= 4)
    std::printf("topology        %s; the surfel graph has %zu piece%s\n", sw::describeSurfelTopology(points).c_str(),
                pieces, pieces == 1 ? "" : "s");
  return 0;
}

int writeAndReport(const std::string& out, const sw::SurfelSet& surfels, const OutputOptions& output,
                   JsonObject j, std::chrono::steady_clock::time_point start) {
  if (sw::Status s = sw::writePly(out, surfels, output.ply()); !s.ok()) return fail(s);
  const double ms = millisecondsSince(start);
  if (output.json) {
    j.add("out", out).add("surfels", surfels.size()).add("attributes", attributeNames(surfels)).add("ms", ms);
    std::printf("%s\n", j.str().c_str());
  } else {
    std::fprintf(stderr, "surfelwave: wrote %zu surfels (%s) to %s in %.0f ms\n", surfels.size(),
                 joined(attributeNames(surfels)).c_str(), out.c_str(), ms);
  }
  return 0;
}

int runGenerate(const std::string& shape, const std::string& out, std::size_t count, uint64_t seed, int resolution,
                const OutputOptions& output) {
  const auto start = std::chrono::steady_clock::now();
  if (sw::Status s = checkPlyOutput(out); !s.ok()) return fail(s);
  sw::Result<sw::Mesh> mesh = sw::generateMesh(shape, resolution);
  if (!mesh.ok()) return fail(mesh.status());
  sw::Result<sw::SurfelSet> surfels = sw::surfelize(*mesh, {.count = count, .seed = seed});
  if (!surfels.ok()) return fail(surfels.status());
  JsonObject j;
  j.add("shape", shape).add("seed", static_cast<double>(seed));
  return writeAndReport(out, *surfels, output, j, start);
}

int runSurfelize(const std::string& in, const std::string& out, std::size_t count, uint64_t seed,
                 const std::string& texture_path, const OutputOptions& output) {
  const auto start = std::chrono::steady_clock::now();
  if (sw::Status s = checkPlyOutput(out); !s.ok()) return fail(s);
  sw::ReadReport report;
  sw::Result<sw::Mesh> mesh = readMeshWithTexture(in, texture_path, report);
  if (!mesh.ok()) return fail(mesh.status());
  printWarnings(report);
  if (!mesh->hasFaces())
    return fail(sw::Status(sw::ErrorCode::kInvalidArgument, in + ": surfelize needs a mesh, but the file has no faces"));
  if (!output.json)
    std::fprintf(stderr, "surfelwave: sampling %zu surfels on %zu triangles%s\n", count, mesh->triangles.size(),
                 mesh->hasTexture() ? " with texture" : "");
  sw::Result<sw::SurfelSet> surfels = sw::surfelize(*mesh, {.count = count, .seed = seed});
  if (!surfels.ok()) return fail(surfels.status());
  JsonObject j;
  j.add("in", in).add("textured", mesh->hasTexture()).add("read", reportJson(report));
  return writeAndReport(out, *surfels, output, j, start);
}

int runConvert(const std::string& in, const std::string& out, const std::string& texture_path,
               const OutputOptions& output) {
  const auto start = std::chrono::steady_clock::now();
  if (sw::Status s = checkPlyOutput(out); !s.ok()) return fail(s);
  sw::ReadReport report;
  sw::Result<sw::Mesh> mesh = readMeshWithTexture(in, texture_path, report);
  if (!mesh.ok()) return fail(mesh.status());
  sw::Result<sw::SurfelSet> surfels = sw::meshToSurfels(*mesh, &report);
  if (!surfels.ok()) return fail(surfels.status());
  if (sw::Status s = sw::completeAttributes(*surfels, &report); !s.ok()) return fail(s);
  printWarnings(report);
  JsonObject j;
  j.add("in", in).add("estimated", report.estimated).add("read", reportJson(report));
  return writeAndReport(out, *surfels, output, j, start);
}

struct GeodesicArgs {
  std::string in, out, path_out;
  int64_t source = 0, target = -1;
  bool refine = false, strict = false, json = false;
  double radius_scale = 1.0, max_angle = 95.0;
};

int runGeodesic(const GeodesicArgs& a, const OutputOptions& output) {
  const auto start = std::chrono::steady_clock::now();
  if (sw::Status s = checkPlyOutput(a.out); !s.ok()) return fail(s);
  if (!a.path_out.empty())
    if (sw::Status s = checkPlyOutput(a.path_out); !s.ok()) return fail(s);
  if (!a.path_out.empty() && a.target < 0)
    return fail(sw::Status(sw::ErrorCode::kInvalidArgument, "--path needs --target"));
  sw::ReadReport report;
  sw::Result<sw::SurfelSet> surfels = sw::loadSurfels(a.in, &report);
  if (!surfels.ok()) return fail(surfels.status());
  printWarnings(report);
  const auto n = static_cast<int64_t>(surfels->size());
  if (a.source < 0 || a.source >= n || a.target >= n)
    return fail(sw::Status(sw::ErrorCode::kInvalidArgument, "surfel index out of range: the file has " +
                                                                std::to_string(n) + " surfels (0.." + std::to_string(n - 1) + ")"));
  sw::SurfelGraphOptions graph_options;
  graph_options.radius_scale = a.radius_scale;
  graph_options.max_normal_angle_deg = a.max_angle;
  graph_options.components = a.strict ? sw::ComponentPolicy::kError : sw::ComponentPolicy::kBridge;
  sw::SurfelGraphReport graph_report;
  sw::Result<sw::SurfelGraph> graph = sw::buildSurfelGraph(*surfels, graph_options, &graph_report);
  if (!graph.ok()) return fail(graph.status());
  if (graph_report.components > 1)
    std::fprintf(stderr, "surfelwave: warning: the surfel graph has %zu components (largest %zu surfels); joined by %zu bridges\n",
                 graph_report.components, graph_report.component_sizes[0], graph_report.bridges);

  const auto source = static_cast<uint32_t>(a.source);
  std::vector<double> distances;
  if (a.refine) {
    sw::RefinedGeodesicSolver solver(*surfels, *graph);
    std::span<const double> d = solver.run(source);
    distances.assign(d.begin(), d.end());
  } else {
    sw::DijkstraSolver solver(*graph);
    std::span<const double> d = solver.run(source);
    distances.assign(d.begin(), d.end());
  }
  const double max = *std::max_element(distances.begin(), distances.end());
  surfels->setExtra({"geodesic", sw::ScalarType::kFloat32, distances});

  JsonObject j;
  j.add("source", static_cast<std::size_t>(a.source))
      .add("max", max)
      .add("components", graph_report.components)
      .add("bridges", graph_report.bridges)
      .add("edges", graph_report.edges)
      .add("refined", a.refine)
      .add("graph_ms", graph_report.ms);
  if (a.target >= 0) {
    const auto target = static_cast<uint32_t>(a.target);
    j.add("target", static_cast<std::size_t>(a.target)).add("distance", distances[target]);
    sw::Result<sw::SurfacePath> path = sw::shortestPath(*surfels, *graph, source, target, a.refine);
    if (!path.ok()) return fail(path.status());
    j.add("path_length", path->length).add("path_points", path->points.size());
    if (!a.path_out.empty()) {
      sw::SurfelSet points;
      points.position = path->points;
      if (sw::Status s = sw::writePly(a.path_out, points, output.ply()); !s.ok()) return fail(s);
    }
  }
  if (sw::Status s = sw::writePly(a.out, *surfels, output.ply()); !s.ok()) return fail(s);
  j.add("ms", millisecondsSince(start));
  if (a.json || output.json) {
    std::printf("%s\n", j.str().c_str());
  } else {
    std::fprintf(stderr, "surfelwave: geodesics from surfel %lld: max %.6g, %zu edges, %zu component(s), %.0f ms\n",
                 static_cast<long long>(a.source), max, graph_report.edges, graph_report.components, millisecondsSince(start));
  }
  return 0;
}

struct MapArgs {
  std::string in, out;
  std::size_t refs = 100;
  bool baseline = false, keep_folds = false, refit_scale = false;
  std::string scale = "fitted";
  double barrier_weight = sw::FoldFreeOptions{}.barrier_weight;
};

// A mesh input whose faces say it is not one genus-0 surface (a sphere, possibly with holes).
sw::Status checkGenusZero(const std::string& path, const sw::MeshTopology& topology) {
  if (topology.components == 0 || topology.genus == 0) return sw::Status::okStatus();
  if (topology.components > 1)
    return sw::Status(sw::ErrorCode::kDisconnected, path + ": the mesh falls apart into " +
                                                        std::to_string(topology.components) + " pieces (" +
                                                        sw::describeTopology(topology) +
                                                        "); surfelwave codes one genus-0 surface");
  return sw::Status(sw::ErrorCode::kNotGenusZero,
                    path + ": the mesh is not genus 0 (" + sw::describeTopology(topology) +
                        "); surfelwave codes one genus-0 surface (a sphere, possibly with holes). A handle or "
                        "tunnel has no fold-free map onto the sphere");
}

JsonObject topologyJson(const sw::SurfelTopology& t) {
  return JsonObject()
      .add("genus", t.largest_piece.genus)
      .add("euler_characteristic", static_cast<int>(t.largest_piece.euler))
      .add("boundary_loops", t.largest_piece.boundary_loops)
      .add("triangulation_pieces", t.pieces)
      .add("triangles", t.triangles)
      .add("split_surfels", t.split_surfels)
      .add("coverage", t.coverage);
}

JsonObject stagesJson(const std::vector<sw::StageTime>& stages) {
  JsonObject j;
  for (const sw::StageTime& t : stages) j.add(t.stage, t.ms);
  return j;
}

int runMap(const MapArgs& a, const OutputOptions& output) {
  const auto start = std::chrono::steady_clock::now();
  if (sw::Status s = checkPlyOutput(a.out); !s.ok()) return fail(s);
  sw::ReadReport read;
  sw::MeshTopology topology;
  sw::Result<sw::SurfelSet> surfels = sw::loadSurfels(a.in, &read, &topology);
  if (!surfels.ok()) return fail(surfels.status());
  printWarnings(read);
  if (sw::Status s = checkGenusZero(a.in, topology); !s.ok()) return fail(s);
  sw::MappingOptions options;
  options.references = a.refs;
  options.baseline = a.baseline;
  options.remove_folds = !a.keep_folds;
  options.fold_free.barrier_weight = a.barrier_weight;
  options.fold_free.refit_scale = a.refit_scale;
  options.mds.scale = a.scale == "farthest-pair" ? sw::GeodesicScale::kFarthestPair
                      : a.scale == "median"      ? sw::GeodesicScale::kMedianEccentricity
                                                 : sw::GeodesicScale::kFitted;
  if (!output.json) std::fprintf(stderr, "surfelwave: mapping %zu surfels with %zu references\n", surfels->size(), a.refs);
  options.progress = [](const std::string& step, double fraction) {
    std::fprintf(stderr, "surfelwave: [%3.0f%%] map: %s\n", 100.0 * fraction, step.c_str());
  };
  sw::MappingReport report;
  sw::Result<sw::SphereMap> map = sw::mapToSphere(*surfels, options, &report);
  if (!map.ok()) return fail(map.status());
  const std::size_t n = surfels->size();
  std::vector<double> ux(n), uy(n), uz(n);
  for (std::size_t i = 0; i < n; ++i) {
    ux[i] = map->sphere[i].x();
    uy[i] = map->sphere[i].y();
    uz[i] = map->sphere[i].z();
  }
  surfels->setExtra({"u_x", sw::ScalarType::kFloat32, ux});
  surfels->setExtra({"u_y", sw::ScalarType::kFloat32, uy});
  surfels->setExtra({"u_z", sw::ScalarType::kFloat32, uz});
  surfels->setExtra({"mapping_error", sw::ScalarType::kFloat32, map->error.per_surfel});
  if (sw::Status s = sw::writePly(a.out, *surfels, output.ply()); !s.ok()) return fail(s);
  JsonObject stress;
  for (const sw::StressStep& step : report.mds.stress) stress.add(step.step, step.stress);
  std::vector<JsonObject> fold_free_steps;
  for (const sw::StressStep& step : report.fold_free.stress) {
    stress.add("fold_free_" + step.step, step.stress);
    fold_free_steps.push_back(
        JsonObject().add("step", step.step).add("stress", step.stress).add("ms", step.ms).add("newton_steps", step.newton_steps));
  }
  JsonObject j;
  j.add("refs", report.references)
      .add("mapping_error_rms", report.mapping_error_rms)
      .add("folded_fraction", report.folded_fraction)
      .add("folded_before_repair", report.fold_free.folded_before)
      .add("stress", stress)
      .add("fold_free_steps", fold_free_steps)
      .add("scale", map->scale)
      .add("coverage", report.mds.coverage)
      .add("topology", topologyJson(report.topology))
      .add("steps", stagesJson(report.steps))
      .add("ms", millisecondsSince(start));
  if (output.json) {
    std::printf("%s\n", j.str().c_str());
  } else {
    std::fprintf(stderr, "surfelwave: mapping error (eq. 3, RMS) %.4f, folded %.4f%%, scale %.6g, %.0f ms\n",
                 report.mapping_error_rms, 100.0 * report.folded_fraction, map->scale, millisecondsSince(start));
  }
  if (report.folded_fraction > 0.01 || (report.topology.trusted() && report.topology.largest_piece.genus > 0))
    std::fprintf(stderr,
                 "surfelwave: warning: the map is folded on %.1f %% of the surfels, and the surfels have %s; a genus-0 "
                 "surface maps without folds, and one with a handle or a tunnel cannot\n",
                 100.0 * report.folded_fraction, sw::describeSurfelTopology(report.topology).c_str());
  return 0;
}

double peakRssMegabytes() {
  std::ifstream status("/proc/self/status");
  std::string line;
  while (std::getline(status, line))
    if (line.rfind("VmHWM:", 0) == 0) return std::stod(line.substr(6)) / 1024.0;
  return 0.0;
}

struct CompressArgs {
  std::string in, out;
  double bpp = 0.0;
  std::size_t bytes = 0;
  double max_error = 0.0;
  std::size_t refs = 100;
  double color_weight = 0.1;
  double color_share = -1.0;  // < 0: automatic
  double color_importance = 0.01;
  std::string color_level_offset = "auto";  // or 0, 1, 2
  std::string snap_plane = "auto";          // or a factor
  bool joint_color = false;
  bool no_color = false;
  std::string level_offset = "auto";  // or an integer
  std::string optimize = "balanced";  // or d2, e-rms
  bool no_trim = false;
  bool keep_outliers = false;
  bool no_refine = false;
  bool allow_folds = false;
  bool map_quality = false;
  bool xyz_details = false, local_frames = false;
  double area_warp = 0.2;
  bool no_cell_fit = false;
  std::string sphere;  // a `map` output whose u_x u_y u_z are used instead of mapping again
  bool json = false;
};

// The unit vectors u_x u_y u_z of a `surfelwave map` output, checked against the input size.
sw::Result<sw::SpherePoints> readSphere(const std::string& path, std::size_t expected) {
  sw::Result<sw::SurfelSet> mapped = sw::loadSurfels(path);
  if (!mapped.ok()) return mapped.status();
  const sw::ExtraProperty* u[3] = {mapped->findExtra("u_x"), mapped->findExtra("u_y"), mapped->findExtra("u_z")};
  if (!u[0] || !u[1] || !u[2])
    return sw::Status(sw::ErrorCode::kInvalidArgument, path + ": no u_x u_y u_z properties (write it with `surfelwave map`)");
  if (mapped->size() != expected)
    return sw::Status(sw::ErrorCode::kInvalidArgument, path + ": " + std::to_string(mapped->size()) +
                                                           " mapped surfels for " + std::to_string(expected) + " input surfels");
  sw::SpherePoints sphere(expected);
  for (std::size_t i = 0; i < expected; ++i) sphere[i] = {u[0]->values[i], u[1]->values[i], u[2]->values[i]};
  return sphere;
}

// The input of `compress` and `compress-dir`: a.in as surfels (the reader's findings in *read); a
// mesh that is not genus 0 is refused unless a.allow_folds.
sw::Result<sw::SurfelSet> loadCompressInput(const CompressArgs& a, sw::ReadReport* read) {
  sw::MeshTopology topology;
  sw::Result<sw::SurfelSet> surfels = sw::loadSurfels(a.in, read, &topology);
  if (!surfels.ok()) return surfels.status();
  if (!a.allow_folds)
    if (sw::Status s = checkGenusZero(a.in, topology); !s.ok()) return s;
  return surfels;
}

// Compresses the surfels read from a.in with the options of `a` and writes a.out atomically;
// returns the file's bytes.
sw::Result<std::vector<uint8_t>> compressToFile(const CompressArgs& a, const sw::SurfelSet& surfels,
                                                const sw::ProgressCallback& progress, sw::CompressReport* report) {
  sw::CompressOptions options;
  options.bits_per_surfel = a.bpp;
  options.bytes = a.bytes;
  options.max_error = a.max_error;
  options.color = !a.no_color;
  options.color_weight = a.color_weight;
  options.color_share = a.color_share;
  options.color_importance = a.color_importance;
  if (a.color_level_offset != "auto") options.color_level_offset = std::stoi(a.color_level_offset);
  if (a.snap_plane != "auto") options.snap_plane_factor = std::stod(a.snap_plane);
  options.joint_color = a.joint_color;
  if (a.level_offset != "auto") options.level_offset = std::stoi(a.level_offset);
  options.optimize = a.optimize == "d2" ? sw::Optimize::kD2 : a.optimize == "e-rms" ? sw::Optimize::kErms : sw::Optimize::kBalanced;
  options.mapping.references = a.refs;
  options.trim_holes = !a.no_trim;
  options.drop_outliers = !a.keep_outliers;
  options.refine_hint = !a.no_refine;
  options.allow_folds = a.allow_folds;
  options.measure_map_quality = a.map_quality;
  options.area_warp = a.area_warp;
  options.fit_cells = !a.no_cell_fit;
  options.frames = a.xyz_details     ? sw::DetailFrames::kXyz
                   : a.local_frames ? sw::DetailFrames::kLocal
                                    : sw::DetailFrames::kAuto;
  if (!a.sphere.empty()) {
    sw::Result<sw::SpherePoints> sphere = readSphere(a.sphere, surfels.size());
    if (!sphere.ok()) return sphere.status();
    options.sphere = std::move(*sphere);
  }
  options.progress = progress;
  sw::Result<std::vector<uint8_t>> file = sw::compress(surfels, options, report);
  if (!file.ok()) return file.status();
  if (sw::Status s = sw::writeFileAtomic(a.out, std::string(file->begin(), file->end())); !s.ok()) return s;
  return file;
}

int runCompress(const CompressArgs& a) {
  const auto start = std::chrono::steady_clock::now();
  sw::ReadReport read;
  sw::Result<sw::SurfelSet> surfels = loadCompressInput(a, &read);
  printWarnings(read);
  if (!surfels.ok()) return fail(surfels.status());
  auto progress = [](const std::string& stage, double fraction) {
    std::fprintf(stderr, "surfelwave: [%3.0f%%] %s\n", 100.0 * fraction, stage.c_str());
  };
  sw::CompressReport report;
  sw::Result<std::vector<uint8_t>> file = compressToFile(a, *surfels, progress, &report);
  if (!file.ok()) return fail(file.status());
  const double ms = millisecondsSince(start);
  if (a.max_error > 0.0 && !report.max_error_met)
    std::fprintf(stderr, "surfelwave: warning: E_RMS %.3g at full precision misses --max-error %.3g; wrote that file\n",
                 report.e_rms, a.max_error);
  if (a.json) {
    JsonObject j;
    j.add("surfels_in", report.surfels_in)
        .add("level", report.level)
        .add("level_trials", report.level_trials)
        .add("refine", report.refine)
        .add("grid_vertices", report.grid_vertices)
        .add("channels", report.channels)
        .add("bytes", report.bytes)
        .add("header_bytes", report.header_bytes)
        .add("bits_per_surfel", report.bits_per_surfel)
        .add("planes", report.planes)
        .add("mapping_error_rms", report.mapping.mapping_error_rms)
        .add("folded_fraction", report.mapping.folded_fraction)
        .add("resample_fallback", report.resample_fallback)
        .add("cell_fit_vertices", report.cell_fit_vertices)
        .add("cell_fit_shift_dbb", report.cell_fit_shift_dbb)
        .add("local_frames", report.local_frames)
        .add("flipped_grid_fraction", report.flipped_grid_fraction)
        .add("area_warp_steps", report.area_warp_steps)
        .add("area_warp_halvings", report.area_warp_halvings)
        .add("area_warp_used", report.area_warp_used)
        .add("area_spread_before", report.area_spread_before)
        .add("area_spread_after", report.area_spread_after)
        .add("trimmed_vertices", report.trimmed_vertices)
        .add("trim_mask_bytes", report.trim_mask_bytes)
        .add("snapped_vertices", report.snapped_vertices)
        .add("snap_mask_bytes", report.snap_mask_bytes)
        .add("outlier_vertices", report.outlier_vertices)
        .add("outlier_mask_bytes", report.outlier_mask_bytes)
        .add("split_color", report.split_color);
    if (report.split_color)
      j.add("color_share", report.color_share)
          .add("color_level", report.color_level)
          .add("geometry_stream_bytes", report.geometry_stream_bytes)
          .add("color_stream_bytes", report.color_stream_bytes)
          .add("split_trials", report.split_trials)
          .add("split_distortion", report.split_distortion)
          .add("geometry_d2_loss_db", report.geometry_d2_loss_db);
    j.add("stages", stagesJson(report.stages));
    if (!report.mapping.steps.empty()) j.add("map_steps", stagesJson(report.mapping.steps));
    j.add("ms", ms).add("peak_rss_mb", peakRssMegabytes());
    if (a.max_error > 0.0)
      j.add("e_rms_dbb", report.e_rms).add("max_error_met", report.max_error_met).add("rate_search_steps", report.rate_search_steps);
    std::printf("%s\n", j.str().c_str());
  } else {
    std::fprintf(stderr, "surfelwave: %zu surfels -> %zu bytes (%.4f bits per surfel, grid level %d), %.0f ms\n",
                 report.surfels_in, report.bytes, report.bits_per_surfel, report.level, ms);
    if (report.split_color)
      std::fprintf(stderr, "surfelwave: colour stream %zu bytes, geometry %zu (colour share %.3f%s)\n",
                   report.color_stream_bytes, report.geometry_stream_bytes, report.color_share,
                   report.split_trials > 0 ? ", chosen" : "");
  }
  return 0;
}

struct DecompressArgs {
  std::string in, out, mesh_out;
  std::size_t max_bytes = 0, max_surfels = 0;
  int level = -1;
  bool keep_outliers = false, keep_gaps = false, mesh_splats = false;
};

int runDecompress(const DecompressArgs& a, const OutputOptions& output) {
  const auto start = std::chrono::steady_clock::now();
  if (sw::Status s = checkPlyOutput(a.out); !s.ok()) return fail(s);
  if (!a.mesh_out.empty())
    if (sw::Status s = checkPlyOutput(a.mesh_out); !s.ok()) return fail(s);
  sw::Result<std::string> bytes = sw::readFile(a.in);
  if (!bytes.ok()) return fail(bytes.status());
  sw::DecompressOptions options;
  if (a.max_bytes > 0) options.max_bytes = a.max_bytes;
  if (a.max_surfels > 0) options.max_surfels = a.max_surfels;
  options.level = a.level;
  options.keep_outliers = a.keep_outliers;
  options.keep_gaps = a.keep_gaps;
  options.mesh_splats = a.mesh_splats;
  sw::DecompressReport report;
  sw::Result<sw::DecodedSurface> decoded =
      sw::decompress(reinterpret_cast<const uint8_t*>(bytes->data()), bytes->size(), options, &report);
  if (!decoded.ok()) return fail(sw::Status(decoded.status().code(), a.in + ": " + decoded.status().message()));
  if (sw::Status s = sw::writePly(a.out, decoded->surfels, output.ply()); !s.ok()) return fail(s);
  if (!a.mesh_out.empty())
    if (sw::Status s = sw::writePlyMesh(a.mesh_out, decoded->mesh.vertices, decoded->mesh.triangles, output.ply()); !s.ok()) return fail(s);
  const double ms = millisecondsSince(start);
  if (output.json) {
    JsonObject j;
    j.add("surfels_out", decoded->surfels.size())
        .add("surfels_in", report.surfels_in)
        .add("coded_level", report.coded_level)
        .add("level", report.level)
        .add("bytes_read", report.bytes_read)
        .add("truncated", report.truncated)
        .add("masks_cut", report.masks_cut)
        .add("complete", report.complete)
        .add("planes_completed", report.planes_completed)
        .add("trimmed_vertices", report.trimmed_vertices)
        .add("hole_mask_level", report.hole_mask_level)
        .add("hole_mask_deferred", report.hole_mask_deferred)
        .add("outlier_vertices", report.outlier_vertices)
        .add("snapped_vertices", report.snapped_vertices)
        .add("gap_vertices", report.gap_vertices)
        .add("stages", stagesJson(report.stages))
        .add("ms", ms)
        .add("peak_rss_mb", peakRssMegabytes());
    std::printf("%s\n", j.str().c_str());
  } else {
    std::fprintf(stderr, "surfelwave: decoded %zu bytes%s -> %zu surfels (level %d) in %.0f ms\n", report.bytes_read,
                 report.truncated     ? " (a cut stream: coarser surface)"
                 : report.masks_cut ? " (cut before its deferred masks)"
                                      : "",
                 decoded->surfels.size(), report.level, ms);
  }
  return 0;
}

struct ErrorArgs {
  std::string ref, test, per_point;
  double peak = 0.0;
  bool own_normals = false;  // D2 of REF → TEST on TEST's own normals, not REF's transferred (pc_error)
  bool json = false;
};

struct ErrorMeasures {
  sw::PointMetrics points;
  sw::MlsError mls;
};

// The measures of `error` (and of `compress-dir`): pc_error metrics with peak `peak` (0: the
// reference's box diagonal) and the paper's MLS error of `test` against `reference`.
sw::Result<ErrorMeasures> measureError(const sw::SurfelSet& reference, const sw::SurfelSet& test, double peak,
                                       sw::D2Normals d2_normals = sw::D2Normals::kTransferred) {
  sw::Result<sw::PointMetrics> points = sw::pointMetrics(reference, test, {.peak = peak, .d2_normals = d2_normals});
  if (!points.ok()) return points.status();
  sw::Result<sw::MlsError> mls = sw::mlsError(reference, test);
  if (!mls.ok()) return mls.status();
  return ErrorMeasures{std::move(*points), std::move(*mls)};
}

// `error REF TEST`: the paper's MLS E_RMS plus the pc_error metrics of TEST against REF.
int runError(const ErrorArgs& a) {
  const auto start = std::chrono::steady_clock::now();
  if (!a.per_point.empty())
    if (sw::Status s = checkPlyOutput(a.per_point); !s.ok()) return fail(s);
  sw::ReadReport ref_read, test_read;
  sw::Result<sw::SurfelSet> ref = sw::loadSurfels(a.ref, &ref_read);
  if (!ref.ok()) return fail(ref.status());
  sw::Result<sw::SurfelSet> test = sw::loadSurfels(a.test, &test_read);
  if (!test.ok()) return fail(test.status());
  printWarnings(ref_read);
  printWarnings(test_read);
  sw::Result<ErrorMeasures> measures =
      measureError(*ref, *test, a.peak, a.own_normals ? sw::D2Normals::kOwn : sw::D2Normals::kTransferred);
  if (!measures.ok()) return fail(measures.status());
  const sw::PointMetrics& points = measures->points;
  const sw::MlsError& mls = measures->mls;
  const double d_bb = mls.d_bb;
  if (!a.per_point.empty()) {
    std::vector<double> error(mls.per_point_test);
    for (double& e : error) e /= d_bb;
    test->setExtra({"error", sw::ScalarType::kFloat32, std::move(error)});
    if (sw::Status s = sw::writePly(a.per_point, *test); !s.ok()) return fail(s);
  }
  const double ms = millisecondsSince(start);
  if (a.json) {
    JsonObject j;
    j.add("e_rms_dbb", mls.e_rms)
        .add("d1_psnr", points.d1_psnr)
        .add("d2_psnr", points.d2_psnr)
        .add("d1_psnr_ref_to_test", points.d1_psnr_ref_to_test)
        .add("d1_psnr_test_to_ref", points.d1_psnr_test_to_ref)
        .add("d2_psnr_ref_to_test", points.d2_psnr_ref_to_test)
        .add("d2_psnr_test_to_ref", points.d2_psnr_test_to_ref)
        .add("hausdorff_dbb", points.hausdorff / d_bb)
        .add("y_psnr", points.y_psnr)
        .add("yuv_psnr", points.yuv_psnr)
        .add("y_psnr_ref_to_test", points.y_psnr_ref_to_test)
        .add("y_psnr_test_to_ref", points.y_psnr_test_to_ref)
        .add("yuv_psnr_ref_to_test", points.yuv_psnr_ref_to_test)
        .add("yuv_psnr_test_to_ref", points.yuv_psnr_test_to_ref)
        .add("peak", points.peak)
        .add("d2_normals", a.own_normals ? "own" : "transferred")
        .add("d_bb", d_bb)
        .add("mls_ref_to_test", mls.ref_to_test)
        .add("mls_test_to_ref", mls.test_to_ref)
        .add("ms", ms);
    std::printf("%s\n", j.str().c_str());
    return 0;
  }
  std::fprintf(stderr, "surfelwave: %s (%zu surfels) against reference %s (%zu surfels)\n", a.test.c_str(), test->size(),
               a.ref.c_str(), ref->size());
  std::fprintf(stderr, "  E_RMS (MLS)   %.6g d_bb  (%.2f dB; ref->test %.6g, test->ref %.6g; d_bb %.6g%s)\n", mls.e_rms,
               mls.psnr, mls.ref_to_test, mls.test_to_ref, d_bb,
               mls.d_bb_from_reference ? ", boxes disjoint: reference's diagonal" : ", boxes' intersection");
  std::fprintf(stderr, "  D1 PSNR       %.2f dB  (peak %.6g, 10 log10(3 p^2 / MSE), MSE %.6g; ref->test %.2f, test->ref %.2f)\n",
               points.d1_psnr, points.peak, std::max(points.ref_to_test.d1_mse, points.test_to_ref.d1_mse),
               points.d1_psnr_ref_to_test, points.d1_psnr_test_to_ref);
  std::fprintf(stderr, "  D2 PSNR       %.2f dB  (peak %.6g, MSE %.6g; ref->test %.2f, test->ref %.2f; %s)\n", points.d2_psnr,
               points.peak, std::max(points.ref_to_test.d2_mse, points.test_to_ref.d2_mse), points.d2_psnr_ref_to_test,
               points.d2_psnr_test_to_ref,
               a.own_normals ? "the test's own normals" : "the reference's normals, transferred as pc_error does");
  std::fprintf(stderr, "  Hausdorff     %.6g  (%.6g d_bb)\n", points.hausdorff, points.hausdorff / d_bb);
  if (points.has_color) {
    std::fprintf(stderr, "  Y-PSNR        %.2f dB  (BT.709; ref->test %.2f, test->ref %.2f)\n", points.y_psnr,
                 points.y_psnr_ref_to_test, points.y_psnr_test_to_ref);
    std::fprintf(stderr, "  YUV PSNR      %.2f dB  ((6 Y + U + V) / 8; ref->test %.2f, test->ref %.2f)\n", points.yuv_psnr,
                 points.yuv_psnr_ref_to_test, points.yuv_psnr_test_to_ref);
  } else {
    std::fprintf(stderr, "  Y-PSNR        -  (%s has no colour)\n", ref->hasColors() ? "the test" : "the reference");
  }
  if (mls.not_converged || mls.isolated)
    std::fprintf(stderr, "  MLS           %zu projections not converged, %zu with no sample within 3h\n",
                 mls.not_converged, mls.isolated);
  std::fprintf(stderr, "  time          %.0f ms\n", ms);
  return 0;
}

// ---- compress-dir: every input of a folder, resumable, J files at a time ----

struct CompressDirArgs {
  std::string in_dir, out_dir;
  CompressArgs codec;  // the rate and codec flags of `compress`; in and out are set per file
  int jobs = 1;
  bool json = false;
};

// One line of the manifest. "skipped": done by an earlier run with the same options, whose
// values it keeps; "failed" has only name, status, ms and error.
struct BatchEntry {
  std::string name;  // the input's file name in IN_DIR
  std::string status;
  std::size_t bytes = 0;
  double bpp = 0.0, e_rms_dbb = 0.0, d2_psnr = 0.0, ms = 0.0;
  std::string error;
};

constexpr const char* kManifestName = "manifest.json";

bool isBatchInput(const std::filesystem::path& path) {
  const std::string ext = sw::lowerCaseExtension(path.string());
  return ext == ".ply" || ext == ".obj" || ext == ".off" || ext == ".pts";
}

// The supported inputs directly in `dir` (not its subfolders), sorted by file name.
sw::Result<std::vector<std::filesystem::path>> listBatchInputs(const std::string& dir) {
  std::error_code error;
  if (!std::filesystem::is_directory(dir, error))
    return sw::Status(sw::ErrorCode::kFileNotFound, dir + ": not a directory");
  std::vector<std::filesystem::path> inputs;
  for (auto it = std::filesystem::directory_iterator(dir, error); !error && it != std::filesystem::directory_iterator();
       it.increment(error))
    if (it->is_regular_file(error) && isBatchInput(it->path())) inputs.push_back(it->path());
  if (error) return sw::Status(sw::ErrorCode::kFileRead, dir + ": " + error.message());
  std::sort(inputs.begin(), inputs.end(),
            [](const auto& a, const auto& b) { return a.filename().string() < b.filename().string(); });
  return inputs;
}

// The codec flags a manifest's results depend on: a later run resumes only with the same ones.
std::string batchOptionsKey(const CompressArgs& a) {
  char key[512];
  std::snprintf(key, sizeof key,
                "bpp=%.15g bytes=%zu refs=%zu color_weight=%.15g color=%d joint_color=%d color_share=%.15g "
                "color_importance=%.15g color_level_offset=%s snap_plane=%s level_offset=%s trim=%d outliers=%d allow_folds=%d "
                "area_warp=%.15g refine=%d cell_fit=%d frames=%d%d optimize=%s",
                a.bpp, a.bytes, a.refs, a.color_weight, !a.no_color, a.joint_color, a.color_share, a.color_importance,
                a.color_level_offset.c_str(), a.snap_plane.c_str(), a.level_offset.c_str(), !a.no_trim, !a.keep_outliers, a.allow_folds,
                a.area_warp, !a.no_refine, !a.no_cell_fit, a.xyz_details, a.local_frames, a.optimize.c_str());
  return key;
}

JsonObject entryJson(const BatchEntry& e) {
  JsonObject j;
  j.add("name", e.name).add("status", e.status);
  if (e.status == "failed") return j.add("ms", e.ms).add("error", e.error);
  return j.add("bytes", e.bytes).add("bpp", e.bpp).add("e_rms_dbb", e.e_rms_dbb).add("d2_psnr", e.d2_psnr).add("ms", e.ms);
}

// The manifest of the files finished so far, in name order.
std::string manifestText(const std::vector<std::optional<BatchEntry>>& entries, const std::string& options_key) {
  std::vector<JsonObject> files;
  std::size_t counts[3] = {0, 0, 0};
  for (const std::optional<BatchEntry>& e : entries) {
    if (!e) continue;
    files.push_back(entryJson(*e));
    ++counts[e->status == "ok" ? 0 : e->status == "failed" ? 1 : 2];
  }
  JsonObject j;
  j.add("files", files).add("ok", counts[0]).add("failed", counts[1]).add("skipped", counts[2]).add("options", options_key);
  return j.str() + "\n";
}

// The entries of an earlier run's manifest that a run with `options_key` may keep: those with
// status ok or skipped, by name. A missing, unreadable or foreign manifest keeps nothing.
std::vector<BatchEntry> reusableEntries(const std::filesystem::path& manifest, const std::string& options_key) {
  std::error_code error;
  if (!std::filesystem::exists(manifest, error)) return {};
  sw::Result<std::string> text = sw::readFile(manifest.string());
  std::optional<surfelwave::cli::JsonValue> json;
  if (text.ok()) json = surfelwave::cli::JsonReader::parse(*text);
  const surfelwave::cli::JsonValue* files = json ? json->find("files") : nullptr;
  if (!files || files->type != surfelwave::cli::JsonValue::Type::kArray) {
    std::fprintf(stderr, "surfelwave: warning: %s is not a manifest this program wrote; every file is compressed again\n",
                 manifest.string().c_str());
    return {};
  }
  if (json->stringOr("options", "") != options_key) {
    std::fprintf(stderr, "surfelwave: %s was written with other options (%s); every file is compressed again\n",
                 manifest.string().c_str(), json->stringOr("options", "none").c_str());
    return {};
  }
  std::vector<BatchEntry> kept;
  for (const surfelwave::cli::JsonValue& file : files->items) {
    BatchEntry e;
    e.name = file.stringOr("name", "");
    e.status = file.stringOr("status", "");
    if (e.name.empty() || (e.status != "ok" && e.status != "skipped")) continue;
    e.bytes = static_cast<std::size_t>(std::max(0.0, file.numberOr("bytes", 0.0)));
    e.bpp = file.numberOr("bpp", 0.0);
    e.e_rms_dbb = file.numberOr("e_rms_dbb", 0.0);
    e.d2_psnr = file.numberOr("d2_psnr", 0.0);
    e.ms = file.numberOr("ms", 0.0);
    kept.push_back(e);
  }
  return kept;
}

// Compresses one input to `out`, decodes the file and measures it against the input. Never fails:
// a failure is an entry with status "failed", and its stale output, if any, is removed.
BatchEntry compressAndMeasure(const std::filesystem::path& in, const std::filesystem::path& out, const CompressArgs& codec) {
  const auto start = std::chrono::steady_clock::now();
  BatchEntry entry;
  entry.name = in.filename().string();
  auto failed = [&](const sw::Status& status) {
    std::error_code ignored;
    std::filesystem::remove(out, ignored);
    entry.status = "failed";
    entry.error = status.toString();
    entry.ms = millisecondsSince(start);
    return entry;
  };
  CompressArgs a = codec;
  a.in = in.string();
  a.out = out.string();
  sw::ReadReport read;
  sw::Result<sw::SurfelSet> surfels = loadCompressInput(a, &read);
  if (!surfels.ok()) return failed(surfels.status());
  sw::CompressReport report;
  sw::Result<std::vector<uint8_t>> file = compressToFile(a, *surfels, {}, &report);
  if (!file.ok()) return failed(file.status());
  sw::Result<sw::DecodedSurface> decoded = sw::decompress(file->data(), file->size());
  if (!decoded.ok()) return failed(sw::Status(decoded.status().code(), a.out + ": " + decoded.status().message()));
  sw::Result<ErrorMeasures> measures = measureError(*surfels, decoded->surfels, 0.0);
  if (!measures.ok()) return failed(measures.status());
  entry.status = "ok";
  entry.bytes = report.bytes;
  entry.bpp = report.bits_per_surfel;
  entry.e_rms_dbb = measures->mls.e_rms;
  entry.d2_psnr = measures->points.d2_psnr;
  entry.ms = millisecondsSince(start);
  return entry;
}

std::string progressLine(std::size_t finished, std::size_t total, const BatchEntry& e) {
  char line[512];
  const std::string where = "[" + std::to_string(finished) + "/" + std::to_string(total) + "] " + e.name;
  if (e.status == "failed")
    return "surfelwave: " + where + ": failed in " + std::to_string(static_cast<long>(e.ms)) + " ms: " + e.error;
  std::snprintf(line, sizeof line, "surfelwave: %s: %s, %zu bytes (%.4f bpp), E_RMS %.4g d_bb, D2 %.2f dB, %.0f ms%s",
                where.c_str(), e.status.c_str(), e.bytes, e.bpp, e.e_rms_dbb, e.d2_psnr, e.ms,
                e.status == "skipped" ? " (an earlier run's result)" : "");
  return line;
}

// `compress-dir IN OUT`: each input to OUT/<stem>.sfw, decoded and measured, into OUT/manifest.json
// (rewritten after every file). A file whose .sfw exists and that an earlier manifest with the
// same options lists as ok (or skipped) is not compressed again. Exit code 1 when any file failed.
int runCompressDir(const CompressDirArgs& a) {
  if (a.codec.bpp <= 0.0 && a.codec.bytes == 0) return usage("compress-dir needs --bpp or --bytes");
  sw::Result<std::vector<std::filesystem::path>> inputs = listBatchInputs(a.in_dir);
  if (!inputs.ok()) return fail(inputs.status());
  std::error_code error;
  std::filesystem::create_directories(a.out_dir, error);
  if (error) return fail(sw::Status(sw::ErrorCode::kFileWrite, a.out_dir + ": " + error.message()));
  const std::filesystem::path out_dir(a.out_dir), manifest = out_dir / kManifestName;
  const std::string options_key = batchOptionsKey(a.codec);
  const std::vector<BatchEntry> earlier = reusableEntries(manifest, options_key);

  const std::size_t total = inputs->size();
  std::vector<std::optional<BatchEntry>> entries(total);
  std::vector<std::size_t> pending;
  std::size_t finished = 0;
  std::map<std::string, std::string> stem_owner;
  for (std::size_t i = 0; i < total; ++i) {
    const std::filesystem::path& in = (*inputs)[i];
    const std::string name = in.filename().string(), stem = in.stem().string();
    if (auto [owner, fresh] = stem_owner.emplace(stem, name); !fresh) {
      entries[i] = BatchEntry{.name = name, .status = "failed",
                              .error = sw::Status(sw::ErrorCode::kInvalidArgument,
                                                  in.string() + ": " + owner->second + " is already written to " + stem + ".sfw")
                                           .toString()};
      std::fprintf(stderr, "%s\n", progressLine(++finished, total, *entries[i]).c_str());
      continue;
    }
    auto previous = std::find_if(earlier.begin(), earlier.end(), [&](const BatchEntry& e) { return e.name == name; });
    const std::filesystem::path out = out_dir / (stem + ".sfw");
    if (previous != earlier.end() && std::filesystem::is_regular_file(out, error) &&
        std::filesystem::file_size(out, error) == previous->bytes) {
      entries[i] = *previous;
      entries[i]->status = "skipped";
      std::fprintf(stderr, "%s\n", progressLine(++finished, total, *entries[i]).c_str());
      continue;
    }
    pending.push_back(i);
  }

  // Files run `jobs` at a time; each splits the cores left to it among its OpenMP threads. The
  // results do not depend on the thread counts, and the manifest is in name order.
  const std::size_t jobs =
      std::clamp<std::size_t>(static_cast<std::size_t>(std::max(1, a.jobs)), 1, std::max<std::size_t>(1, pending.size()));
  const int threads_per_job = std::max(1, omp_get_num_procs() / static_cast<int>(jobs));
  std::mutex mutex;
  std::atomic<std::size_t> next{0};
  sw::Status manifest_status;
  auto worker = [&] {
    omp_set_num_threads(threads_per_job);
    for (std::size_t k = next++; k < pending.size(); k = next++) {
      const std::size_t i = pending[k];
      const std::filesystem::path& in = (*inputs)[i];
      BatchEntry entry = compressAndMeasure(in, out_dir / (in.stem().string() + ".sfw"), a.codec);
      std::lock_guard<std::mutex> lock(mutex);
      entries[i] = std::move(entry);
      std::fprintf(stderr, "%s\n", progressLine(++finished, total, *entries[i]).c_str());
      if (sw::Status s = sw::writeFileAtomic(manifest.string(), manifestText(entries, options_key)); !s.ok())
        manifest_status = s;
    }
  };
  std::vector<std::thread> pool;
  for (std::size_t t = 0; t < jobs; ++t) pool.emplace_back(worker);
  for (std::thread& thread : pool) thread.join();

  const std::string text = manifestText(entries, options_key);
  if (sw::Status s = sw::writeFileAtomic(manifest.string(), text); !s.ok()) return fail(s);
  if (!manifest_status.ok()) return fail(manifest_status);
  if (a.json) std::printf("%s", text.c_str());
  const auto failures = std::count_if(entries.begin(), entries.end(), [](const auto& e) { return e->status == "failed"; });
  std::fprintf(stderr, "surfelwave: %zu files, %zu failed; manifest %s\n", total, static_cast<std::size_t>(failures),
               manifest.string().c_str());
  return failures == 0 ? 0 : kExitFailure;
}

struct RenderArgs {
  std::string in, out, color = "auto", attribute, ref, view, size, range;
  bool no_legend = false, json = false;
};

// "A<sep>B" as two numbers; false when the text is anything else.
bool parsePair(const std::string& text, char separator, double& a, double& b) {
  const std::size_t at = text.find(separator);
  if (at == std::string::npos) return false;
  const std::string first = text.substr(0, at), second = text.substr(at + 1);
  char* end = nullptr;
  a = std::strtod(first.c_str(), &end);
  if (first.empty() || *end) return false;
  b = std::strtod(second.c_str(), &end);
  return !second.empty() && !*end && std::isfinite(a) && std::isfinite(b);
}

// `render IN OUT.png`: splats seen from (azimuth, elevation); `--color error --ref REF` colours IN by its
// per-surfel MLS distance to REF (d_bb units), the value `error --per-point` writes.
int runRender(const RenderArgs& a) {
  const auto start = std::chrono::steady_clock::now();
  sw::RenderOptions options;
  double w = 0, h = 0;
  if (!a.size.empty() && (!parsePair(a.size, 'x', w, h) || w != std::floor(w) || h != std::floor(h) || w < 1 ||
                          h < 1 || w > 16384 || h > 16384))
    return usage("--size must be WIDTHxHEIGHT in pixels (1..16384), got '" + a.size + "'");
  if (!a.size.empty()) {
    options.width = static_cast<int>(w);
    options.height = static_cast<int>(h);
  }
  if (!a.view.empty() && !parsePair(a.view, ',', options.azimuth_deg, options.elevation_deg))
    return usage("--view must be AZIMUTH,ELEVATION in degrees, got '" + a.view + "'");
  if (!a.range.empty() && (!parsePair(a.range, ',', options.attribute_min, options.attribute_max) ||
                           options.attribute_min >= options.attribute_max))
    return usage("--range must be MIN,MAX with MIN < MAX, got '" + a.range + "'");
  if (a.color == "error" && a.ref.empty()) return usage("--color error needs --ref REF");
  if (a.color == "attr" && a.attribute.empty()) return usage("--color attr needs --attribute NAME");
  if (sw::lowerCaseExtension(a.out) != ".png")
    return fail(sw::Status(sw::ErrorCode::kInvalidArgument, a.out + ": output must be a .png file"));
  using Coloring = sw::RenderOptions::Coloring;
  options.coloring = a.color == "color"     ? Coloring::kColor
                     : a.color == "normal"  ? Coloring::kNormal
                     : a.color == "shading" ? Coloring::kShading
                     : a.color == "auto"    ? Coloring::kAuto
                                            : Coloring::kAttribute;
  options.attribute = a.attribute;
  options.legend = !a.no_legend;

  sw::ReadReport read;
  sw::Result<sw::SurfelSet> surfels = sw::loadSurfels(a.in, &read);
  if (!surfels.ok()) return fail(surfels.status());
  printWarnings(read);
  if (a.color == "error") {
    sw::ReadReport ref_read;
    sw::Result<sw::SurfelSet> ref = sw::loadSurfels(a.ref, &ref_read);
    if (!ref.ok()) return fail(ref.status());
    printWarnings(ref_read);
    sw::Result<sw::MlsError> mls = sw::mlsError(*ref, *surfels);
    if (!mls.ok()) return fail(mls.status());
    std::vector<double> error(mls->per_point_test);
    for (double& e : error) e /= mls->d_bb;
    surfels->setExtra({"error", sw::ScalarType::kFloat32, std::move(error)});
    options.attribute = "error";
    options.legend_title = "error (d_bb)";
  }
  sw::RenderReport report;
  sw::Result<sw::Image> image = sw::renderSurfels(*surfels, options, &report);
  if (!image.ok()) return fail(image.status());
  if (sw::Status s = sw::writePng(a.out, *image); !s.ok()) return fail(s);
  const double ms = millisecondsSince(start);
  if (a.json) {
    JsonObject j;
    j.add("width", image->width)
        .add("height", image->height)
        .add("surfels", report.surfels)
        .add("drawn_pixels", report.drawn_pixels)
        .add("attribute_min", report.attribute_min)
        .add("attribute_max", report.attribute_max)
        .add("ms", ms);
    std::printf("%s\n", j.str().c_str());
  } else {
    std::fprintf(stderr, "surfelwave: rendered %zu surfels to %s (%dx%d, %zu pixels drawn) in %.0f ms\n", report.surfels,
                 a.out.c_str(), image->width, image->height, report.drawn_pixels, ms);
  }
  return 0;
}

// The rate and codec flags of `compress` and `compress-dir`; returns the --bpp and --bytes options.
std::pair<CLI::Option*, CLI::Option*> addCodecFlags(CLI::App* command, CompressArgs& args) {
  CLI::Option* bpp = command->add_option("--bpp", args.bpp, "Bits per input surfel (file size, header included)")
                         ->check(CLI::PositiveNumber);
  CLI::Option* bytes = command->add_option("--bytes", args.bytes, "File size in bytes, header included")
                           ->check(CLI::PositiveNumber)
                           ->excludes(bpp);
  command->add_option("--refs", args.refs, "Reference surfels of the spherical map")->default_val(100)->check(CLI::Range(3, 100000));
  CLI::Option* share =
      command->add_option("--color-share", args.color_share,
                          "Fraction of the bytes for the colour stream (default: chosen per file, see --color-importance)")
          ->check(CLI::Range(0.0, 0.99));
  CLI::Option* importance =
      command->add_option("--color-importance", args.color_importance,
                          "Automatic split: minimise D2 MSE / d_bb^2 + this x Y MSE (colours 0..1)")
          ->default_val(0.01)
          ->check(CLI::NonNegativeNumber)
          ->excludes(share);
  CLI::Option* color_level = command->add_option("--color-level-offset", args.color_level_offset,
                                                  "Colour grid this many levels finer than the geometry's (4x the decoded surfels per level), or auto: with the automatic split, 1 is tried where the colour has a bit per grid vertex, and the better kept")
                                  ->default_val("auto")
                                  ->check(CLI::IsMember({"auto", "0", "1", "2"}));
  CLI::Option* snap_plane =
      command->add_option("--snap-plane", args.snap_plane,
                          "Refining the geometry to a finer colour grid, snap the new vertices farther than this x the nearest surfel's radius off its tangent plane (a mask the file sends), or auto: 0.5, and with the automatic split 2 is tried too and the better kept")
          ->default_val("auto")
          ->check([](const std::string& v) {
            if (v == "auto") return std::string();
            try {
              std::size_t used = 0;
              const double f = std::stod(v, &used);
              if (used == v.size() && f > 0.0 && std::isfinite(f)) return std::string();
            } catch (const std::exception&) {
            }
            return std::string("must be auto or a positive number");
          });
  CLI::Option* joint = command->add_flag("--joint-color", args.joint_color,
                                         "Code x, y, z, r, g, b jointly after one KLT (the paper) instead of two streams")
                           ->excludes(share)
                           ->excludes(importance)
                           ->excludes(color_level)
                           ->excludes(snap_plane);
  command->add_option("--color-weight", args.color_weight, "With --joint-color: weight of colour (0..1) against geometry (/ d_bb)")
      ->default_val(0.1)
      ->check(CLI::PositiveNumber)
      ->needs(joint);
  command->add_flag("--no-color", args.no_color, "Code the geometry only");
  command
      ->add_option("--level-offset", args.level_offset,
                   "Grid level relative to the first with more vertices than surfels (-3..3), or auto: the best of "
                   "-2, -1, 0, +1 for this file and rate")
      ->default_val("auto")
      ->check(CLI::IsMember({"auto", "-3", "-2", "-1", "0", "1", "2", "3"}));
  command
      ->add_option("--optimize", args.optimize,
                   "What the automatic grid level minimises: balanced (E_RMS and D2 PSNR alike), d2 (pc_error's D2 "
                   "alone: coarser grids of more accurate points) or e-rms (the paper's MLS error alone)")
      ->default_val("balanced")
      ->check(CLI::IsMember({"balanced", "d2", "e-rms"}));
  command->add_flag("--allow-folds", args.allow_folds,
                    "Code a surface that is not genus 0 (or whose map stays folded) anyway");
  command->add_flag("--map-quality", args.map_quality,
                    "Measure the map's quality for the report: eq. 3 (mapping_error_rms; 100 more Dijkstra runs) and "
                    "the grid's flipped triangles (flipped_grid_fraction); else both null");
  command->add_flag("--no-trim", args.no_trim, "Keep the grid over the input's holes (no hole mask)");
  command->add_flag("--keep-outliers", args.keep_outliers,
                    "Send no outlier mask: the decoder keeps the decoded vertices that lie far off the input");
  command->add_flag("--no-refine", args.no_refine,
                    "Never ask the decoder to refine one level (default: asked where the refined geometry-only surface "
                    "scores better)");
  command
      ->add_option("--area-warp", args.area_warp,
                   "Warp the map before resampling so that the surface area per sphere area evens out over up to "
                   "this many radians: the parts the map crushed get more of the grid (0: the map as it is)")
      ->default_val(0.2)
      ->check(CLI::Range(0.0, 1.0));
  command->add_flag("--no-cell-fit", args.no_cell_fit,
                    "Code the grid vertices where the resampling puts them, on the surface (the paper); default: each "
                    "moved along its nearest surfels' mean normal onto their least-squares plane");
  CLI::Option* xyz = command->add_flag("--xyz-details", args.xyz_details,
                                       "Code geometry details in x, y, z (the paper); default: whichever of that and "
                                       "local frames decodes closer (the file and its quarter prefix)");
  command->add_flag("--local-frames", args.local_frames, "Code geometry details in local frames")->excludes(xyz);
  return {bpp, bytes};
}

}  // namespace

// The main heap, grown once to kHeap bytes, kept, and advised to fault in as transparent huge
// pages; allocations below the mmap threshold then reuse it. On a virtual machine each 4 KiB
// fault costs microseconds: the decoder of a 134k-surfel file spent a third of its time in them
// (18,000 faults; 800 after). Advice only: no result changes.
void prepareHeap() {
#ifdef __linux__
  constexpr std::size_t kHeap = std::size_t{256} << 20, kFirst = std::size_t{16} << 20, kPage = 4096;
  mallopt(M_MMAP_THRESHOLD, 32 << 20);
  mallopt(M_TOP_PAD, int(kHeap - kFirst));
  mallopt(M_TRIM_THRESHOLD, int(2 * kHeap));
  const auto start = reinterpret_cast<std::uintptr_t>(sbrk(0));
  static void* volatile block;  // volatile: the compiler may drop a malloc whose block is unused
  block = std::malloc(kFirst);
  std::free(block);
  const auto end = reinterpret_cast<std::uintptr_t>(sbrk(0));
  const std::uintptr_t first = (start + kPage - 1) & ~std::uintptr_t{kPage - 1}, last = end & ~std::uintptr_t{kPage - 1};
  if (last > first) madvise(reinterpret_cast<void*>(first), last - first, MADV_HUGEPAGE);
#endif
}

int main(int argc, char** argv) {
  prepareHeap();
  CLI::App app{"surfelwave: compression of textured surfaces given as surfel sets"};
  app.require_subcommand(1);
  app.set_version_flag("--version", "surfelwave 0.1.0");

  std::string in, out, texture, shape;
  std::size_t count = 0;
  uint64_t seed = 1;
  int resolution = 160;
  bool json = false;
  OutputOptions output;

  CLI::App* info = app.add_subcommand("info", "Describe a surfel set or mesh (PLY, OBJ, OFF, PTS), with its genus, or a .sfw stream");
  info->add_option("file", in, "Input file")->required();
  info->add_option("--texture", texture, "PNG texture for a mesh with texture coordinates");
  info->add_flag("--json", json, "Print JSON on stdout");

  CLI::App* generate = app.add_subcommand("generate", "Write a generated test surface as surfels");
  generate->add_option("shape", shape, "sphere | ellipsoid | blob | torus | two-spheres")->required();
  generate->add_option("out", out, "Output .ply")->required();
  generate->add_option("--count", count, "Number of surfels")->default_val(20000)->check(CLI::Range(1, 100000000));
  generate->add_option("--seed", seed, "Random seed")->default_val(1);
  generate->add_option("--resolution", resolution, "Latitude rings of the underlying mesh")->default_val(160);
  output.addTo(generate);

  CLI::App* surfelize = app.add_subcommand("surfelize", "Sample a mesh uniformly by area into surfels (blue noise)");
  surfelize->add_option("mesh", in, "Input mesh (OBJ, OFF, PLY with faces)")->required();
  surfelize->add_option("out", out, "Output .ply")->required();
  surfelize->add_option("--count", count, "Number of surfels")->required()->check(CLI::Range(1, 100000000));
  surfelize->add_option("--seed", seed, "Random seed")->default_val(1);
  surfelize->add_option("--texture", texture, "PNG texture (overrides the OBJ material's map_Kd)");
  output.addTo(surfelize);

  CLI::App* convert = app.add_subcommand("convert", "Read any supported file and write it as a surfel PLY");
  convert->add_option("in", in, "Input file")->required();
  convert->add_option("out", out, "Output .ply")->required();
  convert->add_option("--texture", texture, "PNG texture for a mesh with texture coordinates");
  output.addTo(convert);

  GeodesicArgs geo;
  CLI::App* geodesic = app.add_subcommand("geodesic", "Geodesic distances from one surfel (surfel graph + Dijkstra)");
  geodesic->add_option("in", geo.in, "Input surfels or mesh")->required();
  geodesic->add_option("--source", geo.source, "Source surfel index")->required();
  geodesic->add_option("--out", geo.out, "Output .ply: the surfels with a float property 'geodesic'")->required();
  geodesic->add_option("--target", geo.target, "Target surfel index (prints its distance and path length)");
  geodesic->add_option("--path", geo.path_out, "Output .ply: the path's points in order (needs --target)");
  geodesic->add_flag("--refine", geo.refine, "Refined geodesics (removes most of the graph's zig-zag error)");
  geodesic->add_option("--radius-scale", geo.radius_scale, "Sphere of influence = scale x surfel radius")->default_val(1.0);
  geodesic->add_option("--max-angle", geo.max_angle, "Largest angle between joined surfels' normals, degrees")->default_val(95.0);
  geodesic->add_flag("--strict", geo.strict, "Fail on a disconnected graph instead of bridging it");
  output.addTo(geodesic);

  MapArgs map_args;
  CLI::App* map = app.add_subcommand("map", "Map a genus-0 surfel set onto the unit sphere (dense spherical MDS)");
  map->add_option("in", map_args.in, "Input surfels or mesh")->required();
  map->add_option("--refs", map_args.refs, "Number of reference surfels")->default_val(100)->check(CLI::Range(3, 100000));
  map->add_option("--out", map_args.out, "Output .ply: the surfels with u_x u_y u_z and mapping_error")->required();
  map->add_flag("--baseline", map_args.baseline, "The paper's Table 4 baseline (MDS of the references, rest interpolated)");
  map->add_flag("--keep-folds", map_args.keep_folds, "Skip the fold removal (the paper's method as published)");
  map->add_option("--scale", map_args.scale, "Geodesic scale: fitted | farthest-pair | median")
      ->default_val("fitted")
      ->check(CLI::IsMember({"fitted", "farthest-pair", "median"}));
  map->add_option("--barrier-weight", map_args.barrier_weight,
                  "Fold removal: weight of the conformality barrier against the stress (larger: less anisotropic)")
      ->default_val(sw::FoldFreeOptions{}.barrier_weight)
      ->check(CLI::PositiveNumber);
  map->add_flag("--refit-scale", map_args.refit_scale,
                "Fold removal: refit the geodesic scale to the relaxed map and relax again (lower eq. 3 error; the "
                "codec can do worse with it)");
  output.addTo(map);

  CompressArgs comp;
  CLI::App* compress = app.add_subcommand("compress", "Compress a genus-0 surfel set or mesh to a .sfw stream");
  compress->add_option("in", comp.in, "Input surfels or mesh")->required();
  compress->add_option("out", comp.out, "Output .sfw")->required();
  auto [bpp_option, bytes_option] = addCodecFlags(compress, comp);
  compress->add_option("--max-error", comp.max_error,
                       "Smallest file whose decoded E_RMS (MLS error, d_bb units) is at most this")
      ->check(CLI::PositiveNumber)
      ->excludes(bpp_option)
      ->excludes(bytes_option);
  compress->add_option("--sphere", comp.sphere, "Reuse a map: the u_x u_y u_z of a `surfelwave map` output of the same input");
  compress->add_flag("--json", comp.json, "Print a JSON report on stdout");

  CompressDirArgs batch;
  CLI::App* compress_dir = app.add_subcommand(
      "compress-dir",
      "Compress every .ply .obj .off .pts in IN_DIR to OUT_DIR/<stem>.sfw, decode and measure each, and write "
      "OUT_DIR/manifest.json. A rerun with the same options skips the files listed ok (status \"skipped\", the "
      "earlier values kept) and retries the failed ones. Exit code 1 when any file failed");
  compress_dir->add_option("in_dir", batch.in_dir, "Folder of inputs (not searched recursively)")->required();
  compress_dir->add_option("out_dir", batch.out_dir, "Folder for the .sfw files and manifest.json (created if missing)")->required();
  addCodecFlags(compress_dir, batch.codec);
  compress_dir->add_option("--jobs", batch.jobs, "Files compressed at once (each with cores / jobs OpenMP threads)")
      ->default_val(1)
      ->check(CLI::Range(1, 256));
  compress_dir->add_flag("--json", batch.json, "Print the manifest on stdout");

  DecompressArgs decomp;
  CLI::App* decompress = app.add_subcommand("decompress", "Decode a .sfw stream (or any prefix of one) to surfels");
  decompress->add_option("in", decomp.in, "Input .sfw")->required();
  decompress->add_option("out", decomp.out, "Output .ply: one surfel per grid vertex")->required();
  decompress->add_option("--max-bytes", decomp.max_bytes, "Decode only this prefix of the file")->check(CLI::PositiveNumber);
  decompress->add_option("--level", decomp.level,
                         "Output grid level (above the coded level: butterfly refinement, without the new vertices on edges "
                         "that span a gap; below it: the coded surface at that level's vertices)")
      ->check(CLI::Range(0, 10));
  decompress->add_option("--max-surfels", decomp.max_surfels,
                         "Refuse a file whose grids (coded, colour, output, masks) have more vertices than this, before "
                         "building them (a header may ask for up to 10,485,762)")
      ->check(CLI::PositiveNumber);
  decompress->add_option("--mesh", decomp.mesh_out, "Also write the decoded surface as a triangle mesh .ply");
  decompress->add_flag("--keep-outliers", decomp.keep_outliers,
                       "Keep the vertices the file's outlier mask drops (the decoded vertices far off the input)");
  decompress->add_flag("--keep-gaps", decomp.keep_gaps,
                       "Geometry-only file: keep the vertices on grid edges that span a gap (new ones of --level above the coded level; uncoded ones of a low-rate file or a short prefix)");
  decompress->add_flag("--mesh-splats", decomp.mesh_splats,
                       "Normals and radii from the grid mesh alone (default: fitted to the nearest decoded points)");
  output.addTo(decompress);

  ErrorArgs error_args;
  CLI::App* error = app.add_subcommand("error", "Error of TEST against REF: MLS E_RMS (paper), D1/D2 PSNR, Hausdorff, Y-PSNR");
  error->add_option("ref", error_args.ref, "Reference surfels or mesh")->required();
  error->add_option("test", error_args.test, "Test (e.g. decoded) surfels or mesh")->required();
  error->add_option("--peak", error_args.peak, "Peak p of the D1/D2 PSNR, input units (default: reference box diagonal)")
      ->check(CLI::NonNegativeNumber);
  error->add_flag("--own-normals", error_args.own_normals,
                  "D2 of REF -> TEST on TEST's own (or estimated) normals instead of REF's transferred to it (pc_error)");
  error->add_option("--per-point", error_args.per_point, "Output .ply: TEST with a float 'error' (MLS distance, d_bb units)");
  error->add_flag("--json", error_args.json, "Print JSON on stdout");

  RenderArgs render_args;
  CLI::App* render = app.add_subcommand("render", "Render surfels to a PNG: shaded splats, colours, an attribute or the error");
  render->add_option("in", render_args.in, "Input surfels or mesh")->required();
  render->add_option("out", render_args.out, "Output .png")->required();
  render->add_option("--color", render_args.color, "auto | color | attr | normal | shading | error")
      ->default_val("auto")
      ->check(CLI::IsMember({"auto", "color", "attr", "normal", "shading", "error"}));
  render->add_option("--attribute", render_args.attribute, "Extra property to colour by (with a legend)");
  render->add_option("--ref", render_args.ref, "Reference surfels or mesh for --color error (per-surfel MLS distance, d_bb)");
  render->add_option("--view", render_args.view, "AZIMUTH,ELEVATION of the camera in degrees (default 30,20)");
  render->add_option("--size", render_args.size, "WIDTHxHEIGHT in pixels (default 800x800)");
  render->add_option("--range", render_args.range, "MIN,MAX of the colour map (default: minimum, 99th percentile)");
  render->add_flag("--no-legend", render_args.no_legend, "No colour bar");
  render->add_flag("--json", render_args.json, "Print JSON on stdout");

  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    const int code = app.exit(e);
    return code == 0 ? 0 : kExitUsage;
  }

  if (info->parsed()) return runInfo(in, texture, json);
  if (generate->parsed()) return runGenerate(shape, out, count, seed, resolution, output);
  if (surfelize->parsed()) return runSurfelize(in, out, count, seed, texture, output);
  if (convert->parsed()) return runConvert(in, out, texture, output);
  if (geodesic->parsed()) return runGeodesic(geo, output);
  if (map->parsed()) return runMap(map_args, output);
  if (compress->parsed()) return runCompress(comp);
  if (compress_dir->parsed()) return runCompressDir(batch);
  if (decompress->parsed()) return runDecompress(decomp, output);
  if (error->parsed()) return runError(error_args);
  if (render->parsed()) return runRender(render_args);
  return kExitUsage;
}
