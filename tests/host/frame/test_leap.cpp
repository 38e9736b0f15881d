// Space leaping (render.space_leaping, host/frame/leap.h): the min-max table against its definition,
// the golden model's frame with leaping on against the frame with it off (bit for bit, on
// blocks at region boundaries, at the volume's faces and across the gradient's one-voxel border),
// a wrong table caught by that comparison, and the scene keys.
#include <gtest/gtest.h>

#include <algorithm>
#include <cstdint>
#include <random>
#include <string>
#include <vector>

#include <fmt/format.h>

#include "host/util/error.h"
#include "host/frame/frame.h"
#include "host/frame/geometry.h"
#include "host/golden/golden.h"
#include "host/frame/leap.h"
#include "host/scene/resolve.h"
#include "host/scene/scene.h"
#include "host/frame/tables.h"
#include "host/volume/volume.h"

using ercube::Frame;
using ercube::LeapTable;
using ercube::Method;
using ercube::Scene;
using ercube::SliceFrame;
using ercube::SliceView;
using ercube::Volume;

namespace {

// Air with a few solid lumps and a thin shell: many blocks wholly transparent, many not, and
// boundaries between them everywhere.
Volume lumpyVolume(glm::ivec3 size, unsigned seed) {
  Volume v = ercube::makeImpulse(size, 8);
  std::fill(v.voxels.begin(), v.voxels.end(), 0);
  std::mt19937 rng(seed);
  std::uniform_int_distribution<int> x(0, size.x - 1), y(0, size.y - 1), z(0, size.z - 1), d(0, 255);
  for (int lump = 0; lump < 6; ++lump) {
    const int cx = x(rng), cy = y(rng), cz = z(rng), r = 1 + lump % 3;
    for (int k = std::max(0, cz - r); k <= std::min(size.z - 1, cz + r); ++k)
      for (int j = std::max(0, cy - r); j <= std::min(size.y - 1, cy + r); ++j)
        for (int i = std::max(0, cx - r); i <= std::min(size.x - 1, cx + r); ++i)
          v.voxels[v.index(i, j, k)] = uint16_t(d(rng));
  }
  for (int i = 0; i < size.x; ++i) v.voxels[v.index(i, size.y / 2, 0)] = 200;  // a line on the front face
  return v;
}

// The definition, voxel by voxel: block (bu, bv, bs) holds footprints starting at iu with
// (iu + 1) / B = bu; they read voxels iu and iu + 1 (zero outside the volume).
void expectTableMatchesDefinition(const SliceView& view, const LeapTable& t, const ercube::ClassificationLut& lut) {
  const int B = t.block;
  for (int bs = 0; bs < t.blocks.z; ++bs)
    for (int bv = 0; bv < t.blocks.y; ++bv)
      for (int bu = 0; bu < t.blocks.x; ++bu) {
        int lo = 1 << 16, hi = -1;
        for (int s = bs * B; s < std::min(view.dims.z, (bs + 1) * B); ++s)
          for (int sv = bv * B; sv < (bv + 1) * B && sv <= view.dims.y; ++sv)
            for (int su = bu * B; su < (bu + 1) * B && su <= view.dims.x; ++su)
              for (int dv = 0; dv < 2; ++dv)
                for (int du = 0; du < 2; ++du) {
                  const int x = view.at(su - 1 + du, sv - 1 + dv, s);
                  lo = std::min(lo, x);
                  hi = std::max(hi, x);
                }
        const size_t i = size_t((int64_t(bs) * t.blocks.y + bv) * t.blocks.x + bu);
        SCOPED_TRACE(fmt::format("block {} {} {} of {}", bu, bv, bs, B));
        ASSERT_EQ(int(t.lo[i]), lo);
        ASSERT_EQ(int(t.hi[i]), hi);
        bool clear = true;
        for (int d = lo; d <= hi; ++d) clear = clear && lut.rgba[size_t(d)][3] == 0;
        ASSERT_EQ(bool(t.transparent[i]), clear);
      }
}

TEST(Leap, TableMatchesItsDefinition) {
  const Volume vol = lumpyVolume({13, 11, 9}, 7);
  const Scene sc = ercube::loadScene({}, {});
  const auto lut = ercube::buildClassificationLut(sc.transfer, sc.datapath);
  int64_t transparent = 0, opaque = 0;
  for (const auto& axis : std::vector<std::array<int, 3>>{{0, 1, 2}, {2, 0, 1}, {1, 2, 0}})
    for (bool flip : {false, true}) {
      SliceFrame fr;
      fr.axis = axis;
      fr.flip_s = flip;
      fr.dims = {vol.size[axis[0]], vol.size[axis[1]], vol.size[axis[2]]};
      const SliceView view(vol, fr);
      for (int B : {1, 2, 3, 4, 8, 16}) {
        SCOPED_TRACE(fmt::format("axes {} {} {} flip {} block {}", axis[0], axis[1], axis[2], flip, B));
        const LeapTable t = ercube::buildLeapTable(view, B, lut);
        expectTableMatchesDefinition(view, t, lut);
        transparent += t.transparent_blocks;
        opaque += t.blockCount() - t.transparent_blocks;
      }
    }
  EXPECT_GT(transparent, 0);  // both kinds occur: the test checks something either way
  EXPECT_GT(opaque, 0);
}

struct View {
  const char* name;
  std::vector<std::string> camera;
};

std::vector<View> views(int n) {
  const double c = (n - 1) / 2.0;
  auto p = [](double x, double y, double z) { return fmt::format("[{},{},{}]", x, y, z); };
  const std::string at = "camera.look_at=" + p(c, c, c);
  return {
      {"front, near (four regions)", {"camera.eye=" + p(c + 2, c - 1, -3), at, "camera.fov_deg=150"}},
      {"from +x", {"camera.eye=" + p(3 * n, c + 3, c - 2), at, "camera.fov_deg=60"}},
      {"from -y, oblique", {"camera.eye=" + p(c - 5, -2 * n, c + 7), at, "camera.up=[0,0,1]", "camera.fov_deg=80"}}};
}

Scene leapScene(const View& v, Method m, double termination, int block) {
  std::vector<std::string> o = {"render.threads=2", "camera.image=[48,48]", "render.method=" + ercube::methodName(m),
                                fmt::format("arch.leap_block={}", block)};
  if (termination > 0) o.push_back(fmt::format("render.early_termination={}", termination));
  o.insert(o.end(), v.camera.begin(), v.camera.end());
  return ercube::loadScene({}, o);
}

// Leaping only skips samples that would have changed nothing: the frames are the same bits, and
// (without termination) the samples taken and leapt add up to the samples taken without it.
TEST(Leap, SkippedSamplesGiveTheSameFrame) {
  const int N = 24;
  struct Case {
    const char* name;
    Volume volume;
  };
  const std::vector<Case> cases = {{"lumps", lumpyVolume({N, N, N}, 3)},
                                   {"sphere", ercube::makeSphere({N, N, N}, 8)},
                                   {"neuron", ercube::makeNeuron({N, N, N}, 5, 8)}};
  int64_t leapt = 0;
  int frames = 0;
  for (const Case& c : cases)
    for (const View& v : views(N))
      for (Method m : {Method::Under, Method::Over, Method::Er, Method::ErFrontToBack, Method::ErImage})
        for (double et : m == Method::ErFrontToBack ? std::vector<double>{0, 0.6} : std::vector<double>{0})
          for (int block : {1, 3, 8}) {
            SCOPED_TRACE(
                fmt::format("{}, {}, {}, termination {}, block {}", c.name, v.name, ercube::methodName(m), et, block));
            Scene sc = leapScene(v, m, et, block);
            const Frame off = ercube::prepareFrame(sc, c.volume, m);
            sc.render.space_leaping = true;
            const Frame on = ercube::prepareFrame(sc, c.volume, m);
            ASSERT_EQ(off.leap_block, 0);
            ASSERT_EQ(on.leap_block, block);
            const auto a = ercube::renderGolden(off, 2), b = ercube::renderGolden(on, 2);
            ASSERT_EQ(a.baseplane.rays, b.baseplane.rays);
            EXPECT_EQ(a.counts.samples_leapt, 0);
            EXPECT_EQ(b.leap.block, block);
            if (et == 0)
              EXPECT_EQ(b.counts.samples + b.counts.samples_leapt, a.counts.samples);
            else
              EXPECT_LE(b.counts.samples, a.counts.samples);
            leapt += b.counts.samples_leapt;
            ++frames;
          }
  EXPECT_EQ(frames, 3 * 3 * 6 * 3);
  EXPECT_GT(leapt, 0);
}

// The comparison above can fail: a table that calls one readable, non-transparent block
// transparent changes the frame.
TEST(Leap, AWrongTableChangesTheFrame) {
  const int N = 24;
  const Volume vol = ercube::makeSphere({N, N, N}, 8);
  Scene sc = leapScene(views(N)[0], Method::Er, 0, 4);
  sc.render.space_leaping = true;
  const Frame f = ercube::prepareFrame(sc, vol, Method::Er);
  const LeapTable right = ercube::buildLeapTable(SliceView(vol, f.geometry.frame), 4, f.classification);
  const auto reference = ercube::renderGolden(f, 2, &right);
  int tried = 0, changed = 0;
  for (size_t i = 0; i < right.transparent.size() && changed == 0; ++i) {
    if (right.transparent[i]) continue;
    LeapTable wrong = right;
    wrong.transparent[i] = 1;
    ++tried;
    if (ercube::renderGolden(f, 2, &wrong).baseplane.rays != reference.baseplane.rays) ++changed;
  }
  EXPECT_EQ(changed, 1) << "no single block's error reached the frame in " << tried << " tries";
}

TEST(Leap, SceneKeys) {
  auto expectError = [](const std::vector<std::string>& o, const std::string& part) {
    try {
      ercube::loadScene({}, o);
      ADD_FAILURE() << "no error for " << o.back();
    } catch (const ercube::Error& e) {
      EXPECT_NE(std::string(e.what()).find(part), std::string::npos) << e.what();
    }
  };
  expectError({"render.space_leaping=1"}, "render.space_leaping: expected true or false");
  expectError({"render.space_leaping=true", "render.classification=preintegrated"},
              "render.space_leaping: expected false");
  expectError({"render.space_leaping=true", "render.method=novins"}, "render.space_leaping: expected false");
  expectError({"arch.leap_block=0"}, "arch.leap_block: expected an integer in [1, 64]");
  expectError({"arch.leap_block=65"}, "arch.leap_block");
  const Scene s = ercube::loadScene({}, {"render.space_leaping=true", "arch.leap_block=16"});
  EXPECT_TRUE(s.render.space_leaping);
  EXPECT_FALSE(ercube::loadScene({}, {}).render.space_leaping);  // off by default
}

}  // namespace
