// Numerical stability on hard cases (docs/numerics.md, section 9.6): the fixed-point golden model
// against double precision, within the bound of section 9 (tests/host/bound_tracker.h), on views
// and widths at the edges of what a scene allows. Every case also checks that no value leaves its
// format (codes in [0, B]), and that the double engine and the image-order reference produce no
// NaN or infinity.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <limits>
#include <string>
#include <vector>

#include <fmt/format.h>

#include "tests/host/bound_tracker.h"
#include "host/util/error.h"
#include "host/frame/frame.h"
#include "host/frame/geometry.h"
#include "host/golden/golden.h"
#include "host/baselines/novins.h"
#include "host/baselines/reference.h"
#include "host/scene/resolve.h"
#include "host/scene/scene.h"
#include "host/frame/tables.h"
#include "host/volume/volume.h"
#include "rtl_model/numerics.h"

using ercube::Frame;
using ercube::Method;
using ercube::Scene;
using ercube::Volume;
using ercube::test::BoundTracker;
using ercube::test::Comparison;
using ercube::test::RayBounds;
namespace num = ercube::num;

namespace {

constexpr Method kBoundMethods[] = {Method::Under, Method::Over, Method::Er, Method::ErFrontToBack};

Scene scene(std::vector<std::string> overrides) {
  overrides.insert(overrides.begin(), "render.threads=2");
  return ercube::loadScene({}, overrides);
}

std::string vec(glm::dvec3 v) { return fmt::format("[{},{},{}]", v.x, v.y, v.z); }

bool printing() { return std::getenv("ERCUBE_NUMERICS_TABLE") != nullptr; }

// Regions by the code's definition (geometry.h): region i holds depths [e_z 2^i, e_z 2^(i+1)) and
// regions are added until one reaches past slice N-1, so there are floor(log2((N-1+e_z)/e_z)) + 1
// of them. This is ceil(log2(...)) except when (N-1+e_z)/e_z is a power of two: then slice N-1
// sits exactly on the front of one more region, which holds it alone.
int expectedRegions(double e_z, int n) { return int(std::floor(std::log2((n - 1 + e_z) / e_z))) + 1; }

// The regions partition slices 0..N-1 front to back, each slice in the region its depth says.
void expectRegionsPartition(const ercube::Geometry& g) {
  const int n = g.slices();
  ASSERT_FALSE(g.regions.empty());
  EXPECT_EQ(g.regions.front().first_slice, 0);
  EXPECT_EQ(g.regions.back().last_slice, n - 1);
  for (size_t i = 0; i < g.regions.size(); ++i) {
    const auto& r = g.regions[i];
    EXPECT_EQ(r.rear_depth, g.e_z * std::ldexp(1.0, int(i) + 1));
    if (i > 0) {
      EXPECT_EQ(r.first_slice, g.regions[i - 1].last_slice + 1) << "region " << i;
    }
    for (int s = r.first_slice; s <= r.last_slice; ++s) {
      const double d = g.e_z + s;
      EXPECT_GE(d, g.e_z * std::ldexp(1.0, int(i))) << "slice " << s << " region " << i;
      EXPECT_LT(d, r.rear_depth) << "slice " << s << " region " << i;
    }
  }
}

// Every position the plan hands to the datapath, origin + m * step in Q47.16, for m over each
// slice window, lies in [0, (dims - 1) 2^16] (section 9.6: the range of the ray positions); the
// step is positive and within half a Q16 unit of d / (D rate). Catches a wrapped or saturated
// position and a window computed past the volume.
void expectPositionsInRange(const Frame& f) {
  const auto& g = f.geometry;
  const int64_t uMax = int64_t(g.frame.dims.x - 1) << num::kPositionFracBits;
  const int64_t vMax = int64_t(g.frame.dims.y - 1) << num::kPositionFracBits;
  int64_t worst = 0;
  for (const auto& l : f.plan.levels)
    for (const auto& ss : l.slices) {
      const double d = g.e_z + ss.slice;
      EXPECT_GT(ss.step, 0);
      EXPECT_LE(std::abs(double(ss.step) - std::ldexp(d / (l.lattice_depth * f.plan.rate), num::kPositionFracBits)),
                0.5);
      if (ss.samples() == 0) continue;
      for (int64_t p : {ss.origin_u + ss.m_lo * ss.step, ss.origin_u + ss.m_hi * ss.step}) {
        EXPECT_GE(p, 0);
        EXPECT_LE(p, uMax);
      }
      for (int64_t p : {ss.origin_v + ss.n_lo * ss.step, ss.origin_v + ss.n_hi * ss.step}) {
        EXPECT_GE(p, 0);
        EXPECT_LE(p, vMax);
      }
      worst = std::max({worst, std::abs(ss.origin_u), std::abs(ss.origin_v)});
    }
  EXPECT_LT(worst, int64_t{1} << 62);
}

struct Checked {
  Comparison cmp;
  ercube::GoldenResult golden;
  ercube::DoubleResult real;
  int64_t undetermined = 0;  // early-termination decisions the bound could not make
};

// Golden against double within the bound of section 9, plus the saturation and finiteness checks.
Checked checkWithinBound(const std::string& name, const Frame& f) {
  SCOPED_TRACE(name + " " + ercube::methodName(f.plan.method));
  Checked c;
  c.golden = ercube::renderGolden(f, 2);
  c.real = ercube::renderDouble(f, 2);
  // No value beyond its format: every code of the baseplane in [0, B] (a negative int64 cast to
  // uint32 would show up as > B), every double in [0, 1] and finite.
  const uint32_t B = uint32_t(num::unormMax(f.datapath.buffer_bits));
  int64_t overCodes = 0, badDoubles = 0;
  for (const auto& r : c.golden.baseplane.rays)
    for (uint32_t x : r) overCodes += x > B;
  for (const auto& r : c.real.baseplane.rays)
    for (int k = 0; k < 4; ++k) badDoubles += !std::isfinite(r[k]) || r[k] < -1e-12 || r[k] > 1 + 1e-12;
  EXPECT_EQ(overCodes, 0);
  EXPECT_EQ(badDoubles, 0);
  BoundTracker tracker(f);
  const RayBounds b = tracker.run();
  c.undetermined = tracker.undetermined_terminations;
  EXPECT_EQ(tracker.samples, c.real.counts.samples);
  if (c.undetermined == 0) {
    EXPECT_EQ(c.golden.counts.samples, c.real.counts.samples);
  }
  EXPECT_EQ(b.width, c.golden.baseplane.width);
  EXPECT_EQ(b.height, c.golden.baseplane.height);
  double exactDiff = 0;
  for (size_t i = 0; i < std::min(b.exact.size(), c.real.baseplane.rays.size()); ++i)
    for (int k = 0; k < 4; ++k) exactDiff = std::max(exactDiff, std::abs(b.exact[i][k] - c.real.baseplane.rays[i][k]));
  EXPECT_LT(exactDiff, 1e-12);
  c.cmp = ercube::test::compare(ercube::test::normalised(c.golden), c.real.baseplane.rays, b);
  EXPECT_EQ(c.cmp.exceed, 0) << "worst err/bound " << c.cmp.worstRatio;
  if (printing())
    std::printf("| %s | %s | %zu | %lld | %.4f | %.4f | %.5f | %.5f | %.3f |\n", name.c_str(),
                ercube::methodName(f.plan.method).c_str(), f.plan.levels.size(),
                static_cast<long long>(c.golden.counts.samples), c.cmp.maxErr, c.cmp.maxBound, c.cmp.rmsErr,
                c.cmp.rmsBound, c.cmp.worstRatio);
  return c;
}

// The image-order reference of the same frame (coarse settings: this checks for NaN and infinity,
// not quality): every pixel finite and in [0, 1].
void expectFiniteReference(const Frame& f) {
  ercube::ReferenceSettings rs;
  rs.supersample = 1;
  rs.step = 0.5;
  const auto ref = ercube::renderReference(f, rs, 2);
  int64_t bad = 0;
  const int W = ref.image.spec().width, H = ref.image.spec().height;
  for (int y = 0; y < H; ++y)
    for (int x = 0; x < W; ++x) {
      float px[3];
      ref.image.getpixel(x, y, px, 3);
      for (float v : px) bad += !std::isfinite(v) || v < 0 || v > 1 + 1e-6f;
    }
  EXPECT_EQ(bad, 0) << "reference pixels not finite or outside [0, 1]";
  for (double d : ref.mean_depth) EXPECT_TRUE(std::isfinite(d));
}

// The checks every view case makes: positions in range, fixed point within the bound, and for
// er the reference finite.
Checked checkView(const std::string& name, const Frame& f) {
  expectPositionsInRange(f);
  Checked c = checkWithinBound(name, f);
  if (f.plan.method == Method::Er) expectFiniteReference(f);
  return c;
}

}  // namespace

// e_z far below a voxel (0.25 is the least computeGeometry accepts, 0.3): eight regions in 48
// slices. Would catch a region count or partition that drifts from the definition (a slice lost
// or counted twice between regions), Q16 positions that lose the tiny front steps, and a bound
// that does not cover the many levels (the fixed-vs-double comparison).
TEST(HardCases, TinyEzManyRegions) {
  const Volume vol = ercube::makeSphere({48, 48, 48}, 8);
  for (double e_z : {0.25, 0.3}) {
    SCOPED_TRACE(fmt::format("e_z {}", e_z));
    const glm::dvec3 eye(21.3, 25.9, -e_z);
    const Scene sc = scene({"volume.size=[48,48,48]", "camera.eye=" + vec(eye), "camera.look_at=[23.5,23.5,23.5]",
                            "camera.fov_deg=60", "camera.image=[32,32]"});
    for (Method m : kBoundMethods) {
      const Frame f = ercube::prepareFrame(sc, vol, m);
      EXPECT_DOUBLE_EQ(f.geometry.e_z, e_z);
      ASSERT_EQ(int(f.geometry.regions.size()), expectedRegions(e_z, 48));
      EXPECT_EQ(f.geometry.regions.size(), 8u);
      expectRegionsPartition(f.geometry);
      checkView(fmt::format("tiny e_z {}", e_z), f);
    }
  }
}

// Nearly parallel rays: the eye 3e4 and 1e5 voxels away, a field of view just wide enough for the
// volume. One region; every Q47.16 position within the volume (the origins are about eye_u 2^16,
// far from 2^63); the bound. Would catch an overflow or precision loss in origin/step at large
// depths (d / D is (e_z + s) / 2 e_z, which must not round to a wrong step), a region count that
// is not 1, and a footprint computed at d = 1e5 that empties the windows.
TEST(HardCases, HugeEzNearlyParallelRays) {
  const Volume vol = ercube::makeSphere({32, 32, 32}, 8);
  for (double e_z : {3e4, 1e5}) {
    SCOPED_TRACE(fmt::format("e_z {}", e_z));
    const double fov = 2 * std::atan(24.0 / e_z) * 180 / M_PI;
    const Scene sc =
        scene({"volume.size=[32,32,32]", "camera.eye=" + vec({15.7, 15.2, -e_z}), "camera.look_at=[15.5,15.5,15.5]",
               fmt::format("camera.fov_deg={}", fov), "camera.image=[32,32]"});
    for (Method m : kBoundMethods) {
      const Frame f = ercube::prepareFrame(sc, vol, m);
      EXPECT_DOUBLE_EQ(f.geometry.e_z, e_z);
      ASSERT_EQ(f.geometry.regions.size(), 1u);
      EXPECT_EQ(expectedRegions(e_z, 32), 1);
      expectRegionsPartition(f.geometry);
      // The whole volume is in view: every slice samples rays.
      for (const auto& ss : f.plan.levels[0].slices) EXPECT_GT(ss.samples(), 0) << "slice " << ss.slice;
      const Checked c = checkView(fmt::format("huge e_z {}", e_z), f);
      EXPECT_GT(c.golden.counts.samples, 0);
    }
  }
}

// The eye on a region boundary and on a half-voxel lateral position: e_z = 3 in 22 slices puts the
// region fronts e_z (2^i - 1) on slices 3, 9 and 21 = N - 1, so (N - 1 + e_z) / e_z = 8 exactly
// and a fourth region holds slice 21 alone (ceil(log2 8) = 3 would drop it). The eye at x.5 gives
// the rear lattice the phase 0.5 (round half away from zero) and halves it level by level. Would
// catch a boundary slice placed in the wrong region or lost, a wrong phase, and ties in the
// weights (positions at exact halves) that the bound does not cover.
TEST(HardCases, EyeOnRegionBoundaryAndHalfVoxel) {
  const Volume vol = ercube::makeSphere({22, 22, 22}, 8);
  const Scene sc = scene({"volume.size=[22,22,22]", "camera.eye=[10.5,10.5,-3]", "camera.look_at=[10.5,10.5,10.5]",
                          "camera.fov_deg=90", "camera.image=[32,32]"});
  for (Method m : kBoundMethods) {
    const Frame f = ercube::prepareFrame(sc, vol, m);
    const auto& g = f.geometry;
    EXPECT_DOUBLE_EQ(g.e_z, 3);
    ASSERT_EQ(g.regions.size(), 4u);
    EXPECT_EQ(int(g.regions.size()), expectedRegions(3, 22));
    expectRegionsPartition(g);
    const int fronts[] = {0, 3, 9, 21};
    for (int i = 0; i < 4; ++i) EXPECT_EQ(g.regions[i].first_slice, fronts[i]) << "region " << i;
    EXPECT_EQ(g.regions[3].last_slice, 21);
    const int L = int(f.plan.levels.size());
    EXPECT_EQ(f.plan.levels[L - 1].phase, glm::dvec2(0.5, 0.5));
    for (int i = 0; i < L; ++i) EXPECT_EQ(f.plan.levels[i].phase, glm::dvec2(std::ldexp(0.5, i - (L - 1))));
    // Slice 9 (depth 12) is the front of region 2 (D = 24): its step is exactly half a voxel.
    if (m == Method::Er || m == Method::ErFrontToBack)
      for (const auto& ss : f.plan.levels[2].slices)
        if (ss.slice == 9) {
          EXPECT_EQ(ss.step, num::kPositionOne / 2);
        }
    checkView("boundary e_z 3, eye x.5", f);
  }
}

// Rays steeper than 45 degrees: fov 150, the eye 2.2 voxels in front and off-centre. The edge rays
// move more than one voxel sideways per slice (checked on the plan), the frustum footprint is
// unbounded at some corners, and the over lattice has hundreds of rays per axis. Would catch a
// window or footprint that overflows or empties for grazing rays, and a bound whose position term
// (1 + |m|) 2^-17 does not cover large ray indices.
TEST(HardCases, RaysSteeperThan45Degrees) {
  const Volume vol = ercube::makeSphere({32, 32, 32}, 8);
  const Scene sc = scene({"volume.size=[32,32,32]", "camera.eye=[4.3,27.6,-2.2]", "camera.look_at=[12,20,16]",
                          "camera.fov_deg=150", "camera.image=[40,40]"});
  for (Method m : kBoundMethods) {
    const Frame f = ercube::prepareFrame(sc, vol, m);
    EXPECT_EQ(f.geometry.major_axis, 2);
    // Largest lateral slope of a sampled ray, voxels per slice: (m / rate + phase) / D.
    double slope = 0;
    for (const auto& l : f.plan.levels)
      for (const auto& ss : l.slices) {
        if (ss.samples() == 0) continue;
        for (int mm : {ss.m_lo, ss.m_hi}) slope = std::max(slope, std::abs(mm + l.phase.x) / l.lattice_depth);
        for (int nn : {ss.n_lo, ss.n_hi}) slope = std::max(slope, std::abs(nn + l.phase.y) / l.lattice_depth);
      }
    EXPECT_GT(slope, 1.0) << "no ray steeper than 45 degrees";
    checkView("steep fov 150", f);
  }
}

// Opacity 1.0 everywhere: the first sample of a ray makes it opaque. The composited opacity must
// reach B exactly and stay there (over: c_a = B and scaleRound(r, A - A, A) = 0; under: T = 0),
// never wrap past B; er-f2b with early termination stops every ray after its first sample, in the
// golden model and in double alike. Would catch an off-by-one saturation (B - 1, or B + 1 wrapped
// by a narrower store), a termination threshold that the fixed opacity never reaches (with
// early_termination = 1 it must reach B itself), and a difference in the sample counts.
TEST(HardCases, OpacitySaturatesEarly) {
  const Volume vol = ercube::makeSphere({32, 32, 32}, 8);
  const std::vector<std::string> base = {
      "volume.size=[32,32,32]", "camera.eye=[17.2,13.9,-30]", "camera.look_at=[15.5,15.5,15.5]",
      "camera.fov_deg=70",      "camera.image=[32,32]",       "transfer.points=[[0,0.2,0.5,1,1],[1,1,0.5,0.2,1]]"};
  const uint32_t B = uint32_t(num::unormMax(16));
  int64_t erSamples = 0;
  for (Method m : kBoundMethods) {
    const Frame f = ercube::prepareFrame(scene(base), vol, m);
    const Checked c = checkWithinBound("alpha 1", f);
    // Without merges (under, over) every ray that took a sample is exactly opaque; with merges
    // the rays whose 3x3 (or split) neighbourhood lies inside the buffer are.
    int64_t opaque = 0, partial = 0;
    for (size_t i = 0; i < c.golden.baseplane.rays.size(); ++i) {
      const uint32_t a = c.golden.baseplane.rays[i][3];
      opaque += a == B;
      partial += a != 0 && a != B;
      if (a == B) {
        EXPECT_EQ(c.real.baseplane.rays[i].a, 1.0);
      }
    }
    EXPECT_GT(opaque, int64_t(c.golden.baseplane.rays.size()) / 2) << ercube::methodName(m);
    if (m == Method::Under || m == Method::Over) {
      EXPECT_EQ(partial, 0) << ercube::methodName(m);
    }
    if (m == Method::Er) erSamples = c.golden.counts.samples;
  }
  for (double et : {0.95, 1.0}) {
    SCOPED_TRACE(fmt::format("early_termination {}", et));
    auto o = base;
    o.push_back(fmt::format("render.early_termination={}", et));
    const Frame f = ercube::prepareFrame(scene(o), vol, Method::ErFrontToBack);
    const Checked c = checkWithinBound(fmt::format("alpha 1, et {}", et), f);
    EXPECT_EQ(c.golden.counts.samples, c.real.counts.samples);
    EXPECT_LT(c.golden.counts.samples, erSamples / 4) << "early termination did not stop the opaque rays";
    if (et < 1) {
      EXPECT_EQ(c.undetermined, 0);
    }
  }
}

// Early ray termination completes the ray it ends (docs/numerics.md, section 7): a deep block of
// one colour lit by ambient light alone, so that every later sample of a ray has the colour of the
// sample that made it opaque. Terminating at 0.5 (after two samples of opacity 0.3) must then give
// each ray that ran the whole depth without termination its colour to within 1 % of full scale, in
// the fixed-point model and in double; dropping the remaining light would darken it by a third or
// more (0.8 x 0.34 of full scale in red).
TEST(HardCases, TerminationCompletesTheRay) {
  const int N = 32;
  Volume vol = ercube::makeImpulse({N, N, N}, 8);
  std::fill(vol.voxels.begin(), vol.voxels.end(), 255);
  const std::vector<std::string> base = {
      "volume.size=[32,32,32]", "camera.eye=[16,16,-6]", "camera.look_at=[16,16,16]",
      "camera.fov_deg=60",      "camera.image=[32,32]",  "transfer.points=[[0,0.8,0.6,0.4,0.3],[1,0.8,0.6,0.4,0.3]]",
      "light.ambient=1",        "light.diffuse=0",       "light.specular=0"};
  auto terminating = base;
  terminating.push_back("render.early_termination=0.5");
  const Frame off = ercube::prepareFrame(scene(base), vol, Method::ErFrontToBack);
  const Frame on = ercube::prepareFrame(scene(terminating), vol, Method::ErFrontToBack);
  const ercube::GoldenResult goldenOff = ercube::renderGolden(off, 2), goldenOn = ercube::renderGolden(on, 2);
  const ercube::DoubleResult realOff = ercube::renderDouble(off, 2), realOn = ercube::renderDouble(on, 2);
  ASSERT_LT(goldenOn.counts.samples, goldenOff.counts.samples / 4) << "the rays did not terminate";
  const double B = double(num::unormMax(16));
  int64_t compared = 0;
  for (size_t i = 0; i < goldenOff.baseplane.rays.size(); ++i) {
    if (goldenOff.baseplane.rays[i][3] < 0.999 * B) continue;  // left the volume early, or at the lattice's edge
    ++compared;
    SCOPED_TRACE(fmt::format("ray {}", i));
    EXPECT_EQ(double(goldenOn.baseplane.rays[i][3]), B);  // completed: fully opaque
    for (int k = 0; k < 3; ++k) {
      EXPECT_NEAR(double(goldenOn.baseplane.rays[i][k]), double(goldenOff.baseplane.rays[i][k]), 0.01 * B);
      EXPECT_NEAR(realOn.baseplane.rays[i][k], realOff.baseplane.rays[i][k], 0.01);
    }
  }
  EXPECT_GT(compared, int64_t(goldenOff.baseplane.rays.size()) / 2);
}

// A one-voxel slab in the last slice (density full, opacity 0.6, white), nothing else. It must
// appear in the baseplane of every method: the ray through the eye's lateral position (phase 0)
// meets it in the slab's interior, where every method gives opacity 0.6 (one sample of 0.6; the
// merges and splits average equal neighbours). Would catch the last slice dropped by the region
// loop or a window, the rear lattice or a merge losing it, and a gradient read past slice N-1.
TEST(HardCases, ThinSlabAtTheRear) {
  const int N = 32;
  Volume vol = ercube::makeImpulse({N, N, N}, 8);
  std::fill(vol.voxels.begin(), vol.voxels.end(), 0);
  for (int y = 0; y < N; ++y)
    for (int x = 0; x < N; ++x) vol.voxels[vol.index(x, y, N - 1)] = 255;
  const Scene sc = scene({"volume.size=[32,32,32]", "camera.eye=[16,16,-6]", "camera.look_at=[16,16,16]",
                          "camera.fov_deg=60", "camera.image=[32,32]", "transfer.points=[[0,1,1,1,0],[1,1,1,1,0.6]]",
                          "light.ambient=1", "light.diffuse=0", "light.specular=0"});
  for (Method m : {Method::Under, Method::Over, Method::Er, Method::ErBox, Method::ErFrontToBack}) {
    SCOPED_TRACE(ercube::methodName(m));
    const Frame f = ercube::prepareFrame(sc, vol, m);
    EXPECT_EQ(f.geometry.regions.back().last_slice, N - 1);
    const auto& front = f.plan.levels[0];
    ASSERT_EQ(front.phase, glm::dvec2(0));
    const ercube::GoldenResult golden = ercube::renderGolden(f, 2);
    const ercube::DoubleResult real = ercube::renderDouble(f, 2);
    const int cx = -front.m_lo, cy = -front.n_lo;
    const double B = double(num::unormMax(f.datapath.buffer_bits));
    EXPECT_NEAR(real.baseplane.at(cx, cy).a, 0.6, 1e-12);
    EXPECT_NEAR(golden.baseplane.at(cx, cy)[3] / B, 0.6, 4.0 / 255);  // alpha LUT rounding 1/510 and a few LSBs
    // Some sample of the last slice was taken.
    EXPECT_GT(golden.counts.samples_per_slice[N - 1], 0);
    if (m != Method::ErBox) checkWithinBound("thin rear slab", f);  // the tracker has no box merge
  }
  // The image-order methods see it too: Novins (fixed point and double) and the reference.
  const Frame f = ercube::prepareFrame(sc, vol, Method::Novins);
  const auto nov = ercube::renderNovins(f, 2), novd = ercube::renderNovinsDouble(f, 2);
  float px[3], pd[3];
  nov.image.getpixel(16, 16, px, 3);
  novd.image.getpixel(16, 16, pd, 3);
  EXPECT_GT(px[0], 0.3f);
  EXPECT_GT(pd[0], 0.3f);
  EXPECT_TRUE(std::isfinite(pd[0]) && std::isfinite(pd[1]) && std::isfinite(pd[2]));
  ercube::ReferenceSettings rs;
  const auto ref = ercube::renderReference(f, rs, 2);
  float pr[3];
  ref.image.getpixel(16, 16, pr, 3);
  EXPECT_GT(pr[0], 0.1f);
  expectFiniteReference(f);
}

// The largest table values at the widest formats: 16-bit voxels, transfer 1.0 everywhere, light
// coefficients 1, colour 16, alpha 16, buffer 24, weight 15, normal 8. Every LUT entry is its
// format's maximum, every sample's premultiplied colour is scaleRound(C, A B, C A) = B, whose
// product C A B < 2^56 is the largest intermediate of the datapath (docs/numerics.md section
// 9.6), and every ray that took a sample is (B, B, B, B) exactly. Would catch an int64 overflow
// (a wrapped product gives a wrong or negative code), a store narrower than 24 bits, and a
// saturating clamp that is off by one.
TEST(HardCases, LargestLutValuesAtWidestFormats) {
  const int64_t C = num::unormMax(16), A = num::unormMax(16), Bm = num::unormMax(24);
  // The largest product (section 9.6) and its scaleRound, computed in the datapath's own primitive.
  static_assert(num::unormMax(16) * num::unormMax(16) * num::unormMax(24) + num::unormMax(16) * num::unormMax(16) / 2 <
                std::numeric_limits<int64_t>::max() / 128);
  EXPECT_EQ(num::scaleRound(C, A * Bm, C * A), Bm);
  EXPECT_EQ(num::scaleRound(Bm, Bm, Bm), Bm);
  const Volume vol = ercube::makeSphere({32, 32, 32}, 16);
  const Scene sc =
      scene({"volume.size=[32,32,32]", "camera.eye=[19.3,13.9,-22]", "camera.look_at=[15.5,15.5,15.5]",
             "camera.fov_deg=60", "camera.image=[32,32]", "transfer.points=[[0,1,1,1,1],[1,1,1,1,1]]",
             "light.ambient=1", "light.diffuse=1", "light.specular=1", "datapath.color_bits=16",
             "datapath.alpha_bits=16", "datapath.buffer_bits=24", "datapath.weight_bits=15", "datapath.normal_bits=8"});
  for (Method m : kBoundMethods) {
    const Frame f = ercube::prepareFrame(sc, vol, m);
    ASSERT_EQ(f.datapath.voxel_bits, 16);
    if (m == Method::Under) {
      ASSERT_EQ(f.classification.rgba.size(), 65536u);
      for (const auto& e : f.classification.rgba) ASSERT_EQ(e, (std::array<uint16_t, 4>{65535, 65535, 65535, 65535}));
      for (const auto& e : f.shading.entries) {
        ASSERT_EQ(e[0], 65535);  // min(ambient + diffuse |n.L|, 1) = 1
        ASSERT_LE(e[1], 65535);
      }
    }
    const Checked c = checkWithinBound("largest values", f);
    for (size_t i = 0; i < c.golden.baseplane.rays.size(); ++i) {
      const auto& r = c.golden.baseplane.rays[i];
      if (m == Method::Under || m == Method::Over) {
        // No merges: a ray is empty or (B, B, B, B) exactly, in fixed point and in double.
        ASSERT_TRUE(r == (ercube::FixedRay{0, 0, 0, 0}) ||
                    r == (ercube::FixedRay{uint32_t(Bm), uint32_t(Bm), uint32_t(Bm), uint32_t(Bm)}))
            << "ray " << i << ": " << r[0] << " " << r[1] << " " << r[2] << " " << r[3];
      }
      for (int k = 0; k < 3; ++k) ASSERT_EQ(r[k], r[3]) << "white: premultiplied colour equals opacity";
    }
    EXPECT_LT(c.cmp.maxErr, 1e-6);
  }
}

// Eight cascaded merges in the narrowest widths: e_z = 0.25 in 66 slices gives 9 regions (8
// merges for er, 8 splits and 8 merges for er-f2b), with colour and alpha 4 bits, buffer 8,
// weight 1. The bound still holds; most of it is the per-sample terms (1/(2C) = 1/30 and the
// half-voxel weight truncation), less than half the 8 / (2B) of the merges (section 9.6). Would catch a
// merge whose rounding drifts by more than half an LSB per level (8 levels at 1/510 each), and
// codes that leave [0, 255] in the narrow buffer.
TEST(HardCases, EightMergesInNarrowestWidths) {
  const int N = 66;
  const Volume vol = ercube::makeSphere({N, N, N}, 8);
  // camera.near = 0.25 keeps slice 0, a quarter voxel from the eye (the default near plane at 1 clips it).
  const Scene sc = scene({"volume.size=[66,66,66]", "camera.eye=[30.8,34.1,-0.25]", "camera.look_at=[32.5,32.5,32.5]",
                          "camera.near=0.25", "camera.fov_deg=60", "camera.image=[32,32]", "datapath.color_bits=4",
                          "datapath.alpha_bits=4", "datapath.buffer_bits=8", "datapath.weight_bits=1"});
  for (Method m : {Method::Er, Method::ErFrontToBack}) {
    const Frame f = ercube::prepareFrame(sc, vol, m);
    ASSERT_EQ(f.geometry.regions.size(), 9u);
    EXPECT_EQ(expectedRegions(0.25, N), 9);
    expectRegionsPartition(f.geometry);
    const Checked c = checkWithinBound("8 merges, 4/4/8/w1", f);
    EXPECT_GT(c.cmp.maxErr, 0);
    // The merges' share of the bound, 8 / (2 B), is less than half of the RMS bound.
    EXPECT_LT(8 * 0.5 / 255, 0.5 * c.cmp.rmsBound);
  }
}

// The eye inside the volume, or closer than 0.25 voxel to it along every axis it looks along, is
// refused by computeGeometry (and so by prepareFrame, checkFrame and the scene runners) with a
// message naming camera.eye (docs/numerics.md section 9.6). Would catch an eye inside the volume
// producing a plan with e_z <= 0 (division by zero, negative depths).
TEST(HardCases, EyeInsideTheVolumeIsRefused) {
  ercube::Camera cam;
  cam.look_at = {16, 16, 16};
  for (glm::dvec3 eye : {glm::dvec3(16, 16, 16), glm::dvec3(3, 4, 5), glm::dvec3(16, 16, -0.2),
                         glm::dvec3(16, 16, 31.2), glm::dvec3(0, 0, 0)}) {
    cam.eye = eye;
    SCOPED_TRACE(vec(eye));
    try {
      ercube::computeGeometry(cam, {32, 32, 32}, "t");
      ADD_FAILURE() << "eye accepted";
    } catch (const ercube::Error& e) {
      EXPECT_NE(std::string(e.what()).find("camera.eye"), std::string::npos) << e.what();
    }
  }
  cam.eye = {16, 16, -0.25};  // exactly the least distance: accepted
  EXPECT_DOUBLE_EQ(ercube::computeGeometry(cam, {32, 32, 32}, "t").e_z, 0.25);
  cam.eye = {16, 16, -10};  // outside, but looking away from the volume
  cam.look_at = {16, 16, -20};
  EXPECT_THROW(ercube::computeGeometry(cam, {32, 32, 32}, "t"), ercube::Error);
}
