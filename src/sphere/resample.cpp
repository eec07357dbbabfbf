// The Franke–Nielson modified quadratic Shepard interpolant (Franke & Nielson 1980, with Renka's
// local radii from QSHEP2D, TOMS 660) as ALGORITHMS.md §3.1 defines it, run on the unit sphere as
// §3.2 recommends (chord distances, a gnomonic chart at every node, one fit for all channels,
// coverage fallback) and, with the identity chart, in the plane.
//
// Choices the references leave open:
// - Radii. R_k (weights) is the distance to node k's NW-th nearest other node; ρ_k (the fit's row
//   weights ω_i = (ρ_k − d_ik)_+ / (ρ_k d_ik)) is 1.1 × the distance to its NQ-th nearest, so every
//   one of the NQ fit nodes counts. On the sphere ρ_k is capped at the chord 1 (60°), beyond which
//   the gnomonic chart distorts; this only bites on sets of a few dozen nodes.
// - Conditioning. The fit solves the 5 × 5 normal equations of the column-scaled (1/av, 1/av²,
//   av the RMS chart distance of the fit nodes), row-weighted system by Cholesky: its factor is the
//   R of a QR of the same system, so Renka's test (min |R_ii| · ρ_k < 0.01; the rows carry the
//   factor ρ_k here) applies unchanged. An ill-conditioned fit is damped by Marquardt rows
//   0.2 · I on the quadratic terms and then, if a linear pivot is still small (nodes on a line),
//   by a row 0.2 on that linear term alone, so that data linear along the line is still
//   reproduced; such nodes are counted. No nodes are added instead.
// - Which W_k are summed. Every node whose ball |v − y_k| < R_k holds the target, found exactly by
//   a bounding-box hierarchy over those balls (a box holds the union of its nodes' balls, so a
//   query only descends where some ball can hold the target). Unlike a k-nearest or a max-R_k
//   radius query, this neither misses the large balls of sparse regions next to dense ones nor
//   pays for them everywhere. Contributions are summed in increasing node index.
// - Far from a node. Where the gnomonic chart is extreme (v · y_k < 1/2, possible only in the
//   coverage fallback or with very sparse nodes) the chart point is moved along its ray to
//   tan 60°, which keeps Q_k continuous and finite everywhere but at the antipode (Q_k = f_k).
// - Overshoot (a deliberate departure). A nodal quadratic fitted on a strongly anisotropic or
//   damped neighbourhood can swing far outside its data a little way off the fit nodes; on mapped
//   scans this threw grid vertices several bounding-box diagonals away. Each Q_k − f_k (a vector
//   over the channels) is therefore scaled down to at most kOvershoot × the largest ‖f_i − f_k‖
//   of its fit nodes. Smooth data stay well within that bound inside R_k, so exactness is kept.
// - Geometry gate (optional, a departure): see ResampleOptions::geometry_gate. The anchor of a
//   target is the node nearest to it on the sphere among the candidates.
// - Coverage fallback. A target outside every ball (a hole of the map) takes the Shepard mean of
//   the nodal values f_k alone: extrapolating the quadratics that far invents surface.
// - Coincident nodes. A node within 1e-12 of a lower-indexed node is dropped (counted in the
//   report): the interpolant is that of the remaining set.
//
// Work and memory: the fits run in the order of the ball hierarchy's leaves (spatially coherent,
// so the k-d tree and the value reads stay in cache), and the chart, radius and coefficient block
// of every node are stored in that order. Each thread keeps its own buffers, sized once. Every
// output row (and every nodal fit) depends only on the inputs, and the trees are built the same
// way whatever the thread count (ties in the median split broken by index), so the result is
// bit-identical for any number of threads. Cost on the Igea size (134k nodes, 164k targets,
// 6 channels), measured as CPU time on one core: about 0.75 s, of which 0.1 s builds the trees,
// 0.45 s fits (0.19 s of it the k-nearest queries) and 0.25 s evaluates; the targets are visited
// along a Morton curve, so their order does not matter. 1.3M nodes onto 655k targets: 8–9 s
// of CPU, 0.8 GB peak.
#include "sphere/resample.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <limits>
#include <memory>
#include <numeric>
#include <optional>
#include <string>
#include <utility>

#include "util/knn.h"
#include "util/sphere_math.h"

namespace surfelwave {
namespace {

constexpr double kCoincident = 1e-12;     // a target this close to a node takes its values
constexpr double kUnitTolerance = 1e-6;   // | |x| − 1 | allowed for nodes and targets on the sphere
constexpr double kFitRadiusFactor = 1.1;  // ρ_k / (distance to the NQ-th nearest node)
constexpr double kIllConditioned = 0.01;  // Renka's bound on min |R_ii| · ρ_k
constexpr double kDamping = 0.2;          // Marquardt rows σ · I in the scaled unknowns
constexpr double kFallbackFactor = 1.1;
constexpr double kOvershoot = 4.0;        // ‖Q_k − f_k‖ ≤ kOvershoot × max ‖f_i − f_k‖ over the fit nodes   // fallback radius / (distance to the NW-th nearest node)
constexpr std::size_t kLeafSize = 8;      // balls per leaf of the influence hierarchy
constexpr int kTerms = 5;                 // u, v, u², uv, v²: the coefficients a1..a5 of Q_k − f_k

// ---- Charts: the local coordinates (u, v) of a point p at node y ----

struct PlaneChart {
  static constexpr double kMaxFitRadius = std::numeric_limits<double>::infinity();
  explicit PlaneChart(const Eigen::Vector3d& y) : y_(y) {}
  void coords(const Eigen::Vector3d& p, double& u, double& v) const {
    u = p.x() - y_.x();
    v = p.y() - y_.y();
  }
  Eigen::Vector3d y_;
};

// Gnomonic: p / (p · y) − y in the basis tangentBasis(y); beyond 60° clamped to the ray's point at
// tan 60° (see the file comment).
struct GnomonicChart {
  static constexpr double kMaxFitRadius = 1.0;  // the chord of 60°
  explicit GnomonicChart(const Eigen::Vector3d& y) : y_(y) { tangentBasis(y, e1_, e2_); }
  void coords(const Eigen::Vector3d& p, double& u, double& v) const {
    const double c = p.dot(y_);
    const Eigen::Vector3d t = p - c * y_;
    double scale;
    if (c >= 0.5) {
      scale = 1.0 / c;
    } else {
      const double s = t.norm();
      if (s == 0.0) {
        u = v = 0.0;
        return;
      }
      scale = std::sqrt(3.0) / s;
    }
    u = scale * t.dot(e1_);
    v = scale * t.dot(e2_);
  }
  Eigen::Vector3d y_, e1_, e2_;
};

// ---- The balls |x − y_k| < R_k, in a bounding-box hierarchy ----

// A binary tree over the nodes, split at the median of the longest axis, in implicit layout
// (children of box i are 2i + 1 and 2i + 2; a box of at most kLeafSize nodes is a leaf), so the
// build can run in parallel and still give the same tree. Nodes are numbered by `slot`, their
// position in the tree; everything the evaluation reads per node is stored in slot order, so the
// nodes of one leaf are neighbours in memory. The boxes are sized for the balls once the radii are
// known (setRadii), each holding the union of its nodes' balls.
class InfluenceTree {
 public:
  explicit InfluenceTree(const std::vector<Eigen::Vector3d>& centres) {
    const auto n = static_cast<uint32_t>(centres.size());
    std::size_t count = 1;
    for (std::size_t size = n; size > kLeafSize; size = (size + 1) / 2) count = 2 * count + 1;
    boxes_.resize(count);
    // The split moves (position, node) records rather than indices, which keeps it in cache.
    items_.resize(n);
    for (uint32_t k = 0; k < n; ++k) items_[k] = Item{centres[k], k};
#pragma omp parallel
#pragma omp single
    split(0, 0, n);
    order_.resize(n);
    slot_.resize(n);
    sorted_.resize(n);
    for (uint32_t s = 0; s < n; ++s) {
      order_[s] = items_[s].node;
      slot_[items_[s].node] = s;
      sorted_[s] = items_[s].p;
    }
    items_ = {};
  }

  std::size_t size() const { return order_.size(); }
  uint32_t node(uint32_t slot) const { return order_[slot]; }
  uint32_t slot(uint32_t node) const { return slot_[node]; }
  // The node positions in slot order (for a k-d tree whose indices are then slots).
  const std::vector<Eigen::Vector3d>& positions() const { return sorted_; }

  // radii: per slot. Sizes every box for the balls.
  void setRadii(const std::vector<double>& radii) {
    balls_.resize(order_.size());
    for (std::size_t s = 0; s < order_.size(); ++s) {
      const Eigen::Vector3d& y = sorted_[s];
      balls_[s] = Ball{y.x(), y.y(), y.z(), radii[s]};
    }
    for (std::size_t i = boxes_.size(); i-- > 0;) {
      Box& box = boxes_[i];
      if (box.end == 0) continue;  // unused entry of the implicit layout
      for (int a = 0; a < 3; ++a) {
        box.lo[a] = std::numeric_limits<double>::infinity();
        box.hi[a] = -std::numeric_limits<double>::infinity();
      }
      if (isLeaf(box)) {
        for (uint32_t s = box.begin; s < box.end; ++s) {
          const Ball& b = balls_[s];
          const double y[3] = {b.x, b.y, b.z};
          for (int a = 0; a < 3; ++a) {
            // Widened by 1e-12 (|y| + r): then |q_a − y_a| ≤ r (1 + 4ε), which the leaf test's
            // rounding allows, still lands inside the box.
            const double margin = 1e-12 * (std::abs(y[a]) + b.r);
            box.lo[a] = std::min(box.lo[a], y[a] - b.r - margin);
            box.hi[a] = std::max(box.hi[a], y[a] + b.r + margin);
          }
        }
      } else {
        for (const std::size_t c : {2 * i + 1, 2 * i + 2})
          for (int a = 0; a < 3; ++a) {
            box.lo[a] = std::min(box.lo[a], boxes_[c].lo[a]);
            box.hi[a] = std::max(box.hi[a], boxes_[c].hi[a]);
          }
      }
    }
  }

  // Calls visit(slot, d²) for every ball with |q − y| < R, in a fixed order.
  template <class Visit>
  void forEachContaining(const Eigen::Vector3d& q, Visit&& visit) const {
    uint32_t stack[72];  // depth ≤ ⌈log2 N⌉ + 1 pending boxes
    int top = 0;
    stack[top++] = 0;
    while (top > 0) {
      const uint32_t i = stack[--top];
      const Box& box = boxes_[i];
      if (q.x() < box.lo[0] || q.x() > box.hi[0] || q.y() < box.lo[1] || q.y() > box.hi[1] || q.z() < box.lo[2] ||
          q.z() > box.hi[2])
        continue;
      if (isLeaf(box)) {
        for (uint32_t s = box.begin; s < box.end; ++s) {
          const Ball& b = balls_[s];
          const double dx = q.x() - b.x, dy = q.y() - b.y, dz = q.z() - b.z;
          const double d2 = dx * dx + dy * dy + dz * dz;
          if (d2 < b.r * b.r) visit(s, d2);
        }
      } else {
        stack[top++] = 2 * i + 2;
        stack[top++] = 2 * i + 1;
      }
    }
  }

 private:
  struct Box {
    double lo[3] = {0, 0, 0}, hi[3] = {0, 0, 0};  // bounds of the union of the balls (slightly widened)
    uint32_t begin = 0, end = 0;                  // slots; end = 0 marks an unused entry
  };
  struct Ball {
    double x, y, z, r;
  };
  static bool isLeaf(const Box& box) { return box.end - box.begin <= kLeafSize; }

  struct Item {
    Eigen::Vector3d p;
    uint32_t node;
  };

  // Builds box i over items_[begin, end). Tasks share the members through `this` (a reference
  // argument would be copied into every task).
  void split(std::size_t i, uint32_t begin, uint32_t end) {
    boxes_[i].begin = begin;
    boxes_[i].end = end;
    if (end - begin <= kLeafSize) return;
    double lo[3], hi[3];
    for (int a = 0; a < 3; ++a) {
      lo[a] = std::numeric_limits<double>::infinity();
      hi[a] = -std::numeric_limits<double>::infinity();
    }
    for (uint32_t s = begin; s < end; ++s)
      for (int a = 0; a < 3; ++a) {
        lo[a] = std::min(lo[a], items_[s].p[a]);
        hi[a] = std::max(hi[a], items_[s].p[a]);
      }
    int axis = 0;
    for (int a = 1; a < 3; ++a)
      if (hi[a] - lo[a] > hi[axis] - lo[axis]) axis = a;
    const uint32_t mid = begin + (end - begin + 1) / 2;
    std::nth_element(items_.begin() + begin, items_.begin() + mid, items_.begin() + end,
                     [axis](const Item& p, const Item& q) {
                       const double a = p.p[axis], b = q.p[axis];
                       return a < b || (a == b && p.node < q.node);
                     });
    // Subtrees of more than kTaskMin nodes are built as separate tasks; the layout is the same.
    constexpr uint32_t kTaskMin = 1u << 15;
#pragma omp task if (mid - begin > kTaskMin)
    split(2 * i + 1, begin, mid);
#pragma omp task if (end - mid > kTaskMin)
    split(2 * i + 2, mid, end);
#pragma omp taskwait
  }

  std::vector<Item> items_;  // during the build only
  std::vector<Box> boxes_;
  std::vector<uint32_t> order_;          // slot → node
  std::vector<uint32_t> slot_;           // node → slot
  std::vector<Eigen::Vector3d> sorted_;  // per slot
  std::vector<Ball> balls_;               // per slot
};

// ---- Target order ----

// The indices of `points` sorted along a Morton (Z-order) curve of their bounding box, so that
// consecutive targets touch the same nodes. Only the order of work depends on it, not a result.
std::vector<uint32_t> spatialOrder(const std::vector<Eigen::Vector3d>& points) {
  Eigen::Vector3d lo = Eigen::Vector3d::Constant(std::numeric_limits<double>::infinity()), hi = -lo;
  for (const Eigen::Vector3d& p : points) {
    lo = lo.cwiseMin(p);
    hi = hi.cwiseMax(p);
  }
  constexpr double kCells = (1u << 21) - 1;
  std::vector<std::pair<uint64_t, uint32_t>> keys(points.size());
#pragma omp parallel for schedule(static)
  for (std::size_t i = 0; i < points.size(); ++i) {
    uint64_t code = 0;
    for (int a = 0; a < 3; ++a) {
      const double extent = hi[a] - lo[a];
      const auto cell = static_cast<uint64_t>(extent > 0.0 ? (points[i][a] - lo[a]) / extent * kCells : 0.0);
      for (int bit = 0; bit < 21; ++bit) code |= ((cell >> bit) & 1u) << (3 * bit + a);
    }
    keys[i] = {code, static_cast<uint32_t>(i)};
  }
  std::sort(keys.begin(), keys.end());
  std::vector<uint32_t> order(points.size());
  for (std::size_t i = 0; i < points.size(); ++i) order[i] = keys[i].second;
  return order;
}

// ---- The 5 × 5 normal equations ----

using Mat5 = Eigen::Matrix<double, 5, 5>;

// Cholesky M = L Lᵀ (L in the lower triangle of `l`). Returns the first column whose pivot L_jj
// is below kIllConditioned (then `l` is valid only left of it), or 5 when all pass. L_jj equals
// |R_jj| of a QR of the weighted design, the quantity of Renka's test.
int cholesky5(const Mat5& m, Mat5& l) {
  for (int j = 0; j < 5; ++j) {
    double pivot = m(j, j);
    for (int k = 0; k < j; ++k) pivot -= l(j, k) * l(j, k);
    if (!(pivot >= kIllConditioned * kIllConditioned)) return j;
    l(j, j) = std::sqrt(pivot);
    for (int i = j + 1; i < 5; ++i) {
      double sum = m(i, j);
      for (int k = 0; k < j; ++k) sum -= l(i, k) * l(j, k);
      l(i, j) = sum / l(j, j);
    }
  }
  return 5;
}

// Solves L Lᵀ x = b for `channels` right-hand sides at once (b, x: 5 × channels, row-major).
// Each column sees the same operations as it would alone.
void solve5(const Mat5& l, std::size_t channels, const double* b, double* x) {
  for (int i = 0; i < 5; ++i)
    for (std::size_t c = 0; c < channels; ++c) {
      double sum = b[i * channels + c];
      for (int k = 0; k < i; ++k) sum -= l(i, k) * x[k * channels + c];
      x[i * channels + c] = sum / l(i, i);
    }
  for (int i = 4; i >= 0; --i)
    for (std::size_t c = 0; c < channels; ++c) {
      double sum = x[i * channels + c];
      for (int k = i + 1; k < 5; ++k) sum -= l(k, i) * x[k * channels + c];
      x[i * channels + c] = sum / l(i, i);
    }
}

// ---- The shared core ----

Status invalid(const char* who, const std::string& what) {
  return Status(ErrorCode::kInvalidArgument, std::string(who) + ": " + what);
}

// points: N nodes (3-D; the plane lifted to z = 0), targets: M points. Inputs already checked.
template <class Chart>
Result<Eigen::MatrixXd> interpolate(const char* who, const std::vector<Eigen::Vector3d>& points,
                                    const Eigen::MatrixXd& values, const std::vector<Eigen::Vector3d>& targets,
                                    const ResampleOptions& options, ResampleReport* report) {
  const auto start = std::chrono::steady_clock::now();
  const std::size_t n = points.size(), m = targets.size();
  const auto channels = static_cast<std::size_t>(values.cols());
  const auto nq = static_cast<std::size_t>(options.nodal_neighbours);
  const auto nw = static_cast<std::size_t>(options.weight_neighbours);
  ResampleReport rep;
  rep.targets = m;

  // 1. The hierarchy's node order (slots) and a k-d tree over the nodes in that order, so that
  // its indices are slots. Nodes that coincide with a lower-indexed node are dropped, and the two
  // rebuilt without them.
  std::optional<InfluenceTree> balls;
  std::optional<PointKdTree> tree;
  balls.emplace(points);
  tree.emplace(balls->positions());
  std::vector<uint8_t> dropped(n, 0);
  std::size_t dropped_count = 0;
#pragma omp parallel reduction(+ : dropped_count)
  {
    std::vector<std::pair<uint32_t, double>> near;
#pragma omp for schedule(dynamic, 1024)
    for (std::size_t s = 0; s < n; ++s) {
      const uint32_t k = balls->node(static_cast<uint32_t>(s));
      tree->radius(balls->positions()[s], kCoincident, near);
      for (const auto& hit : near)
        if (balls->node(hit.first) < k) {
          dropped[k] = 1;
          ++dropped_count;
          break;
        }
    }
  }
  rep.coincident_nodes = dropped_count;
  std::vector<Eigen::Vector3d> compact;
  std::vector<uint32_t> original;  // kept node → input index (increasing)
  if (dropped_count > 0) {
    for (std::size_t k = 0; k < n; ++k)
      if (!dropped[k]) {
        compact.push_back(points[k]);
        original.push_back(static_cast<uint32_t>(k));
      }
    if (compact.size() < nq + 1)
      return invalid(who, std::to_string(compact.size()) + " distinct nodes (of " + std::to_string(n) +
                              "), fewer than NQ + 1 = " + std::to_string(nq + 1));
    tree.reset();
    balls.emplace(compact);
    tree.emplace(balls->positions());
  }
  const std::vector<Eigen::Vector3d>& nodes = balls->positions();  // per slot
  const std::size_t kept = nodes.size();

  // The values in slot order, one row of C per node (read in input order, which streams).
  std::unique_ptr<double[]> f(new double[kept * channels]);
#pragma omp parallel for schedule(static)
  for (std::size_t k = 0; k < kept; ++k) {
    const auto row = static_cast<Eigen::Index>(dropped_count > 0 ? original[k] : k);
    double* fs = &f[balls->slot(static_cast<uint32_t>(k)) * channels];
    for (std::size_t c = 0; c < channels; ++c) fs[c] = values(row, static_cast<Eigen::Index>(c));
  }

  // The geometry gate: per slot the squared 3-D reach within which other nodes count.
  const bool gated = options.geometry_gate > 0.0 && channels >= 3;
  std::vector<Eigen::Vector3d> position;
  std::vector<double> reach2;
  if (gated) {
    position.resize(kept);
    for (std::size_t k = 0; k < kept; ++k) position[k] = {f[k * channels], f[k * channels + 1], f[k * channels + 2]};
    const PointKdTree space(position);
    reach2.resize(kept);
    constexpr std::size_t kSpacingNeighbour = 6;
#pragma omp parallel
    {
      uint32_t idx[kSpacingNeighbour + 1];
      double d2[kSpacingNeighbour + 1];
#pragma omp for schedule(static)
      for (std::size_t k = 0; k < kept; ++k) {
        const std::size_t found = space.knn(position[k], std::min(kept, kSpacingNeighbour + 1), idx, d2);
        reach2[k] = options.geometry_gate * options.geometry_gate * d2[found - 1];
      }
    }
  }
  auto consistent = [&](uint32_t anchor, uint32_t other) {
    return !gated || (position[other] - position[anchor]).squaredNorm() <= reach2[anchor];
  };

  // 2. Nodal fits, in slot order: per slot the chart, R_k, and a kTerms × C block of a1..a5 (in
  // the chart's units).
  std::vector<Chart> charts(kept, Chart(nodes[0]));
#pragma omp parallel for schedule(static)
  for (std::size_t s = 0; s < kept; ++s) charts[s] = Chart(nodes[s]);
  std::vector<double> radius(kept);
  const std::size_t block_size = kTerms * channels;
  std::unique_ptr<double[]> coef(new double[kept * block_size]);
  std::vector<double> limit(kept);  // the overshoot bound on ‖Q_k − f_k‖², per slot
  std::size_t ill = 0;
  const std::size_t query = std::min(kept, std::max(nq, nw) + 1);
#pragma omp parallel reduction(+ : ill)
  {
    std::vector<uint32_t> idx(query);
    std::vector<double> d2(query);
    std::vector<double> us(nq), vs(nq), ws(nq);
    std::vector<double> rhs(5 * channels), solution(5 * channels);
#pragma omp for schedule(dynamic, 256)
    for (std::size_t s = 0; s < kept; ++s) {
      const std::size_t found = tree->knn(nodes[s], query, idx.data(), d2.data());
      // The neighbours other than s, nearest first (s itself is the only one at distance 0).
      std::size_t others = 0;
      for (std::size_t t = 0; t < found; ++t)
        if (idx[t] != s) {
          idx[others] = idx[t];
          d2[others] = d2[t];
          ++others;
        }
      radius[s] = std::sqrt(d2[std::min(nw, others) - 1]);
      const double rho = std::min(kFitRadiusFactor * std::sqrt(d2[nq - 1]), Chart::kMaxFitRadius);

      double sum_sq = 0.0;
      std::size_t used = 0;
      for (std::size_t t = 0; t < nq; ++t) {
        const double d = std::sqrt(d2[t]);
        ws[t] = d < rho && consistent(uint32_t(s), idx[t]) ? rho / d - 1.0 : 0.0;  // ρ_k · ω_i
        charts[s].coords(nodes[idx[t]], us[t], vs[t]);
        if (ws[t] > 0.0) {
          sum_sq += us[t] * us[t] + vs[t] * vs[t];
          ++used;
        }
      }
      const double av = used > 0 && sum_sq > 0.0 ? std::sqrt(sum_sq / static_cast<double>(used)) : 1.0;

      const double* fk = &f[s * channels];
      double spread = 0.0;
      Mat5 normal = Mat5::Zero();
      std::fill(rhs.begin(), rhs.end(), 0.0);
      for (std::size_t t = 0; t < nq; ++t) {
        if (ws[t] == 0.0) continue;
        double step = 0.0;
        for (std::size_t c = 0; c < channels; ++c) step += (f[idx[t] * channels + c] - fk[c]) * (f[idx[t] * channels + c] - fk[c]);
        spread = std::max(spread, step);
        const double u = us[t] / av, v = vs[t] / av, w = ws[t];
        const double a[5] = {w * u, w * v, w * u * u, w * u * v, w * v * v};
        for (int r = 0; r < 5; ++r)
          for (int c = 0; c <= r; ++c) normal(r, c) += a[r] * a[c];
        const double* fi = &f[idx[t] * channels];
        for (std::size_t c = 0; c < channels; ++c) {
          const double b = w * (fi[c] - fk[c]);
          for (int r = 0; r < 5; ++r) rhs[r * channels + c] += a[r] * b;
        }
      }
      // Renka's test on the Cholesky factor; damp the quadratic terms, then any linear term whose
      // pivot is still small (nodes on a line), each by σ² on its diagonal.
      Mat5 factor;
      int weak = cholesky5(normal, factor);
      if (weak < 5) {
        ++ill;
        for (int j = 2; j < 5; ++j) normal(j, j) += kDamping * kDamping;
        for (int round = 0; round < 10 && (weak = cholesky5(normal, factor)) < 5; ++round)
          normal(weak, weak) += kDamping * kDamping;  // each round lifts pivot `weak` by σ² ≥ the bound
      }
      solve5(factor, channels, rhs.data(), solution.data());
      limit[s] = kOvershoot * kOvershoot * spread;
      const double scale[5] = {1.0 / av, 1.0 / av, 1.0 / (av * av), 1.0 / (av * av), 1.0 / (av * av)};
      double* block = &coef[s * block_size];
      for (int j = 0; j < kTerms; ++j)
        for (std::size_t c = 0; c < channels; ++c) block[j * channels + c] = solution[j * channels + c] * scale[j];
    }
  }
  rep.ill_conditioned_nodes = ill;

  // 3. Evaluation: Σ W_k Q_k / Σ W_k over the balls holding the target, in increasing node index.
  balls->setRadii(radius);
  const std::vector<uint32_t> target_order = spatialOrder(targets);
  Eigen::MatrixXd out(static_cast<Eigen::Index>(m), static_cast<Eigen::Index>(channels));
  const std::size_t fallback_count = std::min(nw, kept);
  std::size_t fallback = 0;
  struct Candidate {
    uint32_t node, slot;
    double d2;
    bool operator<(const Candidate& other) const { return node < other.node; }
  };
#pragma omp parallel reduction(+ : fallback)
  {
    std::vector<Candidate> candidates;
    candidates.reserve(4 * nw + 16);
    std::vector<uint32_t> idx(fallback_count);
    std::vector<double> d2(fallback_count);
    std::vector<double> acc(channels), delta_buffer(channels);
#pragma omp for schedule(dynamic, 256)
    for (std::size_t i = 0; i < m; ++i) {
      const std::size_t t = target_order[i];
      const Eigen::Vector3d& q = targets[t];
      const auto row = static_cast<Eigen::Index>(t);
      candidates.clear();
      balls->forEachContaining(q, [&](uint32_t s, double dist2) { candidates.push_back({balls->node(s), s, dist2}); });
      std::sort(candidates.begin(), candidates.end());

      // fallback: the nodal constants only, with one common radius.
      auto accumulate = [&](bool fallback_mode, double common) {
        double sum_w = 0.0;
        std::fill(acc.begin(), acc.end(), 0.0);
        uint32_t anchor = 0;
        double anchor_d2 = std::numeric_limits<double>::infinity();
        for (const Candidate& cand : candidates)
          if (cand.d2 < anchor_d2) {
            anchor_d2 = cand.d2;
            anchor = cand.slot;
          }
        for (const Candidate& cand : candidates) {
          if (!consistent(anchor, cand.slot)) continue;
          const double d = std::sqrt(cand.d2);
          const double r = fallback_mode ? common : radius[cand.slot];
          double w = (r - d) / (r * d);
          if (!(w > 0.0)) continue;
          w *= w;
          const double* fk = &f[cand.slot * channels];
          sum_w += w;
          if (fallback_mode) {
            for (std::size_t c = 0; c < channels; ++c) acc[c] += w * fk[c];
            continue;
          }
          double u, v;
          charts[cand.slot].coords(q, u, v);
          const double basis[kTerms] = {u, v, u * u, u * v, v * v};
          const double* block = &coef[cand.slot * block_size];
          double norm2 = 0.0;
          for (std::size_t c = 0; c < channels; ++c) {
            double delta = 0.0;
            for (int j = 0; j < kTerms; ++j) delta += basis[j] * block[j * channels + c];
            delta_buffer[c] = delta;
            norm2 += delta * delta;
          }
          const double shrink = norm2 > limit[cand.slot] ? std::sqrt(limit[cand.slot] / norm2) : 1.0;
          for (std::size_t c = 0; c < channels; ++c) acc[c] += w * (fk[c] + shrink * delta_buffer[c]);
        }
        return sum_w;
      };

      bool hit = false;
      for (const Candidate& cand : candidates)
        if (cand.d2 < kCoincident * kCoincident) {
          const double* fk = &f[cand.slot * channels];
          for (std::size_t c = 0; c < channels; ++c) out(row, static_cast<Eigen::Index>(c)) = fk[c];
          hit = true;
          break;
        }
      if (hit) continue;

      double sum_w = accumulate(false, 0.0);
      if (!(sum_w > 0.0)) {
        // Coverage fallback: the NW nearest nodes with one radius 1.1 × the NW-th distance.
        ++fallback;
        const std::size_t found = tree->knn(q, fallback_count, idx.data(), d2.data());
        candidates.clear();
        for (std::size_t i = 0; i < found; ++i) candidates.push_back({balls->node(idx[i]), idx[i], d2[i]});
        std::sort(candidates.begin(), candidates.end());
        sum_w = accumulate(true, kFallbackFactor * std::sqrt(d2[found - 1]));
      }
      for (std::size_t c = 0; c < channels; ++c) out(row, static_cast<Eigen::Index>(c)) = acc[c] / sum_w;
    }
  }
  rep.fallback_targets = fallback;
  rep.ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count();
  if (report) *report = rep;
  return out;
}

// Checks shared by both entry points (sizes, options, finite values).
Status checkCommon(const char* who, std::size_t nodes, const Eigen::MatrixXd& values, const ResampleOptions& options) {
  if (options.nodal_neighbours < 5)
    return invalid(who, "nodal_neighbours = " + std::to_string(options.nodal_neighbours) + ", at least 5 needed");
  if (options.weight_neighbours < 1)
    return invalid(who, "weight_neighbours = " + std::to_string(options.weight_neighbours) + ", at least 1 needed");
  if (nodes < static_cast<std::size_t>(options.nodal_neighbours) + 1)
    return invalid(who, std::to_string(nodes) + " nodes, fewer than NQ + 1 = " +
                            std::to_string(options.nodal_neighbours + 1));
  if (nodes >= std::numeric_limits<uint32_t>::max())
    return invalid(who, std::to_string(nodes) + " nodes, more than 32-bit indices can number");
  if (static_cast<std::size_t>(values.rows()) != nodes)
    return invalid(who, "values has " + std::to_string(values.rows()) + " rows for " + std::to_string(nodes) + " nodes");
  if (values.cols() == 0) return invalid(who, "values has no channels");
  for (Eigen::Index c = 0; c < values.cols(); ++c)
    for (Eigen::Index r = 0; r < values.rows(); ++r)
      if (!std::isfinite(values(r, c)))
        return invalid(who, "value (" + std::to_string(r) + ", " + std::to_string(c) + ") is not finite");
  return Status::okStatus();
}

template <class Point>
Status checkPoints(const char* who, const char* name, const std::vector<Point>& points, bool unit) {
  for (std::size_t i = 0; i < points.size(); ++i) {
    if (!points[i].allFinite()) return invalid(who, std::string(name) + " " + std::to_string(i) + " is not finite");
    if (unit && std::abs(points[i].norm() - 1.0) > kUnitTolerance)
      return invalid(who, std::string(name) + " " + std::to_string(i) + " is not a unit vector (|x| = " +
                              std::to_string(points[i].norm()) + ")");
  }
  return Status::okStatus();
}

}  // namespace

Result<Eigen::MatrixXd> resampleOnSphere(const std::vector<Eigen::Vector3d>& nodes, const Eigen::MatrixXd& values,
                                         const std::vector<Eigen::Vector3d>& targets, const ResampleOptions& options,
                                         ResampleReport* report) {
  constexpr const char* kWho = "resampleOnSphere";
  if (Status s = checkCommon(kWho, nodes.size(), values, options); !s.ok()) return s;
  if (Status s = checkPoints(kWho, "node", nodes, true); !s.ok()) return s;
  if (Status s = checkPoints(kWho, "target", targets, true); !s.ok()) return s;
  return interpolate<GnomonicChart>(kWho, nodes, values, targets, options, report);
}

Result<Eigen::MatrixXd> frankeNielsonPlanar(const std::vector<Eigen::Vector2d>& nodes, const Eigen::MatrixXd& values,
                                            const std::vector<Eigen::Vector2d>& targets, const ResampleOptions& options,
                                            ResampleReport* report) {
  constexpr const char* kWho = "frankeNielsonPlanar";
  if (Status s = checkCommon(kWho, nodes.size(), values, options); !s.ok()) return s;
  if (Status s = checkPoints(kWho, "node", nodes, false); !s.ok()) return s;
  if (Status s = checkPoints(kWho, "target", targets, false); !s.ok()) return s;
  auto lift = [](const std::vector<Eigen::Vector2d>& p) {
    std::vector<Eigen::Vector3d> q(p.size());
    for (std::size_t i = 0; i < p.size(); ++i) q[i] = Eigen::Vector3d(p[i].x(), p[i].y(), 0.0);
    return q;
  };
  return interpolate<PlaneChart>(kWho, lift(nodes), values, lift(targets), options, report);
}

}  // namespace surfelwave
