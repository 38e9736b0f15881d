// Pipeline fill and drain, worked by hand and pinned to the cycle.
//
// The run: an N x N x N volume (N even), one level processed back to front (as under- or
// oversampling gives), every slice sampling ray (m, n) exactly at voxel (m, n) (origin 0, step 1:
// the parallel-projection limit, so every sample is known), on P = 1 or 2 PEs. Nothing is merged
// (one level), and rays never wait for their previous update: between two samples of a ray a
// whole slice's work lies.
//
// Stage timing, from rtl_model/pe.cpp and the stages (ML = arch.memory_latency, LL = link_latency,
// G, I, C, S = gradient, interp, classify, shade latencies). A word pushed in cycle c is seen in
// c + (channel latency):
//   fetch        one request per cycle in slice order, rows in order, this PE's columns of a row
//                (N/P of them); after each slice one end-of-slice marker, which takes an issue
//                slot too: a slice costs Q = N^2/P + 1 cycles. Voxel j of slice t (j-th of this
//                PE in fetch order) is requested in cycle t Q + j.
//   memory       answers after ML; the density reaches the own gradient stage 1 later, and a
//                neighbour's gradient stage ML + 3 + LL after the request: mem_to_link 1, the link
//                queues it and sends it the next cycle (+1), the ring LL, link_to_gradient 1.
//                (With P = 1 the neighbour is the PE itself: gradients read densities only from
//                the link.)
//   gradient     one record per cycle, in fetch order, once its six neighbours are in. Back to
//                front a voxel of slice t needs slice t+1 (the next processed), so slice t's
//                gradients follow slice t+1's fetch. The record reaches the own interp after G,
//                a neighbour's interp after G + 1 + LL + 1.
//   interp       one sample per cycle in row order, once its four corners are in; sample (m, n)
//                needs voxels (m, n), (m+1, n), (m, n+1), (m+1, n+1) (outside: zero, no wait).
//                After the level's last sample, one cycle for the end-of-level marker.
//   classify, shade, composite: the marker reaches composite I + C + S after interp sent it;
//                composite sends "done" to readout (1 cycle); the run ends after the cycle in
//                which the last readout has its "done" (cycles counts that cycle: + 1).
//
// The critical path: slice N-1 (processed last) needs no later slice, so its records are in
// before the interpolator gets to it; the interpolator runs slices N-2 and N-1 back to back, and
// slice N-2 starts when its first sample's last corner arrives, which is waiting on slice N-1's
// fetch.
//   P = 1: sample (0, 0) of slice N-2 needs record (1, 1), whose gradient needs voxel (1, 1) of
//          slice N-1, fetched in cycle (N-1) Q + N + 1. Record at interp:
//            E = (N-1) Q + N + 1 + (ML + LL + 3) + G.
//   P = 2: the first sample of PE 1 in slice N-2 is (1, 0); its corner (2, 1) is PE 0's, whose
//          gradient needs voxel (2, 1) of slice N-1 from PE 1, requested in (N-1) Q + N/2 + 1:
//            E = (N-1) Q + N/2 + 1 + (ML + LL + 3) + (G + LL + 2).
//          (PE 0 starts a cycle earlier but loses one to a late corner; both end together.)
//   Then 2 N^2 / P samples back to back (slices N-2 and N-1), the marker, the pipeline and the
//   readout:
//     cycles = E + 2 N^2 / P + I + C + S + 2.
//   Together, for P in {1, 2}:
//     cycles = (N-1)(N^2/P + 1) + N/P + 1 + 2 N^2/P + ML + P LL + G + I + C + S + 3 + 2 (P-1) + 2
//   N = 4, defaults (ML 4, LL 1, G 2, I 3, C 1, S 2): P = 1: 51 + 5 + 32 + 13 + 5 = 106;
//   P = 2: 27 + 3 + 16 + 14 + 7 = 67. The composite and merge latencies do not appear (no ray
//   waits on the composite loop, nothing is merged); each other latency counts once, the link
//   latency P times (P = 2: a density hop and a record hop).
//
// Valid while the fetch never waits on the slice buffers: fetch may run slice_lead = 2 slices
// ahead of the gradient's slice register, which reaches slice t-2 only when the gradient has
// finished slice t-3, i.e. after slice t-2's last density came in. With the PE's last voxel of
// a slice requested at N^2/P - 1 into it, the condition is
//     N^2/P + ML + LL + 4 <= 2 Q,   i.e.  ML + LL <= N^2/P - 2   (N = 4: 14 for P = 1, 6 for P = 2).
// The model agrees at the boundary: P = 1, ML = 13 gives 115 = 106 + 9, ML = 14 gives 117.
#include <gtest/gtest.h>

#include "rtl_model/array.h"

namespace ercube {
namespace {

// The program of the hand-worked case (empty LUTs: the values do not matter for timing).
rtl::Program parallelProgram(int n) {
  rtl::Program p;
  p.nu = p.nv = p.ns = n;
  p.volume_size = {n, n, n};
  p.slice_has_samples.assign(size_t(n), true);
  p.order = rtl::Order::BackToFront;
  rtl::LevelRegs level{0, n - 1, 0, n - 1, {}};
  for (int s = n - 1; s >= 0; --s) level.slices.push_back({s, 0, 0, num::kPositionOne, 0, n - 1, 0, n - 1});
  p.levels.push_back(level);
  p.classification.assign(size_t(1) << p.datapath.voxel_bits, {0, 0, 0, 0});
  p.shading.assign(size_t(num::shadingLutSize(p.datapath.normal_bits)), {0, 0});
  return p;
}

struct RunFigures {
  sim::Cycle cycles;
  uint64_t samples;
};

RunFigures runParallel(int n, const rtl::ArchParams& arch) {
  const rtl::Program p = parallelProgram(n);
  std::vector<uint16_t> voxels(size_t(n) * n * n, 0);
  for (size_t i = 0; i < voxels.size(); ++i) voxels[i] = uint16_t((i * 37) & 0xFF);
  rtl::Array array(p, arch, rtl::skewVolume(voxels, n, n, n, arch.pes));
  const rtl::ArrayResult r = array.run({}, std::nullopt, 100000);
  uint64_t samples = 0;
  for (const auto& [name, c] : r.stats.counters())
    if (name.ends_with(".interp.samples")) samples += c.value();
  return {r.cycles_render, samples};  // the PEs' cycles: the host interface's load and readout come before and after
}

// The formula above.
sim::Cycle handCycles(int n, const rtl::ArchParams& a) {
  const int P = a.pes;
  const int q = n * n / P + 1;
  return sim::Cycle((n - 1) * q + n / P + 1 + 2 * n * n / P) + a.memory_latency + P * a.link_latency +
         a.gradient.latency + a.interp.latency + a.classify.latency + a.shade.latency + 3 + 2 * (P - 1) + 2;
}

rtl::ArchParams arch(int pes) {
  rtl::ArchParams a;  // the defaults of rtl_model/params.h
  a.pes = pes;
  return a;
}

TEST(PipelineTiming, DefaultsMatchTheHandDerivation) {
  // The numbers worked out in the comment, with the defaults they assume.
  const rtl::ArchParams d;
  ASSERT_EQ(d.memory_latency, 4u);
  ASSERT_EQ(d.link_latency, 1u);
  ASSERT_EQ(d.gradient.latency, 2u);
  ASSERT_EQ(d.interp.latency, 3u);
  ASSERT_EQ(d.classify.latency, 1u);
  ASSERT_EQ(d.shade.latency, 2u);
  ASSERT_EQ(d.slice_lead, 2u);
  EXPECT_EQ(handCycles(4, arch(1)), 106u);
  EXPECT_EQ(handCycles(4, arch(2)), 67u);
  EXPECT_EQ(runParallel(4, arch(1)).cycles, 106u);
  EXPECT_EQ(runParallel(4, arch(2)).cycles, 67u);
  EXPECT_EQ(runParallel(4, arch(1)).samples, 64u);
  EXPECT_EQ(runParallel(4, arch(2)).samples, 64u);
}

TEST(PipelineTiming, LargerVolume) {
  for (int pes : {1, 2}) {
    SCOPED_TRACE(pes);
    EXPECT_EQ(runParallel(6, arch(pes)).cycles, handCycles(6, arch(pes)));  // 282 and 156
  }
  EXPECT_EQ(handCycles(6, arch(1)), 282u);
  EXPECT_EQ(handCycles(6, arch(2)), 156u);
}

// One latency at a time by +k: the count moves by exactly k (link latency: P k), or not at all
// for the composite and merge latencies. N = 6 keeps every k inside ML + LL <= N^2/P - 2 (16 on
// two PEs; at N = 4 it is 6, and ML or LL + 2 already crosses it).
TEST(PipelineTiming, EachLatencyMovesTheCountByItsCoefficient) {
  struct Knob {
    const char* name;
    unsigned* (*field)(rtl::ArchParams&);
    int coefficient;  // per cycle of latency, times P for the link
  };
  const Knob knobs[] = {
      {"memory_latency", [](rtl::ArchParams& a) { return &a.memory_latency; }, 1},
      {"link_latency", [](rtl::ArchParams& a) { return &a.link_latency; }, -1},
      {"gradient", [](rtl::ArchParams& a) { return &a.gradient.latency; }, 1},
      {"interp", [](rtl::ArchParams& a) { return &a.interp.latency; }, 1},
      {"classify", [](rtl::ArchParams& a) { return &a.classify.latency; }, 1},
      {"shade", [](rtl::ArchParams& a) { return &a.shade.latency; }, 1},
      {"composite", [](rtl::ArchParams& a) { return &a.composite.latency; }, 0},
      {"merge", [](rtl::ArchParams& a) { return &a.merge.latency; }, 0},
  };
  for (int pes : {1, 2}) {
    const sim::Cycle base = runParallel(6, arch(pes)).cycles;
    for (const Knob& knob : knobs)
      for (unsigned k : {1u, 3u, 7u}) {
        SCOPED_TRACE(testing::Message() << knob.name << " +" << k << " on " << pes << " PEs");
        rtl::ArchParams a = arch(pes);
        *knob.field(a) += k;
        const int coefficient = knob.coefficient < 0 ? pes : knob.coefficient;
        EXPECT_EQ(runParallel(6, a).cycles, base + sim::Cycle(coefficient) * k);
        EXPECT_EQ(handCycles(6, a), base + sim::Cycle(coefficient) * k);
      }
  }
}

// Beyond the validity condition the fetch waits on the slice buffers: the count grows faster.
TEST(PipelineTiming, SliceLeadBoundary) {
  rtl::ArchParams a = arch(1);
  a.memory_latency = 13;  // ML + LL = 14 = N^2 - 2: still on the formula
  EXPECT_EQ(runParallel(4, a).cycles, handCycles(4, a));
  a.memory_latency = 14;
  EXPECT_GT(runParallel(4, a).cycles, handCycles(4, a));
  EXPECT_EQ(runParallel(4, a).cycles, 117u);
  a = arch(2);  // two PEs: ML + LL <= 6
  a.memory_latency = 5;
  EXPECT_EQ(runParallel(4, a).cycles, handCycles(4, a));
  a.memory_latency = 6;
  EXPECT_GT(runParallel(4, a).cycles, handCycles(4, a));
  a = arch(1);
  a.memory_latency = 14;
  // A deeper slice lead moves the boundary away.
  a.slice_lead = 3;
  EXPECT_EQ(runParallel(4, a).cycles, handCycles(4, a));
}

}  // namespace
}  // namespace ercube
