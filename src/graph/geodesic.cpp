// Single-source shortest paths on the surfel graph (Darom et al. 2006, §2: Dijkstra on the
// extended SIG). Two queues: a binary heap and a radix heap (Ahuja, Mehlhorn, Orlin, Tarjan 1990)
// keyed by the bit pattern of the non-negative double distance, which orders like the value.
// Both use lazy deletion; buffers live in the solver and are reused between runs.
#include <algorithm>
#include <bit>
#include <cstring>
#include <limits>

#include "graph/shortest_path_queues.h"
#include "surfelwave/geodesic.h"

namespace surfelwave {

struct DijkstraSolver::Impl {
  const SurfelGraph* graph;
  QueueKind kind;
  std::vector<double> dist;
  std::vector<uint32_t> pred;
  std::vector<uint8_t> done;
  BinaryHeapQueue heap;
  RadixHeapQueue radix;
  uint32_t source = 0;

  template <class Queue>
  void solve(Queue& queue) {
    queue.clear();
    queue.push(0.0, source);
    while (!queue.empty()) {
      const auto [d, v] = queue.pop();
      if (done[v] || d != dist[v]) continue;
      done[v] = 1;
      const uint32_t begin = graph->offsets[v], end = graph->offsets[v + 1];
      for (uint32_t k = begin; k < end; ++k) {
        const uint32_t w = graph->targets[k];
        const double candidate = d + graph->weights[k];
        if (candidate < dist[w]) {
          dist[w] = candidate;
          pred[w] = v;
          queue.push(candidate, w);
        }
      }
    }
  }
};

DijkstraSolver::DijkstraSolver(const SurfelGraph& graph, QueueKind queue) : impl_(std::make_unique<Impl>()) {
  impl_->graph = &graph;
  impl_->kind = queue;
  const std::size_t n = graph.vertexCount();
  impl_->dist.assign(n, std::numeric_limits<double>::infinity());
  impl_->pred.assign(n, std::numeric_limits<uint32_t>::max());
  impl_->done.assign(n, 0);
}
DijkstraSolver::~DijkstraSolver() = default;
DijkstraSolver::DijkstraSolver(DijkstraSolver&&) noexcept = default;
DijkstraSolver& DijkstraSolver::operator=(DijkstraSolver&&) noexcept = default;

std::span<const double> DijkstraSolver::run(uint32_t source) {
  Impl& s = *impl_;
  assert(source < s.dist.size());
  std::fill(s.dist.begin(), s.dist.end(), std::numeric_limits<double>::infinity());
  std::fill(s.pred.begin(), s.pred.end(), std::numeric_limits<uint32_t>::max());
  std::fill(s.done.begin(), s.done.end(), 0);
  s.source = source;
  s.dist[source] = 0.0;
  s.pred[source] = source;
  if (s.kind == QueueKind::kBinaryHeap) {
    s.solve(s.heap);
  } else {
    s.solve(s.radix);
  }
  return s.dist;
}

std::span<const double> DijkstraSolver::distances() const { return impl_->dist; }
std::span<const uint32_t> DijkstraSolver::predecessors() const { return impl_->pred; }

std::vector<uint32_t> DijkstraSolver::pathTo(uint32_t target) const {
  const Impl& s = *impl_;
  std::vector<uint32_t> path;
  if (target >= s.pred.size() || s.pred[target] == std::numeric_limits<uint32_t>::max()) return path;
  for (uint32_t v = target;; v = s.pred[v]) {
    path.push_back(v);
    if (v == s.source) break;
  }
  std::reverse(path.begin(), path.end());
  return path;
}

std::vector<float> distanceRows(const SurfelGraph& graph, std::span<const uint32_t> sources, QueueKind queue) {
  const std::size_t n = graph.vertexCount();
  std::vector<float> rows(sources.size() * n);
#pragma omp parallel
  {
    DijkstraSolver solver(graph, queue);
#pragma omp for schedule(dynamic, 1)
    for (std::size_t r = 0; r < sources.size(); ++r) {
      std::span<const double> d = solver.run(sources[r]);
      float* row = rows.data() + r * n;
      for (std::size_t i = 0; i < n; ++i) row[i] = static_cast<float>(d[i]);
    }
  }
  return rows;
}

}  // namespace surfelwave
