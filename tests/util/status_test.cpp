#include <gtest/gtest.h>

#include <cmath>

#include "surfelwave/status.h"
#include "surfelwave/surfel_set.h"

namespace surfelwave {

TEST(Status, CodesAreStableNumbersWithNames) {
  EXPECT_EQ(static_cast<int>(ErrorCode::kTruncated), 202);
  EXPECT_STREQ(errorCodeName(ErrorCode::kTruncated), "truncated");
  Status s(ErrorCode::kBadToken, "a.ply: bad");
  EXPECT_FALSE(s.ok());
  EXPECT_EQ(s.toString(), "error 204 (bad_token): a.ply: bad");
  EXPECT_TRUE(Status().ok());
}

TEST(Result, CarriesValueOrStatus) {
  Result<int> good(7);
  ASSERT_TRUE(good.ok());
  EXPECT_EQ(*good, 7);
  Result<int> bad(Status(ErrorCode::kFileNotFound, "x"));
  EXPECT_FALSE(bad.ok());
  EXPECT_EQ(bad.status().code(), ErrorCode::kFileNotFound);
}

TEST(SurfelSet, ConsistencyAndExtras) {
  SurfelSet s;
  s.position = {{0, 0, 0}, {1, 2, 3}};
  EXPECT_TRUE(s.consistent());
  s.radius = {1.0};
  EXPECT_FALSE(s.consistent());
  s.radius = {1.0, 2.0};
  s.setExtra({"confidence", ScalarType::kFloat32, {0.5, 0.25}});
  s.setExtra({"confidence", ScalarType::kUInt8, {1, 2}});
  ASSERT_EQ(s.extra.size(), 1u);
  EXPECT_EQ(s.findExtra("confidence")->type, ScalarType::kUInt8);
  EXPECT_EQ(s.findExtra("missing"), nullptr);
  BoundingBox box = boundingBox(s.position);
  EXPECT_DOUBLE_EQ(box.diagonal(), std::sqrt(14.0));
}

}  // namespace surfelwave
