// Reference surfels by farthest-point sampling on graph geodesics (Eldar et al. 1997, as used
// by Darom et al. 2006 §3). The n Dijkstra rows are kept: they are the n × N matrix the mapping
// needs, so no run is repeated.
//
// Given the surfels' positions and two threads, each run of the reference just chosen goes beside
// a run of a guess at the one after it (a departure in schedule only): the surfel farthest from the
// references when the distances from the new one are bounded below by the straight line to it (a
// geodesic is never shorter). Where the guess is the next reference, its row is kept and the step
// chose two; otherwise it is discarded (the bunny's 100 references: 54 steps, 46 of 53 guesses
// right). The references and rows are those of the plain sequence whatever the guesses and the
// thread count.
#include <omp.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <optional>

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

Result<ReferenceSet> selectReferences(const SurfelGraph& graph, std::size_t n, std::span<const Eigen::Vector3d> positions) {
  const std::size_t count = graph.vertexCount();
  if (n == 0 || n > count)
    return Status(ErrorCode::kInvalidArgument, "references: asked for " + std::to_string(n) + " of " +
                                                   std::to_string(count) + " surfels");
  if (!positions.empty() && positions.size() != count)
    return Status(ErrorCode::kInvalidArgument, "references: " + std::to_string(positions.size()) + " positions for " +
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
  auto keep = [&](uint32_t source, std::span<const double> d) {
    float* row = refs.distances.data() + refs.indices.size() * count;
    refs.indices.push_back(source);
    for (std::size_t i = 0; i < count; ++i) {
      row[i] = static_cast<float>(d[i]);
      nearest[i] = std::min(nearest[i], d[i]);
    }
  };
  const bool speculate = !positions.empty() && omp_get_max_threads() > 1;
  std::optional<DijkstraSolver> guess_solver;
  if (speculate) guess_solver.emplace(graph);
  std::vector<double> bound;
  uint32_t next = argmax(from_first);
  while (refs.indices.size() < n) {
    // The guess: the farthest surfel with the new reference's distances bounded by the chord.
    uint32_t guess = next;
    if (speculate && refs.indices.size() + 1 < n) {
      bound.resize(count);
      const Eigen::Vector3d& p = positions[next];
      for (std::size_t i = 0; i < count; ++i) bound[i] = std::min(nearest[i], (positions[i] - p).norm());
      guess = argmax(bound);
      if (!(bound[guess] > 0.0)) guess = next;
    }
    if (guess == next) {
      keep(next, solver.run(next));
      next = argmax(nearest);
      continue;
    }
#pragma omp parallel sections num_threads(2)
    {
#pragma omp section
      solver.run(next);
#pragma omp section
      guess_solver->run(guess);
    }
    keep(next, solver.distances());
    next = argmax(nearest);
    if (next == guess) {
      keep(guess, guess_solver->distances());
      ++refs.guessed;
      next = argmax(nearest);
    }
  }
  return refs;
}

}  // namespace surfelwave
