#include "common/geometry/patch_map.h"

#include <algorithm>
#include <atomic>
#include <cstring>
#include <memory>
#include <vector>

#include "common/util/parallel.h"

namespace lf::geometry {

void PatchColour(PatchId id, uint8_t rgb[3]) {
  uint64_t z = id.id() + 0x9E3779B97F4A7C15ull;  // splitmix64
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
  z ^= z >> 31;
  for (int c = 0; c < 3; ++c) rgb[c] = static_cast<uint8_t>(48 + ((z >> (16 * c)) & 0xFFFF) * 207 / 0xFFFF);
}

namespace {

// Decision margin on dot(unit normal, entry point), |entry| = 1 +- 1e-15.
// The normals here are within ~1e-13 of the exact planes through the
// computed corners (double cross products of corners >= ~1e-3 apart at the
// levels this is used for; sub-edge planes reused from ancestors deviate by
// the midpoint rounding, ~1e-16 per level, divided by the edge length).
constexpr double kMargin = 1e-6;

glm::dvec3 UnitPlane(const glm::dvec3& u, const glm::dvec3& v, const glm::dvec3& inside) {
  glm::dvec3 n = glm::cross(u, v);
  n *= 1.0 / std::sqrt(glm::dot(n, n));
  return glm::dot(n, inside) < 0 ? -n : n;
}

// The split of a node: its edge midpoints and the planes through them.
struct SplitData {
  Corners m;         // m12, m20, m01 (ChildCorners order)
  glm::vec3 cn[3];   // (float) plane through the midpoints next to c[k], positive towards c[k]
};

// One level of the ancestor stack.
struct Node {
  PatchId id;
  uint64_t dense = 0;  // id.Dense()
  Corners c;        // corners
  glm::dvec3 n[3];  // own edge planes, positive inside
  const glm::vec3* cn = nullptr;   // centre planes (SplitData::cn); null: not split yet
  const Corners* m = nullptr;      // midpoints (SplitData::m)
};

// A float unit normal (within 6e-8 per component of the double one) against
// a double point, in double: error <= ~1.1e-7 + 1e-13, below kMargin.
inline double Dot(const glm::vec3& n, const glm::dvec3& p) { return n.x * p.x + n.y * p.y + n.z * p.z; }

inline bool RobustInside(const glm::dvec3 n[3], const glm::dvec3& p) {
  return glm::dot(n[0], p) > kMargin && glm::dot(n[1], p) > kMargin && glm::dot(n[2], p) > kMargin;
}

// Splits depend only on the patch: a direct-mapped cache per level (cleared
// per frame) keeps them for the next rows, which revisit the same ancestors.
constexpr int kCacheBits = 11;
constexpr uint64_t kNoTag = ~0ull;

void FillSplit(const Corners& c, SplitData* s) {
  s->m = {Midpoint(c[1], c[2]), Midpoint(c[2], c[0]), Midpoint(c[0], c[1])};
  for (int k = 0; k < 3; ++k) s->cn[k] = glm::vec3(UnitPlane(s->m[(k + 1) % 3], s->m[(k + 2) % 3], c[k]));
}

Corners ChildCornersOf(const Corners& c, const Corners& m, int slot) {
  switch (slot) {
    case 0: return m;
    case 1: return Corners{c[0], m[2], m[1]};
    case 2: return Corners{m[2], c[1], m[0]};
    default: return Corners{m[1], m[0], c[2]};
  }
}

// The splits of every patch of levels 0..kSplitTableLevels-1, [level][dense],
// built once per generator on first use (2SP: 81,900 patches, 8.8 MB).
// Deeper splits use the per-frame cache.
constexpr int kSplitTableLevels = 6;
struct SplitTable {
  std::vector<std::array<glm::vec3, 3>> cn[kSplitTableLevels];
  std::vector<Corners> m[kSplitTableLevels];
};
SplitTable BuildSplitTable(Generator g) {
  SplitTable t;
  std::vector<Corners> cur, next;
  for (int f = 0; f < TopFaces(g); ++f) cur.push_back(TopCorners(g, f));
  for (int k = 0; k < kSplitTableLevels; ++k) {
    t.cn[k].resize(cur.size());
    t.m[k].resize(cur.size());
    next.resize(4 * cur.size());
    for (size_t d = 0; d < cur.size(); ++d) {  // d = dense index at level k
      SplitData sd;
      FillSplit(cur[d], &sd);
      t.m[k][d] = sd.m;
      for (int j = 0; j < 3; ++j) t.cn[k][d][j] = sd.cn[j];
      for (int s = 0; s < 4; ++s) next[4 * d + s] = ChildCornersOf(cur[d], sd.m, s);
    }
    cur.swap(next);
  }
  return t;
}

const SplitTable& SplitTableFor(Generator g) {
  if (g == Generator::k2SP) {
    static const SplitTable t = BuildSplitTable(Generator::k2SP);
    return t;
  }
  static const SplitTable t = BuildSplitTable(Generator::kSPP);
  return t;
}

// Levels decided below the stack's anchor by the branch-free Final (1 or 2).
constexpr int kFinalLevels = 2;

class PatchStack {
 public:
  // The stack holds levels 0..anchor_ (= level - 2, or 0); the last two
  // levels are a branch-free descent from the anchor.
  PatchStack(const Locator& loc, int level)
      : loc_(loc), g_(loc.generator()), table_(SplitTableFor(g_)), level_(level), anchor_(level >= kFinalLevels ? level - kFinalLevels : 0),
        tags_(level > kSplitTableLevels ? static_cast<size_t>(level) << kCacheBits : 0, kNoTag),
        data_(new SplitData[tags_.size()]) {}  // the cache only serves levels >= kSplitTableLevels

  // Returns the level-`level_` patch of p.
  PatchId Locate(const glm::dvec3& p) {
    int k = depth_;
    while (k >= 0 && !RobustInside(nodes_[k].n, p)) --k;
    if (k < 0) return Restart(p);
    for (; k < anchor_; ++k) {
      Node& nd = nodes_[k];
      if (!nd.cn) Split(nd, k);
      const glm::vec3* cn = nd.cn;
      double d0 = Dot(cn[0], p), d1 = Dot(cn[1], p), d2 = Dot(cn[2], p);
      int slot = kSlot[(d0 > 0) | (d1 > 0) << 1 | (d2 > 0) << 2];
      if (!(std::abs(d0) > kMargin && std::abs(d1) > kMargin && std::abs(d2) > kMargin) || slot < 0) {
        depth_ = k;  // the stack down to k stays valid
        return loc_.LocateWithHint(p, level_, &hint_);
      }
      MakeChild(nd, slot, &nodes_[k + 1], need_corners_);
    }
    depth_ = anchor_;
    return Final(p);
  }

 private:
  // Sign mask of the three centre-plane tests -> child slot (-1: impossible).
  static constexpr int8_t kSlot[8] = {0, 1, 2, -1, 3, -1, -1, -1};

  // From the anchor (robustly containing p) down to level_, branch-free
  // apart from the final robustness check.
  PatchId Final(const glm::dvec3& p) {
    Node& a = nodes_[anchor_];
    if (anchor_ == level_) return a.id;
    if (!a.cn) Split(a, anchor_);
    const glm::vec3* cn = a.cn;
    double d0 = Dot(cn[0], p), d1 = Dot(cn[1], p), d2 = Dot(cn[2], p);
    double mn = std::min({std::abs(d0), std::abs(d1), std::abs(d2)});
    int slot = kSlot[(d0 > 0) | (d1 > 0) << 1 | (d2 > 0) << 2];
    bool ok = slot >= 0;
    slot &= 3;
    PatchId id = a.id.Child(slot);
    if (level_ - anchor_ == 2) {
      const uint64_t dense = 4 * a.dense + static_cast<uint64_t>(slot);
      const glm::vec3* xcn;
      if (anchor_ + 1 < kSplitTableLevels) {
        xcn = table_.cn[anchor_ + 1][dense].data();
      } else {
        const size_t at = (static_cast<size_t>(anchor_ + 1) << kCacheBits) + (dense & ((1u << kCacheBits) - 1));
        if (tags_[at] != id.id()) {
          tags_[at] = id.id();
          FillSplit(ChildCornersOf(a.c, *a.m, slot), &data_[at]);
        }
        xcn = data_[at].cn;
      }
      double e0 = Dot(xcn[0], p), e1 = Dot(xcn[1], p), e2 = Dot(xcn[2], p);
      mn = std::min({mn, std::abs(e0), std::abs(e1), std::abs(e2)});
      int s2 = kSlot[(e0 > 0) | (e1 > 0) << 1 | (e2 > 0) << 2];
      ok &= s2 >= 0;
      id = id.Child(s2 & 3);
    }
    if (!(ok && mn > kMargin)) return loc_.LocateWithHint(p, level_, &hint_);
    return id;
  }
  void Split(Node& nd, int level) {
    if (level < kSplitTableLevels) {
      nd.cn = table_.cn[level][nd.dense].data();
      nd.m = &table_.m[level][nd.dense];
      return;
    }
    const size_t slot = (static_cast<size_t>(level) << kCacheBits) + (nd.dense & ((1u << kCacheBits) - 1));
    SplitData& s = data_[slot];
    nd.cn = s.cn;
    nd.m = &s.m;
    if (tags_[slot] == nd.id.id()) return;
    tags_[slot] = nd.id.id();
    FillSplit(nd.c, &s);
  }
  // Child `slot` of a split node; its planes are the parent's (sub-edges)
  // and the centre planes (reversed for the centre child).
  static void MakeChild(const Node& nd, int slot, Node* ch, bool need_corners) {
    ch->id = nd.id.Child(slot);
    ch->dense = 4 * nd.dense + static_cast<uint64_t>(slot);
    ch->cn = nullptr;
    const glm::vec3* cn = nd.cn;
    // Corners are needed only to split nodes the table does not cover.
    if (need_corners) ch->c = ChildCornersOf(nd.c, *nd.m, slot);
    if (slot == 0) {
      for (int k = 0; k < 3; ++k) ch->n[k] = -glm::dvec3(cn[k]);
    } else {
      const int k = slot - 1;  // corner child at c[k]
      // The child's corner k is c[k]; its edge opposite c[k] is the centre
      // plane cn[k] (the child is on c[k]'s side); the others lie on the
      // parent's edges.
      ch->n[k] = glm::dvec3(cn[k]);
      ch->n[(k + 1) % 3] = nd.n[(k + 1) % 3];
      ch->n[(k + 2) % 3] = nd.n[(k + 2) % 3];
    }
  }
  // No ancestor contains p robustly: the locator, then the stack along its
  // answer (top face first).
  PatchId Restart(const glm::dvec3& p) {
    PatchId id = loc_.LocateWithHint(p, level_, &hint_);
    depth_ = -1;
    if (id.is_none()) return id;
    Node& top = nodes_[0];
    top.id = id.Ancestor(0);
    top.dense = top.id.Dense();
    top.c = TopCorners(g_, id.face());
    for (int k = 0; k < 3; ++k) top.n[k] = UnitPlane(top.c[(k + 1) % 3], top.c[(k + 2) % 3], top.c[k]);
    top.cn = nullptr;
    for (int k = 0; k < anchor_; ++k) {
      if (!nodes_[k].cn) Split(nodes_[k], k);
      MakeChild(nodes_[k], id.SlotAtDepth(k + 1), &nodes_[k + 1], need_corners_);
    }
    depth_ = anchor_;
    return id;
  }

  const Locator& loc_;
  Generator g_;
  const SplitTable& table_;
  int level_;
  int anchor_;
  bool need_corners_ = level_ > kSplitTableLevels;  // some split is not in the table
  int depth_ = -1;  // nodes_[0..depth_] are valid
  Node nodes_[kMaxLevel + 1];
  Locator::Hint hint_;
  std::vector<uint64_t> tags_;  // [level << kCacheBits | slot]: id of the cached split
  std::unique_ptr<SplitData[]> data_;  // not initialised: read only after its tag is set
};

void FillBackground(uint8_t* rgb, int n) {
  for (int i = 0; i < n; ++i) std::memcpy(rgb + 3 * i, kPatchMapBackground, 3);
}

template <class Rows>
RasterStats RunRows(int h, int threads, Rows&& rows) {
  if (threads == 1) return rows(0, h);
  std::atomic<int64_t> tested{0}, hits{0}, visited{0};
  ParallelForBlocks(h, 8, threads, [&](int64_t b, int64_t e) {
    RasterStats s = rows(static_cast<int>(b), static_cast<int>(e));
    tested += s.pixels_tested;
    hits += s.pixels_hit;
    visited += s.rows_visited;
  });
  RasterStats st;
  st.pixels_tested = tested;
  st.pixels_hit = hits;
  st.rows_visited = visited;
  return st;
}

}  // namespace

RasterStats RenderPatchMap(const Locator& loc, int level, const Camera& cam, uint8_t* rgb, int threads) {
  const int w = cam.width, h = cam.height;
  FillBackground(rgb, w * h);
  SphereRaster raster(cam);
  return RunRows(h, threads, [&](int y0, int y1) {
    PatchStack stack(loc, level);
    PatchId last = PatchId::None();
    uint8_t colour[3] = {0, 0, 0};
    return raster.RunEntry(
        [&](int x, int y, const glm::dvec3& entry) {
          PatchId id = stack.Locate(entry);
          if (id.is_none()) return;
          if (id != last) {
            PatchColour(id, colour);
            last = id;
          }
          std::memcpy(rgb + 3 * (static_cast<size_t>(y) * w + x), colour, 3);
        },
        y0, y1);
  });
}

RasterStats RenderPatchMapPerPixel(const Locator& loc, int level, const Camera& cam, uint8_t* rgb, int threads) {
  const int w = cam.width, h = cam.height;
  FillBackground(rgb, w * h);
  SphereRaster raster(cam);
  return RunRows(h, threads, [&](int y0, int y1) {
    Locator::Hint hint;
    return raster.Run(
        [&](int x, int y, const SphereHit& hit) {
          PatchId id = loc.LocateWithHint(hit.entry, level, &hint);
          if (!id.is_none()) PatchColour(id, rgb + 3 * (static_cast<size_t>(y) * w + x));
        },
        y0, y1);
  });
}

}  // namespace lf::geometry
