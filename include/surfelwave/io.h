// Reading and writing surfel sets and meshes: PLY (ascii, binary LE/BE), OBJ (+ MTL map_Kd
// texture), OFF, Expe binary .pts, PNG images. Every reader bound-checks counts before it
// allocates and reports the file, element, property and line or byte offset at fault.
#pragma once

#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include "surfelwave/status.h"
#include "surfelwave/surfel_set.h"

namespace surfelwave {

// 8-bit RGB image, rows top to bottom, pixel (x, y) at rgb[3 * (y * width + x) + c].
struct Image {
  int width = 0;
  int height = 0;
  std::vector<uint8_t> rgb;
  bool empty() const { return width == 0 || height == 0; }
};

// A triangle mesh or a bare point set (no triangles). `vertices` carries the per-vertex
// attributes the file had (normals, colours, extras). Polygons are fan-triangulated and
// triangle strips split on read. Texture coordinates, when present, are per corner:
// corner_uv[t][k] indexes `uv` for corner k of triangle t.
struct Mesh {
  SurfelSet vertices;
  std::vector<std::array<uint32_t, 3>> triangles;
  std::vector<Eigen::Vector2d> uv;                  // OBJ vt (v axis up)
  std::vector<std::array<uint32_t, 3>> corner_uv;   // empty, or one per triangle
  std::vector<Eigen::Vector3d> corner_normal_pool;  // OBJ vn
  std::vector<std::array<uint32_t, 3>> corner_normal;  // empty, or one per triangle
  Image texture;                                    // map_Kd, when it could be loaded
  std::string texture_path;                         // as resolved, even if not loaded

  bool hasFaces() const { return !triangles.empty(); }
  bool hasTexture() const { return !texture.empty() && !corner_uv.empty(); }
};

// What a reader found and did, for `info` and for logs.
struct ReadReport {
  std::string format;                    // "ply-ascii", "ply-binary-le", "obj", "off", "pts", ...
  std::size_t vertex_records = 0;        // vertex/point records in the file
  std::size_t faces_read = 0;            // polygons or strips as stored
  std::size_t triangles = 0;             // after triangulation
  std::size_t unreferenced_dropped = 0;  // mesh vertices no face used (mesh → surfels)
  std::vector<std::string> ignored_properties;  // e.g. "vertex.alpha"
  std::vector<std::string> estimated;           // attributes computed, not read: "normal", "radius"
  std::vector<std::string> warnings;
};

// Format by extension (case-insensitive): .ply .obj .off .pts.
// Reads any supported file as a Mesh; a point set gives a Mesh without triangles.
Result<Mesh> readMesh(const std::string& path, ReadReport* report = nullptr);

// Checks that every index of a mesh names an existing vertex, texture coordinate or normal,
// that per-triangle arrays have one entry per triangle and that the texture's pixels match its
// size (kIndexOutOfRange / kInvalidArgument). The readers only produce valid meshes; this is for
// meshes built by hand.
Status validateMesh(const Mesh& mesh);

// Individual readers (the format is not sniffed from the extension).
Result<Mesh> readPly(const std::string& path, ReadReport* report = nullptr);
Result<Mesh> readPlyFromMemory(const std::string& name, const uint8_t* data, std::size_t size,
                               ReadReport* report = nullptr);
Result<Mesh> readObj(const std::string& path, ReadReport* report = nullptr);
Result<Mesh> readOff(const std::string& path, ReadReport* report = nullptr);
Result<Mesh> readPts(const std::string& path, ReadReport* report = nullptr);
Result<Image> readPng(const std::string& path);
Status writePng(const std::string& path, const Image& image);

enum class PlyEncoding { kBinaryLittleEndian, kBinaryBigEndian, kAscii };
enum class PositionPrecision { kAuto, kFloat, kDouble };  // kAuto: double only if float would lose bits

struct PlyWriteOptions {
  PlyEncoding encoding = PlyEncoding::kBinaryLittleEndian;
  PositionPrecision precision = PositionPrecision::kAuto;
  std::vector<std::string> comments;
};

// Writes a vertex-only PLY with the standard names: x y z, nx ny nz (float), red green blue
// (uchar), radius (float), then every extra property in its own type. The file is written
// under a temporary name in the same folder and renamed when complete.
Status writePly(const std::string& path, const SurfelSet& surfels, const PlyWriteOptions& options = {});
// Same, with faces (`vertex_indices`, uchar count, int indices).
Status writePlyMesh(const std::string& path, const SurfelSet& vertices,
                    const std::vector<std::array<uint32_t, 3>>& triangles,
                    const PlyWriteOptions& options = {});
// The bytes writePly would write.
std::string encodePly(const SurfelSet& surfels, const std::vector<std::array<uint32_t, 3>>& triangles,
                      const PlyWriteOptions& options = {});

// Writes `bytes` to path atomically (temporary file in the same folder, then rename).
Status writeFileAtomic(const std::string& path, const std::string& bytes);
// Reads a whole file; kFileNotFound / kFileRead name the path.
Result<std::string> readFile(const std::string& path);
// The path's extension with its dot, lower-cased (".ply" for "a/B.PLY"; "" without one).
std::string lowerCaseExtension(const std::string& path);

}  // namespace surfelwave
