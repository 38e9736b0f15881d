// ER-Perspective at the image's resolution (render.method = "er-image", "er-image-f2b"; host/frame/geometry.h):
// the plan (ER where the image is minified, at least a ray a pixel in front of d* where it is
// magnified), the magnified views' targets against the other methods, the eye inside the volume,
// and the near plane.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <vector>

#include <fmt/format.h>

#include "host/util/error.h"
#include "host/frame/frame.h"
#include "host/frame/geometry.h"
#include "host/golden/golden.h"
#include "host/output/image.h"
#include "host/baselines/novins.h"
#include "host/baselines/reference.h"
#include "host/driver/run.h"
#include "host/scene/scene.h"
#include "rtl_model/numerics.h"
#include "tests/host/bound_tracker.h"

namespace ercube {
namespace {

using test::BoundTracker;
using test::compare;
using test::normalised;

Scene sceneOf(std::vector<std::string> o) { return loadScene("", o); }

double voxels(int64_t q16) { return std::ldexp(double(q16), -num::kPositionFracBits); }

// A cavity: the ramp's shell of densities 0.3 to 0.6 (13 to 22 voxels from the centre of a 64^3
// volume) is visible, its core and outside are clear, so an eye at the centre sees the wall around
// it, as an endoscope would.
const char* kCavityTransfer =
    "transfer.points=[[0,0,0,0,0],[0.3,0,0,0,0],[0.4,1,0.6,0.3,0.6],[0.5,0.9,0.8,0.5,0.6],[0.6,0,0,0,0],[1,0,0,0,0]]";

// The two magnified views (a pixel smaller than a voxel at the front).
struct View {
  const char* name;
  std::vector<std::string> overrides;
};
std::vector<View> magnifiedViews() {
  return {
      {"ramp64 eye 6 in front, 120 deg, 96^2",
       {"volume.generator=\"ramp\"", "volume.size=[64,64,64]", "camera.eye=[32,32,-6]", "camera.look_at=[32,32,32]",
        "camera.fov_deg=120", "camera.image=[96,96]"}},
      {"neuron40 eye 5 in front, 100 deg, 160^2",
       {"volume.generator=\"neuron\"", "volume.size=[40,40,40]", "camera.eye=[20,20,-5]", "camera.look_at=[20,20,20]",
        "camera.fov_deg=100", "camera.image=[160,160]"}},
  };
}

std::vector<std::string> with(std::vector<std::string> o, std::vector<std::string> more) {
  o.insert(o.end(), more.begin(), more.end());
  return o;
}

// Where ER already has a ray per pixel at the front (d* <= 2 e_z), er-image is ER: the same
// plan register for register, the same baseplane and image bits.
TEST(ErImage, MinifiedViewIsThePapersEr) {
  const std::vector<std::vector<std::string>> views = {
      {"volume.size=[32,32,32]", "camera.eye=[16,16,-16]", "camera.look_at=[16,16,16]", "camera.image=[32,32]"},
      {"volume.size=[24,40,32]", "camera.eye=[50,10,12]", "camera.look_at=[12,20,16]", "camera.image=[24,20]",
       "camera.fov_deg=70", "render.base_rate=2"},
      {"volume.generator=\"neuron\"", "volume.size=[32,32,32]", "camera.eye=[16,16,-3]", "camera.look_at=[16,16,16]",
       "camera.fov_deg=140", "camera.image=[16,16]"},
  };
  for (const auto& o : views)
    for (auto [image, paper] :
         {std::pair{Method::ErImage, Method::Er}, {Method::ErImageFrontToBack, Method::ErFrontToBack}}) {
      SCOPED_TRACE(fmt::format("{} {}", o[1], methodName(image)));
      const Scene scene = sceneOf(o);
      const Volume vol = loadVolume(scene.volume, 8);
      const Frame a = prepareFrame(scene, vol, image), b = prepareFrame(scene, vol, paper);
      EXPECT_FALSE(a.plan.image_level);
      EXPECT_LE(2 * a.plan.region_start, 2 * a.geometry.e_z * (1 + 1e-12));
      ASSERT_EQ(a.plan.levels.size(), b.plan.levels.size());
      for (size_t i = 0; i < a.plan.levels.size(); ++i) {
        const Level &x = a.plan.levels[i], &y = b.plan.levels[i];
        EXPECT_EQ(x.lattice_depth, y.lattice_depth);
        EXPECT_EQ(x.phase, y.phase);
        EXPECT_EQ(std::tie(x.m_lo, x.m_hi, x.n_lo, x.n_hi), std::tie(y.m_lo, y.m_hi, y.n_lo, y.n_hi));
        ASSERT_EQ(x.slices.size(), y.slices.size());
        for (size_t k = 0; k < x.slices.size(); ++k) {
          const SliceSetup &p = x.slices[k], &q = y.slices[k];
          EXPECT_EQ(std::tie(p.slice, p.origin_u, p.origin_v, p.step, p.m_lo, p.m_hi, p.n_lo, p.n_hi),
                    std::tie(q.slice, q.origin_u, q.origin_v, q.step, q.m_lo, q.m_hi, q.n_lo, q.n_hi));
        }
      }
      const GoldenResult ga = renderGolden(a, 2), gb = renderGolden(b, 2);
      EXPECT_EQ(ga.baseplane.rays, gb.baseplane.rays);
      const auto ia = finalImage(baseplaneImage(ga.baseplane, ga.bits), a);
      const auto ib = finalImage(baseplaneImage(gb.baseplane, gb.bits), b);
      EXPECT_EQ(compareImages(ia, ib).max_abs, 0.0);
    }
}

// Magnified: in front of d* one level whose rays are at most a pixel's footprint apart in every
// slice (and no merge there); behind it the paper's regions, each lattice twice as deep as the last.
TEST(ErImage, AtLeastOneRayAPixelInFrontOfTheFootprintDepth) {
  for (const View& v : magnifiedViews())
    for (double rate : {1.0, 2.0}) {
      SCOPED_TRACE(fmt::format("{} base_rate {}", v.name, rate));
      const Scene scene = sceneOf(with(v.overrides, {fmt::format("render.base_rate={}", rate)}));
      const glm::ivec3 size = scene.volume.size;
      const Geometry g = computeGeometry(scene.camera, size, scene.source, Method::ErImage);
      const RayPlan plan = planRays(g, scene.camera, Method::ErImage, rate);
      const double t = pixelFootprintSlope(g, scene.camera), d_star = 1 / (t * rate);
      ASSERT_TRUE(plan.image_level);
      EXPECT_DOUBLE_EQ(plan.region_start, d_star / 2);
      const Level& front = plan.levels[0];
      EXPECT_DOUBLE_EQ(front.lattice_depth, d_star);
      int frontSlices = 0;
      for (const SliceSetup& ss : front.slices) {
        const double d = g.e_z + ss.slice;
        EXPECT_LT(d, d_star);
        EXPECT_LE(voxels(ss.step), t * d + 1e-4) << "slice " << ss.slice;  // at least a ray per pixel
        ++frontSlices;
      }
      // Every slice in front of d* is level 0's (no merges there).
      EXPECT_EQ(frontSlices, std::min(g.slices(), int(std::ceil(d_star - g.e_z))));
      for (size_t i = 1; i < plan.levels.size(); ++i) {
        EXPECT_DOUBLE_EQ(plan.levels[i].lattice_depth, d_star * std::ldexp(1.0, int(i)));
        for (const SliceSetup& ss : plan.levels[i].slices) {
          EXPECT_GE(g.e_z + ss.slice, d_star * std::ldexp(1.0, int(i) - 1) - 1e-9);
          EXPECT_LT(g.e_z + ss.slice, d_star * std::ldexp(1.0, int(i)));
        }
      }
      // The paper's ER has fewer rays than pixels at the front here (the reason for er-image).
      const RayPlan er = planRays(g, scene.camera, Method::Er, rate);
      EXPECT_GT(voxels(er.levels[0].slices.back().step), t * g.e_z);
    }
}

// The targets on the magnified views: er-image's rmse against the reference at most 0.7
// of ER's, and no method at base_rate 1, 2 or 4 both cheaper in samples and more than 10 % more
// accurate (er-image on the Pareto front of samples against error).
TEST(ErImage, MagnifiedViewsOnTheParetoFront) {
  for (const View& v : magnifiedViews()) {
    SCOPED_TRACE(v.name);
    const Scene base = sceneOf(with(v.overrides, {"render.threads=2"}));
    const Volume vol = loadVolume(base.volume, 8);
    const Volume fine = loadVolume(base.volume, kReferenceVoxelBits);
    Frame truth = prepareFrame(base, vol, Method::Er);
    truth.volume = &fine;
    const ReferenceImage ref = renderReference(truth, base.reference, 2);
    struct Point {
      std::string name;
      int64_t samples;
      double rmse;
    };
    auto measure = [&](Method m, double rate) {
      const Scene s = sceneOf(with(v.overrides, {"render.threads=2", fmt::format("render.base_rate={}", rate)}));
      const Frame f = prepareFrame(s, vol, m);
      OIIO::ImageBuf image;
      int64_t samples = 0;
      if (m == Method::Novins) {
        const NovinsResult n = renderNovins(f, 2);
        image = n.image;
        samples = n.counts.samples;
      } else {
        const GoldenResult gr = renderGolden(f, 2);
        image = finalImage(baseplaneImage(gr.baseplane, gr.bits), f);
        samples = gr.counts.samples;
      }
      return Point{fmt::format("{} at {}", methodName(m), rate), samples, compareImages(image, ref.image).rmse};
    };
    const Point mine = measure(Method::ErImage, 1), er = measure(Method::Er, 1);
    EXPECT_LE(mine.rmse, 0.7 * er.rmse) << "er " << er.rmse << ", er-image " << mine.rmse;
    for (Method m : {Method::Under, Method::Over, Method::Er, Method::ErFrontToBack, Method::Novins, Method::ErBox})
      for (double rate : {1.0, 2.0, 4.0}) {
        const Point p = measure(m, rate);
        EXPECT_FALSE(p.samples < mine.samples && p.rmse * 1.1 < mine.rmse)
            << p.name << ": " << p.samples << " samples, rmse " << p.rmse << " against er-image's " << mine.samples
            << " and " << mine.rmse;
      }
  }
}

// The eye inside the volume: on a voxel, at the centre looking along a diagonal, and at the centre
// looking along each axis both ways. The fixed-point frame stays within the error bound of the
// double-precision model (docs/numerics.md 9) and the final image close to the reference.
std::vector<View> insideViews(int n) {
  const double c = (n - 1) / 2.0;
  auto at = [&](glm::dvec3 eye, glm::dvec3 dir, const char* up = "[0,1,0]") {
    const glm::dvec3 look = eye + dir * double(n);
    return std::vector<std::string>{fmt::format("camera.eye=[{},{},{}]", eye.x, eye.y, eye.z),
                                    fmt::format("camera.look_at=[{},{},{}]", look.x, look.y, look.z),
                                    std::string("camera.up=") + up};
  };
  const glm::dvec3 centre(c);
  return {
      {"on a voxel", at(glm::dvec3(std::floor(c * 0.6), std::floor(c * 0.9), std::floor(c * 0.4)), {0, 0, 1})},
      {"centre, diagonal", with(at(centre, {1, 1, 1}), {"camera.fov_deg=30"})},
      {"centre, +x", at(centre, {1, 0, 0})},
      {"centre, -x", at(centre, {-1, 0, 0})},
      {"centre, +y", at(centre, {0, 1, 0}, "[0,0,1]")},
      {"centre, -y", at(centre, {0, -1, 0}, "[0,0,1]")},
      {"centre, +z", at(centre, {0, 0, 1})},
      {"centre, -z", at(centre, {0, 0, -1})},
  };
}

TEST(ErImage, EyeInsideTheVolume) {
  const int n = 32;
  for (const View& v : insideViews(n))
    for (Method m : {Method::ErImage, Method::ErImageFrontToBack}) {
      SCOPED_TRACE(fmt::format("{} {}", v.name, methodName(m)));
      const Scene scene = sceneOf(
          with(v.overrides, {"volume.generator=\"ramp\"", fmt::format("volume.size=[{0},{0},{0}]", n),
                             "camera.fov_deg=60", "camera.image=[32,32]", "render.threads=2", kCavityTransfer}));
      const Volume vol = loadVolume(scene.volume, 8);
      const Frame f = prepareFrame(scene, vol, m);
      EXPECT_TRUE(f.geometry.eye_inside);
      EXPECT_LT(f.geometry.e_z, 0);
      // No slice nearer than camera.near is sampled, and the ones behind it are.
      const GoldenResult golden = renderGolden(f, 2);
      for (int s = 0; s < f.geometry.slices(); ++s)
        if (f.geometry.e_z + s < scene.camera.near) {
          EXPECT_EQ(golden.counts.samples_per_slice[size_t(s)], 0) << s;
        }
      EXPECT_GT(golden.counts.samples, 0);
      const DoubleResult exact = renderDouble(f, 2);
      BoundTracker tracker(f);
      const auto cmp = compare(normalised(golden), exact.baseplane.rays, tracker.run());
      EXPECT_EQ(cmp.exceed, 0) << "worst err/bound " << cmp.worstRatio;
      EXPECT_GT(cmp.maxErr, 0);
      // Against the reference: the wall is seen, and where the slice-order frame and the reference
      // differ it is by the slices' sampling along the major axis: a few codes, 8 on the diagonal,
      // whose corner rays run 70 degrees off the major axis (docs/exploration.md).
      const auto image = finalImage(baseplaneImage(golden.baseplane, golden.bits), f);
      const ReferenceImage ref = renderReference(f, scene.reference, 2);
      const ImageError e = compareImages(image, ref.image);
      EXPECT_LT(e.rmse, 10.0);
      if (std::getenv("ERCUBE_NUMERICS_TABLE"))
        std::printf("| %s | %s | %lld | %.3f | %.3f |\n", v.name, methodName(m).c_str(),
                    static_cast<long long>(golden.counts.samples), e.rmse, cmp.worstRatio);
      EXPECT_GT(compareImages(image, OIIO::ImageBuf(image.spec())).rmse, 20.0) << "the wall is visible";
    }
}

// The paper's methods (and the image-order baselines) keep refusing an eye inside, with a message
// that names the methods which can render it.
TEST(ErImage, OtherMethodsRefuseAnEyeInside) {
  for (const char* m : {"er", "er-f2b", "under", "over", "novins", "er-box"}) {
    SCOPED_TRACE(m);
    const Scene scene = sceneOf({"volume.size=[32,32,32]", "camera.eye=[16,16,16]", "camera.look_at=[16,16,40]",
                                 fmt::format("render.method=\"{}\"", m)});
    try {
      checkFrame(scene, scene.volume.size, scene.render.method);
      ADD_FAILURE() << "accepted";
    } catch (const Error& e) {
      const std::string what = e.what();
      EXPECT_NE(what.find("camera.eye"), std::string::npos) << what;
      EXPECT_NE(what.find("\"er-image\""), std::string::npos) << what;
      EXPECT_NE(what.find(fmt::format("\"{}\" cannot render from inside", m)), std::string::npos) << what;
    }
  }
  // er-image accepts it, and refuses a volume wholly behind the near plane.
  const Scene ok = sceneOf(
      {"volume.size=[32,32,32]", "camera.eye=[16,16,16]", "camera.look_at=[16,16,40]", "render.method=\"er-image\""});
  EXPECT_NO_THROW(checkFrame(ok, ok.volume.size, ok.render.method));
  const Scene behind = sceneOf({"volume.size=[32,32,32]", "camera.eye=[16,16,30.5]", "camera.look_at=[16,16,40]",
                                "render.method=\"er-image\"", "camera.near=2"});
  EXPECT_THROW(checkFrame(behind, behind.volume.size, behind.render.method), Error);
}

// camera.near clips the slices nearer than it along the major axis, in the slice-order methods and
// in the reference alike: a near plane at 8 cuts the front third off the ramp's ball.
TEST(CameraNear, ClipsTheSlicesInFrontOfIt) {
  const std::vector<std::string> o = {"volume.generator=\"ramp\"", "volume.size=[24,24,24]", "camera.eye=[12,12,-2]",
                                      "camera.look_at=[12,12,12]", "camera.fov_deg=60",      "camera.image=[24,24]",
                                      "render.threads=2"};
  for (Method m : {Method::Er, Method::Under, Method::ErImageFrontToBack}) {
    SCOPED_TRACE(methodName(m));
    const Scene open = sceneOf(o), clipped = sceneOf(with(o, {"camera.near=8"}));
    const Volume vol = loadVolume(open.volume, 8);
    const Frame a = prepareFrame(open, vol, m), b = prepareFrame(clipped, vol, m);
    const GoldenResult ga = renderGolden(a, 2), gb = renderGolden(b, 2);
    for (int s = 0; s < 6; ++s) {
      EXPECT_GT(ga.counts.samples_per_slice[size_t(s)], 0) << s;
      EXPECT_EQ(gb.counts.samples_per_slice[size_t(s)], 0) << s;  // depths 2 to 7
    }
    EXPECT_GT(gb.counts.samples_per_slice[6], 0);
  }
  const Scene open = sceneOf(o), clipped = sceneOf(with(o, {"camera.near=8"}));
  const Volume vol = loadVolume(open.volume, 16);
  const Frame a = prepareFrame(open, vol, Method::Er), b = prepareFrame(clipped, vol, Method::Er);
  const ReferenceImage ra = renderReference(a, open.reference, 2);
  const ReferenceImage rb = renderReference(b, clipped.reference, 2);
  EXPECT_GT(compareImages(ra.image, rb.image).rmse, 10.0);
  const Scene openImage = sceneOf(with(o, {"render.method=\"er-image\""}));
  const Scene clippedImage = sceneOf(with(o, {"render.method=\"er-image\"", "camera.near=8"}));
  const auto ia = renderScene(openImage, false)->image, ib = renderScene(clippedImage, false)->image;
  EXPECT_GT(compareImages(ia, ib).rmse, 10.0);
  // Each frame is near its own reference (a magnified view: er-image), far from the other one.
  EXPECT_LT(compareImages(ib, rb.image).rmse, 0.5 * compareImages(ib, ra.image).rmse);
  EXPECT_LT(compareImages(ia, ra.image).rmse, 0.5 * compareImages(ia, rb.image).rmse);
}

}  // namespace
}  // namespace ercube
