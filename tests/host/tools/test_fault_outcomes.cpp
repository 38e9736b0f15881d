// What a fault did, said plainly: detected, masked, hang or did-not-strike, with the site, PE,
// cycle and bit in report.json; none of them passes silently.
#include <gtest/gtest.h>

#include <filesystem>

#include "host/driver/run.h"
#include "host/scene/scene.h"
#include "tests/host/regression_scenes.h"

namespace ercube {
namespace {

namespace fs = std::filesystem;

// The case a new user tried: oversampling on 4 PEs, a 24^3 checker of 4^3 cubes, the eye 6
// voxels in front, 127 degrees, a 32^2 image. The default link fault strikes a ray that later
// opaque samples cover: masked.
Scene maskingScene(int pes = 4) {
  return loadScene(
      "", {"render.method=\"over\"", fmt::format("arch.pes={}", pes), "volume.size=[24,24,24]", "volume.cube=4",
           "camera.eye=[12,12,-6]", "camera.look_at=[12,12,12]", "camera.fov_deg=127", "camera.image=[32,32]"});
}

std::unique_ptr<SimOutcome> withFault(const Scene& scene, rtl::FaultSpec f) {
  SimOptions o;
  o.fault = f;
  return simulateScene(scene, o);
}

TEST(FaultOutcome, AMaskedFaultIsReportedAsMasked) {
  const auto s = withFault(maskingScene(), {rtl::FaultSpec::Where::Link, 0, -1});
  EXPECT_TRUE(s->bit_exact);
  EXPECT_EQ(s->fault_outcome, "masked");
  const auto& f = s->report["fault"];
  EXPECT_EQ(f["site"], "link");
  EXPECT_EQ(f["outcome"], "masked");
  EXPECT_TRUE(f["cycle"].is_number());
  EXPECT_EQ(f["bit"], 15);  // the top bit of the 16-bit buffer format
  EXPECT_GE(f["pe"].get<int>(), 0);
}

TEST(FaultOutcome, DetectedFaultsSayWhereAndWhen) {
  const auto s = withFault(maskingScene(), {rtl::FaultSpec::Where::Buffer, 0, 2, false, 3});
  EXPECT_FALSE(s->bit_exact);
  EXPECT_EQ(s->fault_outcome, "detected");
  EXPECT_EQ(s->report["fault"]["pe"], 2);
  EXPECT_EQ(s->report["fault"]["bit"], 3);
  EXPECT_NE(s->run.fault.find("bit 3 "), std::string::npos) << s->run.fault;
}

TEST(FaultOutcome, AFaultThatNeverStrikesIsNotAPass) {
  // One PE: no ray crosses a link. A cycle after the end: nothing is left to strike.
  const auto one = withFault(maskingScene(1), {rtl::FaultSpec::Where::Link, 0, -1});
  EXPECT_EQ(one->fault_outcome, "did-not-strike");
  EXPECT_TRUE(one->report["fault"]["cycle"].is_null());
  const auto late = withFault(maskingScene(), {rtl::FaultSpec::Where::Buffer, 1u << 30, -1});
  EXPECT_EQ(late->fault_outcome, "did-not-strike");
  EXPECT_TRUE(late->bit_exact);
}

// A lost message leaves a stage waiting forever: the run must end, as a hang that names the
// stuck stage and PE, not run on or crash.
TEST(FaultOutcome, ALostMessageEndsAsAHangNamingTheStage) {
  const auto s = withFault(maskingScene(), {rtl::FaultSpec::Where::DropMessage, 0, -1});
  EXPECT_EQ(s->fault_outcome, "hang");
  EXPECT_FALSE(s->bit_exact);
  EXPECT_NE(s->first_difference.find("the array hung after the fault: array deadlocked"), std::string::npos)
      << s->first_difference << " / " << s->run.fault;
  EXPECT_NE(s->first_difference.find("before pe["), std::string::npos) << s->first_difference;
  EXPECT_NE(s->first_difference.find("composite level="), std::string::npos) << s->first_difference;
  EXPECT_EQ(s->report["fault"]["outcome"], "hang");
}

// A message sent to the wrong PE: the PE it was meant for waits for the ray, the one it reached
// holds a ray it never samples. Either way the run ends, as a hang naming a stage and a PE.
TEST(FaultOutcome, AMisroutedMessageEndsAsAHangNamingTheStage) {
  for (const Scene& scene :
       {maskingScene(), loadScene(fs::path(ERCUBE_SOURCE_DIR) / "traces/scenes/regress/checker-er-z-p4.toml", {})}) {
    const auto s = withFault(scene, {rtl::FaultSpec::Where::MisrouteMessage, 0, -1});
    EXPECT_EQ(s->fault_outcome, "hang") << s->run.fault;
    EXPECT_NE(s->run.fault.find("instead of pe["), std::string::npos) << s->run.fault;
    EXPECT_NE(s->first_difference.find("pe["), std::string::npos) << s->first_difference;
    EXPECT_TRUE(s->first_difference.find("composite") != std::string::npos ||
                s->first_difference.find("deadlocked") != std::string::npos)
        << s->first_difference;
  }
}

}  // namespace
}  // namespace ercube

namespace ercube {
namespace {

// The README's example, the bare general site, picks a word that reaches the frame: detected on
// every 32^3 regression scene (the sparse 37-PE scene, whose few front rays are reached by few
// rear-level rays, is the known exception: docs/verification.md).
TEST(FaultOutcome, TheBareLinkSiteIsDetectedOnTheRegressionScenes) {
  int scenes = 0;
  for (const auto& file : testing_util::regressionScenes()) {
    const std::string name = file.filename().string();
    if (name.rfind("checker", 0) != 0 && name.rfind("neuron", 0) != 0) continue;  // the 32^3 ones
    SCOPED_TRACE(name);
    rtl::FaultSpec f{rtl::FaultSpec::Where::Link, 0, -1};
    f.choose = true;
    const auto s = withFault(loadScene(file, {}), f);
    EXPECT_EQ(s->fault_outcome, "detected") << s->run.fault;
    EXPECT_EQ(s->report["fault"]["attempts"].get<size_t>(), s->masked_attempts.size() + 1);
    ++scenes;
  }
  EXPECT_EQ(scenes, 8);
  // The ninth, the sparse 37-PE front-to-back sphere, has an empty frame (every baseplane ray is
  // zero, and a zero ray hands nothing on): no link word carries anything into it.
  {
    const Scene sparse =
        loadScene(fs::path(ERCUBE_SOURCE_DIR) / "traces/scenes/regress/sphere-f2b-sparse-p37.toml", {});
    rtl::FaultSpec f{rtl::FaultSpec::Where::Link, 0, -1};
    f.choose = true;
    const auto s = withFault(sparse, f);
    ASSERT_FALSE(s->render->golden.baseplane.rays.empty());
    for (const FixedRay& v : s->render->golden.baseplane.rays) ASSERT_EQ(v, (FixedRay{0, 0, 0, 0}));
    EXPECT_EQ(s->fault_outcome, "did-not-strike");
  }
  // The new user's case: the first ray struck is masked, a later one is not.
  rtl::FaultSpec f{rtl::FaultSpec::Where::Link, 0, -1};
  f.choose = true;
  const auto s = withFault(maskingScene(), f);
  EXPECT_EQ(s->fault_outcome, "detected");
  EXPECT_GE(s->masked_attempts.size(), 1u);
}

}  // namespace
}  // namespace ercube
