// The difftest case generator and shrinker (host/tools/difftest.h) without running the array: cases are
// reproducible, valid scenes, spread over what the generator promises; shrinking finds the
// smallest failing neighbour a greedy walk can reach. The array runs are the ctest tests in
// tests/difftest/.
#include <cmath>
#include <set>

#include <gtest/gtest.h>

#include "host/tools/difftest.h"
#include "host/util/error.h"
#include "host/frame/geometry.h"
#include "host/scene/scene.h"

namespace ercube {
namespace {

TEST(Difftest, SameSeedSameCase) {
  for (uint64_t seed : {1ull, 2ull, 977ull, 123456789ull}) {
    EXPECT_EQ(caseOverrides(randomCase(seed)), caseOverrides(randomCase(seed)));
    EXPECT_NE(caseOverrides(randomCase(seed)), caseOverrides(randomCase(seed + 1)));
  }
}

// Far back, ER's samples tend to N^3 (2 rate)^2, over the budget for a 48-voxel edge at rate 2: the
// draw lowers the rate there instead of moving the eye back to infinity (seed 4492 ran out of memory
// in regionBoundaries with an infinite e_z). Every outside eye of 20,000 seeds is finite and fits.
TEST(Difftest, EveryOutsideEyeIsFiniteAndFitsTheBudget) {
  for (uint64_t seed = 1; seed <= 20000; ++seed) {
    DiffCase c;
    ASSERT_NO_THROW(c = randomCase(seed)) << "seed " << seed;
    if (c.inside) continue;
    ASSERT_TRUE(std::isfinite(c.ez)) << "seed " << seed;
    ASSERT_LE(predictedSamples(ercube::parseMethod(c.method, "test"), c.ez, std::max({c.size.x, c.size.y, c.size.z}),
                               c.base_rate),
              kCaseSampleBudget)
        << "seed " << seed;
  }
}

// Every drawn case is a scene the loader and the geometry accept (an invalid one would be
// reported by ercube difftest as a generator defect), within the promised ranges.
TEST(Difftest, CasesAreValidScenesOverTheWholeRange) {
  std::set<std::string> methods, sides, generators;
  int closeEyes = 0, wideFov = 0, manyPes = 0, randomWidths = 0, insideEyes = 0;
  for (uint64_t seed = 1; seed <= 2000; ++seed) {
    const DiffCase c = randomCase(seed);
    SCOPED_TRACE(describeCase(c));
    Scene scene;
    ASSERT_NO_THROW(scene = loadScene("", caseOverrides(c)));
    Geometry g;
    ASSERT_NO_THROW(g = computeGeometry(scene.camera, scene.volume.size, "difftest", scene.render.method));
    EXPECT_EQ(g.eye_inside, c.inside);
    for (int a = 0; a < 3; ++a) {
      EXPECT_GE(c.size[a], 4);
      EXPECT_LE(c.size[a], 48);
    }
    EXPECT_LE(c.fov_deg, 150);
    EXPECT_GE(c.pes, 1);
    EXPECT_LE(c.pes, 64);
    if (!c.inside) {
      EXPECT_LE(predictedSamples(scene.render.method, c.ez, std::max({c.size.x, c.size.y, c.size.z}), c.base_rate),
                kCaseSampleBudget);
    }
    methods.insert(c.method);
    sides.insert(std::string(c.positive ? "+" : "-") + "xyz"[c.axis]);
    generators.insert(c.generator);
    closeEyes += !c.inside && c.ez < 1;
    insideEyes += c.inside;
    wideFov += c.fov_deg >= 140;
    manyPes += c.pes >= 48;
    randomWidths += c.weight_bits != 0;
  }
  EXPECT_EQ(methods.size(), 6u);  // under, over, er, er-f2b, er-image, er-image-f2b
  EXPECT_GT(insideEyes, 50);
  EXPECT_EQ(sides.size(), 6u);
  EXPECT_EQ(generators.size(), 4u);
  EXPECT_GT(closeEyes, 100);
  EXPECT_GT(wideFov, 100);
  EXPECT_GT(manyPes, 100);
  EXPECT_GT(randomWidths, 500);
}

TEST(Difftest, ShrinkingFindsTheSmallestFailingNeighbour) {
  DiffCase c = randomCase(5);
  c.pes = 40;
  c.size = {30, 20, 10};
  c.weight_bits = 3;
  // A synthetic failure: present while there are at least 3 PEs and x is at least 9 wide.
  int calls = 0;
  const DiffCase small = shrinkCase(c, [&](const DiffCase& s) {
    ++calls;
    return s.pes >= 3 && s.size.x >= 9;
  });
  EXPECT_EQ(small.pes, 3);
  EXPECT_EQ(small.size.x, 9);
  EXPECT_EQ(small.size.y, 4);
  EXPECT_EQ(small.size.z, 4);
  EXPECT_EQ(small.weight_bits, 0);
  EXPECT_TRUE(small.transfer.empty());
  EXPECT_LE(calls, 300);
}

TEST(Difftest, ShrinkingStopsAtTheTryBudget) {
  const DiffCase c = randomCase(9);
  int calls = 0;
  shrinkCase(
      c, [&](const DiffCase&) { return ++calls, true; }, 7);
  EXPECT_EQ(calls, 7);
}

// ercube difftest seed 1312 (an `under` case on 56 PEs whose fetched slices have a run of skipped
// ones between them): a neighbour's fetch ran more slices ahead than the gradient's neighbour
// buffer has slots, and "slice mod slots" put it on a slice still live. The slices' slots now
// count fetched slices only (rtl_model/slice_buffer.h); this would fail with the model error again.
TEST(Difftest, SkippedSlicesDoNotWrapTheNeighbourBuffer) {
  const DiffVerdict v = runCase(randomCase(1312));
  EXPECT_EQ(v.kind, DiffVerdict::Kind::Match) << v.detail;
  EXPECT_GT(v.samples, 0);
}

}  // namespace
}  // namespace ercube
