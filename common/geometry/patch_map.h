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
// 0 = all hardware threads. batched: the entry points (SphereRaster's row
// chunks, computed in vectors) go to Locator::LocateBatch in blocks of up to
// 1,024 (else one LocateWithHint a pixel; the same image). No allocation.
// Returns the raster's counters.
RasterStats RenderPatchMap(const Locator& loc, int level, const Camera& cam, uint8_t* rgb, int threads,
                           bool batched = true);

}  // namespace lf::geometry
