#pragma once
// The high-quality reference for measuring error: image-order rays through every pixel of the
// final image (supersampled on a regular grid, box or Gaussian pixel filter), trilinear
// interpolation, exact transfer function and Phong shading, a fine step along the major axis
// with opacity corrected for the step, all in double precision, with the density linear between
// samples and each step integrated exactly (reference.integration = "segments", the default) or
// the transfer function at each sample ("points"). It shares only the scene's definitions
// (camera, transfer, light) with the slice-order renderers, and renderScene hands it the volume
// at kReferenceVoxelBits.
#include <vector>

#include <OpenImageIO/imagebuf.h>

#include "host/frame/frame.h"
#include "host/scene/scene.h"

namespace ercube {

// The volume precision the reference renders from (the widest the readers and generators give):
// the datapath's voxel_bits are part of the error it measures.
inline constexpr int kReferenceVoxelBits = 16;

struct ReferenceImage {
  OIIO::ImageBuf image;            // RGB, black background
  std::vector<double> mean_depth;  // per pixel, opacity-weighted mean slice index (-1: empty)
  int64_t samples = 0;
  double seconds = 0;
};

ReferenceImage renderReference(const Frame& frame, const ReferenceSettings& settings, int threads);

}  // namespace ercube
