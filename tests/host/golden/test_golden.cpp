// The golden model: the cascaded Bartlett filter of §3.1 (Eq. 7 and equal sample weights), an
// impulse rendered end to end, the fixed-point datapath against double precision within the
// bound derived in docs/numerics.md, and the six major axes / flips.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <functional>
#include <string>
#include <vector>

#include <fmt/format.h>
#include <glm/geometric.hpp>

#include "host/frame/frame.h"
#include "host/frame/geometry.h"
#include "host/golden/golden.h"
#include "host/scene/resolve.h"
#include "host/scene/scene.h"
#include "host/frame/tables.h"
#include "host/volume/volume.h"
#include "rtl_model/numerics.h"
#include "tests/host/bound_tracker.h"

using ercube::Frame;
using ercube::Method;
using ercube::Scene;
using ercube::Volume;
namespace num = ercube::num;
using ercube::test::BoundTracker;
using ercube::test::compare;
using ercube::test::Comparison;
using ercube::test::normalised;
using ercube::test::RayBounds;

namespace {

// ---------------------------------------------------------------------------------------------
// Cascaded merges on plain buffers

struct Grid {
  int m_lo, n_lo, w, h;
  std::vector<int64_t> v;
  int64_t at(int m, int n) const {
    const int x = m - m_lo, y = n - n_lo;
    return x < 0 || y < 0 || x >= w || y >= h ? 0 : v[size_t(y) * w + x];
  }
  int64_t sum() const {
    int64_t s = 0;
    for (int64_t x : v) s += x;
    return s;
  }
};

// One bartlettMerge onto every parent of a child that could be non-zero.
Grid merge(const Grid& c) {
  Grid p;
  p.m_lo = int(num::ceilDiv(c.m_lo - 1, 2));
  p.n_lo = int(num::ceilDiv(c.n_lo - 1, 2));
  const int m_hi = int(num::floorDiv(c.m_lo + c.w - 1 + 1, 2)), n_hi = int(num::floorDiv(c.n_lo + c.h - 1 + 1, 2));
  p.w = m_hi - p.m_lo + 1;
  p.h = n_hi - p.n_lo + 1;
  p.v = ercube::bartlettMerge(c.v, c.m_lo, c.n_lo, c.w, c.h, p.m_lo, m_hi, p.n_lo, n_hi);
  EXPECT_EQ(p.v.size(), size_t(p.w) * p.h);
  return p;
}

Grid impulse(int lo, int hi, int m, int n, int64_t amplitude) {
  Grid g{lo, lo, hi - lo + 1, hi - lo + 1, {}};
  g.v.assign(size_t(g.w) * g.h, 0);
  g.v[size_t(n - lo) * g.w + (m - lo)] = amplitude;
  return g;
}

// The cascaded 1-D kernel after k merges: weight of child j on parent 0, times 4^k.
std::vector<int64_t> cascadedKernel(int k) {
  std::vector<int64_t> w{1};  // offsets 0..size-1 centred at (size-1)/2
  for (int i = 0; i < k; ++i) {
    // new[j] = sum_p w_prev[p] * tap[j - 2p]: upsample the previous kernel by 2, convolve (1,2,1).
    std::vector<int64_t> up(2 * w.size() - 1, 0);
    for (size_t p = 0; p < w.size(); ++p) up[2 * p] = w[p];
    std::vector<int64_t> out(up.size() + 2, 0);
    for (size_t j = 0; j < up.size(); ++j)
      for (int t = 0; t < 3; ++t) out[j + t] += up[j] * num::kBartlettTap[t];
    w = out;
  }
  return w;
}

// ---------------------------------------------------------------------------------------------
// Frames

Scene scene(std::vector<std::string> overrides) {
  overrides.insert(overrides.begin(), "render.threads=2");
  return ercube::loadScene({}, overrides);
}

std::string vec(glm::dvec3 v) { return fmt::format("[{},{},{}]", v.x, v.y, v.z); }

struct NumericsCase {
  std::string name;
  std::vector<std::string> overrides;
  Volume volume;
};

std::vector<NumericsCase> numericsCases() {
  return {
      {"sphere32",
       {"volume.size=[32,32,32]", "camera.eye=[19.3,13.9,-22]", "camera.look_at=[15.5,15.5,15.5]", "camera.fov_deg=80",
        "camera.image=[64,64]"},
       ercube::makeSphere({32, 32, 32}, 8)},
      {"checker48",
       {"volume.size=[48,48,48]", "camera.eye=[30.2,27.7,-20]", "camera.look_at=[23.5,23.5,23.5]", "camera.fov_deg=100",
        "camera.image=[64,64]"},
       ercube::makeChecker({48, 48, 48}, 4, 8)},
  };
}

}  // namespace

// ---------------------------------------------------------------------------------------------
// §3.1: the cascade of local Bartlett filters

// Eq. 7: two merges of (1,2,1)/4 give the n = 4 Bartlett weights 1,2,3,4,3,2,1 / 16 per
// dimension, /256 in 2-D. Amplitude 4096 = 16 * 256 keeps every intermediate value an integer.
TEST(Bartlett, TwoMergesGiveEquationSeven) {
  const int64_t A = 4096;
  const int64_t b4[7] = {1, 2, 3, 4, 3, 2, 1};  // offsets -3..3
  auto weight = [&](int j) -> int64_t { return j < -3 || j > 3 ? 0 : b4[j + 3]; };
  for (int j = -5; j <= 5; ++j)
    for (int k = -5; k <= 5; ++k) {
      const Grid g = merge(merge(impulse(-8, 8, j, k, A)));
      // Parent (q, r) of the second merge sees child (j, k) at offset (j - 4q, k - 4r).
      for (int r = g.n_lo; r < g.n_lo + g.h; ++r)
        for (int q = g.m_lo; q < g.m_lo + g.w; ++q)
          ASSERT_EQ(g.at(q, r), A / 256 * weight(j - 4 * q) * weight(k - 4 * r))
              << j << "," << k << " -> " << q << "," << r;
      EXPECT_EQ(g.sum(), A / 16) << j << "," << k;  // §3.1: total weight 4^-2
    }
  // The 1-D form: a row constant along v is filtered by 1,2,3,4,3,2,1 / 16 alone.
  for (int j = -4; j <= 4; ++j) {
    Grid row{-8, -8, 17, 17, std::vector<int64_t>(17 * 17, 0)};
    for (int y = 0; y < 17; ++y) row.v[size_t(y) * 17 + (j + 8)] = 160;
    const Grid g = merge(merge(row));
    for (int q = -1; q <= 1; ++q) EXPECT_EQ(g.at(q, 0), 10 * weight(j - 4 * q)) << "j " << j << " q " << q;
  }
}

// §3.1: after k merges every child ray, wherever it lies in the lattice, carries the same total
// weight 4^-k (2-D) to the coarser buffer, and its footprint is the cascaded Bartlett kernel.
TEST(Bartlett, EveryRayCarriesEqualWeight) {
  for (int k = 1; k <= 3; ++k) {
    const int64_t A = int64_t(1) << (4 * k + 6);  // 16^k * 64: every intermediate value exact
    const auto kern = cascadedKernel(k);
    const int half = int(kern.size() / 2), period = 1 << k;
    for (int j = 0; j < period; ++j)
      for (int i = 0; i < period; ++i) {
        const Grid c = impulse(-20, 20, j - 3, i + 1, A);
        Grid g = c;
        for (int t = 0; t < k; ++t) g = merge(g);
        EXPECT_EQ(g.sum() * (int64_t(1) << (2 * k)), A) << "k " << k << " child " << j - 3 << "," << i + 1;
        // Footprint: parent (q, r) gets A 4^-2k kern[child - 2^k q] kern[...].
        for (int r = g.n_lo; r < g.n_lo + g.h; ++r)
          for (int q = g.m_lo; q < g.m_lo + g.w; ++q) {
            const int ou = (j - 3) - period * q + half, ov = (i + 1) - period * r + half;
            const int64_t wu = ou < 0 || ou >= int(kern.size()) ? 0 : kern[ou];
            const int64_t wv = ov < 0 || ov >= int(kern.size()) ? 0 : kern[ov];
            ASSERT_EQ(g.at(q, r), (A >> (4 * k)) * wu * wv) << "k " << k;
          }
      }
    // The cascaded kernel is the Bartlett (tent) of half-width 2^(k+1) - 1 samples: weights
    // 1, 2, .., 2^k, .., 2, 1 (Eq. 1 with n = 2^k).
    ASSERT_EQ(int(kern.size()), 2 * period - 1);
    for (int t = 0; t < int(kern.size()); ++t) EXPECT_EQ(kern[t], period - std::abs(t - half)) << "k " << k;
  }
}

TEST(Bartlett, RoundingIsOneFinalHalfUp) {
  // 3x3 sums divided once, ties up: a single child of 8 at the centre gives round(16/16) = 1 on
  // its parent and round(8*2/16) = 1 ... and of 7: round(28/16) = 2, round(14/16) = 1, round(7/16) = 0.
  const Grid g = merge(impulse(-4, 4, 0, 0, 7));
  EXPECT_EQ(g.at(0, 0), 2);  // 7 * 4 / 16 = 1.75
  const Grid h = merge(impulse(-4, 4, 1, 0, 8));
  EXPECT_EQ(h.at(0, 0), 1);  // 8 * 2 / 16 = 1 exactly
  EXPECT_EQ(h.at(1, 0), 1);
  const Grid t = merge(impulse(-4, 4, 1, 1, 8));
  EXPECT_EQ(t.at(0, 0), 1);  // 8 * 1 / 16 = 0.5: ties round up
  const Grid n = merge(impulse(-4, 4, 1, 1, 7));
  EXPECT_EQ(n.at(0, 0), 0);  // 0.4375
}

// End to end: one impulse voxel rendered by ER, in each region in turn. Only one slice holds
// density, so each ray composites at most one non-zero sample onto an empty ray: the baseplane
// alpha is linear in the samples' alpha, the sum of the samples' alpha in that slice times 4^-k.
TEST(Bartlett, ImpulseFootprintThroughTheRenderer) {
  const int N = 32;
  const double e_z = 4;  // regions: slices [0,3], [4,11], [12,27], [28,31]
  const Scene sc = scene({"volume.size=[32,32,32]", "camera.eye=[16,16,-4]", "camera.look_at=[16,16,16]",
                          "camera.fov_deg=160", "camera.image=[64,64]", "transfer.points=[[0,1,1,1,0],[1,1,1,1,0.25]]",
                          "light.ambient=1", "light.diffuse=0", "light.specular=0", "datapath.color_bits=12",
                          "datapath.alpha_bits=12", "datapath.buffer_bits=20"});
  double prevVariance = -1;
  for (int z : {2, 8, 20, 30}) {
    SCOPED_TRACE(fmt::format("impulse at slice {}", z));
    Volume vol = ercube::makeImpulse({N, N, N}, 8);
    std::fill(vol.voxels.begin(), vol.voxels.end(), 0);
    vol.voxels[vol.index(16, 16, z)] = 255;
    const Frame f = ercube::prepareFrame(sc, vol, Method::Er);
    ASSERT_EQ(f.geometry.regions.size(), 4u);
    int region = -1;
    for (size_t i = 0; i < f.geometry.regions.size(); ++i)
      if (z >= f.geometry.regions[i].first_slice && z <= f.geometry.regions[i].last_slice) region = int(i);
    const auto golden = ercube::renderGolden(f, 2);
    const auto real = ercube::renderDouble(f, 2);
    const auto g = normalised(golden);
    const int W = golden.baseplane.width, H = golden.baseplane.height;
    const auto& front = f.plan.levels[0];
    const int cx = -front.m_lo, cy = -front.n_lo;  // ray 0 passes through the eye and the impulse
    // Sum of sample alphas in slice z: 0.25 (sum_m tent(m h))^2, h the spacing in slice z.
    const double h = (e_z + z) / f.geometry.regions[region].rear_depth;
    double tentSum = 1;
    for (int i = 1; i * h < 1; ++i) tentSum += 2 * (1 - i * h);
    const double expected = 0.25 * tentSum * tentSum / std::pow(4.0, region);
    double sumG = 0, sumD = 0, var = 0, peak = 0;
    int px = -1, py = -1;
    for (int y = 0; y < H; ++y)
      for (int x = 0; x < W; ++x) {
        const double a = g[size_t(y) * W + x].a, ad = real.baseplane.at(x, y).a;
        sumG += a;
        sumD += ad;
        var += ad * ((x - cx) * (x - cx) + (y - cy) * (y - cy)) * 0.25;  // baseplane spacing 1/2 voxel
        if (a > peak) peak = a, px = x, py = y;
        // Mirror symmetry about the centre ray: exact in double; within rounding in fixed point.
        const int mx = 2 * cx - x, my = 2 * cy - y;
        if (mx >= 0 && mx < W && my >= 0 && my < H) {
          EXPECT_NEAR(ad, real.baseplane.at(mx, my).a, 1e-12);
          EXPECT_NEAR(a, g[size_t(my) * W + mx].a, 2e-3);
          EXPECT_NEAR(ad, real.baseplane.at(y, x).a, 1e-12);  // and about the diagonal
        }
        EXPECT_NEAR(a, ad, 2e-3);
      }
    EXPECT_NEAR(sumD, expected, 1e-9 * expected);  // §3.1, end to end
    EXPECT_NEAR(sumG, expected, 0.01 * expected);
    EXPECT_EQ(px, cx);
    EXPECT_EQ(py, cy);
    // In front-face voxels the footprint stays about one voxel wide whatever the depth: the
    // cascade's k merges widen it in rays exactly as perspective narrows the rays (§3.1). In the
    // impulse's own slice, i.e. in voxels of the data, it widens with the region index.
    var /= sumD;
    const double scale = (e_z + z) / e_z, sliceVar = var * scale * scale;
    EXPECT_GT(std::sqrt(var / 2), 0.1);
    EXPECT_LT(std::sqrt(var / 2), 0.5);
    EXPECT_GT(sliceVar, prevVariance) << "footprint must widen with the region index";
    if (std::getenv("ERCUBE_NUMERICS_TABLE"))
      std::printf("impulse slice %d region %d: rms radius %.3f front-face voxels, %.3f slice voxels\n", z, region,
                  std::sqrt(var / 2), std::sqrt(sliceVar / 2));
    prevVariance = sliceVar;
    // Colour is white: premultiplied colour equals alpha.
    for (int y = 0; y < H; ++y)
      for (int x = 0; x < W; ++x) EXPECT_NEAR(real.baseplane.at(x, y).r, real.baseplane.at(x, y).a, 1e-12);
  }
}

// ---------------------------------------------------------------------------------------------
// Fixed point against double precision (docs/numerics.md, "Error bound")

TEST(Numerics, FixedPointWithinDerivedBound) {
  const bool print = std::getenv("ERCUBE_NUMERICS_TABLE") != nullptr;
  if (print)
    std::printf(
        "| scene | method | samples | max err | max bound | rms err | rms bound | worst err/bound "
        "|\n|---|---|---|---|---|---|---|---|\n");
  for (auto& c : numericsCases()) {
    const Scene sc = scene(c.overrides);
    for (Method m : {Method::Under, Method::Over, Method::Er, Method::ErFrontToBack}) {
      SCOPED_TRACE(c.name + " " + ercube::methodName(m));
      const Frame f = ercube::prepareFrame(sc, c.volume, m);
      const auto golden = ercube::renderGolden(f, 2);
      const auto real = ercube::renderDouble(f, 2);
      BoundTracker tracker(f);
      const RayBounds b = tracker.run();
      EXPECT_EQ(tracker.samples, golden.counts.samples);
      ASSERT_EQ(b.width, golden.baseplane.width);
      ASSERT_EQ(b.height, golden.baseplane.height);
      // The tracker's exact rays are renderDouble's.
      double exactDiff = 0;
      for (size_t i = 0; i < b.exact.size(); ++i)
        for (int k = 0; k < 4; ++k)
          exactDiff = std::max(exactDiff, std::abs(b.exact[i][k] - real.baseplane.rays[i][k]));
      EXPECT_LT(exactDiff, 1e-12);
      const Comparison cmp = compare(normalised(golden), real.baseplane.rays, b);
      EXPECT_EQ(cmp.exceed, 0) << "worst ratio " << cmp.worstRatio;
      EXPECT_LE(cmp.maxErr, cmp.maxBound);
      EXPECT_LE(cmp.rmsErr, cmp.rmsBound);
      EXPECT_GT(cmp.maxErr, 0);       // the datapath is not exact...
      EXPECT_LT(cmp.rmsBound, 0.15);  // ...and the bound says something (see docs/numerics.md)
      EXPECT_LT(cmp.maxBound, 1.0);
      if (print)
        std::printf("| %s | %s | %lld | %.4f | %.4f | %.5f | %.5f | %.3f |\n", c.name.c_str(),
                    ercube::methodName(m).c_str(), static_cast<long long>(golden.counts.samples), cmp.maxErr,
                    cmp.maxBound, cmp.rmsErr, cmp.rmsBound, cmp.worstRatio);
    }
  }
}

// The bound is not vacuous: narrower datapaths measurably increase the error (and stay within
// their own bound), and a slightly wrong datapath is caught.
TEST(Numerics, BoundDetectsNarrowAndWrongDatapaths) {
  const bool print = std::getenv("ERCUBE_NUMERICS_TABLE") != nullptr;
  const auto cases = numericsCases();
  for (const auto& c : cases) {
    SCOPED_TRACE(c.name);
    auto measure = [&](std::vector<std::string> extra, Method m) {
      auto o = c.overrides;
      o.insert(o.end(), extra.begin(), extra.end());
      const Frame f = ercube::prepareFrame(scene(o), c.volume, m);
      BoundTracker t(f);
      const RayBounds b = t.run();
      return compare(normalised(ercube::renderGolden(f, 2)), ercube::renderDouble(f, 2).baseplane.rays, b);
    };
    for (Method m : {Method::Er, Method::ErFrontToBack}) {
      const Comparison base = measure({}, m);
      const Comparison weights = measure({"datapath.weight_bits=3"}, m);
      const Comparison colour = measure({"datapath.color_bits=4", "datapath.alpha_bits=4"}, m);
      const Comparison normals = measure({"datapath.normal_bits=2"}, m);
      EXPECT_EQ(weights.exceed, 0);
      EXPECT_EQ(colour.exceed, 0);
      EXPECT_EQ(normals.exceed, 0);
      EXPECT_GT(weights.rmsErr, 1.5 * base.rmsErr);
      EXPECT_GT(colour.rmsErr, 1.2 * base.rmsErr);
      EXPECT_GT(normals.rmsErr, 1.5 * base.rmsErr);
      EXPECT_GT(weights.rmsBound, base.rmsBound);
      EXPECT_GT(colour.rmsBound, base.rmsBound);
      if (print)
        std::printf(
            "%s %s rms err/bound: base %.5f/%.5f, weight_bits 3 %.5f/%.5f, colour+alpha 4 %.5f/%.5f, normal_bits 2 "
            "%.5f/%.5f\n",
            c.name.c_str(), ercube::methodName(m).c_str(), base.rmsErr, base.rmsBound, weights.rmsErr, weights.rmsBound,
            colour.rmsErr, colour.rmsBound, normals.rmsErr, normals.rmsBound);
    }
    // A wrong datapath: the double renderer with the transfer function's opacities 5% higher,
    // or its densities shifted by 2 codes, against the golden model of the true scene.
    const Frame f = ercube::prepareFrame(scene(c.overrides), c.volume, Method::Er);
    BoundTracker t(f);
    const RayBounds b = t.run();
    const auto golden = normalised(ercube::renderGolden(f, 2));
    // Wrong datapaths: the double renderer with a perturbed transfer function or light, against
    // the golden model of the true scene. Each must put some ray outside its bound. (Opacity
    // errors of a few % are invisible on the opaque sphere, whose rays saturate, so that one is
    // required of the semi-transparent checker walls only.)
    const bool checker = c.name.rfind("checker", 0) == 0;
    struct Wrong {
      const char* what;
      bool required;
      std::function<void(Frame&)> change;
    };
    const Wrong wrongs[] = {
        {"opacity x1.05", checker,
         [](Frame& w) {
           for (auto& p : w.transfer) p.rgba.a = std::min(1.0, p.rgba.a * 1.05);
         }},
        {"density +2 codes", true,
         [](Frame& w) {
           for (auto& p : w.transfer) p.density += 2.0 / 255;
         }},
        {"no specular", true, [](Frame& w) { w.phong.params.specular = 0; }},
        {"diffuse x0.8", true, [](Frame& w) { w.phong.params.diffuse *= 0.8; }},
        {"no ambient", true, [](Frame& w) { w.phong.params.ambient = 0; }},
    };
    for (const Wrong& w : wrongs) {
      Frame g = f;
      w.change(g);
      const Comparison cw = compare(golden, ercube::renderDouble(g, 2).baseplane.rays, b);
      if (w.required) {
        EXPECT_GT(cw.exceed, 0) << w.what << ": worst err/bound " << cw.worstRatio;
      }
      if (print)
        std::printf("%s er wrong datapath %s: %lld values over their bound, worst err/bound %.2f, max err %.4f\n",
                    c.name.c_str(), w.what, static_cast<long long>(cw.exceed), cw.worstRatio, cw.maxErr);
    }
  }
}

// ---------------------------------------------------------------------------------------------
// Major axes and flips

// A sphere centred in a 32^3 volume, seen from 24 voxels outside each of its six faces. In slice
// coordinates (u, v, s) every view is the same: the same eye (15.5, 15.5, -24), the same
// voxels (the sphere is invariant under the axis permutations and the flip), the same plan. The
// shaded image is the same only if the light is the same in slice coordinates too: a light
// fixed in the world is not (it is mirrored or permuted with the frame), so the bitwise check
// uses a light along the view direction; with the default light only the geometry must agree.
TEST(MajorAxis, SixSidesOfASphere) {
  const Volume vol = ercube::makeSphere({32, 32, 32}, 8);
  const glm::dvec3 c(15.5);
  struct View {
    glm::dvec3 offset, up;
    int axis;
    bool flip;
  };
  const View views[] = {
      {{0, 0, -39.5}, {0, 1, 0}, 2, false}, {{0, 0, 39.5}, {0, 1, 0}, 2, true},   {{-39.5, 0, 0}, {0, 1, 0}, 0, false},
      {{39.5, 0, 0}, {0, 1, 0}, 0, true},   {{0, -39.5, 0}, {0, 0, 1}, 1, false}, {{0, 39.5, 0}, {0, 0, 1}, 1, true},
  };
  std::vector<ercube::FixedBaseplane> headlight, world;
  std::vector<int64_t> samples;
  for (const View& v : views) {
    const glm::dvec3 eye = c + v.offset;
    SCOPED_TRACE("eye " + vec(eye));
    const std::vector<std::string> base = {
        "volume.generator=sphere", "volume.size=[32,32,32]", "camera.eye=" + vec(eye), "camera.look_at=" + vec(c),
        "camera.up=" + vec(v.up),  "camera.fov_deg=90",      "camera.image=[48,48]"};
    auto lit = base;
    lit.push_back("light.direction=" + vec(eye - c));
    const Frame f = ercube::prepareFrame(scene(lit), vol, Method::Er);
    EXPECT_EQ(f.geometry.major_axis, v.axis);
    EXPECT_EQ(f.geometry.frame.flip_s, v.flip);
    EXPECT_DOUBLE_EQ(f.geometry.e_z, 24);
    EXPECT_EQ(f.geometry.eye_slice, glm::dvec3(15.5, 15.5, -24));
    EXPECT_EQ(f.geometry.frame.axis[2], v.axis);
    const auto g = ercube::renderGolden(f, 2);
    headlight.push_back(g.baseplane);
    samples.push_back(g.counts.samples);
    // The frame maps slice to volume coordinates consistently with the flip.
    const glm::ivec3 front = f.geometry.frame.toVolume(3, 5, 0);
    EXPECT_EQ(front[v.axis], v.flip ? 31 : 0);
    world.push_back(ercube::renderGolden(ercube::prepareFrame(scene(base), vol, Method::Er), 2).baseplane);
  }
  for (size_t i = 1; i < headlight.size(); ++i) {
    EXPECT_EQ(samples[i], samples[0]) << "view " << i;
    ASSERT_EQ(headlight[i].width, headlight[0].width);
    ASSERT_EQ(headlight[i].height, headlight[0].height);
    EXPECT_TRUE(headlight[i].rays == headlight[0].rays) << "view " << i << " differs from view 0 bit for bit";
    ASSERT_EQ(world[i].rays.size(), world[0].rays.size());
  }
  // The world-fixed default light (0.3, 0.5, -1) is different in every view's slice frame, so the
  // shaded baseplanes differ (while the alpha channel, which does not depend on shading, agrees).
  bool anyDiffers = false;
  for (size_t i = 1; i < world.size(); ++i) {
    anyDiffers |= world[i].rays != world[0].rays;
    for (size_t r = 0; r < world[i].rays.size(); ++r)
      ASSERT_EQ(world[i].rays[r][3], world[0].rays[r][3]) << "view " << i;
  }
  EXPECT_TRUE(anyDiffers);
}

// An off-centre eye: the major axis is the one most parallel to the view among those the eye is
// outside of, even when the eye is further out along another axis.
TEST(MajorAxis, MostParallelAxisTheEyeIsOutsideOf) {
  ercube::Camera cam;
  cam.look_at = {16, 16, 16};
  cam.eye = {-10, 16, -40};  // outside along x and z; the view is mostly along +z
  ercube::Geometry g = ercube::computeGeometry(cam, {32, 32, 32}, "t");
  EXPECT_EQ(g.major_axis, 2);
  EXPECT_DOUBLE_EQ(g.e_z, 40);
  cam.eye = {-60, 16, -10};  // mostly along +x
  g = ercube::computeGeometry(cam, {32, 32, 32}, "t");
  EXPECT_EQ(g.major_axis, 0);
  EXPECT_DOUBLE_EQ(g.e_z, 60);
  EXPECT_EQ(g.frame.axis, (std::array<int, 3>{2, 1, 0}));
  cam.eye = {16, 20, 16 + 30};  // inside the x and y extents, behind the volume along z
  g = ercube::computeGeometry(cam, {32, 32, 32}, "t");
  EXPECT_EQ(g.major_axis, 2);
  EXPECT_TRUE(g.frame.flip_s);
  EXPECT_DOUBLE_EQ(g.e_z, 46 - 31);
  EXPECT_EQ(g.eye_slice, glm::dvec3(16, 20, -15));
}
