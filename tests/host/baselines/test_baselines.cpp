// The paper's baselines (docs/paper-reproduction.md): novins (image-order adaptive splitting,
// host/baselines/novins.cpp) and er-box (ER with a 2x2 box merge instead of the 3x3 Bartlett).
#include <gtest/gtest.h>

#include <cmath>
#include <string>
#include <vector>

#include <fmt/format.h>

#include "host/util/error.h"
#include "host/frame/frame.h"
#include "host/golden/golden.h"
#include "host/baselines/novins.h"
#include "host/driver/run.h"
#include "host/scene/scene.h"
#include "host/volume/volume.h"
#include "rtl_model/numerics.h"

using ercube::Method;
using ercube::Scene;
namespace num = ercube::num;

namespace {

Scene scene(std::vector<std::string> overrides) {
  overrides.insert(overrides.begin(), "render.threads=2");
  return ercube::loadScene({}, overrides);
}

const std::vector<std::string> kChecker = {
    "volume.generator=\"checker\"", "volume.size=[48,48,48]", "volume.cube=3",       "camera.eye=[24,24,-6]",
    "camera.look_at=[24,24,24]",    "camera.fov_deg=120",     "camera.image=[64,64]"};

TEST(Baselines, SampleCounts) {
  std::map<Method, int64_t> count;
  for (Method m : {Method::Under, Method::Over, Method::Er, Method::ErBox, Method::Novins}) {
    auto o = kChecker;
    o.push_back("render.method=\"" + ercube::methodName(m) + "\"");
    count[m] = ercube::renderScene(scene(o), false)->golden.counts.samples;
  }
  EXPECT_EQ(count[Method::ErBox], count[Method::Er]);  // same regions and lattice
  EXPECT_GT(count[Method::Novins], count[Method::Under]);
  EXPECT_LT(count[Method::Novins], count[Method::Over]);
  // Splitting keeps the ray spacing below a voxel: the count is of the order of ER's.
  EXPECT_GT(count[Method::Novins], count[Method::Er] / 4);
  EXPECT_LT(count[Method::Novins], count[Method::Er] * 4);
}

// A 2x2 box merge, cascaded k times, sends child ray j (0 <= j < 2^k) to parent 0 with weight
// 1/2^k along each axis, and nothing anywhere else: the box of width 2^k ((1,1)/2 cascaded).
TEST(Baselines, BoxMergeImpulseResponse) {
  const int64_t v = int64_t{1} << 20;
  for (int k = 1; k <= 3; ++k) {
    const int n = 1 << k, W = 2 * n;
    for (int j = -2; j < W; ++j) {
      SCOPED_TRACE(fmt::format("k {} child {}", k, j));
      // One row impulse at child (j, 0) in a buffer of children [-2, W) x [0, W).
      std::vector<int64_t> buf(size_t(W + 2) * W, 0);
      int lo = -2, width = W + 2, height = W;
      buf[size_t(j - lo)] = v;
      for (int step = 0; step < k; ++step) {
        const int plo = int(num::floorDiv(lo, 2)), phi = int(num::floorDiv(lo + width - 1, 2));
        const int pnhi = (height - 1) / 2;
        buf = ercube::boxMerge(buf, lo, 0, width, height, plo, phi, 0, pnhi);
        lo = plo;
        width = phi - plo + 1;
        height = pnhi + 1;
      }
      for (int m = lo; m < lo + width; ++m) {
        const int64_t got = buf[size_t(m - lo)];
        const int64_t want = (m == int(num::floorDiv(j, n))) ? v >> (2 * k) : 0;
        EXPECT_EQ(got, want) << "parent " << m;
      }
      for (size_t i = size_t(width); i < buf.size(); ++i) EXPECT_EQ(buf[i], 0);
    }
  }
  // One merge of a constant is the constant; a 2x2 block of 1, 2, 3, 4 rounds once, half up.
  const auto p = ercube::boxMerge({1, 2, 3, 4}, 0, 0, 2, 2, 0, 0, 0, 0);
  EXPECT_EQ(p[0], 3);  // (1 + 2 + 3 + 4) / 4 = 2.5 -> 3
}

TEST(Baselines, ErBoxFixedMatchesDouble) {
  const Scene sc = scene(kChecker);
  ercube::Volume vol = ercube::loadVolume(sc.volume, sc.datapath.voxel_bits);
  const auto f = ercube::prepareFrame(sc, vol, Method::ErBox);
  ASSERT_GT(f.plan.levels.size(), 2u);
  const auto g = ercube::renderGolden(f, 2);
  const auto d = ercube::renderDouble(f, 2);
  ASSERT_EQ(g.baseplane.rays.size(), d.baseplane.rays.size());
  const double mb = double(num::unormMax(g.bits));
  double worst = 0;
  for (size_t i = 0; i < g.baseplane.rays.size(); ++i)
    for (int k = 0; k < 4; ++k) worst = std::max(worst, std::abs(g.baseplane.rays[i][k] / mb - d.baseplane.rays[i][k]));
  EXPECT_LT(worst, 0.03);  // LUT quantisation (colour and normal), not the merge
  // And it is not ER: the filters differ.
  const auto e = ercube::renderGolden(ercube::prepareFrame(sc, vol, Method::Er), 2);
  EXPECT_NE(e.baseplane.rays, g.baseplane.rays);
}

TEST(Baselines, NovinsFixedMatchesDouble) {
  // The same rays and splits in fixed point and in double: the difference is the datapath's
  // quantisation (LUT colour and normal, Q16 positions, 8-bit weights), not the method.
  for (const auto& extra :
       {kChecker,
        std::vector<std::string>{"volume.generator=\"neuron\"", "volume.size=[48,48,48]", "camera.eye=[23.5,23.5,-16]",
                                 "camera.look_at=[23.5,23.5,23.5]", "camera.fov_deg=110", "camera.image=[64,64]"}}) {
    const Scene sc = scene(extra);
    ercube::Volume vol = ercube::loadVolume(sc.volume, sc.datapath.voxel_bits);
    const auto f = ercube::prepareFrame(sc, vol, Method::Novins);
    const auto g = ercube::renderNovins(f, 2);
    const auto d = ercube::renderNovinsDouble(f, 2);
    EXPECT_EQ(g.rays, d.rays);
    EXPECT_EQ(g.counts.samples, d.counts.samples);
    EXPECT_GT(g.max_split_depth, 0);
    double worst = 0, sum = 0, nonzero = 0;
    const int W = sc.camera.image.x, H = sc.camera.image.y;
    for (int y = 0; y < H; ++y)
      for (int x = 0; x < W; ++x) {
        float a[3], b[3];
        g.image.getpixel(x, y, a, 3);
        d.image.getpixel(x, y, b, 3);
        for (int k = 0; k < 3; ++k) {
          worst = std::max(worst, double(std::abs(a[k] - b[k])));
          sum += std::abs(a[k] - b[k]);
          nonzero += b[k] > 0;
        }
      }
    EXPECT_GT(nonzero, 0);
    // Measured: checker worst 0.052 (a few pixels on the subcubes' sharp edges, where the 8-bit
    // weights and the colour/normal LUTs move a sample along the steep transfer ramp), mean 0.0017;
    // neuron worst 0.017, mean 0.0001 (0..1 scale).
    EXPECT_LT(worst, 0.06);
    EXPECT_LT(sum / (3 * W * H), 0.003);
  }
}

TEST(Baselines, NovinsSphereCloseToReference) {
  const std::vector<std::string> o = {"volume.generator=\"sphere\"", "volume.size=[48,48,48]", "camera.eye=[24,24,-24]",
                                      "camera.look_at=[24,24,24]",   "camera.fov_deg=70",      "camera.image=[64,64]",
                                      "reference.supersample=1",     "reference.step=0.5"};
  auto on = o, oe = o;
  on.push_back("render.method=\"novins\"");
  oe.push_back("render.method=\"er\"");
  const auto n = ercube::renderScene(scene(on), true);
  const auto e = ercube::renderScene(scene(oe), true);
  const double rn = n->report["error"]["rmse"].get<double>(), re = e->report["error"]["rmse"].get<double>();
  // Both sample once per slice with uncorrected opacity (the reference corrects it): ER's own
  // error is the yardstick (measured: novins 18.1, er 13.6 on a 0..255 scale).
  EXPECT_LT(rn, 25.0);
  EXPECT_LT(rn, 1.6 * re + 2);
  EXPECT_GT(n->golden.counts.samples, 0);
  EXPECT_EQ(n->image.spec().width, 64);
}

TEST(Baselines, SimRefusesImageOrderAndBox) {
  for (const char* m : {"novins", "er-box"}) {
    auto o = kChecker;
    o.push_back(fmt::format("render.method=\"{}\"", m));
    try {
      ercube::simulateScene(scene(o), {});
      ADD_FAILURE() << m << " was simulated";
    } catch (const ercube::Error& err) {
      EXPECT_NE(std::string(err.what()).find("slice-order methods"), std::string::npos) << err.what();
    }
  }
}

TEST(Baselines, MethodNamesRoundTrip) {
  for (const char* m : {"novins", "er-box"}) EXPECT_EQ(ercube::methodName(ercube::parseMethod(m, "t")), m);
}

}  // namespace
