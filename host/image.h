#pragma once
// Final images: the baseplane as an image, the last merge and the 2D projective warp onto the
// image plane (§2.4, OpenImageIO), error measures against a reference, difference images (Fig 8)
// and atomic file output.
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include <OpenImageIO/imagebuf.h>

#include "host/geometry.h"
#include "host/golden.h"

namespace ercube {

// Premultiplied RGBA float images of a baseplane.
OIIO::ImageBuf baseplaneImage(const FixedBaseplane& b, int bits);
OIIO::ImageBuf baseplaneImage(const RealBaseplane& b);

// The final image: for ER methods the last 3x3 Bartlett merge on the baseplane (§2.4), then the
// projective warp of the front-face plane onto the image plane. RGB, black background.
OIIO::ImageBuf finalImage(const OIIO::ImageBuf& baseplane, const Geometry& g, const Camera& camera,
                          const RayPlan& plan);

struct ImageError {
  double rmse = 0, psnr_db = 0, max_abs = 0;  // on a 0..255 scale, over RGB
  int64_t pixels = 0;
};
// Error of `image` against `reference`, over pixels where mask is true (all when empty).
ImageError compareImages(const OIIO::ImageBuf& image, const OIIO::ImageBuf& reference,
                         const std::vector<bool>& mask = {});

// |a - b| converted to grey (mean of R, G, B), scaled so the largest difference is white.
// Returns the true largest difference on a 0..255 scale.
double writeDifferenceImage(const OIIO::ImageBuf& a, const OIIO::ImageBuf& b, const std::filesystem::path& file);

// Writes an image atomically (a temporary file renamed into place): 8-bit PNG for .png, float
// EXR for .exr. Throws Error naming the file on failure.
void writeImage(const OIIO::ImageBuf& image, const std::filesystem::path& file);
void writeTextFile(const std::string& text, const std::filesystem::path& file);

}  // namespace ercube
