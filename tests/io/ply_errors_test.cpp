// PLY reader on bad input: each case fails with its error code and a message that names the file,
// the element and property, and the line (ascii) or byte offset (binary). Every prefix and many
// bit-flipped variants of a valid file are read without crashing.
#include <gtest/gtest.h>

#include <algorithm>
#include <cstring>
#include <initializer_list>
#include <string>

#include "surfelwave/io.h"

namespace surfelwave {
namespace {

Result<Mesh> parse(const std::string& text, const std::string& name = "bad.ply") {
  return readPlyFromMemory(name, reinterpret_cast<const uint8_t*>(text.data()), text.size());
}

void expectError(const std::string& text, ErrorCode code, std::initializer_list<std::string> parts) {
  Result<Mesh> mesh = parse(text);
  ASSERT_FALSE(mesh.ok()) << "expected " << errorCodeName(code);
  const std::string& message = mesh.status().message();
  EXPECT_EQ(mesh.status().code(), code) << message;
  EXPECT_EQ(message.rfind("bad.ply: ", 0), 0u) << message;
  for (const std::string& part : parts) EXPECT_NE(message.find(part), std::string::npos) << "'" << part << "' in: " << message;
}

const std::string kAsciiXyz =
    "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\nend_header\n";

struct Bytes {
  std::string data;
  template <class T>
  Bytes& put(T value) {
    char raw[sizeof(T)];
    std::memcpy(raw, &value, sizeof(T));
    data.append(raw, sizeof(T));
    return *this;
  }
};

SurfelSet tenSurfels() {
  SurfelSet s;
  for (int i = 0; i < 10; ++i) {
    s.position.emplace_back(i, 2 * i, -i);
    s.normal.emplace_back(0, 0, 1);
  }
  return s;
}

TEST(PlyErrors, EmptyInput) {
  Result<Mesh> mesh = readPlyFromMemory("empty.ply", nullptr, 0);
  ASSERT_FALSE(mesh.ok());
  EXPECT_EQ(mesh.status().code(), ErrorCode::kEmptyFile);
  EXPECT_EQ(mesh.status().message().rfind("empty.ply: ", 0), 0u);
  expectError("ply\nformat ascii 1.0\nend_header\n", ErrorCode::kEmptyFile, {"no elements"});
}

TEST(PlyErrors, MissingFile) {
  Result<Mesh> mesh = readPly("/nonexistent/dir/none.ply");
  ASSERT_FALSE(mesh.ok());
  EXPECT_EQ(mesh.status().code(), ErrorCode::kFileNotFound);
  EXPECT_NE(mesh.status().message().find("/nonexistent/dir/none.ply"), std::string::npos);
}

TEST(PlyErrors, MissingMagic) {
  expectError("PLY\nformat ascii 1.0\n", ErrorCode::kUnknownFormat, {"'ply'"});
  expectError("plyx\nformat ascii 1.0\n", ErrorCode::kUnknownFormat, {});
  expectError("\x89PNG\r\n", ErrorCode::kUnknownFormat, {});
}

TEST(PlyErrors, BadHeaderLines) {
  expectError("ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nfrobnicate 3\nend_header\n",
              ErrorCode::kBadHeader, {"line 5", "'frobnicate'"});
  expectError("ply\nformat ascii 1.0\nelement vertex 1\nproperty float3 x\nend_header\n", ErrorCode::kBadHeader,
              {"line 4", "'float3'"});
  expectError("ply\nformat binary_middle_endian 1.0\n", ErrorCode::kBadHeader, {"line 2", "binary_middle_endian"});
  expectError("ply\nformat ascii 2.0\n", ErrorCode::kBadHeader, {"line 2", "'2.0'"});
  expectError("ply\nformat ascii 1.0\nproperty float x\n", ErrorCode::kBadHeader, {"line 3", "before any element"});
  expectError("ply\nformat ascii 1.0\nelement vertex many\n", ErrorCode::kBadHeader, {"line 3", "'many'"});
  expectError("ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float x\n", ErrorCode::kBadHeader,
              {"line 5", "second property 'x'"});
  expectError("ply\nformat ascii 1.0\nelement face 1\nproperty list float int vertex_indices\n",
              ErrorCode::kBadHeader, {"line 4", "non-integer count"});
  expectError("ply\nelement vertex 0\nproperty float x\nend_header\n", ErrorCode::kBadHeader, {"no format"});
  expectError("ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\n", ErrorCode::kTruncated,
              {"line 4", "end_header"});
}

TEST(PlyErrors, MissingProperty) {
  expectError("ply\nformat ascii 1.0\nelement vertex 1\nproperty float y\nproperty float z\nend_header\n0 0\n",
              ErrorCode::kMissingProperty, {"vertex", "property x", "line 3"});
  expectError("ply\nformat ascii 1.0\nelement point 1\nproperty float x\nend_header\n0\n", ErrorCode::kMissingProperty,
              {"no vertex element"});
}

TEST(PlyErrors, TruncatedBinaryVertices) {
  PlyWriteOptions options;
  options.encoding = PlyEncoding::kBinaryLittleEndian;
  const std::string full = encodePly(tenSurfels(), {}, options);
  const std::string cut = full.substr(0, full.size() - 5);  // record 9 loses nz and a byte of ny
  expectError(cut, ErrorCode::kTruncated,
              {"element vertex record 9 of 10", "property ny", "byte offset " + std::to_string(cut.size())});
}

TEST(PlyErrors, TruncatedBinaryFaces) {
  PlyWriteOptions options;
  options.encoding = PlyEncoding::kBinaryBigEndian;
  const std::string full = encodePly(tenSurfels(), {{0, 1, 2}, {2, 3, 4}, {4, 5, 6}}, options);
  const std::string cut = full.substr(0, full.size() - 2);
  expectError(cut, ErrorCode::kTruncated,
              {"element face record 2 of 3", "property vertex_indices", "byte offset " + std::to_string(cut.size())});
  const std::string no_count = full.substr(0, full.size() - 13);
  expectError(no_count, ErrorCode::kTruncated,
              {"element face record 2 of 3", "byte offset " + std::to_string(no_count.size())});
}

TEST(PlyErrors, TruncatedAscii) {
  expectError(kAsciiXyz + "1 2 3\n4 5 6\n7 8", ErrorCode::kTruncated,
              {"element vertex record 2 of 3", "property z", "line 10"});
  const std::string faces =
      "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\n"
      "element face 2\nproperty list uchar int vertex_indices\nend_header\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n3 0 1\n";
  expectError(faces, ErrorCode::kTruncated, {"element face record 1 of 2", "vertex_indices", "line 14"});
}

TEST(PlyErrors, CountLargerThanTheFile) {
  std::string binary =
      "ply\nformat binary_little_endian 1.0\nelement vertex 4000000000\nproperty float x\nproperty float y\n"
      "property float z\nend_header\n";
  binary.resize(200, '\0');
  expectError(binary, ErrorCode::kCountTooLarge, {"header line 3", "vertex", "4000000000", "200 bytes"});
  std::string ascii = kAsciiXyz;
  ascii.replace(ascii.find("vertex 3"), 8, "vertex 4000000000");
  ascii += "1 2 3\n";
  expectError(ascii, ErrorCode::kCountTooLarge, {"header line 3", "4000000000"});
  expectError("ply\nformat ascii 1.0\nelement vertex 99999999999999999999999\n", ErrorCode::kCountTooLarge,
              {"line 3", "99999999999999999999999"});
  // A face element whose list count could not fit.
  Bytes b{"ply\nformat binary_little_endian 1.0\nelement vertex 1\nproperty float x\nproperty float y\n"
          "property float z\nelement face 1\nproperty list int int vertex_indices\nend_header\n"};
  b.put<float>(0).put<float>(0).put<float>(0).put<int32_t>(100000000).put<int32_t>(0);
  expectError(b.data, ErrorCode::kCountTooLarge, {"element face record 0 of 1", "list count 100000000"});
  expectError(kAsciiXyz.substr(0, kAsciiXyz.size() - 11) + "element face 1\nproperty list uint int vertex_indices\n"
                  "end_header\n0 0 0\n1 0 0\n0 1 0\n4000000000 1 2 3\n",
              ErrorCode::kCountTooLarge, {"element face record 0 of 1", "line 13"});
}

TEST(PlyErrors, NonNumericAndOutOfRangeTokens) {
  expectError(kAsciiXyz + "1 abc 3\n", ErrorCode::kBadToken, {"line 8", "element vertex record 0", "property y", "'abc'"});
  expectError(kAsciiXyz + "1 2 3\n4 5 6\n7 8 9z\n", ErrorCode::kBadToken, {"line 10", "record 2", "property z", "'9z'"});
  expectError(kAsciiXyz + "1 2 1e40\n", ErrorCode::kBadToken, {"property z", "'1e40'", "out of range for float"});
  const std::string uchar_header =
      "ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float y\nproperty float z\n"
      "property uchar label\nend_header\n";
  expectError(uchar_header + "0 0 0 256\n", ErrorCode::kBadToken, {"line 9", "property label", "'256'", "uchar"});
  expectError(uchar_header + "0 0 0 -1\n", ErrorCode::kBadToken, {"property label", "'-1'", "out of range"});
  expectError(uchar_header + "0 0 0 1.5\n", ErrorCode::kBadToken, {"property label", "'1.5'"});
  expectError(uchar_header + "0 0 0 nan\n", ErrorCode::kBadToken, {"property label", "'nan'"});
}

TEST(PlyErrors, NonFiniteCoordinates) {
  expectError(kAsciiXyz + "0 0 0\n1 2 nan\n3 3 3\n", ErrorCode::kNonFinite, {"vertex 1", "property z", "NaN", "line 9"});
  expectError(kAsciiXyz + "0 0 0\n1 2 3\n-inf 3 3\n", ErrorCode::kNonFinite,
              {"vertex 2", "property x", "infinite", "line 10"});
  Bytes b{"ply\nformat binary_little_endian 1.0\nelement vertex 2\nproperty float x\nproperty float y\n"
          "property float z\nproperty double nx\nproperty double ny\nproperty double nz\nend_header\n"};
  const std::size_t header = b.data.size();
  b.put<float>(0).put<float>(0).put<float>(0).put<double>(0).put<double>(0).put<double>(1);
  b.put<float>(1).put<float>(1).put<float>(1).put<double>(0).put<double>(std::numeric_limits<double>::infinity());
  b.put<double>(0);
  expectError(b.data, ErrorCode::kNonFinite,
              {"vertex 1", "property ny", "infinite", "byte offset " + std::to_string(header + 36 + 12 + 8)});
  Bytes c{"ply\nformat binary_little_endian 1.0\nelement vertex 2\nproperty uchar red\nproperty uchar green\n"
          "property uchar blue\nproperty float x\nproperty float y\nproperty float z\nend_header\n"};
  const std::size_t start = c.data.size();
  c.put<uint8_t>(1).put<uint8_t>(2).put<uint8_t>(3).put<float>(0).put<float>(0).put<float>(0);
  c.put<uint8_t>(1).put<uint8_t>(2).put<uint8_t>(3).put<float>(0).put<float>(std::nanf("")).put<float>(0);
  expectError(c.data, ErrorCode::kNonFinite, {"vertex 1", "property y", "NaN", "byte offset " + std::to_string(start + 22)});
  // Extra properties may hold anything.
  Result<Mesh> ok = parse(
      "ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float y\nproperty float z\n"
      "property float quality\nend_header\n0 0 0 nan\n");
  ASSERT_TRUE(ok.ok()) << ok.status().toString();
  EXPECT_TRUE(std::isnan(ok->vertices.extra[0].values[0]));
}

const std::string kFaceHeader =
    "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\n"
    "element face 2\nproperty list uchar int vertex_indices\nend_header\n0 0 0\n1 0 0\n0 1 0\n";

TEST(PlyErrors, FaceIndexOutOfRange) {
  expectError(kFaceHeader + "3 0 1 2\n3 0 1 7\n", ErrorCode::kIndexOutOfRange,
              {"face 1", "index 7", "3 vertices", "line 14"});
  expectError(kFaceHeader + "3 0 -2 1\n3 0 1 2\n", ErrorCode::kIndexOutOfRange, {"face 0", "negative", "-2", "line 13"});
  expectError(kFaceHeader.substr(0, kFaceHeader.find("element face")) +
                  "element tristrips 1\nproperty list int int vertex_indices\nend_header\n0 0 0\n1 0 0\n0 1 0\n"
                  "5 0 1 -1 2 -3\n",
              ErrorCode::kIndexOutOfRange, {"tristrips record 0", "-3"});
  Bytes b{"ply\nformat binary_little_endian 1.0\nelement vertex 3\nproperty uchar x\nproperty uchar y\n"
          "property uchar z\nelement face 1\nproperty list uchar uint vertex_indices\nend_header\n"};
  for (int i = 0; i < 9; ++i) b.put<uint8_t>(uint8_t(i));
  const std::size_t list = b.data.size();
  b.put<uint8_t>(3).put<uint32_t>(0).put<uint32_t>(3000000000u).put<uint32_t>(1);
  expectError(b.data, ErrorCode::kIndexOutOfRange, {"face 0", "3000000000", "byte offset " + std::to_string(list + 5)});
}

// Every prefix of a valid binary file fails cleanly; bit flips never crash.
TEST(PlyErrors, EveryPrefixAndBitFlips) {
  SurfelSet s = tenSurfels();
  s.color.assign(10, Eigen::Vector3f(0.5f, 0.25f, 1.0f));
  s.setExtra(ExtraProperty{"label", ScalarType::kInt16, std::vector<double>(10, -3)});
  const std::vector<std::array<uint32_t, 3>> triangles = {{0, 1, 2}, {3, 4, 5}, {7, 8, 9}};
  for (PlyEncoding encoding : {PlyEncoding::kBinaryLittleEndian, PlyEncoding::kBinaryBigEndian, PlyEncoding::kAscii}) {
    PlyWriteOptions options;
    options.encoding = encoding;
    const std::string full = encodePly(s, triangles, options);
    for (std::size_t n = 0; n < full.size(); ++n) {
      // A fresh buffer of exactly n bytes, so a sanitizer sees any read past the end.
      std::vector<uint8_t> prefix(full.begin(), full.begin() + static_cast<std::ptrdiff_t>(n));
      Result<Mesh> mesh = readPlyFromMemory("prefix.ply", prefix.data(), prefix.size());
      if (encoding != PlyEncoding::kAscii) {
        EXPECT_FALSE(mesh.ok()) << n;
      }
      if (!mesh.ok()) {
        EXPECT_EQ(mesh.status().message().rfind("prefix.ply: ", 0), 0u) << mesh.status().message();
      }
    }
    uint32_t state = 12345;
    for (int trial = 0; trial < 3000; ++trial) {
      std::vector<uint8_t> flipped(full.begin(), full.end());
      for (int k = 0; k < 1 + trial % 3; ++k) {
        state = state * 1664525u + 1013904223u;
        flipped[(state >> 8) % flipped.size()] ^= static_cast<uint8_t>(1u << (state % 8));
      }
      Result<Mesh> mesh = readPlyFromMemory("flip.ply", flipped.data(), flipped.size());
      if (mesh.ok()) {
        EXPECT_TRUE(mesh->vertices.consistent());
        for (const auto& t : mesh->triangles)
          for (uint32_t v : t) EXPECT_LT(v, mesh->vertices.size());
      } else {
        EXPECT_EQ(mesh.status().message().rfind("flip.ply: ", 0), 0u) << mesh.status().message();
      }
    }
  }
}

}  // namespace
}  // namespace surfelwave
