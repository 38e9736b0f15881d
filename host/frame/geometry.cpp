#include "host/frame/geometry.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include <fmt/format.h>
#include <glm/geometric.hpp>
#include <glm/trigonometric.hpp>

#include "host/util/error.h"
#include "rtl_model/numerics.h"

namespace ercube {

glm::ivec3 SliceFrame::toVolume(int u, int v, int s) const {
  glm::ivec3 p;
  p[axis[0]] = u;
  p[axis[1]] = v;
  p[axis[2]] = flip_s ? dims.z - 1 - s : s;
  return p;
}

glm::dvec3 SliceFrame::pointToSlice(glm::dvec3 w) const {
  return {w[axis[0]], w[axis[1]], flip_s ? (dims.z - 1) - w[axis[2]] : w[axis[2]]};
}

glm::dvec3 SliceFrame::dirToSlice(glm::dvec3 d) const {
  return {d[axis[0]], d[axis[1]], flip_s ? -d[axis[2]] : d[axis[2]]};
}

std::vector<Region> regionBoundaries(double e_z, int slices) { return regionBoundaries(e_z, slices, e_z); }

std::vector<Region> regionBoundaries(double e_z, int slices, double start) {
  std::vector<Region> regions;
  for (int i = 0;; ++i) {
    // Region i holds depths d = e_z + s in [start 2^i, start 2^(i+1)).
    const double front = start * std::ldexp(1.0, i) - e_z;
    const double rear = start * std::ldexp(1.0, i + 1) - e_z;
    const int first = i == 0 ? 0 : static_cast<int>(std::ceil(front));
    const int last = std::min(static_cast<int>(std::ceil(rear)) - 1, slices - 1);
    regions.push_back({first, last, start * std::ldexp(1.0, i + 1)});
    if (rear > slices - 1) break;
  }
  return regions;
}

CameraBasis cameraBasis(const Camera& c, const std::string& source) {
  CameraBasis b;
  const glm::dvec3 view = c.look_at - c.eye;
  if (glm::length(view) < 1e-9) throw Error(fmt::format("{}: camera.look_at: must differ from camera.eye", source));
  b.forward = glm::normalize(view);
  // Volume coordinates are left-handed as seen by the viewer: x right, y up, z away.
  const glm::dvec3 right = glm::cross(c.up, b.forward);
  if (glm::length(right) < 1e-9)
    throw Error(fmt::format("{}: camera.up: must not be parallel to the view direction", source));
  b.right = glm::normalize(right);
  b.up = glm::cross(b.forward, b.right);
  b.tan_half_fov = std::tan(glm::radians(c.fov_deg) / 2);
  b.aspect = double(c.image.x) / c.image.y;
  return b;
}

glm::dvec3 CameraBasis::direction(double px, double py, glm::ivec2 image) const {
  const double cx = (2 * px / image.x - 1) * tan_half_fov * aspect;
  const double cy = (1 - 2 * py / image.y) * tan_half_fov;
  return forward + cx * right + cy * up;
}

namespace {

bool insideBox(glm::dvec3 p, glm::ivec3 size) {
  for (int a = 0; a < 3; ++a)
    if (p[a] < 0 || p[a] > size[a] - 1) return false;
  return true;
}

}  // namespace

Geometry computeGeometry(const Camera& camera, glm::ivec3 size, const std::string& source, Method method) {
  constexpr double kMinEz = 0.25;
  const glm::dvec3 view = camera.look_at - camera.eye;
  Geometry g;
  g.volume_size = size;
  g.near = camera.near;
  double best = -1;
  for (int a = 0; a < 3; ++a) {
    double e = -1;
    bool flip = false;
    if (camera.eye[a] < 0 && view[a] > 0) e = -camera.eye[a];
    if (camera.eye[a] > size[a] - 1 && view[a] < 0) {
      e = camera.eye[a] - (size[a] - 1);
      flip = true;
    }
    if (e < kMinEz) continue;
    if (std::abs(view[a]) > best) {
      best = std::abs(view[a]);
      g.major_axis = a;
      g.e_z = e;
      g.frame.flip_s = flip;
    }
  }
  if (best < 0 && followsImage(method)) {
    // The eye inside (or at) the volume: slices along the view's largest component, from the
    // eye's own slice on; the near plane clips the ones behind and right at the eye.
    for (int a = 0; a < 3; ++a)
      if (std::abs(view[a]) > best) {
        best = std::abs(view[a]);
        g.major_axis = a;
      }
    const int a = g.major_axis;
    g.frame.flip_s = view[a] < 0;
    g.e_z = g.frame.flip_s ? camera.eye[a] - (size[a] - 1) : -camera.eye[a];
    g.eye_inside = true;
    if (g.e_z + size[a] - 1 < g.near)
      throw Error(
          fmt::format("{}: camera.near: the volume lies behind the near plane ({} voxels in front of the eye "
                      "along {}), expected a view toward it",
                      source, g.near, "xyz"[a]));
  }
  if (best < 0)
    throw Error(
        fmt::format("{}: camera.eye: expected a point at least {} voxel outside the volume "
                    "[0, {}]x[0, {}]x[0, {}] and looking toward it, got [{}, {}, {}]{}",
                    source, kMinEz, size.x - 1, size.y - 1, size.z - 1, camera.eye.x, camera.eye.y, camera.eye.z,
                    insideBox(camera.eye, size) ? fmt::format(" (render.method \"{}\" cannot render from inside the "
                                                              "volume: \"er-image\" or \"er-image-f2b\" can)",
                                                              methodName(method))
                                                : ""));
  // u and v keep the image upright for the usual views: z-major (x, y), x-major (z, y), y-major (x, z).
  static constexpr int kAxes[3][3] = {{2, 1, 0}, {0, 2, 1}, {0, 1, 2}};
  for (int i = 0; i < 3; ++i) g.frame.axis[i] = kAxes[g.major_axis][i];
  g.frame.dims = {size[g.frame.axis[0]], size[g.frame.axis[1]], size[g.frame.axis[2]]};
  g.eye_slice = g.frame.pointToSlice(camera.eye);
  g.regions = regionBoundaries(g.e_z, g.slices(), g.frontDepth());
  return g;
}

double pixelFootprintSlope(const Geometry& g, const Camera& camera) {
  // Sampled on a 9 x 9 grid of image points, corners included: the footprint varies smoothly
  // (a homography), so its minimum over the image lies close to one of them.
  constexpr int kGrid = 8;
  const CameraBasis b = cameraBasis(camera, "");
  auto slope = [&](double x, double y, glm::dvec2& out) {
    const glm::dvec3 d = g.frame.dirToSlice(b.direction(x, y, camera.image));
    if (d.z <= 1e-9) return false;
    out = {d.x / d.z, d.y / d.z};
    return true;
  };
  double t = std::numeric_limits<double>::infinity();
  for (int i = 0; i <= kGrid; ++i)
    for (int j = 0; j <= kGrid; ++j) {
      const double x = 0.5 + (camera.image.x - 1.0) * i / kGrid, y = 0.5 + (camera.image.y - 1.0) * j / kGrid;
      glm::dvec2 c, px, py;
      if (!slope(x, y, c) || !slope(x + 1, y, px) || !slope(x, y + 1, py)) continue;
      t = std::min({t, glm::length(px - c), glm::length(py - c)});
    }
  return t;
}

namespace {

int64_t toFixed(double x) { return static_cast<int64_t>(std::llround(std::ldexp(x, num::kPositionFracBits))); }

// The camera frustum's footprint on the plane at depth d, as an axis-aligned rectangle in (u, v);
// unbounded when the field of view reaches past 90 degrees from the major axis.
struct Footprint {
  double u_lo, u_hi, v_lo, v_hi;
};

Footprint frustumFootprint(const Geometry& g, const Camera& camera, double d) {
  constexpr double kInf = std::numeric_limits<double>::infinity();
  const CameraBasis b = cameraBasis(camera, "");
  Footprint f{kInf, -kInf, kInf, -kInf};
  for (double px : {0.0, double(camera.image.x)})
    for (double py : {0.0, double(camera.image.y)}) {
      const glm::dvec3 dir = g.frame.dirToSlice(b.direction(px, py, camera.image));
      if (dir.z <= 1e-9) return {-kInf, kInf, -kInf, kInf};
      const double u = g.eye_slice.x + d * dir.x / dir.z, v = g.eye_slice.y + d * dir.y / dir.z;
      f = {std::min(f.u_lo, u), std::max(f.u_hi, u), std::min(f.v_lo, v), std::max(f.v_hi, v)};
    }
  return f;
}

// The ray-index window [lo, hi] whose positions origin + i * step lie in [a, b] (Q47.16).
void window(int64_t origin, int64_t step, int64_t a, int64_t b, int& lo, int& hi) {
  lo = static_cast<int>(num::ceilDiv(a - origin, step));
  hi = static_cast<int>(num::floorDiv(b - origin, step));
}

SliceSetup setupSlice(const Geometry& g, const Camera& camera, const Level& level, double rate, int s) {
  // A margin of two voxels keeps rays whose merged tails reach into the frustum (§2.3).
  constexpr double kFrustumMargin = 2;
  const double d = g.e_z + s;
  SliceSetup ss;
  ss.slice = s;
  ss.origin_u = toFixed(g.eye_slice.x + level.phase.x * d / level.lattice_depth);
  ss.origin_v = toFixed(g.eye_slice.y + level.phase.y * d / level.lattice_depth);
  ss.step = toFixed(d / (level.lattice_depth * rate));
  if (g.clipped(s)) return ss;  // in front of the near plane: empty window
  const Footprint f = frustumFootprint(g, camera, d);
  const double u_lo = std::max(0.0, f.u_lo - kFrustumMargin),
               u_hi = std::min(g.frame.dims.x - 1.0, f.u_hi + kFrustumMargin);
  const double v_lo = std::max(0.0, f.v_lo - kFrustumMargin),
               v_hi = std::min(g.frame.dims.y - 1.0, f.v_hi + kFrustumMargin);
  if (u_lo > u_hi || v_lo > v_hi) return ss;  // empty window
  window(ss.origin_u, ss.step, toFixed(u_lo), toFixed(u_hi), ss.m_lo, ss.m_hi);
  window(ss.origin_v, ss.step, toFixed(v_lo), toFixed(v_hi), ss.n_lo, ss.n_hi);
  return ss;
}

void hull(Level& l, int m_lo, int m_hi, int n_lo, int n_hi) {
  if (m_lo > m_hi || n_lo > n_hi) return;
  if (l.m_lo > l.m_hi) {
    l.m_lo = m_lo;
    l.m_hi = m_hi;
    l.n_lo = n_lo;
    l.n_hi = n_hi;
    return;
  }
  l.m_lo = std::min(l.m_lo, m_lo);
  l.m_hi = std::max(l.m_hi, m_hi);
  l.n_lo = std::min(l.n_lo, n_lo);
  l.n_hi = std::max(l.n_hi, n_hi);
}

// One level of a method's lattice before any merge rule: the depth its rays are spaced for, and
// the slices it samples.
struct Span {
  double depth;
  int first, last;
};

// The levels a method casts, rear depth and slices each. er-image also sets where its regions
// start and whether its front level is at the image's density.
std::vector<Span> levelSpans(const Geometry& g, const Camera& camera, Method method, double rate, RayPlan& plan) {
  const int n = g.slices();
  std::vector<Span> spans;
  switch (method) {
    case Method::Under:
    case Method::Novins:  // image order (host/baselines/novins.cpp): the plan only frames the baseplane
      spans.push_back({g.e_z, 0, n - 1});
      break;
    case Method::Over:
      spans.push_back({g.e_z + n - 1, 0, n - 1});
      break;
    case Method::Er:
    case Method::ErBox:  // the same regions and lattice as ER; only the merge filter differs
    case Method::ErFrontToBack:
    case Method::OverBartlett:  // ER's lattices, rearranged in bartlettLevels
      for (const Region& r : g.regions) spans.push_back({r.rear_depth, r.first_slice, r.last_slice});
      break;
    case Method::ErImage:
    case Method::ErImageFrontToBack: {
      // Regions from d* / 2, so that level 0's lattice depth is d* (rays t d apart), unless ER's
      // own front region is already that dense (host/frame/geometry.h).
      const double d_star = 1 / (pixelFootprintSlope(g, camera) * rate);
      plan.region_start = std::max(g.frontDepth(), d_star / 2);
      plan.image_level = plan.region_start > g.frontDepth();
      for (const Region& r : regionBoundaries(g.e_z, n, plan.region_start))
        spans.push_back({r.rear_depth, r.first_slice, r.last_slice});
      break;
    }
  }
  return spans;
}

// Slices last .. first of level l, rear to front, each window added to the level's hull.
void addSlices(Level& l, const Geometry& g, const Camera& camera, double rate, int first, int last) {
  for (int s = last; s >= first; --s) {
    l.slices.push_back(setupSlice(g, camera, l, rate, s));
    const auto& ss = l.slices.back();
    hull(l, ss.m_lo, ss.m_hi, ss.n_lo, ss.n_hi);
  }
}

// The rays each level must hold beyond its own samples, so that the rays next to it find theirs.
void keepNeighbourRays(RayPlan& plan, Method method) {
  const int levels = static_cast<int>(plan.levels.size());
  if (method == Method::Er || method == Method::ErBox || method == Method::ErImage) {
    // A merged ray collects children 2m-1 .. 2m+1: keep every parent of a ray that holds samples.
    for (int i = levels - 1; i > 0; --i) {
      const Level& c = plan.levels[i];
      if (c.m_lo > c.m_hi) continue;
      hull(plan.levels[i - 1], int(num::ceilDiv(c.m_lo - 1, 2)), int(num::floorDiv(c.m_hi + 1, 2)),
           int(num::ceilDiv(c.n_lo - 1, 2)), int(num::floorDiv(c.n_hi + 1, 2)));
    }
  } else if (isFrontToBack(method)) {
    // A split ray hands its state to children 2m-1 .. 2m+1: keep them all.
    for (int i = 1; i < levels; ++i) {
      const Level& p = plan.levels[i - 1];
      if (p.m_lo > p.m_hi) continue;
      hull(plan.levels[i], 2 * p.m_lo - 1, 2 * p.m_hi + 1, 2 * p.n_lo - 1, 2 * p.n_hi + 1);
    }
  }
}

// §3.1's comparator: every slice on ER's rear lattice (oversampling at ER's rear rate), then
// one Bartlett filter of width W = 2^k onto ER's front lattice, whose ray m is rear ray W m.
void bartlettLevels(RayPlan& plan, const Geometry& g, const Camera& camera, double rate) {
  const int levels = static_cast<int>(plan.levels.size());
  Level rear = plan.levels.back(), front = plan.levels.front();
  rear.slices.clear();
  rear.m_lo = rear.n_lo = 0;
  rear.m_hi = rear.n_hi = -1;
  addSlices(rear, g, camera, rate, 0, g.slices() - 1);
  plan.wide_k = levels - 1;
  const int W = 1 << plan.wide_k;
  front.slices.clear();
  front.m_lo = front.n_lo = 0;
  front.m_hi = front.n_hi = -1;
  if (rear.m_lo <= rear.m_hi)  // every parent whose filter (|a| < W) reaches a rear ray
    hull(front, int(num::ceilDiv(rear.m_lo - W + 1, W)), int(num::floorDiv(rear.m_hi + W - 1, W)),
         int(num::ceilDiv(rear.n_lo - W + 1, W)), int(num::floorDiv(rear.n_hi + W - 1, W)));
  plan.levels = {std::move(front), std::move(rear)};
}

}  // namespace

RayPlan planRays(const Geometry& g, const Camera& camera, Method method, double rate) {
  RayPlan plan;
  plan.method = method;
  plan.rate = rate;
  const std::vector<Span> spans = levelSpans(g, camera, method, rate, plan);
  if (!followsImage(method)) plan.region_start = g.e_z;
  // The rear level's rays start on voxel coordinates (§2.4); the phase halves level by level so
  // that the centre ray of every merge continues exactly as the merged ray.
  const glm::dvec2 eye{g.eye_slice.x, g.eye_slice.y};
  const glm::dvec2 rearPhase = (glm::round(eye * rate) - eye * rate) / rate;
  const int levels = static_cast<int>(spans.size());
  for (int i = 0; i < levels; ++i) {
    Level l;
    l.lattice_depth = spans[i].depth;
    l.phase = rearPhase * std::ldexp(1.0, i - (levels - 1));
    addSlices(l, g, camera, rate, spans[i].first, spans[i].last);
    plan.levels.push_back(std::move(l));
  }
  keepNeighbourRays(plan, method);
  if (method == Method::OverBartlett && levels > 1) bartlettLevels(plan, g, camera, rate);
  const Level& front = plan.levels.front();
  plan.baseplaneDepth = g.frontDepth();
  plan.baseplaneSpacing = plan.baseplaneDepth / (front.lattice_depth * rate);
  plan.baseplaneOrigin =
      eye + (glm::dvec2(front.m_lo, front.n_lo) / rate + front.phase) * (plan.baseplaneDepth / front.lattice_depth);
  return plan;
}

int64_t RayPlan::samples() const {
  int64_t total = 0;
  for (const Level& l : levels)
    for (const SliceSetup& s : l.slices) total += s.samples();
  return total;
}

std::vector<int64_t> RayPlan::samplesPerSlice(int slices) const {
  std::vector<int64_t> out(slices, 0);
  for (const Level& l : levels)
    for (const SliceSetup& s : l.slices) out[s.slice] += s.samples();
  return out;
}

std::vector<double> predictedSamplesPerSlice(Method method, double e_z, int n, double rate, double region_start,
                                             double near) {
  std::vector<double> out(n);
  const double start = region_start > 0 ? region_start : e_z;
  const auto regions = regionBoundaries(e_z, n, start);
  for (int s = 0; s < n; ++s) {
    const double d = e_z + s;
    if (d < near || d <= 0) {
      out[s] = 0;
      continue;
    }
    double k = 0;  // rays per voxel along one axis in slice s
    switch (method) {
      case Method::Over:
        k = (n + e_z) / d;
        break;  // Eq. 9
      case Method::Under:
        k = e_z / d;
        break;  // Eq. 11
      case Method::Novins:
        k = 0;
        break;  // no closed form: counted only
      case Method::Er:
      case Method::ErBox:
      case Method::ErFrontToBack:
      case Method::ErImage:
      case Method::ErImageFrontToBack:
        for (const Region& r : regions)
          if (s >= r.first_slice && s <= r.last_slice) k = r.rear_depth / d;  // Eq. 12
        break;
      case Method::OverBartlett:
        k = regions.back().rear_depth / d;
        break;  // ER's rear rate throughout
    }
    out[s] = std::pow(n * k * rate, 2);
  }
  return out;
}

double predictedSamples(Method method, double e_z, int n, double rate, double region_start, double near) {
  double total = 0;
  for (double x : predictedSamplesPerSlice(method, e_z, n, rate, region_start, near)) total += x;
  return total;
}

glm::dmat3 imageToBaseplane(const Geometry& g, const Camera& camera, const RayPlan& plan) {
  const CameraBasis b = cameraBasis(camera, "");
  // World direction of image point (x, y) is A (x, y, 1).
  const glm::dvec3 c0 = b.right * (2 * b.tan_half_fov * b.aspect / camera.image.x);
  const glm::dvec3 c1 = b.up * (-2 * b.tan_half_fov / camera.image.y);
  const glm::dvec3 c2 = b.forward - b.right * (b.tan_half_fov * b.aspect) + b.up * b.tan_half_fov;
  const glm::dmat3 A(g.frame.dirToSlice(c0), g.frame.dirToSlice(c1), g.frame.dirToSlice(c2));
  // The ray with slice direction (du, dv, dw) crosses the baseplane at u = eye_u + depth du / dw;
  // baseplane pixel i is centred on origin + i * spacing, at OIIO coordinate i + 0.5.
  const double sp = plan.baseplaneSpacing;
  glm::dmat3 M(0.0);
  M[0][0] = plan.baseplaneDepth / sp;
  M[1][1] = plan.baseplaneDepth / sp;
  M[2][0] = (g.eye_slice.x - plan.baseplaneOrigin.x) / sp + 0.5;
  M[2][1] = (g.eye_slice.y - plan.baseplaneOrigin.y) / sp + 0.5;
  M[2][2] = 1;
  return M * A;
}

}  // namespace ercube
