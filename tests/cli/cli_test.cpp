// The CLI as a user runs it: exit codes, messages on stderr, JSON keys, files written whole.
#include <gtest/gtest.h>

#include <array>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <sys/wait.h>

#include "surfelwave/io.h"

namespace surfelwave {
namespace {

namespace fs = std::filesystem;

struct CliRun {
  int exit_code;
  std::string out;
  std::string err;
};

std::string slurp(const fs::path& path) {
  std::ifstream in(path);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

fs::path scratch() {
  fs::path dir = fs::path(SURFELWAVE_TEST_TMP) / "cli";
  fs::create_directories(dir);
  return dir;
}

CliRun run(const std::string& args) {
  const fs::path out = scratch() / "stdout.txt", err = scratch() / "stderr.txt";
  const std::string command = std::string(SURFELWAVE_CLI) + " " + args + " >" + out.string() + " 2>" + err.string();
  const int status = std::system(command.c_str());
  return {WIFEXITED(status) ? WEXITSTATUS(status) : -1, slurp(out), slurp(err)};
}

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
                          "\"d_bb\"", "\"spacing_median\""})
    EXPECT_NE(r.out.find(key), std::string::npos) << key << " in " << r.out;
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

}  // namespace
}  // namespace surfelwave
