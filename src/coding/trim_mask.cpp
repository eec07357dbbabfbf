#include "coding/trim_mask.h"

#include <algorithm>
#include <array>
#include <string>

#include "coding/arithmetic_coder.h"
#include "coding/coefficient_tree.h"

namespace surfelwave {
namespace {

// Context 0 for the 12 base vertices. An odd vertex: 1 + the flags of its two edge ends
// (MaskModel::kEdgeEnds); with kNeighbours, 1 + 3 · (those flags) + the flagged ones (0, 1, 2 or
// more) of its four same-level neighbours coded before it, as the flags of the new vertices of one
// refinement (the snap mask's) cluster where their edge ends are all unflagged.
constexpr int kContexts = 10;

// Calls visit(vertex, context) for every mask-level vertex in index order, where the context
// depends only on the flags of lower-indexed vertices.
template <class Visit>
void forEachFlag(const Icosphere& grid, int mask_level, MaskModel model, const std::vector<uint8_t>& flags,
                 Visit&& visit) {
  for (int32_t v = 0; v < 12; ++v) visit(v, 0);
  std::vector<std::array<int32_t, 4>> neighbours;
  for (int j = 0; j < mask_level; ++j) {
    const auto first = int32_t(Icosphere::vertexCount(j));
    const auto stencils = grid.stencils(j);
    if (model == MaskModel::kNeighbours) {
      // The odd vertex of an edge shares the central child triangles of the edge's two level-j
      // triangles with four others (all odd at level j).
      neighbours.assign(stencils.size(), {-1, -1, -1, -1});
      const auto& children = grid.triangles(j + 1);
      for (std::size_t t = 0; t < grid.triangles(j).size(); ++t) {
        const std::array<int32_t, 3>& centre = children[4 * t + 3];
        for (int a = 0; a < 3; ++a) {
          std::array<int32_t, 4>& slots = neighbours[std::size_t(centre[std::size_t(a)] - first)];
          int32_t* free_slot = std::find(slots.begin(), slots.end(), -1);
          for (int b = 1; b <= 2 && free_slot != slots.end(); ++b) *free_slot++ = centre[std::size_t((a + b) % 3)];
        }
      }
    }
    for (std::size_t e = 0; e < stencils.size(); ++e) {
      const int ends = flags[std::size_t(stencils[e].v0)] + flags[std::size_t(stencils[e].v1)];
      if (model == MaskModel::kEdgeEnds) {
        visit(first + int32_t(e), 1 + ends);
        continue;
      }
      const int32_t v = first + int32_t(e);
      int near = 0;
      for (int32_t u : neighbours[e])
        if (u >= 0 && u < v) near += flags[std::size_t(u)];
      visit(v, 1 + 3 * ends + std::min(near, 2));
    }
  }
}

}  // namespace

std::vector<int32_t> trimRegionOwners(const Icosphere& grid, int mask_level) {
  const CoefficientTree tree = buildCoefficientTree(grid);
  const auto mask_vertices = int32_t(Icosphere::vertexCount(mask_level));
  std::vector<int32_t> owner(grid.vertices().size(), -1);
  // Parents come before their children in index order.
  for (int32_t v = 0; v < int32_t(owner.size()); ++v) {
    if (v < mask_vertices) owner[std::size_t(v)] = v;
    for (int32_t k = tree.child_begin[std::size_t(v)]; k < tree.child_begin[std::size_t(v) + 1]; ++k) {
      const int32_t child = tree.children[std::size_t(k)];
      if (child >= mask_vertices) owner[std::size_t(child)] = owner[std::size_t(v)];
    }
  }
  return owner;
}

std::vector<uint8_t> encodeTrimMask(const std::vector<uint8_t>& trimmed, const Icosphere& grid, int mask_level,
                                    MaskModel model) {
  std::vector<uint8_t> out;
  ArithmeticEncoder encoder(&out);
  std::array<BitModel, kContexts> models{};
  forEachFlag(grid, mask_level, model, trimmed,
              [&](int32_t v, int context) { encoder.encode(trimmed[std::size_t(v)] ? 1 : 0, models[std::size_t(context)]); });
  encoder.finish();
  return out;
}

CodedMask encodeTrimMaskCheaper(const std::vector<uint8_t>& trimmed, const Icosphere& grid, int mask_level) {
  CodedMask edge_ends{encodeTrimMask(trimmed, grid, mask_level, MaskModel::kEdgeEnds), MaskModel::kEdgeEnds};
  CodedMask neighbours{encodeTrimMask(trimmed, grid, mask_level, MaskModel::kNeighbours), MaskModel::kNeighbours};
  return neighbours.bytes.size() < edge_ends.bytes.size() ? neighbours : edge_ends;
}

Result<std::vector<uint8_t>> decodeTrimMask(const uint8_t* data, std::size_t size, const Icosphere& grid,
                                            int mask_level, MaskModel model) {
  std::vector<uint8_t> flags(Icosphere::vertexCount(mask_level), 0);
  ArithmeticDecoder decoder(data, size);
  std::array<BitModel, kContexts> models{};
  bool ok = true;
  forEachFlag(grid, mask_level, model, flags, [&](int32_t v, int context) {
    int bit = 0;
    if (ok && decoder.decode(models[std::size_t(context)], &bit))
      flags[std::size_t(v)] = uint8_t(bit);
    else
      ok = false;
  });
  if (!ok)
    return Status(ErrorCode::kCorruptStream,
                  "trim mask: " + std::to_string(size) + " bytes do not hold the " + std::to_string(flags.size()) + " flags");
  return flags;
}

}  // namespace surfelwave
