// Geodesics: the paper's Table 1 (accuracy on analytic shapes) and Table 2 (graph build time),
// Dijkstra with a binary heap, a radix heap and Dial's buckets, and the cost of the refined mode.
// Run: build/bench/geodesic_bench [--quick]   (--quick skips the 1.28M-surfel input)
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <string>
#include <vector>

#include "prep/analytic_samples.h"
#include "surfelwave/geodesic.h"
#include "surfelwave/io.h"
#include "surfelwave/prep.h"
#include "util/random.h"

namespace sw = surfelwave;

namespace {

const std::string kData = SURFELWAVE_SHARED_DATA;

template <class F>
double medianMs(int repeats, F&& f) {
  std::vector<double> ms;
  for (int r = 0; r < repeats; ++r) {
    const auto t0 = std::chrono::steady_clock::now();
    f();
    ms.push_back(std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count());
  }
  std::sort(ms.begin(), ms.end());
  return ms[ms.size() / 2];
}

// Linux: the resident high-water mark since the last reset (writing 5 to clear_refs resets it),
// so each input's row shows the memory its own graph build adds to what is resident before.
void resetPeakRss() {
  if (FILE* f = std::fopen("/proc/self/clear_refs", "w")) {
    std::fputs("5", f);
    std::fclose(f);
  }
}

double statusMb(const char* key) {
  double kb = 0.0;
  if (FILE* f = std::fopen("/proc/self/status", "r")) {
    char line[256];
    const std::string format = std::string(key) + ": %lf kB";
    while (std::fgets(line, sizeof line, f))
      if (std::sscanf(line, format.c_str(), &kb) == 1) break;
    std::fclose(f);
  }
  return kb / 1024.0;
}

// RMS over (source, target ≠ source) pairs of (estimate − exact) / exact, 20 sources.
template <class Solve>
double rmsRelativeError(const sw::SurfelSet& s, sw::AnalyticShape shape, Solve&& solve) {
  double sum = 0.0;
  std::size_t count = 0;
  for (int k = 0; k < 20; ++k) {
    const uint32_t source = static_cast<uint32_t>(sw::uniformAt(0x5eed, k) * static_cast<double>(s.size()));
    std::span<const double> d = solve(source);
    for (std::size_t j = 0; j < s.size(); ++j) {
      const double exact = sw::analyticGeodesic(shape, s.position[source], s.position[j]);
      if (exact <= 1e-12) continue;
      const double e = (d[j] - exact) / exact;
      sum += e * e;
      ++count;
    }
  }
  return std::sqrt(sum / static_cast<double>(count));
}

void tableOne() {
  std::printf("\n## Table 1: RMS of relative geodesic errors (20 sources, all other surfels)\n\n");
  std::printf("| shape | sampling | surfels | edges | graph (ours) | refined (ours) | paper (graph) |\n");
  std::printf("|---|---|---|---|---|---|---|\n");
  const double paper[] = {0.0584, 0.0148, 0.0593};
  for (sw::AnalyticShape shape : {sw::AnalyticShape::kPlane, sw::AnalyticShape::kSphere, sw::AnalyticShape::kCylinder}) {
    for (sw::Sampling sampling : {sw::Sampling::kRegular, sw::Sampling::kRandom}) {
      const sw::SurfelSet s = sw::analyticSurfels(shape, sampling);
      sw::SurfelGraphReport report;
      sw::Result<sw::SurfelGraph> graph = sw::buildSurfelGraph(s, {}, &report);
      if (!graph.ok()) {
        std::printf("| %s | graph failed: %s |\n", sw::analyticShapeName(shape), graph.status().toString().c_str());
        continue;
      }
      sw::DijkstraSolver dijkstra(*graph);
      sw::RefinedGeodesicSolver refined(s, *graph);
      const double e_graph = rmsRelativeError(s, shape, [&](uint32_t src) { return dijkstra.run(src); });
      const double e_refined = rmsRelativeError(s, shape, [&](uint32_t src) { return refined.run(src); });
      std::printf("| %s | %s | %zu | %zu | %.4f | %.4f | %s |\n", sw::analyticShapeName(shape),
                  sampling == sw::Sampling::kRegular ? "regular" : "random", s.size(), report.edges, e_graph, e_refined,
                  sampling == sw::Sampling::kRegular ? std::to_string(paper[static_cast<int>(shape)]).substr(0, 6).c_str() : "-");
    }
  }
}

struct Input {
  std::string name;
  sw::SurfelSet surfels;
};

void tableTwo(const std::vector<Input>& inputs) {
  std::printf("\n## Table 2: graph build (median of 3), one-source runs (median over 11 sources): Dijkstra with a binary heap, a radix heap and buckets; refined (buckets)\n\n");
  std::printf("| input | surfels | edges | components | graph build ms | Dijkstra heap ms | Dijkstra radix ms | Dijkstra buckets ms | refined ms | refined / radix | refined / buckets | graph MB | build peak MB |\n");
  std::printf("|---|---|---|---|---|---|---|---|---|---|---|---|---|\n");
  for (const Input& in : inputs) {
    sw::SurfelGraphReport report;
    const double resident_mb = statusMb("VmRSS");
    resetPeakRss();
    sw::Result<sw::SurfelGraph> graph = sw::buildSurfelGraph(in.surfels, {}, &report);
    const double build_peak_mb = statusMb("VmHWM") - resident_mb;
    const double build_ms = medianMs(3, [&] { graph = sw::buildSurfelGraph(in.surfels, {}, &report); });
    if (!graph.ok()) {
      std::printf("| %s | %s |\n", in.name.c_str(), graph.status().toString().c_str());
      continue;
    }
    // From each of 11 spread sources, three runs of each kind back to back (the median of the
    // three: each solver with its own data in cache, as when many sources are run), the kinds
    // interleaved so that the machine's drift hits all of them alike; medians over the sources.
    sw::DijkstraSolver heap(*graph, sw::QueueKind::kBinaryHeap), radix(*graph, sw::QueueKind::kRadixHeap),
        buckets(*graph, sw::QueueKind::kBuckets);
    sw::RefinedGeodesicSolver refined(in.surfels, *graph);
    heap.run(0);
    radix.run(0);
    buckets.run(0);
    refined.run(0);
    std::vector<double> heap_runs, radix_runs, bucket_runs, refined_runs;
    for (std::size_t k = 0; k < 11; ++k) {
      const uint32_t source = static_cast<uint32_t>(in.surfels.size() * k / 11);
      heap_runs.push_back(medianMs(3, [&] { heap.run(source); }));
      radix_runs.push_back(medianMs(3, [&] { radix.run(source); }));
      bucket_runs.push_back(medianMs(3, [&] { buckets.run(source); }));
      refined_runs.push_back(medianMs(3, [&] { refined.run(source); }));
    }
    auto median = [](std::vector<double> v) {
      std::sort(v.begin(), v.end());
      return v[v.size() / 2];
    };
    const double heap_ms = median(heap_runs), radix_ms = median(radix_runs), bucket_ms = median(bucket_runs),
                 refined_ms = median(refined_runs);
    const double graph_mb = (graph->offsets.size() * 4.0 + graph->targets.size() * 4.0 + graph->weights.size() * 8.0) / 1e6;
    std::printf("| %s | %zu | %zu | %zu | %.1f | %.1f | %.1f | %.1f | %.1f | %.2f | %.2f | %.0f | %.0f |\n",
                in.name.c_str(), in.surfels.size(), report.edges, report.components, build_ms, heap_ms, radix_ms,
                bucket_ms, refined_ms, refined_ms / radix_ms, refined_ms / bucket_ms, graph_mb, build_peak_mb);
  }
}

}  // namespace

int main(int argc, char** argv) {
  const bool quick = argc > 1 && std::strcmp(argv[1], "--quick") == 0;
  tableOne();
  std::vector<Input> inputs;
  for (const char* model : {"/bunny/stanford-bunny.obj", "/max-planck/maxplanck.ply", "/armadillo/armadillo-libigl.obj",
                            "/lion/lion.off", "/chameleon/chameleon4k.pts"}) {
    sw::Result<sw::SurfelSet> s = sw::loadSurfels(kData + model);
    if (s.ok()) inputs.push_back({std::filesystem::path(model).filename().string(), std::move(*s)});
  }
  sw::Result<sw::Mesh> armadillo = sw::readObj(kData + "/armadillo/armadillo-libigl.obj");
  if (armadillo.ok()) {
    for (std::size_t count : {std::size_t{134345}, std::size_t{1280000}}) {
      if (quick && count > 200000) continue;
      sw::Result<sw::SurfelSet> s = sw::surfelize(*armadillo, {.count = count, .seed = 1});
      if (s.ok()) inputs.push_back({"armadillo surfelized " + std::to_string(count), std::move(*s)});
    }
  }
  tableTwo(inputs);
  return 0;
}
