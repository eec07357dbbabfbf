// Reference surfels by farthest-point sampling on graph geodesics (Eldar et al. 1997, as used
// by Darom et al. 2006 §3). The n Dijkstra rows are kept: they are the n × N matrix the mapping
// needs, so no run is repeated.
#include <algorithm>
#include <cmath>
#include <limits>

#include "surfelwave/mapping.h"

namespace surfelwave {
namespace {

// Index of the largest value, lowest index on ties.
template <class Range>
uint32_t argmax(const Range& values) {
  uint32_t best = 0;
  for (uint32_t i = 1; i < values.size(); ++i)
    if (values[i] > values[best]) best = i;
  return best;
}

}  // namespace

Result<ReferenceSet> selectReferences(const SurfelGraph& graph, std::size_t n) {
  const std::size_t count = graph.vertexCount();
  if (n == 0 || n > count)
    return Status(ErrorCode::kInvalidArgument, "references: asked for " + std::to_string(n) + " of " +
                                                   std::to_string(count) + " surfels");
  DijkstraSolver solver(graph);
  std::span<const double> from_first = solver.run(0);
  for (double d : from_first)
    if (!std::isfinite(d))
      return Status(ErrorCode::kDisconnected, "references: the surfel graph is not connected (bridge it first)");

  ReferenceSet refs;
  refs.indices.reserve(n);
  refs.distances.resize(n * count);
  std::vector<double> nearest(count, std::numeric_limits<double>::infinity());
  uint32_t next = argmax(from_first);
  for (std::size_t t = 0; t < n; ++t) {
    refs.indices.push_back(next);
    std::span<const double> d = solver.run(next);
    float* row = refs.distances.data() + t * count;
    for (std::size_t i = 0; i < count; ++i) {
      row[i] = static_cast<float>(d[i]);
      nearest[i] = std::min(nearest[i], d[i]);
    }
    next = argmax(nearest);
  }
  return refs;
}

}  // namespace surfelwave
