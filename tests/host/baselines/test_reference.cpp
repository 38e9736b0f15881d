// The high-quality reference (host/baselines/reference.cpp): the "box" pixel filter is unchanged bit for bit,
// and the "gaussian" one (sigma 0.5 pixel over a 2 x 2-pixel footprint) leaves less energy near the
// pixel Nyquist limit on a checker that is finer than a pixel.
#include <gtest/gtest.h>

#include <cmath>
#include <complex>
#include <cstdint>
#include <cstring>
#include <string>
#include <vector>

#include "host/driver/run.h"
#include "host/scene/scene.h"

namespace {

// fig6-left in small: the 48^3 checker with 3^3 subcubes, the image plane on the front face; the
// rear wall's period (6 voxels at about 5 voxels per pixel) is past the pixel Nyquist limit.
std::vector<std::string> fig6Small(std::vector<std::string> extra) {
  std::vector<std::string> o = {
      "render.threads=2",      "volume.generator=\"checker\"", "volume.size=[48,48,48]",
      "volume.cube=3",         "camera.eye=[23.5,23.5,-12]",   "camera.look_at=[23.5,23.5,23.5]",
      "camera.fov_deg=126.87", "camera.image=[48,48]",         "render.method=\"er\""};
  o.insert(o.end(), extra.begin(), extra.end());
  return o;
}

std::vector<float> grey(const ercube::ReferenceImage& ref) {
  const int W = ref.image.spec().width, H = ref.image.spec().height;
  std::vector<float> g(size_t(W) * H);
  for (int y = 0; y < H; ++y)
    for (int x = 0; x < W; ++x) {
      float px[3];
      ref.image.getpixel(x, y, px, 3);
      g[size_t(y) * W + x] = (px[0] + px[1] + px[2]) / 3;
    }
  return g;
}

uint64_t fnv(const ercube::ReferenceImage& ref) {
  uint64_t h = 1469598103934665603ull;
  auto add = [&](const void* p, size_t n) {
    for (size_t i = 0; i < n; ++i) h = (h ^ static_cast<const unsigned char*>(p)[i]) * 1099511628211ull;
  };
  const int W = ref.image.spec().width, H = ref.image.spec().height;
  for (int y = 0; y < H; ++y)
    for (int x = 0; x < W; ++x) {
      float px[3];
      ref.image.getpixel(x, y, px, 3);
      add(px, sizeof px);
    }
  add(ref.mean_depth.data(), ref.mean_depth.size() * sizeof(double));
  add(&ref.samples, sizeof ref.samples);
  return h;
}

// Share of the non-DC power of the grey image at max(|fx|, |fy|) > 0.25 cycles per pixel.
double highFrequencyShare(const std::vector<float>& g, int n) {
  double mean = 0;
  for (float v : g) mean += v;
  mean /= g.size();
  double hi = 0, all = 0;
  for (int ky = 0; ky < n; ++ky)
    for (int kx = 0; kx < n; ++kx) {
      if (kx == 0 && ky == 0) continue;
      std::complex<double> s = 0;
      for (int y = 0; y < n; ++y)
        for (int x = 0; x < n; ++x)
          s += (g[size_t(y) * n + x] - mean) * std::polar(1.0, -2 * M_PI * (double(kx) * x + double(ky) * y) / n);
      const double p = std::norm(s);
      const double fx = std::abs((kx <= n / 2 ? kx : kx - n) / double(n)),
                   fy = std::abs((ky <= n / 2 ? ky : ky - n) / double(n));
      all += p;
      if (std::max(fx, fy) > 0.25) hi += p;
    }
  return hi / all;
}

TEST(Reference, BoxIsUnchanged) {
  // The checksum of the box reference with point samples on the 8-bit volume, as
  // host/baselines/reference.cpp rendered it before the filter and integration keys and the 16-bit volume
  // (this compiler and libm; a different toolchain may round the transfer or pow differently).
  // renderReference is called on the frame itself, whose volume has the datapath's 8 bits.
  const ercube::Scene scene =
      ercube::loadScene({}, fig6Small({"reference.supersample=4", "reference.integration=\"points\""}));
  const auto r = ercube::renderScene(scene, false);
  const auto def = ercube::renderReference(r->frame, scene.reference, 0);
  const ercube::Scene boxScene = ercube::loadScene(
      {}, fig6Small({"reference.supersample=4", "reference.filter=\"box\"", "reference.integration=\"points\""}));
  const auto box = ercube::renderReference(r->frame, boxScene.reference, 0);
  EXPECT_EQ(fnv(def), fnv(box));
  EXPECT_EQ(fnv(box), 0x2a623a32654b086dull) << std::hex << fnv(box);
}

TEST(Reference, GaussianHasLessEnergyNearNyquist) {
  const auto box = ercube::renderScene(ercube::loadScene({}, fig6Small({"reference.supersample=4"})), true);
  const auto gauss = ercube::renderScene(
      ercube::loadScene({}, fig6Small({"reference.supersample=4", "reference.filter=\"gaussian\""})), true);
  const double hb = highFrequencyShare(grey(*box->reference), 48), hg = highFrequencyShare(grey(*gauss->reference), 48);
  EXPECT_LT(hg, 0.6 * hb) << "box " << hb << ", gaussian " << hg;
  RecordProperty("hf_box", std::to_string(hb));
  RecordProperty("hf_gaussian", std::to_string(hg));
  // Inside the image the Gaussian traces the box's rays (same grid), once each; its one-pixel
  // border misses the volume here (the front face fills the image), so the counts agree.
  EXPECT_EQ(gauss->reference->samples, box->reference->samples);
  // Same picture otherwise: the mean grey level agrees within a few percent.
  double mb = 0, mg = 0;
  for (float v : grey(*box->reference)) mb += v;
  for (float v : grey(*gauss->reference)) mg += v;
  EXPECT_NEAR(mg / mb, 1.0, 0.05);
}

TEST(Reference, GaussianOddSupersampleAndScene) {
  // s = 3 and s = 8 both run; an unknown filter name is refused.
  for (const char* s : {"reference.supersample=3", "reference.supersample=8"}) {
    const auto g = ercube::renderScene(
        ercube::loadScene({}, fig6Small({s, "reference.filter=\"gaussian\"", "camera.image=[16,16]"})), true);
    EXPECT_GT(g->reference->samples, 0);
  }
  EXPECT_THROW(ercube::loadScene({}, {"reference.filter=\"lanczos\""}), std::exception);
  EXPECT_THROW(ercube::loadScene({}, {"reference.supersample=9"}), std::exception);
}

}  // namespace

namespace {

// The datapath's voxel_bits round the voxels the golden model and the array see; the reference
// sees the volume at 16 bits whatever they are, so that their rounding is part of the error.
TEST(Reference, SeesTheVolumeAtSixteenBitsWhateverTheDatapath) {
  const auto at8 = ercube::renderScene(
      ercube::loadScene({}, fig6Small({"volume.generator=\"sphere\"", "datapath.voxel_bits=8"})), true);
  const auto at12 = ercube::renderScene(
      ercube::loadScene({}, fig6Small({"volume.generator=\"sphere\"", "datapath.voxel_bits=12"})), true);
  EXPECT_EQ(fnv(*at8->reference), fnv(*at12->reference));
  EXPECT_EQ(at8->report["reference"]["voxel_bits"].get<int>(), 16);
  EXPECT_NE(fnv(*at8->reference), 0u);
  // ... while the golden model's images differ with the voxels it was given.
  EXPECT_NE(at8->report["error"]["rmse"].get<double>(), at12->report["error"]["rmse"].get<double>());
}

}  // namespace
