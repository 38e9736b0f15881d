// The paper's Fig 8 with the paper's comparator (§3.1): ER against oversampling followed by one
// Bartlett filter as wide as ER's cascade of merges (render.method = "over-bartlett"), which the
// paper says gives identical rear halves; and the cascade's impulse response against that one
// filter.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <vector>

#include <fmt/format.h>

#include "host/frame/frame.h"
#include "host/golden/golden.h"
#include "host/baselines/reference.h"
#include "host/driver/run.h"
#include "host/scene/scene.h"
#include "rtl_model/numerics.h"

namespace ercube {
namespace {

// The baseplane ray (m, n) of a frame, in the frame's front-level indices (nullptr outside).
template <class Rays>
auto rayAt(const Frame& f, const Rays& rays, int width, int m, int n) -> decltype(&rays[0]) {
  const Level& l = f.plan.levels[0];
  if (m < l.m_lo || m > l.m_hi || n < l.n_lo || n > l.n_hi) return nullptr;
  return &rays[size_t(n - l.n_lo) * width + (m - l.m_lo)];
}

// Impulses in one slice of ER's rear region, nothing elsewhere: the rear region's rays hold the
// impulses' bilinear footprints, and ER's three merges must then equal one Bartlett filter of
// width 8 on them (Eq. 7): in double precision to rounding error, in fixed point within the
// roundings (three of half an LSB against one).
TEST(Fig8, CascadeOfMergesIsOneWideBartlettFilter) {
  const Scene scene =
      loadScene("", {"volume.size=[48,48,60]", "camera.eye=[23.5,23.5,-4]", "camera.look_at=[23.5,23.5,30]",
                     "camera.fov_deg=120", "camera.image=[48,48]", "transfer.points=[[0,1,1,1,0],[1,1,1,1,0.5]]",
                     "light.ambient=1", "light.diffuse=0", "light.specular=0", "datapath.color_bits=12",
                     "datapath.alpha_bits=12", "datapath.buffer_bits=20", "render.threads=2"});
  Volume vol;
  vol.size = scene.volume.size;
  vol.bits = 8;
  vol.voxels.assign(size_t(48) * 48 * 60, 0);
  for (auto [x, y] : {std::pair{20, 23}, {29, 31}, {12, 9}, {40, 36}})
    vol.voxels[vol.index(x, y, 50)] = 255;  // slice 50: region 3 of [0,3], [4,11], [12,27], [28,59]
  const Frame er = prepareFrame(scene, vol, Method::Er), ob = prepareFrame(scene, vol, Method::OverBartlett);
  ASSERT_EQ(er.plan.levels.size(), 4u);
  ASSERT_EQ(ob.plan.wide_k, 3);
  ASSERT_EQ(ob.plan.levels.size(), 2u);
  // The comparator samples every slice on ER's rear lattice: ER's rear slices register for register.
  const Level &erRear = er.plan.levels.back(), &obRear = ob.plan.levels.back();
  EXPECT_EQ(erRear.lattice_depth, obRear.lattice_depth);
  EXPECT_EQ(obRear.slices.size(), size_t(60));
  for (const SliceSetup& s : erRear.slices) {
    const SliceSetup& t = obRear.slices[size_t(59 - s.slice)];
    EXPECT_EQ(std::tie(t.slice, t.origin_u, t.origin_v, t.step), std::tie(s.slice, s.origin_u, s.origin_v, s.step));
  }
  const DoubleResult de = renderDouble(er, 2), dobar = renderDouble(ob, 2);
  const GoldenResult ge = renderGolden(er, 2), gob = renderGolden(ob, 2);
  double peak = 0, worstDouble = 0;
  int64_t worstFixed = 0, compared = 0;
  for (int n = ob.plan.levels[0].n_lo; n <= ob.plan.levels[0].n_hi; ++n)
    for (int m = ob.plan.levels[0].m_lo; m <= ob.plan.levels[0].m_hi; ++m) {
      const auto* a = rayAt(er, de.baseplane.rays, de.baseplane.width, m, n);
      const auto* b = rayAt(ob, dobar.baseplane.rays, dobar.baseplane.width, m, n);
      const auto* fa = rayAt(er, ge.baseplane.rays, ge.baseplane.width, m, n);
      const auto* fb = rayAt(ob, gob.baseplane.rays, gob.baseplane.width, m, n);
      if (!a || !b) continue;
      ++compared;
      peak = std::max(peak, b->a);
      worstDouble = std::max(worstDouble, std::abs(a->a - b->a));
      for (int k = 0; k < 4; ++k) worstFixed = std::max(worstFixed, std::abs(int64_t((*fa)[k]) - int64_t((*fb)[k])));
    }
  EXPECT_GT(compared, 100);
  EXPECT_GT(peak, 1e-3);
  EXPECT_LT(worstDouble, 1e-12 + 1e-9 * peak);
  EXPECT_LE(worstFixed, 2);
}

// Fig 8 on Fig 7's test volume (checker of 3^3 cubes), scaled to 96^3: the rear halves of ER and
// the comparator are identical on nearly every pixel of the 8-bit images, and differ by a few grey
// levels at most; plain oversampling (rays one per voxel at the rear slice, never merged) differs
// tens of times more. The halves are the reference's mean depth.
TEST(Fig8, RearHalvesOfErAndItsComparatorAreIdentical) {
  const std::vector<std::string> o = {
      "volume.generator=\"checker\"", "volume.cube=3",     "volume.size=[96,96,96]", "camera.eye=[48,48,-48]",
      "camera.look_at=[48,48,48]",    "camera.fov_deg=90", "camera.image=[96,96]",   "render.threads=2"};
  auto render = [&](const char* method, bool reference) {
    std::vector<std::string> m = o;
    m.push_back(fmt::format("render.method=\"{}\"", method));
    return renderScene(loadScene("", m), reference);
  };
  const auto er = render("er", true), ob = render("over-bartlett", false), over = render("over", false);
  const std::vector<double>& depth = er->reference->mean_depth;
  auto grey = [](const OIIO::ImageBuf& img, int x, int y) {
    float px[4] = {0, 0, 0, 0};
    img.getpixel(x, y, px, 3);
    double sum = 0;
    for (int k = 0; k < 3; ++k) sum += std::lround(std::clamp(double(px[k]), 0.0, 1.0) * 255);
    return sum;
  };
  struct Half {
    int pixels = 0, identical = 0;
    double maxDiff = 0, sumDiff = 0;
  };
  Half obRear, overRear;
  for (int y = 0; y < 96; ++y)
    for (int x = 0; x < 96; ++x) {
      if (depth[size_t(y) * 96 + x] < 48) continue;  // front half, or empty
      const double e = grey(er->image, x, y);
      const double db = std::abs(e - grey(ob->image, x, y)) / 3, dov = std::abs(e - grey(over->image, x, y)) / 3;
      for (auto [h, d] : {std::pair{&obRear, db}, {&overRear, dov}}) {
        ++h->pixels;
        h->identical += d == 0;
        h->maxDiff = std::max(h->maxDiff, d);
        h->sumDiff += d;
      }
    }
  ASSERT_GT(obRear.pixels, 500);
  // Measured: 1393 of 1484 identical (94 %), max 6.3 grey levels, mean 0.11; oversampling 18
  // identical, max 32.7, mean 7.8 (at 256^3, docs/paper-reproduction.md: 97.9 %, max 5).
  EXPECT_GE(obRear.identical, 0.9 * obRear.pixels) << obRear.identical << " of " << obRear.pixels;
  EXPECT_LE(obRear.maxDiff, 8);
  EXPECT_GT(overRear.sumDiff, 20 * obRear.sumDiff);
  if (std::getenv("ERCUBE_NUMERICS_TABLE"))
    std::printf(
        "rear half %d px: over-bartlett identical %d, max %.2f, mean %.4f; over identical %d, max %.2f, mean %.4f\n",
        obRear.pixels, obRear.identical, obRear.maxDiff, obRear.sumDiff / obRear.pixels, overRear.identical,
        overRear.maxDiff, overRear.sumDiff / overRear.pixels);
}

}  // namespace
}  // namespace ercube
