// Test helper: the built CLI run as a user runs it, with its exit code, stdout and stderr.
#pragma once

#include <gtest/gtest.h>
#include <sys/wait.h>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

namespace surfelwave {

struct CliRun {
  int exit_code;
  std::string out;
  std::string err;
};

inline std::string slurp(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

// SURFELWAVE_TEST_TMP/name, created.
inline std::filesystem::path scratchFolder(const std::string& name) {
  std::filesystem::path dir = std::filesystem::path(SURFELWAVE_TEST_TMP) / name;
  std::filesystem::create_directories(dir);
  return dir;
}

// `surfelwave ARGS`, its output captured in files under `scratch` named after the running test
// (ctest runs tests as parallel processes).
inline CliRun runCli(const std::filesystem::path& scratch, const std::string& args) {
  const std::string test = ::testing::UnitTest::GetInstance()->current_test_info()->name();
  const std::filesystem::path out = scratch / (test + ".stdout"), err = scratch / (test + ".stderr");
  const std::string command = std::string(SURFELWAVE_CLI) + " " + args + " >" + out.string() + " 2>" + err.string();
  const int status = std::system(command.c_str());
  return {WIFEXITED(status) ? WEXITSTATUS(status) : -1, slurp(out), slurp(err)};
}

// The number after "key": in a flat JSON object; NaN when absent or null.
inline double jsonNumber(const std::string& json, const std::string& key) {
  const std::string tag = "\"" + key + "\": ";
  const std::size_t at = json.find(tag);
  if (at == std::string::npos) return std::nan("");
  const char* begin = json.c_str() + at + tag.size();
  char* end = nullptr;
  const double value = std::strtod(begin, &end);
  return end == begin ? std::nan("") : value;
}

}  // namespace surfelwave
