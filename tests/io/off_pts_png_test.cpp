// Tests of readOff, readPts, readPng and writePng: hand-written files, conversions, errors
// with file and line or byte offset, and the shared models.
#include <gtest/gtest.h>
#include <png.h>

#include <array>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include "surfelwave/io.h"

namespace surfelwave {
namespace {

namespace fs = std::filesystem;
using Tri = std::array<uint32_t, 3>;

std::string tmpPath(const std::string& name) {
  const fs::path dir = fs::path(SURFELWAVE_TEST_TMP) / "off_pts_png";
  fs::create_directories(dir);
  return (dir / name).string();
}

std::string writeBytes(const std::string& name, const std::string& bytes) {
  const std::string path = tmpPath(name);
  std::ofstream out(path, std::ios::binary);
  out << bytes;
  return path;
}

std::string sharedModel(const std::string& relative) {
  return (fs::path(SURFELWAVE_SHARED_DATA) / relative).string();
}

#define SKIP_IF_MISSING(path) \
  if (!fs::exists(path)) GTEST_SKIP() << "shared model " << path << " is missing"

void expectMessage(const Status& status, const std::string& path, const std::vector<std::string>& parts) {
  const std::string& msg = status.message();
  EXPECT_EQ(msg.rfind(path, 0), 0u) << msg;
  for (const std::string& part : parts) EXPECT_NE(msg.find(part), std::string::npos) << msg << " lacks " << part;
}

// ---------------------------------------------------------------- OFF

TEST(OffReader, PlainWithTriangleAndQuad) {
  ReadReport report;
  Result<Mesh> mesh = readOff(
      writeBytes("plain.off", "OFF\n5 2 0\n0 0 0\n1 0 0\n1 1 0\n0 1 0\n0.5 0.5 -1.25e1\n3 0 1 4\n4 0 1 2 3\n"),
      &report);
  ASSERT_TRUE(mesh.ok()) << mesh.status().toString();
  ASSERT_EQ(mesh->vertices.size(), 5u);
  EXPECT_EQ(mesh->vertices.position[4], Eigen::Vector3d(0.5, 0.5, -12.5));
  EXPECT_EQ(mesh->triangles, (std::vector<Tri>{{0, 1, 4}, {0, 1, 2}, {0, 2, 3}}));
  EXPECT_FALSE(mesh->vertices.hasColors());
  EXPECT_FALSE(mesh->vertices.hasNormals());
  EXPECT_EQ(report.format, "off");
  EXPECT_EQ(report.vertex_records, 5u);
  EXPECT_EQ(report.faces_read, 2u);
  EXPECT_EQ(report.triangles, 3u);
  EXPECT_TRUE(report.warnings.empty());
}

TEST(OffReader, CountsOnHeaderLineCommentsAndCrLf) {
  const std::string text =
      "# leading comment\r\n"
      "OFF 4 1 6 # counts here\r\n"
      "\r\n"
      "# a comment between records\r\n"
      "0 0 0\r\n1 0 0  # trailing\r\n0 1 0\r\n0 0 1\r\n"
      "   \r\n"
      "# faces\r\n"
      "6 0 1 2 3 2 1\r\n";
  Result<Mesh> mesh = readOff(writeBytes("comments.off", text));
  ASSERT_TRUE(mesh.ok()) << mesh.status().toString();
  ASSERT_EQ(mesh->vertices.size(), 4u);
  EXPECT_EQ(mesh->vertices.position[3], Eigen::Vector3d(0, 0, 1));
  EXPECT_EQ(mesh->triangles, (std::vector<Tri>{{0, 1, 2}, {0, 2, 3}, {0, 3, 2}, {0, 2, 1}}));
}

TEST(OffReader, CoffIntegerColoursAndFaceColoursIgnored) {
  const std::string text =
      "COFF\n3 1 3\n0 0 0 255 0 0 255\n1 0 0 0 51 0 255\n0 1 0 0 0 255 128\n3 0 1 2 0.5 0.5 0.5 1\n";
  Result<Mesh> mesh = readOff(writeBytes("coff_int.off", text));
  ASSERT_TRUE(mesh.ok()) << mesh.status().toString();
  ASSERT_TRUE(mesh->vertices.hasColors());
  EXPECT_EQ(mesh->vertices.color[0], Eigen::Vector3f(1, 0, 0));
  EXPECT_FLOAT_EQ(mesh->vertices.color[1].y(), 0.2f);
  EXPECT_EQ(mesh->vertices.color[2], Eigen::Vector3f(0, 0, 1));
  EXPECT_EQ(mesh->vertices.position[1], Eigen::Vector3d(1, 0, 0));
  EXPECT_EQ(mesh->triangles, (std::vector<Tri>{{0, 1, 2}}));
}

TEST(OffReader, CoffFloatColoursWithoutAlpha) {
  Result<Mesh> mesh =
      readOff(writeBytes("coff_float.off", "COFF\n3 1 0\n0 0 0 1.0 0 0\n1 0 0 0 0.5 0\n0 1 0 0 0 0.25\n3 2 1 0\n"));
  ASSERT_TRUE(mesh.ok()) << mesh.status().toString();
  EXPECT_EQ(mesh->vertices.color[0], Eigen::Vector3f(1, 0, 0));
  EXPECT_EQ(mesh->vertices.color[1], Eigen::Vector3f(0, 0.5f, 0));
  EXPECT_EQ(mesh->vertices.color[2], Eigen::Vector3f(0, 0, 0.25f));
  EXPECT_EQ(mesh->triangles, (std::vector<Tri>{{2, 1, 0}}));
}

TEST(OffReader, NoffAndCnoffNormals) {
  Result<Mesh> n = readOff(writeBytes("noff.off", "NOFF\n3 1 0\n0 0 0 0 0 2\n1 0 0 0 1 0\n0 1 0 1 0 0\n3 0 1 2\n"));
  ASSERT_TRUE(n.ok()) << n.status().toString();
  ASSERT_TRUE(n->vertices.hasNormals());
  EXPECT_EQ(n->vertices.normal[0], Eigen::Vector3d(0, 0, 1));
  EXPECT_EQ(n->vertices.normal[2], Eigen::Vector3d(1, 0, 0));
  Result<Mesh> cn = readOff(writeBytes("cnoff.off", "CNOFF\n1 0 0\n1 2 3 0 1 0 0 255 0 255\n"));
  ASSERT_TRUE(cn.ok()) << cn.status().toString();
  EXPECT_EQ(cn->vertices.position[0], Eigen::Vector3d(1, 2, 3));
  EXPECT_EQ(cn->vertices.normal[0], Eigen::Vector3d(0, 1, 0));
  EXPECT_EQ(cn->vertices.color[0], Eigen::Vector3f(0, 1, 0));
  EXPECT_FALSE(cn->hasFaces());
}

void expectOffError(const std::string& name, const std::string& text, ErrorCode code,
                    const std::vector<std::string>& parts) {
  const std::string path = writeBytes(name, text);
  Result<Mesh> mesh = readOff(path);
  ASSERT_FALSE(mesh.ok()) << name;
  EXPECT_EQ(mesh.status().code(), code) << mesh.status().toString();
  expectMessage(mesh.status(), path, parts);
}

TEST(OffErrors, MissingEmptyAndBadHeader) {
  const std::string missing = tmpPath("missing.off");
  Result<Mesh> mesh = readOff(missing);
  ASSERT_FALSE(mesh.ok());
  EXPECT_EQ(mesh.status().code(), ErrorCode::kFileNotFound);
  expectMessage(mesh.status(), missing, {});
  expectOffError("empty.off", "", ErrorCode::kEmptyFile, {});
  expectOffError("comments_only.off", "# nothing\n\n", ErrorCode::kEmptyFile, {});
  expectOffError("ply_header.off", "ply\nformat ascii 1.0\n", ErrorCode::kBadHeader, {":1:", "ply"});
  expectOffError("four_off.off", "4OFF\n1 0 0\n0 0 0 1\n", ErrorCode::kUnsupported, {":1:", "4OFF"});
  expectOffError("bad_counts.off", "OFF\n3 x 0\n", ErrorCode::kBadHeader, {":2:", "x"});
  expectOffError("no_counts.off", "OFF\n", ErrorCode::kTruncated, {"counts"});
}

TEST(OffErrors, TruncatedVerticesAndFaces) {
  expectOffError("short_vertices.off", "OFF\n4 1 0\n0.0 0.0 0.0\n1.0 0.0 0.0\n0.0 1.0 0.0\n", ErrorCode::kTruncated,
                 {"3 of 4 vertices"});
  expectOffError("short_faces.off", "OFF\n3 2 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n", ErrorCode::kTruncated,
                 {"1 of 2 faces"});
  expectOffError("short_face.off", "OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n4 0 1 2\n", ErrorCode::kBadToken,
                 {":6:", "3 of its 4"});
}

TEST(OffErrors, HugeCountsInATinyFile) {
  expectOffError("huge.off", "OFF\n1000000000 2000000000 0\n0 0 0\n", ErrorCode::kCountTooLarge,
                 {":2:", "1000000000 vertices"});
  expectOffError("huge2.off", "OFF 99999999999999999 1 0\n", ErrorCode::kCountTooLarge, {":1:"});
  expectOffError("huge3.off", "OFF\n2 0 0\n0 0 0\n", ErrorCode::kCountTooLarge, {":2:"});
}

TEST(OffErrors, BadTokensIndicesAndNonFinite) {
  expectOffError("bad_coord.off", "OFF\n3 1 0\n0 0 0\n1 zero 0\n0 1 0\n3 0 1 2\n", ErrorCode::kBadToken,
                 {":4:", "zero", "vertex 1"});
  expectOffError("bad_index.off", "OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 two\n", ErrorCode::kBadToken,
                 {":6:", "two"});
  expectOffError("index_range.off", "OFF\n3 2 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n3 0 1 3\n",
                 ErrorCode::kIndexOutOfRange, {":7:", "index 3"});
  expectOffError("index_negative.off", "OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 -1 2\n", ErrorCode::kIndexOutOfRange,
                 {":6:", "index -1"});
  expectOffError("nan.off", "OFF\n3 0 0\n0 0 0\n1 NaN 0\n0 1 0\n", ErrorCode::kNonFinite, {":4:", "NaN"});
  expectOffError("inf.off", "OFF\n3 0 0\n0 0 0\n1 0 0\ninf 1 0\n", ErrorCode::kNonFinite, {":5:"});
  expectOffError("bad_color.off", "COFF\n1 0 0\n0 0 0 255 red 0\n", ErrorCode::kBadToken, {":3:", "red"});
}

TEST(OffShared, BunnyAndLion) {
  const std::string bunny = sharedModel("bunny/bunny.off");
  const std::string lion = sharedModel("lion/lion.off");
  SKIP_IF_MISSING(bunny);
  SKIP_IF_MISSING(lion);
  ReadReport report;
  Result<Mesh> b = readOff(bunny, &report);
  ASSERT_TRUE(b.ok()) << b.status().toString();
  EXPECT_EQ(b->vertices.size(), 3485u);
  EXPECT_EQ(b->triangles.size(), 6966u);
  EXPECT_EQ(report.faces_read, 6966u);
  EXPECT_EQ(b->vertices.position[0], Eigen::Vector3d(-0.0260146, 0.112578, 0.0363871));
  EXPECT_EQ(b->triangles[0], (Tri{2784, 2497, 2027}));
  Result<Mesh> l = readOff(lion);
  ASSERT_TRUE(l.ok()) << l.status().toString();
  EXPECT_EQ(l->vertices.size(), 8356u);
  EXPECT_EQ(l->triangles.size(), 16674u);
  EXPECT_EQ(l->vertices.position[0], Eigen::Vector3d(40.421, 0.452149, -13.5212));
  EXPECT_EQ(l->triangles[0], (Tri{2109, 97, 2111}));
}

// ---------------------------------------------------------------- PTS

std::string ptsHeader(const std::vector<std::string>& properties, const std::string& count) {
  std::string h = "[Expe/PointSet/Binary/0.1]\n";
  for (const std::string& p : properties) h += "property " + p + "\n";
  return h + "nofpoints " + count + "\ndata\n";
}

void appendFloat(std::string& out, float f) {
  uint32_t bits;
  std::memcpy(&bits, &f, 4);
  for (int i = 0; i < 4; ++i) out.push_back(static_cast<char>((bits >> (8 * i)) & 0xff));
}

TEST(PtsReader, SmallFileWithUnknownProperty) {
  std::string bytes = ptsHeader({"position 12", "confidence 2", "radius 4", "color 4"}, "2");
  const float pos[2][3] = {{1.5f, -2.f, 3.25f}, {0.f, 1e-3f, 7.f}};
  for (int i = 0; i < 2; ++i) {
    for (float f : pos[i]) appendFloat(bytes, f);
    bytes += "\x01\x02";
    appendFloat(bytes, 0.5f * (i + 1));
    bytes += i == 0 ? std::string("\xff\x00\x33\x80", 4) : std::string("\x00\x66\x00\xff", 4);
  }
  ReadReport report;
  Result<Mesh> mesh = readPts(writeBytes("small.pts", bytes), &report);
  ASSERT_TRUE(mesh.ok()) << mesh.status().toString();
  const SurfelSet& s = mesh->vertices;
  ASSERT_EQ(s.size(), 2u);
  EXPECT_EQ(s.position[0], Eigen::Vector3d(1.5, -2, 3.25));
  EXPECT_EQ(s.position[1], Eigen::Vector3d(0, double(1e-3f), 7));
  EXPECT_EQ(s.radius, (std::vector<double>{0.5, 1.0}));
  EXPECT_EQ(s.color[0], Eigen::Vector3f(1, 0, 0.2f));
  EXPECT_EQ(s.color[1], Eigen::Vector3f(0, 0.4f, 0));
  EXPECT_FALSE(s.hasNormals());
  EXPECT_TRUE(s.consistent());
  EXPECT_FALSE(mesh->hasFaces());
  EXPECT_EQ(report.format, "pts");
  EXPECT_EQ(report.vertex_records, 2u);
  EXPECT_EQ(report.ignored_properties, (std::vector<std::string>{"confidence", "color.alpha"}));
}

void expectPtsError(const std::string& name, const std::string& bytes, ErrorCode code,
                    const std::vector<std::string>& parts) {
  const std::string path = writeBytes(name, bytes);
  Result<Mesh> mesh = readPts(path);
  ASSERT_FALSE(mesh.ok()) << name;
  EXPECT_EQ(mesh.status().code(), code) << mesh.status().toString();
  expectMessage(mesh.status(), path, parts);
}

TEST(PtsErrors, TruncatedHugeNanAndHeaders) {
  std::string one_point = ptsHeader({"position 12", "radius 4"}, "3");
  const std::size_t data_offset = one_point.size();
  for (float f : {1.f, 2.f, 3.f, 4.f}) appendFloat(one_point, f);
  expectPtsError("truncated.pts", one_point, ErrorCode::kTruncated,
                 {"offset " + std::to_string(data_offset), "1 complete records"});
  expectPtsError("huge.pts", ptsHeader({"position 12"}, "1099511627776"), ErrorCode::kCountTooLarge,
                 {"1099511627776"});

  std::string nan_point = ptsHeader({"radius 4", "position 12"}, "2");
  const std::size_t nan_offset = nan_point.size();
  for (float f : {1.f, 0.f, 0.f, 0.f, 1.f, 0.f, std::nanf(""), 0.f}) appendFloat(nan_point, f);
  expectPtsError("nan.pts", nan_point, ErrorCode::kNonFinite,
                 {"point 1", "byte offset " + std::to_string(nan_offset + 16 + 4), "position"});

  expectPtsError("empty.pts", "", ErrorCode::kEmptyFile, {});
  expectPtsError("not_expe.pts", "ply\nformat ascii 1.0\n", ErrorCode::kBadHeader, {":1:"});
  expectPtsError("no_data.pts", "[Expe/PointSet/Binary/0.1]\nproperty position 12\nnofpoints 2\n",
                 ErrorCode::kTruncated, {"data"});
  expectPtsError("bad_property.pts", ptsHeader({"position twelve"}, "1"), ErrorCode::kBadHeader, {":2:", "twelve"});
  expectPtsError("bad_size.pts", ptsHeader({"position 24"}, "1") + std::string(24, '\0'), ErrorCode::kUnsupported,
                 {":2:", "position", "24"});
  expectPtsError("no_position.pts", ptsHeader({"radius 4"}, "1") + std::string(4, '\0'),
                 ErrorCode::kMissingProperty, {"position"});
  expectPtsError("bad_count.pts", ptsHeader({"position 12"}, "-1"), ErrorCode::kBadHeader, {":3:"});
}

TEST(PtsShared, ChameleonMatchesItsPly) {
  const std::string pts = sharedModel("chameleon/chameleon4k.pts");
  SKIP_IF_MISSING(pts);
  ReadReport report;
  Result<Mesh> mesh = readPts(pts, &report);
  ASSERT_TRUE(mesh.ok()) << mesh.status().toString();
  const SurfelSet& s = mesh->vertices;
  ASSERT_EQ(s.size(), 4594u);
  ASSERT_TRUE(s.hasRadii());
  ASSERT_TRUE(s.hasNormals());
  ASSERT_TRUE(s.hasColors());
  EXPECT_TRUE(s.consistent());
  for (std::size_t i = 0; i < s.size(); ++i) {
    ASSERT_EQ(s.radius[i], 1.0) << i;
    ASSERT_NEAR(s.normal[i].norm(), 1.0, 1e-5) << i;
  }
  EXPECT_EQ(s.position[0].cast<float>(), Eigen::Vector3f(0.12627701461315155f, 5.8335957527160645f, 8.265296936035156f));
  EXPECT_EQ(s.color[0], Eigen::Vector3f(60, 90, 62) / 255.f);
  EXPECT_EQ(s.color[1], Eigen::Vector3f(98, 106, 75) / 255.f);
  EXPECT_EQ(report.ignored_properties, (std::vector<std::string>{"color.alpha"}));
  EXPECT_TRUE(report.warnings.empty());

  const std::string ply = sharedModel("chameleon/chameleon4k.ply");
  SKIP_IF_MISSING(ply);
  Result<Mesh> from_ply = readPly(ply);
  ASSERT_TRUE(from_ply.ok()) << from_ply.status().toString();
  ASSERT_EQ(from_ply->vertices.size(), s.size());
  for (std::size_t i = 0; i < s.size(); ++i) ASSERT_EQ(from_ply->vertices.position[i], s.position[i]) << i;
}

// ---------------------------------------------------------------- PNG

Image patternImage(int width, int height) {
  Image image;
  image.width = width;
  image.height = height;
  image.rgb.resize(static_cast<std::size_t>(width) * height * 3);
  uint32_t state = 12345;
  for (uint8_t& b : image.rgb) {
    state = state * 1664525u + 1013904223u;
    b = static_cast<uint8_t>(state >> 24);
  }
  return image;
}

TEST(PngIo, RoundTripIsExact) {
  const Image image = patternImage(17, 13);
  const std::string path = tmpPath("roundtrip.png");
  ASSERT_TRUE(writePng(path, image).ok());
  Result<Image> back = readPng(path);
  ASSERT_TRUE(back.ok()) << back.status().toString();
  EXPECT_EQ(back->width, 17);
  EXPECT_EQ(back->height, 13);
  EXPECT_EQ(back->rgb, image.rgb);
}

TEST(PngIo, WriteRejectsInconsistentImages) {
  Image bad = patternImage(4, 4);
  bad.rgb.pop_back();
  const std::string path = tmpPath("bad.png");
  Status st = writePng(path, bad);
  EXPECT_EQ(st.code(), ErrorCode::kInvalidArgument);
  expectMessage(st, path, {});
  EXPECT_EQ(writePng(path, Image{}).code(), ErrorCode::kInvalidArgument);
}

TEST(PngErrors, TruncatedNotPngAndMissing) {
  const std::string path = tmpPath("whole.png");
  ASSERT_TRUE(writePng(path, patternImage(40, 30)).ok());
  std::ifstream in(path, std::ios::binary);
  const std::string whole((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  ASSERT_GT(whole.size(), 100u);
  for (std::size_t cut : {std::size_t{4}, std::size_t{8}, std::size_t{20}, std::size_t{40}, whole.size() / 2,
                          whole.size() - 13}) {
    const std::string cut_path = writeBytes("cut" + std::to_string(cut) + ".png", whole.substr(0, cut));
    Result<Image> image = readPng(cut_path);
    ASSERT_FALSE(image.ok()) << cut;
    EXPECT_TRUE(image.status().code() == ErrorCode::kTruncated || image.status().code() == ErrorCode::kBadHeader)
        << image.status().toString();
    expectMessage(image.status(), cut_path, {});
  }
  Result<Image> half = readPng(tmpPath("cut" + std::to_string(whole.size() / 2) + ".png"));
  EXPECT_EQ(half.status().code(), ErrorCode::kTruncated);

  const std::string text = writeBytes("text.png", "this is not a png file at all");
  Result<Image> not_png = readPng(text);
  EXPECT_EQ(not_png.status().code(), ErrorCode::kBadHeader);
  expectMessage(not_png.status(), text, {"not a PNG"});

  const std::string missing = tmpPath("missing.png");
  Result<Image> absent = readPng(missing);
  EXPECT_EQ(absent.status().code(), ErrorCode::kFileNotFound);
  expectMessage(absent.status(), missing, {});
}

// Writes a PNG with libpng directly, in any colour type and bit depth.
struct RawPng {
  int width, height, bit_depth, color_type;
  bool interlace = false;
  std::vector<uint8_t> bytes;  // rows as libpng expects them (16-bit big-endian)
  std::vector<png_color> palette;
  std::vector<uint8_t> palette_alpha;
};

bool writeRawPng(const std::string& path, RawPng& raw) {
  FILE* f = std::fopen(path.c_str(), "wb");
  if (!f) return false;
  png_structp png = png_create_write_struct(PNG_LIBPNG_VER_STRING, nullptr, nullptr, nullptr);
  png_infop info = png_create_info_struct(png);
  if (setjmp(png_jmpbuf(png))) {
    png_destroy_write_struct(&png, &info);
    std::fclose(f);
    return false;
  }
  png_init_io(png, f);
  png_set_IHDR(png, info, raw.width, raw.height, raw.bit_depth, raw.color_type,
               raw.interlace ? PNG_INTERLACE_ADAM7 : PNG_INTERLACE_NONE, PNG_COMPRESSION_TYPE_DEFAULT,
               PNG_FILTER_TYPE_DEFAULT);
  if (!raw.palette.empty()) png_set_PLTE(png, info, raw.palette.data(), static_cast<int>(raw.palette.size()));
  if (!raw.palette_alpha.empty())
    png_set_tRNS(png, info, raw.palette_alpha.data(), static_cast<int>(raw.palette_alpha.size()), nullptr);
  png_write_info(png, info);
  const std::size_t row_bytes = raw.bytes.size() / raw.height;
  std::vector<png_bytep> rows(raw.height);
  for (int y = 0; y < raw.height; ++y) rows[y] = raw.bytes.data() + y * row_bytes;
  png_write_image(png, rows.data());
  png_write_end(png, nullptr);
  png_destroy_write_struct(&png, &info);
  return std::fclose(f) == 0;
}

TEST(PngConversions, GreyPaletteAlphaAnd16Bit) {
  {  // 8-bit grey, interlaced
    RawPng raw{3, 2, 8, PNG_COLOR_TYPE_GRAY, true, {0, 100, 200, 50, 150, 255}, {}, {}};
    const std::string path = tmpPath("grey.png");
    ASSERT_TRUE(writeRawPng(path, raw));
    Result<Image> image = readPng(path);
    ASSERT_TRUE(image.ok()) << image.status().toString();
    EXPECT_EQ(image->rgb, (std::vector<uint8_t>{0, 0, 0, 100, 100, 100, 200, 200, 200, 50, 50, 50, 150, 150, 150,
                                                255, 255, 255}));
  }
  {  // 1-bit grey: 0b10100000 → white, black, white
    RawPng raw{3, 1, 1, PNG_COLOR_TYPE_GRAY, false, {0xa0}, {}, {}};
    const std::string path = tmpPath("grey1.png");
    ASSERT_TRUE(writeRawPng(path, raw));
    Result<Image> image = readPng(path);
    ASSERT_TRUE(image.ok()) << image.status().toString();
    EXPECT_EQ(image->rgb, (std::vector<uint8_t>{255, 255, 255, 0, 0, 0, 255, 255, 255}));
  }
  {  // grey + alpha
    RawPng raw{2, 1, 8, PNG_COLOR_TYPE_GRAY_ALPHA, false, {10, 0, 20, 255}, {}, {}};
    const std::string path = tmpPath("grey_alpha.png");
    ASSERT_TRUE(writeRawPng(path, raw));
    Result<Image> image = readPng(path);
    ASSERT_TRUE(image.ok()) << image.status().toString();
    EXPECT_EQ(image->rgb, (std::vector<uint8_t>{10, 10, 10, 20, 20, 20}));
  }
  {  // 4-bit palette with transparency
    RawPng raw{3, 1, 4, PNG_COLOR_TYPE_PALETTE, false, {0x12, 0x00}, {{9, 8, 7}, {1, 2, 3}, {250, 251, 252}}, {0, 128}};
    const std::string path = tmpPath("palette.png");
    ASSERT_TRUE(writeRawPng(path, raw));
    Result<Image> image = readPng(path);
    ASSERT_TRUE(image.ok()) << image.status().toString();
    EXPECT_EQ(image->width, 3);
    EXPECT_EQ(image->rgb, (std::vector<uint8_t>{1, 2, 3, 250, 251, 252, 9, 8, 7}));
  }
  {  // 16-bit RGBA
    RawPng raw{1, 2, 16, PNG_COLOR_TYPE_RGB_ALPHA, false,
               {0xff, 0xff, 0x80, 0x80, 0x00, 0x00, 0x00, 0x00, 0x12, 0x12, 0x00, 0x00, 0xfe, 0xfe, 0x00, 0xff},
               {}, {}};
    const std::string path = tmpPath("rgba16.png");
    ASSERT_TRUE(writeRawPng(path, raw));
    Result<Image> image = readPng(path);
    ASSERT_TRUE(image.ok()) << image.status().toString();
    EXPECT_EQ(image->width, 1);
    EXPECT_EQ(image->height, 2);
    EXPECT_EQ(image->rgb, (std::vector<uint8_t>{255, 128, 0, 18, 0, 254}));
  }
}

TEST(PngErrors, AbsurdDimensionsAreUnsupported) {
  RawPng raw{40000, 1, 1, PNG_COLOR_TYPE_GRAY, false, std::vector<uint8_t>(5000, 0), {}, {}};
  const std::string path = tmpPath("wide.png");
  ASSERT_TRUE(writeRawPng(path, raw));
  Result<Image> image = readPng(path);
  ASSERT_FALSE(image.ok());
  EXPECT_EQ(image.status().code(), ErrorCode::kUnsupported);
  expectMessage(image.status(), path, {"40000x1"});
}

TEST(PngShared, BobTexture) {
  const std::string path = sharedModel("bob/bob_diffuse.png");
  SKIP_IF_MISSING(path);
  Result<Image> image = readPng(path);
  ASSERT_TRUE(image.ok()) << image.status().toString();
  EXPECT_EQ(image->width, 2048);
  EXPECT_EQ(image->height, 2048);
  EXPECT_EQ(image->rgb.size(), 2048u * 2048u * 3u);
}

}  // namespace
}  // namespace surfelwave
