// Splat rendering: framing, coverage and shading on an analytic sphere, the attribute colour map and
// legend, errors, determinism; the `render` subcommand end to end.
#include <gtest/gtest.h>
#include <omp.h>

#include <array>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <numbers>
#include <sstream>
#include <string>
#include <sys/wait.h>

#include "surfelwave/io.h"
#include "surfelwave/render.h"

namespace surfelwave {
namespace {

// Fibonacci sphere of unit radius: normals = positions, radii = 1.1 × the mean spacing.
SurfelSet fibonacciSphere(int count) {
  SurfelSet s;
  const double golden = std::numbers::pi * (3.0 - std::sqrt(5.0));
  for (int i = 0; i < count; ++i) {
    const double y = 1.0 - 2.0 * (i + 0.5) / count, r = std::sqrt(1.0 - y * y);
    const Eigen::Vector3d p(r * std::cos(golden * i), y, r * std::sin(golden * i));
    s.position.push_back(p);
    s.normal.push_back(p);
  }
  s.radius.assign(count, 1.1 * std::sqrt(4.0 * std::numbers::pi / count));
  return s;
}

// The square [-1, 1]² in the plane z = 0, facing +z, with `value` = 0 left of x = 0 and 1 right of it.
SurfelSet splitPlane() {
  SurfelSet s;
  std::vector<double> value;
  for (int i = 0; i <= 100; ++i)
    for (int j = 0; j <= 100; ++j) {
      s.position.emplace_back(-1.0 + 0.02 * i, -1.0 + 0.02 * j, 0.0);
      s.normal.emplace_back(0.0, 0.0, 1.0);
      value.push_back(i < 50 ? 0.0 : 1.0);
    }
  s.radius.assign(s.size(), 0.02);
  s.setExtra({"value", ScalarType::kFloat32, value});
  return s;
}

RenderOptions view(int width, int height, const std::string& attribute = "") {
  RenderOptions options;
  options.width = width;
  options.height = height;
  options.attribute = attribute;
  return options;
}

// Looking straight down −z, so that the plane of splitPlane() faces the camera.
RenderOptions frontView(int width, int height, const std::string& attribute) {
  RenderOptions options = view(width, height, attribute);
  options.azimuth_deg = options.elevation_deg = 0.0;
  return options;
}

const uint8_t* pixel(const Image& image, int x, int y) { return &image.rgb[3 * (static_cast<std::size_t>(y) * image.width + x)]; }
bool isBackground(const Image& image, int x, int y) {
  const uint8_t* p = pixel(image, x, y);
  return p[0] == 255 && p[1] == 255 && p[2] == 255;
}
int brightness(const Image& image, int x, int y) { const uint8_t* p = pixel(image, x, y); return p[0] + p[1] + p[2]; }
std::array<int, 3> bytes(const Eigen::Vector3f& c) {
  return {int(std::lround(255 * c[0])), int(std::lround(255 * c[1])), int(std::lround(255 * c[2]))};
}
std::array<int, 3> at(const Image& image, int x, int y) {
  const uint8_t* p = pixel(image, x, y);
  return {p[0], p[1], p[2]};
}

TEST(Render, ImageHasTheRequestedSize) {
  Result<Image> image = renderSurfels(fibonacciSphere(2000), view(320, 200));
  ASSERT_TRUE(image.ok()) << image.status().toString();
  EXPECT_EQ(image->width, 320);
  EXPECT_EQ(image->height, 200);
  EXPECT_EQ(image->rgb.size(), 320u * 200u * 3u);
}

TEST(Render, SphereGivesACentredHoleFreeDiscFilling90Percent) {
  const int side = 400;
  RenderReport report;
  Result<Image> image = renderSurfels(fibonacciSphere(20000), view(side, side), &report);
  ASSERT_TRUE(image.ok()) << image.status().toString();
  const double expected_radius = 0.9 * side / 2, c = side / 2.0;
  std::size_t area = 0;
  double sum_x = 0, sum_y = 0;
  for (int y = 0; y < side; ++y)
    for (int x = 0; x < side; ++x) {
      const bool drawn = !isBackground(*image, x, y);
      if (drawn) {
        ++area;
        sum_x += x + 0.5;
        sum_y += y + 0.5;
      }
      if (std::hypot(x + 0.5 - c, y + 0.5 - c) <= 0.95 * expected_radius) {
        ASSERT_TRUE(drawn) << "hole at " << x << "," << y;
      }
    }
  EXPECT_EQ(report.drawn_pixels, area);
  EXPECT_NEAR(area / (std::numbers::pi * expected_radius * expected_radius), 1.0, 0.03);
  EXPECT_NEAR(sum_x / area, c, 2.0);
  EXPECT_NEAR(sum_y / area, c, 2.0);
}

TEST(Render, ShadingIsBrightestWhereTheSurfaceFacesTheViewer) {
  const int side = 400;
  Result<Image> image = renderSurfels(fibonacciSphere(20000), view(side, side));
  ASSERT_TRUE(image.ok());
  const int centre = side / 2, rim = static_cast<int>(centre + 0.85 * 0.9 * side / 2);
  EXPECT_GT(brightness(*image, centre, centre), brightness(*image, rim, centre) + 60);
  EXPECT_GT(brightness(*image, centre, centre), brightness(*image, centre, rim) + 60);
}

TEST(Render, AttributeRangeEndsGetTheColourMapEnds) {
  RenderOptions options = frontView(400, 400, "value");
  options.legend = false;
  RenderReport report;
  Result<Image> image = renderSurfels(splitPlane(), options, &report);
  ASSERT_TRUE(image.ok()) << image.status().toString();
  EXPECT_EQ(report.attribute_min, 0.0);
  EXPECT_EQ(report.attribute_max, 1.0);
  EXPECT_EQ(at(*image, 150, 200), bytes(attributeColor(0.0)));
  EXPECT_EQ(at(*image, 250, 200), bytes(attributeColor(1.0)));
  EXPECT_NE(bytes(attributeColor(0.0)), bytes(attributeColor(1.0)));

  options.attribute_min = -1.0;  // 0 now maps to the middle of the map
  image = renderSurfels(splitPlane(), options);
  ASSERT_TRUE(image.ok());
  EXPECT_EQ(at(*image, 150, 200), bytes(attributeColor(0.5)));
  EXPECT_EQ(at(*image, 250, 200), bytes(attributeColor(1.0)));
}

TEST(Render, LegendBarShowsTheMapOnTheRight) {
  Result<Image> image = renderSurfels(splitPlane(), frontView(600, 400, "value"));
  ASSERT_TRUE(image.ok());
  bool low = false, high = false, ink = false;
  for (int y = 0; y < image->height; ++y)
    for (int x = image->width * 3 / 4; x < image->width; ++x) {
      const auto p = at(*image, x, y);
      auto close = [&](const std::array<int, 3>& q) {
        return std::abs(p[0] - q[0]) <= 3 && std::abs(p[1] - q[1]) <= 3 && std::abs(p[2] - q[2]) <= 3;
      };
      low |= close(bytes(attributeColor(0.0)));
      high |= close(bytes(attributeColor(1.0)));
      ink |= p[0] < 40 && p[1] < 40 && p[2] < 40;
    }
  EXPECT_TRUE(low && high && ink);
  // The plane is centred left of the legend, within the plot area; the image's last column stays clear.
  EXPECT_FALSE(isBackground(*image, 200, 200));
  EXPECT_FALSE(isBackground(*image, 380, 200));
  for (int y = 0; y < image->height; ++y) EXPECT_TRUE(isBackground(*image, image->width - 1, y));
}

TEST(Render, MissingAttributeIsAnErrorNamingItAndTheProperties) {
  RenderOptions options = view(100, 100, "error");
  options.coloring = RenderOptions::Coloring::kAttribute;
  Result<Image> image = renderSurfels(splitPlane(), options);
  ASSERT_FALSE(image.ok());
  EXPECT_EQ(image.status().code(), ErrorCode::kInvalidArgument);
  EXPECT_NE(image.status().message().find("'error'"), std::string::npos) << image.status().message();
  EXPECT_NE(image.status().message().find("value"), std::string::npos) << image.status().message();
}

TEST(Render, EmptySetAndColourlessColouringAreErrors) {
  EXPECT_EQ(renderSurfels(SurfelSet{}).status().code(), ErrorCode::kInvalidArgument);
  RenderOptions by_color = view(100, 100);
  by_color.coloring = RenderOptions::Coloring::kColor;
  EXPECT_EQ(renderSurfels(fibonacciSphere(100), by_color).status().code(), ErrorCode::kInvalidArgument);
  EXPECT_EQ(renderSurfels(fibonacciSphere(100), view(0, 100)).status().code(), ErrorCode::kInvalidArgument);
}

TEST(Render, MissingRadiiAndNormalsAreEstimated) {
  SurfelSet s = fibonacciSphere(5000);
  s.normal.clear();
  s.radius.clear();
  RenderReport report;
  Result<Image> image = renderSurfels(s, view(200, 200), &report);
  ASSERT_TRUE(image.ok()) << image.status().toString();
  EXPECT_TRUE(report.estimated_attributes);
  EXPECT_FALSE(isBackground(*image, 100, 100));
  EXPECT_NEAR(report.drawn_pixels / (std::numbers::pi * 90 * 90), 1.0, 0.05);
}

TEST(Render, SameBytesTwiceAndForAnyThreadCount) {
  SurfelSet s = fibonacciSphere(8000);
  std::vector<double> height;
  for (const Eigen::Vector3d& p : s.position) height.push_back(p.y());
  s.setExtra({"height", ScalarType::kFloat32, height});
  const RenderOptions options = view(300, 240, "height");
  const int threads = omp_get_max_threads();
  omp_set_num_threads(1);
  Result<Image> one = renderSurfels(s, options);
  omp_set_num_threads(2);
  Result<Image> two = renderSurfels(s, options), again = renderSurfels(s, options);
  omp_set_num_threads(threads);
  ASSERT_TRUE(one.ok() && two.ok() && again.ok());
  EXPECT_EQ(one->rgb, two->rgb);
  EXPECT_EQ(two->rgb, again->rgb);
}

TEST(Render, CliRendersErrorAgainstAReference) {
  namespace fs = std::filesystem;
  const fs::path dir = fs::path(SURFELWAVE_TEST_TMP) / "render";
  fs::create_directories(dir);
  const std::string cli = SURFELWAVE_CLI, ref = (dir / "ref.ply").string(), test = (dir / "test.ply").string();
  const std::string png = (dir / "error.png").string(), out = (dir / "out.json").string();
  ASSERT_EQ(std::system((cli + " generate sphere " + ref + " --count 3000 --seed 1 >/dev/null 2>&1").c_str()), 0);
  ASSERT_EQ(std::system((cli + " generate ellipsoid " + test + " --count 2000 --seed 2 >/dev/null 2>&1").c_str()), 0);
  const int status = std::system((cli + " render " + test + " " + png + " --color error --ref " + ref +
                                  " --size 320x240 --view 10,40 --json >" + out + " 2>&1").c_str());
  std::stringstream json;
  json << std::ifstream(out).rdbuf();
  ASSERT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) == 0) << json.str();
  for (const char* key : {"\"width\": 320", "\"height\": 240", "\"surfels\": 2000", "\"drawn_pixels\"", "\"ms\""})
    EXPECT_NE(json.str().find(key), std::string::npos) << key << " in " << json.str();
  Result<Image> image = readPng(png);
  ASSERT_TRUE(image.ok()) << image.status().toString();
  EXPECT_EQ(image->width, 320);
  EXPECT_EQ(image->height, 240);

  const int missing = std::system((cli + " render " + test + " " + png + " --attribute nope >" + out + " 2>&1").c_str());
  std::stringstream err;
  err << std::ifstream(out).rdbuf();
  EXPECT_EQ(WEXITSTATUS(missing), 1);
  EXPECT_NE(err.str().find("'nope'"), std::string::npos) << err.str();
}

}  // namespace
}  // namespace surfelwave
