#include "coding/trim_mask.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <random>

namespace surfelwave {
namespace {

TEST(TrimMask, RegionsPartitionTheGridUnderTheMaskLevel) {
  const auto grid = Icosphere::get(6);
  const int mask_level = 4;
  const std::vector<int32_t> owner = trimRegionOwners(*grid, mask_level);
  const auto mask_vertices = int32_t(Icosphere::vertexCount(mask_level));
  std::vector<int> size(std::size_t(mask_vertices), 0);
  for (std::size_t v = 0; v < owner.size(); ++v) {
    ASSERT_GE(owner[v], 0);
    ASSERT_LT(owner[v], mask_vertices);
    if (int32_t(v) < mask_vertices) {
      EXPECT_EQ(owner[v], int32_t(v));
    }
    ++size[std::size_t(owner[v])];
  }
  // A region is its owner plus at most 4 + 16 descendants, and lies near it on the sphere.
  for (int s : size) {
    EXPECT_GE(s, 1);
    EXPECT_LE(s, 21);
  }
  const double spacing = 3.0 * std::asin(1.0 / std::sqrt(double(mask_vertices)));  // about the level's edge
  for (std::size_t v = 0; v < owner.size(); ++v)
    EXPECT_LT((grid->vertices()[v] - grid->vertices()[std::size_t(owner[v])]).norm(), 2.0 * spacing) << v;
}

TEST(TrimMask, CompactHolesRoundTripInAFewBytes) {
  const auto grid = Icosphere::get(5);
  const int mask_level = 5;
  const std::vector<Eigen::Vector3d>& v = grid->vertices();
  const std::size_t n = Icosphere::vertexCount(mask_level);
  std::mt19937 random(7);
  std::normal_distribution<double> normal;
  for (int holes : {0, 1, 3, 8}) {
    std::vector<uint8_t> flags(n, 0);
    for (int h = 0; h < holes; ++h) {
      const Eigen::Vector3d centre = Eigen::Vector3d(normal(random), normal(random), normal(random)).normalized();
      for (std::size_t i = 0; i < n; ++i) flags[i] |= uint8_t(v[i].dot(centre) > 0.97);
    }
    const std::vector<uint8_t> bytes = encodeTrimMask(flags, *grid, mask_level);
    Result<std::vector<uint8_t>> back = decodeTrimMask(bytes.data(), bytes.size(), *grid, mask_level);
    ASSERT_TRUE(back.ok()) << back.status().toString();
    EXPECT_EQ(*back, flags) << holes << " holes";
    // 10,242 flags: a few bytes per hole boundary, far below one bit per flag.
    EXPECT_LT(bytes.size(), 8u + 40u * std::size_t(holes)) << holes << " holes";
  }
}

// The new vertices of one refinement flagged in small clusters (where a snap mask flags them):
// their edge ends are all unflagged, so only the neighbour context sees the clusters. Both models
// round-trip; the neighbour model spends at most two thirds of the edge-end model's bytes.
TEST(TrimMask, ClusteredFlagsOfOneLevelCostLessWithTheNeighbourModel) {
  const auto grid = Icosphere::get(6);
  const int mask_level = 6;
  const std::vector<Eigen::Vector3d>& v = grid->vertices();
  const std::size_t first = Icosphere::vertexCount(5), n = Icosphere::vertexCount(mask_level);
  std::mt19937 random(11);
  std::normal_distribution<double> normal;
  std::vector<uint8_t> flags(n, 0);
  for (int c = 0; c < 60; ++c) {
    const Eigen::Vector3d centre = Eigen::Vector3d(normal(random), normal(random), normal(random)).normalized();
    for (std::size_t i = first; i < n; ++i) flags[i] |= uint8_t(v[i].dot(centre) > 0.9995);
  }
  const std::size_t flagged = std::size_t(std::count(flags.begin(), flags.end(), 1));
  ASSERT_GT(flagged, 300u);
  std::size_t size[2];
  for (MaskModel model : {MaskModel::kEdgeEnds, MaskModel::kNeighbours}) {
    const std::vector<uint8_t> bytes = encodeTrimMask(flags, *grid, mask_level, model);
    Result<std::vector<uint8_t>> back = decodeTrimMask(bytes.data(), bytes.size(), *grid, mask_level, model);
    ASSERT_TRUE(back.ok()) << back.status().toString();
    EXPECT_EQ(*back, flags);
    size[model == MaskModel::kNeighbours] = bytes.size();
  }
  EXPECT_LT(3 * size[1], 2 * size[0]) << size[0] << " against " << size[1] << " bytes for " << flagged << " flags";
  const CodedMask cheaper = encodeTrimMaskCheaper(flags, *grid, mask_level);
  EXPECT_EQ(cheaper.model, MaskModel::kNeighbours);
  EXPECT_EQ(cheaper.bytes.size(), size[1]);
  // Read with the other model, the same bytes give other flags (the model is part of the format).
  const std::vector<uint8_t> bytes = encodeTrimMask(flags, *grid, mask_level, MaskModel::kNeighbours);
  Result<std::vector<uint8_t>> other = decodeTrimMask(bytes.data(), bytes.size(), *grid, mask_level, MaskModel::kEdgeEnds);
  EXPECT_TRUE(!other.ok() || *other != flags);
}

// A few scattered flags: the cheaper coding is whichever model's bytes are fewer, the edge-end
// model on a tie, and it decodes with that model.
TEST(TrimMask, TheCheaperCodingKeepsTheShorterModel) {
  const auto grid = Icosphere::get(4);
  const std::size_t n = Icosphere::vertexCount(4);
  int neighbour_wins = 0, edge_end_wins = 0;
  for (int seed = 0; seed < 20; ++seed) {
    std::mt19937 draw{std::uint32_t(seed)};
    std::vector<uint8_t> flags(n, 0);
    for (int k = 0; k < 1 + seed; ++k) flags[12 + draw() % (n - 12)] = 1;
    const std::size_t edge_ends = encodeTrimMask(flags, *grid, 4, MaskModel::kEdgeEnds).size();
    const std::size_t neighbours = encodeTrimMask(flags, *grid, 4, MaskModel::kNeighbours).size();
    const CodedMask cheaper = encodeTrimMaskCheaper(flags, *grid, 4);
    EXPECT_EQ(cheaper.bytes.size(), std::min(edge_ends, neighbours)) << seed;
    EXPECT_EQ(cheaper.model, neighbours < edge_ends ? MaskModel::kNeighbours : MaskModel::kEdgeEnds) << seed;
    (cheaper.model == MaskModel::kNeighbours ? neighbour_wins : edge_end_wins) += 1;
    Result<std::vector<uint8_t>> back = decodeTrimMask(cheaper.bytes.data(), cheaper.bytes.size(), *grid, 4, cheaper.model);
    ASSERT_TRUE(back.ok()) << back.status().toString();
    EXPECT_EQ(*back, flags) << seed;
  }
  EXPECT_GT(edge_end_wins, 0);
}

TEST(TrimMask, TooFewBytesAreACorruptStream) {
  const auto grid = Icosphere::get(3);
  std::vector<uint8_t> flags(Icosphere::vertexCount(3));
  for (std::size_t i = 0; i < flags.size(); ++i) flags[i] = uint8_t((i * 7919) % 3 == 0);
  const std::vector<uint8_t> bytes = encodeTrimMask(flags, *grid, 3);
  ASSERT_GT(bytes.size(), 4u);
  Result<std::vector<uint8_t>> cut = decodeTrimMask(bytes.data(), bytes.size() / 2, *grid, 3);
  ASSERT_FALSE(cut.ok());
  EXPECT_EQ(cut.status().code(), ErrorCode::kCorruptStream);
  EXPECT_FALSE(decodeTrimMask(nullptr, 0, *grid, 3).ok());
}

}  // namespace
}  // namespace surfelwave
