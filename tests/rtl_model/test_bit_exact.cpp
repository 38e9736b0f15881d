// The array against the golden model, bit for bit, through the library entry point
// simulateScene(): downscaled Fig 6 and Fig 7 scenes, the six views (eyes on +-x, +-y, +-z), P in
// {1, 2, 3, 7, 16, 64} and every method (under, over, er, er-f2b, er-f2b with early ray
// termination at 0.9).
//
// The default suite takes a subset: every P x method on one view of each scene family, and every
// view x method at P = 3 and 16. The exhaustive matrix (4 scenes x 6 views x 6 P x 5 methods) is
// the Long* tests, run by `ctest -L long` (test rtl_long.exhaustive) or with ERCUBE_LONG=1.
#include <cstdlib>
#include <iterator>
#include <tuple>

#include <gtest/gtest.h>

#include "tests/rtl_model/rtl_test_util.h"

namespace ercube {
namespace {

using rtltest::SceneSpec;

// Samples the array did not issue because their ray had terminated (rtl_model/termination.h).
int64_t notIssued(const nlohmann::json& report) {
  return report.contains("early_termination") ? report["early_termination"]["array_samples_not_issued"].get<int64_t>()
                                              : 0;
}

// A flipped bit on a link (a word chosen to reach the frame) and in the baseplane buffer are both
// caught; `skipped` (of the report) is what the feature under test left out, and must be some.
template <class Skipped>
void expectFaultsCaught(const Scene& scene, Skipped skipped) {
  for (auto where : {rtl::FaultSpec::Where::Link, rtl::FaultSpec::Where::Buffer}) {
    SimOptions o;
    o.fault = rtl::FaultSpec{where, 0, -1};
    o.fault->choose = where == rtl::FaultSpec::Where::Link;
    const auto s = simulateScene(scene, o);
    ASSERT_FALSE(s->run.fault.empty()) << "the fault never struck";
    EXPECT_FALSE(s->bit_exact) << s->run.fault;
    EXPECT_GT(skipped(s->report), 0);
  }
}

int64_t counterSum(const sim::Stats& stats, const std::string& suffix) {
  int64_t total = 0;
  for (const auto& [name, c] : stats.counters())
    if (name.ends_with(suffix)) total += int64_t(c.value());
  return total;
}

const int kAllPes[] = {1, 2, 3, 7, 16, 64};

void expectBitExact(const SceneSpec& spec, int view, const std::string& method, int pes) {
  SCOPED_TRACE(fmt::format("scene {} view {} method {} P={}", spec.name, rtltest::viewName(view), method, pes));
  const Scene scene = rtltest::makeScene(spec, view, method, pes);
  const auto s = simulateScene(scene, SimOptions{});
  EXPECT_TRUE(s->bit_exact) << s->first_difference;
  EXPECT_EQ(s->differing_rays, 0);
  EXPECT_TRUE(s->run.fault.empty());
  EXPECT_GT(s->run.cycles, 0u);
  const auto& r = s->report;
  // The array interpolates every planned sample but those of terminated rays it passed over; the
  // golden model counts the same ones unless early termination lets it skip samples of opaque
  // rays.
  EXPECT_EQ(r["samples"].get<int64_t>() + notIssued(r), r["planned_samples_total"].get<int64_t>());
  if (scene.render.early_termination == 0) {
    EXPECT_EQ(r["samples"].get<int64_t>(), r["samples_total"].get<int64_t>());
  } else {
    EXPECT_LE(r["samples_total"].get<int64_t>(), r["samples"].get<int64_t>());
  }
  EXPECT_EQ(r["pes"].get<int>(), pes);
}

std::string methodId(const std::string& m) {
  std::string id = m;
  for (char& c : id)
    if (c == '-') c = '_';
  return id;
}

// One test per (scene, method) or (view, method), looping over P: fewer, longer ctest entries
// (each process start costs about 0.3 s).

// --- every P x method, eye on -z, each scene family --------------------------------------------

class AllPes : public ::testing::TestWithParam<std::tuple<int, std::string>> {};

TEST_P(AllPes, BitExact) {
  const auto [sceneIndex, method] = GetParam();
  // Fig 6 near takes the full P list; the other families 2 and 7 (1 and 64 are covered by it).
  const std::vector<int> pes =
      sceneIndex == 0 ? std::vector<int>(std::begin(kAllPes), std::end(kAllPes)) : std::vector<int>{2, 7};
  for (int p : pes) expectBitExact(rtltest::scenes()[size_t(sceneIndex)], 4, method, p);
}

INSTANTIATE_TEST_SUITE_P(Scenes, AllPes,
                         ::testing::Combine(::testing::Range(0, 4), ::testing::ValuesIn(rtltest::methods())),
                         [](const auto& info) {
                           return fmt::format("{}_{}", rtltest::scenes()[size_t(std::get<0>(info.param))].name,
                                              methodId(std::get<1>(info.param)));
                         });

// --- every view x method at P = 3 and 16, the scene family rotating with the view --------------

class AllViews : public ::testing::TestWithParam<std::tuple<int, std::string>> {};

TEST_P(AllViews, BitExact) {
  const auto [view, method] = GetParam();
  // -x, +x: Fig 6 near; -y, +y: Fig 6 far; -z: Fig 7 checker; +z: Fig 7 neuron.
  const int family = view < 4 ? view / 2 : view - 2;
  for (int p : {3, 16}) expectBitExact(rtltest::scenes()[size_t(family)], view, method, p);
}

INSTANTIATE_TEST_SUITE_P(Views, AllViews,
                         ::testing::Combine(::testing::Range(0, 6), ::testing::ValuesIn(rtltest::methods())),
                         [](const auto& info) {
                           return fmt::format("{}_{}", rtltest::viewName(std::get<0>(info.param)),
                                              methodId(std::get<1>(info.param)));
                         });

// --- space leaping in both models -----------------------------------------------------------------

// The array's frame with render.space_leaping: both models leap, the check is bit for bit, the
// frame is the one without leaping (so every sample the array left out changed nothing), and the
// array leaps exactly the golden model's samples. Blocks of one voxel put a block edge between
// every two columns, rows and slices: every voxel is on some block's one-voxel gradient border,
// and the ER views' region boundaries cut blocks of every size. A voxel that a taken sample
// needs and the array skipped would stall Interp or Gradient for good (a deadlock fails the run).
TEST(SpaceLeaping, ArrayLeapsTheGoldenModelsSamplesAndKeepsTheFrame) {
  int64_t leapt = 0, voxelsLeapt = 0, fasterRuns = 0, runs = 0, multiLevel = 0;
  const int pesList[] = {1, 2, 3, 7, 16};
  int k = 0;
  for (int family : {2, 3})
    for (int view : {0, 3, 4})
      for (const auto& method : rtltest::methods()) {
        const Scene off = rtltest::makeScene(rtltest::scenes()[size_t(family)], view, method, pesList[k % 5]);
        const auto without = simulateScene(off, SimOptions{});
        ASSERT_TRUE(without->bit_exact) << without->first_difference;
        for (int block : {1, 3, 8}) {
          SCOPED_TRACE(fmt::format("scene {} view {} method {} P={} leap_block={}",
                                   rtltest::scenes()[size_t(family)].name, rtltest::viewName(view), method,
                                   pesList[k % 5], block));
          Scene on = rtltest::makeScene(rtltest::scenes()[size_t(family)], view, method, pesList[k % 5],
                                        {"render.space_leaping=true", fmt::format("arch.leap_block={}", block)});
          const auto with = simulateScene(on, SimOptions{});
          EXPECT_TRUE(with->bit_exact) << with->first_difference;
          const auto& r = with->report;
          EXPECT_EQ(r["baseplane_checksum"], without->report["baseplane_checksum"]);
          ASSERT_TRUE(r.contains("space_leaping"));
          const auto& l = r["space_leaping"];
          const int64_t arrayLeapt = l["array_samples_leapt"].get<int64_t>();
          EXPECT_EQ(r["samples"].get<int64_t>() + arrayLeapt + notIssued(r), r["planned_samples_total"].get<int64_t>());
          if (on.render.early_termination == 0) {
            EXPECT_EQ(arrayLeapt, l["samples_leapt"].get<int64_t>());
            EXPECT_EQ(r["samples"].get<int64_t>(), r["samples_total"].get<int64_t>());
          } else {  // the golden model stops counting at a ray's termination; the array issues on
            EXPECT_GE(arrayLeapt, l["samples_leapt"].get<int64_t>());
          }
          EXPECT_LE(r["voxel_reads"].get<int64_t>(), without->report["voxel_reads"].get<int64_t>());
          EXPECT_EQ(r["voxel_reads"].get<int64_t>() + l["array_voxels_leapt"].get<int64_t>(),
                    without->report["voxel_reads"].get<int64_t>());
          // The table is loaded over the host interface and held in every PE.
          EXPECT_EQ(with->run.host_words_load, without->run.host_words_load + l["table_load_words"].get<uint64_t>());
          EXPECT_GT(r["storage_per_pe"]["leap_table"].get<int64_t>(), 0);
          leapt += arrayLeapt;
          voxelsLeapt += l["array_voxels_leapt"].get<int64_t>();
          fasterRuns += with->run.cycles_render < without->run.cycles_render;
          multiLevel += r["cycles_per_region"].size() > 1;
          ++runs;
        }
        ++k;
      }
  EXPECT_GT(leapt, 0);
  EXPECT_GT(voxelsLeapt, 0);
  EXPECT_GT(fasterRuns, runs / 2);  // the air around the Fig 7 objects is worth leaping over
  EXPECT_GT(multiLevel, 0);
}

// The check still fails when the array is wrong with leaping on: a flipped bit on a link and in
// the baseplane buffer are both caught.
TEST(SpaceLeaping, BitExactCheckStillFails) {
  const Scene scene =
      rtltest::makeScene(rtltest::scenes()[3], 4, "er", 7, {"render.space_leaping=true", "arch.leap_block=4"});
  expectFaultsCaught(scene,
                     [](const nlohmann::json& r) { return r["space_leaping"]["array_samples_leapt"].get<int64_t>(); });
}

// --- early ray termination in the array ---------------------------------------------------------

// Front to back with an opacity limit, the array passes a terminated ray's samples over
// (rtl_model/termination.h): Interp does not issue them, and Composite moves the ray's entry on
// without compositing. The frame is bit for bit the golden model's (which stops the ray at the
// same sample); every planned sample is issued or passed over, every issued one composited; and
// what the array issues is at least what the golden model composites (the array issues a
// terminated ray's samples until its bit reaches the PE). One PE, two (both neighbours are one
// PE), rings where rays cross several PEs a slice, single-level frames (retired into the readout
// at the last sample) and multi-level ones (merged). Whether the cycles fall is the sweeps'
// question (docs/exploration.md), not asserted here.
TEST(EarlyTermination, ArrayPassesOverTerminatedRaysAndKeepsTheFrame) {
  int64_t notIssuedTotal = 0, terminated = 0, runs = 0, fasterRuns = 0;
  int64_t singleLevel = 0, multiLevel = 0;
  const int pesList[] = {1, 2, 3, 7, 16};
  int k = 0;
  for (int family : {0, 2, 3})
    for (int view : {0, 4})
      for (const std::string method : {"er-f2b", "er-image-f2b"})
        for (double limit : {0.5, 0.9}) {
          const int pes = pesList[k++ % 5];
          SCOPED_TRACE(fmt::format("scene {} view {} method {} limit {} P={}", rtltest::scenes()[size_t(family)].name,
                                   rtltest::viewName(view), method, limit, pes));
          const auto without =
              simulateScene(rtltest::makeScene(rtltest::scenes()[size_t(family)], view, method, pes), SimOptions{});
          ASSERT_TRUE(without->bit_exact) << without->first_difference;
          const Scene scene = rtltest::makeScene(rtltest::scenes()[size_t(family)], view, method, pes,
                                                 {fmt::format("render.early_termination={}", limit)});
          const auto with = simulateScene(scene, SimOptions{});
          EXPECT_TRUE(with->bit_exact) << with->first_difference;
          const auto& r = with->report;
          ASSERT_TRUE(r.contains("early_termination"));
          const auto& t = r["early_termination"];
          const int64_t issued = r["samples"].get<int64_t>(), skipped = t["array_samples_not_issued"].get<int64_t>();
          EXPECT_EQ(issued + skipped, r["planned_samples_total"].get<int64_t>());
          EXPECT_EQ(r["planned_samples_total"], without->report["samples"]);
          EXPECT_EQ(counterSum(with->run.stats, ".composite.samples"), issued);
          EXPECT_EQ(counterSum(with->run.stats, ".composite.samples_passed_over"), skipped);
          EXPECT_GE(issued, r["samples_total"].get<int64_t>());
          EXPECT_GT(r["storage_per_pe"]["termination_table"].get<int64_t>(), 0);
          notIssuedTotal += skipped;
          terminated += t["rays_terminated"].get<int64_t>();
          fasterRuns += with->run.cycles_render < without->run.cycles_render;
          (r["cycles_per_region"].size() > 1 ? multiLevel : singleLevel) += 1;
          ++runs;
        }
  // A far eye: the volume lies in one region, whose rays are retired into the readout.
  for (int pes : {2, 5}) {
    SCOPED_TRACE(fmt::format("far eye, P={}", pes));
    const Scene scene = loadScene(
        "", {"volume.generator=\"checker\"", "volume.size=[24,24,24]", "camera.eye=[12,12,-60]",
             "camera.look_at=[12,12,12]", "camera.fov_deg=30", "camera.image=[24,24]", "render.method=\"er-f2b\"",
             "render.early_termination=0.5", "render.threads=1", fmt::format("arch.pes={}", pes)});
    const auto s = simulateScene(scene, SimOptions{});
    EXPECT_TRUE(s->bit_exact) << s->first_difference;
    const auto& r = s->report;
    EXPECT_EQ(r["samples"].get<int64_t>() + notIssued(r), r["planned_samples_total"].get<int64_t>());
    EXPECT_GT(notIssued(r), 0);
    (r["cycles_per_region"].size() > 1 ? multiLevel : singleLevel) += 1;
  }
  EXPECT_GT(terminated, 0);
  EXPECT_GT(notIssuedTotal, 0);
  EXPECT_GT(singleLevel, 0);
  EXPECT_GT(multiLevel, 0);
  std::printf("%lld runs (%lld single-level): %lld rays terminated, %lld samples not issued; %lld in fewer cycles\n",
              (long long)runs, (long long)singleLevel, (long long)terminated, (long long)notIssuedTotal,
              (long long)fasterRuns);
}

// Termination and leaping together: both pass samples over, and the frame stays bit for bit.
TEST(EarlyTermination, WithSpaceLeaping) {
  for (int pes : {2, 7}) {
    SCOPED_TRACE(pes);
    const Scene scene =
        rtltest::makeScene(rtltest::scenes()[3], 4, "er-f2b", pes,
                           {"render.early_termination=0.8", "render.space_leaping=true", "arch.leap_block=3"});
    const auto s = simulateScene(scene, SimOptions{});
    EXPECT_TRUE(s->bit_exact) << s->first_difference;
    const auto& r = s->report;
    EXPECT_GT(r["space_leaping"]["array_samples_leapt"].get<int64_t>(), 0);
    EXPECT_GT(notIssued(r), 0);
    EXPECT_EQ(r["samples"].get<int64_t>() + notIssued(r) + r["space_leaping"]["array_samples_leapt"].get<int64_t>(),
              r["planned_samples_total"].get<int64_t>());
  }
}

// Pass-overs once waited for a cycle in which no sample wanted the compositing buffer's read
// port. Their opaque rays' entries then reached the next PE late; that PE, not yet knowing the
// ray opaque, issued the ray's sample, which waited for the entry at the head of the sample
// stream and held every sample behind it. This 32³ checker took 19 % more render cycles on 16 PEs
// with termination than without (and the 128³ one of docs/exploration.md 19 % more on 64 PEs).
// Served in Interp's order, pass-overs and samples alike, termination costs the ring nothing here.
TEST(EarlyTermination, PassOversDoNotHoldTheRingBack) {
  auto frame = [](double limit) {
    return simulateScene(
        loadScene("", {"volume.generator=\"checker\"", "volume.cube=3", "volume.size=[32,32,32]",
                       "camera.eye=[16.0,16.0,-16.0]", "camera.look_at=[16.0,16.0,16.0]", "camera.fov_deg=90.0",
                       "camera.image=[32,32]", "render.method=\"er-f2b\"",
                       fmt::format("render.early_termination={}", limit), "render.threads=1", "arch.pes=16"}),
        SimOptions{});
  };
  const auto without = frame(0.0), with = frame(0.95);
  ASSERT_TRUE(without->bit_exact && with->bit_exact) << without->first_difference << with->first_difference;
  ASSERT_GT(notIssued(with->report), 0);
  EXPECT_LE(double(with->run.cycles_render), 1.02 * double(without->run.cycles_render));
  // The cause, counted: samples that found their ray's entry not yet there.
  EXPECT_LE(counterSum(with->run.stats, ".composite.stall.ray_hazard"),
            2 * counterSum(without->run.stats, ".composite.stall.ray_hazard") + 500);
}

// The check still fails with termination on: a flipped bit on a link (a word chosen to reach the
// frame) and in the baseplane buffer.
TEST(EarlyTermination, BitExactCheckStillFails) {
  const Scene scene = rtltest::makeScene(rtltest::scenes()[2], 4, "er-f2b", 7, {"render.early_termination=0.5"});
  expectFaultsCaught(scene, [](const nlohmann::json& r) { return notIssued(r); });
}

// --- neighbours that run ahead ----------------------------------------------------------------------

// A PE with nothing to do in a stretch of slices runs ahead of its neighbour; without the
// slice-progress sideband (rtl_model/progress.h) its words overwrote slices the neighbour's
// buffers still held, and the run stopped with a model error. Here a slice of 4 x 4 voxels on
// 24 PEs (ercube difftest seed 1298, shrunk): most PEs own nothing of most slices. The frame is
// bit-exact, and both bounds (Fetch on the neighbours' gradient, Gradient on their interp) are
// what held the neighbours back.
TEST(NeighbourLead, ARunAheadNeighbourStaysInsideTheSliceBuffers) {
  const Scene scene = loadScene(
      "", {"volume.generator=\"neuron\"", "volume.size=[4,4,42]", "volume.seed=249111",
           "camera.eye=[2.7744140625,-3.6767578125,-3.283203125]", "camera.look_at=[1.5,1.5,20.5]",
           "camera.up=[0.0,0.0,1.0]", "camera.fov_deg=90.6083984375", "camera.image=[4,4]", "render.method=\"over\"",
           "render.threads=1", "arch.pes=24", "arch.fifo_depth=5", "arch.link_latency=3", "arch.memory_latency=1"});
  const auto s = simulateScene(scene, SimOptions{});
  EXPECT_TRUE(s->bit_exact) << s->first_difference;
  const auto& stalls = s->report["stall_cycles"];
  EXPECT_GT(stalls.value("fetch.neighbour_lead", 0), 0);
  EXPECT_GT(stalls.value("gradient.neighbour_lead", 0), 0);
}

// --- exhaustive (label long) ---------------------------------------------------------------------

class LongMatrix : public ::testing::TestWithParam<std::tuple<int, int>> {};

TEST_P(LongMatrix, BitExact) {
  if (!std::getenv("ERCUBE_LONG")) GTEST_SKIP() << "set ERCUBE_LONG=1 (ctest -L long)";
  const auto [family, view] = GetParam();
  for (const auto& method : rtltest::methods())
    for (int pes : kAllPes) expectBitExact(rtltest::scenes(32)[size_t(family)], view, method, pes);
}

INSTANTIATE_TEST_SUITE_P(Exhaustive, LongMatrix, ::testing::Combine(::testing::Range(0, 4), ::testing::Range(0, 6)),
                         [](const auto& info) {
                           return fmt::format("{}_{}", rtltest::scenes()[size_t(std::get<0>(info.param))].name,
                                              rtltest::viewName(std::get<1>(info.param)));
                         });

}  // namespace
}  // namespace ercube
