// The paper's figure-2 style patch map: every pixel whose ray meets the unit
// sphere gets the hashed colour of the patch containing its entry point;
// other pixels get the background. Used by `lftool sphere raster` and the
// raster benchmark.
#pragma once

#include <cstdint>

#include "common/geometry/camera.h"
#include "common/geometry/locator.h"
#include "common/geometry/ray_sphere.h"

namespace lf::geometry {

inline constexpr uint8_t kPatchMapBackground[3] = {24, 24, 28};

// A well-mixed colour (each channel in [48, 255]) from a patch id.
void PatchColour(PatchId id, uint8_t rgb[3]);

// Fills rgb (3 * width * height bytes, row-major, top row first) for `cam`.
// REQUIRES: 0 <= level <= loc.max_level(). threads: 1 = this thread only,
// 0 = all hardware threads. Returns the raster's counters.
//
// Fast path: an entry-point-only raster (SphereRaster::RunEntry) and, per
// thread, a stack of the current patch's ancestors down to level - 2 with
// their edge planes (double unit normals) and a table of every level-0..5
// patch's centre-child planes (float unit normals, built once per generator
// on first use: 2SP 8.8 MB). A pixel is classified without the locator when
// its entry point is robustly (every |dot| > 1e-6; float rounding <= 1.1e-7)
// inside the stack's level-(L-2) ancestor (or a coarser one, then descending)
// and every descent decision is robust; otherwise Locator::LocateWithHint.
// Same map as RenderPatchMapPerPixel (tested pixel for pixel). Levels > 6
// compute the deeper splits per frame (direct-mapped cache).
RasterStats RenderPatchMap(const Locator& loc, int level, const Camera& cam, uint8_t* rgb, int threads);

// Reference: LocateWithHint for every pixel's entry point (Run's hit.entry).
RasterStats RenderPatchMapPerPixel(const Locator& loc, int level, const Camera& cam, uint8_t* rgb, int threads);

}  // namespace lf::geometry
