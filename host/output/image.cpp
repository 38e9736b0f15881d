#include "host/output/image.h"

#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <fstream>

#include <fmt/format.h>
#include <Imath/ImathMatrix.h>
#include <OpenImageIO/imagebufalgo.h>
#include <glm/matrix.hpp>

#include "host/util/error.h"
#include "host/util/interrupt.h"
#include "rtl_model/numerics.h"

namespace ercube {

namespace {
OIIO::ImageBuf rgbaBuffer(int w, int h) {
  return OIIO::ImageBuf(OIIO::ImageSpec(std::max(1, w), std::max(1, h), 4, OIIO::TypeDesc::FLOAT));
}

namespace fs = std::filesystem;

fs::path temporaryBeside(const fs::path& file) {
  auto tmp = file;
  tmp += fmt::format(".partial.{}", getpid());
  return tmp;
}

// Writes `image` to `tmp` as PNG or EXR (by the extension of `file`, the name reported).
void writeImageAs(const OIIO::ImageBuf& image, const fs::path& tmp, const fs::path& file) {
  const bool exr = file.extension() == ".exr";
  OIIO::ImageBuf out = image;
  if (!exr) {
    // Clamp to the displayable range and quantise to 8 bits.
    out = OIIO::ImageBufAlgo::clamp(image, 0.0f, 1.0f);
    out.set_write_format(OIIO::TypeDesc::UINT8);
  } else {
    // OpenImageIO stamps an EXR with the wall-clock DateTime unless the spec has one, and leaves
    // an empty one out: the same frame then writes the same bytes (docs/verification.md#determinism).
    out.specmod().attribute("DateTime", "");
  }
  if (!out.write(tmp.string(), OIIO::TypeUnknown, exr ? "openexr" : "png")) {
    std::error_code ec;
    fs::remove(tmp, ec);
    throw Error(fmt::format("{}: cannot write image: {}", file.string(), out.geterror()), kExitCantCreate);
  }
}

void writeTextAs(const std::string& text, const fs::path& tmp, const fs::path& file) {
  std::ofstream os(tmp, std::ios::binary);
  os << text;
  os.flush();
  if (!os) {
    os.close();
    std::error_code ec;
    fs::remove(tmp, ec);
    throw Error(fmt::format("{}: cannot write", file.string()), kExitCantCreate);
  }
}

void renameInto(const fs::path& tmp, const fs::path& file) {
  std::error_code ec;
  fs::rename(tmp, file, ec);
  if (ec) {
    fs::remove(tmp, ec);
    throw Error(fmt::format("{}: cannot write ({})", file.string(), ec.message()), kExitCantCreate);
  }
}

// Creates `folder` and its missing parents, recording each one made (outermost first).
void makeFolder(const fs::path& folder, std::vector<fs::path>& created) {
  fs::path f = folder.empty() ? fs::path(".") : folder;
  if (f.filename().empty()) f = f.parent_path();  // "a/b/" -> "a/b"
  std::vector<fs::path> missing;
  for (fs::path p = f; !p.empty(); p = p.parent_path()) {
    std::error_code ec;
    if (fs::is_directory(p, ec)) break;
    if (fs::exists(fs::symlink_status(p, ec)))
      throw Error(fmt::format("{}: cannot create the output folder: {} is not a folder", folder.string(), p.string()),
                  kExitCantCreate);
    missing.push_back(p);
    if (p == p.parent_path()) break;
  }
  for (auto it = missing.rbegin(); it != missing.rend(); ++it) {
    std::error_code ec;
    if (!fs::create_directory(*it, ec) && ec) {
      for (auto c = created.rbegin(); c != created.rend(); ++c) fs::remove(*c, ec);
      created.clear();
      throw Error(fmt::format("{}: cannot create the output folder ({})", folder.string(), ec.message()),
                  kExitCantCreate);
    }
    created.push_back(*it);
  }
}

void removeFolders(std::vector<fs::path>& created) {
  std::error_code ec;
  for (auto c = created.rbegin(); c != created.rend(); ++c) fs::remove(*c, ec);  // only if empty
  created.clear();
}
}  // namespace

OIIO::ImageBuf baseplaneImage(const FixedBaseplane& b, int bits) {
  OIIO::ImageBuf img = rgbaBuffer(b.width, b.height);
  const double scale = 1.0 / double(num::unormMax(bits));
  for (int y = 0; y < b.height; ++y)
    for (int x = 0; x < b.width; ++x) {
      const auto& r = b.at(x, y);
      const float px[4] = {float(r[0] * scale), float(r[1] * scale), float(r[2] * scale), float(r[3] * scale)};
      img.setpixel(x, y, px, 4);
    }
  return img;
}

OIIO::ImageBuf baseplaneImage(const RealBaseplane& b) {
  OIIO::ImageBuf img = rgbaBuffer(b.width, b.height);
  for (int y = 0; y < b.height; ++y)
    for (int x = 0; x < b.width; ++x) {
      const auto& r = b.at(x, y);
      const float px[4] = {float(r.r), float(r.g), float(r.b), float(r.a)};
      img.setpixel(x, y, px, 4);
    }
  return img;
}

namespace {

// Per pixel of the final image: does its centre's ray meet the front-face plane ahead of the eye
// (homogeneous w > 0) within `reach` rays of the baseplane's data window?
std::vector<uint8_t> pixelsSeeingBaseplane(const glm::dmat3& imageToBase, glm::ivec2 image, const OIIO::ROI& base) {
  constexpr double kReach = 2;  // the triangle filter's radius at unit scale, plus a ray of margin
  std::vector<uint8_t> sees(size_t(image.x) * image.y, 0);
  // The homography is known up to a factor of either sign: the baseplane's centre lies ahead of
  // the eye, so the sign w takes at its image tells ahead from behind.
  const glm::dvec3 centre =
      glm::inverse(imageToBase) * glm::dvec3((base.xbegin + base.xend) / 2.0, (base.ybegin + base.yend) / 2.0, 1.0);
  const double ahead = centre.z > 0 ? 1 : -1;
  for (int y = 0; y < image.y; ++y)
    for (int x = 0; x < image.x; ++x) {
      const glm::dvec3 p = imageToBase * glm::dvec3(x + 0.5, y + 0.5, 1.0);
      if (!(p.z * ahead > 0)) continue;
      const double u = p.x / p.z, v = p.y / p.z;
      sees[size_t(y) * image.x + x] =
          u >= base.xbegin - kReach && u <= base.xend + kReach && v >= base.ybegin - kReach && v <= base.yend + kReach;
    }
  return sees;
}

}  // namespace

OIIO::ImageBuf finalImage(const OIIO::ImageBuf& baseplane, const Frame& frame) {
  const Geometry& g = frame.geometry;
  const Camera& camera = frame.camera;
  const RayPlan& plan = frame.plan;
  OIIO::ImageBuf source = baseplane;
  if (plan.method == Method::Er || plan.method == Method::ErFrontToBack || followsImage(plan.method) ||
      plan.method == Method::OverBartlett) {
    // The last merge (§2.4): region 0 ends with two rays per voxel at the front face. On er-image's
    // image-density front level (rays a pixel apart) the same filter is a pixel-wide footprint:
    // measured against dropping it there, the 40^3 neuron magnified 11.06 against 11.59 rmse, the
    // 64^3 ramp 0.960 against 0.961 (docs/exploration.md).
    OIIO::ImageSpec ks(3, 3, 1, OIIO::TypeDesc::FLOAT);
    ks.x = ks.y = ks.full_x = ks.full_y = -1;
    ks.full_width = ks.full_height = 3;
    OIIO::ImageBuf kernel(ks);
    for (int y = -1; y <= 1; ++y)
      for (int x = -1; x <= 1; ++x) {
        const float w = float(num::kBartlettTap[x + 1] * num::kBartlettTap[y + 1]) / 16.0f;
        kernel.setpixel(x, y, &w, 1);
      }
    source = OIIO::ImageBufAlgo::convolve(baseplane, kernel, false);
  }
  glm::dmat3 H = imageToBaseplane(g, camera, plan);
  if (plan.method == Method::ErBox) {
    // er-box: the last merge is a 2x2 box too. Output pixel x averages baseplane rays x and x + 1,
    // so it sits half a ray further on: the warp reads it there (a constant shift, exact for the
    // front region; deeper regions keep the merges' own offsets, docs/paper-reproduction.md).
    OIIO::ImageSpec ks(2, 2, 1, OIIO::TypeDesc::FLOAT);
    ks.x = ks.y = ks.full_x = ks.full_y = 0;
    ks.full_width = ks.full_height = 2;
    OIIO::ImageBuf kernel(ks);
    const float w = 0.25f;
    for (int y = 0; y <= 1; ++y)
      for (int x = 0; x <= 1; ++x) kernel.setpixel(x, y, &w, 1);
    source = OIIO::ImageBufAlgo::convolve(baseplane, kernel, false);
    glm::dmat3 T(1.0);
    T[2][0] = T[2][1] = -0.5;
    H = T * H;
  }
  // OIIO maps source points (row vectors) through M into the image: M is the inverse of the
  // image-to-baseplane homography, transposed into Imath's convention.
  const glm::dmat3 K = glm::inverse(H);
  Imath::M33f M;
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) M[i][j] = float(K[i][j]);
  OIIO::ImageBuf warped(OIIO::ImageSpec(camera.image.x, camera.image.y, 4, OIIO::TypeDesc::FLOAT));
  OIIO::ImageBufAlgo::zero(warped);
  // Only pixels whose ray meets the front face ahead of the eye, on the baseplane or within the
  // filter's reach of it, can see the volume. OIIO sizes each pixel's filter footprint from the
  // local Jacobian, which grows without bound toward the front plane's horizon: warping the other
  // pixels would cost without limit (and, behind the eye, fold the baseplane back in). So the warp
  // runs over each row's runs of seeing pixels, and the others stay black.
  const std::vector<uint8_t> sees = pixelsSeeingBaseplane(H, camera.image, source.roi());
  for (int y = 0; y < camera.image.y; ++y) {
    const uint8_t* row = &sees[size_t(y) * camera.image.x];
    for (int x = 0; x < camera.image.x;) {
      if (!row[x]) {
        ++x;
        continue;
      }
      int end = x;
      while (end < camera.image.x && row[end]) ++end;
      const OIIO::ROI run(x, end, y, y + 1, 0, 1, 0, 4);
      if (!OIIO::ImageBufAlgo::warp(warped, source, M, "triangle", 0.0f, false, OIIO::ImageBuf::WrapBlack, run, 1))
        throw Error(fmt::format("image warp failed: {}", warped.geterror()));
      x = end;
    }
  }
  // Premultiplied colour over a black background is the colour itself.
  return OIIO::ImageBufAlgo::channels(warped, 3, {0, 1, 2});
}

ImageError compareImages(const OIIO::ImageBuf& image, const OIIO::ImageBuf& reference, const std::vector<bool>& mask) {
  const auto& s = image.spec();
  ImageError e;
  double sum = 0;
  for (int y = 0; y < s.height; ++y)
    for (int x = 0; x < s.width; ++x) {
      if (!mask.empty() && !mask[size_t(y) * s.width + x]) continue;
      float a[3], b[3];
      image.getpixel(x, y, a, 3);
      reference.getpixel(x, y, b, 3);
      for (int k = 0; k < 3; ++k) {
        const double d = 255.0 * (std::clamp(a[k], 0.f, 1.f) - std::clamp(b[k], 0.f, 1.f));
        sum += d * d;
        e.max_abs = std::max(e.max_abs, std::abs(d));
      }
      ++e.pixels;
    }
  if (e.pixels == 0) return e;
  e.rmse = std::sqrt(sum / (3.0 * e.pixels));
  e.psnr_db = e.rmse > 0 ? 20 * std::log10(255.0 / e.rmse) : 99.0;  // 99 dB stands for identical
  return e;
}

OIIO::ImageBuf differenceImage(const OIIO::ImageBuf& a, const OIIO::ImageBuf& b, double& range) {
  const auto& s = a.spec();
  std::vector<float> grey(size_t(s.width) * s.height);
  float peak = 0;
  for (int y = 0; y < s.height; ++y)
    for (int x = 0; x < s.width; ++x) {
      float pa[3], pb[3];
      a.getpixel(x, y, pa, 3);
      b.getpixel(x, y, pb, 3);
      float g = 0;
      for (int k = 0; k < 3; ++k) g += std::abs(std::clamp(pa[k], 0.f, 1.f) - std::clamp(pb[k], 0.f, 1.f)) / 3;
      grey[size_t(y) * s.width + x] = g;
      peak = std::max(peak, g);
    }
  OIIO::ImageBuf out(OIIO::ImageSpec(s.width, s.height, 1, OIIO::TypeDesc::FLOAT));
  for (int y = 0; y < s.height; ++y)
    for (int x = 0; x < s.width; ++x) {
      const float v = peak > 0 ? grey[size_t(y) * s.width + x] / peak : 0.f;
      out.setpixel(x, y, &v, 1);
    }
  range = 255.0 * peak;
  return out;
}

void writeImage(const OIIO::ImageBuf& image, const std::filesystem::path& file) {
  WritingOutputs guard;  // Ctrl-C waits for the rename (host/util/interrupt.h)
  const auto tmp = temporaryBeside(file);
  writeImageAs(image, tmp, file);
  renameInto(tmp, file);
}

void writeTextFile(const std::string& text, const std::filesystem::path& file) {
  WritingOutputs guard;
  const auto tmp = temporaryBeside(file);
  writeTextAs(text, tmp, file);
  renameInto(tmp, file);
}

void checkOutputFolder(const std::filesystem::path& folder) {
  WritingOutputs guard;
  std::vector<fs::path> created;
  makeFolder(folder, created);
  const fs::path probe = (folder.empty() ? fs::path(".") : folder) / fmt::format(".ercube-probe.{}", getpid());
  const bool ok = bool(std::ofstream(probe, std::ios::binary) << "");
  std::error_code ec;
  fs::remove(probe, ec);
  removeFolders(created);
  if (!ok) throw Error(fmt::format("{}: cannot write into the output folder", folder.string()), kExitCantCreate);
}

OutputFiles::OutputFiles(std::filesystem::path folder) : folder_(std::move(folder)) {
  throwIfInterrupted();
  makeFolder(folder_, created_);
}

OutputFiles::~OutputFiles() {
  if (committed_) return;
  std::error_code ec;
  for (const auto& [tmp, file] : staged_) fs::remove(tmp, ec);
  removeFolders(created_);
}

std::filesystem::path OutputFiles::stage(const std::string& name) {
  throwIfInterrupted();
  const fs::path file = folder_ / name;
  std::error_code ec;
  if (fs::is_directory(file, ec))
    throw Error(fmt::format("{}: cannot write: a folder of that name is in the way", file.string()), kExitCantCreate);
  staged_.emplace_back(temporaryBeside(file), file);
  return staged_.back().first;
}

void OutputFiles::image(const OIIO::ImageBuf& image, const std::string& name) {
  const fs::path tmp = stage(name);
  writeImageAs(image, tmp, folder_ / name);
}

void OutputFiles::text(const std::string& text, const std::string& name) {
  const fs::path tmp = stage(name);
  writeTextAs(text, tmp, folder_ / name);
}

void OutputFiles::commit() {
  throwIfInterrupted();
  // Renaming a file over a file cannot fail half-way; every name was checked when it was staged.
  for (const auto& [tmp, file] : staged_) renameInto(tmp, file);
  committed_ = true;
}

}  // namespace ercube
