// PLY read and write throughput (MB/s) on the largest shared model and on a 1M-surfel
// surfelized file, in every encoding, plus the mesh readers on the shared originals.
// Run: build/bench/io_bench   (or `make bench`)
#include <benchmark/benchmark.h>

#include <cstdio>
#include <filesystem>
#include <string>

#include "surfelwave/io.h"
#include "surfelwave/prep.h"

namespace sw = surfelwave;
namespace fs = std::filesystem;

namespace {

const std::string kData = SURFELWAVE_SHARED_DATA;
const fs::path kScratch = fs::temp_directory_path() / "surfelwave-io-bench";

void benchRead(benchmark::State& state, const std::string& path) {
  const double bytes = static_cast<double>(fs::file_size(path));
  std::size_t points = 0;
  for (auto _ : state) {
    sw::Result<sw::Mesh> mesh = sw::readMesh(path);
    if (!mesh.ok()) {
      state.SkipWithError(mesh.status().toString().c_str());
      return;
    }
    points = mesh->vertices.size();
    benchmark::DoNotOptimize(mesh->vertices.position.data());
  }
  state.SetBytesProcessed(static_cast<int64_t>(bytes * static_cast<double>(state.iterations())));
  state.counters["points"] = static_cast<double>(points);
  state.counters["MB"] = bytes / 1e6;
}

void benchWrite(benchmark::State& state, sw::SurfelSet surfels, sw::PlyEncoding encoding) {
  const std::string path = (kScratch / "write.ply").string();
  sw::PlyWriteOptions options;
  options.encoding = encoding;
  for (auto _ : state) {
    if (sw::Status s = sw::writePly(path, surfels, options); !s.ok()) {
      state.SkipWithError(s.toString().c_str());
      return;
    }
  }
  const double bytes = static_cast<double>(fs::file_size(path));
  state.SetBytesProcessed(static_cast<int64_t>(bytes * static_cast<double>(state.iterations())));
  state.counters["points"] = static_cast<double>(surfels.size());
  state.counters["MB"] = bytes / 1e6;
}

struct Encoding {
  const char* name;
  sw::PlyEncoding encoding;
};
constexpr Encoding kEncodings[] = {{"binary_le", sw::PlyEncoding::kBinaryLittleEndian},
                                   {"binary_be", sw::PlyEncoding::kBinaryBigEndian},
                                   {"ascii", sw::PlyEncoding::kAscii}};

// Registers read and write benchmarks of `surfels` in every encoding under `label`.
void registerPlyBenchmarks(const std::string& label, const sw::SurfelSet& surfels) {
  for (const Encoding& e : kEncodings) {
    const std::string path = (kScratch / (label + "_" + e.name + ".ply")).string();
    sw::PlyWriteOptions options;
    options.encoding = e.encoding;
    if (sw::Status s = sw::writePly(path, surfels, options); !s.ok()) {
      std::fprintf(stderr, "%s\n", s.toString().c_str());
      continue;
    }
    benchmark::RegisterBenchmark(("ply_read/" + label + "/" + e.name).c_str(), benchRead, path)->Unit(benchmark::kMillisecond);
    benchmark::RegisterBenchmark(("ply_write/" + label + "/" + e.name).c_str(), benchWrite, surfels, e.encoding)
        ->Unit(benchmark::kMillisecond);
  }
}

}  // namespace

int main(int argc, char** argv) {
  benchmark::Initialize(&argc, argv);
  fs::create_directories(kScratch);
  if (!fs::exists(kData)) {
    std::fprintf(stderr, "io_bench: %s not found; the shared models are needed\n", kData.c_str());
    return 1;
  }
  // The largest shared model by vertex count, as surfels (estimated normals and radii included).
  const std::string largest = kData + "/armadillo/armadillo-libigl.obj";
  sw::Result<sw::SurfelSet> armadillo = sw::loadSurfels(largest);
  if (armadillo.ok()) registerPlyBenchmarks("armadillo43k", *armadillo);

  // A 1M-surfel textured file made by surfelize from Spot.
  sw::Result<sw::Mesh> spot = sw::readObj(kData + "/spot/spot_triangulated.obj");
  sw::Result<sw::Image> texture = sw::readPng(kData + "/spot/spot_texture.png");
  if (spot.ok() && texture.ok()) {
    spot->texture = *texture;
    sw::Result<sw::SurfelSet> dense = sw::surfelize(*spot, {.count = 1000000, .seed = 1});
    if (dense.ok()) registerPlyBenchmarks("spot1M", *dense);
  }

  for (const char* original : {"/armadillo/armadillo-libigl.obj", "/bunny/stanford-bunny.obj",
                               "/max-planck/maxplanck.ply", "/lion/lion.off", "/chameleon/chameleon4k.pts"}) {
    const std::string path = kData + original;
    benchmark::RegisterBenchmark(("original_read" + std::string(original)).c_str(), benchRead, path)
        ->Unit(benchmark::kMillisecond);
  }
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  fs::remove_all(kScratch);
  return 0;
}
