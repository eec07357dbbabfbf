// SPIHT (Said & Pearlman 1996, "A new, fast, and efficient image codec based on set partitioning
// in hierarchical trees") on the spherical coefficient tree of ALGORITHMS.md §2.1, with every symbol
// sent through the adaptive binary arithmetic coder of arithmetic_coder.h. Encoder and decoder run
// the same traversal (class Spiht below, templated on the side that knows or learns the bits), so
// the two cannot drift apart.
//
// Departures from the paper, all in ALGORITHMS.md §2.3–2.5 and §10:
// - Several channels share one threshold sequence: per bit-plane, the sorting pass of channel 0,
//   then 1, ..., then the refinement passes in the same order. Each channel has its own lists and
//   contexts.
// - Context modelling instead of raw bits (§2.4, §10.5): see `Contexts`.
// - The decoder reconstructs a newly significant coefficient at ±1.375·T rather than ±1.5·T, and a
//   refined one at 0.46875 of its remaining interval rather than at its centre (§10.4: roughly
//   Laplacian coefficients sit nearer the bottom of their interval). Decoder-side only.
// - Thresholds are exact powers of two applied to doubles, so inputs are not quantised first; a
//   stream that reaches the plane where every coefficient is exact says so, and then decodes
//   bit-exactly (integers, in particular, are lossless down to T = 1).
//
// Stream format, version 1 (all multi-byte fields little-endian):
//   byte 0     0xD0 | version (0xD1)
//   byte 1     C, the channel count, 1..255
//   bytes 2–3  tree check: 16 bits of a hash of the tree's shape (treeCheck)
//   bytes 4–5  e0, int16 in [-1074, 1023]: the first threshold is T0 = 2^e0 (max |c| in [T0, 2 T0))
//   byte 6     bits 0–6: plane count P (0..64), thresholds T0 .. 2^(e0 − P + 1);
//              bit 7: exact — after plane P − 1 every coefficient is exact
//   bytes 7–   the arithmetic-coded symbols of planes 0 .. P − 1, to the end of the data.
// A stream with P = 0 (an all-zero input) is the header alone, with e0 = 0.
#include "coding/zerotree.h"

#include <algorithm>
#include <bit>
#include <cassert>
#include <cfloat>
#include <climits>
#include <cmath>
#include <string>

#include "coding/arithmetic_coder.h"

namespace surfelwave {
namespace {

constexpr uint8_t kMagic = 0xD0;
constexpr uint8_t kVersion = 1;
constexpr int kMinExponent = -1074;  // smallest power of two a double holds
constexpr int kMaxExponent = 1023;
constexpr int kDefaultPlanes = 31;   // non-integer input, lowest_threshold = 0: down to 2^-30 · T0

// Decoder reconstruction inside the uncertainty interval [low, low + width) of a magnitude, chosen
// on Laplacian-like test signals (0.25 .. 0.5 and 0.40625 .. 0.5 tried; 0.375 beat the centre by
// 0.03–0.06 dB, the refinement bias adds ~0.01 dB).
constexpr double kNewOffset = 0.375;       // newly significant: T + 0.375 T = (1.5 − 0.125) T
constexpr double kRefineOffset = 0.46875;  // refined: slightly below the centre

// ---------------------------------------------------------------------------------------------
// Tree tables shared by both sides

constexpr int kBands = 10;  // context bands: the tree's band, clamped at 9 (icosphere levels up to J = 8 need 0..8)

enum NodeKind : uint8_t { kHasChildren = 1, kHasGrandchildren = 2 };

struct TreeTables {
  std::vector<int32_t> parent;  // -1 for roots
  std::vector<uint8_t> band;    // tree.band clamped to kBands − 1
  std::vector<uint8_t> kind;    // NodeKind bits
};

TreeTables buildTables(const CoefficientTree& tree) {
  const std::size_t n = tree.nodeCount();
  TreeTables t;
  t.parent.assign(n, -1);
  t.band.resize(n);
  t.kind.assign(n, 0);
  for (std::size_t i = 0; i < n; ++i) {
    t.band[i] = static_cast<uint8_t>(std::min<int>(i < tree.band.size() ? tree.band[i] : 0, kBands - 1));
    const int32_t node = static_cast<int32_t>(i);
    const int32_t* kids = tree.childrenOf(node);
    for (int32_t k = 0; k < tree.childCount(node); ++k) {
      assert(kids[k] > node && kids[k] < static_cast<int32_t>(n));
      t.parent[kids[k]] = node;
      t.kind[i] |= kHasChildren;
      if (tree.childCount(kids[k]) > 0) t.kind[i] |= kHasGrandchildren;
    }
  }
  assert(static_cast<std::size_t>(std::count(t.parent.begin(), t.parent.end(), -1)) == tree.roots.size());
  return t;
}

// 16 bits of a hash over everything about the tree that the coder depends on.
uint16_t treeCheck(const CoefficientTree& tree) {
  uint64_t h = 0xcbf29ce484222325ull;
  auto mix = [&h](uint64_t word) {
    h ^= word;
    h *= 0x100000001b3ull;
    h ^= h >> 29;
  };
  mix(tree.nodeCount());
  mix(tree.roots.size());
  for (int32_t r : tree.roots) mix(static_cast<uint32_t>(r));
  for (int32_t b : tree.child_begin) mix(static_cast<uint32_t>(b));
  for (int32_t c : tree.children) mix(static_cast<uint32_t>(c));
  for (std::size_t i = 0; i < tree.band.size(); i += 8) {
    uint64_t word = 0;
    for (std::size_t k = i; k < std::min(i + 8, tree.band.size()); ++k) word = (word << 8) | tree.band[k];
    mix(word);
  }
  return static_cast<uint16_t>(h ^ (h >> 16) ^ (h >> 32) ^ (h >> 48));
}

// ---------------------------------------------------------------------------------------------
// Contexts (per channel)
//
// - significance of a coefficient: band × parent significant × significant siblings (0, 1, 2+) ×
//   (channels > 0) the same node significant in the previous channel;
// - significance of D(m): band × m significant × (channels > 0) D(m) significant in the previous
//   channel;
// - significance of L(m): band × significant children of m (0, 1, 2+) × (channels > 0) L(m)
//   significant in the previous channel;
// - sign: by the parent's sign (no parent or not significant, +, −);
// - refinement: first refinement of the coefficient or a later one.
// The previous channel's state is that after its sorting pass of the current plane. Conditioning
// on it (ALGORITHMS.md §10.5 suggests channel 0; the channel just before measured better) is what
// pays when detail is co-located across channels. A context for children tested right after their
// parent's D set measured as noise and was dropped; the parent-sign contexts are noise on test
// signals with independent signs (cost < 0.05 %) and stay for surfaces whose details share signs.

enum NodeFlag : uint8_t { kSignificant = 1, kNegative = 2, kRefined = 4, kDSignificant = 8, kLSignificant = 16 };

struct Contexts {
  BitModel coefficient[kBands * 2 * 3 * 2];
  BitModel set_d[kBands * 2 * 2];
  BitModel set_l[kBands * 3 * 2];
  BitModel sign[3];
  BitModel refine[2];
};

struct ChannelState {
  std::vector<uint8_t> flags;         // NodeFlag bits per node
  std::vector<uint8_t> sig_children;  // significant children per node
  std::vector<int32_t> lip;           // list of insignificant pixels (coefficients)
  std::vector<int32_t> lis;           // list of insignificant sets: node << 1 | (0: D(m), 1: L(m))
  std::vector<int32_t> lsp;           // list of significant pixels, in the order they became so
  std::size_t refine_end = 0;         // LSP entries from earlier planes
  Contexts contexts;
};

// ---------------------------------------------------------------------------------------------
// The traversal, shared by encoder and decoder.
//
// Side provides, each returning false when the stream stops (encoder: budget reached after the
// symbol; decoder: symbol not determined by the data), and the decoder filling *bit:
//   beginPlane(plane)
//   coefficient(ch, node, model, bit)   S_n(node), for an insignificant node
//   setD(ch, node, model, bit)          S_n(D(node))
//   setL(ch, node, model, bit)          S_n(L(node))
//   sign(ch, node, model, negative)
//   becameSignificant(ch, node)         after its sign is known
//   refine(ch, node, model, bit)        bit n of |c|; the side updates its magnitude itself

template <class Side>
class Spiht {
 public:
  Spiht(const TreeTables& tables, const CoefficientTree& tree, int channels, Side& side)
      : tables_(tables), tree_(tree), side_(side), channels_(channels) {
    const std::size_t n = tree.nodeCount();
    state_.resize(channels);
    for (ChannelState& s : state_) {
      s.flags.assign(n, 0);
      s.sig_children.assign(n, 0);
      s.lip.reserve(n);
      s.lsp.reserve(n);
      s.lis.reserve(2 * n);
      s.lip.assign(tree.roots.begin(), tree.roots.end());
      for (int32_t r : tree.roots)
        if (tables.kind[r] & kHasChildren) s.lis.push_back(r << 1);
    }
  }

  // Runs planes 0 .. planes − 1 until the side stops.
  void run(int planes) {
    for (int plane = 0; plane < planes; ++plane) {
      side_.beginPlane(plane);
      for (ChannelState& s : state_) s.refine_end = s.lsp.size();
      for (int ch = 0; ch < channels_; ++ch)
        if (!sortingPass(ch)) return;
      for (int ch = 0; ch < channels_; ++ch)
        if (!refinementPass(ch)) return;
      ++planes_completed_;
    }
    complete_ = true;
  }

  const ChannelState& channel(int ch) const { return state_[ch]; }
  int planesCompleted() const { return planes_completed_; }
  bool complete() const { return complete_; }
  std::size_t symbols() const { return symbols_; }

 private:
  const uint8_t* previousChannelFlags(int ch) const { return ch > 0 ? state_[ch - 1].flags.data() : nullptr; }

  int coefficientContext(int ch, int32_t node) const {
    const ChannelState& s = state_[ch];
    const int32_t p = tables_.parent[node];
    const int parent_sig = p >= 0 && (s.flags[p] & kSignificant) ? 1 : 0;
    const int siblings = p >= 0 ? std::min<int>(s.sig_children[p], 2) : 0;
    const uint8_t* before = previousChannelFlags(ch);
    const int previous = before && (before[node] & kSignificant) ? 1 : 0;
    return ((tables_.band[node] * 2 + parent_sig) * 3 + siblings) * 2 + previous;
  }
  int setDContext(int ch, int32_t node) const {
    const uint8_t* before = previousChannelFlags(ch);
    const int previous = before && (before[node] & kDSignificant) ? 1 : 0;
    const int self = state_[ch].flags[node] & kSignificant ? 1 : 0;
    return (tables_.band[node] * 2 + self) * 2 + previous;
  }
  int setLContext(int ch, int32_t node) const {
    const uint8_t* before = previousChannelFlags(ch);
    const int previous = before && (before[node] & kLSignificant) ? 1 : 0;
    const int kids = std::min<int>(state_[ch].sig_children[node], 2);
    return (tables_.band[node] * 3 + kids) * 2 + previous;
  }
  int signContext(int ch, int32_t node) const {
    const int32_t p = tables_.parent[node];
    if (p < 0) return 0;
    const uint8_t f = state_[ch].flags[p];
    return !(f & kSignificant) ? 0 : (f & kNegative) ? 2 : 1;
  }

  // Codes S_n(node) and, when 1, the sign; records the coefficient as significant. Returns false
  // when the stream stops; *significant says which way it went otherwise.
  bool testCoefficient(int ch, int32_t node, bool* significant) {
    ChannelState& s = state_[ch];
    int bit = 0;
    if (!side_.coefficient(ch, node, s.contexts.coefficient[coefficientContext(ch, node)], &bit))
      return false;
    ++symbols_;
    *significant = bit != 0;
    if (!bit) return true;
    int negative = 0;
    if (!side_.sign(ch, node, s.contexts.sign[signContext(ch, node)], &negative)) return false;
    ++symbols_;
    s.flags[node] |= kSignificant | (negative ? kNegative : 0);
    const int32_t p = tables_.parent[node];
    if (p >= 0) ++s.sig_children[p];
    s.lsp.push_back(node);
    side_.becameSignificant(ch, node);
    return true;
  }

  bool sortingPass(int ch) {
    ChannelState& s = state_[ch];
    // LIP, compacted in place; nodes moved here by the LIS pass below wait for the next plane.
    std::size_t w = 0;
    const std::size_t lip_size = s.lip.size();
    for (std::size_t r = 0; r < lip_size; ++r) {
      const int32_t node = s.lip[r];
      bool significant = false;
      if (!testCoefficient(ch, node, &significant)) return false;
      if (!significant) s.lip[w++] = node;
    }
    s.lip.resize(w);
    // LIS, compacted in place while entries are appended behind the read position (w <= r).
    w = 0;
    for (std::size_t r = 0; r < s.lis.size(); ++r) {
      const int32_t entry = s.lis[r];
      const int32_t node = entry >> 1;
      int bit = 0;
      if (!(entry & 1)) {
        if (!side_.setD(ch, node, s.contexts.set_d[setDContext(ch, node)], &bit)) return false;
        ++symbols_;
        if (!bit) {
          s.lis[w++] = entry;
          continue;
        }
        s.flags[node] |= kDSignificant;
        const int32_t* kids = tree_.childrenOf(node);
        const int32_t count = tree_.childCount(node);
        for (int32_t k = 0; k < count; ++k) {
          bool significant = false;
          if (!testCoefficient(ch, kids[k], &significant)) return false;
          if (!significant) s.lip.push_back(kids[k]);
        }
        if (tables_.kind[node] & kHasGrandchildren) s.lis.push_back(entry | 1);
      } else {
        if (!side_.setL(ch, node, s.contexts.set_l[setLContext(ch, node)], &bit)) return false;
        ++symbols_;
        if (!bit) {
          s.lis[w++] = entry;
          continue;
        }
        s.flags[node] |= kLSignificant;
        const int32_t* kids = tree_.childrenOf(node);
        const int32_t count = tree_.childCount(node);
        for (int32_t k = 0; k < count; ++k)
          if (tables_.kind[kids[k]] & kHasChildren) s.lis.push_back(kids[k] << 1);
      }
    }
    s.lis.resize(w);
    return true;
  }

  bool refinementPass(int ch) {
    ChannelState& s = state_[ch];
    for (std::size_t i = 0; i < s.refine_end; ++i) {
      const int32_t node = s.lsp[i];
      const int later = s.flags[node] & kRefined ? 1 : 0;
      int bit = 0;
      if (!side_.refine(ch, node, s.contexts.refine[later], &bit)) return false;
      ++symbols_;
      s.flags[node] |= kRefined;
    }
    return true;
  }

  const TreeTables& tables_;
  const CoefficientTree& tree_;
  Side& side_;
  int channels_;
  std::vector<ChannelState> state_;
  int planes_completed_ = 0;
  bool complete_ = false;
  std::size_t symbols_ = 0;
};

// ---------------------------------------------------------------------------------------------
// Header

struct Header {
  int channels = 0;
  uint16_t tree_check = 0;
  int e0 = 0;
  int planes = 0;
  bool exact = false;
};

void writeHeader(const Header& h, std::vector<uint8_t>* out) {
  const uint16_t e0 = static_cast<uint16_t>(static_cast<int16_t>(h.e0));
  out->push_back(kMagic | kVersion);
  out->push_back(static_cast<uint8_t>(h.channels));
  out->push_back(static_cast<uint8_t>(h.tree_check & 0xFF));
  out->push_back(static_cast<uint8_t>(h.tree_check >> 8));
  out->push_back(static_cast<uint8_t>(e0 & 0xFF));
  out->push_back(static_cast<uint8_t>(e0 >> 8));
  out->push_back(static_cast<uint8_t>(h.planes | (h.exact ? 0x80 : 0)));
}

Status streamError(ErrorCode code, const std::string& what) { return Status(code, "zerotree stream: " + what); }

Result<Header> readHeader(const uint8_t* data, std::size_t size) {
  if (size < kZerotreeHeaderBytes)
    return streamError(ErrorCode::kTruncated, std::to_string(size) + " bytes, the header alone needs " +
                                                  std::to_string(kZerotreeHeaderBytes));
  if ((data[0] & 0xF0) != kMagic)
    return streamError(ErrorCode::kCorruptStream, "byte 0 is not a zerotree magic (0xD_)");
  if ((data[0] & 0x0F) != kVersion)
    return streamError(ErrorCode::kUnsupported, "format version " + std::to_string(data[0] & 0x0F) +
                                                    " at byte 0; this decoder reads version " + std::to_string(kVersion));
  Header h;
  h.channels = data[1];
  h.tree_check = static_cast<uint16_t>(data[2] | (data[3] << 8));
  h.e0 = static_cast<int16_t>(static_cast<uint16_t>(data[4] | (data[5] << 8)));
  h.planes = data[6] & 0x7F;
  h.exact = (data[6] & 0x80) != 0;
  if (h.channels == 0) return streamError(ErrorCode::kCorruptStream, "channel count 0 at byte 1");
  if (h.planes > kZerotreeMaxPlanes)
    return streamError(ErrorCode::kCorruptStream, "plane count " + std::to_string(h.planes) + " at byte 6 exceeds " +
                                                      std::to_string(kZerotreeMaxPlanes));
  if (h.planes == 0 ? h.e0 != 0 : (h.e0 > kMaxExponent || h.e0 - (h.planes - 1) < kMinExponent))
    return streamError(ErrorCode::kCorruptStream, "top exponent " + std::to_string(h.e0) + " at byte 4 with " +
                                                      std::to_string(h.planes) + " planes is out of range");
  return h;
}

// ---------------------------------------------------------------------------------------------
// Encoder side

constexpr int16_t kNoBits = INT16_MIN;  // exponent of a zero magnitude

// |v| = mantissa · 2^exponent exactly, mantissa < 2^53 (IEEE binary64 fields; v finite).
struct BinaryFields {
  uint64_t mantissa;
  int exponent;
};
BinaryFields binaryFields(double v) {
  const uint64_t bits = std::bit_cast<uint64_t>(v);
  const int biased = static_cast<int>((bits >> 52) & 0x7FF);
  const uint64_t fraction = bits & ((uint64_t{1} << 52) - 1);
  if (biased == 0) return {fraction, kMinExponent};  // zero or subnormal
  return {fraction | (uint64_t{1} << 52), biased - 1075};
}

// floor(log2 |v|), kNoBits for 0.
int16_t topBitExponent(double v) {
  const BinaryFields f = binaryFields(v);
  if (f.mantissa == 0) return kNoBits;
  return static_cast<int16_t>(f.exponent + 63 - std::countl_zero(f.mantissa));
}

// The exponent of the lowest set bit of |v|, v != 0.
int lowestSetBitExponent(double v) {
  const BinaryFields f = binaryFields(v);
  return f.exponent + std::countr_zero(f.mantissa);
}

class EncoderSide {
 public:
  EncoderSide(const Eigen::MatrixXd& c, const CoefficientTree& tree, int e0, std::vector<uint8_t>* out,
              std::size_t limit)
      : c_(c), n_(tree.nodeCount()), e0_(e0), encoder_(out), limit_(limit) {
    const int channels = static_cast<int>(c.cols());
    residual_.resize(n_ * channels);
    top_d_.assign(n_ * channels, kNoBits);
    top_l_.assign(n_ * channels, kNoBits);
    for (int ch = 0; ch < channels; ++ch) {
      double* res = residual_.data() + ch * n_;
      int16_t* top_d = top_d_.data() + ch * n_;
      int16_t* top_l = top_l_.data() + ch * n_;
      for (std::size_t i = 0; i < n_; ++i) res[i] = std::abs(c(static_cast<Eigen::Index>(i), ch));
      // Parents precede children, so a reverse sweep sees every child before its parent.
      for (std::size_t i = n_; i-- > 0;) {
        const int32_t node = static_cast<int32_t>(i);
        const int32_t* kids = tree.childrenOf(node);
        int16_t d = kNoBits, l = kNoBits;
        for (int32_t k = 0; k < tree.childCount(node); ++k) {
          const int16_t own = topBitExponent(res[kids[k]]);
          d = std::max({d, own, top_d[kids[k]]});
          l = std::max(l, top_d[kids[k]]);
        }
        top_d[i] = d;
        top_l[i] = l;
      }
    }
  }

  void beginPlane(int plane) {
    exponent_ = e0_ - plane;
    threshold_ = std::ldexp(1.0, exponent_);
  }
  bool coefficient(int ch, int32_t node, BitModel& model, int* bit) {
    *bit = residual_[ch * n_ + node] >= threshold_ ? 1 : 0;
    return put(*bit, model);
  }
  bool setD(int ch, int32_t node, BitModel& model, int* bit) {
    *bit = top_d_[ch * n_ + node] >= exponent_ ? 1 : 0;
    return put(*bit, model);
  }
  bool setL(int ch, int32_t node, BitModel& model, int* bit) {
    *bit = top_l_[ch * n_ + node] >= exponent_ ? 1 : 0;
    return put(*bit, model);
  }
  bool sign(int ch, int32_t node, BitModel& model, int* negative) {
    *negative = c_(node, ch) < 0 ? 1 : 0;
    return put(*negative, model);
  }
  void becameSignificant(int ch, int32_t node) {
    residual_[ch * n_ + node] -= threshold_;  // exact: the magnitude is in [T, 2T)
    ++significant_;
  }
  bool refine(int ch, int32_t node, BitModel& model, int* bit) {
    double& r = residual_[ch * n_ + node];
    *bit = r >= threshold_ ? 1 : 0;
    if (*bit) r -= threshold_;  // exact: r is in [T, 2T)
    return put(*bit, model);
  }

  ArithmeticEncoder& encoder() { return encoder_; }
  std::size_t significant() const { return significant_; }

 private:
  bool put(int bit, BitModel& model) {
    encoder_.encode(bit, model);
    return encoder_.bytesWritten() < limit_;
  }

  const Eigen::MatrixXd& c_;
  std::size_t n_;
  int e0_;
  int exponent_ = 0;
  double threshold_ = 0;
  std::vector<double> residual_;  // |c| minus what the decoder knows of it
  std::vector<int16_t> top_d_;    // floor(log2(max |c| over D(m))), kNoBits when all zero
  std::vector<int16_t> top_l_;    // the same over L(m)
  ArithmeticEncoder encoder_;
  std::size_t limit_;
  std::size_t significant_ = 0;
};

// ---------------------------------------------------------------------------------------------
// Decoder side

class DecoderSide {
 public:
  // magnitude: nodes × channels doubles, column-major, all 0 (the caller's output matrix).
  DecoderSide(const uint8_t* data, std::size_t size, std::size_t nodes, int channels, int e0, double* magnitude)
      : n_(nodes), e0_(e0), decoder_(data, size), magnitude_(magnitude), last_plane_(nodes * channels, 0) {}

  void beginPlane(int plane) {
    plane_ = plane;
    threshold_ = std::ldexp(1.0, e0_ - plane);
  }
  bool coefficient(int, int32_t, BitModel& model, int* bit) { return decoder_.decode(model, bit); }
  bool setD(int, int32_t, BitModel& model, int* bit) { return decoder_.decode(model, bit); }
  bool setL(int, int32_t, BitModel& model, int* bit) { return decoder_.decode(model, bit); }
  bool sign(int, int32_t, BitModel& model, int* negative) { return decoder_.decode(model, negative); }
  void becameSignificant(int ch, int32_t node) {
    magnitude_[ch * n_ + node] = threshold_;
    last_plane_[ch * n_ + node] = static_cast<int8_t>(plane_);
  }
  bool refine(int ch, int32_t node, BitModel& model, int* bit) {
    if (!decoder_.decode(model, bit)) return false;
    if (*bit) magnitude_[ch * n_ + node] += threshold_;
    last_plane_[ch * n_ + node] = static_cast<int8_t>(plane_);
    return true;
  }

  // |c| lies in [magnitude, magnitude + 2^(e0 − last plane)).
  double magnitude(std::size_t index) const { return magnitude_[index]; }
  int lastPlane(std::size_t index) const { return last_plane_[index]; }

 private:
  std::size_t n_;
  int e0_;
  int plane_ = 0;
  double threshold_ = 0;
  ArithmeticDecoder decoder_;
  double* magnitude_;               // lower end of the interval known to hold |c|
  std::vector<int8_t> last_plane_;  // plane of the last bit learnt about |c|
};

}  // namespace

// ---------------------------------------------------------------------------------------------

std::vector<uint8_t> encodeZerotree(const Eigen::MatrixXd& coefficients, const CoefficientTree& tree,
                                    const ZerotreeEncodeOptions& options, ZerotreeStats* stats) {
  const int channels = static_cast<int>(coefficients.cols());
  assert(static_cast<std::size_t>(coefficients.rows()) == tree.nodeCount());
  assert(channels >= 1 && channels <= kZerotreeMaxChannels);
  assert(coefficients.allFinite());
  assert(options.lowest_threshold >= 0.0);

  // Plane plan: T0 from the largest magnitude; stop at the requested threshold, at exactness, or
  // at the defaults.
  double max_abs = 0.0;
  bool integers = true;
  int lowest_bit = INT_MAX;
  for (Eigen::Index k = 0; k < coefficients.size(); ++k) {
    const double v = coefficients.data()[k];
    if (v == 0.0) continue;
    max_abs = std::max(max_abs, std::abs(v));
    integers = integers && std::trunc(v) == v;
    lowest_bit = std::min(lowest_bit, lowestSetBitExponent(v));
  }
  Header header;
  header.channels = channels;
  header.tree_check = treeCheck(tree);
  if (max_abs > 0.0) {
    header.e0 = topBitExponent(max_abs);
    const int exact_planes = header.e0 - lowest_bit + 1;
    int wanted = integers ? header.e0 + 1 : kDefaultPlanes;
    if (options.lowest_threshold > 0.0) {
      const int lowest_exponent = std::ilogb(options.lowest_threshold);  // 2^this <= lowest_threshold
      wanted = lowest_exponent >= header.e0 ? 1 : header.e0 - lowest_exponent + 1;
    }
    header.planes = std::min({wanted, exact_planes, kZerotreeMaxPlanes, header.e0 - kMinExponent + 1});
    header.exact = header.planes == exact_planes;
  } else {
    header.exact = true;  // P = 0: all zero
  }

  std::vector<uint8_t> out;
  writeHeader(header, &out);
  const std::size_t budget = options.byte_budget;
  std::size_t symbols = 0, significant = 0;
  int planes = header.planes;
  if (header.planes > 0 && budget > out.size()) {
    const TreeTables tables = buildTables(tree);
    EncoderSide side(coefficients, tree, header.e0, &out, budget - out.size());
    Spiht<EncoderSide> spiht(tables, tree, channels, side);
    spiht.run(header.planes);
    if (spiht.complete()) side.encoder().finish();
    symbols = spiht.symbols();
    significant = side.significant();
    planes = spiht.planesCompleted();
  } else if (header.planes > 0) {
    planes = 0;
  }
  if (out.size() > budget) out.resize(budget);
  if (stats) {
    stats->bytes = out.size();
    stats->planes = planes;
    stats->significant = significant;
    stats->symbols = symbols;
  }
  return out;
}

Result<ZerotreeDecoded> decodeZerotree(const uint8_t* data, std::size_t size, const CoefficientTree& tree, int channels) {
  if (channels < 1 || channels > kZerotreeMaxChannels)
    return Status(ErrorCode::kInvalidArgument, "zerotree decoder: " + std::to_string(channels) + " channels");
  Result<Header> header = readHeader(data, size);
  if (!header.ok()) return header.status();
  const Header& h = *header;
  if (h.channels != channels)
    return streamError(ErrorCode::kStreamMismatch, "the stream has " + std::to_string(h.channels) +
                                                       " channels (byte 1), the caller expects " + std::to_string(channels));
  if (h.tree_check != treeCheck(tree))
    return streamError(ErrorCode::kStreamMismatch, "the stream was made for another coefficient tree (check value at byte 2)");

  const std::size_t n = tree.nodeCount();
  ZerotreeDecoded result;
  result.coefficients.setZero(static_cast<Eigen::Index>(n), channels);
  if (h.planes == 0) {
    result.complete = true;
    return result;
  }
  const TreeTables tables = buildTables(tree);
  // The output matrix holds the known magnitudes while decoding; signs and offsets come after.
  DecoderSide side(data + kZerotreeHeaderBytes, size - kZerotreeHeaderBytes, n, channels, h.e0,
                   result.coefficients.data());
  Spiht<DecoderSide> spiht(tables, tree, channels, side);
  spiht.run(h.planes);
  result.complete = spiht.complete();
  result.planes_completed = spiht.planesCompleted();
  result.symbols = spiht.symbols();

  for (int ch = 0; ch < channels; ++ch) {
    const ChannelState& s = spiht.channel(ch);
    for (int32_t node : s.lsp) {
      const std::size_t index = ch * n + node;
      const int plane = side.lastPlane(index);
      const double low = side.magnitude(index);
      double value;
      if (h.exact && plane == h.planes - 1) {
        value = low;  // the last plane leaves nothing unknown
      } else {
        const double width = std::ldexp(1.0, h.e0 - plane);
        value = low + width * (s.flags[node] & kRefined ? kRefineOffset : kNewOffset);
      }
      value = std::min(value, DBL_MAX);  // only a garbage stream gets near 2^1024
      result.coefficients(node, ch) = s.flags[node] & kNegative ? -value : value;
    }
  }
  return result;
}

}  // namespace surfelwave
