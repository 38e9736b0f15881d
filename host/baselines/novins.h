#pragma once
// Baseline of §4: Novins, Sillion and Greenberg's adaptive splitting (1990), image order.
//
// One ray per final-image pixel leaves the eye through the pixel centre and is traced front to
// back, depth first, sampling once per slice plane along the major axis with the golden model's
// per-sample pipeline (bilinear in-slice interpolation of density and central-difference
// gradient, the classification and shading LUTs, fixed-point front-to-back compositing). When the
// spacing to its neighbouring rays (the rays through the adjacent points of its footprint) at the
// current depth would exceed 1/base_rate voxels, the ray splits into four children through the
// centres of the four quarters of its footprint, each continuing from the parent's composite.
// Going back up, the four children are combined by a box filter (their average, one rounding).
// Volume access is random (ray by ray), not slice order: the array cannot run it.
#include <cstdint>

#include <OpenImageIO/imagebuf.h>

#include "host/frame/frame.h"
#include "host/golden/golden.h"

namespace ercube {

struct NovinsResult {
  OIIO::ImageBuf image;  // RGB final image (premultiplied over black), camera.image pixels
  RenderCounts counts;   // samples taken, per slice, seconds
  int64_t rays = 0;      // ray segments traced (roots and children)
  int max_split_depth = 0;
};

NovinsResult renderNovins(const Frame& frame, int threads);  // frame.camera's image
// Its double-precision twin: the same rays and splits, exact sample positions, transfer function,
// Phong shading, compositing and averaging (to measure the fixed-point error, as renderDouble).
NovinsResult renderNovinsDouble(const Frame& frame, int threads);

}  // namespace ercube
