// PLY reader and writer: bit-exact round trips through all three encodings, property aliases,
// colour scales, face triangulation, tristrips, and the shared real models.
#include <gtest/gtest.h>

#include <bit>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <limits>
#include <numbers>

#include "surfelwave/io.h"

namespace surfelwave {
namespace {

Result<Mesh> parse(const std::string& text, ReadReport* report = nullptr, const std::string& name = "test.ply") {
  return readPlyFromMemory(name, reinterpret_cast<const uint8_t*>(text.data()), text.size(), report);
}

uint64_t bits(double v) { return std::bit_cast<uint64_t>(v); }

// Exact on every attribute, including the sign of zero.
void expectSameSurfels(const SurfelSet& a, const SurfelSet& b) {
  ASSERT_EQ(a.size(), b.size());
  ASSERT_EQ(a.normal.size(), b.normal.size());
  ASSERT_EQ(a.color.size(), b.color.size());
  ASSERT_EQ(a.radius.size(), b.radius.size());
  ASSERT_EQ(a.extra.size(), b.extra.size());
  for (std::size_t i = 0; i < a.size(); ++i) {
    for (int c = 0; c < 3; ++c) {
      EXPECT_EQ(bits(a.position[i][c]), bits(b.position[i][c])) << "position " << i << "," << c;
      if (a.hasNormals()) {
        EXPECT_EQ(bits(a.normal[i][c]), bits(b.normal[i][c])) << "normal " << i << "," << c;
      }
      if (a.hasColors()) {
        EXPECT_EQ(std::bit_cast<uint32_t>(a.color[i][c]), std::bit_cast<uint32_t>(b.color[i][c])) << "color " << i;
      }
    }
    if (a.hasRadii()) {
      EXPECT_EQ(bits(a.radius[i]), bits(b.radius[i])) << "radius " << i;
    }
  }
  for (std::size_t k = 0; k < a.extra.size(); ++k) {
    EXPECT_EQ(a.extra[k].name, b.extra[k].name);
    EXPECT_EQ(a.extra[k].type, b.extra[k].type) << a.extra[k].name;
    ASSERT_EQ(a.extra[k].values.size(), b.extra[k].values.size());
    for (std::size_t i = 0; i < a.extra[k].values.size(); ++i)
      EXPECT_EQ(bits(a.extra[k].values[i]), bits(b.extra[k].values[i])) << a.extra[k].name << " " << i;
  }
}

// Five surfels whose attributes are exactly representable in the types the writer uses, and one
// extra property of every scalar type holding that type's extremes.
SurfelSet sampleSurfels(bool double_positions) {
  SurfelSet s;
  const double fine = double_positions ? 0.1 : 0.0;  // 0.1 is not a float
  s.position = {{0.0, -0.0, 1.5}, {1e-3f, 2.5f, -3.25f}, {123456.789f + fine, -7.0, 1e30f},
                {std::numeric_limits<float>::denorm_min(), 1.0, 2.0}, {-1.0, 1.0f / 3.0f, 42.0}};
  s.normal = {{0, 0, 1}, {1, 0, 0}, {0.6f, 0.8f, 0}, {-0.0, -1, 0}, {0.267261f, 0.534522f, 0.801784f}};
  for (int i = 0; i < 5; ++i)
    s.color.push_back(Eigen::Vector3f(float(i * 60) / 255.0f, float(255 - i) / 255.0f, float(i % 2 * 255) / 255.0f));
  s.radius = {0.5, 0.125f, 1e-6f, 3.0, 0.01f};
  auto add = [&](const char* name, ScalarType type, std::vector<double> values) {
    s.setExtra(ExtraProperty{name, type, std::move(values)});
  };
  add("c8", ScalarType::kInt8, {-128, 127, 0, -1, 5});
  add("u8", ScalarType::kUInt8, {0, 255, 1, 128, 254});
  add("s16", ScalarType::kInt16, {-32768, 32767, 0, -2, 300});
  add("u16", ScalarType::kUInt16, {0, 65535, 1, 40000, 7});
  add("s32", ScalarType::kInt32, {-2147483648.0, 2147483647.0, 0, -3, 1 << 20});
  add("u32", ScalarType::kUInt32, {0, 4294967295.0, 1, 3000000000.0, 9});
  add("f32", ScalarType::kFloat32,
      {std::numeric_limits<float>::max(), std::numeric_limits<float>::denorm_min(), -0.0, 0.1f, -1e-20f});
  add("f64", ScalarType::kFloat64, {0.1, std::numeric_limits<double>::denorm_min(), -1e300, std::numbers::pi, -0.0});
  return s;
}

PlyWriteOptions options(PlyEncoding encoding, PositionPrecision precision = PositionPrecision::kAuto) {
  PlyWriteOptions o;
  o.encoding = encoding;
  o.precision = precision;
  return o;
}

constexpr PlyEncoding kEncodings[] = {PlyEncoding::kAscii, PlyEncoding::kBinaryLittleEndian,
                                      PlyEncoding::kBinaryBigEndian};

TEST(PlyRoundTrip, EveryEncodingIsBitExact) {
  const SurfelSet original = sampleSurfels(false);
  for (PlyEncoding encoding : kEncodings) {
    ReadReport report;
    Result<Mesh> mesh = parse(encodePly(original, {}, options(encoding)), &report);
    ASSERT_TRUE(mesh.ok()) << mesh.status().toString();
    expectSameSurfels(original, mesh->vertices);
    EXPECT_TRUE(report.ignored_properties.empty());
    EXPECT_TRUE(report.warnings.empty());
    EXPECT_EQ(report.vertex_records, 5u);
  }
}

TEST(PlyRoundTrip, ChainAsciiBinaryLeBinaryBeGivesIdenticalBytes) {
  for (bool double_positions : {false, true}) {
    const SurfelSet original = sampleSurfels(double_positions);
    const std::vector<std::array<uint32_t, 3>> triangles = {{0, 1, 2}, {2, 3, 4}, {4, 0, 1}};
    Result<Mesh> from_ascii = parse(encodePly(original, triangles, options(PlyEncoding::kAscii)));
    ASSERT_TRUE(from_ascii.ok()) << from_ascii.status().toString();
    Result<Mesh> from_le = parse(encodePly(from_ascii->vertices, from_ascii->triangles,
                                           options(PlyEncoding::kBinaryLittleEndian)));
    ASSERT_TRUE(from_le.ok()) << from_le.status().toString();
    const std::string be = encodePly(from_le->vertices, from_le->triangles, options(PlyEncoding::kBinaryBigEndian));
    Result<Mesh> from_be = parse(be);
    ASSERT_TRUE(from_be.ok()) << from_be.status().toString();
    expectSameSurfels(original, from_be->vertices);
    EXPECT_EQ(from_be->triangles, triangles);
    EXPECT_EQ(encodePly(from_be->vertices, from_be->triangles, options(PlyEncoding::kBinaryBigEndian)), be);
    EXPECT_EQ(encodePly(from_be->vertices, from_be->triangles, options(PlyEncoding::kAscii)),
              encodePly(original, triangles, options(PlyEncoding::kAscii)));
  }
}

TEST(PlyRoundTrip, PositionPrecision) {
  const SurfelSet floats = sampleSurfels(false);
  const SurfelSet doubles = sampleSurfels(true);
  EXPECT_NE(encodePly(floats, {}).find("property float x\n"), std::string::npos);
  EXPECT_NE(encodePly(doubles, {}).find("property double x\nproperty double y\nproperty double z\n"),
            std::string::npos);
  EXPECT_NE(encodePly(floats, {}, options(PlyEncoding::kAscii, PositionPrecision::kDouble)).find("property double x"),
            std::string::npos);
  for (PlyEncoding encoding : kEncodings) {
    for (PositionPrecision precision : {PositionPrecision::kAuto, PositionPrecision::kDouble}) {
      Result<Mesh> mesh = parse(encodePly(doubles, {}, options(encoding, precision)));
      ASSERT_TRUE(mesh.ok()) << mesh.status().toString();
      expectSameSurfels(doubles, mesh->vertices);
      EXPECT_EQ(mesh->vertices.position[2].x(), 123456.789f + 0.1);
    }
    // kFloat rounds to the nearest float.
    Result<Mesh> rounded = parse(encodePly(doubles, {}, options(encoding, PositionPrecision::kFloat)));
    ASSERT_TRUE(rounded.ok());
    EXPECT_EQ(rounded->vertices.position[2].x(), static_cast<double>(static_cast<float>(123456.789f + 0.1)));
  }
}

TEST(PlyWriter, HeaderAndAsciiText) {
  SurfelSet s;
  s.position = {{1, 2, 3}};
  s.color = {Eigen::Vector3f(1.0f, 0.5f, 2.0f)};
  s.setExtra(ExtraProperty{"label", ScalarType::kUInt16, {7}});
  PlyWriteOptions o = options(PlyEncoding::kAscii);
  o.comments = {"made by a test", "two\nlines"};
  EXPECT_EQ(encodePly(s, {{0, 0, 0}}, o),
            "ply\nformat ascii 1.0\ncomment generated by surfelwave\ncomment made by a test\ncomment two lines\n"
            "element vertex 1\nproperty float x\nproperty float y\nproperty float z\n"
            "property uchar red\nproperty uchar green\nproperty uchar blue\nproperty ushort label\n"
            "element face 1\nproperty list uchar int vertex_indices\nend_header\n"
            "1 2 3 255 128 255 7\n3 0 0 0\n");
  const std::string le = encodePly(s, {}, options(PlyEncoding::kBinaryLittleEndian));
  EXPECT_EQ(le.substr(0, 35), "ply\nformat binary_little_endian 1.0");
  const std::string body = le.substr(le.find("end_header\n") + 11);
  ASSERT_EQ(body.size(), 12u + 3u + 2u);
  EXPECT_EQ(body.substr(0, 4), std::string("\x00\x00\x80\x3f", 4));
  EXPECT_EQ(body.substr(12), std::string("\xff\x80\xff\x07\x00", 5));
  const std::string be = encodePly(s, {}, options(PlyEncoding::kBinaryBigEndian));
  EXPECT_EQ(be.substr(be.find("end_header\n") + 11, 4), std::string("\x3f\x80\x00\x00", 4));
}

TEST(PlyWriter, WritesFilesAtomically) {
  const std::filesystem::path dir = std::filesystem::path(SURFELWAVE_TEST_TMP) / "ply";
  std::filesystem::create_directories(dir);
  const SurfelSet s = sampleSurfels(true);
  const std::string path = (dir / "mesh.ply").string();
  ASSERT_TRUE(writePlyMesh(path, s, {{0, 1, 2}}, options(PlyEncoding::kBinaryBigEndian)).ok());
  ReadReport report;
  Result<Mesh> mesh = readPly(path, &report);
  ASSERT_TRUE(mesh.ok()) << mesh.status().toString();
  expectSameSurfels(s, mesh->vertices);
  EXPECT_EQ(mesh->triangles, (std::vector<std::array<uint32_t, 3>>{{0, 1, 2}}));
  EXPECT_EQ(report.format, "ply-binary-be");
  const std::string points = (dir / "points.ply").string();
  ASSERT_TRUE(writePly(points, s).ok());
  Result<Mesh> read_points = readPly(points);
  ASSERT_TRUE(read_points.ok());
  expectSameSurfels(s, read_points->vertices);
  EXPECT_FALSE(read_points->hasFaces());
  for (const auto& entry : std::filesystem::directory_iterator(dir))
    EXPECT_EQ(entry.path().filename().string().find(".tmp"), std::string::npos) << entry.path();
}

TEST(PlyAliases, NormalXAndRgbAndScale) {
  ReadReport report;
  Result<Mesh> mesh = parse(
      "ply\r\nformat ascii 1.0  \r\ncomment aliases\r\nobj_info test\r\nelement vertex 2\r\n"
      "property double x\r\nproperty double y\r\nproperty double z\r\n"
      "property float normal_x\r\nproperty float normal_y\r\nproperty float normal_z\r\n"
      "property uchar r\r\nproperty uchar g\r\nproperty uchar b\r\nproperty float scale\r\n"
      "end_header\r\n"
      "0.1 0.2 0.3 0 0 1 255 0 51 0.5\r\n"
      "1 2 3\r\n  1 0 0\r\n 0 255 102 0.25\r\n",
      &report);
  ASSERT_TRUE(mesh.ok()) << mesh.status().toString();
  const SurfelSet& s = mesh->vertices;
  ASSERT_EQ(s.size(), 2u);
  EXPECT_EQ(s.position[0], Eigen::Vector3d(0.1, 0.2, 0.3));
  EXPECT_EQ(s.position[1], Eigen::Vector3d(1, 2, 3));
  ASSERT_TRUE(s.hasNormals());
  EXPECT_EQ(s.normal[0], Eigen::Vector3d(0, 0, 1));
  EXPECT_EQ(s.normal[1], Eigen::Vector3d(1, 0, 0));
  ASSERT_TRUE(s.hasColors());
  EXPECT_EQ(s.color[0], Eigen::Vector3f(1.0f, 0.0f, 51.0f / 255.0f));
  EXPECT_EQ(s.color[1], Eigen::Vector3f(0.0f, 1.0f, 102.0f / 255.0f));
  ASSERT_TRUE(s.hasRadii());
  EXPECT_EQ(s.radius, (std::vector<double>{0.5, 0.25}));
  EXPECT_TRUE(s.extra.empty());
  EXPECT_EQ(report.format, "ply-ascii");
  EXPECT_TRUE(report.warnings.empty());
}

TEST(PlyAliases, DiffuseColoursRadiusAndExtras) {
  ReadReport report;
  Result<Mesh> mesh = parse(
      "ply\nformat ascii 1.0\nelement vertex 2\nproperty float32 x\nproperty float32 y\nproperty float32 z\n"
      "property float nx\nproperty float ny\nproperty float nz\n"
      "property uint8 diffuse_red\nproperty uint8 diffuse_green\nproperty uint8 diffuse_blue\n"
      "property uint8 diffuse_alpha\nproperty float64 radius\nproperty int16 confidence\n"
      "property list uchar float texcoord\n"
      "element material 1\nproperty float ambient\nend_header\n"
      "1 2 3 0 1 0 10 20 30 40 2 -5 2 0.5 0.5\n"
      "4 5 6 0 0 -1 255.000 0 1 255 4 7 0\n"
      "0.75\n",
      &report);
  ASSERT_TRUE(mesh.ok()) << mesh.status().toString();
  const SurfelSet& s = mesh->vertices;
  EXPECT_EQ(s.normal[1], Eigen::Vector3d(0, 0, -1));
  EXPECT_EQ(s.color[0], Eigen::Vector3f(10.0f / 255.0f, 20.0f / 255.0f, 30.0f / 255.0f));
  EXPECT_EQ(s.color[1], Eigen::Vector3f(1.0f, 0.0f, 1.0f / 255.0f));
  EXPECT_EQ(s.radius, (std::vector<double>{2, 4}));
  ASSERT_EQ(s.extra.size(), 1u);
  EXPECT_EQ(s.extra[0].name, "confidence");
  EXPECT_EQ(s.extra[0].type, ScalarType::kInt16);
  EXPECT_EQ(s.extra[0].values, (std::vector<double>{-5, 7}));
  EXPECT_EQ(report.ignored_properties,
            (std::vector<std::string>{"vertex.diffuse_alpha", "vertex.texcoord", "material.ambient"}));
}

TEST(PlyAliases, AlphaIgnoredAndReported) {
  ReadReport report;
  Result<Mesh> mesh = parse(
      "ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float y\nproperty float z\n"
      "property uchar red\nproperty uchar green\nproperty uchar blue\nproperty uchar alpha\nend_header\n"
      "0 0 0 1 2 3 4\n",
      &report);
  ASSERT_TRUE(mesh.ok()) << mesh.status().toString();
  EXPECT_EQ(mesh->vertices.color[0], Eigen::Vector3f(1.0f / 255.0f, 2.0f / 255.0f, 3.0f / 255.0f));
  EXPECT_TRUE(mesh->vertices.extra.empty());
  EXPECT_EQ(report.ignored_properties, (std::vector<std::string>{"vertex.alpha"}));
}

TEST(PlyAliases, FloatColoursZeroToOne) {
  ReadReport report;
  Result<Mesh> mesh = parse(
      "ply\nformat ascii 1.0\nelement vertex 2\nproperty float x\nproperty float y\nproperty float z\n"
      "property float red\nproperty float green\nproperty double blue\nend_header\n"
      "0 0 0 0.5 0.25 1\n1 1 1 0 1 0.125\n",
      &report);
  ASSERT_TRUE(mesh.ok()) << mesh.status().toString();
  EXPECT_EQ(mesh->vertices.color[0], Eigen::Vector3f(0.5f, 0.25f, 1.0f));
  EXPECT_EQ(mesh->vertices.color[1], Eigen::Vector3f(0.0f, 1.0f, 0.125f));
  EXPECT_TRUE(report.warnings.empty());
}

TEST(PlyAliases, FloatColoursZeroTo255AreScaledWithAWarning) {
  ReadReport report;
  Result<Mesh> mesh = parse(
      "ply\nformat ascii 1.0\nelement vertex 2\nproperty float x\nproperty float y\nproperty float z\n"
      "property float red\nproperty float green\nproperty float blue\nend_header\n"
      "0 0 0 255 128 0\n1 1 1 1 0.5 51\n",
      &report);
  ASSERT_TRUE(mesh.ok()) << mesh.status().toString();
  EXPECT_EQ(mesh->vertices.color[0], Eigen::Vector3f(1.0f, 128.0f / 255.0f, 0.0f));
  EXPECT_EQ(mesh->vertices.color[1], Eigen::Vector3f(1.0f / 255.0f, 0.5f / 255.0f, 51.0f / 255.0f));
  ASSERT_EQ(report.warnings.size(), 1u);
  EXPECT_NE(report.warnings[0].find("0..255"), std::string::npos) << report.warnings[0];
}

TEST(PlyAliases, UshortColours) {
  Result<Mesh> mesh = parse(
      "ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float y\nproperty float z\n"
      "property ushort red\nproperty ushort green\nproperty ushort blue\nend_header\n"
      "0 0 0 65535 0 32768\n");
  ASSERT_TRUE(mesh.ok()) << mesh.status().toString();
  EXPECT_EQ(mesh->vertices.color[0], Eigen::Vector3f(1.0f, 0.0f, 32768.0f / 65535.0f));
}

TEST(PlyAliases, IncompleteGroupsBecomeExtras) {
  ReadReport report;
  Result<Mesh> mesh = parse(
      "ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float y\nproperty float z\n"
      "property float nx\nproperty uchar red\nproperty uchar green\nend_header\n"
      "0 0 0 0.5 1 2\n",
      &report);
  ASSERT_TRUE(mesh.ok()) << mesh.status().toString();
  const SurfelSet& s = mesh->vertices;
  EXPECT_FALSE(s.hasNormals());
  EXPECT_FALSE(s.hasColors());
  ASSERT_EQ(s.extra.size(), 3u);
  EXPECT_EQ(s.extra[0].name, "nx");
  EXPECT_EQ(s.extra[0].values[0], 0.5);
  EXPECT_EQ(s.extra[1].name, "red");
  EXPECT_EQ(s.extra[1].type, ScalarType::kUInt8);
  EXPECT_EQ(s.extra[2].values[0], 2.0);
  EXPECT_EQ(report.warnings.size(), 2u);
}

TEST(PlyFaces, QuadsAndPentagonsAreFanTriangulated) {
  ReadReport report;
  Result<Mesh> mesh = parse(
      "ply\nformat ascii 1.0\nelement vertex 6\nproperty float x\nproperty float y\nproperty float z\n"
      "element face 4\nproperty uchar flags\nproperty list uchar uint vertex_indices\nend_header\n"
      "0 0 0\n1 0 0\n1 1 0\n0 1 0\n0 2 0\n1 2 0\n"
      "0 4 0 1 2 3\n0 5 5 4 3 2 1\n1 2 0 1\n0 3 3 4 5\n",
      &report);
  ASSERT_TRUE(mesh.ok()) << mesh.status().toString();
  const std::vector<std::array<uint32_t, 3>> expected = {{0, 1, 2}, {0, 2, 3}, {5, 4, 3}, {5, 3, 2},
                                                         {5, 2, 1}, {3, 4, 5}};
  EXPECT_EQ(mesh->triangles, expected);
  EXPECT_EQ(report.faces_read, 4u);
  EXPECT_EQ(report.triangles, 6u);
  EXPECT_EQ(report.ignored_properties, (std::vector<std::string>{"face.flags"}));
  ASSERT_EQ(report.warnings.size(), 1u);
  EXPECT_NE(report.warnings[0].find("fewer than 3"), std::string::npos);
}

// Indices 0 1 2 3 4 -1 5 6 7 7 8 9: the second run has two degenerate triangles that are
// skipped but still count for the winding.
const std::vector<std::array<uint32_t, 3>> kStripTriangles = {{0, 1, 2}, {2, 1, 3}, {2, 3, 4}, {5, 6, 7}, {8, 7, 9}};

TEST(PlyFaces, TristripsWithRestartsAndAlternatingWinding) {
  std::string text =
      "ply\nformat ascii 1.0\nelement vertex 10\nproperty float x\nproperty float y\nproperty float z\n"
      "element tristrips 1\nproperty list int int vertex_indices\nend_header\n";
  for (int i = 0; i < 10; ++i) text += std::to_string(i) + " 0 0\n";
  text += "12 0 1 2 3 4 -1 5 6 7 7 8 9\n";
  ReadReport report;
  Result<Mesh> mesh = parse(text, &report);
  ASSERT_TRUE(mesh.ok()) << mesh.status().toString();
  EXPECT_EQ(mesh->triangles, kStripTriangles);
  EXPECT_EQ(report.faces_read, 2u);  // two strips
  EXPECT_EQ(report.triangles, 5u);
}

// Appends values in a chosen byte order, for hand-made binary files.
struct Bytes {
  bool big_endian = false;
  std::string data;
  template <class T>
  Bytes& put(T value) {
    char raw[sizeof(T)];
    std::memcpy(raw, &value, sizeof(T));
    if (big_endian) std::reverse(raw, raw + sizeof(T));
    data.append(raw, sizeof(T));
    return *this;
  }
};

TEST(PlyFaces, BinaryTristripsAndFacesInBothByteOrders) {
  for (bool big : {false, true}) {
    Bytes b{big,
            std::string("ply\nformat ") + (big ? "binary_big_endian" : "binary_little_endian") +
                " 1.0\nelement vertex 10\nproperty short x\nproperty float y\nproperty double z\n"
                "element face 1\nproperty list uchar ushort vertex_indices\n"
                "element tristrips 1\nproperty list uint uint vertex_indices\nend_header\n"};
    for (int i = 0; i < 10; ++i) b.put<int16_t>(int16_t(i - 5)).put<float>(0.5f * i).put<double>(-0.25 * i);
    b.put<uint8_t>(4).put<uint16_t>(9).put<uint16_t>(8).put<uint16_t>(7).put<uint16_t>(6);
    b.put<uint32_t>(12);
    for (uint32_t v : {0u, 1u, 2u, 3u, 4u, 0xFFFFFFFFu, 5u, 6u, 7u, 7u, 8u, 9u}) b.put<uint32_t>(v);
    ReadReport report;
    Result<Mesh> mesh = parse(b.data, &report);
    ASSERT_TRUE(mesh.ok()) << mesh.status().toString();
    EXPECT_EQ(report.format, big ? "ply-binary-be" : "ply-binary-le");
    ASSERT_EQ(mesh->vertices.size(), 10u);
    EXPECT_EQ(mesh->vertices.position[3], Eigen::Vector3d(-2, 1.5, -0.75));
    std::vector<std::array<uint32_t, 3>> expected = {{9, 8, 7}, {9, 7, 6}};
    expected.insert(expected.end(), kStripTriangles.begin(), kStripTriangles.end());
    EXPECT_EQ(mesh->triangles, expected);
    EXPECT_EQ(report.faces_read, 3u);
  }
}

TEST(PlyReader, AsciiRecordsMayWrapAndIntegersMayHaveDecimals) {
  Result<Mesh> mesh = parse(
      "ply\nformat ascii 1.0\nelement vertex 2\nproperty float x\nproperty float y\n\nproperty float z\n"
      "property int label\nend_header\n1\n2\n3 -7.000\t+4 5e0 +6\n   1e1\n");
  ASSERT_TRUE(mesh.ok()) << mesh.status().toString();
  EXPECT_EQ(mesh->vertices.position[0], Eigen::Vector3d(1, 2, 3));
  EXPECT_EQ(mesh->vertices.position[1], Eigen::Vector3d(4, 5, 6));
  EXPECT_EQ(mesh->vertices.extra[0].values, (std::vector<double>{-7, 10}));
}

TEST(PlyReader, ZeroVerticesIsAnEmptyMesh) {
  ReadReport report;
  Result<Mesh> mesh = parse(
      "ply\nformat binary_little_endian 1.0\nelement vertex 0\nproperty float x\nproperty float y\n"
      "property float z\nelement face 0\nproperty list uchar int vertex_indices\nend_header\n",
      &report);
  ASSERT_TRUE(mesh.ok()) << mesh.status().toString();
  EXPECT_TRUE(mesh->vertices.empty());
  EXPECT_FALSE(mesh->hasFaces());
  EXPECT_EQ(report.vertex_records, 0u);
}

TEST(PlySharedModels, MaxPlanckAscii) {
  const std::string path = std::string(SURFELWAVE_SHARED_DATA) + "/max-planck/maxplanck.ply";
  if (!std::filesystem::exists(path)) GTEST_SKIP() << "shared model missing: " << path;
  ReadReport report;
  Result<Mesh> mesh = readPly(path, &report);
  ASSERT_TRUE(mesh.ok()) << mesh.status().toString();
  EXPECT_EQ(report.format, "ply-ascii");
  EXPECT_EQ(report.vertex_records, 25445u);
  EXPECT_EQ(mesh->vertices.size(), 25445u);
  EXPECT_EQ(report.faces_read, 50801u);
  EXPECT_EQ(mesh->triangles.size(), 50801u);
  EXPECT_EQ(report.triangles, 50801u);
  EXPECT_FALSE(mesh->vertices.hasNormals());
  EXPECT_FALSE(mesh->vertices.hasColors());
  EXPECT_EQ(mesh->vertices.position[0],
            Eigen::Vector3d(double(97.698097f), double(58.183704f), double(44.511803f)));
  EXPECT_TRUE(report.warnings.empty());
  // Binary rewrite reads back identically.
  Result<Mesh> again = parse(encodePly(mesh->vertices, mesh->triangles));
  ASSERT_TRUE(again.ok());
  expectSameSurfels(mesh->vertices, again->vertices);
  EXPECT_EQ(again->triangles, mesh->triangles);
}

TEST(PlySharedModels, ChameleonBinary) {
  const std::string path = std::string(SURFELWAVE_SHARED_DATA) + "/chameleon/chameleon4k.ply";
  if (!std::filesystem::exists(path)) GTEST_SKIP() << "shared model missing: " << path;
  ReadReport report;
  Result<Mesh> mesh = readPly(path, &report);
  ASSERT_TRUE(mesh.ok()) << mesh.status().toString();
  const SurfelSet& s = mesh->vertices;
  EXPECT_EQ(report.format, "ply-binary-le");
  EXPECT_EQ(s.size(), 4594u);
  ASSERT_TRUE(s.hasNormals());
  ASSERT_TRUE(s.hasColors());
  EXPECT_FALSE(s.hasRadii());
  EXPECT_TRUE(s.extra.empty());
  EXPECT_FALSE(mesh->hasFaces());
  EXPECT_EQ(report.ignored_properties, (std::vector<std::string>{"vertex.alpha"}));
  for (std::size_t i = 0; i < s.size(); ++i) {
    EXPECT_NEAR(s.normal[i].norm(), 1.0, 1e-3) << i;
    for (int c = 0; c < 3; ++c) {
      const double scaled = s.color[i][c] * 255.0;
      EXPECT_NEAR(scaled, std::round(scaled), 1e-4) << i;  // 8-bit colours
    }
  }
  for (PlyEncoding encoding : kEncodings) {
    Result<Mesh> again = parse(encodePly(s, {}, options(encoding)));
    ASSERT_TRUE(again.ok());
    expectSameSurfels(s, again->vertices);
  }
}

}  // namespace
}  // namespace surfelwave
