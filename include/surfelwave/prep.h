// Preparing surfel sets: meshes to surfels, area-uniform blue-noise sampling (surfelize),
// normal and radius estimation, neighbour spacing.
#pragma once

#include <cstddef>
#include <cstdint>
#include <string>

#include "surfelwave/io.h"
#include "surfelwave/status.h"
#include "surfelwave/surfel_set.h"

namespace surfelwave {

// One surfel per vertex that a triangle references (unreferenced vertices are dropped and
// counted in report->unreferenced_dropped). Normal: the OBJ vn of the corners when present,
// else the area-weighted sum of incident face normals. Radius: longest incident edge / sqrt(3)
// (covers the circumcentre of any triangle whose largest angle is at most 120 degrees, and
// makes every mesh edge a spheres-of-influence edge). Colour: vertex colour when present,
// else the mean texture colour over the vertex's corners when the mesh has a texture.
// A mesh without triangles is returned as its vertices unchanged.
Result<SurfelSet> meshToSurfels(const Mesh& mesh, ReadReport* report = nullptr);

struct SurfelizeOptions {
  std::size_t count = 100000;
  uint64_t seed = 1;
  // Candidates drawn per output sample before weighted sample elimination (Yuksel 2015).
  double oversampling = 5.0;
};

// `count` surfels spread uniformly by area with blue-noise spacing, normals of the faces they
// lie on (outward for a consistently oriented mesh), colour by bilinear lookup of the texture
// at the sample's UV when the mesh has one (else interpolated vertex colours), radius from the
// sample spacing (the same rule as estimateRadii). Deterministic for a given seed.
Result<SurfelSet> surfelize(const Mesh& mesh, const SurfelizeOptions& options = {});

// Bilinear lookup of an image at (u, v) in [0,1]^2, v axis up (OBJ convention), clamped at
// the borders, wrapping for u, v outside [0, 1]. Linear [0,1] RGB.
Eigen::Vector3f sampleTexture(const Image& image, double u, double v);

struct NormalOptions {
  int neighbours = 16;  // k of the PCA neighbourhood
};
// PCA normals over the k nearest neighbours, oriented consistently by propagation along a
// minimum spanning tree of the neighbour graph (Hoppe et al. 1992), then flipped as a whole so
// that they point away from the centroid on average (outward for closed shapes).
Status estimateNormals(SurfelSet& surfels, const NormalOptions& options = {});

struct RadiusOptions {
  int neighbours = 6;  // radius = distance to the k-th nearest other surfel
};
Status estimateRadii(SurfelSet& surfels, const RadiusOptions& options = {});

struct SplatFitOptions {
  int normal_neighbours = 8;  // k of the PCA neighbourhood, the surfel itself included
  int radius_neighbour = 6;   // the radius is at most the distance to the k-th nearest other surfel
};
// For surfels made from the vertices of a mesh whose triangles may span gaps (a decoded grid):
// each normal becomes the PCA normal of the nearest surfels, on the side of the normal it had,
// and each radius at most the distance to the radius_neighbour-th nearest other surfel.
Status fitSplatsToNeighbours(SurfelSet& surfels, const SplatFitOptions& options = {});

// Fills normals and radii when absent; appends "normal" / "radius" to report->estimated.
Status completeAttributes(SurfelSet& surfels, ReadReport* report = nullptr);

// Median over surfels of the distance to the nearest other surfel (0 for fewer than 2).
double medianSpacing(const SurfelSet& surfels);

// The topology of a triangle mesh, from its faces (unreferenced vertices do not count).
struct MeshTopology {
  std::size_t components = 0;          // pieces joined by faces
  std::size_t boundary_loops = 0;      // groups of connected boundary edges (edges with one face)
  std::size_t boundary_edges = 0;
  std::size_t non_manifold_edges = 0;  // edges with more than two faces
  std::ptrdiff_t euler = 0;            // χ = V − E + F
  int genus = -1;                      // (2 − boundary loops − χ) / 2 for one manifold piece, else −1
};
MeshTopology meshTopology(const Mesh& mesh);
// "genus 1, Euler characteristic 0, 0 boundary loops, 1 component".
std::string describeTopology(const MeshTopology& topology);
// Its middle part, which describeSurfelTopology shares: "Euler characteristic 0, 0 boundary loops".
std::string describeEulerAndBoundary(const MeshTopology& topology);

// Reads any supported file as surfels: meshes through meshToSurfels, then completeAttributes.
// A file with faces also gives its topology in *topology (else topology->components = 0).
Result<SurfelSet> loadSurfels(const std::string& path, ReadReport* report = nullptr, MeshTopology* topology = nullptr);

}  // namespace surfelwave
