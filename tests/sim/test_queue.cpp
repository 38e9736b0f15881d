// sim::Queue: a module's own bounded queue and the figures it reports.
#include <gtest/gtest.h>

#include "sim/kernel.h"
#include "sim/queue.h"

namespace {

// Pushes `pushes[c]` words and pops `pops[c]` words in cycle c (pops first).
struct Driver : sim::Module {
  Driver(sim::Simulator& s, std::vector<int> pushes, std::vector<int> pops)
      : sim::Module(s, "d"), pushes_(std::move(pushes)), pops_(std::move(pops)) {}
  sim::Queue<int> q{*this, "q", 3, 2};
  void evaluate(sim::Cycle now) override {
    for (int k = 0; now < pops_.size() && k < pops_[now]; ++k) q.pop();
    for (int k = 0; now < pushes_.size() && k < pushes_[now]; ++k) q.push(int(now));
    busy();
  }
  std::vector<int> pushes_, pops_;
};

TEST(Queue, KeepsOrderAndReportsCapacityPeakAndFullCycles) {
  sim::Simulator s;
  // Cycle 0: 3 in (full at the end of cycles 0, 1); cycle 2: 1 out, 1 in (full again at the
  // end of 2); cycle 3: 2 out (no longer full); cycle 5: 2 out.
  Driver d(s, {3, 0, 1, 0, 0, 0}, {0, 0, 1, 2, 0, 1});
  s.run(6);
  d.q.settle(s.now());
  EXPECT_EQ(d.q.size(), 0u);
  const sim::Stats st = s.stats();
  EXPECT_EQ(st.get("d.q.capacity_entries"), 3u);
  EXPECT_EQ(st.get("d.q.peak_entries"), 3u);
  EXPECT_EQ(st.get("d.q.peak_bytes"), 6u);
  EXPECT_EQ(st.get("d.q.writes"), 4u);
  EXPECT_EQ(st.get("d.q.reads"), 4u);
  EXPECT_EQ(st.get("d.q.full_cycles"), 3u);  // the ends of cycles 0, 1 and 2
}

TEST(Queue, FullStretchStillOpenAtTheEndIsCountedBySettle) {
  sim::Simulator s;
  Driver d(s, {3}, {});
  s.run(10);
  EXPECT_EQ(d.q.fullCycles(), 0u);
  d.q.settle(s.now());
  EXPECT_EQ(d.q.fullCycles(), 10u);  // full at the end of cycles 0 .. 9
}

TEST(Queue, PushIntoFullAndPopFromEmptyAreModelErrorsNamingTheQueue) {
  sim::Simulator s;
  Driver over(s, {4}, {});
  try {
    s.run(1);
    FAIL() << "no error";
  } catch (const sim::ModelError& e) {
    EXPECT_NE(std::string(e.what()).find("d.q: push into a full queue (3 entries)"), std::string::npos) << e.what();
  }
  sim::Simulator s2;
  Driver under(s2, {}, {1});
  EXPECT_THROW(s2.run(1), sim::ModelError);
}

TEST(Queue, FifoOrderAcrossTheRingWrap) {
  sim::Simulator s;
  sim::Module m(s, "m");
  sim::Queue<int> q(m, "q", 3, 4);
  int next = 0, expect = 0;
  for (int round = 0; round < 10; ++round) {
    while (!q.full()) q.push(next++);
    EXPECT_EQ(q.space(), 0u);
    for (int k = 0; k < 2; ++k) EXPECT_EQ(q.pop(), expect++);
  }
  EXPECT_EQ(s.stats().get("m.q.peak_entries"), 3u);
}

TEST(Queue, ZeroCapacityIsRefused) {
  sim::Simulator s;
  sim::Module m(s, "m");
  EXPECT_THROW(sim::Queue<int>(m, "q", 0, 1), sim::ModelError);
}

}  // namespace
