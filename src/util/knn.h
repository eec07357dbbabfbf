// Internal: a k-d tree over 3-D points (nanoflann), shared by the stages that need neighbours.
// After the build the points are copied in the tree's leaf order, so that a search reads each
// leaf's points from consecutive memory instead of gathering them from the caller's order (a
// decoded grid lists its vertices coarse level first, scattered over the surface): at 1.28M
// points most of a nearest-neighbour query's time was cache misses. The tree, the order of its
// visits and every distance are those of a tree over the caller's array, so results do not
// change (ties included); indices are the caller's.
#pragma once

#include <Eigen/Core>
#include <nanoflann.hpp>
#include <cstdint>
#include <utility>
#include <vector>

namespace surfelwave {

class PointKdTree {
 public:
  // Builds the tree over `points` and keeps its own copy of them: `points` may change or go after.
  explicit PointKdTree(const std::vector<Eigen::Vector3d>& points)
      : adaptor_{&points}, index_(3, adaptor_, nanoflann::KDTreeSingleIndexAdaptorParams(16)) {
    original_ = index_.vAcc;
    leaf_ordered_.resize(original_.size());
    for (std::size_t k = 0; k < original_.size(); ++k) {
      leaf_ordered_[k] = points[original_[k]];
      index_.vAcc[k] = static_cast<uint32_t>(k);
    }
    adaptor_.points = &leaf_ordered_;
  }
  PointKdTree(const PointKdTree&) = delete;
  PointKdTree& operator=(const PointKdTree&) = delete;

  std::size_t size() const { return leaf_ordered_.size(); }

  // The k nearest points to q (including q itself when it is a data point), nearest first.
  // Writes min(k, size()) entries; returns that count. Distances are squared.
  std::size_t knn(const Eigen::Vector3d& q, std::size_t k, uint32_t* indices, double* dist2) const {
    nanoflann::KNNResultSet<double, uint32_t> result(k);
    result.init(indices, dist2);
    index_.findNeighbors(result, q.data(), nanoflann::SearchParams());
    const std::size_t found = result.size();
    for (std::size_t i = 0; i < found; ++i) indices[i] = original_[indices[i]];
    return found;
  }

  // The nearest point to q (knn(q, 1)) when its squared distance is known to be at most `bound2`,
  // e.g. from the answer to a nearby query: the search starts with that radius and prunes more, and
  // the answer is knn's, ties included (it skips only subtrees whose points are all farther than
  // the bound, and among points at the nearest distance the first one it meets wins, as in knn).
  uint32_t nearestWithin(const Eigen::Vector3d& q, double bound2, double* dist2) const {
    BoundedNearest result{bound2 * (1.0 + 1e-9) + 1e-300};  // strictly above the bound's rounding
    index_.findNeighbors(result, q.data(), nanoflann::SearchParams());
    if (result.index == kNone) {  // the bound was wrong: fall back to the plain search
      uint32_t index = 0;
      knn(q, 1, &index, dist2);
      return index;
    }
    *dist2 = result.worst;
    return original_[result.index];
  }

  // All points within `radius` of q (unsorted). `out` is reused to avoid allocation.
  void radius(const Eigen::Vector3d& q, double radius, std::vector<std::pair<uint32_t, double>>& out) const {
    out.clear();
    nanoflann::SearchParams params;
    params.sorted = false;
    index_.radiusSearch(q.data(), radius * radius, out, params);
    for (auto& hit : out) hit.first = original_[hit.first];
  }

  // A search with a caller-defined nanoflann result set (addPoint / worstDist / full / size,
  // distances squared), e.g. "nearest point that satisfies a predicate".
  template <class ResultSet>
  void search(const Eigen::Vector3d& q, ResultSet& result) const {
    InCallerIndices<ResultSet> remapped{result, original_.data()};
    index_.findNeighbors(remapped, q.data(), nanoflann::SearchParams());
  }

 private:
  static constexpr uint32_t kNone = UINT32_MAX;
  // k = 1 with a starting radius; a point replaces the best only when strictly nearer, as in
  // nanoflann's KNNResultSet.
  struct BoundedNearest {
    double worst;
    uint32_t index = kNone;
    std::size_t size() const { return index == kNone ? 0 : 1; }
    bool full() const { return true; }
    double worstDist() const { return worst; }
    bool addPoint(double dist2, uint32_t i) {
      if (dist2 < worst) {
        worst = dist2;
        index = i;
      }
      return true;
    }
  };
  // A result set that receives the caller's indices.
  template <class ResultSet>
  struct InCallerIndices {
    ResultSet& inner;
    const uint32_t* original;
    std::size_t size() const { return inner.size(); }
    bool full() const { return inner.full(); }
    double worstDist() const { return inner.worstDist(); }
    bool addPoint(double dist2, uint32_t index) { return inner.addPoint(dist2, original[index]); }
  };

  struct Adaptor {
    const std::vector<Eigen::Vector3d>* points;
    std::size_t kdtree_get_point_count() const { return points->size(); }
    double kdtree_get_pt(std::size_t i, std::size_t d) const { return (*points)[i][static_cast<int>(d)]; }
    template <class Box>
    bool kdtree_get_bbox(Box&) const { return false; }
  };
  using Index = nanoflann::KDTreeSingleIndexAdaptor<nanoflann::L2_Simple_Adaptor<double, Adaptor>, Adaptor, 3, uint32_t>;

  Adaptor adaptor_;
  Index index_;
  std::vector<uint32_t> original_;             // leaf-order position k holds the caller's point original_[k]
  std::vector<Eigen::Vector3d> leaf_ordered_;  // the points in leaf order; the adaptor reads these once built
};

}  // namespace surfelwave
