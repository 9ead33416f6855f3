// Sphere subdivisions of the paper: the 2SP generator (60 faces) and the SPP
// generator (20 faces), refined 4x per level by projected edge midpoints, plus
// the geometry (corner, centre, area) and the implicit topology (vertices,
// edges, neighbours) of every patch, all computed from the PatchId alone.
//
// Coordinates. Right-handed world; the unit sphere centred at the origin.
// Directions are glm::dvec3; corners are unit vectors (up to rounding).
//
// Generators.
//   k2SP: the pentakis dodecahedron derived from the icosahedron: each face
//         joins one icosahedron vertex to the centroids (projected) of two
//         icosahedron faces adjacent around it. 60 faces, tag = 5 * v + i for
//         icosahedron vertex v (0..11) and the i-th (counter-clockwise) pair of
//         its faces; corner 0 is the icosahedron vertex. (docs/geometry.md: the
//         literal 3-per-icosahedron-face reading gives obtuse faces and does
//         not reproduce the paper's 97-107% area spread; this one does.)
//   kSPP: the icosahedron, 20 faces (tags in a fixed lexicographic order of
//         their vertex indices). SPP "pencils" are these patches.
//   The icosahedron is the one with vertices (0, +-1, +-phi), (+-1, +-phi, 0),
//   (+-phi, 0, +-1), normalised.
//
// Refinement. Midpoint(a, b) = normalize(a + b) (components below 2^-150
// flushed to zero, see predicates.h); the level-L vertices of a top-level face
// form a triangular grid, and every vertex is a fixed function of the two
// endpoints of the edge it was born on, so a vertex shared by several patches
// (or top-level faces) has bit-identical coordinates from every side.
//
// Partition and tie rule. At every level L the patches are the closed cones
// spanned by their three computed corners. A direction p belongs to the patch
// whose three edge planes it is on the inner side of, evaluated EXACTLY
// (predicates.h: the sign of det(p, u, v) for the computed doubles, no
// tolerance) with symbolic perturbation for exact zeros: p is treated as
// p + e*(1, e, e^2) for an infinitesimal e. Since all patches around a vertex
// share that vertex's bit-identical coordinates, this is a partition: every
// nonzero finite direction lies in exactly one patch at every level, including
// points exactly on edges and vertices. The hierarchy nests up to rounding:
// Locate(p, L).Parent() == Locate(p, L-1) except for points within a few
// 1e-16 rad of an edge (a child's outer edge uses the rounded midpoint, not the
// parent's exact arc).
//
// Vertex ids (equivalent to the paper's fig. 5 "cut and tip" grid): the
// level-L vertex at grid point (i, j), i, j >= 0, i + j <= n = 2^L, of top face
// F is corner0 + i/n (corner1 - corner0) + j/n (corner2 - corner0) in grid
// terms. A vertex on a top-level edge or corner has several (F, i, j); the
// canonical one has the smallest F. Bit layout:
//   VertexId = [level : 5][face : 6][i : 25][j : 25]   (bits 60..0; 63..61 = 0)
// Edge ids (fig. 4 "per generation"): a level-L edge is named by the level-L+1
// vertex at its midpoint: EdgeId = [level+1 vertex id], odd grid coordinates
// in at least one of i, j, i+j tell its direction.
#pragma once

#include <array>
#include <cstdint>
#include <optional>
#include <string_view>

#include <glm/glm.hpp>

#include "common/geometry/patch_id.h"

namespace lf::geometry {

enum class Generator : uint8_t { k2SP, kSPP };

// "2sp" / "spp".
const char* GeneratorName(Generator g);
std::optional<Generator> ParseGenerator(std::string_view name);

constexpr int TopFaces(Generator g) { return g == Generator::k2SP ? 60 : 20; }
// F * 4^level.
constexpr uint64_t PatchCount(Generator g, int level) {
  return static_cast<uint64_t>(TopFaces(g)) << (2 * level);
}
// Edges of the level-L mesh: 3/2 * patches; vertices: patches / 2 + 2.
constexpr uint64_t VertexCount(Generator g, int level) { return PatchCount(g, level) / 2 + 2; }

using Corners = std::array<glm::dvec3, 3>;

// normalize(a + b), components of magnitude < 2^-150 flushed to zero.
glm::dvec3 Midpoint(const glm::dvec3& a, const glm::dvec3& b);

// The top-level face's corners. REQUIRES: 0 <= face < TopFaces(g).
const Corners& TopCorners(Generator g, int face);
// The patch's corners, counter-clockwise from outside. O(level).
// REQUIRES: id.IsValid(TopFaces(g)).
Corners PatchCorners(Generator g, PatchId id);
// The children's corners in slot order, from the parent's corners.
std::array<Corners, 4> ChildCorners(const Corners& parent);

// Centre direction: the normalised vertex centroid normalize(a + b + c). (This
// is the "centre" that reproduces the paper's SPP angular radii.)
glm::dvec3 Centre(const Corners& c);
// Exact-formula spherical area (solid angle) of the triangle: the
// Van Oosterom-Strackee form 2 * atan2(|det(a,b,c)|, 1 + a.b + b.c + c.a),
// accurate for tiny triangles. Inputs: unit vectors.
double SphericalArea(const Corners& c);
// Largest angle (radians) from Centre(c) to a corner.
double AngularRadius(const Corners& c);
// Angle between two unit vectors, accurate at all angles (atan2 form).
double Angle(const glm::dvec3& a, const glm::dvec3& b);

// ---- Implicit topology -----------------------------------------------------

class VertexId {
 public:
  constexpr VertexId() : id_(~uint64_t{0}) {}
  constexpr explicit VertexId(uint64_t id) : id_(id) {}
  static constexpr VertexId None() { return VertexId(); }
  // Not canonicalised. REQUIRES: 0 <= level <= kMaxLevel, i, j >= 0, i + j <= 2^level.
  static constexpr VertexId FromFaceGrid(int level, int face, uint32_t i, uint32_t j) {
    return VertexId((uint64_t(level) << 56) | (uint64_t(face) << 50) | (uint64_t(i) << 25) | j);
  }
  constexpr uint64_t id() const { return id_; }
  constexpr bool is_none() const { return id_ == ~uint64_t{0}; }
  constexpr int level() const { return static_cast<int>(id_ >> 56); }
  constexpr int face() const { return static_cast<int>((id_ >> 50) & 63); }
  constexpr uint32_t i() const { return static_cast<uint32_t>((id_ >> 25) & 0x1FFFFFF); }
  constexpr uint32_t j() const { return static_cast<uint32_t>(id_ & 0x1FFFFFF); }
  constexpr bool operator==(const VertexId&) const = default;
  constexpr auto operator<=>(const VertexId&) const = default;

 private:
  uint64_t id_;
};

class EdgeId {
 public:
  constexpr EdgeId() = default;
  // REQUIRES: `midpoint` is a canonical vertex of level >= 1 that is not a
  // vertex of the level below.
  constexpr explicit EdgeId(VertexId midpoint) : mid_(midpoint) {}
  constexpr VertexId midpoint() const { return mid_; }
  constexpr int level() const { return mid_.level() - 1; }
  constexpr uint64_t id() const { return mid_.id(); }
  constexpr bool operator==(const EdgeId&) const = default;
  constexpr auto operator<=>(const EdgeId&) const = default;

 private:
  VertexId mid_;
};

// The canonical id of a vertex given in any face's grid coordinates.
VertexId CanonicalVertex(Generator g, VertexId v);
// Unit position of a vertex. O(level).
glm::dvec3 VertexPosition(Generator g, VertexId v);
// Canonical corner vertices of a patch, in corner order.
std::array<VertexId, 3> PatchVertices(Generator g, PatchId id);
// Canonical edges of a patch; edge k is opposite corner k.
std::array<EdgeId, 3> PatchEdges(Generator g, PatchId id);
// The two canonical endpoint vertices of an edge.
std::array<VertexId, 2> EdgeVertices(Generator g, EdgeId e);
// The patch sharing edge k (opposite corner k) of `id`, at the same level.
PatchId Neighbour(Generator g, PatchId id, int edge);
// The patches around a vertex at its level, counter-clockwise seen from
// outside, starting with the smallest id. Returns the count (5 or 6; valence 5
// only at icosahedron vertices).
inline constexpr int kMaxValence = 6;
int PatchesAroundVertex(Generator g, VertexId v, std::array<PatchId, kMaxValence>* out);

}  // namespace lf::geometry
