// Internal: a k-d tree over 3-D points (nanoflann), shared by the stages that need neighbours.
#pragma once

#include <Eigen/Core>
#include <nanoflann.hpp>
#include <cstdint>
#include <utility>
#include <vector>

namespace surfelwave {

class PointKdTree {
 public:
  // `points` must outlive the tree and not change while it is used.
  explicit PointKdTree(const std::vector<Eigen::Vector3d>& points)
      : adaptor_{&points}, index_(3, adaptor_, nanoflann::KDTreeSingleIndexAdaptorParams(16)) {
    index_.buildIndex();
  }

  std::size_t size() const { return adaptor_.points->size(); }

  // The k nearest points to q (including q itself when it is a data point), nearest first.
  // Writes min(k, size()) entries; returns that count. Distances are squared.
  std::size_t knn(const Eigen::Vector3d& q, std::size_t k, uint32_t* indices, double* dist2) const {
    nanoflann::KNNResultSet<double, uint32_t> result(k);
    result.init(indices, dist2);
    index_.findNeighbors(result, q.data(), nanoflann::SearchParams());
    return result.size();
  }

  // All points within `radius` of q (unsorted). `out` is reused to avoid allocation.
  void radius(const Eigen::Vector3d& q, double radius, std::vector<std::pair<uint32_t, double>>& out) const {
    out.clear();
    nanoflann::SearchParams params;
    params.sorted = false;
    index_.radiusSearch(q.data(), radius * radius, out, params);
  }

  // A search with a caller-defined nanoflann result set (addPoint / worstDist / full / size,
  // distances squared), e.g. "nearest point that satisfies a predicate".
  template <class ResultSet>
  void search(const Eigen::Vector3d& q, ResultSet& result) const {
    index_.findNeighbors(result, q.data(), nanoflann::SearchParams());
  }

 private:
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
};

}  // namespace surfelwave
