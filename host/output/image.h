#pragma once
// Final images: the baseplane as an image, the last merge and the 2D projective warp onto the
// image plane (§2.4, OpenImageIO), error measures against a reference, difference images (Fig 8)
// and atomic file output.
#include <filesystem>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include <OpenImageIO/imagebuf.h>

#include "host/frame/geometry.h"
#include "host/golden/golden.h"
#include "host/util/interrupt.h"

namespace ercube {

// Premultiplied RGBA float images of a baseplane.
OIIO::ImageBuf baseplaneImage(const FixedBaseplane& b, int bits);
OIIO::ImageBuf baseplaneImage(const RealBaseplane& b);

// The final image: for ER methods the last 3x3 Bartlett merge on the baseplane (§2.4), then the
// projective warp of the front-face plane onto the image plane. RGB, black background.
OIIO::ImageBuf finalImage(const OIIO::ImageBuf& baseplane, const Frame& frame);

struct ImageError {
  double rmse = 0, psnr_db = 0, max_abs = 0;  // on a 0..255 scale, over RGB
  int64_t pixels = 0;
};
// Error of `image` against `reference`, over pixels where mask is true (all when empty).
ImageError compareImages(const OIIO::ImageBuf& image, const OIIO::ImageBuf& reference,
                         const std::vector<bool>& mask = {});

// |a - b| converted to grey (mean of R, G, B), scaled so the largest difference is white.
// `range` receives the true largest difference on a 0..255 scale.
OIIO::ImageBuf differenceImage(const OIIO::ImageBuf& a, const OIIO::ImageBuf& b, double& range);

// Writes an image atomically (a temporary file renamed into place): 8-bit PNG for .png, float
// EXR for .exr. Throws Error(kExitCantCreate) naming the file on failure.
void writeImage(const OIIO::ImageBuf& image, const std::filesystem::path& file);
void writeTextFile(const std::string& text, const std::filesystem::path& file);

// Before a run: creates `folder` (and missing parents) and a file in it, then removes what it
// made; throws Error(kExitCantCreate) naming the folder if that fails, so an unwritable --out
// fails before any work and leaves nothing behind.
void checkOutputFolder(const std::filesystem::path& folder);

// The files of one run, written as a set: each goes to a temporary name beside its final one
// ("NAME.partial.PID") and commit() renames them all into place. Until then a failure, or Ctrl-C
// (host/util/interrupt.h), leaves neither half-written files nor temporaries: the destructor removes
// them, and the folders it created. Errors are Error(kExitCantCreate) naming the file.
class OutputFiles {
 public:
  explicit OutputFiles(std::filesystem::path folder);
  ~OutputFiles();
  OutputFiles(const OutputFiles&) = delete;
  OutputFiles& operator=(const OutputFiles&) = delete;
  void image(const OIIO::ImageBuf& image, const std::string& name);  // as writeImage
  void text(const std::string& text, const std::string& name);
  void commit();

 private:
  WritingOutputs guard_;  // destroyed last: the temporaries go first
  std::filesystem::path folder_;
  std::vector<std::filesystem::path> created_;                                   // folders made here, outermost first
  std::vector<std::pair<std::filesystem::path, std::filesystem::path>> staged_;  // temporary, final
  bool committed_ = false;
  std::filesystem::path stage(const std::string& name);
};

}  // namespace ercube
