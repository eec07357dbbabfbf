// The spherical mapping stage in order: surfel graph → farthest-point references → spherical
// MDS (dense, or the Table 4 baseline) → fold removal and smoothing → mapping error and folded
// fraction.
#include <algorithm>
#include <chrono>
#include <string>

#include "surfelwave/mapping.h"
#include "util/stage_clock.h"

namespace surfelwave {

Result<SphereMap> mapToSphere(const SurfelSet& surfels, const MappingOptions& options, MappingReport* report) {
  const auto start = std::chrono::steady_clock::now();
  MappingReport local;
  MappingReport& r = report ? *report : local;
  r.steps.clear();
  StageClock clock(r.steps, options.progress);
  if (!surfels.hasNormals() || !surfels.hasRadii())
    return Status(ErrorCode::kMissingProperty, "map: the surfels need normals and radii (estimate them first)");

  // Stray surfels (pieces of a few surfels, as scanners and meshes leave them) are bridged to the
  // surface; a second piece of real size means the input is not one surface.
  SurfelGraphOptions graph_options = options.graph;
  graph_options.components = ComponentPolicy::kBridge;
  clock.begin("graph", 0.0);
  Result<SurfelGraph> graph = buildSurfelGraph(surfels, graph_options, &r.graph);
  if (!graph.ok()) return graph.status();
  const std::size_t stray_limit = std::max<std::size_t>(10, surfels.size() / 1000);
  if (r.graph.components > 1 && r.graph.component_sizes[1] >= stray_limit) {
    std::string sizes;
    for (std::size_t k = 0; k < std::min<std::size_t>(r.graph.component_sizes.size(), 5); ++k)
      sizes += (k ? ", " : "") + std::to_string(r.graph.component_sizes[k]);
    return Status(ErrorCode::kDisconnected,
                  "map: the surfels fall apart into " + std::to_string(r.graph.components) + " pieces (surfels: " +
                      sizes + (r.graph.components > 5 ? ", ..." : "") +
                      "); a spherical map needs one connected genus-0 surface");
  }
  if (options.topology) {
    clock.begin("topology", 0.01);
    r.topology = surfelTopology(surfels, *graph);
  }
  clock.begin("references", 0.02);
  Result<ReferenceSet> refs = selectReferences(*graph, std::min(options.references, surfels.size()), surfels.position);
  if (!refs.ok()) return refs.status();
  r.references = refs->indices.size();

  clock.begin("spherical MDS", 0.1);
  SphericalMdsOptions mds = options.mds;
  if (options.remove_folds && !mds.skip_relaxation)
    mds.skip_relaxation = [&](const SpherePoints& separable) {
      return foldedFraction(surfels, *graph, separable) > options.skip_relaxation_factor * options.rebuild_folded;
    };
  Result<SpherePoints> sphere =
      options.baseline ? baselineSphericalMds(*refs, mds, &r.mds) : sphericalMds(*refs, mds, &r.mds);
  if (!sphere.ok()) return sphere.status();
  SphereMap map;
  map.scale = r.mds.scale;
  map.sphere = std::move(*sphere);
  if (options.remove_folds) {
    clock.begin("fold-free map", 0.2);
    // Folds over a larger part are global (a mirrored side): no local repair undoes them, and
    // foldFreeMap builds the map from scratch.
    if (foldedFraction(surfels, *graph, map.sphere) > options.rebuild_folded) map.sphere.clear();
    FoldFreeOptions fold_free = options.fold_free;
    if (options.progress && !fold_free.progress)
      fold_free.progress = [&](const std::string& step, double done) { options.progress("fold-free map: " + step, 0.2 + 0.75 * done); };
    Result<SpherePoints> repaired =
        foldFreeMap(surfels, *graph, *refs, map.scale, std::move(map.sphere), fold_free, &r.fold_free);
    if (!repaired.ok()) return repaired.status();
    map.sphere = std::move(*repaired);
    map.scale = r.fold_free.scale;
    if (options.smoothing_sweeps > 0) {
      clock.begin("smoothing", 0.94);
      smoothSphereMap(surfels, *graph, options.smoothing_sweeps, map.sphere);
    }
  }
  clock.begin("measures", 0.95);
  r.folded_fraction = foldedFraction(surfels, *graph, map.sphere);
  if (!options.topology && r.folded_fraction > 0.0) r.topology = surfelTopology(surfels, *graph);
  if (options.error_samples > 0) {
    map.error = mappingError(*graph, map.sphere, map.scale, options.error_samples);
    r.mapping_error_rms = map.error.rms;
  }
  clock.finish();
  r.ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count();
  return map;
}

}  // namespace surfelwave
