// Tests of readObj: every face syntax, negative indices, fan triangulation, colours, per-corner
// uv and normals, mtllib/map_Kd textures, errors with file and line, and the shared models.
#include <gtest/gtest.h>

#include <array>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include "surfelwave/io.h"

namespace surfelwave {
namespace {

namespace fs = std::filesystem;
using Tri = std::array<uint32_t, 3>;

std::string tmpDir(const std::string& sub) {
  const fs::path dir = fs::path(SURFELWAVE_TEST_TMP) / "obj" / sub;
  fs::create_directories(dir);
  return dir.string();
}

std::string writeText(const std::string& path, const std::string& text) {
  std::ofstream out(path, std::ios::binary);
  out << text;
  return path;
}

std::string writeObj(const std::string& name, const std::string& text) {
  return writeText(tmpDir("small") + "/" + name, text);
}

bool hasWarningWith(const ReadReport& report, const std::string& part) {
  for (const std::string& w : report.warnings)
    if (w.find(part) != std::string::npos) return true;
  return false;
}

const std::string kFourVertices = "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\n";
const std::string kFourUv = "vt 0 0\nvt 1 0\nvt 1 1\nvt 0 1\n";
const std::string kTwoNormals = "vn 0 0 1\nvn 0 0 -1\n";

TEST(ObjReader, PlainFaces) {
  ReadReport report;
  Result<Mesh> mesh = readObj(writeObj("plain.obj", kFourVertices + "f 1 2 3\nf 1 3 4\n"), &report);
  ASSERT_TRUE(mesh.ok()) << mesh.status().toString();
  ASSERT_EQ(mesh->vertices.size(), 4u);
  EXPECT_EQ(mesh->vertices.position[2], Eigen::Vector3d(1, 1, 0));
  EXPECT_EQ(mesh->triangles, (std::vector<Tri>{{0, 1, 2}, {0, 2, 3}}));
  EXPECT_TRUE(mesh->corner_uv.empty());
  EXPECT_TRUE(mesh->corner_normal.empty());
  EXPECT_FALSE(mesh->vertices.hasColors());
  EXPECT_EQ(report.format, "obj");
  EXPECT_EQ(report.vertex_records, 4u);
  EXPECT_EQ(report.faces_read, 2u);
  EXPECT_EQ(report.triangles, 2u);
  EXPECT_TRUE(report.warnings.empty());
}

TEST(ObjReader, VertexTextureCorners) {
  Result<Mesh> mesh = readObj(writeObj("vt.obj", kFourVertices + kFourUv + "f 1/1 2/2 3/3\nf 1/4 3/3 4/2\n"));
  ASSERT_TRUE(mesh.ok()) << mesh.status().toString();
  EXPECT_EQ(mesh->triangles, (std::vector<Tri>{{0, 1, 2}, {0, 2, 3}}));
  EXPECT_EQ(mesh->corner_uv, (std::vector<Tri>{{0, 1, 2}, {3, 2, 1}}));
  ASSERT_EQ(mesh->uv.size(), 4u);
  EXPECT_EQ(mesh->uv[3], Eigen::Vector2d(0, 1));
  EXPECT_TRUE(mesh->corner_normal.empty());
}

TEST(ObjReader, VertexNormalCorners) {
  Result<Mesh> mesh = readObj(writeObj("vn.obj", kFourVertices + kTwoNormals + "f 1//2 2//1 3//2\n"));
  ASSERT_TRUE(mesh.ok()) << mesh.status().toString();
  EXPECT_EQ(mesh->triangles, (std::vector<Tri>{{0, 1, 2}}));
  EXPECT_EQ(mesh->corner_normal, (std::vector<Tri>{{1, 0, 1}}));
  ASSERT_EQ(mesh->corner_normal_pool.size(), 2u);
  EXPECT_EQ(mesh->corner_normal_pool[1], Eigen::Vector3d(0, 0, -1));
  EXPECT_TRUE(mesh->corner_uv.empty());
}

TEST(ObjReader, VertexTextureNormalCorners) {
  Result<Mesh> mesh =
      readObj(writeObj("vtvn.obj", kFourVertices + kFourUv + kTwoNormals + "f 1/1/1 2/2/2 3/3/1 4/4/2\n"));
  ASSERT_TRUE(mesh.ok()) << mesh.status().toString();
  EXPECT_EQ(mesh->triangles, (std::vector<Tri>{{0, 1, 2}, {0, 2, 3}}));
  EXPECT_EQ(mesh->corner_uv, (std::vector<Tri>{{0, 1, 2}, {0, 2, 3}}));
  EXPECT_EQ(mesh->corner_normal, (std::vector<Tri>{{0, 1, 0}, {0, 0, 1}}));
}

TEST(ObjReader, MixedCornersDropPerCornerDataWithWarning) {
  ReadReport report;
  Result<Mesh> mesh = readObj(
      writeObj("mixed.obj", kFourVertices + kFourUv + kTwoNormals + "f 1/1/1 2/2/1 3/3/1\nf 1 3 4\n"), &report);
  ASSERT_TRUE(mesh.ok()) << mesh.status().toString();
  EXPECT_EQ(mesh->triangles.size(), 2u);
  EXPECT_TRUE(mesh->corner_uv.empty());
  EXPECT_TRUE(mesh->corner_normal.empty());
  EXPECT_EQ(mesh->uv.size(), 4u);  // the pool is kept
  EXPECT_TRUE(hasWarningWith(report, "texture coordinates"));
  EXPECT_TRUE(hasWarningWith(report, "normals"));
}

TEST(ObjReader, NegativeIndicesAreRelative) {
  const std::string text =
      "v 0 0 0\nv 1 0 0\nv 0 1 0\nvt 0 0\nvt 1 0\nvt 0 1\n"
      "f -3/-3 -2/-2 -1/-1\n"
      "v 5 5 5\nvt 0.5 0.5\n"
      "f -4/-4 -1/-1 -2/-3\n";
  Result<Mesh> mesh = readObj(writeObj("negative.obj", text));
  ASSERT_TRUE(mesh.ok()) << mesh.status().toString();
  EXPECT_EQ(mesh->triangles, (std::vector<Tri>{{0, 1, 2}, {0, 3, 2}}));
  EXPECT_EQ(mesh->corner_uv, (std::vector<Tri>{{0, 1, 2}, {0, 3, 1}}));
}

TEST(ObjReader, QuadAndHexagonFanTriangulated) {
  std::string text;
  for (int i = 0; i < 6; ++i) text += "v " + std::to_string(i) + " " + std::to_string(i * i) + " 0\n";
  text += "f 1 2 3 4\nf 6 5 4 3 2 1\n";
  ReadReport report;
  Result<Mesh> mesh = readObj(writeObj("polygons.obj", text), &report);
  ASSERT_TRUE(mesh.ok()) << mesh.status().toString();
  EXPECT_EQ(mesh->triangles,
            (std::vector<Tri>{{0, 1, 2}, {0, 2, 3}, {5, 4, 3}, {5, 3, 2}, {5, 2, 1}, {5, 1, 0}}));
  EXPECT_EQ(report.faces_read, 2u);
  EXPECT_EQ(report.triangles, 6u);
}

TEST(ObjReader, VertexColours) {
  ReadReport report;
  Result<Mesh> mesh =
      readObj(writeObj("colors.obj", "v 0 0 0 1 0 0\nv 1 0 0 0 0.5 0\nv 0 1 0 0 0 0.25\nf 1 2 3\n"), &report);
  ASSERT_TRUE(mesh.ok()) << mesh.status().toString();
  ASSERT_TRUE(mesh->vertices.hasColors());
  EXPECT_EQ(mesh->vertices.color[0], Eigen::Vector3f(1, 0, 0));
  EXPECT_EQ(mesh->vertices.color[1], Eigen::Vector3f(0, 0.5f, 0));
  EXPECT_EQ(mesh->vertices.color[2], Eigen::Vector3f(0, 0, 0.25f));
  EXPECT_EQ(mesh->vertices.position[1], Eigen::Vector3d(1, 0, 0));
  EXPECT_TRUE(mesh->vertices.consistent());
  EXPECT_TRUE(report.warnings.empty());
}

TEST(ObjReader, PartialVertexColoursDroppedWithWarning) {
  ReadReport report;
  Result<Mesh> mesh = readObj(writeObj("partial_colors.obj", "v 0 0 0\nv 1 0 0 0 1 0\nv 0 1 0\nf 1 2 3\n"), &report);
  ASSERT_TRUE(mesh.ok()) << mesh.status().toString();
  EXPECT_FALSE(mesh->vertices.hasColors());
  EXPECT_TRUE(mesh->vertices.consistent());
  EXPECT_TRUE(hasWarningWith(report, "1 of 3 vertices have colours"));
}

TEST(ObjReader, HomogeneousWAndTextureComponents) {
  Result<Mesh> mesh = readObj(writeObj("w.obj", "v 1 2 3 1.0\nv 4 5 6 1\nv 7 8 9\nvt 0.25\nvt 0.5 0.75\nvt 1 0 0\n"
                                                "f 1/1 2/2 3/3\n"));
  ASSERT_TRUE(mesh.ok()) << mesh.status().toString();
  EXPECT_FALSE(mesh->vertices.hasColors());
  EXPECT_EQ(mesh->vertices.position[1], Eigen::Vector3d(4, 5, 6));
  ASSERT_EQ(mesh->uv.size(), 3u);
  EXPECT_EQ(mesh->uv[0], Eigen::Vector2d(0.25, 0));
  EXPECT_EQ(mesh->uv[1], Eigen::Vector2d(0.5, 0.75));
  EXPECT_EQ(mesh->uv[2], Eigen::Vector2d(1, 0));
}

TEST(ObjReader, ContinuationCrLfCommentsAndIgnoredKeywords) {
  const std::string text =
      "# header comment\r\n"
      "mtllib\r\n"
      "o thing\r\ng group\r\ns 1\r\nusemtl none\r\n"
      "v 1.5 -2 \\\r\n  3e2\r\n"
      "v +1 0 0   # trailing comment\r\n"
      "v 0 1 0\r\n"
      "vp 0.5 0.5\r\ncstype bezier\r\n"
      "l 1 2\r\np 3\r\n"
      "f 1 \\\n 2 \\\n 3\r\n";
  ReadReport report;
  Result<Mesh> mesh = readObj(writeObj("continuation.obj", text), &report);
  ASSERT_TRUE(mesh.ok()) << mesh.status().toString();
  ASSERT_EQ(mesh->vertices.size(), 3u);
  EXPECT_EQ(mesh->vertices.position[0], Eigen::Vector3d(1.5, -2, 300));
  EXPECT_EQ(mesh->vertices.position[1], Eigen::Vector3d(1, 0, 0));
  EXPECT_EQ(mesh->triangles, (std::vector<Tri>{{0, 1, 2}}));
  ASSERT_EQ(report.warnings.size(), 1u);
  EXPECT_NE(report.warnings[0].find("2 lines"), std::string::npos) << report.warnings[0];
  EXPECT_NE(report.warnings[0].find("'vp'"), std::string::npos) << report.warnings[0];
}

TEST(ObjReader, ForwardReferencedVerticesAreAccepted) {
  Result<Mesh> mesh = readObj(writeObj("forward.obj", "f 1 2 3\nv 0 0 0\nv 1 0 0\nv 0 1 0\n"));
  ASSERT_TRUE(mesh.ok()) << mesh.status().toString();
  EXPECT_EQ(mesh->triangles, (std::vector<Tri>{{0, 1, 2}}));
}

// Writes a 3x2 image whose pixel (x, y) is (10x + y, 100 + y, 200 - x).
Image smallImage() {
  Image image;
  image.width = 3;
  image.height = 2;
  for (int y = 0; y < 2; ++y)
    for (int x = 0; x < 3; ++x) {
      image.rgb.push_back(static_cast<uint8_t>(10 * x + y));
      image.rgb.push_back(static_cast<uint8_t>(100 + y));
      image.rgb.push_back(static_cast<uint8_t>(200 - x));
    }
  return image;
}

const std::string kTexturedTriangle = "v 0 0 0\nv 1 0 0\nv 0 1 0\nvt 0 0\nvt 1 0\nvt 0 1\n";

TEST(ObjReader, MtllibMapKdPngIsLoaded) {
  const std::string dir = tmpDir("textured");
  fs::create_directories(dir + "/maps");
  ASSERT_TRUE(writePng(dir + "/maps/checker.png", smallImage()).ok());
  writeText(dir + "/scene.mtl",
            "# two materials\nnewmtl plain\nKd 1 1 1\n\nnewmtl painted\nKd 1 1 1\n"
            "map_Kd -s 1 1 1 -o 0 0 -blendu on maps/checker.png\n");
  ReadReport report;
  Result<Mesh> mesh =
      readObj(writeText(dir + "/scene.obj", "mtllib scene.mtl\nusemtl painted\n" + kTexturedTriangle +
                                                "f 1/1 2/2 3/3\n"),
              &report);
  ASSERT_TRUE(mesh.ok()) << mesh.status().toString();
  EXPECT_TRUE(report.warnings.empty()) << report.warnings[0];
  EXPECT_EQ(fs::path(mesh->texture_path), fs::path(dir) / "maps" / "checker.png");
  ASSERT_EQ(mesh->texture.width, 3);
  ASSERT_EQ(mesh->texture.height, 2);
  const std::size_t at = 3 * (1 * 3 + 2);  // pixel (2, 1)
  EXPECT_EQ(mesh->texture.rgb[at + 0], 21);
  EXPECT_EQ(mesh->texture.rgb[at + 1], 101);
  EXPECT_EQ(mesh->texture.rgb[at + 2], 198);
  EXPECT_TRUE(mesh->hasTexture());
  EXPECT_EQ(mesh->corner_uv, (std::vector<Tri>{{0, 1, 2}}));
}

TEST(ObjReader, FirstUsedMaterialWinsOverFileOrder) {
  const std::string dir = tmpDir("two_textures");
  Image other = smallImage();
  other.width = 1;
  other.height = 1;
  other.rgb = {7, 8, 9};
  ASSERT_TRUE(writePng(dir + "/a.png", other).ok());
  ASSERT_TRUE(writePng(dir + "/b.png", smallImage()).ok());
  writeText(dir + "/m.mtl", "newmtl a\nmap_Kd a.png\nnewmtl b\nmap_Kd b.png\n");
  ReadReport report;
  Result<Mesh> mesh = readObj(writeText(dir + "/m.obj", "mtllib m.mtl\n" + kTexturedTriangle +
                                                            "usemtl b\nf 1/1 2/2 3/3\nusemtl a\nf 3/3 2/2 1/1\n"),
                              &report);
  ASSERT_TRUE(mesh.ok()) << mesh.status().toString();
  EXPECT_EQ(mesh->texture.width, 3);
  EXPECT_EQ(fs::path(mesh->texture_path).filename(), "b.png");
  EXPECT_TRUE(hasWarningWith(report, "only b.png is loaded"));
}

TEST(ObjReader, TextureOfOnlyMaterialWithoutUsemtl) {
  const std::string dir = tmpDir("no_usemtl");
  ASSERT_TRUE(writePng(dir + "/t.png", smallImage()).ok());
  writeText(dir + "/m.mtl", "newmtl x\nKd 1 0 0\nnewmtl y\nmap_Kd t.png\n");
  Result<Mesh> mesh = readObj(writeText(dir + "/m.obj", "mtllib m.mtl\n" + kTexturedTriangle + "f 1/1 2/2 3/3\n"));
  ASSERT_TRUE(mesh.ok()) << mesh.status().toString();
  EXPECT_EQ(mesh->texture.width, 3);
  EXPECT_EQ(mesh->texture.height, 2);
}

TEST(ObjReader, MissingTextureIsAWarning) {
  const std::string dir = tmpDir("missing_texture");
  writeText(dir + "/m.mtl", "newmtl skin\nmap_Kd skin.png\n");
  ReadReport report;
  Result<Mesh> mesh = readObj(
      writeText(dir + "/m.obj", "mtllib m.mtl\nusemtl skin\n" + kTexturedTriangle + "f 1/1 2/2 3/3\n"), &report);
  ASSERT_TRUE(mesh.ok()) << mesh.status().toString();
  EXPECT_TRUE(mesh->texture.empty());
  EXPECT_FALSE(mesh->hasTexture());
  EXPECT_EQ(fs::path(mesh->texture_path), fs::path(dir) / "skin.png");
  EXPECT_TRUE(hasWarningWith(report, "skin.png"));
  EXPECT_TRUE(hasWarningWith(report, "not found"));
}

TEST(ObjReader, NonPngTextureAndMissingMtlAreWarnings) {
  const std::string dir = tmpDir("jpeg_texture");
  writeText(dir + "/photo.jpg", "not really a jpeg");
  writeText(dir + "/m.mtl", "newmtl skin\nmap_Kd photo.jpg\n");
  ReadReport report;
  Result<Mesh> mesh =
      readObj(writeText(dir + "/m.obj", "mtllib m.mtl\nmtllib absent.mtl\n" + kTexturedTriangle + "f 1/1 2/2 3/3\n"),
              &report);
  ASSERT_TRUE(mesh.ok()) << mesh.status().toString();
  EXPECT_TRUE(mesh->texture.empty());
  EXPECT_EQ(fs::path(mesh->texture_path).filename(), "photo.jpg");
  EXPECT_TRUE(hasWarningWith(report, "not a PNG"));
  EXPECT_TRUE(hasWarningWith(report, "absent.mtl"));
}

TEST(ObjErrors, MissingFile) {
  const std::string path = tmpDir("errors") + "/does-not-exist.obj";
  Result<Mesh> mesh = readObj(path);
  ASSERT_FALSE(mesh.ok());
  EXPECT_EQ(mesh.status().code(), ErrorCode::kFileNotFound);
  EXPECT_EQ(mesh.status().message().rfind(path, 0), 0u) << mesh.status().message();
}

TEST(ObjErrors, EmptyAndVertexless) {
  const std::string empty = writeObj("empty.obj", "");
  Result<Mesh> a = readObj(empty);
  ASSERT_FALSE(a.ok());
  EXPECT_EQ(a.status().code(), ErrorCode::kEmptyFile);
  EXPECT_EQ(a.status().message().rfind(empty, 0), 0u);
  const std::string no_vertices = writeObj("novertices.obj", "# nothing\nvn 0 0 1\ng a\n");
  Result<Mesh> b = readObj(no_vertices);
  ASSERT_FALSE(b.ok());
  EXPECT_EQ(b.status().code(), ErrorCode::kEmptyFile);
  EXPECT_EQ(b.status().message().rfind(no_vertices, 0), 0u);
}

void expectError(const std::string& name, const std::string& text, ErrorCode code,
                 const std::vector<std::string>& parts) {
  const std::string path = writeObj(name, text);
  Result<Mesh> mesh = readObj(path);
  ASSERT_FALSE(mesh.ok()) << name;
  EXPECT_EQ(mesh.status().code(), code) << mesh.status().toString();
  const std::string& msg = mesh.status().message();
  EXPECT_EQ(msg.rfind(path, 0), 0u) << msg;
  for (const std::string& part : parts) EXPECT_NE(msg.find(part), std::string::npos) << msg << " lacks " << part;
}

TEST(ObjErrors, BadTokens) {
  expectError("bad_v.obj", "v 0 0 0\nv 1 abc 0\n", ErrorCode::kBadToken, {"bad_v.obj:2:", "'v'", "abc"});
  expectError("bad_suffix.obj", "v 0 0 0x1\n", ErrorCode::kBadToken, {":1:", "0x1"});
  expectError("short_v.obj", "# c\nv 0 0\n", ErrorCode::kBadToken, {":2:", "'v'"});
  expectError("bad_vt.obj", "v 0 0 0\nvt 0 one\n", ErrorCode::kBadToken, {":2:", "'vt'", "one"});
  expectError("bad_vn.obj", "v 0 0 0\nvn 0 0\n", ErrorCode::kBadToken, {":2:", "'vn'"});
  expectError("bad_corner.obj", kFourVertices + "f 1/x 2 3\n", ErrorCode::kBadToken, {":5:", "'f'", "1/x"});
  expectError("bad_corner2.obj", kFourVertices + "f 1 2 3.5\n", ErrorCode::kBadToken, {":5:", "3.5"});
}

TEST(ObjErrors, IndicesOutOfRange) {
  expectError("index_zero.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 0 1 2\n", ErrorCode::kIndexOutOfRange,
              {":4:", "index 0"});
  expectError("index_high.obj", kFourVertices + "f 1 2 3\n\nf 1 2 7\n", ErrorCode::kIndexOutOfRange,
              {":7:", "index 7"});
  expectError("index_negative.obj", kFourVertices + "f -1 -2 -5\n", ErrorCode::kIndexOutOfRange,
              {":5:", "index -5"});
  expectError("index_vt.obj", kFourVertices + "vt 0 0\nf 1/1 2/2 3/1\n", ErrorCode::kIndexOutOfRange,
              {":6:", "texture coordinate index 2"});
  expectError("index_vn.obj", kFourVertices + "vn 0 0 1\nf 1//1 2//1 3//9\n", ErrorCode::kIndexOutOfRange,
              {":6:", "normal index 9"});
  expectError("index_huge.obj", kFourVertices + "f 1 2 99999999999999\n", ErrorCode::kIndexOutOfRange,
              {":5:", "99999999999999"});
}

TEST(ObjErrors, NonFinite) {
  expectError("nan.obj", "v 0 0 0\nv nan 0 0\n", ErrorCode::kNonFinite, {":2:", "vertex 2"});
  expectError("inf.obj", "v 0 0 1e999\n", ErrorCode::kNonFinite, {":1:"});
}

// Shared models: counts from PROVENANCE.md and the first records of each file.
std::string sharedModel(const std::string& relative) {
  return (fs::path(SURFELWAVE_SHARED_DATA) / relative).string();
}

#define SKIP_IF_MISSING(path) \
  if (!fs::exists(path)) GTEST_SKIP() << "shared model " << path << " is missing"

void expectTrianglesValid(const Mesh& mesh) {
  for (const Tri& t : mesh.triangles)
    for (uint32_t v : t) ASSERT_LT(v, mesh.vertices.size());
}

TEST(ObjShared, StanfordBunny) {
  const std::string path = sharedModel("bunny/stanford-bunny.obj");
  SKIP_IF_MISSING(path);
  ReadReport report;
  Result<Mesh> mesh = readObj(path, &report);
  ASSERT_TRUE(mesh.ok()) << mesh.status().toString();
  EXPECT_EQ(mesh->vertices.size(), 35947u);
  EXPECT_EQ(mesh->triangles.size(), 69451u);
  EXPECT_EQ(report.vertex_records, 35947u);
  EXPECT_EQ(report.faces_read, 69451u);
  EXPECT_EQ(mesh->vertices.position[0], Eigen::Vector3d(-0.037830, 0.127940, 0.004475));
  EXPECT_EQ(mesh->triangles[0], (Tri{21216, 21215, 20399}));
  EXPECT_TRUE(report.warnings.empty());
  expectTrianglesValid(*mesh);
}

TEST(ObjShared, DecimatedMaxPlanck) {
  const std::string path = sharedModel("max-planck/decimated-max.obj");
  SKIP_IF_MISSING(path);
  Result<Mesh> mesh = readObj(path);
  ASSERT_TRUE(mesh.ok()) << mesh.status().toString();
  EXPECT_EQ(mesh->vertices.size(), 5272u);
  EXPECT_EQ(mesh->triangles.size(), 10540u);
  EXPECT_EQ(mesh->vertices.position[0], Eigen::Vector3d(48.399078000000003, -172.50451699999999, 120.633728));
  EXPECT_EQ(mesh->triangles[0], (Tri{226, 227, 110}));
  expectTrianglesValid(*mesh);
}

TEST(ObjShared, Armadillos) {
  const std::string remeshed = sharedModel("armadillo/armadillo.obj");
  const std::string libigl = sharedModel("armadillo/armadillo-libigl.obj");
  SKIP_IF_MISSING(remeshed);
  SKIP_IF_MISSING(libigl);
  Result<Mesh> a = readObj(remeshed);
  ASSERT_TRUE(a.ok()) << a.status().toString();
  EXPECT_EQ(a->vertices.size(), 14587u);
  EXPECT_EQ(a->triangles.size(), 29170u);
  EXPECT_EQ(a->vertices.position[0], Eigen::Vector3d(0.041460, -0.191503, -0.120371));
  EXPECT_EQ(a->triangles[0], (Tri{0, 1, 2}));
  expectTrianglesValid(*a);
  Result<Mesh> b = readObj(libigl);
  ASSERT_TRUE(b.ok()) << b.status().toString();
  EXPECT_EQ(b->vertices.size(), 43243u);
  EXPECT_EQ(b->triangles.size(), 86482u);
  EXPECT_EQ(b->vertices.position[0], Eigen::Vector3d(-0.35444599999999998, 0.351858, 0.21984200000000001));
  EXPECT_EQ(b->triangles[0], (Tri{39369, 38991, 38543}));
  expectTrianglesValid(*b);
}

TEST(ObjShared, SpotHasPerCornerUvAndATexturePng) {
  const std::string path = sharedModel("spot/spot_triangulated.obj");
  const std::string png = sharedModel("spot/spot_texture.png");
  SKIP_IF_MISSING(path);
  ReadReport report;
  Result<Mesh> mesh = readObj(path, &report);
  ASSERT_TRUE(mesh.ok()) << mesh.status().toString();
  EXPECT_EQ(mesh->vertices.size(), 2930u);
  EXPECT_EQ(mesh->triangles.size(), 5856u);
  EXPECT_EQ(mesh->uv.size(), 3225u);
  ASSERT_EQ(mesh->corner_uv.size(), 5856u);
  EXPECT_EQ(mesh->triangles[0], (Tri{738, 734, 735}));
  EXPECT_EQ(mesh->corner_uv[0], (Tri{0, 1, 2}));
  EXPECT_EQ(mesh->vertices.position[0], Eigen::Vector3d(0.348799, -0.334989, -0.0832331));
  EXPECT_TRUE(mesh->corner_normal.empty());
  EXPECT_TRUE(mesh->texture_path.empty());  // no mtllib
  for (const Tri& t : mesh->corner_uv)
    for (uint32_t k : t) ASSERT_LT(k, mesh->uv.size());
  expectTrianglesValid(*mesh);
  SKIP_IF_MISSING(png);
  Result<Image> image = readPng(png);
  ASSERT_TRUE(image.ok()) << image.status().toString();
  EXPECT_EQ(image->width, 1024);
  EXPECT_EQ(image->height, 1024);
  EXPECT_EQ(image->rgb.size(), 1024u * 1024u * 3u);
}

TEST(ObjShared, BobHasNormalsUvAndItsMtlTexture) {
  const std::string path = sharedModel("bob/bob_tri.obj");
  SKIP_IF_MISSING(path);
  ReadReport report;
  Result<Mesh> mesh = readObj(path, &report);
  ASSERT_TRUE(mesh.ok()) << mesh.status().toString();
  EXPECT_EQ(mesh->vertices.size(), 5344u);
  EXPECT_EQ(mesh->triangles.size(), 10688u);
  EXPECT_EQ(mesh->corner_normal_pool.size(), 5344u);
  EXPECT_EQ(mesh->uv.size(), 5647u);
  EXPECT_EQ(mesh->corner_uv.size(), 10688u);
  EXPECT_EQ(mesh->corner_normal.size(), 10688u);
  EXPECT_EQ(mesh->vertices.position[0], Eigen::Vector3d(-0.0689691, -0.271823, -0.0665855));
  EXPECT_EQ(mesh->triangles[0], (Tri{1340, 1339, 1336}));
  EXPECT_EQ(mesh->corner_uv[0], (Tri{0, 1, 2}));
  EXPECT_EQ(mesh->corner_normal[0], (Tri{0, 1, 2}));
  EXPECT_EQ(fs::path(mesh->texture_path).filename(), "bob_diffuse.png");
  EXPECT_EQ(mesh->texture.width, 2048);
  EXPECT_EQ(mesh->texture.height, 2048);
  EXPECT_TRUE(mesh->hasTexture());
  EXPECT_TRUE(report.warnings.empty()) << report.warnings[0];
  expectTrianglesValid(*mesh);
}

}  // namespace
}  // namespace surfelwave
