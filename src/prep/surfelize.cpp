// Area-uniform blue-noise sampling of a triangle mesh, and bilinear texture lookup.
// Candidates: triangle by a cumulative area table (binary search), point by the square-root
// barycentric rule (Osada et al. 2002, "Shape distributions"). Thinning: weighted sample
// elimination (Yuksel 2015, "Sample Elimination for Generating Poisson Disk Sample Sets"):
// r_max = sqrt(A / (2 sqrt(3) N)), w_ij = (1 - d_ij / (2 r_max))^8 for d_ij < 2 r_max, the heaviest
// sample eliminated first from a max-heap and its neighbours' weights reduced.
// Departures: distances are Euclidean in 3-D, not geodesic; no weight limiting (d is not clamped
// below at r_min) and no progressive ordering of the survivors, which come out in Morton order.
// Random numbers are counter-based (util/random.h: splitmix64, 53-bit doubles), so candidate i
// depends only on (seed, i) and the output is identical on every platform and thread count.
#include <algorithm>
#include <cmath>
#include <numbers>
#include <string>

#include "surfelwave/prep.h"
#include "util/knn.h"
#include "util/random.h"

namespace surfelwave {
namespace {

constexpr int kWeightExponentHalvings = 3;  // (1 - d / 2r)^(2^3)
constexpr std::size_t kMaxCandidates = 0xFFFFFFF0u;
constexpr std::size_t kBlock = 1 << 14;  // candidates per neighbour-list block

struct SurfacePoint {
  uint32_t triangle;
  double w[3];  // barycentric weights of the triangle's corners
};

class CandidateSampler {
 public:
  CandidateSampler(const Mesh& mesh, const std::vector<double>& cumulative_area, uint64_t seed)
      : mesh_(mesh), cumulative_(cumulative_area), base_(mix64(seed ^ 0x53757266656c697aull)) {
    last_positive_ = static_cast<uint32_t>(cumulative_.size() - 1);
    while (last_positive_ > 0 && cumulative_[last_positive_] == cumulative_[last_positive_ - 1]) --last_positive_;
  }

  SurfacePoint draw(uint64_t i) const {
    const double r0 = uniformAt(base_, 3 * i);
    const double r1 = uniformAt(base_, 3 * i + 1);
    const double r2 = uniformAt(base_, 3 * i + 2);
    const double target = r0 * cumulative_.back();
    auto it = std::upper_bound(cumulative_.begin(), cumulative_.end(), target);
    const uint32_t t = it == cumulative_.end() ? last_positive_ : static_cast<uint32_t>(it - cumulative_.begin());
    const double s = std::sqrt(r1);
    return SurfacePoint{t, {1.0 - s, s * (1.0 - r2), s * r2}};
  }

  Eigen::Vector3d position(const SurfacePoint& p) const {
    const auto& tri = mesh_.triangles[p.triangle];
    const auto& x = mesh_.vertices.position;
    return p.w[0] * x[tri[0]] + p.w[1] * x[tri[1]] + p.w[2] * x[tri[2]];
  }

 private:
  const Mesh& mesh_;
  const std::vector<double>& cumulative_;
  uint64_t base_;
  uint32_t last_positive_;
};

// Indexed 4-ary max-heap of candidates by weight (ties: lower index first); weights only
// decrease. Keys are held inline and the four children of a node fill one 64-byte line, so that
// a level of sifting costs one cache miss: the root sits at slot 3, the children of slot q at
// 4 (q - 2) ... 4 (q - 2) + 3.
class EliminationHeap {
 public:
  explicit EliminationHeap(const std::vector<double>& weight)
      : groups_((weight.size() + kRoot + 3) / 4), slot_(weight.size()), end_(kRoot + weight.size()) {
    for (std::size_t i = 0; i < weight.size(); ++i) at(kRoot + i) = Entry{weight[i], static_cast<uint32_t>(i)};
    for (std::size_t k = end_; k-- > kRoot;) siftDown(k);
  }

  bool contains(uint32_t i) const { return slot_[i] != kGone; }

  uint32_t pop() {
    const uint32_t top = at(kRoot).index;
    slot_[top] = kGone;
    const Entry last = at(--end_);
    if (end_ > kRoot) {
      at(kRoot) = last;
      siftDown(kRoot);
    }
    return top;
  }

  void reduce(uint32_t i, double amount) {
    const std::size_t k = slot_[i];
    at(k).weight -= amount;
    siftDown(k);
  }

 private:
  struct Entry {
    double weight;
    uint32_t index;
  };
  struct alignas(64) Group {
    Entry entry[4];
  };
  static constexpr std::size_t kRoot = 3;
  static constexpr uint32_t kGone = 0xFFFFFFFFu;

  Entry& at(std::size_t k) { return groups_[k >> 2].entry[k & 3]; }
  static bool above(const Entry& a, const Entry& b) {
    return a.weight > b.weight || (a.weight == b.weight && a.index < b.index);
  }

  void siftDown(std::size_t k) {
    const Entry item = at(k);
    while (true) {
      const std::size_t first = 4 * (k - 2);
      if (first >= end_) break;
      std::size_t best = first;
      const std::size_t last = std::min(first + 4, end_);
      for (std::size_t c = first + 1; c < last; ++c)
        if (above(at(c), at(best))) best = c;
      if (!above(at(best), item)) break;
      at(k) = at(best);
      slot_[at(k).index] = static_cast<uint32_t>(k);
      k = best;
    }
    at(k) = item;
    slot_[item.index] = static_cast<uint32_t>(k);
  }

  std::vector<Group> groups_;
  std::vector<uint32_t> slot_;
  std::size_t end_;
};

// Bits of x (10 used) spread to every third bit.
uint32_t spreadBits(uint32_t x) {
  x &= 0x3FFu;
  x = (x | (x << 16)) & 0x030000FFu;
  x = (x | (x << 8)) & 0x0300F00Fu;
  x = (x | (x << 4)) & 0x030C30C3u;
  x = (x | (x << 2)) & 0x09249249u;
  return x;
}

// 30-bit Morton code of p in a 1024^3 grid over [lo, lo + 1 / scale].
uint32_t mortonCode(const Eigen::Vector3d& p, const Eigen::Vector3d& lo, const Eigen::Vector3d& scale) {
  uint32_t c[3];
  for (int a = 0; a < 3; ++a) c[a] = static_cast<uint32_t>(std::clamp((p[a] - lo[a]) * scale[a], 0.0, 1023.0));
  return spreadBits(c[0]) | (spreadBits(c[1]) << 1) | (spreadBits(c[2]) << 2);
}

// Indices sorted by code, ties in index order (LSD radix sort, 3 passes of 10 bits).
std::vector<uint32_t> sortByCode(const std::vector<uint32_t>& code) {
  const std::size_t n = code.size();
  std::vector<uint32_t> order(n), next(n);
  for (std::size_t i = 0; i < n; ++i) order[i] = static_cast<uint32_t>(i);
  std::vector<std::size_t> start(1025);
  for (int shift = 0; shift < 30; shift += 10) {
    std::fill(start.begin(), start.end(), 0);
    for (uint32_t i : order) ++start[((code[i] >> shift) & 0x3FFu) + 1];
    for (std::size_t b = 1; b < start.size(); ++b) start[b] += start[b - 1];
    for (uint32_t i : order) next[start[(code[i] >> shift) & 0x3FFu]++] = i;
    order.swap(next);
  }
  return order;
}

Status checkSurfelizeInput(const Mesh& mesh, const SurfelizeOptions& options) {
  if (options.count == 0) return Status(ErrorCode::kInvalidArgument, "surfelize: count must be at least 1");
  if (!(options.oversampling >= 1.0) || !std::isfinite(options.oversampling))
    return Status(ErrorCode::kInvalidArgument, "surfelize: oversampling must be a finite number >= 1");
  if (static_cast<double>(options.count) * options.oversampling > static_cast<double>(kMaxCandidates))
    return Status(ErrorCode::kInvalidArgument,
                  "surfelize: count * oversampling exceeds " + std::to_string(kMaxCandidates) + " candidates");
  if (!mesh.hasFaces()) return Status(ErrorCode::kInvalidArgument, "surfelize: the mesh has no triangles");
  if (Status s = validateMesh(mesh); !s.ok()) return Status(s.code(), "surfelize: " + s.message());
  return Status();
}

}  // namespace

Eigen::Vector3f sampleTexture(const Image& image, double u, double v) {
  const std::size_t pixels = static_cast<std::size_t>(std::max(image.width, 0)) * std::max(image.height, 0);
  if (image.empty() || image.rgb.size() < 3 * pixels) return Eigen::Vector3f::Zero();
  auto wrap = [](double t) {
    if (!std::isfinite(t)) return 0.0;
    if (t < 0.0 || t > 1.0) t -= std::floor(t);
    return t;
  };
  u = wrap(u);
  v = wrap(v);
  const int w = image.width;
  const int h = image.height;
  const double x = u * w - 0.5;
  const double y = (1.0 - v) * h - 0.5;  // rows run top to bottom, v runs bottom to top
  const double fx = std::floor(x);
  const double fy = std::floor(y);
  const double ax = x - fx;
  const double ay = y - fy;
  const int x0 = std::clamp(static_cast<int>(fx), 0, w - 1);
  const int x1 = std::clamp(static_cast<int>(fx) + 1, 0, w - 1);
  const int y0 = std::clamp(static_cast<int>(fy), 0, h - 1);
  const int y1 = std::clamp(static_cast<int>(fy) + 1, 0, h - 1);
  auto at = [&](int px, int py, int c) {
    return static_cast<double>(image.rgb[3 * (static_cast<std::size_t>(py) * w + px) + c]);
  };
  Eigen::Vector3f out;
  for (int c = 0; c < 3; ++c) {
    const double top = (1.0 - ax) * at(x0, y0, c) + ax * at(x1, y0, c);
    const double bottom = (1.0 - ax) * at(x0, y1, c) + ax * at(x1, y1, c);
    out[c] = static_cast<float>(((1.0 - ay) * top + ay * bottom) / 255.0);
  }
  return out;
}

Result<SurfelSet> surfelize(const Mesh& mesh, const SurfelizeOptions& options) {
  if (Status s = checkSurfelizeInput(mesh, options); !s.ok()) return s;
  const auto& x = mesh.vertices.position;

  std::vector<double> cumulative(mesh.triangles.size());
  double total = 0.0;
  for (std::size_t t = 0; t < mesh.triangles.size(); ++t) {
    const auto& tri = mesh.triangles[t];
    total += 0.5 * (x[tri[1]] - x[tri[0]]).cross(x[tri[2]] - x[tri[0]]).norm();
    cumulative[t] = total;
  }
  if (!(total > 0.0) || !std::isfinite(total))
    return Status(ErrorCode::kInvalidArgument, "surfelize: the mesh's total area is zero or not finite");

  const std::size_t count = options.count;
  const std::size_t candidates =
      std::max(count, static_cast<std::size_t>(std::ceil(static_cast<double>(count) * options.oversampling)));
  const CandidateSampler sampler(mesh, cumulative, options.seed);

  // Candidates in Morton order, so that the k-d tree's leaves and successive queries touch
  // nearby memory; origin[k] is the draw index of candidate k.
  Eigen::Vector3d lo = x[mesh.triangles[0][0]], hi = lo;
  for (const auto& tri : mesh.triangles)
    for (uint32_t v : tri) {
      lo = lo.cwiseMin(x[v]);
      hi = hi.cwiseMax(x[v]);
    }
  const Eigen::Vector3d scale = (1024.0 / (hi - lo).array().max(1e-300)).matrix();
  const auto m = static_cast<std::ptrdiff_t>(candidates);
  std::vector<uint32_t> origin;
  {
    std::vector<uint32_t> code(candidates);
#pragma omp parallel for schedule(static)
    for (std::ptrdiff_t i = 0; i < m; ++i)
      code[i] = mortonCode(sampler.position(sampler.draw(static_cast<uint64_t>(i))), lo, scale);
    origin = sortByCode(code);
  }
  std::vector<Eigen::Vector3d> points(candidates);
#pragma omp parallel for schedule(static)
  for (std::ptrdiff_t k = 0; k < m; ++k) points[k] = sampler.position(sampler.draw(origin[k]));

  std::vector<uint8_t> removed(candidates, 0);
  if (candidates > count) {
    const double r_max = std::sqrt(total / (2.0 * std::sqrt(3.0) * static_cast<double>(count)));
    const double reach = 2.0 * r_max;
    // The same arithmetic for (i, j) and (j, i), so that eliminating a sample takes off exactly
    // what it added to its neighbours.
    auto weightOf = [reach, &points](uint32_t i, uint32_t j) {
      double w = 1.0 - (points[i] - points[j]).norm() / reach;
      if (w <= 0.0) return 0.0;
      for (int k = 0; k < kWeightExponentHalvings; ++k) w *= w;
      return w;
    };
    // Neighbour lists within 2 r_max, kept per block of candidates so that the elimination
    // does not search again: block b holds rows b * kBlock ..., row i ending at row_end[i].
    std::vector<double> weight(candidates, 0.0);
    std::vector<uint32_t> row_end(candidates);
    const std::size_t blocks = (candidates + kBlock - 1) / kBlock;
    // On a plane, pi (2 r_max)^2 * candidates / area, plus a margin for curvature and chance.
    const auto expected_neighbours = static_cast<std::size_t>(
        1.25 * 4.0 * std::numbers::pi / (2.0 * std::sqrt(3.0)) * static_cast<double>(candidates) / count + 4);
    std::vector<std::vector<uint32_t>> block_rows(blocks);
    {
      const PointKdTree tree(points);
#pragma omp parallel
      {
        std::vector<std::pair<uint32_t, double>> found;
#pragma omp for schedule(dynamic, 1)
        for (std::ptrdiff_t b = 0; b < static_cast<std::ptrdiff_t>(blocks); ++b) {
          std::vector<uint32_t>& rows = block_rows[b];
          const std::size_t begin = static_cast<std::size_t>(b) * kBlock;
          const std::size_t end = std::min(candidates, begin + kBlock);
          rows.reserve((end - begin) * expected_neighbours);
          for (std::size_t i = begin; i < end; ++i) {
            tree.radius(points[i], reach, found);
            double w = 0.0;
            for (const auto& hit : found) {
              const uint32_t j = hit.first;
              if (j == i) continue;
              w += weightOf(static_cast<uint32_t>(i), j);
              rows.push_back(j);
            }
            weight[i] = w;
            row_end[i] = static_cast<uint32_t>(rows.size());
          }
        }
      }
    }
    EliminationHeap heap(weight);
    weight = {};
    for (std::size_t e = count; e < candidates; ++e) {
      const uint32_t i = heap.pop();
      removed[i] = 1;
      const std::vector<uint32_t>& rows = block_rows[i / kBlock];
      for (uint32_t a = i % kBlock == 0 ? 0 : row_end[i - 1]; a < row_end[i]; ++a) {
        const uint32_t j = rows[a];
        if (heap.contains(j)) heap.reduce(j, weightOf(j, i));
      }
    }
  }

  SurfelSet out;
  out.position.reserve(count);
  std::vector<SurfacePoint> kept;
  kept.reserve(count);
  for (std::size_t i = 0; i < candidates; ++i) {
    if (removed[i]) continue;
    out.position.push_back(points[i]);
    kept.push_back(sampler.draw(origin[i]));
  }
  points = {};

  const bool texture = mesh.hasTexture();
  const bool vertex_colors = !texture && mesh.vertices.hasColors();
  out.normal.resize(count);
  if (texture || vertex_colors) out.color.resize(count);
  const auto n = static_cast<std::ptrdiff_t>(count);
#pragma omp parallel for schedule(static)
  for (std::ptrdiff_t k = 0; k < n; ++k) {
    const SurfacePoint& p = kept[k];
    const auto& tri = mesh.triangles[p.triangle];
    out.normal[k] = (x[tri[1]] - x[tri[0]]).cross(x[tri[2]] - x[tri[0]]).normalized();
    if (texture) {
      const auto& c = mesh.corner_uv[p.triangle];
      const Eigen::Vector2d uv = p.w[0] * mesh.uv[c[0]] + p.w[1] * mesh.uv[c[1]] + p.w[2] * mesh.uv[c[2]];
      out.color[k] = sampleTexture(mesh.texture, uv.x(), uv.y());
    } else if (vertex_colors) {
      const auto& col = mesh.vertices.color;
      const Eigen::Vector3d c = p.w[0] * col[tri[0]].cast<double>() + p.w[1] * col[tri[1]].cast<double>() +
                                p.w[2] * col[tri[2]].cast<double>();
      out.color[k] = c.cast<float>();
    }
  }

  if (count == 1) {
    out.radius.assign(1, std::sqrt(total / std::numbers::pi));  // the disc of the surface's area
  } else if (Status s = estimateRadii(out); !s.ok()) {
    return s;
  }
  return out;
}

}  // namespace surfelwave
