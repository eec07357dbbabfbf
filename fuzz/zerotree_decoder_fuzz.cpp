// libFuzzer target: the zerotree decoder on arbitrary bytes, with a fixed small tree (the icosphere
// shape of level 3, 642 nodes) and 2 channels, must return a Status or a finite reconstruction of
// the right shape, never crash, hang or touch memory outside the input. Each input is decoded as
// given, and once more with its first 4 bytes replaced by a valid magic, channel count and tree
// check, so that the fuzzer reaches the coded payload without having to guess them.
#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <vector>

#include "../tests/coding/coding_test_helpers.h"
#include "coding/zerotree.h"

namespace {

constexpr int kChannels = 2;

const surfelwave::CoefficientTree& fuzzTree() {
  static const surfelwave::CoefficientTree tree = surfelwave::coding_test::icosphereCoefficientTree(3);
  return tree;
}

void decodeAndCheck(const uint8_t* data, std::size_t size) {
  const surfelwave::CoefficientTree& tree = fuzzTree();
  surfelwave::Result<surfelwave::ZerotreeDecoded> decoded = surfelwave::decodeZerotree(data, size, tree, kChannels);
  if (!decoded.ok()) {
    if (decoded.status().message().rfind("zerotree stream: ", 0) != 0) std::abort();
    return;
  }
  const Eigen::MatrixXd& c = decoded->coefficients;
  if (c.rows() != static_cast<Eigen::Index>(tree.nodeCount()) || c.cols() != kChannels) std::abort();
  if (!c.allFinite()) std::abort();
  if (decoded->planes_completed > surfelwave::kZerotreeMaxPlanes) std::abort();
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, std::size_t size) {
  decodeAndCheck(data, size);

  static const std::vector<uint8_t> valid = [] {
    const Eigen::MatrixXd c = surfelwave::coding_test::waveletLikeCoefficients(fuzzTree(), kChannels, 1);
    return surfelwave::encodeZerotree(c, fuzzTree());
  }();
  if (size >= 4) {
    std::vector<uint8_t> patched(data, data + size);  // exactly `size` bytes, for the sanitizer
    std::memcpy(patched.data(), valid.data(), 4);
    decodeAndCheck(patched.data(), patched.size());
  }
  return 0;
}
