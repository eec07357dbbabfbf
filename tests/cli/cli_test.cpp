// The CLI as a user runs it: exit codes, messages on stderr, JSON keys, files written whole.
#include <gtest/gtest.h>

#include "cli_run.h"

#include <array>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>
#include <sys/wait.h>

#include "surfelwave/generate.h"
#include "surfelwave/io.h"

namespace surfelwave {
namespace {

namespace fs = std::filesystem;

fs::path scratch() { return scratchFolder("cli"); }

CliRun run(const std::string& args) { return runCli(scratch(), args); }

TEST(Cli, GenerateWritesTheRequestedSurfelsWithEveryAttribute) {
  const fs::path path = scratch() / "sphere.ply";
  CliRun r = run("generate sphere " + path.string() + " --count 700 --seed 2");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  Result<Mesh> mesh = readPly(path.string());
  ASSERT_TRUE(mesh.ok()) << mesh.status().toString();
  const SurfelSet& s = mesh->vertices;
  ASSERT_EQ(s.size(), 700u);
  EXPECT_TRUE(s.hasNormals());
  EXPECT_TRUE(s.hasColors());
  EXPECT_TRUE(s.hasRadii());
  for (std::size_t i = 0; i < s.size(); ++i) {
    EXPECT_NEAR(s.position[i].norm(), 1.0, 2e-3);             // on the (finely meshed) unit sphere
    EXPECT_GT(s.normal[i].dot(s.position[i].normalized()), 0.99);  // outward
  }
}

TEST(Cli, InfoJsonHasTheDocumentedKeys) {
  const fs::path path = scratch() / "blob.ply";
  ASSERT_EQ(run("generate blob " + path.string() + " --count 400").exit_code, 0);
  CliRun r = run("info " + path.string() + " --json");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  for (const char* key : {"\"surfels\": 400", "\"attributes\"", "\"estimated\": []", "\"bbox_min\"", "\"bbox_max\"",
                          "\"d_bb\"", "\"spacing_median\"", "\"topology\": {\"source\": \"local triangulation\", \"genus\": 0,"})
    EXPECT_NE(r.out.find(key), std::string::npos) << key << " in " << r.out;
}

TEST(Cli, InfoGivesTheGenusOfAMeshFromItsFacesAndOfAPointSetFromATriangulation) {
  Result<Mesh> torus = generateMesh("torus", 24);
  ASSERT_TRUE(torus.ok());
  const fs::path mesh = scratch() / "info-torus-mesh.ply", points = scratch() / "info-torus-points.ply";
  ASSERT_TRUE(writePlyMesh(mesh.string(), torus->vertices, torus->triangles).ok());
  CliRun r = run("info " + mesh.string());
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.out.find("topology        genus 1, Euler characteristic 0, 0 boundary loops, 1 component (from the faces)"),
            std::string::npos)
      << r.out;
  ASSERT_EQ(run("generate torus " + points.string() + " --count 3000").exit_code, 0);
  r = run("info " + points.string());
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.out.find("topology        genus 1 (Euler characteristic "), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("; the surfel graph has 1 piece\n"), std::string::npos) << r.out;
  r = run("info " + points.string() + " --json");
  EXPECT_NE(r.out.find("\"topology\": {\"source\": \"local triangulation\", \"genus\": 1,"), std::string::npos) << r.out;
  // Two spheres: two pieces of the graph.
  const fs::path two = scratch() / "info-two-spheres.ply";
  ASSERT_EQ(run("generate two-spheres " + two.string() + " --count 3000").exit_code, 0);
  r = run("info " + two.string() + " --json");
  EXPECT_NE(r.out.find("\"pieces\": 2,"), std::string::npos) << r.out;
  // Its local triangulation has at least those two.
  const std::size_t key = r.out.find("\"triangulation_pieces\": ");
  ASSERT_NE(key, std::string::npos) << r.out;
  EXPECT_GE(std::stoi(r.out.substr(key + 24)), 2) << r.out;
}

TEST(Cli, InfoReportsEstimatedAttributesOfABareMesh) {
  const fs::path path = scratch() / "tetra.off";
  std::ofstream(path) << "OFF\n5 4 0\n0 0 0\n1 0 0\n0 1 0\n0 0 1\n9 9 9\n3 0 2 1\n3 0 1 3\n3 0 3 2\n3 1 2 3\n";
  CliRun r = run("info " + path.string() + " --json");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.out.find("\"surfels\": 4"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("\"unreferenced_dropped\": 1"), std::string::npos) << r.out;
  // A mesh gives normals from its faces and radii from its edges: nothing needs estimating.
  EXPECT_NE(r.out.find("\"estimated\": []"), std::string::npos) << r.out;
}

TEST(Cli, MissingFileIsAClearErrorWithExitCodeOne) {
  CliRun r = run("info /nonexistent/model.ply");
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("/nonexistent/model.ply"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("error 100 (file_not_found)"), std::string::npos) << r.err;
}

TEST(Cli, BadUsageExitsWithTwo) {
  EXPECT_EQ(run("").exit_code, 2);
  EXPECT_EQ(run("frobnicate").exit_code, 2);
  EXPECT_EQ(run("surfelize only-one-arg.obj").exit_code, 2);
  EXPECT_EQ(run("--help").exit_code, 0);
}

TEST(Cli, FailedRunLeavesNoOutputFile) {
  const fs::path in = scratch() / "truncated.ply";
  std::ofstream(in) << "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\n"
                       "end_header\n0 0 0\n1 1\n";
  const fs::path out = scratch() / "never.ply";
  fs::remove(out);
  CliRun r = run("convert " + in.string() + " " + out.string());
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("truncated"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(out));
  for (const auto& entry : fs::directory_iterator(scratch()))
    EXPECT_EQ(entry.path().filename().string().find(".never.ply.tmp"), std::string::npos);
}

TEST(Cli, WriteIntoAMissingFolderFailsCleanly) {
  CliRun r = run("generate sphere /nonexistent-folder/x.ply --count 50");
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("file_write"), std::string::npos) << r.err;
}

TEST(Cli, SurfelizeOfAPointSetIsRefused) {
  const fs::path points = scratch() / "points.ply";
  ASSERT_EQ(run("generate sphere " + points.string() + " --count 100").exit_code, 0);
  CliRun r = run("surfelize " + points.string() + " " + (scratch() / "x.ply").string() + " --count 10");
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("no faces"), std::string::npos) << r.err;
}

TEST(Cli, ConvertKeepsEveryValueAcrossEncodings) {
  const fs::path a = scratch() / "a.ply", b = scratch() / "b.ply", c = scratch() / "c.ply";
  ASSERT_EQ(run("generate ellipsoid " + a.string() + " --count 300 --ascii").exit_code, 0);
  ASSERT_EQ(run("convert " + a.string() + " " + b.string() + " --big-endian").exit_code, 0);
  ASSERT_EQ(run("convert " + b.string() + " " + c.string() + " --ascii").exit_code, 0);
  EXPECT_EQ(slurp(a), slurp(c));
}

TEST(Cli, GeodesicWritesDistancesAndAPath) {
  const fs::path in = scratch() / "geo-sphere.ply", out = scratch() / "geo.ply", path = scratch() / "geo-path.ply";
  ASSERT_EQ(run("generate sphere " + in.string() + " --count 3000 --seed 4").exit_code, 0);
  CliRun r = run("geodesic " + in.string() + " --source 0 --target 1500 --out " + out.string() + " --path " +
                 path.string() + " --refine --json");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  for (const char* key : {"\"source\": 0", "\"max\"", "\"components\": 1", "\"edges\"", "\"ms\"", "\"path_length\""})
    EXPECT_NE(r.out.find(key), std::string::npos) << key << " in " << r.out;
  Result<Mesh> surfels = readPly(out.string());
  Result<Mesh> points = readPly(path.string());
  ASSERT_TRUE(surfels.ok() && points.ok());
  const ExtraProperty* geodesic = surfels->vertices.findExtra("geodesic");
  ASSERT_NE(geodesic, nullptr);
  EXPECT_EQ(geodesic->type, ScalarType::kFloat32);
  const auto& p = surfels->vertices.position;
  for (std::size_t j = 0; j < p.size(); j += 97) {
    const double exact = std::atan2(p[0].cross(p[j]).norm(), p[0].dot(p[j]));  // unit sphere, up to meshing
    EXPECT_NEAR(geodesic->values[j], exact, 0.01 + 0.01 * exact) << j;
  }
  EXPECT_DOUBLE_EQ(geodesic->values[0], 0.0);
  ASSERT_GE(points->vertices.size(), 2u);
  EXPECT_LT((points->vertices.position.front() - p[0]).norm(), 1e-6);
  EXPECT_LT((points->vertices.position.back() - p[1500]).norm(), 1e-6);
}

TEST(Cli, GeodesicExplainsATwoPieceInputAndStrictRefusesIt) {
  const fs::path in = scratch() / "two.ply", out = scratch() / "two-geo.ply";
  ASSERT_EQ(run("generate two-spheres " + in.string() + " --count 2000").exit_code, 0);
  CliRun bridged = run("geodesic " + in.string() + " --source 0 --out " + out.string() + " --json");
  ASSERT_EQ(bridged.exit_code, 0) << bridged.err;
  EXPECT_NE(bridged.out.find("\"components\": 2"), std::string::npos) << bridged.out;
  EXPECT_NE(bridged.err.find("2 components"), std::string::npos) << bridged.err;
  fs::remove(out);
  CliRun strict = run("geodesic " + in.string() + " --source 0 --out " + out.string() + " --strict");
  EXPECT_EQ(strict.exit_code, 1);
  EXPECT_NE(strict.err.find("fall apart into 2 pieces"), std::string::npos) << strict.err;
  EXPECT_FALSE(fs::exists(out));
  CliRun bad = run("geodesic " + in.string() + " --source 999999 --out " + out.string());
  EXPECT_EQ(bad.exit_code, 1);
  EXPECT_NE(bad.err.find("out of range"), std::string::npos) << bad.err;
}

TEST(Cli, MapWritesUnitVectorsAndErrorsAndRefusesTwoPieces) {
  const fs::path in = scratch() / "map-ellipsoid.ply", out = scratch() / "map.ply";
  ASSERT_EQ(run("generate ellipsoid " + in.string() + " --count 2500 --seed 5").exit_code, 0);
  CliRun r = run("map " + in.string() + " --refs 20 --out " + out.string() + " --json");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  for (const char* key : {"\"refs\": 20", "\"mapping_error_rms\"", "\"folded_fraction\": 0,", "\"stress\"",
                          "\"fold_free_steps\"", "\"newton_steps\"", "\"topology\": {\"genus\": 0,", "\"scale\"", "\"ms\""})
    EXPECT_NE(r.out.find(key), std::string::npos) << key << " in " << r.out;
  // Each step is timed in the JSON and announced on stderr, in order.
  std::size_t json_at = r.out.find("\"steps\": {"), err_at = 0;
  ASSERT_NE(json_at, std::string::npos) << r.out;
  for (const char* step : {"graph", "topology", "references", "spherical MDS", "fold-free map", "smoothing", "measures"}) {
    json_at = r.out.find("\"" + std::string(step) + "\": ", json_at);
    EXPECT_NE(json_at, std::string::npos) << step << " in " << r.out;
    err_at = r.err.find("] map: " + std::string(step) + "\n", err_at);
    EXPECT_NE(err_at, std::string::npos) << step << " in " << r.err;
  }
  Result<Mesh> mapped = readPly(out.string());
  ASSERT_TRUE(mapped.ok());
  const SurfelSet& s = mapped->vertices;
  const ExtraProperty *ux = s.findExtra("u_x"), *uy = s.findExtra("u_y"), *uz = s.findExtra("u_z"),
                      *error = s.findExtra("mapping_error");
  ASSERT_TRUE(ux && uy && uz && error);
  for (std::size_t i = 0; i < s.size(); ++i) {
    EXPECT_NEAR(std::sqrt(ux->values[i] * ux->values[i] + uy->values[i] * uy->values[i] + uz->values[i] * uz->values[i]),
                1.0, 1e-6);
    EXPECT_GE(error->values[i], 0.0);
  }
  const fs::path two = scratch() / "map-two.ply";
  ASSERT_EQ(run("generate two-spheres " + two.string() + " --count 2000").exit_code, 0);
  CliRun refused = run("map " + two.string() + " --refs 20 --out " + (scratch() / "never-map.ply").string());
  EXPECT_EQ(refused.exit_code, 1);
  EXPECT_NE(refused.err.find("fall apart into 2 pieces"), std::string::npos) << refused.err;
  EXPECT_NE(refused.err.find("genus-0"), std::string::npos) << refused.err;
  EXPECT_FALSE(fs::exists(scratch() / "never-map.ply"));
}

TEST(Cli, MapIsBitIdenticalWhicheverVectorInstructionsTheStressLoopUses) {
  // The fold-free map's stress loop runs 2, 4 or 8 lanes wide (SSE2, AVX2, AVX-512, as the CPU
  // has them); each lane repeats the scalar operations, so the map must not change by one bit.
  const fs::path in = scratch() / "simd-ellipsoid.ply";
  ASSERT_EQ(run("generate ellipsoid " + in.string() + " --count 2500 --seed 9").exit_code, 0);
  std::vector<std::string> maps;
  for (const char* simd : {"sse2", "avx2", "avx512"}) {
    const fs::path out = scratch() / ("simd-map-" + std::string(simd) + ".ply");
    setenv("SURFELWAVE_SIMD", simd, 1);
    CliRun r = run("map " + in.string() + " --refs 20 --out " + out.string());
    unsetenv("SURFELWAVE_SIMD");
    ASSERT_EQ(r.exit_code, 0) << simd << ": " << r.err;
    maps.push_back(slurp(out));
    ASSERT_FALSE(maps.back().empty());
  }
  EXPECT_TRUE(maps[0] == maps[1]) << "SSE2 and AVX2 maps differ";
  EXPECT_TRUE(maps[0] == maps[2]) << "SSE2 and AVX-512 maps differ";
}

TEST(Cli, CompressExplainsASurfaceThatIsNotGenusZero) {
  // A torus mesh: its faces give the genus at once.
  Result<Mesh> torus = generateMesh("torus", 24);
  ASSERT_TRUE(torus.ok());
  const fs::path mesh = scratch() / "torus-mesh.ply", points = scratch() / "torus-points.ply";
  ASSERT_TRUE(writePlyMesh(mesh.string(), torus->vertices, torus->triangles).ok());
  CliRun r = run("compress " + mesh.string() + " " + (scratch() / "never-torus.sfw").string() + " --bpp 1");
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("error 401 (not_genus_0)"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("genus 1, Euler characteristic 0, 0 boundary loops, 1 component"), std::string::npos) << r.err;
  // The same torus as a point set: the map that stays folded, and the genus of a local
  // triangulation of the surfels.
  ASSERT_EQ(run("generate torus " + points.string() + " --count 3000").exit_code, 0);
  r = run("compress " + points.string() + " " + (scratch() / "never-torus.sfw").string() + " --bpp 1");
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("error 401 (not_genus_0)"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("stays folded on"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("The surfels have genus 1 (Euler characteristic "), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("a handle or a tunnel has no fold-free map"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(scratch() / "never-torus.sfw"));
  // --allow-folds codes it anyway.
  EXPECT_EQ(run("compress " + points.string() + " " + (scratch() / "torus.sfw").string() + " --bpp 1 --allow-folds")
                .exit_code,
            0);
}

TEST(Cli, CompressColourFlagsChooseTheSplitOrTheJointStream) {
  const fs::path in = scratch() / "colour-blob.ply";
  ASSERT_EQ(run("generate blob " + in.string() + " --count 2000 --seed 5").exit_code, 0);
  const std::string out = (scratch() / "colour-blob.sfw").string();
  CliRun r = run("compress " + in.string() + " " + out + " --bytes 900 --color-share 0.3 --json");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  for (const char* key : {"\"split_color\": true", "\"color_share\": 0.3", "\"color_level\": 4", "\"split_trials\": 0",
                          "\"header_bytes\": 75", "\"bytes\": 900"})
    EXPECT_NE(r.out.find(key), std::string::npos) << key << " in " << r.out;
  for (const char* key : {"\"mapping_error_rms\": null", "\"flipped_grid_fraction\": null"})  // only with --map-quality
    EXPECT_NE(r.out.find(key), std::string::npos) << key << " in " << r.out;
  const std::string unmeasured = slurp(out);
  r = run("compress " + in.string() + " " + out + " --bytes 900 --color-share 0.3 --json --map-quality");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_GT(jsonNumber(r.out, "mapping_error_rms"), 0.0) << r.out;
  EXPECT_EQ(jsonNumber(r.out, "flipped_grid_fraction"), 0.0) << r.out;
  EXPECT_EQ(slurp(out), unmeasured);
  r = run("compress " + in.string() + " " + out + " --bytes 900 --joint-color --color-weight 0.2 --json");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.out.find("\"split_color\": false"), std::string::npos) << r.out;
  EXPECT_EQ(r.out.find("color_share"), std::string::npos) << r.out;
  // The joint stream's weight means nothing to split streams, and the two modes exclude each other.
  EXPECT_EQ(run("compress " + in.string() + " " + out + " --bytes 900 --color-weight 0.2").exit_code, 2);
  EXPECT_EQ(run("compress " + in.string() + " " + out + " --bytes 900 --joint-color --color-share 0.3").exit_code, 2);
  EXPECT_EQ(run("compress " + in.string() + " " + out + " --bytes 900 --color-share 1").exit_code, 2);
  // The snap reach is a positive factor or auto, and means nothing to the joint stream.
  EXPECT_EQ(run("compress " + in.string() + " " + out + " --bytes 900 --snap-plane 0").exit_code, 2);
  EXPECT_EQ(run("compress " + in.string() + " " + out + " --bytes 900 --snap-plane 2x").exit_code, 2);
  EXPECT_EQ(run("compress " + in.string() + " " + out + " --bytes 900 --joint-color --snap-plane 2").exit_code, 2);
  EXPECT_EQ(run("compress " + in.string() + " " + out + " --bytes 900 --snap-plane 2").exit_code, 0);
}

TEST(Cli, InfoOfAStreamSaysWhatItsHeaderAndMasksSay) {
  const fs::path in = scratch() / "info-blob.ply", out = scratch() / "info-blob.sfw";
  ASSERT_EQ(run("generate blob " + in.string() + " --count 2000 --seed 5").exit_code, 0);
  CliRun c = run("compress " + in.string() + " " + out.string() + " --bytes 900 --color-share 0.3 --json");
  ASSERT_EQ(c.exit_code, 0) << c.err;
  CliRun r = run("info " + out.string() + " --json");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  for (const char* key : {"\"bytes\": 900", "\"surfels_in\": 2000", "\"bits_per_surfel\": 3.6", "\"color\": \"split\"",
                          "\"color_share\": 0.3", "\"truncated\": false", "\"format_version\": \"2.0"})
    EXPECT_NE(r.out.find(key), std::string::npos) << key << " in " << r.out;
  EXPECT_EQ(jsonNumber(r.out, "coded_level"), jsonNumber(c.out, "level"));
  for (const char* key : {"color_level", "geometry_stream_bytes", "color_stream_bytes", "trimmed_vertices",
                          "snapped_vertices", "outlier_vertices"})
    EXPECT_EQ(jsonNumber(r.out, key), jsonNumber(c.out, key)) << key << " in " << r.out << " and " << c.out;
  EXPECT_EQ(r.out.find("local_frames\": true") != std::string::npos, c.out.find("local_frames\": true") != std::string::npos);
  // The text form names the stream; a damaged one is refused with the file's name.
  r = run("info " + out.string());
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.out.find("surfelwave stream, format 2.0"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("a stream of its own"), std::string::npos) << r.out;
  // Colour a level finer: the file decodes to the colour's grid, which is not the refinement hint.
  ASSERT_EQ(run("compress " + in.string() + " " + out.string() + " --bytes 900 --level-offset 0 --color-level-offset 1").exit_code, 0);
  r = run("info " + out.string());
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.out.find("grid level      4"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("(level 5, the colour's: the geometry refined to it)"), std::string::npos) << r.out;
  EXPECT_EQ(r.out.find("refinement hint"), std::string::npos) << r.out;
  std::string bytes = slurp(out);
  bytes[bytes.size() - 10] = char(bytes[bytes.size() - 10] ^ 0x55);  // the stream checksum fails
  const fs::path damaged = scratch() / "info-damaged.sfw";
  std::ofstream(damaged, std::ios::binary) << bytes;
  r = run("info " + damaged.string());
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find(damaged.string()), std::string::npos) << r.err;
}

}  // namespace
}  // namespace surfelwave
