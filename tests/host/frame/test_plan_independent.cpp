// The frame plan checked independently of the planner. The golden model and the array share the
// plan (slice origins, steps and ray windows), so a bug in it would pass the bit-exact check;
// these tests take the plan planRays made and check it against the camera with their own
// geometry (the eye, pixel rays and the volume box computed here with GLM):
//
// * every ray's planned sample positions lie on one line through the eye, within the rounding of
//   the Q47.16 position format;
// * the front level's rays (the baseplane) cover every pixel whose ray meets the volume, where
//   that ray crosses the front face, to within one ray spacing (the warp filter's support);
// * each slice samples exactly the rays inside the volume and within two voxels of the view's
//   frustum (its window: neither clamped short nor a margin too wide);
// * ER's samples per slice lie between N² and 4N² when the whole volume is in view (§3.3,
//   Eqs. 13 and 14).
//
// Each check is also run on a plan broken on purpose (windows clamped to a third or by one ray,
// a margin one ray too wide, a level's margin a quarter of the face short, an origin off by a
// few units of the format) and must fail.
#include <gtest/gtest.h>

#include <cmath>
#include <string>
#include <vector>

#include <glm/geometric.hpp>
#include <glm/trigonometric.hpp>

#include "host/frame/geometry.h"
#include "host/scene/scene.h"
#include "rtl_model/numerics.h"

namespace ercube {
namespace {

struct View {
  std::string name;
  glm::dvec3 eye, look_at, up{0, 1, 0};
  double fov;
  glm::ivec3 size{32, 32, 32};
  glm::ivec2 image{48, 40};
};

std::vector<View> views() {
  return {{"-z close wide", {15.5, 15.5, -3}, {15.5, 15.5, 15.5}, {0, 1, 0}, 127},
          {"-z far narrow", {15.5, 15.5, -90}, {15.5, 15.5, 15.5}, {0, 1, 0}, 25},
          {"+x oblique", {70, 10, 20}, {15.5, 15.5, 15.5}, {0, 1, 0}, 60},
          {"-y", {12, -20, 18}, {15.5, 15.5, 15.5}, {0, 0, 1}, 90},
          {"+z off axis, not cubic", {5, 28, 60}, {12, 10, 9}, {0, 1, 0}, 80, {24, 20, 18}, {37, 53}}};
}

Camera cameraOf(const View& v) {
  Camera c;
  c.eye = v.eye;
  c.look_at = v.look_at;
  c.up = v.up;
  c.fov_deg = v.fov;
  c.image = v.image;
  return c;
}

// The eye in slice coordinates, from the frame's permutation and flip (not from Geometry).
glm::dvec3 eyeInSlices(const Geometry& g, glm::dvec3 eye) {
  const auto& f = g.frame;
  return {eye[f.axis[0]], eye[f.axis[1]], f.flip_s ? (f.dims.z - 1) - eye[f.axis[2]] : eye[f.axis[2]]};
}

double toVoxels(int64_t q) { return std::ldexp(double(q), -num::kPositionFracBits); }

// Violations of "every ray's samples lie on a line through the eye": for each sample, the ray's
// direction (position - eye) / depth must agree with that of the ray's first sample in the level.
int raysOffTheirLine(const RayPlan& plan, glm::dvec3 eye) {
  int bad = 0;
  for (const Level& l : plan.levels) {
    const int w = l.width(), h = l.height();
    if (w <= 0 || h <= 0) continue;
    std::vector<glm::dvec2> dir(size_t(w) * size_t(h), glm::dvec2(NAN));
    std::vector<double> tol(dir.size(), 0);
    for (const SliceSetup& s : l.slices)
      for (int n = s.n_lo; n <= s.n_hi; ++n)
        for (int m = s.m_lo; m <= s.m_hi; ++m) {
          const double depth = s.slice - eye.z;
          const glm::dvec2 p(toVoxels(s.origin_u + m * s.step), toVoxels(s.origin_v + n * s.step));
          const glm::dvec2 d = (p - glm::dvec2(eye)) / depth;
          // Rounding: origin and step to 2^-17 each, the step scaled by |m| or |n|.
          const double t = std::ldexp(1.0, -17) * (2 + std::abs(m) + std::abs(n)) / depth;
          const size_t i = size_t(n - l.n_lo) * size_t(w) + size_t(m - l.m_lo);
          if (std::isnan(dir[i].x)) {
            dir[i] = d;
            tol[i] = t;
          } else if (std::abs(d.x - dir[i].x) > t + tol[i] + 1e-12 || std::abs(d.y - dir[i].y) > t + tol[i] + 1e-12) {
            ++bad;
          }
        }
  }
  return bad;
}

// Pixels whose ray meets the volume but crosses the front face outside the baseplane's rays.
int pixelsOffTheBaseplane(const RayPlan& plan, const Geometry& g, const Camera& c) {
  const glm::dvec3 forward = glm::normalize(c.look_at - c.eye);
  const glm::dvec3 right = glm::normalize(glm::cross(c.up, forward));
  const glm::dvec3 up = glm::cross(forward, right);
  const double t = std::tan(glm::radians(c.fov_deg) / 2), aspect = double(c.image.x) / c.image.y;
  const glm::dvec3 hi = glm::dvec3(g.volume_size) - 1.0;
  const glm::dvec3 eye = eyeInSlices(g, c.eye);
  const Level& front = plan.levels.front();
  const double sp = plan.baseplaneSpacing;
  const glm::dvec2 lo = plan.baseplaneOrigin, top = lo + glm::dvec2(front.width() - 1, front.height() - 1) * sp;
  int bad = 0;
  for (int j = 0; j < c.image.y; ++j)
    for (int i = 0; i < c.image.x; ++i) {
      const glm::dvec3 d =
          forward + (2 * (i + 0.5) / c.image.x - 1) * t * aspect * right + (1 - 2 * (j + 0.5) / c.image.y) * t * up;
      // Slab test against the volume's box [0, size - 1].
      double t0 = 0, t1 = 1e300;
      for (int k = 0; k < 3; ++k) {
        if (std::abs(d[k]) < 1e-12) {
          if (c.eye[k] < 0 || c.eye[k] > hi[k]) t1 = -1;
          continue;
        }
        double a = (0 - c.eye[k]) / d[k], b = (hi[k] - c.eye[k]) / d[k];
        if (a > b) std::swap(a, b);
        t0 = std::max(t0, a);
        t1 = std::min(t1, b);
      }
      if (t1 <= t0) continue;  // misses the volume
      // Where the pixel's ray crosses the front face s = 0, in slice coordinates.
      glm::dvec3 ds = {d[g.frame.axis[0]], d[g.frame.axis[1]],
                       g.frame.flip_s ? -d[g.frame.axis[2]] : d[g.frame.axis[2]]};
      const double k = (0 - eye.z) / ds.z;
      const glm::dvec2 p = glm::dvec2(eye) + k * glm::dvec2(ds);
      // Covered: within one ray spacing of the lattice, the support of the warp's triangle
      // filter. (Where the face's last voxel column lies beyond the last ray, as the bilinear
      // samples need a voxel on each side, the warp blends the last ray with black there.)
      const double eps = sp + 1e-9 * (1 + std::abs(p.x) + std::abs(p.y));
      if (p.x < lo.x - eps || p.x > top.x + eps || p.y < lo.y - eps || p.y > top.y + eps) ++bad;
    }
  return bad;
}

// Slices whose ER samples fall outside [N^2, 4 N^2] (N^2: the slice's voxels, one ray per voxel
// column at least, two along each axis at most).
int slicesOutsideTheBounds(const RayPlan& plan, glm::ivec3 dims) {
  const std::vector<int64_t> perSlice = plan.samplesPerSlice(dims.z);
  const int64_t area = int64_t(dims.x) * dims.y;
  int bad = 0;
  for (int64_t n : perSlice) bad += n < area || n > 4 * area;
  return bad;
}

// Runs `check` on the plan of every view of views() and every method.
template <class Check>
void forEveryPlan(Check check) {
  for (const View& v : views())
    for (Method m : {Method::Er, Method::Under, Method::Over, Method::ErFrontToBack}) {
      SCOPED_TRACE(v.name + " " + methodName(m));
      const Camera c = cameraOf(v);
      const Geometry g = computeGeometry(c, v.size, "test");
      check(c, g, planRays(g, c, m, 1));
    }
}

// Disagreements with "a slice samples exactly the rays whose position lies inside the volume and
// within two voxels of the view's frustum" (the margin keeps the rays whose merged tails reach
// into the frustum, §2.3): for every slice, the rays just inside and just outside its window,
// along u and along v. The frustum is the image's corner rays at the slice's depth, computed here.
int windowDisagreements(const RayPlan& plan, const Geometry& g, const Camera& c) {
  const glm::dvec3 forward = glm::normalize(c.look_at - c.eye);
  const glm::dvec3 right = glm::normalize(glm::cross(c.up, forward));
  const glm::dvec3 up = glm::cross(forward, right);
  const double t = std::tan(glm::radians(c.fov_deg) / 2), aspect = double(c.image.x) / c.image.y;
  const glm::dvec3 eye = eyeInSlices(g, c.eye);
  const glm::dvec2 last(g.frame.dims.x - 1.0, g.frame.dims.y - 1.0);
  int bad = 0;
  for (const Level& l : plan.levels)
    for (const SliceSetup& sl : l.slices) {
      const double depth = sl.slice - eye.z;
      glm::dvec2 lo(1e300), hi(-1e300);
      for (double sx : {-1.0, 1.0})
        for (double sy : {-1.0, 1.0}) {
          const glm::dvec3 d = forward + sx * t * aspect * right + sy * t * up;
          const glm::dvec3 ds = {d[g.frame.axis[0]], d[g.frame.axis[1]],
                                 g.frame.flip_s ? -d[g.frame.axis[2]] : d[g.frame.axis[2]]};
          const glm::dvec2 p = glm::dvec2(eye) + depth * glm::dvec2(ds) / ds.z;
          lo = glm::min(lo, p);
          hi = glm::max(hi, p);
        }
      const glm::dvec2 a = glm::max(glm::dvec2(0), lo - 2.0), b = glm::min(last, hi + 2.0);
      if (a.x > b.x || a.y > b.y) {
        bad += !(sl.m_hi < sl.m_lo || sl.n_hi < sl.n_lo);  // nothing to sample: an empty window
        continue;
      }
      for (int axis = 0; axis < 2; ++axis) {
        const int64_t origin = axis == 0 ? sl.origin_u : sl.origin_v;
        const int wlo = axis == 0 ? sl.m_lo : sl.n_lo, whi = axis == 0 ? sl.m_hi : sl.n_hi;
        for (int i = wlo - 2; i <= whi + 2; ++i) {
          const double p = toVoxels(origin + int64_t(i) * sl.step);
          // Rays within the position format's rounding of a bound may fall either way.
          if (std::abs(p - a[axis]) < 1e-4 || std::abs(p - b[axis]) < 1e-4) continue;
          const bool inside = p >= a[axis] && p <= b[axis];
          bad += inside != (i >= wlo && i <= whi);
        }
      }
    }
  return bad;
}

TEST(PlanIndependent, EachSliceSamplesExactlyTheRaysInsideTheVolumeNearTheFrustum) {
  forEveryPlan([](const Camera& c, const Geometry& g, const RayPlan& plan) {
    EXPECT_EQ(windowDisagreements(plan, g, c), 0);
    // Broken on purpose: a window clamped one ray short, and a margin one ray too wide, in one
    // slice of the middle level.
    for (int edit : {0, 1}) {
      RayPlan broken = plan;
      Level& l = broken.levels[broken.levels.size() / 2];
      ASSERT_FALSE(l.slices.empty());
      SliceSetup& sl = l.slices[l.slices.size() / 2];
      if (sl.m_hi < sl.m_lo) continue;
      if (edit == 0)
        sl.m_hi -= 1;
      else
        sl.n_lo -= 1;
      EXPECT_GT(windowDisagreements(broken, g, c), 0) << (edit == 0 ? "clamped" : "margin");
    }
  });
}

TEST(PlanIndependent, EveryRayLiesOnALineThroughTheEye) {
  forEveryPlan([](const Camera& c, const Geometry& g, const RayPlan& plan) {
    EXPECT_NEAR(glm::length(eyeInSlices(g, c.eye) - g.eye_slice), 0, 1e-12);
    EXPECT_EQ(raysOffTheirLine(plan, eyeInSlices(g, c.eye)), 0);
    // Broken on purpose: one slice's origin a few units of the format off.
    RayPlan broken = plan;
    for (Level& l : broken.levels)
      if (l.slices.size() >= 2) {
        l.slices[l.slices.size() / 2].origin_u += 40;
        break;
      }
    EXPECT_GT(raysOffTheirLine(broken, eyeInSlices(g, c.eye)), 0);
  });
}

TEST(PlanIndependent, TheBaseplaneCoversEveryPixelThatSeesTheVolume) {
  forEveryPlan([](const Camera& c, const Geometry& g, const RayPlan& plan) {
    EXPECT_EQ(pixelsOffTheBaseplane(plan, g, c), 0);
    // Broken on purpose: the front level's margin a quarter of the face short on the right.
    RayPlan broken = plan;
    broken.levels.front().m_hi -= int(std::ceil(g.frame.dims.x / 4.0 / plan.baseplaneSpacing));
    EXPECT_GT(pixelsOffTheBaseplane(broken, g, c), 0);
  });
}

TEST(PlanIndependent, ErSamplesPerSliceLieBetweenNSquaredAndFourNSquared) {
  // The whole volume in view, every slice entirely: the bounds of Eqs. 13 and 14 hold per slice.
  for (const View& v : {View{"-z", {15.5, 15.5, -8}, {15.5, 15.5, 15.5}, {0, 1, 0}, 127},
                        View{"+x far", {120, 15.5, 15.5}, {15.5, 15.5, 15.5}, {0, 1, 0}, 40}}) {
    SCOPED_TRACE(v.name);
    const Camera c = cameraOf(v);
    const Geometry g = computeGeometry(c, v.size, "test");
    const RayPlan plan = planRays(g, c, Method::Er, 1);
    EXPECT_EQ(slicesOutsideTheBounds(plan, g.frame.dims), 0);
    // Broken on purpose: every slice's window clamped to a third of its rays along u.
    RayPlan broken = plan;
    for (Level& l : broken.levels)
      for (SliceSetup& s : l.slices) s.m_hi = s.m_lo + (s.m_hi - s.m_lo) / 3;
    EXPECT_GT(slicesOutsideTheBounds(broken, g.frame.dims), 0);
  }
}

}  // namespace
}  // namespace ercube
