// Structural properties of the array model: a flipped bit is always caught by the bit-exact
// check (and a clean run never is), every channel stays inside one PE except the ring links
// between neighbours, and the results do not depend on the kernel's evaluation order or on
// sleeping/skipping.
#include <map>
#include <regex>
#include <set>

#include <gtest/gtest.h>

#include "host/util/error.h"
#include "host/driver/program.h"
#include "host/scene/arch.h"
#include "rtl_model/skew.h"
#include "rtl_model/termination.h"
#include "tests/rtl_model/rtl_test_util.h"

namespace ercube {
namespace {

using rtl::FaultSpec;

Scene smallScene(const std::string& family, int view, const std::string& method, int pes) {
  for (const auto& s : rtltest::scenes())
    if (s.name == family) return rtltest::makeScene(s, view, method, pes);
  throw std::runtime_error("no scene family " + family);
}

// --- fault injection ------------------------------------------------------------------------

struct FaultCase {
  std::string family;
  int view;
  std::string method;
  int pes;
};

class FaultInjection : public ::testing::TestWithParam<FaultCase> {};

TEST_P(FaultInjection, DetectedAndCleanRunIsExact) {
  const FaultCase& c = GetParam();
  const Scene scene = smallScene(c.family, c.view, c.method, c.pes);
  const auto clean = simulateScene(scene, SimOptions{});
  ASSERT_TRUE(clean->bit_exact) << clean->first_difference;
  ASSERT_TRUE(clean->run.fault.empty());
  ASSERT_FALSE(clean->report.contains("fault_injected"));
  const sim::Cycle cycles = clean->run.cycles_render;  // a fault's cycle counts from the first fetch

  // Anywhere, from cycle 0; then from mid-run on one PE; then late on another.
  std::vector<FaultSpec> faults;
  for (auto where : {FaultSpec::Where::Link, FaultSpec::Where::Buffer}) {
    faults.push_back({where, 0, -1});
    faults.push_back({where, cycles / 2, 1 % c.pes});
    faults.push_back({where, cycles / 4, c.pes - 1});
  }
  for (const FaultSpec& f : faults) {
    SCOPED_TRACE(testing::Message() << (f.where == FaultSpec::Where::Link ? "link" : "buffer") << "@" << f.cycle << ":"
                                    << f.pe);
    SimOptions o;
    o.fault = f;
    const auto s = simulateScene(scene, o);
    ASSERT_FALSE(s->run.fault.empty()) << "the fault never struck";
    EXPECT_NE(s->run.fault.find(f.where == FaultSpec::Where::Link ? "link:" : "buffer:"), std::string::npos)
        << s->run.fault;
    if (f.pe >= 0) {
      EXPECT_NE(s->run.fault.find(fmt::format("pe[{}]", f.pe)), std::string::npos) << s->run.fault;
    }
    EXPECT_FALSE(s->bit_exact) << s->run.fault;
    EXPECT_GE(s->differing_rays, 1);
    EXPECT_FALSE(s->first_difference.empty());
    EXPECT_EQ(s->report["bit_exact"], false);
    EXPECT_EQ(s->report["fault_injected"], s->run.fault);
    // A flipped bit changes the checksum (the baseplane) but not the work done.
    EXPECT_NE(s->report["baseplane_checksum"], clean->report["baseplane_checksum"]);
    EXPECT_EQ(s->report["samples"], clean->report["samples"]);
  }
}

// Link faults strike ray states travelling between PEs, so every case has P >= 2.
INSTANTIATE_TEST_SUITE_P(Scenes, FaultInjection,
                         ::testing::Values(FaultCase{"fig6near", 4, "er", 4}, FaultCase{"fig6far", 1, "under", 3},
                                           FaultCase{"fig7checker", 2, "over", 2},
                                           FaultCase{"fig7neuron", 5, "er-f2b", 7}),
                         [](const auto& info) { return fmt::format("{}_{}", info.param.family, info.index); });

TEST(FaultInjection, AfterTheEndNeverStrikes) {
  const Scene scene = smallScene("fig6near", 4, "er", 4);
  SimOptions o;
  o.fault = FaultSpec{FaultSpec::Where::Buffer, 1u << 30, -1};
  const auto s = simulateScene(scene, o);
  EXPECT_TRUE(s->run.fault.empty());
  EXPECT_TRUE(s->bit_exact);
}

TEST(FaultInjection, MissingPeIsAnError) {
  const Scene scene = smallScene("fig6near", 4, "er", 4);
  SimOptions o;
  o.fault = FaultSpec{FaultSpec::Where::Link, 0, 4};
  EXPECT_THROW(simulateScene(scene, o), Error);
}

// --- the link-only rule ----------------------------------------------------------------------

// The PE a module belongs to: the index k of its "array.pe[k]" ancestor, or -1.
// The PE a path names: k of its leading "array.pe[k]", or -1.
int peOfPath(const std::string& path) {
  static const std::regex re(R"(array\.pe\[(\d+)\](\..*)?)");
  std::smatch match;
  return std::regex_match(path, match, re) ? std::stoi(match[1]) : -1;
}

int peOf(const sim::Module* m) {
  static const std::regex re(R"(array\.pe\[(\d+)\])");
  for (; m; m = m->parent()) {
    std::smatch match;
    if (std::regex_match(m->path(), match, re)) return std::stoi(match[1]);
  }
  return -1;
}

struct Programmed {
  std::unique_ptr<RenderOutcome> render;
  rtl::Program program;
  rtl::ArchParams arch;
};

Programmed programmed(const Scene& scene) {
  Programmed p;
  p.render = renderScene(scene, false);
  p.program = arrayProgram(p.render->frame);
  p.arch = archParams(scene);
  return p;
}

std::unique_ptr<rtl::Array> makeArray(const Programmed& p) {
  const Volume& v = p.render->volume;
  return std::make_unique<rtl::Array>(p.program, p.arch,
                                      rtl::skewVolume(v.voxels, v.size.x, v.size.y, v.size.z, p.arch.pes));
}

class LinkOnly : public ::testing::TestWithParam<int> {};

TEST_P(LinkOnly, EveryChannelStaysInOnePeExceptTheRing) {
  const int P = GetParam();
  const Programmed p = programmed(smallScene("fig6near", 4, "er", P));
  auto array = makeArray(p);
  sim::Simulator& sim = array->simulator();
  sim.elaborate();

  // Every evaluating module lives inside a PE.
  // Every evaluating module lives inside a PE, or is a kind of stages each of which does (a
  // thread group's Classify or Shade: rtl_model/sample_stages.h).
  for (const sim::Module* m : sim.modules()) {
    if (m->path() == "array") continue;
    if (const auto* kind = dynamic_cast<const sim::KindBase*>(m)) {
      for (sim::KindBase::Index i = 0; i < kind->size(); ++i)
        EXPECT_GE(peOfPath(kind->instancePath(i)), 0) << kind->instancePath(i);
      continue;
    }
    EXPECT_GE(peOf(m), 0) << m->path();
  }

  int ring = 0, sidebands = 0;
  std::map<int, int> local;  // PE -> channels inside it
  std::set<std::pair<int, int>> rightLinks, leftLinks;
  ASSERT_FALSE(sim.channels().empty());
  for (const auto* ch : sim.channels()) {
    ASSERT_NE(ch->writerPort(), nullptr) << ch->path();
    ASSERT_NE(ch->readerPort(), nullptr) << ch->path();
    const sim::Module& w = ch->writerPort()->owner();
    const sim::Module& r = ch->readerPort()->owner();
    const int a = peOf(&w), b = peOf(&r);
    ASSERT_GE(a, 0) << ch->path();
    ASSERT_GE(b, 0) << ch->path();
    const bool isRing = ch->path().ends_with(".link_right") || ch->path().ends_with(".link_left");
    // The links' slice-progress sidebands (rtl_model/progress.h): a stage's slice to the
    // neighbour on the named side, gradient to fetch and interp to gradient.
    const bool right = ch->path().ends_with("_progress_right"), left = ch->path().ends_with("_progress_left");
    if (right || left) {
      ++sidebands;
      EXPECT_EQ(b, rtl::floorMod(a + (right ? 1 : -1), P)) << ch->path();
      const bool fromGradient = w.name() == "gradient" && r.name() == "fetch";
      const bool fromInterp = w.name() == "interp" && r.name() == "gradient";
      EXPECT_TRUE(fromGradient || fromInterp) << ch->path() << " connects " << w.path() << " to " << r.path();
      continue;
    }
    if (!isRing) {
      EXPECT_EQ(a, b) << ch->path() << " connects " << w.path() << " to " << r.path();
      ++local[a];
      continue;
    }
    ++ring;
    // Ring channels: link to link, and to the neighbour on the named side only.
    EXPECT_EQ(w.name(), "link") << ch->path();
    EXPECT_EQ(r.name(), "link") << ch->path();
    const std::string wp = ch->writerPort()->path(), rp = ch->readerPort()->path();
    if (wp.ends_with(".right_out")) {
      EXPECT_TRUE(rp.ends_with(".left_in")) << ch->path();
      EXPECT_EQ(b, rtl::floorMod(a + 1, P)) << ch->path();
      rightLinks.insert({a, b});
    } else {
      EXPECT_TRUE(wp.ends_with(".left_out")) << ch->path() << ": " << wp;
      EXPECT_TRUE(rp.ends_with(".right_in")) << ch->path();
      EXPECT_EQ(b, rtl::floorMod(a - 1, P)) << ch->path();
      leftLinks.insert({a, b});
    }
  }
  // A lane's channels each join two stages of one PE.
  ASSERT_FALSE(sim.lanes().empty());
  auto peOfEnd = [](const sim::detail::LaneEnd& e) {
    return e.kind ? peOfPath(e.kind->instancePath(e.instance)) : peOf(e.module);
  };
  for (const sim::detail::LaneBase* lane : sim.lanes())
    for (size_t k = 0; k < lane->size(); ++k) {
      const int a = peOfEnd(lane->writerEnd(k)), b = peOfEnd(lane->readerEnd(k));
      EXPECT_GE(a, 0) << lane->path(k);
      EXPECT_EQ(a, b) << lane->path(k);
      EXPECT_EQ(peOfPath(lane->path(k)), a) << lane->path(k) << " is named after another PE";
      ++local[a];
    }
  EXPECT_EQ(ring, 2 * P);
  EXPECT_EQ(sidebands, 4 * P);
  EXPECT_EQ(int(rightLinks.size()), P);
  EXPECT_EQ(int(leftLinks.size()), P);
  // Every PE has the same internal wiring.
  ASSERT_EQ(int(local.size()), P);
  for (const auto& [pe, n] : local) EXPECT_EQ(n, local.begin()->second) << "pe[" << pe << "]";
}

INSTANTIATE_TEST_SUITE_P(Pes, LinkOnly, ::testing::Values(1, 2, 3, 7, 16));

// --- order independence -------------------------------------------------------------------------

struct Outcome {
  sim::Cycle cycles;
  std::string checksum;
  std::map<std::string, uint64_t> counters;  // all but the kernel's own bookkeeping
};

Outcome runWith(const Programmed& p, std::optional<uint64_t> seed, bool skipping) {
  auto array = makeArray(p);
  if (seed) array->simulator().setEvaluationOrderSeed(*seed);
  array->simulator().setSkipping(skipping);
  const rtl::ArrayResult r = array->run();
  Outcome o{r.cycles, baseplaneChecksum(r.baseplane), {}};
  for (const auto& [name, c] : r.stats.counters())
    if (name.rfind("kernel.", 0) != 0) o.counters[name] = c.value();
  return o;
}

class OrderIndependence : public ::testing::TestWithParam<std::tuple<std::string, int>> {
 protected:
  void check();
};

// Every counter, buffer reads included (a stage counts an operand's read once, when it issues,
// not each time it looks for a missing one), must agree with skipping on and off.
TEST_P(OrderIndependence, SeedsAndSkippingGiveIdenticalRuns) { check(); }

void OrderIndependence::check() {
  const auto [method, pes] = GetParam();
  const Programmed p = programmed(smallScene("fig7checker", 1, method, pes));
  const Outcome ref = runWith(p, std::nullopt, true);
  EXPECT_GT(ref.counters.size(), 100u);
  struct Variant {
    std::optional<uint64_t> seed;
    bool skipping;
  };
  for (const Variant& v :
       {Variant{1, true}, Variant{2, true}, Variant{0xC0FFEE, true}, Variant{std::nullopt, false}, Variant{7, false}}) {
    SCOPED_TRACE(testing::Message() << "seed " << (v.seed ? std::to_string(*v.seed) : "none") << ", skipping "
                                    << v.skipping);
    const Outcome o = runWith(p, v.seed, v.skipping);
    EXPECT_EQ(o.cycles, ref.cycles);
    EXPECT_EQ(o.checksum, ref.checksum);
    ASSERT_EQ(o.counters.size(), ref.counters.size());
    int shown = 0;
    for (const auto& [name, value] : ref.counters) {
      const auto it = o.counters.find(name);
      ASSERT_NE(it, o.counters.end()) << name;
      if (it->second != value && shown++ < 40) ADD_FAILURE() << name << ": " << it->second << " != " << value;
    }
  }
}

INSTANTIATE_TEST_SUITE_P(Methods, OrderIndependence,
                         ::testing::Values(std::make_tuple("er", 5), std::make_tuple("er-f2b", 3),
                                           std::make_tuple("over", 2), std::make_tuple("under", 1),
                                           // the termination table: Composite writes, Interp reads
                                           std::make_tuple("er-f2b-et", 4)),
                         [](const auto& info) {
                           std::string m = std::get<0>(info.param);
                           for (char& c : m)
                             if (c == '-') c = '_';
                           return fmt::format("{}_P{}", m, std::get<1>(info.param));
                         });

}  // namespace
}  // namespace ercube

namespace ercube {
namespace {

// The termination table between Interp (reads) and Composite (writes) in one PE: what Composite
// writes in a cycle Interp sees from the next one, whichever of the two the kernel evaluates
// first; a ray with a sample in the pipeline is not passed over until Composite has composited
// it; a ray outside its level's lattice has no bits.
TEST(TerminationTable, WritesAreSeenTheNextCycleAndCountsHoldPassOversBack) {
  rtl::Program p;
  p.order = rtl::Order::FrontToBack;
  p.opaque_code = 1;
  p.nu = p.nv = p.ns = 4;
  p.slice_has_samples.assign(4, false);
  rtl::LevelRegs level;
  level.m_lo = level.n_lo = 0;
  level.m_hi = level.n_hi = 3;
  p.levels.push_back(level);
  const rtl::Control control(p, 2);
  rtl::TerminationMarks t(control);
  EXPECT_FALSE(t.passable(0, 1, 2, 10));
  t.setOpaque(0, 1, 2, 10);
  EXPECT_FALSE(t.passable(0, 1, 2, 10));  // written this cycle
  EXPECT_TRUE(t.passable(0, 1, 2, 11));
  EXPECT_FALSE(t.passable(0, 2, 1, 11));  // another ray
  t.issued(0, 1, 2);
  t.issued(0, 1, 2);
  EXPECT_FALSE(t.passable(0, 1, 2, 12));
  t.composited(0, 1, 2, 13);
  EXPECT_FALSE(t.passable(0, 1, 2, 14));  // one still in the pipeline
  t.composited(0, 1, 2, 15);
  EXPECT_FALSE(t.passable(0, 1, 2, 15));  // its last left this cycle
  EXPECT_TRUE(t.passable(0, 1, 2, 16));
  t.setOpaque(0, 7, 7, 16);  // outside the lattice: ignored
  EXPECT_FALSE(t.passable(0, 7, 7, 17));
}

}  // namespace
}  // namespace ercube
