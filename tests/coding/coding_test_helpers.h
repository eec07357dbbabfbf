// Test helpers for the coding stage.
//
// icosphereCoefficientTree: the icosphere's 1 → 4 coefficient tree for level J built from the index formulas
// alone (ALGORITHMS.md §2.1, option R1), so the coder can be tested before src/sphere exists.
// With V_j = 10·4^j + 2: nodes 0..11 are the roots (band 0); the 30 level-0 coefficient nodes
// 12..41 (band 1) are dealt to the roots in turn, 12 + e going to root e mod 12 (2–3 each); node
// V_j + k (j >= 0, band j + 1) has the children V_{j+1} + 4k + c, c = 0..3, while V_{j+2} <= V_J.
// nodeCount() = V_J. The real tree has the same shape; only which 2–3 children a root gets may differ.
//
// waveletLikeCoefficients: a deterministic stand-in for weighted wavelet coefficients.
#pragma once

#include <Eigen/Core>
#include <cmath>
#include <cstdint>

#include "coding/coefficient_tree.h"
#include "util/random.h"

namespace surfelwave::coding_test {

inline int64_t icosphereVertexCount(int level) { return 10 * (int64_t{1} << (2 * level)) + 2; }

inline CoefficientTree icosphereCoefficientTree(int level) {
  const int32_t nodes = static_cast<int32_t>(icosphereVertexCount(level));
  CoefficientTree tree;
  for (int32_t r = 0; r < 12; ++r) tree.roots.push_back(r);
  tree.band.assign(nodes, 0);
  tree.child_begin.push_back(0);
  for (int32_t r = 0; r < 12; ++r) {
    if (level >= 1)
      for (int32_t e = r; e < 30; e += 12) tree.children.push_back(12 + e);
    tree.child_begin.push_back(static_cast<int32_t>(tree.children.size()));
  }
  for (int j = 0; icosphereVertexCount(j) < nodes; ++j) {
    const int32_t first = static_cast<int32_t>(icosphereVertexCount(j));
    const int32_t next = static_cast<int32_t>(icosphereVertexCount(j + 1));
    const bool has_children = icosphereVertexCount(j + 2) <= nodes;
    for (int32_t k = 0; k < next - first; ++k) {
      tree.band[first + k] = static_cast<uint8_t>(j + 1);
      if (has_children)
        for (int32_t c = 0; c < 4; ++c) tree.children.push_back(next + 4 * k + c);
      tree.child_begin.push_back(static_cast<int32_t>(tree.children.size()));
    }
  }
  return tree;
}

// nodeCount() × channels coefficients that look like those of a smooth surface: a per-node amplitude
// shared by all channels that halves per band on average, with a log-normal-ish factor inherited
// from the parent (so energy clusters in subtrees, as detail does at edges), times Laplacian
// noise; channel ch is scaled by 2^-ch (KLT channels in decreasing energy). Roots have amplitude
// `scale`.
inline Eigen::MatrixXd waveletLikeCoefficients(const CoefficientTree& tree, int channels, uint64_t seed,
                                               double scale = 1000.0) {
  const Eigen::Index n = static_cast<Eigen::Index>(tree.nodeCount());
  Eigen::VectorXd amplitude = Eigen::VectorXd::Constant(n, scale);
  for (Eigen::Index i = 0; i < n; ++i) {
    const int32_t node = static_cast<int32_t>(i);
    for (int32_t k = 0; k < tree.childCount(node); ++k) {
      const int32_t child = tree.childrenOf(node)[k];
      amplitude[child] = amplitude[i] * 0.5 * std::exp(1.2 * (uniformAt(seed, child) - 0.5));
    }
  }
  Eigen::MatrixXd c(n, channels);
  for (int ch = 0; ch < channels; ++ch)
    for (Eigen::Index i = 0; i < n; ++i) {
      const uint64_t k = static_cast<uint64_t>(ch * n + i);
      const double laplace = -std::log(1.0 - uniformAt(seed + 1, k));
      const double sign = uniformAt(seed + 2, k) < 0.5 ? -1.0 : 1.0;
      c(i, ch) = sign * amplitude[i] * std::ldexp(laplace, -ch);
    }
  return c;
}

}  // namespace surfelwave::coding_test
