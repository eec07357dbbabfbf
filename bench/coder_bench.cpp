// The wavelet coder on its own (issue 5): encode and decode time of a level-7 grid (163,842
// vertices) × 3 channels at 1 bit per vertex, and energy compaction (share of the energy of the
// weighted coefficients in their largest 1 %) on a smooth test function and, when given, on a
// real model's map.
// Run: build/bench/coder_bench [MAPPED.ply]   (MAPPED.ply: the output of `surfelwave map`)
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <functional>
#include <vector>

#include "coding/zerotree.h"
#include "sphere/icosphere.h"
#include "sphere/resample.h"
#include "surfelwave/io.h"
#include "transform/spherical_wavelet.h"

namespace sw = surfelwave;

namespace {

double bestMs(int runs, const std::function<void()>& job) {
  double best = 1e300;
  for (int r = 0; r < runs; ++r) {
    const auto start = std::chrono::steady_clock::now();
    job();
    best = std::min(best, std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count());
  }
  return best;
}

// Forward transform and basis-norm weighting, as the codec does.
Eigen::MatrixXd weightedCoefficients(const sw::SphericalWavelet& wavelet, Eigen::MatrixXd signal) {
  wavelet.forward(signal);
  for (Eigen::Index i = 0; i < signal.rows(); ++i) signal.row(i) *= wavelet.basisNorms()[std::size_t(i)];
  return signal;
}

double compaction(const Eigen::MatrixXd& c) {
  std::vector<double> e(c.data(), c.data() + c.size());
  for (double& v : e) v *= v;
  std::sort(e.begin(), e.end(), std::greater<>());
  double total = 0.0, top = 0.0;
  const std::size_t k = std::max<std::size_t>(1, e.size() / 100);
  for (std::size_t i = 0; i < e.size(); ++i) (i < k ? top : total) += e[i];
  return top / (top + total);
}

}  // namespace

int main(int argc, char** argv) {
  const int level = 7;
  const auto grid = sw::Icosphere::get(level);
  const auto wavelet = sw::SphericalWavelet::get(level);
  const sw::CoefficientTree tree = sw::buildCoefficientTree(*grid);
  const Eigen::Index v = Eigen::Index(grid->vertices().size());

  // A smooth bumpy genus-0 surface as the signal: p(u) = r(u) u.
  Eigen::MatrixXd smooth(v, 3);
  for (Eigen::Index i = 0; i < v; ++i) {
    const Eigen::Vector3d& u = grid->vertices()[std::size_t(i)];
    const double r = 1.0 + 0.2 * std::sin(3.0 * u.x()) * std::cos(2.0 * u.y()) + 0.1 * u.z() * u.z();
    smooth.row(i) = (r * u).transpose();
  }
  const Eigen::MatrixXd coefficients = weightedCoefficients(*wavelet, smooth);

  sw::ZerotreeEncodeOptions options;
  options.byte_budget = std::size_t(v) / 8;  // 1 bit per vertex
  std::vector<uint8_t> stream;
  const double encode_ms = bestMs(5, [&] { stream = sw::encodeZerotree(coefficients, tree, options); });
  Eigen::MatrixXd decoded;
  const double decode_ms = bestMs(5, [&] {
    sw::Result<sw::ZerotreeDecoded> d = sw::decodeZerotree(stream.data(), stream.size(), tree, 3);
    decoded = std::move(d->coefficients);
    for (Eigen::Index i = 0; i < decoded.rows(); ++i) decoded.row(i) /= wavelet->basisNorms()[std::size_t(i)];
    wavelet->inverse(decoded);
  });
  const double rms = std::sqrt((decoded - smooth).squaredNorm() / double(v * 3));
  std::printf("level %d, %lld vertices x 3 channels, %zu bytes (1 bit per vertex)\n", level, (long long)v, stream.size());
  std::printf("encode (zerotree)                         %8.2f ms  (best of 5)\n", encode_ms);
  std::printf("decode (zerotree + unweight + inverse)    %8.2f ms  (best of 5)\n", decode_ms);
  std::printf("decoded RMS error of the smooth surface   %.3e (surface radius ~1)\n", rms);
  const Eigen::MatrixXd smooth_centred = smooth.rowwise() - smooth.colwise().mean();
  std::printf("energy in the largest 1%% of coefficients (mean removed): smooth function %.8f\n",
              compaction(weightedCoefficients(*wavelet, smooth_centred)));

  if (argc > 1) {
    sw::Result<sw::Mesh> mapped = sw::readMesh(argv[1]);
    if (!mapped.ok()) {
      std::fprintf(stderr, "%s\n", mapped.status().toString().c_str());
      return 1;
    }
    const sw::SurfelSet& s = mapped->vertices;
    const sw::ExtraProperty* ux = s.findExtra("u_x");
    const sw::ExtraProperty* uy = s.findExtra("u_y");
    const sw::ExtraProperty* uz = s.findExtra("u_z");
    if (!ux || !uy || !uz) {
      std::fprintf(stderr, "%s: no u_x u_y u_z (write it with `surfelwave map`)\n", argv[1]);
      return 1;
    }
    std::vector<Eigen::Vector3d> nodes(s.size());
    Eigen::MatrixXd values(Eigen::Index(s.size()), 3);
    for (std::size_t i = 0; i < s.size(); ++i) {
      nodes[i] = Eigen::Vector3d(ux->values[i], uy->values[i], uz->values[i]).normalized();
      values.row(Eigen::Index(i)) = s.position[i].transpose();
    }
    int real_level = 0;
    while (sw::Icosphere::vertexCount(real_level) <= s.size()) ++real_level;
    const auto real_grid = sw::Icosphere::get(real_level);
    sw::Result<Eigen::MatrixXd> signal = sw::resampleOnSphere(nodes, values, real_grid->vertices());
    if (!signal.ok()) {
      std::fprintf(stderr, "%s\n", signal.status().toString().c_str());
      return 1;
    }
    const Eigen::MatrixXd centred = signal->rowwise() - signal->colwise().mean();
    std::printf("energy in the largest 1%% of coefficients (mean removed): %s (level %d) %.8f\n", argv[1], real_level,
                compaction(weightedCoefficients(*sw::SphericalWavelet::get(real_level), centred)));
  }
  return 0;
}
