// The golden model as a library of its own (ercube_golden, host/CMakeLists.txt): this test links
// nothing of ercube but that library, so the frame below is built by hand, without a scene file,
// a volume reader or the array. A call from the golden model into any of those would fail to link.
#include <gtest/gtest.h>

#include <cmath>

#include "host/frame/frame.h"
#include "host/golden/golden.h"

namespace {

using ercube::Method;

// A solid ball of density 0.6 in a 24³ volume, and the view of the default scene's kind.
ercube::Volume ball() {
  ercube::Volume v;
  v.size = {24, 24, 24};
  v.bits = 8;
  v.voxels.resize(size_t(24 * 24 * 24));
  for (int z = 0; z < 24; ++z)
    for (int y = 0; y < 24; ++y)
      for (int x = 0; x < 24; ++x) {
        const double r = std::hypot(x - 11.5, y - 11.5, z - 11.5);
        v.voxels[v.index(x, y, z)] = r < 8 ? uint16_t(0.6 * v.maxValue()) : 0;
      }
  return v;
}

ercube::Frame frameOf(const ercube::Volume& v, Method method) {
  ercube::Frame f;
  f.volume = &v;
  f.camera.eye = {11.5, 11.5, -30};
  f.camera.look_at = {11.5, 11.5, 11.5};
  f.camera.fov_deg = 40;
  f.camera.image = {32, 32};
  f.geometry = ercube::computeGeometry(f.camera, v.size, "test", method);
  f.plan = ercube::planRays(f.geometry, f.camera, method, 1.0);
  f.datapath.voxel_bits = v.bits;
  f.transfer = {{0.0, {0, 0, 0, 0}}, {0.5, {1, 0.6, 0.3, 0.5}}, {1.0, {1, 1, 1, 1}}};
  f.classification = ercube::buildClassificationLut(f.transfer, f.datapath);
  f.phong = ercube::phongModel(ercube::Light{}, f.camera, f.geometry);
  f.shading = ercube::buildShadingLut(f.phong, f.datapath);
  return f;
}

TEST(GoldenLibrary, RendersAHandBuiltFrameOnItsOwn) {
  const ercube::Volume v = ball();
  for (Method m : {Method::Er, Method::ErFrontToBack}) {
    SCOPED_TRACE(ercube::methodName(m));
    const ercube::Frame f = frameOf(v, m);
    const ercube::GoldenResult one = ercube::renderGolden(f, 1), two = ercube::renderGolden(f, 2);
    // Every planned sample taken (no leaping, no termination), and the same bits on any thread count.
    EXPECT_EQ(one.counts.samples, f.plan.samples());
    EXPECT_EQ(one.baseplane.rays, two.baseplane.rays);
    // The ball is seen through the middle of the baseplane, and nothing is seen at its corner.
    const auto& b = one.baseplane;
    ASSERT_GT(b.width, 2);
    EXPECT_GT(b.at(b.width / 2, b.height / 2)[3], 0u);
    EXPECT_EQ(b.at(0, 0)[3], 0u);
  }
}

}  // namespace
