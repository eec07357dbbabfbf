// Surfel splatting (after Zwicker et al. 2001, "Surface splatting", without the EWA filter): every
// surfel is an opaque disc in its tangent plane, projected orthographically to an ellipse and
// z-buffered against the disc plane at each pixel centre. Flat shading per splat with a two-sided
// headlight. Departures: no blending between overlapping splats (the nearest wins), so edges are
// hard but the output is exact and thread-count independent.
#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <limits>
#include <numbers>
#include <string>
#include <vector>

#include "surfelwave/prep.h"
#include "surfelwave/render.h"

namespace surfelwave {
namespace {

constexpr int kMaxSide = 16384;
constexpr double kFitFraction = 0.9;       // of the smaller side of the plot area, for the bounding sphere
constexpr double kMinSemiAxisPixels = 0.7;  // edge-on splats still cover a line of pixels
constexpr double kAttributeAmbient = 0.7;   // attribute colours are shaded only lightly
constexpr double kRobustQuantile = 0.99;
constexpr int kBandRows = 16;
const Eigen::Vector3f kLightGrey(0.8f, 0.8f, 0.8f);
const Eigen::Vector3f kMissingValueGrey(0.55f, 0.55f, 0.55f);
constexpr uint8_t kBackground = 255;
constexpr uint8_t kInk[3] = {30, 30, 30};

// Control points of the attribute colour map, evenly spaced in t.
const Eigen::Vector3f kColorMap[] = {
    {0.10f, 0.15f, 0.55f}, {0.10f, 0.45f, 0.90f}, {0.15f, 0.80f, 0.85f},
    {0.95f, 0.90f, 0.25f}, {0.95f, 0.45f, 0.10f}, {0.60f, 0.05f, 0.05f}};

// 5x7 bitmap font: row bytes top to bottom, bit 4 the leftmost column. Upper case prints as lower case;
// any other character as '?'.
constexpr char kGlyphChars[] = "0123456789.-+_()abcdefghijklmnopqrstuvwxyz?";
constexpr uint8_t kGlyphRows[][7] = {
    {0x0E,0x11,0x13,0x15,0x19,0x11,0x0E}, {0x04,0x0C,0x04,0x04,0x04,0x04,0x0E}, {0x0E,0x11,0x01,0x02,0x04,0x08,0x1F}, {0x1E,0x01,0x01,0x0E,0x01,0x01,0x1E},
    {0x02,0x06,0x0A,0x12,0x1F,0x02,0x02}, {0x1F,0x10,0x1E,0x01,0x01,0x11,0x0E}, {0x06,0x08,0x10,0x1E,0x11,0x11,0x0E}, {0x1F,0x01,0x02,0x04,0x08,0x08,0x08},
    {0x0E,0x11,0x11,0x0E,0x11,0x11,0x0E}, {0x0E,0x11,0x11,0x0F,0x01,0x02,0x0C}, {0x00,0x00,0x00,0x00,0x00,0x0C,0x0C}, {0x00,0x00,0x00,0x1F,0x00,0x00,0x00},
    {0x00,0x04,0x04,0x1F,0x04,0x04,0x00}, {0x00,0x00,0x00,0x00,0x00,0x00,0x1F}, {0x02,0x04,0x08,0x08,0x08,0x04,0x02}, {0x08,0x04,0x02,0x02,0x02,0x04,0x08},
    {0x00,0x00,0x0E,0x01,0x0F,0x11,0x0F}, {0x10,0x10,0x1E,0x11,0x11,0x11,0x1E}, {0x00,0x00,0x0E,0x10,0x10,0x11,0x0E}, {0x01,0x01,0x0F,0x11,0x11,0x11,0x0F},
    {0x00,0x00,0x0E,0x11,0x1F,0x10,0x0E}, {0x06,0x09,0x08,0x1C,0x08,0x08,0x08}, {0x00,0x0F,0x11,0x11,0x0F,0x01,0x0E}, {0x10,0x10,0x16,0x19,0x11,0x11,0x11},
    {0x04,0x00,0x0C,0x04,0x04,0x04,0x0E}, {0x02,0x00,0x06,0x02,0x02,0x12,0x0C}, {0x10,0x10,0x12,0x14,0x18,0x14,0x12}, {0x0C,0x04,0x04,0x04,0x04,0x04,0x0E},
    {0x00,0x00,0x1A,0x15,0x15,0x11,0x11}, {0x00,0x00,0x16,0x19,0x11,0x11,0x11}, {0x00,0x00,0x0E,0x11,0x11,0x11,0x0E}, {0x00,0x00,0x1E,0x11,0x1E,0x10,0x10},
    {0x00,0x00,0x0F,0x11,0x0F,0x01,0x01}, {0x00,0x00,0x16,0x19,0x10,0x10,0x10}, {0x00,0x00,0x0F,0x10,0x0E,0x01,0x1E}, {0x08,0x08,0x1C,0x08,0x08,0x09,0x06},
    {0x00,0x00,0x11,0x11,0x11,0x13,0x0D}, {0x00,0x00,0x11,0x11,0x11,0x0A,0x04}, {0x00,0x00,0x11,0x11,0x15,0x15,0x0A}, {0x00,0x00,0x11,0x0A,0x04,0x0A,0x11},
    {0x00,0x00,0x11,0x11,0x0F,0x01,0x0E}, {0x00,0x00,0x1F,0x02,0x04,0x08,0x1F}, {0x0E,0x11,0x01,0x02,0x04,0x00,0x04},
};
static_assert(sizeof kGlyphRows / sizeof kGlyphRows[0] == sizeof kGlyphChars - 1);

const uint8_t* glyph(char c) {
  if (c >= 'A' && c <= 'Z') c = static_cast<char>(c - 'A' + 'a');
  const char* found = std::find(kGlyphChars, kGlyphChars + sizeof kGlyphChars - 1, c);
  if (found == kGlyphChars + sizeof kGlyphChars - 1) found = kGlyphChars + sizeof kGlyphChars - 2;  // '?'
  return kGlyphRows[found - kGlyphChars];
}

void setPixel(Image& image, int x, int y, const uint8_t rgb[3]) {
  if (x < 0 || y < 0 || x >= image.width || y >= image.height) return;
  std::copy(rgb, rgb + 3, &image.rgb[3 * (static_cast<std::size_t>(y) * image.width + x)]);
}

int textWidth(const std::string& text, int scale) { return static_cast<int>(text.size()) * 6 * scale - scale; }

// Draws `text` with its top-left corner at (x, y), each font pixel a scale × scale block; clipped.
void drawText(Image& image, int x, int y, const std::string& text, int scale) {
  for (std::size_t i = 0; i < text.size(); ++i) {
    if (text[i] == ' ') continue;
    const uint8_t* rows = glyph(text[i]);
    for (int row = 0; row < 7; ++row)
      for (int col = 0; col < 5; ++col)
        if (rows[row] & (0x10 >> col))
          for (int dy = 0; dy < scale; ++dy)
            for (int dx = 0; dx < scale; ++dx)
              setPixel(image, x + static_cast<int>(i) * 6 * scale + col * scale + dx, y + row * scale + dy, kInk);
  }
}

std::array<uint8_t, 3> toBytes(const Eigen::Vector3f& c) {
  std::array<uint8_t, 3> out{};
  for (int k = 0; k < 3; ++k) out[k] = static_cast<uint8_t>(std::lround(255.0f * std::clamp(c[k], 0.0f, 1.0f)));
  return out;
}

std::string formatValue(double value) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.3g", value);
  return buf;
}

// The orthographic camera: world → pixel coordinates (x right, y down) and depth (larger is nearer).
struct Camera {
  Eigen::Vector3d centre, right, up, toward_eye;
  double scale = 1.0;  // pixels per input unit
  double cx = 0.0, cy = 0.0;

  Camera(const SurfelSet& s, const RenderOptions& o, int plot_width, int plot_height) {
    const BoundingBox box = boundingBox(s.position);
    centre = 0.5 * (box.min + box.max);
    const double az = o.azimuth_deg * std::numbers::pi / 180.0, el = o.elevation_deg * std::numbers::pi / 180.0;
    toward_eye = Eigen::Vector3d(std::cos(el) * std::sin(az), std::sin(el), std::cos(el) * std::cos(az));
    right = Eigen::Vector3d(std::cos(az), 0.0, -std::sin(az));
    up = toward_eye.cross(right);
    double bound = 0.0;
    for (const Eigen::Vector3d& p : s.position) bound = std::max(bound, (p - centre).norm());
    if (bound == 0.0) bound = s.radius.empty() || s.radius[0] <= 0.0 ? 1.0 : s.radius[0];
    scale = kFitFraction * 0.5 * std::min(plot_width, plot_height) / bound;
    cx = 0.5 * plot_width;
    cy = 0.5 * plot_height;
  }
};

// One surfel in pixel units: centre, depth, the ellipse as the quadratic form
// qa dx² + 2 qb dx dy + qc dy² <= 1 in pixel offsets from the centre, and its final colour.
struct Splat {
  double x, y, depth;
  double qa, qb, qc;
  double half_height;        // of the ellipse's bounding box, pixels
  double slope_x, slope_y;   // depth change per pixel along screen x and y
  double max_offset;         // the disc's radius: depth never leaves depth ± max_offset
  std::array<uint8_t, 3> rgb;
};

Splat makeSplat(const Camera& camera, const Eigen::Vector3d& p, const Eigen::Vector3d& n, double radius) {
  const Eigen::Vector3d d = p - camera.centre;
  Splat s{};
  s.x = camera.cx + camera.scale * d.dot(camera.right);
  s.y = camera.cy - camera.scale * d.dot(camera.up);
  s.depth = camera.scale * d.dot(camera.toward_eye);
  const double nx = n.dot(camera.right), ny = -n.dot(camera.up), nz = n.dot(camera.toward_eye);
  const double nxy = std::hypot(nx, ny);
  // The minor axis lies along the projected normal (tx, ty), of length major · |nz|.
  const double tx = nxy > 1e-12 ? nx / nxy : 1.0, ty = nxy > 1e-12 ? ny / nxy : 0.0;
  const double major = std::max(camera.scale * radius, kMinSemiAxisPixels);
  const double minor = std::max(major * std::abs(nz), kMinSemiAxisPixels);
  const double inv_major2 = 1.0 / (major * major), inv_minor2 = 1.0 / (minor * minor);
  s.qa = ty * ty * inv_major2 + tx * tx * inv_minor2;
  s.qb = tx * ty * (inv_minor2 - inv_major2);
  s.qc = tx * tx * inv_major2 + ty * ty * inv_minor2;
  s.half_height = std::sqrt(s.qa / (s.qa * s.qc - s.qb * s.qb));
  // On the plane n · (q − p) = 0: depth offset = −(nx dx + ny dy) / nz.
  const double nz_safe = std::copysign(std::max(std::abs(nz), 1e-9), nz);
  s.slope_x = -nx / nz_safe;
  s.slope_y = -ny / nz_safe;
  s.max_offset = major;
  return s;
}

// Rasterises rows [y0, y1) of every splat, in surfel order; the nearest wins, ties keep the first.
// Each row of an ellipse is one span, solved from the quadratic form.
void rasteriseBand(const std::vector<Splat>& splats, int width, int y0, int y1, std::vector<float>& depth,
                   std::vector<int32_t>& owner) {
  for (std::size_t i = 0; i < splats.size(); ++i) {
    const Splat& s = splats[i];
    const int ya = std::max(y0, static_cast<int>(std::ceil(s.y - s.half_height - 0.5)));
    const int yb = std::min(y1 - 1, static_cast<int>(std::floor(s.y + s.half_height - 0.5)));
    for (int y = ya; y <= yb; ++y) {
      const double dy = y + 0.5 - s.y;
      const double discriminant = s.qb * s.qb * dy * dy - s.qa * (s.qc * dy * dy - 1.0);
      if (discriminant < 0.0) continue;
      const double root = std::sqrt(discriminant), mid = -s.qb * dy;
      const int xa = std::max(0, static_cast<int>(std::ceil(s.x + (mid - root) / s.qa - 0.5)));
      const int xb = std::min(width - 1, static_cast<int>(std::floor(s.x + (mid + root) / s.qa - 0.5)));
      for (int x = xa; x <= xb; ++x) {
        const double dx = x + 0.5 - s.x;
        const double offset = std::clamp(dx * s.slope_x + dy * s.slope_y, -s.max_offset, s.max_offset);
        const auto z = static_cast<float>(s.depth + offset);
        const std::size_t pixel = static_cast<std::size_t>(y) * width + x;
        if (z > depth[pixel]) {
          depth[pixel] = z;
          owner[pixel] = static_cast<int32_t>(i);
        }
      }
    }
  }
}

std::string propertyList(const SurfelSet& s) {
  std::string names;
  for (const ExtraProperty& p : s.extra) names += (names.empty() ? "" : ", ") + p.name;
  return names.empty() ? "the set has no extra properties" : "the set has: " + names;
}

// The range an attribute is mapped over: the given ends, the others from the data (minimum, 99th percentile).
Status attributeRange(const std::vector<double>& values, const RenderOptions& o, double& lo, double& hi) {
  std::vector<double> finite;
  for (double v : values)
    if (std::isfinite(v)) finite.push_back(v);
  std::sort(finite.begin(), finite.end());
  lo = o.attribute_min;
  hi = o.attribute_max;
  if (std::isnan(lo)) lo = finite.empty() ? 0.0 : finite.front();
  if (std::isnan(hi)) {
    hi = finite.empty() ? 1.0 : finite[static_cast<std::size_t>(kRobustQuantile * (finite.size() - 1))];
    if (hi <= lo && !finite.empty()) hi = finite.back();
  }
  if (!std::isfinite(lo) || !std::isfinite(hi) || hi < lo)
    return Status(ErrorCode::kInvalidArgument, "render: attribute range [" + formatValue(lo) + ", " +
                                                   formatValue(hi) + "] is not an interval");
  return Status();
}

constexpr int kLegendMargin = 4, kLegendBarWidth = 8;  // font pixels

int legendWidth(double lo, double hi, int font) {
  return font * (3 * kLegendMargin + kLegendBarWidth) +
         std::max(textWidth(formatValue(lo), font), textWidth(formatValue(hi), font));
}

// A colour bar on the right `strip` columns, `hi` at the top, with the title above it.
void drawLegend(Image& image, const std::string& title, double lo, double hi, int font, int strip) {
  const int margin = kLegendMargin * font, bar_width = kLegendBarWidth * font;
  const int bar_x = image.width - strip + margin, top = image.height / 10, bottom = image.height - image.height / 10;
  for (int y = top; y <= bottom; ++y) {
    const auto rgb = toBytes(attributeColor(bottom > top ? double(bottom - y) / (bottom - top) : 0.5));
    for (int x = bar_x; x < bar_x + bar_width; ++x)
      setPixel(image, x, y, (x == bar_x || x == bar_x + bar_width - 1 || y == top || y == bottom) ? kInk : rgb.data());
  }
  const int label_x = bar_x + bar_width + margin;
  drawText(image, label_x, top - 7 * font / 2, formatValue(hi), font);
  drawText(image, label_x, bottom - 7 * font / 2, formatValue(lo), font);
  drawText(image, image.width - margin - textWidth(title, font), top - 7 * font - 2 * margin, title, font);
}

}  // namespace

Eigen::Vector3f attributeColor(double t) {
  constexpr int kSegments = sizeof kColorMap / sizeof kColorMap[0] - 1;
  const double u = std::clamp(std::isfinite(t) ? t : 0.0, 0.0, 1.0) * kSegments;
  const int k = std::min(static_cast<int>(u), kSegments - 1);
  const auto f = static_cast<float>(u - k);
  return (1.0f - f) * kColorMap[k] + f * kColorMap[k + 1];
}

Result<Image> renderSurfels(const SurfelSet& input, const RenderOptions& o, RenderReport* report) {
  using Coloring = RenderOptions::Coloring;
  if (input.empty()) return Status(ErrorCode::kInvalidArgument, "render: the surfel set is empty");
  if (o.width < 1 || o.height < 1 || o.width > kMaxSide || o.height > kMaxSide)
    return Status(ErrorCode::kInvalidArgument, "render: cannot render a " + std::to_string(o.width) + "x" +
                                                   std::to_string(o.height) + " image (1.." +
                                                   std::to_string(kMaxSide) + " pixels per side)");
  if (!std::isfinite(o.azimuth_deg) || !std::isfinite(o.elevation_deg))
    return Status(ErrorCode::kInvalidArgument, "render: the view angles must be finite");
  Coloring coloring = o.coloring;
  if (coloring == Coloring::kAuto)
    coloring = !o.attribute.empty() ? Coloring::kAttribute : input.hasColors() ? Coloring::kColor : Coloring::kShading;
  if (coloring == Coloring::kColor && !input.hasColors())
    return Status(ErrorCode::kInvalidArgument, "render: colouring by colour, but the set has no colours");
  const ExtraProperty* attribute = nullptr;
  if (coloring == Coloring::kAttribute) {
    if (o.attribute.empty())
      return Status(ErrorCode::kInvalidArgument, "render: colouring by attribute needs its name; " + propertyList(input));
    attribute = input.findExtra(o.attribute);
    if (!attribute)
      return Status(ErrorCode::kInvalidArgument,
                    "render: no property '" + o.attribute + "' to colour by; " + propertyList(input));
  }
  double lo = NAN, hi = NAN;
  if (attribute)
    if (Status s = attributeRange(attribute->values, o, lo, hi); !s.ok()) return s;

  SurfelSet completed;
  const bool complete = input.hasNormals() && input.hasRadii();
  if (!complete) {
    completed.position = input.position;
    completed.normal = input.normal;
    completed.radius = input.radius;
    if (Status s = completeAttributes(completed); !s.ok()) return s;
  }
  const SurfelSet& s = complete ? input : completed;

  const int font = std::max(1, std::min(o.width, o.height) / 300);
  int strip = 0;
  if (attribute && o.legend) strip = std::min(o.width / 2, legendWidth(lo, hi, font));
  const Camera camera(s, o, o.width - strip, o.height);

  const std::size_t n = s.size();
  std::vector<Splat> splats(n);
  for (std::size_t i = 0; i < n; ++i) {
    splats[i] = makeSplat(camera, s.position[i], s.normal[i], s.radius[i]);
    const double facing = std::abs(s.normal[i].dot(camera.toward_eye));
    const auto shade = static_cast<float>(o.ambient + (1.0 - o.ambient) * facing);
    Eigen::Vector3f color;
    switch (coloring) {
      case Coloring::kColor: color = input.color[i] * shade; break;
      case Coloring::kNormal: color = (0.5 * (s.normal[i] + Eigen::Vector3d::Ones())).cast<float>(); break;
      case Coloring::kAttribute: {
        const double v = attribute->values[i];
        const auto light = static_cast<float>(kAttributeAmbient + (1.0 - kAttributeAmbient) * facing);
        color = (std::isfinite(v) ? attributeColor(hi > lo ? (v - lo) / (hi - lo) : 0.5) : kMissingValueGrey) * light;
        break;
      }
      default: color = kLightGrey * shade; break;
    }
    splats[i].rgb = toBytes(color);
  }

  const std::size_t pixels = static_cast<std::size_t>(o.width) * o.height;
  std::vector<float> depth(pixels, -std::numeric_limits<float>::infinity());
  std::vector<int32_t> owner(pixels, -1);
  const int bands = (o.height + kBandRows - 1) / kBandRows;
#pragma omp parallel for schedule(dynamic)
  for (int band = 0; band < bands; ++band)
    rasteriseBand(splats, o.width, band * kBandRows, std::min(o.height, (band + 1) * kBandRows), depth, owner);

  Image image{o.width, o.height, std::vector<uint8_t>(3 * pixels, kBackground)};
  std::size_t drawn = 0;
  for (std::size_t p = 0; p < pixels; ++p) {
    if (owner[p] < 0) continue;
    ++drawn;
    std::copy(splats[owner[p]].rgb.begin(), splats[owner[p]].rgb.end(), &image.rgb[3 * p]);
  }
  if (strip > 0) drawLegend(image, o.legend_title.empty() ? o.attribute : o.legend_title, lo, hi, font, strip);
  if (report) *report = {n, drawn, lo, hi, !complete};
  return image;
}

}  // namespace surfelwave
