// The array on threads (the Array's thread count, `ercube sim --threads T`): the ring split into
// contiguous PE groups run in lock step must give the single-threaded run exactly: the cycles of
// every phase, the frame, the cycle each level ended, and every counter of the run (the stages'
// busy, idle and stall cycles, the memories' and links' figures, the kernel's evaluations),
// whatever the method, the view, P, and the number of groups (up to one PE each).
#include <gtest/gtest.h>

#include "rtl_model/array.h"
#include "tests/rtl_model/rtl_test_util.h"

namespace ercube {
namespace {

void expectSameOnThreads(const Scene& scene, std::initializer_list<unsigned> threads) {
  SimOptions one;
  const auto ref = simulateScene(scene, one);
  ASSERT_TRUE(ref->bit_exact) << ref->first_difference;
  const auto& expect = ref->run.stats.counters();
  for (unsigned t : threads) {
    SCOPED_TRACE(fmt::format("{} threads", t));
    SimOptions options;
    options.threads = t;
    const auto got = simulateScene(scene, options);
    EXPECT_EQ(got->run.threads, std::min<unsigned>(t, unsigned(got->report["pes"].get<int>())));
    EXPECT_TRUE(got->bit_exact) << got->first_difference;
    EXPECT_EQ(got->run.cycles, ref->run.cycles);
    EXPECT_EQ(got->run.cycles_render, ref->run.cycles_render);
    EXPECT_EQ(got->run.level_end, ref->run.level_end);
    EXPECT_EQ(got->run.baseplane, ref->run.baseplane);
    EXPECT_EQ(got->run.baseplane_pe, ref->run.baseplane_pe);
    const auto& counters = got->run.stats.counters();
    ASSERT_EQ(counters.size(), expect.size());
    size_t differing = 0;
    for (const auto& [name, c] : expect)
      if (counters.at(name).value() != c.value() && ++differing <= 5)
        ADD_FAILURE() << name << ": " << counters.at(name).value() << " on " << t << " threads, " << c.value()
                      << " on one";
    EXPECT_EQ(differing, 0u);
  }
}

TEST(Threads, EveryMethodOnTwoAndThreeGroups) {
  const auto spec = rtltest::scenes(16)[0];  // Fig 6 near, scaled to 16^3
  for (const std::string& method : rtltest::methods()) {
    SCOPED_TRACE(method);
    expectSameOnThreads(rtltest::makeScene(spec, 4, method, 7), {2, 3});
  }
}

TEST(Threads, ViewsAndRingSizes) {
  const auto specs = rtltest::scenes(16);
  expectSameOnThreads(rtltest::makeScene(specs[3], 1, "er", 16), {2, 5});     // the neuron from +x
  expectSameOnThreads(rtltest::makeScene(specs[2], 3, "er-f2b", 3), {2, 3});  // one PE a group
  expectSameOnThreads(rtltest::makeScene(specs[1], 0, "er", 2), {2, 4});      // more threads than PEs
  expectSameOnThreads(rtltest::makeScene(specs[0], 5, "er-f2b-et", 1), {2});  // one PE: one thread
}

}  // namespace
}  // namespace ercube

namespace ercube {
namespace {
// A fault's trigger is shared by every PE: a run with one injected stays on one thread.
TEST(Threads, AFaultRunsOnOneThread) {
  const Scene scene = rtltest::makeScene(rtltest::scenes(16)[0], 4, "er", 7);
  SimOptions options;
  options.threads = 2;
  options.fault = rtl::FaultSpec{};
  options.fault->where = rtl::FaultSpec::Where::Buffer;
  const auto s = simulateScene(scene, options);
  EXPECT_EQ(s->run.threads, 1u);
  EXPECT_FALSE(s->run.fault.empty());
}
}  // namespace
}  // namespace ercube
