// Semantics of the sim kernel, one rule per test.
#include <gtest/gtest.h>

#include <nlohmann/json.hpp>
#include <sstream>
#include <string>
#include <tuple>
#include <vector>

#include "sim/kernel.h"

using sim::Cycle;

namespace {

// Expect `f` to throw sim::ModelError whose message contains every string in `parts`.
template <class F>
void expectModelError(F&& f, const std::vector<std::string>& parts) {
  try {
    f();
  } catch (const sim::ModelError& e) {
    std::string msg = e.what();
    EXPECT_EQ(msg.find('\n'), std::string::npos) << msg;
    for (const auto& p : parts) EXPECT_NE(msg.find(p), std::string::npos) << "'" << p << "' not in: " << msg;
    return;
  }
  ADD_FAILURE() << "no sim::ModelError thrown";
}

// Writes the cycle number into a register every cycle.
struct Clocked : sim::Module {
  sim::Register<std::uint64_t> reg{*this, "reg", 1000};
  using Module::Module;
  void evaluate(Cycle now) override {
    reg.write(now);
    busy();
  }
};

// Records what it reads from a register every cycle.
struct Watcher : sim::Module {
  const sim::Register<std::uint64_t>* src = nullptr;
  std::vector<std::uint64_t> seen;
  using Module::Module;
  void evaluate(Cycle) override { seen.push_back(src->read()); }
};

}  // namespace

TEST(Hierarchy, NamesArePaths) {
  sim::Simulator s;
  sim::Module array(s, "array");
  sim::Module pe(array, sim::indexed("pe", 3));
  Clocked interp(pe, "interp");
  EXPECT_EQ(interp.path(), "array.pe[3].interp");
  EXPECT_EQ(interp.name(), "interp");
  EXPECT_EQ(interp.parent(), &pe);
  EXPECT_EQ(interp.reg.path(), "array.pe[3].interp.reg");
  EXPECT_EQ(s.find("array.pe[3].interp"), &interp);
  ASSERT_EQ(array.children().size(), 1u);
  s.run(5);
  auto st = s.stats();
  EXPECT_EQ(st.get("array.pe[3].interp.busy"), 5u);
  EXPECT_FALSE(st.hasCounter("array.busy"));  // hierarchy-only nodes have no activity stats
  expectModelError([&] { sim::Module dup(array, sim::indexed("pe", 3)); }, {"array.pe[3]"});
}

TEST(Register, WriteVisibleNextCycleWhateverTheOrder) {
  for (std::uint64_t seed = 0; seed < 6; ++seed) {
    sim::Simulator s;
    // Readers before and after the writer in construction order.
    Watcher before(s, "before");
    Clocked w(s, "w");
    Watcher after(s, "after");
    before.src = after.src = &w.reg;
    if (seed) s.setEvaluationOrderSeed(seed);
    s.run(10);
    std::vector<std::uint64_t> expect{1000, 0, 1, 2, 3, 4, 5, 6, 7, 8};
    EXPECT_EQ(before.seen, expect) << "seed " << seed;
    EXPECT_EQ(after.seen, expect) << "seed " << seed;
    EXPECT_EQ(w.reg.read(), 9u);
  }
}

TEST(Register, LastWriteOfACycleWinsAndUnwrittenHolds) {
  struct M : sim::Module {
    sim::Register<int> r{*this, "r", 7};
    using Module::Module;
    void evaluate(Cycle now) override {
      if (now == 2) {
        r.write(1);
        r.write(2);
      }
    }
  };
  sim::Simulator s;
  M m(s, "m");
  s.run(2);
  EXPECT_EQ(m.r.read(), 7);
  s.run(1);
  EXPECT_EQ(m.r.read(), 2);
  s.run(5);
  EXPECT_EQ(m.r.read(), 2);
}

TEST(Errors, TwoWritersOnOneRegister) {
  struct Other : sim::Module {
    sim::Register<std::uint64_t>* target = nullptr;
    using Module::Module;
    void evaluate(Cycle now) override {
      if (now == 3) target->write(1);
    }
  };
  sim::Simulator s;
  sim::Module top(s, "top");
  Clocked a(top, "a");
  Other b(top, "b");
  b.target = &a.reg;
  expectModelError([&] { s.run(10); }, {"top.a.reg", "top.a", "top.b", "two writers"});
}

TEST(Errors, RegisterWriteOutsideEvaluate) {
  sim::Simulator s;
  Clocked a(s, "a");
  expectModelError([&] { a.reg.write(3); }, {"'a.reg'"});
  a.reg.reset(3);
  EXPECT_EQ(a.reg.read(), 3u);
}

// --- channels ---------------------------------------------------------------------------------

namespace {
// Pushes `perCycle` words (an increasing sequence) per cycle while canPush(), up to `total`.
struct Source : sim::Module {
  sim::Out<int> out{*this, "out"};
  int next = 0, perCycle = 1, total = 1 << 30;
  std::vector<Cycle> pushedAt;
  using Module::Module;
  void evaluate(Cycle now) override {
    bool any = false;
    for (int k = 0; k < perCycle && next < total; ++k) {
      if (!out.canPush()) break;
      out.push(next++);
      pushedAt.push_back(now);
      any = true;
    }
    if (any)
      busy();
    else if (next < total)
      stall("out_full");
    else
      sleep();
  }
};
// Pops up to `perCycle` words per cycle, only in cycles where `popWhen(now)` is true.
struct Sink : sim::Module {
  sim::In<int> in{*this, "in"};
  int perCycle = 1;
  std::function<bool(Cycle)> popWhen = [](Cycle) { return true; };
  std::vector<int> got;
  std::vector<Cycle> gotAt;
  using Module::Module;
  void evaluate(Cycle now) override {
    if (!popWhen(now)) return;
    bool any = false;
    for (int k = 0; k < perCycle && in.canPop(); ++k) {
      got.push_back(in.pop());
      gotAt.push_back(now);
      any = true;
    }
    if (any)
      busy();
    else
      stall("in_empty");
  }
};
}  // namespace

TEST(Channel, WordVisibleExactlyLatencyCyclesLater) {
  for (unsigned L : {1u, 2u, 5u, 17u}) {
    sim::Simulator s;
    Source src(s, "src");
    Sink snk(s, "snk");
    src.total = 4;
    sim::Channel<int> ch(s, "ch", L, 1);
    ch.connect(src.out, snk.in);
    s.run(40);
    ASSERT_EQ(snk.got, (std::vector<int>{0, 1, 2, 3})) << "L=" << L;
    for (int i = 0; i < 4; ++i) EXPECT_EQ(snk.gotAt[i], src.pushedAt[i] + L) << "L=" << L;
    EXPECT_EQ(src.pushedAt, (std::vector<Cycle>{0, 1, 2, 3})) << "default capacity must give full throughput";
    auto st = s.stats();
    EXPECT_EQ(st.get("ch.words"), 4u);
    EXPECT_EQ(st.get("ch.transfers"), 4u);
  }
}

TEST(Channel, WidthLimitsPushesAndPopsPerCycle) {
  sim::Simulator s;
  Source src(s, "src");
  Sink snk(s, "snk");
  src.perCycle = 5;  // tries 5, width allows 2
  src.total = 10;
  snk.perCycle = 5;
  sim::Channel<int> ch(s, "ch", 3, 2);
  ch.connect(src.out, snk.in);
  s.run(20);
  EXPECT_EQ(src.pushedAt, (std::vector<Cycle>{0, 0, 1, 1, 2, 2, 3, 3, 4, 4}));
  EXPECT_EQ(snk.gotAt, (std::vector<Cycle>{3, 3, 4, 4, 5, 5, 6, 6, 7, 7}));
  auto st = s.stats();
  EXPECT_EQ(st.get("ch.words"), 10u);
  EXPECT_EQ(st.get("ch.transfers"), 5u);
}

// front() and drop() are pop() in two steps: the same words in the same cycles, for every
// latency, width and capacity, with the reader sometimes away (so the writer meets back-pressure
// and sleeps until a drop frees a slot), and front() is null once the cycle's width is used.
TEST(Channel, FrontAndDropTakeWhatPopWouldInTheSameCycles) {
  struct FrontSink : sim::Module {
    sim::In<int> in{*this, "in"};
    int perCycle = 1;
    std::function<bool(Cycle)> popWhen;
    std::vector<int> got;
    std::vector<Cycle> gotAt;
    unsigned width = 1;
    bool nullPastWidth = true;
    using Module::Module;
    void evaluate(Cycle now) override {
      if (!popWhen(now)) return;
      int k = 0;
      for (const int* w; k < perCycle && (w = in.front()); ++k) {
        got.push_back(*w);
        gotAt.push_back(now);
        in.drop();
      }
      // The cycle's width used: front() must say so, whatever is waiting.
      if (unsigned(k) == width && in.front() != nullptr) nullPastWidth = false;
      if (k)
        busy();
      else
        stall("in_empty");
    }
  };
  // A word a cycle (never more than the width), asleep while the channel is full: only the
  // reader's drop can wake it.
  struct SleepySource : sim::Module {
    sim::Out<int> out{*this, "out"};
    int next = 0;
    std::vector<Cycle> pushedAt;
    using Module::Module;
    void evaluate(Cycle now) override {
      if (next < 40 && out.canPush()) {
        out.push(next++);
        pushedAt.push_back(now);
        busy();
        return;
      }
      sleep();
    }
  };
  for (unsigned L : {1u, 3u})
    for (unsigned W : {1u, 2u})
      for (size_t cap : {size_t(0), size_t(3)}) {
        auto away = [](Cycle c) { return c % 7 < 4; };
        sim::Simulator a, b;
        SleepySource srcA(a, "src"), srcB(b, "src");
        Sink pop(a, "snk");
        FrontSink front(b, "snk");
        pop.perCycle = front.perCycle = 2;
        front.width = W;
        pop.popWhen = front.popWhen = away;
        sim::Channel<int> chA(a, "ch", L, W, cap), chB(b, "ch", L, W, cap);
        chA.connect(srcA.out, pop.in);
        chB.connect(srcB.out, front.in);
        a.run(200);
        b.run(200);
        const std::string at = "L=" + std::to_string(L) + " W=" + std::to_string(W) + " cap=" + std::to_string(cap);
        ASSERT_EQ(pop.got.size(), 40u) << at;
        EXPECT_EQ(front.got, pop.got) << at;
        EXPECT_EQ(front.gotAt, pop.gotAt) << at;
        EXPECT_EQ(srcB.pushedAt, srcA.pushedAt) << at;
        EXPECT_EQ(b.stats().get("ch.transfers"), a.stats().get("ch.transfers")) << at;
        EXPECT_TRUE(front.nullPastWidth) << at;
      }
}

TEST(Errors, PushBeyondWidthNamesModuleAndChannel) {
  struct Greedy : sim::Module {
    sim::Out<int> out{*this, "out"};
    using Module::Module;
    void evaluate(Cycle) override {
      out.push(1);
      out.push(2);
    }
  };
  sim::Simulator s;
  sim::Module top(s, "top");
  Greedy g(top, "g");
  Sink snk(top, "snk");
  sim::Channel<int> ch(top, "link", 1, 1);
  ch.connect(g.out, snk.in);
  expectModelError([&] { s.run(1); }, {"top.g", "top.link", "width"});
}

TEST(Channel, CapacityBackPressure) {
  sim::Simulator s;
  Source src(s, "src");
  Sink snk(s, "snk");
  snk.popWhen = [](Cycle) { return false; };
  sim::Channel<int> ch(s, "ch", 4, 1, 6);
  ch.connect(src.out, snk.in);
  s.run(30);
  EXPECT_EQ(src.next, 6);  // exactly the capacity went in
  EXPECT_EQ(ch.occupancy(), 6u);
  EXPECT_EQ(src.busyCycles(), 6u);
  EXPECT_EQ(src.stallCycles("out_full"), 24u);
}

TEST(Fifo, BackPressureAndStallAccounting) {
  sim::Simulator s;
  Source src(s, "src");
  Sink snk(s, "snk");
  snk.popWhen = [](Cycle now) { return now == 10; };
  sim::Fifo<int> f(s, "f", 2);
  f.connect(src.out, snk.in);
  s.run(20);
  // Pushes in 0 and 1 fill it; the pop in 10 frees one slot for cycle 11.
  EXPECT_EQ(src.pushedAt, (std::vector<Cycle>{0, 1, 11}));
  EXPECT_EQ(snk.got, (std::vector<int>{0}));
  EXPECT_EQ(src.busyCycles(), 3u);
  EXPECT_EQ(src.stallCycles("out_full"), 17u);
  EXPECT_EQ(src.idleCycles(), 0u);
  EXPECT_EQ(snk.busyCycles(), 1u);
  EXPECT_EQ(snk.idleCycles(), 19u);
  auto st = s.stats();
  EXPECT_EQ(st.get("src.stall.out_full"), 17u);
  EXPECT_EQ(st.get("src.busy") + st.get("src.idle") + st.get("src.stall"), 20u);
  EXPECT_EQ(st.get("f.max_occupancy"), 2u);
}

// A StallCause is interned on first use: a module that never stalls on it reports no counter for
// it (as with stall(name)), one that does counts under its name.
TEST(StallCause, InternedOnFirstUseAndCountedByName) {
  struct Staller : sim::Module {
    using Module::Module;
    sim::StallCause blocked{"blocked"};
    bool stallNow = false;
    void evaluate(Cycle) override {
      if (stallNow) stall(blocked.id(*this));
    }
  };
  sim::Simulator s;
  Staller a(s, "a"), b(s, "b");
  b.stallNow = true;
  s.run(5);
  EXPECT_TRUE(a.stallCauses().empty());
  ASSERT_EQ(b.stallCauses(), (std::vector<std::string>{"blocked"}));
  EXPECT_EQ(b.stallCycles("blocked"), 5u);
  const auto st = s.stats();
  EXPECT_EQ(st.get("b.stall.blocked"), 5u);
  EXPECT_EQ(st.counters().count("a.stall.blocked"), 0u);
}

TEST(Fifo, EmptyStallsReader) {
  sim::Simulator s;
  Source src(s, "src");
  Sink snk(s, "snk");
  src.total = 3;
  sim::Fifo<int> f(s, "f", 4);
  f.connect(src.out, snk.in);
  s.run(10);
  EXPECT_EQ(snk.gotAt, (std::vector<Cycle>{1, 2, 3}));
  EXPECT_EQ(snk.stallCycles("in_empty"), 7u);  // cycle 0 and 4..9
}

TEST(Errors, PopOfEmptyFifoNamesModuleAndChannel) {
  struct Careless : sim::Module {
    sim::In<int> in{*this, "in"};
    using Module::Module;
    void evaluate(Cycle) override { (void)in.pop(); }
  };
  sim::Simulator s;
  sim::Module top(s, "array");
  Source src(top, "src");
  src.total = 0;
  Careless c(top, "reader");
  sim::Fifo<int> f(top, "q", 2);
  f.connect(src.out, c.in);
  expectModelError([&] { s.run(3); }, {"array.reader", "array.q", "empty"});
}

TEST(Errors, ChannelConnectedTwice) {
  sim::Simulator s;
  Source a(s, "a"), c(s, "c");
  Sink b(s, "b"), d(s, "d");
  sim::Channel<int> ch(s, "ch");
  ch.connect(a.out, b.in);
  expectModelError([&] { ch.connect(c.out, d.in); }, {"'ch'", "a.out", "b.in", "c.out", "d.in"});
  sim::Channel<int> ch2(s, "ch2");
  expectModelError([&] { ch2.connect(a.out, d.in); }, {"a.out", "'a'", "ch", "ch2"});
}

TEST(Errors, PortNeverConnected) {
  sim::Simulator s;
  sim::Module top(s, "top");
  Source a(top, "a");
  Sink b(top, "b");
  sim::Channel<int> ch(s, "ch");
  ch.connect(a.out, b.in);
  Sink lonely(top, "lonely");
  expectModelError([&] { s.run(1); }, {"top.lonely.in", "top.lonely", "not connected"});
}

TEST(Errors, ChannelNeverConnected) {
  sim::Simulator s;
  sim::Channel<int> ch(s, "top.spare");
  expectModelError([&] { s.run(1); }, {"top.spare", "never connected"});
}

// --- sleeping and skipping ----------------------------------------------------------------------

namespace {
// Sends a request over a long-latency channel, sleeps until the reply, repeats.
struct Requester : sim::Module {
  sim::Out<int> req{*this, "req"};
  sim::In<int> resp{*this, "resp"};
  int outstanding = 0, done = 0, evals = 0;
  using Module::Module;
  void evaluate(Cycle) override {
    ++evals;
    if (resp.canPop()) {
      done += resp.pop();
      --outstanding;
      busy();
    }
    if (outstanding == 0 && done < 5 * 7) {
      req.push(7);
      ++outstanding;
      busy();
    }
    if (outstanding)
      sleep("memory");
    else
      sleep();
  }
};
struct Memory : sim::Module {
  sim::In<int> req{*this, "req"};
  sim::Out<int> resp{*this, "resp"};
  int evals = 0;
  using Module::Module;
  void evaluate(Cycle) override {
    ++evals;
    if (req.canPop() && resp.canPush()) {
      resp.push(req.pop());
      busy();
    }
    if (!req.canPop()) sleep();
  }
};
struct MemSystem {
  sim::Simulator s;
  sim::Module top{s, "top"};
  Requester r{top, "cpu"};
  Memory m{top, "mem"};
  sim::Channel<int> a{top, "req", 100, 1};
  sim::Channel<int> b{top, "resp", 50, 1};
  MemSystem() {
    a.connect(r.req, m.req);
    b.connect(m.resp, r.resp);
  }
};

std::map<std::string, std::uint64_t> modelCounters(const sim::Stats& st) {
  std::map<std::string, std::uint64_t> out;
  for (const auto& [k, c] : st.counters())
    if (k != "kernel.evaluations" && k != "kernel.skipped_cycles") out[k] = c.value();
  return out;
}
}  // namespace

TEST(Skipping, IdleStretchesAreSkippedButCounted) {
  MemSystem on, off;
  off.s.setSkipping(false);
  on.s.run(2000);
  off.s.run(2000);
  EXPECT_EQ(on.r.done, 35);
  EXPECT_EQ(off.r.done, 35);
  auto a = on.s.stats(), b = off.s.stats();
  EXPECT_EQ(modelCounters(a), modelCounters(b));
  EXPECT_EQ(a.get("kernel.cycles"), 2000u);
  // 5 round trips of 150 cycles: the requester is busy 6 cycles (5 issues + 5 replies, the
  // first 4 replies in the same cycle as the next issue) and stalled on memory the rest of each
  // trip.
  EXPECT_EQ(a.get("top.cpu.busy"), 6u);
  EXPECT_EQ(a.get("top.cpu.stall.memory"), 5u * 150u - 5u);
  EXPECT_EQ(a.get("top.cpu.idle"), 2000u - 6u - (5u * 150u - 5u));
  EXPECT_EQ(a.get("top.mem.busy"), 5u);
  // Cost follows activity: only a handful of evaluations, most cycles skipped in one step.
  EXPECT_LE(on.r.evals + on.m.evals, 40);
  EXPECT_EQ(off.r.evals, 2000);
  EXPECT_GT(a.get("kernel.skipped_cycles"), 1900u);
  EXPECT_EQ(b.get("kernel.skipped_cycles"), 0u);
}

TEST(Skipping, SleepUntilWakesAtTheCycle) {
  struct Ticker : sim::Module {
    std::vector<Cycle> at;
    using Module::Module;
    void evaluate(Cycle now) override {
      if (now % 25 != 0) return sleepUntil(now + 25 - now % 25);  // idle until the next tick
      at.push_back(now);
      busy();
      sleepFor(25);
    }
  };
  sim::Simulator s, f;
  Ticker t(s, "t"), u(f, "t");
  f.setSkipping(false);
  s.run(101);
  f.run(101);
  EXPECT_EQ(t.at, (std::vector<Cycle>{0, 25, 50, 75, 100}));
  EXPECT_EQ(u.at, t.at);
  EXPECT_EQ(s.evaluations(), 5u);
  EXPECT_EQ(t.idleCycles(), 96u);
  EXPECT_EQ(modelCounters(s.stats()), modelCounters(f.stats()));
}

TEST(Skipping, IdleModulesAreNotEvaluated) {
  struct Sleeper : sim::Module {
    sim::In<int> in{*this, "in"};
    int evals = 0;
    using Module::Module;
    void evaluate(Cycle) override {
      ++evals;
      while (in.canPop()) in.pop(), busy();
      sleep();
    }
  };
  sim::Simulator s;
  std::vector<std::unique_ptr<Source>> srcs;
  std::vector<std::unique_ptr<Sleeper>> sl;
  std::vector<std::unique_ptr<sim::Channel<int>>> chs;
  for (int i = 0; i < 1000; ++i) {
    srcs.push_back(std::make_unique<Source>(s, sim::indexed("src", i)));
    srcs.back()->total = (i == 0) ? 100 : 0;  // only one source produces
    sl.push_back(std::make_unique<Sleeper>(s, sim::indexed("sink", i)));
    chs.push_back(std::make_unique<sim::Channel<int>>(s, sim::indexed("ch", i), 3, 1));
    chs.back()->connect(srcs.back()->out, sl.back()->in);
  }
  s.run(10000);
  EXPECT_EQ(sl[0]->busyCycles(), 100u);
  EXPECT_EQ(sl[0]->evals, 101);  // first cycle, then once per word
  for (int i = 1; i < 1000; ++i) ASSERT_EQ(sl[i]->evals, 1) << i;
  EXPECT_LT(s.evaluations(), 2500u);
  EXPECT_EQ(s.now(), 10000u);
}

TEST(Skipping, WatchedRegisterWakesSleeper) {
  struct Writer : sim::Module {
    sim::Register<int> r{*this, "r", 0};
    using Module::Module;
    void evaluate(Cycle now) override {
      if (now == 40) r.write(5);
      if (now == 60) r.write(5);  // same value: not a change
      if (now == 80) r.write(6);
    }
  };
  struct Follower : sim::Module {
    const sim::Register<int>* src = nullptr;
    std::vector<std::pair<Cycle, int>> seen;
    int last = 0;
    using Module::Module;
    void evaluate(Cycle now) override {
      if (src->read() != last) {
        last = src->read();
        seen.emplace_back(now, last);
        busy();
      }
      sleep();
    }
  };
  sim::Simulator s;
  Writer w(s, "w");
  Follower f(s, "f");
  f.src = &w.r;
  w.r.watch(f);
  s.run(100);
  EXPECT_EQ(f.seen, (std::vector<std::pair<Cycle, int>>{{41, 5}, {81, 6}}));
  EXPECT_EQ(f.busyCycles(), 2u);
}

TEST(Simulator, RunUntilStopsAtPredicate) {
  MemSystem m;
  Cycle n = m.s.runUntil([&] { return m.r.done >= 14; });
  EXPECT_EQ(m.r.done, 14);
  EXPECT_EQ(n, m.s.now());
  EXPECT_EQ(n, 301u);  // second reply popped in cycle 300
  Cycle k = m.s.runUntil([] { return false; }, 50);
  EXPECT_EQ(k, 50u);
}

TEST(Channel, PreloadedTokensCirculateInARing) {
  struct Node : sim::Module {
    sim::In<int> in{*this, "in"};
    sim::Out<int> out{*this, "out"};
    using Module::Module;
    void evaluate(Cycle) override {
      if (in.canPop() && out.canPush()) {
        out.push(in.pop() + 1);
        busy();
      }
      if (!in.canPop()) sleep();
    }
  };
  sim::Simulator s;
  std::vector<std::unique_ptr<Node>> n;
  std::vector<std::unique_ptr<sim::Channel<int>>> c;
  for (int i = 0; i < 8; ++i) n.push_back(std::make_unique<Node>(s, sim::indexed("n", i)));
  for (int i = 0; i < 8; ++i) {
    c.push_back(std::make_unique<sim::Channel<int>>(s, sim::indexed("c", i), 1, 1));
    c.back()->connect(n[i]->out, n[(i + 1) % 8]->in);
  }
  c[0]->preload(0);  // one token
  s.run(80);
  for (auto& m : n) EXPECT_EQ(m->busyCycles(), 10u);
  EXPECT_EQ(s.stats().get("c[3].words"), 10u);
  EXPECT_EQ(s.evaluations(), 8u + 79u);  // one module per cycle after the first
}

// --- statistics export --------------------------------------------------------------------------

TEST(Stats, JsonAndCsvExport) {
  MemSystem m;
  auto& h = m.r.histogram("lat", 0, 200, 4);
  m.r.counter("requests").add(3);
  h.add(150);
  h.add(10);
  h.add(250);
  m.s.run(1000);
  auto st = m.s.stats();
  auto j = st.toJson();
  EXPECT_EQ(j["counters"]["top.cpu.busy"].get<std::uint64_t>(), st.get("top.cpu.busy"));
  EXPECT_EQ(j["counters"]["top.cpu.requests"].get<std::uint64_t>(), 3u);
  EXPECT_EQ(j["counters"]["top.req.words"].get<std::uint64_t>(), 5u);
  EXPECT_EQ(j["counters"]["kernel.cycles"].get<std::uint64_t>(), 1000u);
  EXPECT_GT(j["values"]["kernel.wall_seconds"].get<double>(), 0.0);
  EXPECT_GT(j["values"]["kernel.cycles_per_second"].get<double>(), 0.0);
  auto hj = j["histograms"]["top.cpu.lat"];
  EXPECT_EQ(hj["bins"], nlohmann::json::array({1, 0, 0, 1}));
  EXPECT_EQ(hj["overflow"].get<int>(), 1);
  EXPECT_EQ(hj["count"].get<int>(), 3);
  EXPECT_DOUBLE_EQ(hj["max"].get<double>(), 250.0);
  // CSV: same counters, one per line.
  std::istringstream csv(st.toCsv());
  std::string line;
  std::getline(csv, line);
  EXPECT_EQ(line, "name,value");
  std::map<std::string, std::string> rows;
  while (std::getline(csv, line)) rows[line.substr(0, line.rfind(','))] = line.substr(line.rfind(',') + 1);
  EXPECT_EQ(rows.at("top.cpu.busy"), std::to_string(st.get("top.cpu.busy")));
  EXPECT_EQ(rows.at("top.mem.stall"), "0");
  EXPECT_EQ(rows.at("top.cpu.lat.bin[3]"), "1");
  EXPECT_EQ(rows.at("kernel.cycles"), "1000");
}

// --- Threads (setPartitions) -------------------------------------------------------------------

namespace {
struct Producer : sim::Module {
  sim::Out<int> out{*this, "out"};
  sim::Register<int> level{*this, "level", 0};
  int sent = 0;
  bool overrun = false;  // push without asking (a model error)
  using Module::Module;
  void evaluate(Cycle now) override {
    if (overrun && now == 5) {  // two words in one cycle on a channel of width 1
      out.push(-1);
      out.push(-2);
    }
    if (out.canPush()) {
      out.push(sent++);
      level.write(sent);
      busy();
    } else {
      sleep("out_full");
    }
  }
};
struct Consumer : sim::Module {
  sim::In<int> in{*this, "in"};
  long sum = 0;
  using Module::Module;
  void evaluate(Cycle now) override {
    if (now % 3 == 0 || !in.canPop()) return in.canPop() ? stall("slow") : sleep();
    sum += in.pop();
    busy();
  }
};
// A producer feeding a consumer through a FIFO of two words, under one hierarchy node.
struct Pipe {
  sim::Simulator s;
  sim::Module top{s, "top"};
  Producer p{top, "p"};
  Consumer c{top, "c"};
  sim::Fifo<int> f{top, "f", 2};
  Pipe() { f.connect(p.out, c.in); }
};
}  // namespace

TEST(Threads, ProducerAndConsumerOnTwoThreadsAgreeWithOne) {
  auto runIt = [](unsigned parts) {
    Pipe pipe;
    auto& [s, top, p, c, f] = pipe;
    s.setPartitions(parts, [&](const sim::Module& m) { return parts > 1 && &m == &c ? 1u : 0u; });
    s.run(500);
    return std::make_tuple(c.sum, p.sent, s.stats().counters().at("top.p.stall.out_full").value(),
                           s.stats().counters().at("top.c.stall.slow").value(), s.evaluations(), f.maxOccupancy());
  };
  const auto one = runIt(1);
  EXPECT_GT(std::get<0>(one), 0);
  EXPECT_GT(std::get<2>(one), 0u);  // back-pressure across the partitions
  EXPECT_EQ(runIt(2), one);
}

TEST(Threads, RegisterWatchedFromAnotherPartitionIsAModelError) {
  struct Watcher : sim::Module {
    using Module::Module;
    void evaluate(Cycle) override { sleep(); }
  };
  Pipe pipe;
  auto& [s, top, p, c, f] = pipe;
  Watcher w(top, "w");
  p.level.watch(w);
  s.setPartitions(2, [&](const sim::Module& m) { return &m == &w ? 1u : 0u; });
  try {
    s.run(50);
    FAIL() << "no error";
  } catch (const sim::ModelError& e) {
    EXPECT_NE(std::string(e.what()).find("top.p.level"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("another partition"), std::string::npos) << e.what();
  }
}

TEST(Threads, AnErrorOnAWorkerThreadReachesTheCaller) {
  Pipe pipe;
  auto& [s, top, p, c, f] = pipe;
  p.overrun = true;
  s.setPartitions(2, [&](const sim::Module& m) { return &m == &p ? 1u : 0u; });
  try {
    s.run(50);
    FAIL() << "no error";
  } catch (const sim::ModelError& e) {
    EXPECT_NE(std::string(e.what()).find("'top.p' pushed to channel 'top.f'"), std::string::npos) << e.what();
  }
  EXPECT_EQ(s.now(), 5u);  // stopped in the cycle of the error
}

TEST(Threads, PartitionOutOfRangeIsAModelError) {
  sim::Simulator s;
  Producer p(s, "p");
  Consumer c(s, "c");
  sim::Fifo<int> f(s, "f", 2);
  f.connect(p.out, c.in);
  s.setPartitions(2, [](const sim::Module&) { return 2u; });
  EXPECT_THROW(s.run(10), sim::ModelError);
}

// The module being evaluated is tracked per thread: a model error must not leave it set for the
// next simulator on the same thread.
TEST(Threads, AModelErrorLeavesNoModuleCurrent) {
  {
    sim::Simulator s;
    Producer p(s, "p");
    Consumer c(s, "c");
    sim::Fifo<int> f(s, "f", 2);
    f.connect(p.out, c.in);
    p.overrun = true;
    EXPECT_THROW(s.run(10), sim::ModelError);
    EXPECT_EQ(s.current(), nullptr);
  }
  sim::Simulator s;
  Producer p(s, "p");
  Consumer c(s, "c");
  sim::Fifo<int> f(s, "f", 2);
  f.connect(p.out, c.in);
  EXPECT_NO_THROW(f.preload(1));
  EXPECT_NO_THROW(s.setPartitions(1, nullptr));
}
