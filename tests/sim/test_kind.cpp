// Kinds and lanes (sim/kind.h): a lane's channel keeps a Channel's rules with either end a kind's
// instance or a plain module; misuse is a one-line ModelError naming the instance and the lane
// channel. The whole-model comparison against modules and channels is in test_random_model.cpp.
#include <gtest/gtest.h>

#include <functional>
#include <map>
#include <string>
#include <vector>

#include "sim/kernel.h"

using sim::Cycle;

namespace {

void expectModelError(const std::function<void()>& f, const std::vector<std::string>& mentions) {
  try {
    f();
    FAIL() << "expected a ModelError";
  } catch (const sim::ModelError& e) {
    const std::string what = e.what();
    for (const std::string& m : mentions) EXPECT_NE(what.find(m), std::string::npos) << what << " lacks " << m;
    EXPECT_EQ(what.find('\n'), std::string::npos) << "one line: " << what;
  }
}

std::vector<std::string> names(const std::string& stem, int n) {
  std::vector<std::string> v;
  for (int i = 0; i < n; ++i) v.push_back(sim::indexed(stem, std::size_t(i)));
  return v;
}

// A plain module pushing up to `perCycle` words a cycle (0, 1, 2, ...) into a lane channel, asleep
// while it is full: only the reader's pop can wake it.
struct Source : sim::Module {
  sim::LaneOut<int> out;
  int perCycle = 1, total = 40, next = 0;
  std::vector<Cycle> pushedAt;
  using Module::Module;
  void evaluate(Cycle now) override {
    int k = 0;
    while (k < perCycle && next < total && out.canPush()) {
      out.push(next++);
      pushedAt.push_back(now);
      ++k;
    }
    if (k) return busy();
    if (next < total) return sleep("out_full");
    sleep();
  }
};

// Kind instances popping up to `perCycle` words a cycle from lane channel i, only in cycles
// where popWhen(now) is true.
struct Sinks : sim::Kind<Sinks> {
  sim::Lane<int>* in = nullptr;
  int perCycle = 1;
  std::function<bool(Cycle)> popWhen = [](Cycle) { return true; };
  std::vector<std::vector<int>> got;
  std::vector<std::vector<Cycle>> gotAt;
  sim::StallCause empty_{"in_empty"};
  Sinks(sim::Module& parent, int n) : Kind(parent, "sinks", names(parent.path() + ".snk", n)), got(n), gotAt(n) {}
  void step(Index i, Cycle now) {
    if (!popWhen(now)) return;
    int k = 0;
    for (const int* w; k < perCycle && (w = in->front(i, now)); ++k) {
      got[i].push_back(*w);
      gotAt[i].push_back(now);
      in->drop(i, now);
    }
    if (k) return busy(i);
    stall(i, empty_.id(*this));
  }
};

}  // namespace

TEST(Lane, WordVisibleExactlyLatencyCyclesLaterAndCounted) {
  for (unsigned L : {1u, 2u, 5u, 17u}) {
    sim::Simulator s;
    sim::Module top(s, "top");
    Source src(top, "src");
    Sinks snk(top, 1);
    src.total = 4;
    sim::Lane<int> lane(s, {"top.ch"}, L, 1);
    lane.connect(0, src, {snk, 0});
    src.out = {lane, 0};
    snk.in = &lane;
    s.run(40);
    ASSERT_EQ(snk.got[0], (std::vector<int>{0, 1, 2, 3})) << "L=" << L;
    for (int i = 0; i < 4; ++i) EXPECT_EQ(snk.gotAt[0][i], src.pushedAt[i] + L) << "L=" << L;
    EXPECT_EQ(src.pushedAt, (std::vector<Cycle>{0, 1, 2, 3})) << "default capacity must give full throughput";
    auto st = s.stats();
    EXPECT_EQ(st.get("top.ch.words"), 4u);
    EXPECT_EQ(st.get("top.ch.transfers"), 4u);
    EXPECT_EQ(st.get("top.snk[0].busy"), 4u);
  }
}

TEST(Lane, WidthLimitsPushesAndPopsPerCycle) {
  sim::Simulator s;
  sim::Module top(s, "top");
  Source src(top, "src");
  Sinks snk(top, 1);
  src.perCycle = 5;  // tries 5, width allows 2
  src.total = 10;
  snk.perCycle = 5;
  sim::Lane<int> lane(s, {"top.ch"}, 3, 2);
  lane.connect(0, src, {snk, 0});
  src.out = {lane, 0};
  snk.in = &lane;
  s.run(20);
  EXPECT_EQ(src.pushedAt, (std::vector<Cycle>{0, 0, 1, 1, 2, 2, 3, 3, 4, 4}));
  EXPECT_EQ(snk.gotAt[0], (std::vector<Cycle>{3, 3, 4, 4, 5, 5, 6, 6, 7, 7}));
  EXPECT_EQ(s.stats().get("top.ch.transfers"), 5u);
}

// A lane channel and a Channel between the same writer and a reader that is sometimes away: the
// same words in the same cycles, the same back-pressure (the writer asleep on a full channel,
// woken by the pop), the same statistics, for every latency, width and capacity.
TEST(Lane, BehavesAsAChannelUnderBackPressure) {
  struct ChannelSource : sim::Module {
    sim::Out<int> out{*this, "out"};
    int next = 0;
    std::vector<Cycle> pushedAt;
    using Module::Module;
    void evaluate(Cycle now) override {
      if (next < 40 && out.canPush()) {
        out.push(next++);
        pushedAt.push_back(now);
        return busy();
      }
      if (next < 40) return sleep("out_full");
      sleep();
    }
  };
  struct ChannelSink : sim::Module {
    sim::In<int> in{*this, "in"};
    std::function<bool(Cycle)> popWhen;
    std::vector<Cycle> gotAt;
    using Module::Module;
    void evaluate(Cycle now) override {
      if (!popWhen(now)) return;
      int k = 0;
      for (; k < 1 && in.canPop(); ++k) {
        in.pop();
        gotAt.push_back(now);
      }
      if (k) return busy();
      stall("in_empty");
    }
  };
  auto away = [](Cycle c) { return c % 7 < 4; };
  for (unsigned L : {1u, 3u})
    for (unsigned W : {1u, 2u})
      for (std::size_t cap : {std::size_t(0), std::size_t(3)}) {
        sim::Simulator a, b;
        sim::Module topA(a, "top"), topB(b, "top");
        ChannelSource srcA(topA, "src");
        ChannelSink snkA(topA, "snk[0]");
        snkA.popWhen = away;
        sim::Channel<int> ch(topA, "ch", L, W, cap);
        ch.connect(srcA.out, snkA.in);
        Source srcB(topB, "src");
        Sinks snkB(topB, 1);
        snkB.perCycle = 1;
        snkB.popWhen = away;
        sim::Lane<int> lane(b, {"top.ch"}, L, W, cap);
        lane.connect(0, srcB, {snkB, 0});
        srcB.out = {lane, 0};
        snkB.in = &lane;
        a.run(200);
        b.run(200);
        const std::string at = "L=" + std::to_string(L) + " W=" + std::to_string(W) + " cap=" + std::to_string(cap);
        ASSERT_EQ(snkA.gotAt.size(), 40u) << at;
        EXPECT_EQ(snkB.gotAt[0], snkA.gotAt) << at;
        EXPECT_EQ(srcB.pushedAt, srcA.pushedAt) << at;
        const auto sa = a.stats(), sb = b.stats();
        // Every counter but the wall clock's, key by key (the same keys on both sides).
        std::map<std::string, std::uint64_t> ca, cb;
        for (const auto& [k, c] : sa.counters()) ca[k] = c.value();
        for (const auto& [k, c] : sb.counters()) cb[k] = c.value();
        EXPECT_EQ(cb, ca) << at;
        EXPECT_GT(ca.at("top.src.stall.out_full"), 0u) << "no back-pressure: " << at;
      }
}

TEST(LaneErrors, PushBeyondWidthNamesInstanceAndLane) {
  struct Greedy : sim::Kind<Greedy> {
    sim::Lane<int>* out = nullptr;
    Greedy(sim::Module& parent) : Kind(parent, "greedy", {"top.g[0]"}) {}
    void step(Index i, Cycle now) {
      out->push(i, 1, now);
      out->push(i, 2, now);
    }
  };
  sim::Simulator s;
  sim::Module top(s, "top");
  Greedy g(top);
  Sinks snk(top, 1);
  sim::Lane<int> lane(s, {"top.link"}, 1, 1);
  lane.connect(0, {g, 0}, {snk, 0});
  g.out = snk.in = &lane;
  expectModelError([&] { s.run(1); }, {"top.g[0]", "top.link", "width"});
}

TEST(LaneErrors, PopOfAnEmptyChannelNamesInstanceAndLane) {
  struct Eager : sim::Kind<Eager> {
    sim::Lane<int>* in = nullptr;
    Eager(sim::Module& parent) : Kind(parent, "eager", {"top.e[0]"}) {}
    void step(Index i, Cycle now) { in->pop(i, now); }
  };
  sim::Simulator s;
  sim::Module top(s, "top");
  Source src(top, "src");
  Eager e(top);
  sim::Lane<int> lane(s, {"top.link"}, 2, 1);
  lane.connect(0, src, {e, 0});
  src.out = {lane, 0};
  e.in = &lane;
  expectModelError([&] { s.run(1); }, {"top.e[0]", "top.link", "empty"});
}

TEST(LaneErrors, WiringMistakesAreOneLineErrors) {
  sim::Simulator s;
  sim::Module top(s, "top");
  Source src(top, "src");
  Sinks snk(top, 2);
  sim::Lane<int> lane(s, {"top.a", "top.b"}, 1, 1);
  lane.connect(0, src, {snk, 0});
  expectModelError([&] { lane.connect(0, src, {snk, 1}); }, {"top.a", "twice"});
  expectModelError([&] { lane.connect(2, src, {snk, 1}); }, {"top.a", "2"});
  expectModelError([&] { lane.connect(1, src, {snk, 5}); }, {"top.b", "instance 5", "top.sinks"});
  expectModelError([&] { s.run(1); }, {"top.b", "never connected"});
  expectModelError([&] { sim::Lane<int>(s, {"top.c"}, 0, 1); }, {"top.c", "latency"});
  expectModelError([&] { sim::Lane<int>(s, {}, 1, 1); }, {"no channels"});
}

TEST(LaneErrors, ALaneCannotJoinPartitions) {
  sim::Simulator s;
  sim::Module top(s, "top");
  Source src(top, "src");
  Sinks snk(top, 1);
  sim::Lane<int> lane(s, {"top.link"}, 1, 1);
  lane.connect(0, src, {snk, 0});
  src.out = {lane, 0};
  snk.in = &lane;
  s.setPartitions(2, [&](const sim::Module& m) { return &m == &snk ? 1u : 0u; });
  expectModelError([&] { s.run(1); }, {"top.link", "partitions", "top.src", "top.sinks"});
}

// A kind on its own thread: two independent rings, one of modules and one kind of instances,
// give the same results in one partition and in two.
TEST(Kind, RunsInAPartitionOfItsOwn) {
  auto run = [](unsigned parts) {
    sim::Simulator s;
    sim::Module top(s, "top");
    Source src(top, "src");
    Sinks snk(top, 3);
    src.total = 30;
    snk.popWhen = [](Cycle c) { return c % 3 != 0; };
    sim::Lane<int> lane(s, {"top.l0", "top.l1", "top.l2"}, 2, 1, 2);
    struct Feeder : sim::Module {
      sim::LaneOut<int> a, b;
      int n = 0;
      using Module::Module;
      void evaluate(Cycle) override {
        bool any = false;
        if (n < 20 && a.canPush()) a.push(n++), any = true;
        if (n < 20 && b.canPush()) b.push(n++), any = true;
        if (any) return busy();
        sleep();
      }
    } feed(top, "feed");
    lane.connect(0, src, {snk, 0});
    lane.connect(1, feed, {snk, 1});
    lane.connect(2, feed, {snk, 2});
    src.out = {lane, 0};
    feed.a = {lane, 1};
    feed.b = {lane, 2};
    snk.in = &lane;
    struct Ticker : sim::Module {
      std::uint64_t ticks = 0;
      using Module::Module;
      void evaluate(Cycle now) override {
        ++ticks;
        if (now % 5 == 0) busy();
      }
    } tick(top, "tick");
    if (parts > 1) s.setPartitions(parts, [&](const sim::Module& m) { return &m == &tick ? 1u : 0u; });
    s.run(120);
    EXPECT_EQ(snk.got[0].size() + snk.got[1].size() + snk.got[2].size(), 50u) << parts << " partitions";
    EXPECT_EQ(s.partitions(), parts);
    std::vector<std::uint64_t> r;
    const sim::Stats st = s.stats();
    for (const auto& [k, c] : st.counters())
      if (k != "kernel.evaluations") r.push_back(c.value());
    r.push_back(s.evaluations());
    for (const auto& g : snk.got) r.insert(r.end(), g.begin(), g.end());
    return r;
  };
  EXPECT_EQ(run(2), run(1));
}

// pushSlot() is push() with the word written in place: the same words in the same cycles.
TEST(Lane, PushSlotIsAPushWithTheWordWrittenInPlace) {
  struct Writer : sim::Kind<Writer> {
    sim::Lane<int>* out = nullptr;
    bool inPlace = false;
    int next = 0;
    Writer(sim::Module& parent) : Kind(parent, "writer", {"top.w[0]"}) {}
    void step(Index i, Cycle now) {
      if (next == 12) return sleep(i);
      if (!out->canPush(i, now)) return sleepStalled(i, stallCause("out_full"));
      if (inPlace)
        out->pushSlot(i, now) = 10 * next++;
      else
        out->push(i, 10 * next++, now);
      busy(i);
    }
  };
  auto run = [](bool inPlace) {
    sim::Simulator s;
    sim::Module top(s, "top");
    Writer w(top);
    Sinks snk(top, 1);
    snk.popWhen = [](Cycle c) { return c % 3 == 0; };
    sim::Lane<int> lane(s, {"top.ch"}, 2, 1, 2);
    lane.connect(0, {w, 0}, {snk, 0});
    w.out = snk.in = &lane;
    w.inPlace = inPlace;
    s.run(60);
    const sim::Stats st = s.stats();
    std::map<std::string, std::uint64_t> r;
    for (const auto& [k, c] : st.counters()) r[k] = c.value();
    for (std::size_t k = 0; k < snk.got[0].size(); ++k) {
      r["got" + std::to_string(k)] = std::uint64_t(snk.got[0][k]);
      r["at" + std::to_string(k)] = snk.gotAt[0][k];
    }
    return r;
  };
  const auto pushed = run(false);
  EXPECT_EQ(pushed.at("got11"), 110u);
  EXPECT_GT(pushed.at("top.w[0].stall.out_full"), 0u);
  EXPECT_EQ(run(true), pushed);
}
