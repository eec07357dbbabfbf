// `surfelwave compress-dir` as a user runs it: a folder with good and broken inputs, the manifest,
// the exit code, a resumed run, and --jobs giving the same files as one job.
#include <gtest/gtest.h>

#include "cli_run.h"
#include <sys/wait.h>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <optional>
#include <sstream>
#include <string>

#include "json.h"
#include "surfelwave/io.h"

namespace surfelwave {
namespace {

namespace fs = std::filesystem;
using cli::JsonReader;
using cli::JsonValue;

fs::path scratch() { return scratchFolder("cli-compress-dir"); }

CliRun run(const std::string& args) { return runCli(scratch(), args); }

// A fresh folder for this test alone.
fs::path testFolder() {
  const fs::path dir = scratch() / ::testing::UnitTest::GetInstance()->current_test_info()->name();
  fs::remove_all(dir);
  fs::create_directories(dir / "in");
  return dir;
}

void generate(const std::string& shape, const fs::path& path) {
  ASSERT_EQ(run("generate " + shape + " " + path.string() + " --count 1500 --resolution 48").exit_code, 0) << shape;
}

JsonValue readManifest(const fs::path& out_dir) {
  std::optional<JsonValue> manifest = JsonReader::parse(slurp(out_dir / "manifest.json"));
  EXPECT_TRUE(manifest.has_value()) << slurp(out_dir / "manifest.json");
  return manifest.value_or(JsonValue{});
}

const JsonValue& files(const JsonValue& manifest) {
  static const JsonValue kNone;
  const JsonValue* f = manifest.find("files");
  return f ? *f : kNone;
}

TEST(CompressDir, CompressesEveryInputRecordsTheBrokenOneAndResumes) {
  const fs::path dir = testFolder(), in = dir / "in", out = dir / "out";
  generate("ellipsoid", in / "a.ply");
  generate("blob", in / "b.ply");
  std::ofstream(in / "c.ply", std::ios::binary) << "\x01\x7f garbage, not a PLY header\n\xff\xfe";
  std::ofstream(in / "notes.txt") << "not an input\n";

  CliRun first = run("compress-dir " + in.string() + " " + out.string() + " --bytes 600 --jobs 2");
  EXPECT_EQ(first.exit_code, 1) << first.err;
  JsonValue manifest = readManifest(out);
  ASSERT_EQ(files(manifest).items.size(), 3u) << slurp(out / "manifest.json");
  EXPECT_EQ(manifest.numberOr("ok", -1), 2);
  EXPECT_EQ(manifest.numberOr("failed", -1), 1);
  EXPECT_EQ(manifest.numberOr("skipped", -1), 0);
  const char* names[] = {"a.ply", "b.ply", "c.ply"};
  for (int i = 0; i < 3; ++i) EXPECT_EQ(files(manifest).items[i].stringOr("name", ""), names[i]);
  fs::file_time_type written[2];
  for (int i = 0; i < 2; ++i) {
    const JsonValue& e = files(manifest).items[i];
    EXPECT_EQ(e.stringOr("status", ""), "ok") << e.stringOr("error", "");
    const fs::path sfw = out / (std::string(names[i]).substr(0, 1) + ".sfw");
    ASSERT_TRUE(fs::exists(sfw));
    written[i] = fs::last_write_time(sfw);
    EXPECT_EQ(e.numberOr("bytes", 0), static_cast<double>(fs::file_size(sfw)));
    EXPECT_GT(e.numberOr("bytes", 0), 100);
    EXPECT_LE(e.numberOr("bytes", 1e9), 600);
    EXPECT_NEAR(e.numberOr("bpp", 0), 8.0 * e.numberOr("bytes", 0) / 1500.0, 1e-6);
    EXPECT_GT(e.numberOr("e_rms_dbb", 0), 0.0);
    EXPECT_LT(e.numberOr("e_rms_dbb", 1), 0.05);  // a recognisable surface at 600 bytes
    EXPECT_GT(e.numberOr("d2_psnr", 0), 20.0);
  }
  const JsonValue& broken = files(manifest).items[2];
  EXPECT_EQ(broken.stringOr("status", ""), "failed");
  EXPECT_NE(broken.stringOr("error", "").find("c.ply"), std::string::npos) << broken.stringOr("error", "");
  EXPECT_FALSE(broken.find("bytes"));
  EXPECT_FALSE(fs::exists(out / "c.sfw"));
  EXPECT_FALSE(fs::exists(out / "notes.sfw"));

  // Again: the two done files keep their values as "skipped" and are not rewritten; c.ply is retried.
  CliRun second = run("compress-dir " + in.string() + " " + out.string() + " --bytes 600");
  EXPECT_EQ(second.exit_code, 1) << second.err;
  EXPECT_NE(second.err.find("c.ply: failed"), std::string::npos) << second.err;
  JsonValue resumed = readManifest(out);
  ASSERT_EQ(files(resumed).items.size(), 3u);
  EXPECT_EQ(resumed.numberOr("ok", -1), 0);
  EXPECT_EQ(resumed.numberOr("failed", -1), 1);
  EXPECT_EQ(resumed.numberOr("skipped", -1), 2);
  for (int i = 0; i < 2; ++i) {
    const JsonValue &before = files(manifest).items[i], &after = files(resumed).items[i];
    EXPECT_EQ(after.stringOr("status", ""), "skipped");
    for (const char* key : {"bytes", "bpp", "e_rms_dbb", "d2_psnr"}) EXPECT_EQ(after.numberOr(key, -1), before.numberOr(key, -2)) << key;
    EXPECT_EQ(fs::last_write_time(out / (std::string(names[i]).substr(0, 1) + ".sfw")), written[i]);
  }

  // Once c.ply is repaired the next run compresses it and succeeds.
  generate("sphere", in / "c.ply");
  CliRun third = run("compress-dir " + in.string() + " " + out.string() + " --bytes 600 --json");
  EXPECT_EQ(third.exit_code, 0) << third.err;
  JsonValue repaired = readManifest(out);
  EXPECT_EQ(repaired.numberOr("ok", -1), 1);
  EXPECT_EQ(repaired.numberOr("skipped", -1), 2);
  EXPECT_EQ(repaired.numberOr("failed", -1), 0);
  EXPECT_EQ(files(repaired).items.at(2).stringOr("status", ""), "ok");
  EXPECT_EQ(JsonReader::parse(third.out).has_value(), true) << third.out;  // --json: the manifest on stdout
}

TEST(CompressDir, ParallelJobsWriteTheSameFilesAsOneJob) {
  const fs::path dir = testFolder(), in = dir / "in";
  generate("ellipsoid", in / "e.ply");
  generate("blob", in / "f.ply");
  ASSERT_EQ(run("compress-dir " + in.string() + " " + (dir / "serial").string() + " --bpp 2 --jobs 1").exit_code, 0);
  ASSERT_EQ(run("compress-dir " + in.string() + " " + (dir / "parallel").string() + " --bpp 2 --jobs 2").exit_code, 0);
  for (const char* sfw : {"e.sfw", "f.sfw"}) {
    const std::string serial = slurp(dir / "serial" / sfw);
    EXPECT_FALSE(serial.empty());
    EXPECT_LE(serial.size(), 2 * 1500 / 8);
    EXPECT_EQ(serial, slurp(dir / "parallel" / sfw)) << sfw;
  }
  const JsonValue serial = readManifest(dir / "serial"), parallel = readManifest(dir / "parallel");
  ASSERT_EQ(files(parallel).items.size(), 2u);
  for (std::size_t i = 0; i < 2; ++i)
    for (const char* key : {"bytes", "e_rms_dbb", "d2_psnr"})
      EXPECT_EQ(files(serial).items[i].numberOr(key, -1), files(parallel).items[i].numberOr(key, -2)) << key;
}

TEST(CompressDir, NeedsARateAndAnInputFolder) {
  const fs::path dir = testFolder();
  EXPECT_EQ(run("compress-dir " + (dir / "in").string() + " " + (dir / "out").string()).exit_code, 2);
  EXPECT_EQ(run("compress-dir " + (dir / "in").string() + " " + (dir / "out").string() + " --bpp 1 --bytes 90").exit_code, 2);
  CliRun missing = run("compress-dir " + (dir / "nowhere").string() + " " + (dir / "out").string() + " --bpp 1");
  EXPECT_EQ(missing.exit_code, 1);
  EXPECT_NE(missing.err.find("nowhere"), std::string::npos) << missing.err;
}

TEST(JsonReader, ReadsWhatJsonObjectWrites) {
  cli::JsonObject inner;
  inner.add("name", "a \"quoted\"\tname").add("n", 3.25);
  cli::JsonObject outer;
  outer.add("files", std::vector<cli::JsonObject>{inner, inner}).add("ok", true).add("none", std::nan(""));
  std::optional<JsonValue> v = JsonReader::parse(outer.str());
  ASSERT_TRUE(v.has_value()) << outer.str();
  ASSERT_EQ(files(*v).items.size(), 2u);
  EXPECT_EQ(files(*v).items[1].stringOr("name", ""), "a \"quoted\"\tname");
  EXPECT_EQ(files(*v).items[1].numberOr("n", 0), 3.25);
  EXPECT_TRUE(v->find("ok")->boolean);
  EXPECT_EQ(v->find("none")->type, JsonValue::Type::kNull);
  for (const char* bad : {"", "{", "{\"a\": }", "[1, 2", "{\"a\": 1} x", "\"\\q\"", "nul"})
    EXPECT_FALSE(JsonReader::parse(bad).has_value()) << bad;
}

}  // namespace
}  // namespace surfelwave
