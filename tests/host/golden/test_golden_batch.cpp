// The golden model's batched rows (BatchedRows in host/golden/golden.cpp: several rays at a time through
// interpolation, gradient, both LUTs and compositing) against its scalar loop, bit for bit: on
// volumes with air and with every sample visible, three views, every slice-order method, early
// termination, space leaping, and datapaths out to the widest the batched path takes (the
// others fall back to the scalar loop, which the result says).
#include <gtest/gtest.h>

#include <algorithm>
#include <random>
#include <string>
#include <vector>

#include <fmt/format.h>

#include "host/frame/frame.h"
#include "host/golden/golden.h"
#include "host/frame/leap.h"
#include "host/scene/resolve.h"
#include "host/scene/scene.h"
#include "host/volume/volume.h"
#include "rtl_model/numerics.h"

using ercube::Frame;
using ercube::GoldenKernel;
using ercube::Method;
using ercube::Scene;
using ercube::Volume;

namespace {

struct Datapath {
  const char* name;
  std::vector<std::string> keys;
  int voxel_bits;
  bool batched;  // the widths BatchedRows::eligible takes
};

std::vector<Datapath> datapaths() {
  return {{"default", {}, 8, true},
          {"narrow",
           {"datapath.weight_bits=1", "datapath.color_bits=4", "datapath.alpha_bits=4", "datapath.buffer_bits=8",
            "datapath.normal_bits=1"},
           8,
           true},
          {"16-bit voxels, 13-bit weights",
           {"datapath.voxel_bits=16", "datapath.weight_bits=13", "datapath.normal_bits=8"},
           16,
           true},
          {"colour 16 + alpha 16 + buffer 19",
           {"datapath.color_bits=16", "datapath.alpha_bits=16", "datapath.buffer_bits=19"},
           8,
           true},
          {"buffer 24", {"datapath.color_bits=12", "datapath.alpha_bits=12", "datapath.buffer_bits=24"}, 12, true},
          {"16-bit voxels, 15-bit weights (scalar)", {"datapath.voxel_bits=16", "datapath.weight_bits=15"}, 16, false},
          {"colour 16 + alpha 16 + buffer 24 (scalar)",
           {"datapath.color_bits=16", "datapath.alpha_bits=16", "datapath.buffer_bits=24"},
           8,
           false}};
}

std::vector<std::vector<std::string>> cameras(int n) {
  const double c = (n - 1) / 2.0;
  auto p = [](double x, double y, double z) { return fmt::format("[{},{},{}]", x, y, z); };
  const std::string at = "camera.look_at=" + p(c, c, c);
  return {{"camera.eye=" + p(c + 2, c - 1, -3), at, "camera.fov_deg=150"},
          {"camera.eye=" + p(3 * n, c + 3, c - 2), at, "camera.fov_deg=60"},
          {"camera.eye=" + p(c - 5, -2 * n, c + 7), at, "camera.up=[0,0,1]", "camera.fov_deg=80"}};
}

Volume volume(const std::string& kind, int n, int bits) {
  if (kind == "sphere") return ercube::makeSphere({n, n, n}, bits);
  if (kind == "neuron") return ercube::makeNeuron({n, n, n}, 9, bits);
  return ercube::makeChecker({n, n, n}, 4, bits);
}

TEST(GoldenBatch, EqualsTheScalarLoop) {
  const int N = 20;
  int batchedFrames = 0, scalarFrames = 0;
  for (const Datapath& dp : datapaths())
    for (const std::string kind : {"sphere", "neuron", "checker"})
      for (size_t view = 0; view < 3; ++view)
        for (Method m :
             {Method::Under, Method::Over, Method::Er, Method::ErFrontToBack, Method::ErImage, Method::ErBox})
          for (bool leap : {false, true}) {
            const double et = m == Method::ErFrontToBack && leap ? 0.6 : 0;
            SCOPED_TRACE(fmt::format("{}, {}, view {}, {}, leaping {}, termination {}", dp.name, kind, view,
                                     ercube::methodName(m), leap, et));
            std::vector<std::string> o = {"render.threads=2", "camera.image=[40,40]"};
            // Every sample visible on the checker: its empty cells get a little opacity too.
            if (kind == "checker") o.push_back("transfer.points=[[0,1,0.5,0.2,0.02],[1,1,1,1,0.3]]");
            if (leap) o.push_back("render.space_leaping=true");
            if (et > 0) o.push_back(fmt::format("render.early_termination={}", et));
            o.insert(o.end(), dp.keys.begin(), dp.keys.end());
            const auto cam = cameras(N)[view];
            o.insert(o.end(), cam.begin(), cam.end());
            const Scene sc = ercube::loadScene({}, o);
            const Volume vol = volume(kind, N, dp.voxel_bits);
            const Frame f = ercube::prepareFrame(sc, vol, m);
            const auto scalar = ercube::renderGolden(f, 2, nullptr, GoldenKernel::Scalar);
            ASSERT_EQ(scalar.kernel, GoldenKernel::Scalar);
            // Both builds of the batched rows: AVX2 (where the machine has it) and the baseline.
            for (GoldenKernel k : {GoldenKernel::Auto, GoldenKernel::Baseline}) {
              const auto batched = ercube::renderGolden(f, 2, nullptr, k);
              ASSERT_EQ(batched.kernel, dp.batched ? k : GoldenKernel::Scalar);
              if (!dp.batched) {
                EXPECT_STREQ(batched.kernel_name, "scalar");
              } else if (k == GoldenKernel::Baseline) {
                EXPECT_STREQ(batched.kernel_name, "batched-baseline");
              }
              ASSERT_EQ(batched.baseplane.rays, scalar.baseplane.rays);
              EXPECT_EQ(batched.counts.samples, scalar.counts.samples);
              EXPECT_EQ(batched.counts.samples_leapt, scalar.counts.samples_leapt);
              EXPECT_EQ(batched.counts.samples_per_slice, scalar.counts.samples_per_slice);
            }
            (dp.batched ? batchedFrames : scalarFrames)++;
          }
  EXPECT_EQ(batchedFrames, 5 * 3 * 3 * 6 * 2);
  EXPECT_EQ(scalarFrames, 2 * 3 * 3 * 6 * 2);
}

// The batched rows keep their rays in a channel buffer (ChannelBuffer: by channel, 32-bit), the
// scalar loop in rays of 64-bit words (RayBuffer); the merges and splits take either. The test
// above covers the 3x3 Bartlett merge, the box merge and the splits; these two methods cover §3.1's
// wide Bartlett filter (its unrounded sums) and the image-following lattice front to back.
TEST(GoldenBatch, ChannelBufferEqualsRayBufferInEveryMerge) {
  const int N = 20;
  int frames = 0, wideFrames = 0;
  for (const std::string kind : {"sphere", "checker"})
    for (size_t view = 0; view < 3; ++view)
      for (Method m : {Method::OverBartlett, Method::ErImageFrontToBack})
        for (const char* dp : {"default", "buffer 24"}) {
          SCOPED_TRACE(fmt::format("{}, view {}, {}, {}", kind, view, ercube::methodName(m), dp));
          std::vector<std::string> o = {"render.threads=1", "camera.image=[40,40]"};
          if (kind == "checker") o.push_back("transfer.points=[[0,1,0.5,0.2,0.02],[1,1,1,1,0.3]]");
          if (std::string(dp) == "buffer 24")
            o.insert(o.end(), {"datapath.color_bits=12", "datapath.alpha_bits=12", "datapath.buffer_bits=24"});
          const auto cam = cameras(N)[view];
          o.insert(o.end(), cam.begin(), cam.end());
          const Volume vol = volume(kind, N, 8);  // the frame points to it
          const Frame f = ercube::prepareFrame(ercube::loadScene({}, o), vol, m);
          wideFrames += f.plan.wide_k > 0;  // the views with more than one level
          const auto scalar = ercube::renderGolden(f, 1, nullptr, GoldenKernel::Scalar);
          const auto batched = ercube::renderGolden(f, 1, nullptr, GoldenKernel::Auto);
          ASSERT_EQ(batched.kernel, GoldenKernel::Auto);
          ASSERT_EQ(batched.baseplane.rays, scalar.baseplane.rays);
          ++frames;
        }
  EXPECT_EQ(frames, 2 * 3 * 2 * 2);
  EXPECT_GE(wideFrames, 4);
}

// `count` rays of four codes of `bits` bits, a quarter of the codes 0, drawn with `uniform(lo, hi)`.
template <class Uniform>
std::vector<std::array<int64_t, 4>> randomRays(size_t count, int bits, Uniform& uniform) {
  std::vector<std::array<int64_t, 4>> rays(count);
  for (auto& r : rays)
    for (auto& c : r) c = uniform(0, 3) == 0 ? 0 : uniform(0, (1 << bits) - 1);
  return rays;
}

// The batched rows' channel buffer splits front to back plane by plane and row by row (four
// children a parent, eight at a time in SSE2); the ray buffer ray by ray through get(), each parent
// bounds-tested. The same children on random buffers: parents at either parity and sign of their
// first index, children that reach past the parents' edges (the empty ray), rows of every length
// around the eight-child step, and codes up to 2^24 - 1 (buffer_bits 24), where the sums of four
// take 26 bits. The frames above split too; these reach the buffers' edges in every way.
TEST(GoldenBatch, ChannelBufferSplitsAsTheRayBuffer) {
  std::mt19937 rng(18);
  auto uniform = [&](int lo, int hi) { return std::uniform_int_distribution<int>(lo, hi)(rng); };
  int vectorRows = 0, pastEdges = 0;
  for (int trial = 0; trial < 3000; ++trial) {
    const int width = uniform(0, 24), height = uniform(0, 6), m_lo = uniform(-9, 9), n_lo = uniform(-9, 9);
    const int bits = trial % 2 ? 24 : 16;
    const auto parent = randomRays(size_t(width) * size_t(height), bits, uniform);
    // The children the parents reach (2 m_lo .. 2 (m_lo + width - 1)), widened or narrowed by up to 3.
    const int cm_lo = 2 * m_lo + uniform(-3, 3), cm_hi = std::max(cm_lo - 1, 2 * (m_lo + width - 1) + uniform(-3, 3));
    const int cn_lo = 2 * n_lo + uniform(-3, 3), cn_hi = std::max(cn_lo - 1, 2 * (n_lo + height - 1) + uniform(-3, 3));
    SCOPED_TRACE(fmt::format("trial {}: parents {} x {} from ({}, {}), children [{}, {}] x [{}, {}]", trial, width,
                             height, m_lo, n_lo, cm_lo, cm_hi, cn_lo, cn_hi));
    const auto rays = ercube::bilinearSplit(false, parent, m_lo, n_lo, width, height, cm_lo, cm_hi, cn_lo, cn_hi);
    const auto channels = ercube::bilinearSplit(true, parent, m_lo, n_lo, width, height, cm_lo, cm_hi, cn_lo, cn_hi);
    ASSERT_EQ(rays.size(), size_t(cm_hi - cm_lo + 1) * size_t(cn_hi - cn_lo + 1));
    ASSERT_EQ(channels, rays);
    vectorRows += cm_hi - cm_lo + 1 >= 8;
    pastEdges += width > 0 && (cm_lo < 2 * m_lo || cm_hi > 2 * (m_lo + width - 1) || cn_lo < 2 * n_lo);
  }
  EXPECT_GT(vectorRows, 1500);
  EXPECT_GT(pastEdges, 1500);
}

// And the 3x3 Bartlett merge: on the channel buffer separably (columns, then rows four parents at
// a time in SSE2), on the ray buffer tap by tap through get(). The same parents on random buffers:
// children at either parity and sign, parents whose children reach past the buffer's edges (the
// empty ray) or stop short of them, rows of every length around the four-parent step, 24-bit codes.
TEST(GoldenBatch, ChannelBufferMergesAsTheRayBuffer) {
  std::mt19937 rng(7);
  auto uniform = [&](int lo, int hi) { return std::uniform_int_distribution<int>(lo, hi)(rng); };
  int vectorRows = 0, pastEdges = 0;
  for (int trial = 0; trial < 3000; ++trial) {
    const int width = uniform(0, 40), height = uniform(0, 9), m_lo = uniform(-9, 9), n_lo = uniform(-9, 9);
    const int bits = trial % 2 ? 24 : 16;
    const auto child = randomRays(size_t(width) * size_t(height), bits, uniform);
    // The parents over the children (m_lo / 2 .. (m_lo + width - 1) / 2), widened or narrowed by up to 2.
    const int pm_lo = int(ercube::num::floorDiv(m_lo, 2)) + uniform(-2, 2);
    const int pm_hi = std::max(pm_lo - 1, int(ercube::num::floorDiv(m_lo + width - 1, 2)) + uniform(-2, 2));
    const int pn_lo = int(ercube::num::floorDiv(n_lo, 2)) + uniform(-2, 2);
    const int pn_hi = std::max(pn_lo - 1, int(ercube::num::floorDiv(n_lo + height - 1, 2)) + uniform(-2, 2));
    SCOPED_TRACE(fmt::format("trial {}: children {} x {} from ({}, {}), parents [{}, {}] x [{}, {}]", trial, width,
                             height, m_lo, n_lo, pm_lo, pm_hi, pn_lo, pn_hi));
    const auto rays = ercube::bartlettMerge(false, child, m_lo, n_lo, width, height, pm_lo, pm_hi, pn_lo, pn_hi);
    const auto channels = ercube::bartlettMerge(true, child, m_lo, n_lo, width, height, pm_lo, pm_hi, pn_lo, pn_hi);
    ASSERT_EQ(rays.size(), size_t(pm_hi - pm_lo + 1) * size_t(pn_hi - pn_lo + 1));
    ASSERT_EQ(channels, rays);
    vectorRows += pm_hi - pm_lo + 1 >= 4;
    pastEdges += width > 0 && (2 * pm_lo - 1 < m_lo || 2 * pm_hi + 1 > m_lo + width - 1);
  }
  EXPECT_GT(vectorRows, 1500);
  EXPECT_GT(pastEdges, 1500);
}

// The batched rows divide by the format maxima with one multiply by the reciprocal and a
// truncation (BatchedRows::quotient): floor(n / den) for every n < 2^51, whatever den. Checked on
// the divisors of the widest datapaths, around multiples of den (where a quotient changes), and at
// the top of the range.
TEST(GoldenBatch, ReciprocalQuotientIsTheIntegerQuotient) {
  std::mt19937_64 rng(18);
  const int64_t top = (int64_t{1} << 51) - 1;
  int64_t checked = 0;
  for (const int64_t den :
       {int64_t{1}, int64_t{2}, int64_t{3}, int64_t{15}, int64_t{255}, int64_t{4095}, int64_t{65535},
        int64_t{65535} * 65535, int64_t{4095} * 4095, int64_t{255} * 4095, int64_t{16777215}, int64_t{524287}}) {
    SCOPED_TRACE(den);
    auto check = [&](int64_t n) {
      if (n < 0 || n > top || n / den >= (int64_t{1} << 31)) return;
      ASSERT_EQ(ercube::reciprocalQuotient(n, den), n / den) << n;
      ++checked;
    };
    const int64_t quotients = std::min(top / den + 1, int64_t{1} << 31);
    for (int i = 0; i < 200000; ++i) {
      const int64_t q = int64_t(rng() % uint64_t(quotients));
      for (int64_t d = -1; d <= 1; ++d) check(q * den + d);
      check(q * den + den - 1);
      check(int64_t(rng() & uint64_t(top)));
    }
    for (int64_t n = top; n > top - 1000; --n) check(n);
  }
  EXPECT_GT(checked, 5000000);
  // Exact multiples whose plain product n (1 / den) falls just below q (found by search): the
  // half in quotient()'s dividend is what keeps them.
  for (const auto& [n, den] : std::vector<std::pair<int64_t, int64_t>>{
           {45146348240400, 55005}, {179304661452540, 3225484106}, {7009118030592, 8046}, {3823810524617, 30157}})
    EXPECT_EQ(ercube::reciprocalQuotient(n, den), n / den) << n << " / " << den;
}

// The lighting's first division in single precision (BatchedRows::floatQuotient, where
// floatLightExact: colour codes of at most 11 bits): floor(n / den) for every n < 2^22, checked
// exhaustively for the colour maxima that take it (2^b - 1, b = 4..11) and at random elsewhere.
// The bound is needed: for 12-bit colour (den 4095, dividends up to 4095^2 + 2047) the float
// quotient is wrong for some dividends, which is why floatLightExact stops at 11 bits.
TEST(GoldenBatch, FloatQuotientIsTheIntegerQuotientBelow2To22) {
  const int64_t top = (int64_t{1} << 22) - 1;
  for (int b = 4; b <= 11; ++b) {
    const int64_t den = (int64_t{1} << b) - 1;
    SCOPED_TRACE(den);
    int64_t wrong = 0;
    for (int64_t n = 0; n <= top; ++n) wrong += ercube::floatReciprocalQuotient(n, den) != n / den;
    EXPECT_EQ(wrong, 0);
  }
  std::mt19937_64 rng(22);
  int64_t wrong = 0;
  for (int i = 0; i < 2000000; ++i) {
    const int64_t den = 1 + int64_t(rng() % uint64_t(top)), n = int64_t(rng() & uint64_t(top));
    wrong += ercube::floatReciprocalQuotient(n, den) != n / den;
  }
  EXPECT_EQ(wrong, 0);
  int64_t wrongAbove = 0;
  for (int64_t n = 0; n <= 4095 * 4095 + 2047; ++n) wrongAbove += ercube::floatReciprocalQuotient(n, 4095) != n / 4095;
  EXPECT_GT(wrongAbove, 0);
  ercube::num::Datapath dp;
  EXPECT_TRUE(ercube::floatLightExact(dp));  // the default, 8-bit colour
  dp.color_bits = 11;
  EXPECT_TRUE(ercube::floatLightExact(dp));
  dp.color_bits = 12;
  EXPECT_FALSE(ercube::floatLightExact(dp));
}

// The cube-map index's divisions in single precision (where floatIndexExact: voxel_bits + 1 +
// normal_bits <= 22): floor(n / (2 m)) for every dividend n < 2^(v + 1 + n) the default widths
// give (m < 2^8, 5-bit normals), and the datapaths the condition takes and refuses.
TEST(GoldenBatch, FloatIndexQuotientIsTheIntegerQuotient) {
  int64_t wrong = 0;
  for (int64_t m = 1; m < 256; ++m)
    for (int64_t n = 0; n < (int64_t{1} << 14); ++n) wrong += ercube::floatReciprocalQuotient(n, 2 * m) != n / (2 * m);
  EXPECT_EQ(wrong, 0);
  ercube::num::Datapath dp;
  EXPECT_TRUE(ercube::floatIndexExact(dp));  // 8 + 1 + 5
  dp.voxel_bits = 16;
  EXPECT_TRUE(ercube::floatIndexExact(dp));  // 16 + 1 + 5 = 22
  dp.normal_bits = 6;
  EXPECT_FALSE(ercube::floatIndexExact(dp));
}

// At the float paths' widest datapaths (11-bit colour; 16-bit voxels with 5-bit normals) the
// batched rows still equal the scalar loop, back to front and front to back, with every sample
// visible and with air.
TEST(GoldenBatch, TheFloatPathsWidestDatapathsEqualTheScalarLoop) {
  const int N = 20;
  int frames = 0;
  const std::vector<std::pair<std::vector<std::string>, int>> widths = {
      {{"datapath.color_bits=11"}, 8},
      {{"datapath.voxel_bits=16", "datapath.weight_bits=13", "datapath.normal_bits=5", "datapath.color_bits=11"}, 16}};
  for (const auto& [keys, bits] : widths)
    for (const std::string kind : {"sphere", "checker"})
      for (size_t view = 0; view < 3; ++view)
        for (Method m : {Method::Er, Method::ErFrontToBack}) {
          SCOPED_TRACE(fmt::format("{} voxel bits, {}, view {}, {}", bits, kind, view, ercube::methodName(m)));
          std::vector<std::string> o = {"render.threads=1", "camera.image=[40,40]"};
          o.insert(o.end(), keys.begin(), keys.end());
          if (kind == "checker") o.push_back("transfer.points=[[0,1,0.5,0.2,0.02],[1,1,1,1,0.3]]");
          const auto cam = cameras(N)[view];
          o.insert(o.end(), cam.begin(), cam.end());
          const Volume vol = volume(kind, N, bits);
          const Frame f = ercube::prepareFrame(ercube::loadScene({}, o), vol, m);
          ASSERT_TRUE(ercube::floatLightExact(f.datapath));
          ASSERT_TRUE(ercube::floatIndexExact(f.datapath));
          const auto scalar = ercube::renderGolden(f, 1, nullptr, GoldenKernel::Scalar);
          for (GoldenKernel k : {GoldenKernel::Auto, GoldenKernel::Baseline}) {
            const auto batched = ercube::renderGolden(f, 1, nullptr, k);
            ASSERT_EQ(batched.kernel, k);
            ASSERT_EQ(batched.baseplane.rays, scalar.baseplane.rays);
          }
          ++frames;
        }
  EXPECT_EQ(frames, 2 * 2 * 3 * 2);
}

// Rows with leapt or terminated rays take groups of neighbouring rays' positions in lanes and
// pick the rays that take their sample (batchedRowBody). A leap table whose blocks of one voxel
// are marked transparent in a scattered pattern, over a volume where every sample is visible,
// makes neighbouring lanes differ: taking a leapt lane's sample, or dropping a live one, changes
// the frame. Low termination thresholds end neighbouring rays at different depths.
TEST(GoldenBatch, LeaptAndTerminatedLanesEqualTheScalarLoop) {
  const int N = 40;
  int frames = 0;
  for (size_t view = 0; view < 3; ++view)
    for (Method m : {Method::Er, Method::ErFrontToBack, Method::Under})
      for (double et : {0.0, 0.3, 0.7}) {
        if (et > 0 && m != Method::ErFrontToBack) continue;
        SCOPED_TRACE(fmt::format("view {}, {}, termination {}", view, ercube::methodName(m), et));
        std::vector<std::string> o = {"render.threads=1", "camera.image=[64,64]",
                                      "transfer.points=[[0,1,0.5,0.2,0.05],[1,1,1,1,0.3]]"};
        if (et > 0) o.push_back(fmt::format("render.early_termination={}", et));
        const auto cam = cameras(N)[view];
        o.insert(o.end(), cam.begin(), cam.end());
        const Volume vol = volume("checker", N, 8);
        const Frame f = ercube::prepareFrame(ercube::loadScene({}, o), vol, m);
        ercube::LeapTable table = ercube::buildLeapTable(ercube::SliceView(vol, f.geometry.frame), 1, f.classification);
        ASSERT_EQ(table.transparent_blocks, 0);  // every sample visible: leaping by the real table skips nothing
        std::mt19937 rng(uint32_t(view * 10 + frames));
        for (auto& t : table.transparent) t = rng() % 3 == 0;
        const auto plain = ercube::renderGolden(f, 1, nullptr, GoldenKernel::Scalar);
        const auto scalar = ercube::renderGolden(f, 1, &table, GoldenKernel::Scalar);
        ASSERT_GT(scalar.counts.samples_leapt, 0);
        ASSERT_NE(scalar.baseplane.rays, plain.baseplane.rays);  // the leapt samples were visible
        for (GoldenKernel k : {GoldenKernel::Auto, GoldenKernel::Baseline}) {
          const auto batched = ercube::renderGolden(f, 1, &table, k);
          ASSERT_EQ(batched.kernel, k);
          ASSERT_EQ(batched.baseplane.rays, scalar.baseplane.rays);
          EXPECT_EQ(batched.counts.samples, scalar.counts.samples);
          EXPECT_EQ(batched.counts.samples_leapt, scalar.counts.samples_leapt);
          EXPECT_EQ(batched.counts.samples_per_slice, scalar.counts.samples_per_slice);
          if (et > 0) {  // termination alone, without the table
            const auto t = ercube::renderGolden(f, 1, nullptr, k);
            ASSERT_EQ(t.baseplane.rays, plain.baseplane.rays);
            EXPECT_EQ(t.counts.samples, plain.counts.samples);
          }
        }
        ++frames;
      }
  EXPECT_EQ(frames, 3 * 5);
}

// The batched rows test a group of kLanes neighbouring rays against the leap table by the run of
// blocks their footprints start in: every block of the run transparent, the group leaps whole;
// none, it takes its samples without a test per lane; otherwise lane by lane. Blocks of 2, 4 and 8
// voxels, half of them marked transparent at random over a volume where every sample is visible,
// give all three kinds of run (and a group whose lanes step over a block, in the wide view); a
// wrong run test leaps a visible sample or takes a leapt one, and changes the frame or the counts.
TEST(GoldenBatch, LeapRunsEqualTheScalarLoop) {
  const int N = 40;
  int frames = 0;
  for (int block : {2, 4, 8})
    for (size_t view = 0; view < 3; ++view)
      for (Method m : {Method::Er, Method::ErFrontToBack})
        for (double et : {0.0, 0.7}) {
          if (et > 0 && m != Method::ErFrontToBack) continue;
          SCOPED_TRACE(fmt::format("block {}, view {}, {}, termination {}", block, view, ercube::methodName(m), et));
          std::vector<std::string> o = {"render.threads=1", "camera.image=[64,64]",
                                        "transfer.points=[[0,1,0.5,0.2,0.05],[1,1,1,1,0.3]]"};
          if (et > 0) o.push_back(fmt::format("render.early_termination={}", et));
          const auto cam = cameras(N)[view];
          o.insert(o.end(), cam.begin(), cam.end());
          const Volume vol = volume("checker", N, 8);
          const Frame f = ercube::prepareFrame(ercube::loadScene({}, o), vol, m);
          ercube::LeapTable table =
              ercube::buildLeapTable(ercube::SliceView(vol, f.geometry.frame), block, f.classification);
          ASSERT_EQ(table.transparent_blocks, 0);
          std::mt19937 rng(uint32_t(block * 100 + frames));
          for (auto& t : table.transparent) t = rng() % 2 == 0;
          const auto plain = ercube::renderGolden(f, 1, nullptr, GoldenKernel::Scalar);
          const auto scalar = ercube::renderGolden(f, 1, &table, GoldenKernel::Scalar);
          ASSERT_GT(scalar.counts.samples_leapt, 0);
          ASSERT_NE(scalar.baseplane.rays, plain.baseplane.rays);
          for (GoldenKernel k : {GoldenKernel::Auto, GoldenKernel::Baseline}) {
            const auto batched = ercube::renderGolden(f, 1, &table, k);
            ASSERT_EQ(batched.kernel, k);
            ASSERT_EQ(batched.baseplane.rays, scalar.baseplane.rays);
            EXPECT_EQ(batched.counts.samples, scalar.counts.samples);
            EXPECT_EQ(batched.counts.samples_leapt, scalar.counts.samples_leapt);
            EXPECT_EQ(batched.counts.samples_per_slice, scalar.counts.samples_per_slice);
          }
          ++frames;
        }
  EXPECT_EQ(frames, 3 * 3 * 3);
}

// The batched rows fill the slab as their rows need it (Slab::fillRows), and two threads whose
// blocks of rows meet may want the same slab row: one fills it, the other waits. Slices of more
// than 2 x 32768 samples (parallelRows' share a thread) on two threads, with leaping (whole cells
// of the checker transparent) and early termination, against the scalar loop on one.
TEST(GoldenBatch, LazySlabRowsOnTwoThreadsEqualTheScalarLoop) {
  const Volume vol = ercube::makeChecker({256, 256, 12}, 16, 8);
  for (Method m : {Method::ErFrontToBack, Method::Er}) {
    SCOPED_TRACE(ercube::methodName(m));
    std::vector<std::string> o = {"camera.eye=[128.0, 128.0, -96.0]",
                                  "camera.look_at=[128.0, 128.0, 6.0]",
                                  "camera.fov_deg=110.0",
                                  "camera.image=[48, 48]",
                                  "render.space_leaping=true",
                                  "transfer.points=[[0,0,0,0,0],[0.4,0,0,0,0],[0.6,1,0.8,0.5,0.5],[1,1,1,1,0.6]]"};
    if (m == Method::ErFrontToBack) o.push_back("render.early_termination=0.95");
    const Frame f = ercube::prepareFrame(ercube::loadScene({}, o), vol, m);
    int64_t wide = 0;
    for (const auto& level : f.plan.levels)
      for (const auto& ss : level.slices) wide += ss.samples() >= 2 * 32768;
    ASSERT_GE(wide, 6);  // slices that two threads share
    const auto scalar = ercube::renderGolden(f, 1, nullptr, GoldenKernel::Scalar);
    ASSERT_GT(scalar.counts.samples_leapt, 0);
    if (m == Method::ErFrontToBack) {  // rays ended: fewer samples taken or leapt than planned
      ASSERT_LT(scalar.counts.samples + scalar.counts.samples_leapt, f.plan.samples());
    }
    for (GoldenKernel k : {GoldenKernel::Auto, GoldenKernel::Auto, GoldenKernel::Baseline}) {
      const auto batched = ercube::renderGolden(f, 2, nullptr, k);
      ASSERT_EQ(batched.kernel, k);
      ASSERT_EQ(batched.baseplane.rays, scalar.baseplane.rays);
      EXPECT_EQ(batched.counts.samples, scalar.counts.samples);
      EXPECT_EQ(batched.counts.samples_leapt, scalar.counts.samples_leapt);
      EXPECT_EQ(batched.counts.samples_per_slice, scalar.counts.samples_per_slice);
    }
  }
}

// The comparison above can fail: one shading-LUT entry changed for the batched path only gives
// another frame.
TEST(GoldenBatch, ADifferentLutEntryChangesTheFrame) {
  const int N = 20;
  const Scene sc = ercube::loadScene(
      {}, {"render.threads=2", "camera.image=[40,40]", cameras(N)[0][0], cameras(N)[0][1], cameras(N)[0][2]});
  const Volume vol = ercube::makeSphere({N, N, N}, 8);
  const Frame f = ercube::prepareFrame(sc, vol, Method::Er);
  const auto scalar = ercube::renderGolden(f, 2, nullptr, GoldenKernel::Scalar);
  int changed = 0;
  for (size_t i = 1; i < f.shading.entries.size() && changed == 0; i += 97) {
    Frame g = f;
    g.shading.entries[i][0] = uint16_t(g.shading.entries[i][0] ^ 1);
    changed += ercube::renderGolden(g, 2, nullptr, GoldenKernel::Auto).baseplane.rays != scalar.baseplane.rays;
  }
  EXPECT_EQ(changed, 1);
}

}  // namespace
