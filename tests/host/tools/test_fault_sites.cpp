// Every kind of traffic and storage can be struck (--inject-fault SITE), the fault says what it
// hit, each data site's words reach the frame, and the fault campaign (ercube faults) classifies
// every fault, resumes, and does not depend on its job count.
#include <gtest/gtest.h>

#include <unistd.h>

#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "host/cli/commands.h"
#include "host/util/error.h"
#include "host/driver/run.h"
#include "host/scene/scene.h"
#include "tests/host/regression_scenes.h"

namespace ercube {
namespace {

namespace fs = std::filesystem;

Scene checkerScene() {
  return loadScene(fs::path(ERCUBE_SOURCE_DIR) / "traces/scenes/regress/checker-er-z-p4.toml", {});
}

std::unique_ptr<SimOutcome> withFault(const Scene& scene, rtl::FaultSpec f) {
  SimOptions o;
  o.fault = f;
  return simulateScene(scene, o);
}

std::string slurp(const fs::path& p) {
  std::ifstream f(p);
  std::stringstream ss;
  ss << f.rdbuf();
  return ss.str();
}

TEST(FaultSites, EverySiteStrikesAndSaysWhatItHit) {
  const Scene scene = checkerScene();
  for (const rtl::FaultSite& site : rtl::faultSites()) {
    SCOPED_TRACE(site.name);
    if (rtl::faultFieldBits(site.where, scene.datapath) == 0)
      continue;  // link.index: pre-integration only (test_preintegrated)
    const auto s = withFault(scene, {site.where, 0, -1});
    EXPECT_NE(s->fault_outcome, "did-not-strike");
    EXPECT_TRUE(s->fault_outcome == "detected" || s->fault_outcome == "masked" || s->fault_outcome == "hang")
        << s->fault_outcome;
    EXPECT_EQ(s->report["fault"]["site"], site.name);
    EXPECT_EQ(s->run.fault.rfind(std::string(site.name) + ": bit ", 0), 0u) << s->run.fault;
    EXPECT_EQ(s->report["fault"]["bit"].get<int>(), rtl::faultFieldBits(site.where, scene.datapath) - 1);
  }
}

// The check can catch every data site: among the first eight words a site strikes, one changes
// the frame. A corrupted token breaks the barrier protocol instead: a hang naming the stage.
TEST(FaultSites, EveryDataSiteReachesTheFrameAndATokenFaultIsAHang) {
  const Scene scene = checkerScene();
  for (const rtl::FaultSite& site : rtl::faultSites()) {
    SCOPED_TRACE(site.name);
    if (rtl::faultFieldBits(site.where, scene.datapath) == 0)
      continue;  // link.index: pre-integration only (test_preintegrated)
    if (site.where == rtl::FaultSpec::Where::LinkToken) {
      const auto s = withFault(scene, {site.where, 0, -1});
      EXPECT_EQ(s->fault_outcome, "hang");
      EXPECT_NE(s->first_difference.find("merge"), std::string::npos) << s->first_difference;
      EXPECT_NE(s->first_difference.find("pe["), std::string::npos) << s->first_difference;
      continue;
    }
    bool detected = false;
    for (int skip = 0; skip < 8 && !detected; ++skip) {
      rtl::FaultSpec f{site.where, 0, -1};
      f.skip = skip;
      detected = withFault(scene, f)->fault_outcome == "detected";
    }
    EXPECT_TRUE(detected);
  }
}

TEST(FaultSites, ABitBeyondTheFieldIsRefused) {
  rtl::FaultSpec f{rtl::FaultSpec::Where::LinkVoxel, 0, -1};
  f.bit = checkerScene().datapath.voxel_bits;
  try {
    withFault(checkerScene(), f);
    FAIL() << "no error";
  } catch (const Error& e) {
    EXPECT_EQ(e.exitCode(), kExitUsage);
    EXPECT_NE(std::string(e.what()).find("link.voxel"), std::string::npos) << e.what();
  }
}

// The README's `--inject-fault buffer` is detected on every regression scene.
TEST(FaultSites, TheBareBufferSiteIsDetectedOnEveryRegressionScene) {
  int scenes = 0;
  for (const auto& file : testing_util::regressionScenes()) {
    SCOPED_TRACE(file.filename().string());
    rtl::FaultSpec f{rtl::FaultSpec::Where::Buffer, 0, -1};
    f.choose = true;
    EXPECT_EQ(withFault(loadScene(file, {}), f)->fault_outcome, "detected");
    ++scenes;
  }
  EXPECT_EQ(scenes, 12);
}

FaultsArgs campaign(const fs::path& out, int jobs) {
  FaultsArgs a;
  a.scene.scene = fs::path(ERCUBE_SOURCE_DIR) / "traces/scenes/regress/checker-er-z-p4.toml";
  a.count = 16;
  a.seed = 5;
  a.jobs = jobs;
  a.out = out;
  return a;
}

TEST(FaultCampaign, ClassifiesEveryFaultIndependentlyOfTheJobsAndResumes) {
  const fs::path dir = fs::temp_directory_path() / ("ercube_faults_" + std::to_string(::getpid()));
  fs::remove_all(dir);
  ASSERT_EQ(runFaults(campaign(dir / "one", 1)), 0);
  ASSERT_EQ(runFaults(campaign(dir / "two", 2)), 0);
  const std::string csv = slurp(dir / "one" / "faults.csv");
  EXPECT_EQ(csv, slurp(dir / "two" / "faults.csv"));
  EXPECT_EQ(csv.rfind("index,site,cycle,pe,bit,outcome,", 0), 0u);
  EXPECT_EQ(std::count(csv.begin(), csv.end(), '\n'), 17);
  // The tally adds up: every fault is detected, masked, a hang or did not strike.
  std::stringstream summary(slurp(dir / "one" / "summary.csv"));
  std::string line, last;
  while (std::getline(summary, line)) last = line;
  int injected = 0, struck = 0, detected = 0, masked = 0, hang = 0, missed = 0;
  ASSERT_EQ(std::sscanf(last.c_str(), "all,%d,%d,%d,%d,%d,%d", &injected, &struck, &detected, &masked, &hang, &missed),
            6)
      << last;
  EXPECT_EQ(injected, 16);
  EXPECT_EQ(detected + masked + hang + missed, injected);
  EXPECT_EQ(struck, injected - missed);
  EXPECT_GT(detected, 0);
  // Resume: a finished fault's file is kept as it is, a missing one is run again.
  const fs::path kept = dir / "one" / "faults" / "000003.json", lost = dir / "one" / "faults" / "000007.json";
  std::string keptText = slurp(kept);
  keptText.insert(1, "\"kept\":true,");
  std::ofstream(kept) << keptText;
  fs::remove(lost);
  ASSERT_EQ(runFaults(campaign(dir / "one", 2)), 0);
  EXPECT_NE(slurp(kept).find("\"kept\":true"), std::string::npos);
  EXPECT_TRUE(fs::exists(lost));
  EXPECT_EQ(slurp(dir / "one" / "faults.csv"), csv);
  fs::remove_all(dir);
}

}  // namespace
}  // namespace ercube
