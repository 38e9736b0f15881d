// A randomised model: 50 modules on a ring plus random chords of channels and FIFOs with random
// latencies, widths and depths, registers read across modules, data-dependent routing and
// compute delays, sleeping and back-pressure. Every evaluation order (shuffled each cycle) and the
// forced cycle-by-cycle mode must give identical cycle counts, statistics and values.
#include <gtest/gtest.h>

#include <map>
#include <memory>
#include <random>
#include <set>
#include <string>
#include <vector>

#include "sim/kernel.h"

using sim::Cycle;

namespace {

std::uint64_t mix(std::uint64_t x) {
  x ^= x >> 33;
  x *= 0xff51afd7ed558ccdULL;
  x ^= x >> 33;
  x *= 0xc4ceb9fe1a85ec53ULL;
  x ^= x >> 33;
  return x;
}

struct Node : sim::Module {
  std::vector<std::unique_ptr<sim::In<std::uint32_t>>> ins;
  std::vector<std::unique_ptr<sim::Out<std::uint32_t>>> outs;
  sim::Register<std::uint64_t> acc;
  const sim::Register<std::uint64_t>* peer = nullptr;  // another node's accumulator
  bool hasPending = false;
  std::uint32_t pending = 0;
  std::size_t pendingOut = 0, rr = 0;
  Cycle readyAt = 0;
  std::uint64_t received = 0;
  sim::Counter* routed = nullptr;
  sim::Histogram* values = nullptr;
  int stallId = 0;

  Node(sim::Module& parent, std::string name) : Module(parent, std::move(name)), acc(*this, "acc", 0) {
    routed = &counter("routed");
    values = &histogram("value", 0, 1 << 16, 8);
    stallId = stallCause("out_full");
  }

  void evaluate(Cycle now) override {
    if (now < readyAt) return sleepUntil(readyAt);  // computing: idle until done
    if (hasPending) {
      // Preferred output first, else the next one with room (state-dependent, not time-dependent).
      std::size_t o = 0;
      while (o < outs.size() && !outs[(pendingOut + o) % outs.size()]->canPush()) ++o;
      if (o == outs.size()) return sleepStalled(stallId);  // back-pressure on every output
      outs[(pendingOut + o) % outs.size()]->push(pending);
      hasPending = false;
      ++*routed;
      busy();
    }
    for (std::size_t k = 0; k < ins.size(); ++k) {
      std::size_t i = (rr + k) % ins.size();
      if (!ins[i]->canPop()) continue;
      std::uint32_t v = ins[i]->pop();
      ++received;
      rr = i + 1;
      // Data-dependent: the value, our own and a neighbour's register decide route and delay.
      std::uint64_t h = mix(v ^ (acc.read() << 1) ^ (peer->read() << 7));
      acc.write(acc.read() + (h & 0xffff));
      values->add(double(h & 0xffff));
      pending = std::uint32_t(h);
      pendingOut = (h >> 20) % outs.size();
      hasPending = true;
      std::uint64_t delay = (h >> 40) % 4 == 0 ? (h >> 44) % 9 : 0;  // sometimes a long compute
      readyAt = now + 1 + delay;
      busy();
      break;
    }
    if (!hasPending) {
      bool any = false;
      for (auto& in : ins) any = any || in->canPop();
      if (!any) sleep();  // nothing to do until a word arrives
    } else if (readyAt > now + 1) {
      sleepUntil(readyAt);
    }
  }
};

struct Model {
  sim::Simulator s;
  sim::Module top{s, "net"};
  std::vector<std::unique_ptr<Node>> nodes;
  std::vector<std::unique_ptr<sim::Channel<std::uint32_t>>> links;

  explicit Model(std::uint64_t topologySeed, int n = 50) {
    std::mt19937_64 rng(topologySeed);
    for (int i = 0; i < n; ++i) nodes.push_back(std::make_unique<Node>(top, sim::indexed("node", i)));
    auto link = [&](int a, int b) {
      auto& from = nodes[a];
      auto& to = nodes[b];
      from->outs.push_back(std::make_unique<sim::Out<std::uint32_t>>(*from, sim::indexed("out", from->outs.size())));
      to->ins.push_back(std::make_unique<sim::In<std::uint32_t>>(*to, sim::indexed("in", to->ins.size())));
      std::string name = sim::indexed("link", links.size());
      if (rng() % 2) {
        links.push_back(std::make_unique<sim::Fifo<std::uint32_t>>(top, name, 1 + rng() % 4, 1 + rng() % 2));
      } else {
        unsigned lat = 1 + unsigned(rng() % 12);
        links.push_back(std::make_unique<sim::Channel<std::uint32_t>>(top, name, lat, 1 + rng() % 2,
                                                                      rng() % 2 ? 0 : 1 + rng() % 3));
      }
      links.back()->connect(*from->outs.back(), *to->ins.back());
      if (rng() % 3 == 0) links.back()->preload(std::uint32_t(rng()));
    };
    for (int i = 0; i < n; ++i) link(i, (i + 1) % n);  // the ring
    for (int k = 0; k < n; ++k) {                      // random chords, some backwards
      int a = int(rng() % n), b = int(rng() % n);
      if (a != b) link(a, b);
    }
    for (int i = 0; i < n; ++i) nodes[i]->peer = &nodes[(i * 7 + 3) % n]->acc;
  }

  // Everything observable: statistics (without the kernel's own work counters) and values.
  std::map<std::string, std::uint64_t> result() {
    std::map<std::string, std::uint64_t> r;
    auto st = s.stats();
    for (const auto& [k, c] : st.counters())
      if (k != "kernel.evaluations" && k != "kernel.skipped_cycles") r[k] = c.value();
    for (const auto& [k, h] : st.histograms()) {
      r[k + ".count"] = h.count();
      for (std::size_t i = 0; i < h.bins().size(); ++i) r[k + ".bin" + std::to_string(i)] = h.bins()[i];
    }
    for (auto& nd : nodes) {
      r[nd->path() + "=acc"] = nd->acc.read();
      r[nd->path() + "=received"] = nd->received;
      r[nd->path() + "=pending"] = nd->hasPending ? nd->pending : 0;
    }
    for (auto& l : links) r[l->path() + "=occupancy"] = l->occupancy();
    return r;
  }
};

}  // namespace

TEST(RandomModel, IdenticalResultsInEveryOrderAndWithoutSkipping) {
  constexpr Cycle kCycles = 4000;
  for (std::uint64_t topo : {11u, 12u, 13u}) {
    Model ref(topo);
    ref.s.setSkipping(false);  // the reference: every module, every cycle, in construction order
    ref.s.run(kCycles);
    auto expect = ref.result();
    std::uint64_t words = 0, stalls = 0;
    for (auto& [k, v] : expect) {
      if (k.ends_with(".words")) words += v;
      if (k.ends_with(".stall.out_full")) stalls += v;
    }
    // The model must actually do something (not deadlock at once) and see back-pressure.
    EXPECT_GT(words, 5000u) << "topology " << topo;
    EXPECT_GT(stalls, 0u) << "topology " << topo;
    EXPECT_EQ(expect.at("kernel.cycles"), kCycles);

    for (std::uint64_t seed : {0u, 1u, 2u, 3u, 4u, 5u}) {
      for (bool skipping : {true, false}) {
        Model m(topo);
        m.s.setSkipping(skipping);
        if (seed) m.s.setEvaluationOrderSeed(seed * 1000 + topo);
        m.s.run(kCycles / 2);
        m.s.run(kCycles / 2);  // two runs = one run
        auto got = m.result();
        ASSERT_EQ(got.size(), expect.size());
        for (auto& [k, v] : expect)
          ASSERT_EQ(got.at(k), v) << k << " differs: topology " << topo << " seed " << seed << " skipping " << skipping;
        if (skipping) {
          EXPECT_LT(m.s.evaluations(), ref.s.evaluations()) << "sleeping saved nothing";
        }
      }
    }
  }
}

// The same check must be able to fail: a model that breaks the two-phase rule (communicating
// through a plain member variable instead of a register) depends on evaluation order.
TEST(RandomModel, OrderDependenceIsDetectable) {
  struct Leaky : sim::Module {
    Leaky* other = nullptr;
    std::uint64_t v = 1;
    using Module::Module;
    void evaluate(Cycle) override { v = v * 3 + other->v; }
  };
  std::set<std::uint64_t> outcomes;
  for (std::uint64_t seed = 1; seed <= 8; ++seed) {
    sim::Simulator s;
    Leaky a(s, "a"), b(s, "b");
    a.other = &b;
    b.other = &a;
    s.setEvaluationOrderSeed(seed);
    s.run(20);
    outcomes.insert(a.v);
  }
  EXPECT_GT(outcomes.size(), 1u);
}

// Threads: the same model split into partitions, each on its own thread, must give exactly the
// single-threaded results, work counters included: contiguous blocks of nodes (few channels
// between partitions, as the array's PE groups) and a scatter (most channels cross).
TEST(RandomModel, IdenticalResultsOnEveryPartitioning) {
  constexpr Cycle kCycles = 3000;
  for (std::uint64_t topo : {11u, 13u}) {
    Model ref(topo);
    ref.s.run(kCycles);
    auto expect = ref.result();
    const std::uint64_t evaluations = ref.s.evaluations();
    for (unsigned parts : {2u, 3u, 7u})
      for (bool scatter : {false, true}) {
        Model m(topo);
        const unsigned n = unsigned(m.nodes.size());
        m.s.setPartitions(parts, [&](const sim::Module& mod) -> unsigned {
          for (unsigned i = 0; i < n; ++i)
            if (&mod == m.nodes[i].get()) return scatter ? (i * 7) % parts : i * parts / n;
          return 0;  // the hierarchy node
        });
        m.s.run(kCycles / 3);
        m.s.run(kCycles - kCycles / 3);  // two runs = one run, across the barriers too
        auto got = m.result();
        ASSERT_EQ(got.size(), expect.size());
        for (auto& [k, v] : expect)
          ASSERT_EQ(got.at(k), v) << k << " differs: topology " << topo << ", " << parts << " partitions"
                                  << (scatter ? " (scattered)" : "");
        EXPECT_EQ(m.s.evaluations(), evaluations) << parts << " partitions";
        EXPECT_EQ(m.s.partitions(), parts);
      }
  }
}
