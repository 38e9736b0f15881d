// A randomised model: 50 modules on a ring plus random chords of channels and FIFOs with random
// latencies, widths and depths, registers read across modules, data-dependent routing and
// compute delays, sleeping and back-pressure. Every evaluation order (shuffled each cycle) and the
// forced cycle-by-cycle mode must give identical cycle counts, statistics and values.
#include <gtest/gtest.h>

#include <map>
#include <memory>
#include <random>
#include <set>
#include <tuple>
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

// Every counter (without the kernel's own work counters) and every histogram's bins, by name.
std::map<std::string, std::uint64_t> observableStats(const sim::Stats& st) {
  std::map<std::string, std::uint64_t> r;
  for (const auto& [k, c] : st.counters())
    if (k != "kernel.evaluations" && k != "kernel.skipped_cycles") r[k] = c.value();
  for (const auto& [k, h] : st.histograms()) {
    r[k + ".count"] = h.count();
    for (std::size_t i = 0; i < h.bins().size(); ++i) r[k + ".bin" + std::to_string(i)] = h.bins()[i];
  }
  return r;
}

// One channel of the random topology.
struct LinkSpec {
  int from, to;
  unsigned latency, width;
  std::size_t capacity;  // 0: the default, (latency + 1) * width
  bool fifo;
  bool preloaded;
  std::uint32_t preload;
};

// The ring, random chords (some backwards) and every link's latency, width and capacity.
std::vector<LinkSpec> randomTopology(std::uint64_t seed, int n) {
  std::mt19937_64 rng(seed);
  std::vector<LinkSpec> links;
  auto link = [&](int a, int b) {
    LinkSpec l{a, b, 1, 1, 0, rng() % 2 != 0, false, 0};
    if (l.fifo) {
      l.capacity = 1 + rng() % 4;
      l.width = unsigned(1 + rng() % 2);
    } else {
      l.latency = 1 + unsigned(rng() % 12);
      l.width = unsigned(1 + rng() % 2);
      l.capacity = rng() % 2 ? 0 : 1 + rng() % 3;
    }
    if (rng() % 3 == 0) {
      l.preloaded = true;
      l.preload = std::uint32_t(rng());
    }
    links.push_back(l);
  };
  for (int i = 0; i < n; ++i) link(i, (i + 1) % n);
  for (int k = 0; k < n; ++k) {
    int a = int(rng() % n), b = int(rng() % n);
    if (a != b) link(a, b);
  }
  return links;
}

struct Model {
  sim::Simulator s;
  sim::Module top{s, "net"};
  std::vector<std::unique_ptr<Node>> nodes;
  std::vector<std::unique_ptr<sim::Channel<std::uint32_t>>> links;

  explicit Model(std::uint64_t topologySeed, int n = 50) {
    for (int i = 0; i < n; ++i) nodes.push_back(std::make_unique<Node>(top, sim::indexed("node", i)));
    for (const LinkSpec& l : randomTopology(topologySeed, n)) {
      auto& from = nodes[std::size_t(l.from)];
      auto& to = nodes[std::size_t(l.to)];
      from->outs.push_back(std::make_unique<sim::Out<std::uint32_t>>(*from, sim::indexed("out", from->outs.size())));
      to->ins.push_back(std::make_unique<sim::In<std::uint32_t>>(*to, sim::indexed("in", to->ins.size())));
      std::string name = sim::indexed("link", links.size());
      if (l.fifo)
        links.push_back(std::make_unique<sim::Fifo<std::uint32_t>>(top, name, l.capacity, l.width));
      else
        links.push_back(std::make_unique<sim::Channel<std::uint32_t>>(top, name, l.latency, l.width, l.capacity));
      links.back()->connect(*from->outs.back(), *to->ins.back());
      if (l.preloaded) links.back()->preload(l.preload);
    }
    for (int i = 0; i < n; ++i) nodes[i]->peer = &nodes[(i * 7 + 3) % n]->acc;
  }

  // Everything observable: statistics (without the kernel's own work counters) and values.
  std::map<std::string, std::uint64_t> result() {
    std::map<std::string, std::uint64_t> r = observableStats(s.stats());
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

// ------------------------------------------------------------------------ Kinds and lanes --
// The same model in the other style (sim/kind.h): the 50 nodes as one kind, the links as lanes
// (one lane for each latency, width and capacity). Its statistics, values, evaluation count and
// skipped cycles must be the modules' exactly.
namespace {

struct NodeKind : sim::Kind<NodeKind> {
  struct End {
    sim::Lane<std::uint32_t>* lane;
    std::size_t k;
  };
  std::vector<std::vector<End>> ins, outs;
  // acc is a register: a read sees the value as of the start of the cycle.
  std::vector<std::uint64_t> acc, accBefore;
  std::vector<Cycle> accWritten;
  std::vector<std::size_t> peer;
  std::vector<std::uint8_t> hasPending;
  std::vector<std::uint32_t> pending;
  std::vector<std::size_t> pendingOut, rr;
  std::vector<Cycle> readyAt;
  std::vector<std::uint64_t> received;
  std::vector<sim::Counter*> routed;
  std::vector<sim::Histogram*> values;
  int stallId = 0;

  static std::vector<std::string> paths(const sim::Module& parent, int n) {
    std::vector<std::string> p;
    for (int i = 0; i < n; ++i) p.push_back(parent.path() + "." + sim::indexed("node", std::size_t(i)));
    return p;
  }
  NodeKind(sim::Module& parent, int n)
      : Kind(parent, "nodes", paths(parent, n)), ins(std::size_t(n)), outs(std::size_t(n)), acc(std::size_t(n)),
        accBefore(std::size_t(n)), accWritten(std::size_t(n), sim::kNever), peer(std::size_t(n)),
        hasPending(std::size_t(n)), pending(std::size_t(n)), pendingOut(std::size_t(n)), rr(std::size_t(n)),
        readyAt(std::size_t(n)), received(std::size_t(n)) {
    for (Index i = 0; i < Index(n); ++i) {
      routed.push_back(&counter(i, "routed"));
      values.push_back(&histogram(i, "value", 0, 1 << 16, 8));
    }
    stallId = stallCauseForAll("out_full");
  }
  std::uint64_t accRead(std::size_t i, Cycle now) const { return accWritten[i] == now ? accBefore[i] : acc[i]; }
  void accWrite(std::size_t i, Cycle now, std::uint64_t v) {
    if (accWritten[i] != now) accBefore[i] = acc[i], accWritten[i] = now;
    acc[i] = v;
  }

  // Node::evaluate, for instance i.
  void step(Index i, Cycle now) {
    if (now < readyAt[i]) return sleepUntil(i, readyAt[i]);
    std::vector<End>& out = outs[i];
    std::vector<End>& in = ins[i];
    if (hasPending[i]) {
      std::size_t o = 0;
      while (o < out.size() &&
             !out[(pendingOut[i] + o) % out.size()].lane->canPush(out[(pendingOut[i] + o) % out.size()].k))
        ++o;
      if (o == out.size()) return sleepStalled(i, stallId);
      const End& e = out[(pendingOut[i] + o) % out.size()];
      e.lane->push(e.k, pending[i]);
      hasPending[i] = 0;
      ++*routed[i];
      busy(i);
    }
    for (std::size_t k = 0; k < in.size(); ++k) {
      std::size_t j = (rr[i] + k) % in.size();
      if (!in[j].lane->canPop(in[j].k)) continue;
      std::uint32_t v = in[j].lane->pop(in[j].k);
      ++received[i];
      rr[i] = j + 1;
      std::uint64_t h = mix(v ^ (accRead(i, now) << 1) ^ (accRead(peer[i], now) << 7));
      accWrite(i, now, accRead(i, now) + (h & 0xffff));
      values[i]->add(double(h & 0xffff));
      pending[i] = std::uint32_t(h);
      pendingOut[i] = (h >> 20) % out.size();
      hasPending[i] = 1;
      std::uint64_t delay = (h >> 40) % 4 == 0 ? (h >> 44) % 9 : 0;
      readyAt[i] = now + 1 + delay;
      busy(i);
      break;
    }
    if (!hasPending[i]) {
      bool any = false;
      for (const End& e : in) any = any || e.lane->canPop(e.k);
      if (!any) sleep(i);
    } else if (readyAt[i] > now + 1) {
      sleepUntil(i, readyAt[i]);
    }
  }
};

struct KindModel {
  sim::Simulator s;
  sim::Module top{s, "net"};
  std::unique_ptr<NodeKind> nodes;
  std::vector<std::unique_ptr<sim::Lane<std::uint32_t>>> lanes;
  std::vector<std::string> linkPaths;
  std::vector<NodeKind::End> linkEnds;  // link index -> its lane channel

  explicit KindModel(std::uint64_t topologySeed, int n = 50) {
    nodes = std::make_unique<NodeKind>(top, n);
    const std::vector<LinkSpec> spec = randomTopology(topologySeed, n);
    // One lane for every (latency, width, capacity), its channels in link order.
    std::map<std::tuple<unsigned, unsigned, std::size_t>, std::vector<std::size_t>> groups;
    for (std::size_t l = 0; l < spec.size(); ++l) {
      const std::size_t cap = spec[l].capacity ? spec[l].capacity : (spec[l].latency + 1) * spec[l].width;
      groups[{spec[l].latency, spec[l].width, cap}].push_back(l);
      linkPaths.push_back(top.path() + "." + sim::indexed("link", l));
    }
    linkEnds.resize(spec.size());
    for (const auto& [key, members] : groups) {
      std::vector<std::string> names;
      for (std::size_t l : members) names.push_back(linkPaths[l]);
      const auto& [latency, width, cap] = key;
      lanes.push_back(std::make_unique<sim::Lane<std::uint32_t>>(s, names, latency, width, cap));
      for (std::size_t k = 0; k < members.size(); ++k) linkEnds[members[k]] = {lanes.back().get(), k};
    }
    // Wired in link order, so that each node's ports are in the modules' order.
    for (std::size_t l = 0; l < spec.size(); ++l) {
      const NodeKind::End& e = linkEnds[l];
      e.lane->connect(e.k, {*nodes, std::uint32_t(spec[l].from)}, {*nodes, std::uint32_t(spec[l].to)});
      nodes->outs[std::size_t(spec[l].from)].push_back(e);
      nodes->ins[std::size_t(spec[l].to)].push_back(e);
      if (spec[l].preloaded) e.lane->preload(e.k, spec[l].preload);
    }
    for (int i = 0; i < n; ++i) nodes->peer[std::size_t(i)] = std::size_t((i * 7 + 3) % n);
  }

  std::map<std::string, std::uint64_t> result() {
    std::map<std::string, std::uint64_t> r = observableStats(s.stats());
    for (std::size_t i = 0; i < nodes->size(); ++i) {
      const std::string& p = nodes->instancePath(sim::KindBase::Index(i));
      r[p + "=acc"] = nodes->acc[i];
      r[p + "=received"] = nodes->received[i];
      r[p + "=pending"] = nodes->hasPending[i] ? nodes->pending[i] : 0;
    }
    for (std::size_t l = 0; l < linkEnds.size(); ++l)
      r[linkPaths[l] + "=occupancy"] = linkEnds[l].lane->occupancy(linkEnds[l].k);
    return r;
  }
};

}  // namespace

TEST(RandomModel, KindsAndLanesGiveTheModulesResultsExactly) {
  constexpr Cycle kCycles = 4000;
  for (std::uint64_t topo : {11u, 12u, 13u}) {
    for (bool skipping : {true, false}) {
      Model ref(topo);
      ref.s.setSkipping(skipping);
      ref.s.run(kCycles);
      const auto expect = ref.result();
      KindModel m(topo);
      m.s.setSkipping(skipping);
      m.s.run(kCycles / 3);
      m.s.run(kCycles - kCycles / 3);  // two runs = one run
      const auto got = m.result();
      ASSERT_EQ(got.size(), expect.size()) << "topology " << topo;
      for (auto& [k, v] : expect) {
        ASSERT_TRUE(got.count(k)) << k << " missing: topology " << topo;
        ASSERT_EQ(got.at(k), v) << k << " differs: topology " << topo << " skipping " << skipping;
      }
      // The schedule's own work too: the kind evaluates an instance exactly where a module would be.
      EXPECT_EQ(m.s.evaluations(), ref.s.evaluations()) << "topology " << topo;
      EXPECT_EQ(m.s.skippedCycles(), ref.s.skippedCycles()) << "topology " << topo;
      EXPECT_EQ(m.s.stats().counters().at("kernel.modules").value(), 50u);
    }
  }
}

// The comparison above must be able to fail: the same kind model with one node reading its own
// accumulator instead of its peer's gives other results.
TEST(RandomModel, KindComparisonCanFail) {
  Model ref(11);
  ref.s.run(2000);
  KindModel same(11);
  same.s.run(2000);
  EXPECT_EQ(same.result(), ref.result());
  KindModel changed(11);
  changed.nodes->peer[5] = 5;
  changed.s.run(2000);
  EXPECT_NE(changed.result(), ref.result());
}
