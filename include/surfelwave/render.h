// Rendering surfel sets to images: z-buffered elliptical splats seen by an orthographic camera,
// coloured by the surfels' colours, a scalar property through a colour map (with a legend),
// their normals, or plain shading.
#pragma once

#include <cmath>
#include <cstddef>
#include <string>

#include "surfelwave/io.h"
#include "surfelwave/status.h"
#include "surfelwave/surfel_set.h"

namespace surfelwave {

struct RenderOptions {
  enum class Coloring {
    kAuto,       // the attribute when one is named, else the colours when present, else kShading
    kColor,      // the surfel colours, shaded (kInvalidArgument when the set has none)
    kAttribute,  // `attribute` through the colour map, lightly shaded, with a legend
    kNormal,     // RGB = (n + 1) / 2 of the world-space normal, unshaded
    kShading,    // light grey, shaded
  };
  int width = 800, height = 800;  // pixels, 1..16384 each
  // The camera sits on the sphere around the bounding-box centre at this azimuth (about +y, 0 looks
  // from +z) and elevation (towards +y); y is up on screen. The bounding sphere fills 90% of the view.
  double azimuth_deg = 30.0, elevation_deg = 20.0;
  Coloring coloring = Coloring::kAuto;
  std::string attribute;  // name of an extra property, for kAttribute / kAuto
  // Values mapped to the colour map's ends (clamped beyond); NaN: the data's minimum and 99th percentile.
  double attribute_min = NAN, attribute_max = NAN;
  bool legend = true;        // with an attribute: a colour bar with its range on the right
  std::string legend_title;  // empty: the attribute's name
  double ambient = 0.25;     // shade = ambient + (1 - ambient) |n · view| (headlight, two-sided)
};

struct RenderReport {
  std::size_t surfels = 0;       // splats drawn (all surfels of the set)
  std::size_t drawn_pixels = 0;  // pixels covered by a splat
  double attribute_min = NAN, attribute_max = NAN;  // the range mapped, when colouring by an attribute
  bool estimated_attributes = false;  // normals or radii were missing and estimated (completeAttributes)
};

// Renders `surfels` to a width × height RGB image on a white background. Each surfel is a disc of its
// radius (estimated from neighbour spacing when the set has none) in the plane of its normal (also
// estimated when absent), rasterised as an ellipse with a depth test against the disc plane at each
// pixel centre; back faces are drawn too, so open surfaces show. Deterministic, identical for any
// thread count. Fails with kInvalidArgument for an empty set, a bad size, kColor without colours,
// or an attribute the set does not have (the message lists those it has). Cost: O(N + pixels
// covered by splats), parallel over image bands.
Result<Image> renderSurfels(const SurfelSet& surfels, const RenderOptions& options = {},
                            RenderReport* report = nullptr);

// The colour map used for attributes at t in [0, 1] (clamped): dark blue, cyan, yellow, dark red.
Eigen::Vector3f attributeColor(double t);

}  // namespace surfelwave
