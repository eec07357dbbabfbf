// `surfelwave error` as a user runs it: JSON values for identical and offset inputs, the per-point
// PLY, the human summary, and a missing input.
#include <gtest/gtest.h>

#include "cli_run.h"
#include <sys/wait.h>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

#include "surfelwave/io.h"

namespace surfelwave {
namespace {

namespace fs = std::filesystem;

fs::path scratch() { return scratchFolder("cli-error"); }

CliRun run(const std::string& args) { return runCli(scratch(), args); }

TEST(CliError, FileAgainstItselfIsZeroWithTheCappedPsnr) {
  const fs::path path = scratch() / "self.ply";
  ASSERT_EQ(run("generate sphere " + path.string() + " --count 2000 --seed 3").exit_code, 0);
  CliRun r = run("error " + path.string() + " " + path.string() + " --json");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  // Point metrics are exact: every nearest neighbour is the point itself.
  for (const char* key : {"\"d1_psnr\": 999.99,", "\"d2_psnr\": 999.99,", "\"hausdorff_dbb\": 0,",
                          "\"y_psnr\": 999.99,", "\"yuv_psnr\": 999.99,", "\"ms\": "})
    EXPECT_NE(r.out.find(key), std::string::npos) << key << " in " << r.out;
  // The MLS error is zero up to the projection's stopping tolerance (1e-6·h, h ≈ 0.15 here).
  const double d_bb = jsonNumber(r.out, "d_bb");
  EXPECT_GE(jsonNumber(r.out, "e_rms_dbb"), 0.0) << r.out;
  EXPECT_LT(jsonNumber(r.out, "e_rms_dbb"), 1e-6) << r.out;
  for (const char* key : {"mls_ref_to_test", "mls_test_to_ref"}) EXPECT_LT(jsonNumber(r.out, key), 1e-6 * d_bb) << key;
  EXPECT_NEAR(d_bb, 2.0 * std::sqrt(3.0), 0.01);  // the unit sphere's box
  EXPECT_NEAR(jsonNumber(r.out, "peak"), d_bb, 1e-6);
}

TEST(CliError, OffsetCopyPrintsTheOffset) {
  const fs::path ref_path = scratch() / "ref.ply", test_path = scratch() / "offset.ply",
                 per_point = scratch() / "per-point.ply";
  ASSERT_EQ(run("generate sphere " + ref_path.string() + " --count 3000 --seed 4").exit_code, 0);
  Result<Mesh> ref = readPly(ref_path.string());
  ASSERT_TRUE(ref.ok());
  const double delta = 0.004;
  SurfelSet offset = ref->vertices;
  for (std::size_t i = 0; i < offset.size(); ++i) offset.position[i] += delta * offset.normal[i];
  PlyWriteOptions doubles;
  doubles.precision = PositionPrecision::kDouble;
  ASSERT_TRUE(writePly(test_path.string(), offset, doubles).ok());

  CliRun r =
      run("error " + ref_path.string() + " " + test_path.string() + " --json --per-point " + per_point.string());
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const double d_bb = jsonNumber(r.out, "d_bb");
  EXPECT_NEAR(jsonNumber(r.out, "mls_ref_to_test"), delta, 0.03 * delta) << r.out;
  EXPECT_NEAR(jsonNumber(r.out, "mls_test_to_ref"), delta, 0.03 * delta) << r.out;
  EXPECT_NEAR(jsonNumber(r.out, "e_rms_dbb") * d_bb, delta, 0.03 * delta) << r.out;
  // Every nearest neighbour is the point's own offset copy: D1 = D2 = δ², Hausdorff = δ.
  const double peak = jsonNumber(r.out, "peak");
  EXPECT_NEAR(jsonNumber(r.out, "d1_psnr"), 10.0 * std::log10(3.0 * peak * peak / (delta * delta)), 0.01) << r.out;
  EXPECT_NEAR(jsonNumber(r.out, "hausdorff_dbb") * d_bb, delta, 1e-6) << r.out;
  EXPECT_EQ(jsonNumber(r.out, "y_psnr"), 999.99);  // colours copied unchanged

  Result<Mesh> written = readPly(per_point.string());
  ASSERT_TRUE(written.ok()) << written.status().toString();
  const ExtraProperty* error = written->vertices.findExtra("error");
  ASSERT_NE(error, nullptr);
  EXPECT_EQ(error->type, ScalarType::kFloat32);
  ASSERT_EQ(error->values.size(), offset.size());
  double sum2 = 0.0;
  for (double e : error->values) sum2 += e * e;
  EXPECT_NEAR(std::sqrt(sum2 / static_cast<double>(error->values.size())), jsonNumber(r.out, "e_rms_dbb"), 1e-6);

  CliRun human = run("error " + ref_path.string() + " " + test_path.string() + " --peak 2");
  ASSERT_EQ(human.exit_code, 0) << human.err;
  EXPECT_TRUE(human.out.empty()) << human.out;
  for (const char* text : {"E_RMS", "d_bb", "D1 PSNR", "D2 PSNR", "peak 2", "Hausdorff", "Y-PSNR"})
    EXPECT_NE(human.err.find(text), std::string::npos) << text << " in " << human.err;
}

// A copy slid by ε along a tangent t, carrying t as its normals: pc_error's D2 (the reference's
// normals, transferred) sees only the ε²/2 the slide leaves the sphere; --own-normals sees ε.
TEST(CliError, D2UsesTheReferenceNormalsUnlessAskedForTheTestsOwn) {
  const fs::path ref_path = scratch() / "d2-ref.ply", test_path = scratch() / "d2-slid.ply";
  ASSERT_EQ(run("generate sphere " + ref_path.string() + " --count 3000 --seed 5").exit_code, 0);
  Result<Mesh> ref = readPly(ref_path.string());
  ASSERT_TRUE(ref.ok());
  const double epsilon = 0.004;  // a sixteenth of the spacing: every nearest neighbour stays the copy
  SurfelSet slid = ref->vertices;
  for (std::size_t i = 0; i < slid.size(); ++i) {
    const Eigen::Vector3d& n = slid.normal[i];
    const Eigen::Vector3d t = n.cross(std::abs(n.x()) < 0.9 ? Eigen::Vector3d::UnitX() : Eigen::Vector3d::UnitY()).normalized();
    slid.position[i] += epsilon * t;
    slid.normal[i] = t;
  }
  PlyWriteOptions doubles;
  doubles.precision = PositionPrecision::kDouble;
  ASSERT_TRUE(writePly(test_path.string(), slid, doubles).ok());

  CliRun pc_error = run("error " + ref_path.string() + " " + test_path.string() + " --json");
  ASSERT_EQ(pc_error.exit_code, 0) << pc_error.err;
  EXPECT_NE(pc_error.out.find("\"d2_normals\": \"transferred\""), std::string::npos) << pc_error.out;
  EXPECT_GT(jsonNumber(pc_error.out, "d2_psnr"), 100.0) << pc_error.out;

  CliRun own = run("error " + ref_path.string() + " " + test_path.string() + " --json --own-normals");
  ASSERT_EQ(own.exit_code, 0) << own.err;
  EXPECT_NE(own.out.find("\"d2_normals\": \"own\""), std::string::npos) << own.out;
  const double peak = jsonNumber(own.out, "peak");
  EXPECT_NEAR(jsonNumber(own.out, "d2_psnr"), 10.0 * std::log10(3.0 * peak * peak / (epsilon * epsilon)), 0.01)
      << own.out;
  EXPECT_EQ(jsonNumber(own.out, "d1_psnr"), jsonNumber(pc_error.out, "d1_psnr"));
}

TEST(CliError, MissingFileExitsWithOneAndNamesIt) {
  const fs::path path = scratch() / "present.ply";
  ASSERT_EQ(run("generate sphere " + path.string() + " --count 200").exit_code, 0);
  CliRun r = run("error /nonexistent/reference.ply " + path.string());
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("/nonexistent/reference.ply"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("file_not_found"), std::string::npos) << r.err;
  CliRun t = run("error " + path.string() + " /nonexistent/test.ply --json");
  EXPECT_EQ(t.exit_code, 1);
  EXPECT_NE(t.err.find("/nonexistent/test.ply"), std::string::npos) << t.err;
  EXPECT_TRUE(t.out.empty()) << t.out;
  EXPECT_EQ(run("error " + path.string()).exit_code, 2);
}

}  // namespace
}  // namespace surfelwave
