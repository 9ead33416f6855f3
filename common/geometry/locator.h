// Point to patch: which patch of a level contains a direction.
//
//   Locator loc(Generator::k2SP, /*max_level=*/6);
//   PatchId id = loc.Locate({0.3, -0.2, 0.93}, 6);   // None() for NaN/inf/zero
//
// The answer is the partition of sphere.h: exact predicates, the tie rule
// p + e*(1, e, e^2), so each nonzero finite direction gets exactly one patch.
// Input need not be unit length (only its direction matters); NaN, infinite
// or zero input returns PatchId::None(); components below 2^-500 of the
// largest are treated as zero (predicates.h).
//
// Fast path (the paper's compact space subdivision):
//   1. Cells: a uniform grid of G^3 cubic cells per octant of [-1, 1]^3; only
//      the cells that the unit sphere's surface crosses are kept, in a linear
//      array addressed row by row: for row (x, y), first_z[x][y] is the
//      smallest z-cell kept and row_start[x][y] the number of kept cells before
//      the row. The octant symmetry (reflections x, y, z -> -x, -y, -z map the
//      sphere and the cell grid to themselves) lets one octant's tables address
//      all eight octants: cell = octant * cells_per_octant + row_start + z - first_z.
//      The point is located by its projection onto the unit sphere, so points
//      off the surface use the cell their direction crosses.
//   2. Each cell stores a start patch: the deepest common ancestor (level <=
//      kCellLevel, the paper's refined level 3) of the level-kCellLevel
//      patches of the cell's corners and centre, or, where those lie in
//      different top-level faces, a short list of candidate top-level faces,
//      tested exactly.
//   3. Descent: at most 3 side-of-plane tests per level against the centre
//      child's edges, with the midpoints of levels < kTableLevels taken from
//      per-level tables (the cached boundary geometry; no topology stored)
//      and computed on the fly deeper.
//   4. Check: the final patch's remaining edges are tested exactly; in the
//      rare case (points within ~1e-16 rad of an edge, where the hierarchy
//      does not nest exactly) the locator walks to the neighbour across the
//      failing edge until all three tests pass.
// Float fast path (tried first by Locate for levels <= kFastLevels and by
// LocateWithHint; anything it cannot decide goes to the exact path above, so
// the answers are identical):
//   - a finer grid (kFastCellsPerOctantAxis^3 cells per octant, same row/octant
//     addressing) whose cells store the deepest patch (level <= kFastLevels)
//     that contains all 8 cell corners with margin 2e-6 (unit dot products),
//     i.e. every direction of the cell; cells across top-face edges store the
//     top faces no single edge plane excludes;
//   - per-level tables of the centre child's 3 edge planes as float unit
//     normals (36 B per patch, levels < kFastLevels) and of each patch's own
//     3 edge planes (hint ancestors, candidate top faces);
//   - descent = 3 float dot products per level, branch-free slot choice.
//   Error bound: the float direction u (double normalisation, rounded) and the
//   float normals are each within ~1.2e-7 of the exact unit vectors, and the
//   float dot product adds <= 1.8e-7, so |computed - exact| <= 4.2e-7 < 1e-6.
//   A decision is taken only if every |dot| > 1e-6; the planes of deeper
//   patches along the same edge (rounded midpoints) deviate by < 1e-14, so
//   every accepted test has the sign of the exact predicate on the answer's
//   own edges: the answer is the exact partition's patch (ties cannot occur
//   at that margin). Fallback rate: a few 1e-4 per point at level 6.
//   A point whose float test falls within the bound at some step of the
//   descent takes the exact descent from the patch reached just before that
//   step (every test above it was decided, so the point is inside it with
//   margin), not from its cell (ExactFrom).
//   LocateWithHint first tests the parent of its last fast answer, then the
//   grandparent (their own float edge planes, the same bound): a point
//   robustly inside one descends from there.
// Batched location (LocateBatch): the float fast path above for blocks of
// 64 points in three passes: (1) float directions and fine-grid cells for the
// whole block (independent loads, so the cache misses of random points
// overlap), (2) the descent, 8 lanes at a time with AVX2 gathers of the
// centre-plane tables (runtime dispatch; a scalar loop otherwise), (3) the
// answers; a lane whose cell is a candidate-face list, whose float test fell
// within the bound or whose input is extreme takes Locate (float then exact),
// and levels past kFastLevels finish with the exact descent, so the answers
// are Locate's. The AVX2 dots use fused multiply-add: the error bound above
// holds for them too (one rounding fewer).
// The AVX-512 kernel (kAuto where the CPU has avx512f) takes blocks of 256
// points, every pass 16 lanes wide: directions in double (8 points from 3
// loads and two-source permutes; 1/sqrt by rsqrt14 and two Newton steps),
// the fine-grid row and cell as gathers. Then the top-face symmetry: every
// top face f of both generators is a rotation R_f of face 0 (corners in
// order) and its patches' planes are R_f of face 0's (checked at build to
// 1e-9, else the kernel keeps the per-face tables), so each point is
// rotated by R_f^T in float (bound 2e-6 instead of 1e-6 for the extra
// rounding) and descends face 0's tables (49 KB to level 5 instead of
// 2.2 MB). Its start is the deeper of the fine cell's and a 512^2 grid's
// over face 0's gnomonic projection (cells padded by 1e-5 and kept on one
// side of every centre plane with margin; about one step to level 6). The
// descent keeps four 16-lane streams full from the block's queue of
// undecided points: a lane that reaches the level scatters its answer and
// takes the next point (expand), so the 9 gathers of a step run full.
// Candidate-face lanes take the listed face robustly containing them
// (scalar) and join the queue at level 0.
// Brute force (LocateBruteForce): tests all top-level faces exactly, then
// descends keeping every child that contains the point within 1e-12 rad and
// returns the one that contains it exactly: an independent reference.
//
// Deepest exact level: the predicates are exact, so classification is exact
// at every level <= kMaxLevel (24, set by the id widths): the float fast path
// only decides where its error bound proves the exact sign, everything else is
// decided by the exact predicates in double. Tested: fast == brute force and exact containment for 10^6
// random points per level at 0..8, 3,000 at 10, 12, 16, 20, 24; corner triangles
// stay positively oriented at level 24. The filter's exact fallback runs for
// 0 of 200,000 random points at levels 6 and 12 and 5e-6 per point at level 24.
//
// Thread-safety: a Locator is immutable after construction; Locate may be
// called from any number of threads.
#pragma once

#include <array>
#include <cstdint>
#include <memory>
#include <vector>

#include <glm/glm.hpp>

#include "common/geometry/patch_id.h"
#include "common/geometry/predicates.h"
#include "common/geometry/sphere.h"

namespace lf::geometry {

class Locator {
 public:
  static constexpr int kCellsPerOctantAxis = 64;  // G
  static constexpr int kCellLevel = 3;
  static constexpr int kTableLevels = 6;  // midpoint tables for levels 0..5
  // Float fast path: cells of the fine grid, float plane tables for levels
  // 0..kFastLevels-1 (answers at levels <= kFastLevels without exact work).
  static constexpr int kFastCellsPerOctantAxis = 128;
  static constexpr int kFastLevels = 6;
  // LocateWithHint tries the ancestors up to this many levels above the last
  // answer (parent first).
  static constexpr int kHintLevelsUp = 2;

  // Builds the tables for queries up to `max_level`.
  // REQUIRES: 0 <= max_level <= kMaxLevel.
  Locator(Generator g, int max_level);

  Generator generator() const { return g_; }
  int max_level() const { return max_level_; }

  // The patch at `level` containing direction p; None() for NaN/inf/zero p or
  // a level outside [0, max_level()].
  PatchId Locate(const glm::dvec3& p, int level) const;
  // Coherent queries (rasters): the hint holds the last fast answer (level
  // min(L, kFastLevels)); when p is robustly inside its parent, else its
  // grandparent (their own float edge planes, the float bound), the descent
  // starts there; else the full fast path. For the exact path the hint keeps
  // the last two exact answers with their corners and edge planes. Same
  // answers as Locate. Updates the hint. A default Hint is empty.
  struct HintEntry {
    PatchId id;
    Corners corners;
    std::array<EdgePlane, 3> planes;
  };
  struct Hint : HintEntry {
    HintEntry second;
    // Fast path (see "Float fast path" above): the dense index of the last
    // fast answer; fast_query_level is the level of the query that set it
    // (-1: empty).
    int8_t fast_query_level = -1;
    uint32_t fast_dense = 0;
  };
  PatchId LocateWithHint(const glm::dvec3& p, int level, Hint* hint) const;
  // Batched: out[i] = Locate(p[i], level) for i in [0, n) (same answers; see
  // "Batched location" above). Rows of a raster or a builder's sample grid go
  // here. `path` selects the kernel (kAuto: AVX2 when the CPU has it); tests
  // and benchmarks compare them.
  // kAuto: AVX-512 when the CPU has it, else AVX2, else scalar; a kernel the
  // CPU lacks falls back to the next one down (kAvx512 -> kAvx2 -> kScalar).
  enum class BatchPath { kAuto, kScalar, kAvx2, kAvx512 };
  void LocateBatch(const glm::dvec3* p, size_t n, int level, PatchId* out, BatchPath path = BatchPath::kAuto) const;
  // True if this CPU runs the AVX2 batch kernel.
  static bool HasAvx2();
  // True if this CPU runs the AVX-512 batch kernel (kAuto uses it).
  static bool HasAvx512();
  // The kernel `path` runs on this CPU (kAuto resolved, fallbacks applied).
  static BatchPath ResolveBatchPath(BatchPath path);
  // Reference: from all top-level faces (see above).
  PatchId LocateBruteForce(const glm::dvec3& p, int level) const;

  // True if direction p is inside the closed patch (exact, with the tie rule).
  bool Contains(const glm::dvec3& p, PatchId id) const;
  // The corners of `id` (the same doubles as PatchCorners), from the cached
  // midpoint tables where it can. REQUIRES: id valid, id.level() <= max_level().
  // Use this, not a Hint's fields, for the corners of a returned patch: the
  // fast path answers without refreshing the hint's exact-path entries.
  Corners CornersOf(PatchId id) const;

  size_t cell_count() const { return cells_.size(); }
  size_t table_bytes() const;

 private:
  int CellOf(const glm::dvec3& p) const;
  PatchId TopFaceExact(const Direction& d, const uint8_t* faces, int count) const;
  PatchId Locate(const Direction& d, int level) const;
  // Descends from `id` (corners c; `unknown` = bit mask of its edges not yet
  // tested) to `level`, checks, and walks if needed.
  PatchId Descend(const Direction& d, PatchId id, Corners c, int unknown, int level) const;
  PatchId Walk(const Direction& d, PatchId id, int failed_edge) const;
  static bool Inside(const Direction& d, const Corners& c);

  // Float fast path.
  struct FPlanes {  // three unit plane normals, structure of arrays
    float x[3], y[3], z[3];
  };
  struct FastDir {
    float x, y, z;
  };
  struct FastRow {
    int32_t start;
    int16_t first_z, last_z;
  };
  // Double unit normals of the centre planes per level (for the fine cells).
  using CentreNormals = std::vector<std::vector<std::array<glm::dvec3, 3>>>;
  void BuildFast();
  void BuildFastPlanes(CentreNormals* centre_d, std::array<glm::dvec3, 3 * kMaxTopFaces>* own_top);
  void BuildFastRows();
  void BuildFastCells(const CentreNormals& centre_d, const std::array<glm::dvec3, 3 * kMaxTopFaces>& own_top);
  void BuildFastSymmetry(const CentreNormals& centre_d);
  void BuildFaceGrid(const CentreNormals& centre_d);
  // Dense index at `level` (<= fast_levels_) of the patch containing u, or
  // false if some test was within the error bound.
  bool FastLocate(const FastDir& u, int level, uint32_t* dense) const;
  bool FastDescend(const FastDir& u, int k, uint32_t* dense, int level) const;
  // FastDescend stopping at the first test within the bound: returns the
  // level reached (`level` when done; -1 from FastLocateRobust where the
  // cell or top-face stage failed), *dense the patch there, which robustly
  // contains u (every test above it was decided).
  int FastDescendRobust(const FastDir& u, int k, uint32_t* dense, int level) const;
  int FastLocateRobust(const FastDir& u, int level, uint32_t* dense) const;
  // Locate's exact descent from the patch (k, dense) the float path proved
  // to contain p (the exact fallback of points near a deeper edge).
  PatchId ExactFrom(const glm::dvec3& p, int k, uint32_t dense, int level) const;
  // Dense index at lv (<= fast_levels_) from an ancestor of `last` (a dense
  // index at lv) robustly containing u; false if none does or a test fell
  // within the bound.
  bool CoherentFast(const FastDir& u, int lv, uint32_t last, uint32_t* dense) const;
  // Batch kernels: one block of at most kBatchBlock points.
  static constexpr int kBatchBlock = 64;
  void LocateBlock(const glm::dvec3* p, int n, int level, PatchId* out, bool avx2) const;
  // AVX-512: every pass 16 lanes wide (gathers of the rows, cells and plane
  // entries); the descent keeps 16-lane streams full from a queue of the
  // block's undecided points (see "Batched location").
  static constexpr int kAvx512Block = 256;
  struct Avx512Lanes;  // the block's lanes (locator.cc)
  void LocateBlockAvx512(const glm::dvec3* p, int n, int level, PatchId* out) const;
  static void Avx512Directions(const glm::dvec3* p, int n, Avx512Lanes* b);
  void Avx512Cells(int n, int level, Avx512Lanes* b) const;
  void Avx512FaceStarts(int level, Avx512Lanes* b) const;
  void Avx512Descend(int level, Avx512Lanes* b) const;
  // Descends lanes [0, n) from (start[i], dense[i]) to `level`; ok[i] cleared
  // where a test fell within the float bound.
  void FinishBlock(const glm::dvec3* p, int n, int level, const uint32_t* dense, const uint8_t* ok,
                   PatchId* out) const;
  void DescendLanesScalar(const float* ux, const float* uy, const float* uz, const int32_t* start, uint32_t* dense,
                          uint8_t* ok, int n, int level) const;
  // Float directions of p[0..m) (m <= 8) into 8 lanes on AVX2, ok[j] = 1
  // where FastPrepareImpl would succeed (the same floats).
  static void DirectionsAvx2(const glm::dvec3* p, int m, float* ux, float* uy, float* uz, uint8_t* ok);
  void DescendLanesAvx2(const float* ux, const float* uy, const float* uz, const int32_t* start, uint32_t* dense,
                        uint8_t* ok, int n, int level) const;
  PatchId FinishFast(const glm::dvec3& p, int lv, uint32_t dense, int level) const;
  int fast_levels_ = 0;
  std::vector<FPlanes> fast_tables_;          // centre planes, then own planes
  std::array<const FPlanes*, kFastLevels + 1> centre_{};  // centre_[k][dense]
  std::array<const FPlanes*, kFastLevels + 1> own_{};     // own_[k][dense]
  std::vector<FastRow> fast_rows_;            // [x * G2 + y]
  int fast_cells_per_octant_ = 0;
  // bit 31 clear: (level << 24) | dense of a patch containing the whole cell;
  // set: bits 0..15 offset into fast_faces_, bits 16..23 count.
  std::vector<uint32_t> fast_cells_;
  std::vector<uint8_t> fast_faces_;
  // Top-face symmetry (the AVX-512 kernel): sym_ when every top face f is a
  // rotation R_f of face 0 (corners in order) and every centre plane of f's
  // patches is R_f of face 0's, within 1e-9 (checked at build); then a
  // point rotated by R_f^T descends face 0's tables (49 KB at level 5
  // instead of 60 faces' 2.2 MB). rot_[9 f + 3 i + j] = R_f[i][j] (glm
  // columns): component i of R_f^T u is rot_[9 f + 3 i ..] . u.
  bool sym_ = false;
  std::vector<float> rot_;
  // rot_cols_[64 e + f] = rot_[9 f + e] (entry e of every face: permuted).
  std::vector<float> rot_cols_;
  // With sym_: a kFaceGrid^2 grid over face 0's gnomonic projection (the
  // plane tangent at its centre c, axes e1, e2; a = u.e1 / u.c, b = u.e2 /
  // u.c); each cell stores the deepest face-0 patch (level <= fast_levels_)
  // whose centre planes put the whole cell, expanded by kFaceGridPad, on
  // one side with margin: (level << 12) | dense within face 0. A rotated
  // point starts its descent there (about one step to level 6, instead of
  // three and a half from the fine cells).
  static constexpr int kFaceGrid = 512;
  std::vector<uint16_t> face_grid_;  // [ib * kFaceGrid + ia], +2 slack
  float face_frame_[9] = {};         // c, e1, e2
  float grid_a0_ = 0, grid_b0_ = 0, grid_inv_h_ = 0;

  Generator g_;
  int max_level_;
  int table_levels_;  // mids_ has levels [0, table_levels_)
  int cell_level_;    // corners_ has levels [0, cell_level_]
  // mids_[k][dense] = the 3 edge midpoints of patch `dense` at level k, in the
  // centre child's corner order (m12, m20, m01).
  std::vector<std::vector<Corners>> mids_;
  std::vector<std::vector<Corners>> corners_;
  std::array<Corners, kMaxTopFaces> top_corners_;
  std::array<EdgePlane, 3 * kMaxTopFaces> top_planes_;  // edge k of face f
  // Cell addressing (one octant) and per-cell start entries (all octants).
  std::vector<int32_t> row_start_;  // [x * G + y]
  std::vector<int16_t> first_z_;    // [x * G + y], first kept z cell; -1 if none
  std::vector<int16_t> last_z_;
  int cells_per_octant_ = 0;
  // Cell entry: bit 31 clear: a PatchId (level <= kCellLevel); bit 31 set:
  // bits 0..15 offset into candidate_faces_, bits 16..23 count.
  std::vector<uint32_t> cells_;
  std::vector<uint8_t> candidate_faces_;
};

// The Locator of (g, max_level), shared: while any caller still holds the one
// returned, later calls for the same (g, max_level) get that object instead
// of building the tables again (a few hundred ms on two cores, at any level:
// the fine grid dominates). Answers do not depend on max_level beyond the
// levels asked, so callers may ask for a deeper one than they need to share
// it. Thread-safe; REQUIRES: 0 <= max_level <= kMaxLevel.
std::shared_ptr<const Locator> SharedLocator(Generator g, int max_level);

}  // namespace lf::geometry
