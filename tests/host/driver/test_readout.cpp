// Complete readout: the host knows the front level's rays, and every one must be read out of the
// array exactly once. A lost ray would otherwise read as zero, as most rays of most frames are.
#include <gtest/gtest.h>

#include <filesystem>

#include "host/driver/run.h"
#include "host/scene/scene.h"
#include "tests/host/regression_scenes.h"

namespace ercube {
namespace {

using testing_util::regressionScenes;

std::unique_ptr<SimOutcome> runWith(const Scene& scene, rtl::FaultSpec::Where where, bool zeroOnly,
                                    sim::Cycle cycle = 0) {
  SimOptions o;
  o.fault = rtl::FaultSpec{where, cycle, -1, zeroOnly};
  return simulateScene(scene, o);
}

TEST(Readout, EveryRayOnceOnEveryRegressionScene) {
  for (const auto& f : regressionScenes()) {
    SCOPED_TRACE(f.filename().string());
    const auto s = simulateScene(loadScene(f, {}), SimOptions{});
    ASSERT_TRUE(s->bit_exact) << s->first_difference;
    ASSERT_EQ(s->run.baseplane_reads.size(), size_t(s->run.width) * size_t(s->run.height));
    for (uint16_t r : s->run.baseplane_reads) ASSERT_EQ(r, 1u);
    EXPECT_TRUE(s->run.stray_rays.empty());
  }
}

// A dropped ray is a mismatch with its own message, also when its value is zero (which the
// value comparison alone cannot see).
TEST(Readout, ADroppedRayIsCaughtEvenWhenItIsZero) {
  int zeroDrops = 0;
  for (const auto& f : regressionScenes()) {
    SCOPED_TRACE(f.filename().string());
    const Scene scene = loadScene(f, {});
    for (bool zeroOnly : {true, false}) {
      const auto s = runWith(scene, rtl::FaultSpec::Where::DropRay, zeroOnly);
      if (zeroOnly && s->run.fault.empty()) {
        // Only a frame without a zero ray has none to drop.
        for (size_t i = 0; i < s->run.baseplane.size(); ++i) {
          const auto& r = s->run.baseplane[i];
          EXPECT_NE(r[0] | r[1] | r[2] | r[3], 0) << "ray " << i << " is zero, outcome " << s->fault_outcome;
        }
        continue;
      }
      zeroDrops += zeroOnly;
      ASSERT_FALSE(s->run.fault.empty()) << "no ray was dropped";
      EXPECT_NE(s->run.fault.find("dropped"), std::string::npos) << s->run.fault;
      EXPECT_FALSE(s->bit_exact) << s->run.fault;
      EXPECT_EQ(s->differing_rays, 1);
      EXPECT_NE(s->first_difference.find("was never read out"), std::string::npos) << s->first_difference;
    }
  }
  EXPECT_GE(zeroDrops, 8);  // all the 32^3 scenes have zero rays
}

TEST(Readout, ARayReadOutTwiceIsCaught) {
  const Scene scene = loadScene(regressionScenes().front(), {});
  const auto s = runWith(scene, rtl::FaultSpec::Where::DuplicateRay, true);
  ASSERT_FALSE(s->run.fault.empty());
  EXPECT_FALSE(s->bit_exact);
  EXPECT_NE(s->first_difference.find("was read out 2 times, last from pe["), std::string::npos) << s->first_difference;
}

}  // namespace
}  // namespace ercube
