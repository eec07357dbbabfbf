// Internal: the hole-trimming mask (ALGORITHMS.md §10.7, a departure from the paper). A map of
// an open scan covers the sphere, so the grid spans the scan's holes with invented surface. The
// encoder marks the vertices of a coarser mask level (J − 1 or J − 2) whose regions lie mostly far from every input
// surfel; the decoder drops every grid vertex of a marked region. A region is a mask-level vertex
// with its descendants in the coefficient tree that are not themselves mask-level vertices.
#pragma once

#include <cstddef>
#include <cstdint>
#include <vector>

#include "sphere/icosphere.h"
#include "surfelwave/status.h"

namespace surfelwave {

// For every vertex of `grid` (any level ≥ mask_level), the mask-level vertex whose region holds it.
std::vector<int32_t> trimRegionOwners(const Icosphere& grid, int mask_level);

// How an odd vertex's flag is modelled: by the flags of its edge ends (format versions 1.1–1.5),
// or by those and the flagged same-level neighbours coded before it (1.6, chosen per mask).
enum class MaskModel { kEdgeEnds, kNeighbours };

// trimmed: one flag per mask-level vertex (V_{mask_level} entries). Arithmetic-coded in vertex
// order with a context per `model`, so a few compact holes cost a few bytes.
std::vector<uint8_t> encodeTrimMask(const std::vector<uint8_t>& trimmed, const Icosphere& grid, int mask_level,
                                    MaskModel model = MaskModel::kNeighbours);

// The flags coded with whichever model takes fewer bytes (the edge-end model on a tie): a mask
// of a few flags pays for the neighbour model's six extra contexts.
struct CodedMask {
  std::vector<uint8_t> bytes;
  MaskModel model = MaskModel::kEdgeEnds;
};
CodedMask encodeTrimMaskCheaper(const std::vector<uint8_t>& trimmed, const Icosphere& grid, int mask_level);

// Decodes exactly `size` bytes written by encodeTrimMask; kCorruptStream when they do not hold
// V_{mask_level} flags.
Result<std::vector<uint8_t>> decodeTrimMask(const uint8_t* data, std::size_t size, const Icosphere& grid,
                                            int mask_level, MaskModel model = MaskModel::kNeighbours);

}  // namespace surfelwave
