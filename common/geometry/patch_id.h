// PatchId: a cheap value type naming one spherical triangle ("patch"; for the
// SPP generator a "pencil") of a sphere subdivision, after Fekete's sphere
// quadtrees.
//
// Hierarchy. A generator (sphere.h) has F top-level faces (2SP: 60, SPP: 20),
// tagged 0..F-1. Inside a top-level face, patches carry Fekete's implicit index
// q: the face itself is q = 0 and the four children of q are 4q+1 .. 4q+4.
// The level of q is therefore floor(log4(3q + 1)); the parent of q > 0 is
// (q - 1) / 4; the first index of level L is (4^L - 1) / 3.
//
// Child slots. Child 4q+1+s is slot s:
//   s = 0: the centre child, corners (m12, m20, m01): its corner k is the
//          midpoint of the parent's edge opposite the parent's corner k;
//   s = 1, 2, 3: the corner child at the parent's corner s-1, which keeps that
//          corner as its own corner s-1 (corner 0 child: (c0, m01, m20), ...).
// Corners are counter-clockwise seen from outside the sphere; every child is
// counter-clockwise again. Edge k of a patch is the one opposite corner k.
//
// Bit layout of id() (64 bits):
//   id = [q : 58 bits][face : 6 bits]      i.e. id = (q << 6) | face
//   None() = all ones.
// Small levels give small ids (level 5 of the 2SP: id < 2^17), so ids print as
// ordinary JSON integers. Ids are not dense; for storage use the dense per-level
// index:
//   dense = face * 4^L + (q - (4^L - 1) / 3)          in [0, F * 4^L)
// The dense index lists a level face by face, each face in Fekete order, so
// the children of dense index d at level L are 4d .. 4d+3 at level L+1 (in slot
// order) and a subtree is a contiguous range at every level.
//
// Invariants (checked exhaustively by tests/geometry at levels 0..4):
//   FromDense(L, id.Dense()) == id;  id.Child(s).Parent() == id;
//   id.Child(s).ChildSlot() == s;   id.Child(s).Dense() == 4 * id.Dense() + s;
//   id.level() == L for FromFaceIndex(face, q) with q in [first(L), first(L+1)).
//
// kMaxLevel = 24 is the deepest level ids (and vertex/edge ids, sphere.h) are
// defined for. Preconditions are stated per method as REQUIRES and checked with
// assert in debug builds; callers that hold untrusted numbers use IsValid().
#pragma once

#include <cassert>
#include <cstdint>
#include <functional>

namespace lf::geometry {

inline constexpr int kMaxLevel = 24;
inline constexpr int kMaxTopFaces = 60;

class PatchId {
 public:
  constexpr PatchId() : id_(~uint64_t{0}) {}
  constexpr explicit PatchId(uint64_t id) : id_(id) {}

  static constexpr PatchId None() { return PatchId(); }
  // REQUIRES: 0 <= face < 60, q a valid Fekete index of level <= kMaxLevel.
  static constexpr PatchId FromFaceIndex(int face, uint64_t q) {
    return PatchId((q << 6) | static_cast<uint64_t>(face));
  }
  // The top-level face `face` (level 0).
  static constexpr PatchId FromFace(int face) { return FromFaceIndex(face, 0); }
  // Inverse of Dense(). REQUIRES: 0 <= level <= kMaxLevel, 0 <= dense < F * 4^level.
  static constexpr PatchId FromDense(int level, uint64_t dense) {
    // per_face = 4^level: shifts and masks, not a division.
    uint64_t per_face = uint64_t{1} << (2 * level);
    return FromFaceIndex(static_cast<int>(dense >> (2 * level)), FirstIndex(level) + (dense & (per_face - 1)));
  }
  // First Fekete index of a level: (4^L - 1) / 3.
  static constexpr uint64_t FirstIndex(int level) { return ((uint64_t{1} << (2 * level)) - 1) / 3; }

  constexpr uint64_t id() const { return id_; }
  constexpr bool is_none() const { return id_ == ~uint64_t{0}; }
  // True for ids a generator with `top_faces` faces can produce (face in range,
  // level <= kMaxLevel).
  constexpr bool IsValid(int top_faces = kMaxTopFaces) const {
    return !is_none() && face() < top_faces && index() < FirstIndex(kMaxLevel + 1);
  }

  constexpr int face() const { return static_cast<int>(id_ & 63); }
  constexpr uint64_t index() const { return id_ >> 6; }
  // REQUIRES: !is_none()
  constexpr int level() const {
    uint64_t x = 3 * index() + 1;  // in [4^L, 4^(L+1))
    return (63 - __builtin_clzll(x)) / 2;
  }
  // Dense per-level index in [0, F * 4^level).
  constexpr uint64_t Dense() const {
    int l = level();
    return (static_cast<uint64_t>(face()) << (2 * l)) + (index() - FirstIndex(l));
  }

  // REQUIRES: level() > 0.
  [[nodiscard]] constexpr PatchId Parent() const {
    assert(index() > 0);
    return FromFaceIndex(face(), (index() - 1) >> 2);
  }
  // The ancestor at `level`. REQUIRES: 0 <= level <= this->level().
  [[nodiscard]] constexpr PatchId Ancestor(int level) const {
    int up = this->level() - level;
    assert(up >= 0);
    uint64_t q = index();
    // Fekete: the ancestor `up` levels higher is (q - first(up)) / 4^up.
    q = (q - FirstIndex(up)) >> (2 * up);
    return FromFaceIndex(face(), q);
  }
  // REQUIRES: 0 <= slot < 4, level() < kMaxLevel.
  [[nodiscard]] constexpr PatchId Child(int slot) const {
    assert(slot >= 0 && slot < 4);
    return FromFaceIndex(face(), 4 * index() + 1 + static_cast<uint64_t>(slot));
  }
  // Slot of this patch among its parent's children. REQUIRES: level() > 0.
  constexpr int ChildSlot() const { return static_cast<int>((index() - 1) & 3); }
  // The slot taken at depth k (1 <= k <= level()) on the way from the face
  // down to this patch.
  constexpr int SlotAtDepth(int k) const { return Ancestor(k).ChildSlot(); }

  constexpr bool operator==(const PatchId&) const = default;
  constexpr auto operator<=>(const PatchId&) const = default;

 private:
  uint64_t id_;
};

}  // namespace lf::geometry

template <>
struct std::hash<lf::geometry::PatchId> {
  size_t operator()(lf::geometry::PatchId p) const noexcept { return std::hash<uint64_t>()(p.id()); }
};
