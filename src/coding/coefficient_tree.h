// Internal: the parent → children tree the zerotree coder walks (ALGORITHMS.md §2.1). Nodes are
// coefficient indices 0..nodeCount()-1 in scan order (every parent before its children). The
// icosphere fills it (buildCoefficientTree in src/sphere/icosphere.h); tests may build others.
#pragma once

#include <cstddef>
#include <cstdint>
#include <vector>

namespace surfelwave {

struct CoefficientTree {
  std::vector<int32_t> roots;        // nodes without a parent, ascending
  std::vector<int32_t> child_begin;  // nodeCount() + 1 offsets into `children` (CSR)
  std::vector<int32_t> children;     // children of node i: children[child_begin[i] .. child_begin[i + 1])
  std::vector<uint8_t> band;         // context band of each node: 0 for roots, 1 for their children, ...

  std::size_t nodeCount() const { return child_begin.empty() ? 0 : child_begin.size() - 1; }
  int32_t childCount(int32_t node) const { return child_begin[node + 1] - child_begin[node]; }
  const int32_t* childrenOf(int32_t node) const { return children.data() + child_begin[node]; }
};

}  // namespace surfelwave
