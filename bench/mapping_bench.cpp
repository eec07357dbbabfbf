// Spherical mapping: the paper's Tables 3 (dense, n = 10, 50, 100) and 4 (baseline, n = 1000,
// 2000, 5000) on the shared genus-0 models, with times and folded fractions before and after
// fold removal; then the speed on surfelized inputs of 134k and 1.28M surfels.
// Run: build/bench/mapping_bench [--quick] [--refit-scale]
//   --quick: dense only, no large inputs; --refit-scale: the dense maps with
//   FoldFreeOptions::refit_scale (`map --refit-scale`), method "dense, refit".
#include <sys/resource.h>

#include <cstdio>
#include <cstring>
#include <string>
#include <vector>

#include "surfelwave/io.h"
#include "surfelwave/mapping.h"
#include "surfelwave/prep.h"

namespace sw = surfelwave;

namespace {

const std::string kData = SURFELWAVE_SHARED_DATA;

double peakRssMb() {
  rusage usage{};
  getrusage(RUSAGE_SELF, &usage);
  return usage.ru_maxrss / 1024.0;
}

bool refit_scale = false;

void row(const std::string& model, const sw::SurfelSet& s, std::size_t n, bool baseline) {
  sw::MappingOptions options;
  options.references = n;
  options.baseline = baseline;
  options.fold_free.refit_scale = refit_scale && !baseline;
  sw::MappingReport report;
  sw::Result<sw::SphereMap> map = sw::mapToSphere(s, options, &report);
  if (!map.ok()) {
    std::printf("| %s | %zu | %s | %s |\n", model.c_str(), n, baseline ? "baseline" : "dense", map.status().toString().c_str());
    return;
  }
  std::printf("| %s | %zu | %zu | %s | %.4f | %.4f %% | %.4f %% | %.3f | %.0f | %.0f |\n", model.c_str(), s.size(), n,
              baseline ? "baseline" : refit_scale ? "dense, refit" : "dense", report.mapping_error_rms, 100.0 * report.fold_free.folded_before,
              100.0 * report.folded_fraction, map->scale, report.ms, peakRssMb());
  std::fflush(stdout);
}

}  // namespace

int main(int argc, char** argv) {
  bool quick = false;
  for (int i = 1; i < argc; ++i) {
    if (std::strcmp(argv[i], "--quick") == 0) {
      quick = true;
    } else if (std::strcmp(argv[i], "--refit-scale") == 0) {
      refit_scale = true;
    } else {
      std::fprintf(stderr, "usage: %s [--quick] [--refit-scale]\n", argv[0]);
      return 2;
    }
  }
  std::printf("## Tables 3 and 4: mapping error (eq. 3, RMS over surfels; ALGORITHMS.md §4.3a), folds, time\n\n");
  std::printf("| model | surfels | n | method | E_map RMS | folded before repair | folded after | scale | ms | peak RSS MB |\n");
  std::printf("|---|---|---|---|---|---|---|---|---|---|\n");
  const std::vector<std::pair<std::string, std::string>> models = {
      {"bunny", "/bunny/bunny.off"},           {"max-planck", "/max-planck/maxplanck.ply"},
      {"armadillo", "/armadillo/armadillo.obj"}, {"lion", "/lion/lion.off"},
      {"spot", "/spot/spot_triangulated.obj"}};
  for (const auto& [name, file] : models) {
    sw::Result<sw::SurfelSet> s = sw::loadSurfels(kData + file);
    if (!s.ok()) {
      std::printf("| %s | %s |\n", name.c_str(), s.status().toString().c_str());
      continue;
    }
    for (std::size_t n : {10, 50, 100}) row(name, *s, n, false);
    if (!quick)
      for (std::size_t n : {1000, 2000, 5000})
        if (n < s->size()) row(name, *s, n, true);
  }
  if (quick) return 0;
  std::printf("\n## Speed on surfelized inputs (n = 100)\n\n");
  std::printf("| model | surfels | n | method | E_map RMS | folded before repair | folded after | scale | ms | peak RSS MB |\n");
  std::printf("|---|---|---|---|---|---|---|---|---|---|\n");
  sw::Result<sw::Mesh> armadillo = sw::readObj(kData + "/armadillo/armadillo-libigl.obj");
  if (armadillo.ok())
    for (std::size_t count : {std::size_t{134345}, std::size_t{1280000}}) {
      sw::Result<sw::SurfelSet> s = sw::surfelize(*armadillo, {.count = count, .seed = 1});
      if (s.ok()) row("armadillo surfelized", *s, 100, false);
    }
  return 0;
}
