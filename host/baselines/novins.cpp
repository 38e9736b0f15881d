#include "host/baselines/novins.h"

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <thread>

#include <glm/geometric.hpp>

#include "rtl_model/numerics.h"

namespace ercube {
namespace {

constexpr double kMinFootprint = 1.0 / 256;  // at most 8 splits below a pixel

// The geometry shared by both arithmetics: the volume in slice coordinates, with the golden model's
// gradient (central differences on the voxel grid, zero outside the volume).
struct Voxels {
  SliceView view;
  std::array<int64_t, 4> voxel(int u, int v, int s) const {
    if (u < 0 || v < 0 || u >= view.dims.x || v >= view.dims.y) return {0, 0, 0, 0};
    return {view.at(u, v, s), view.at(u + 1, v, s) - view.at(u - 1, v, s), view.at(u, v + 1, s) - view.at(u, v - 1, s),
            view.at(u, v, s + 1) - view.at(u, v, s - 1)};
  }
};

// The golden model's per-sample pipeline in fixed point (FixedArith of host/golden/golden.cpp).
struct NovinsFixed {
  using Ray = std::array<int64_t, 4>;
  const Frame& f;
  Voxels vox;
  int wbits, nbits;
  int64_t mb, mc, ma;

  NovinsFixed(const Frame& frame, const SliceView& view)
      : f(frame), vox{view}, wbits(frame.datapath.weight_bits), nbits(frame.datapath.normal_bits),
        mb(num::unormMax(frame.datapath.buffer_bits)), mc(num::unormMax(frame.datapath.color_bits)),
        ma(num::unormMax(frame.datapath.alpha_bits)) {}
  Ray zero() const { return {0, 0, 0, 0}; }

  // One sample at slice-plane position (pu, pv) (rounded to Q47.16) composited under the ray.
  void sample(Ray& r, double pu, double pv, int s) const {
    const num::Position u{std::llround(std::ldexp(pu, num::kPositionFracBits))};
    const num::Position v{std::llround(std::ldexp(pv, num::kPositionFracBits))};
    const int iu = u.voxel(), iv = v.voxel();
    const int64_t fu = u.weight(wbits), fv = v.weight(wbits);
    const auto c00 = vox.voxel(iu, iv, s), c10 = vox.voxel(iu + 1, iv, s), c01 = vox.voxel(iu, iv + 1, s),
               c11 = vox.voxel(iu + 1, iv + 1, s);
    auto bil = [&](int k) {
      const int64_t r0 = num::lerpRound(c00[k], c10[k], fu, wbits);
      const int64_t r1 = num::lerpRound(c01[k], c11[k], fu, wbits);
      return num::lerpRound(r0, r1, fv, wbits);
    };
    const auto& rgba = f.classification.rgba[bil(0)];
    const int64_t a = rgba[3];
    if (a == 0) return;
    const auto& shade = f.shading.entries[num::shadingIndex(bil(1), bil(2), bil(3), nbits)];
    Ray c;
    for (int k = 0; k < 3; ++k) {
      const int64_t lit = num::clampTo(num::scaleRound(rgba[k], shade[0], mc) + shade[1], 0, mc);
      c[k] = num::scaleRound(lit, a * mb, mc * ma);
    }
    c[3] = num::scaleRound(a, mb, ma);
    const int64_t transparency = mb - r[3];
    for (int k = 0; k < 4; ++k) r[k] = std::min(mb, r[k] + num::scaleRound(c[k], transparency, mb));
  }
  // The box filter of the four children: their average, one rounding.
  Ray average4(const Ray (&c)[4]) const {
    Ray sum{0, 0, 0, 0};
    for (const Ray& x : c)
      for (int k = 0; k < 4; ++k) sum[k] += x[k];
    for (int k = 0; k < 4; ++k) sum[k] = num::roundShift(sum[k], 2);
    return sum;
  }
  glm::dvec3 rgb(const Ray& r) const { return glm::dvec3(r[0], r[1], r[2]) / double(mb); }
};

// The same in double precision (DoubleArith of host/golden/golden.cpp): exact sample positions, bilinear
// weights, transfer function and Phong shading, exact compositing and averaging.
struct NovinsDouble {
  using Ray = glm::dvec4;
  const Frame& f;
  Voxels vox;
  double vmax;

  NovinsDouble(const Frame& frame, const SliceView& view)
      : f(frame), vox{view}, vmax(double(num::unormMax(frame.volume->bits))) {}
  Ray zero() const { return Ray(0.0); }

  void sample(Ray& r, double pu, double pv, int s) const {
    const int iu = int(std::floor(pu)), iv = int(std::floor(pv));
    const double fu = pu - iu, fv = pv - iv;
    const auto c00 = vox.voxel(iu, iv, s), c10 = vox.voxel(iu + 1, iv, s), c01 = vox.voxel(iu, iv + 1, s),
               c11 = vox.voxel(iu + 1, iv + 1, s);
    auto bil = [&](int k) {
      const double r0 = c00[k] + (c10[k] - c00[k]) * fu, r1 = c01[k] + (c11[k] - c01[k]) * fu;
      return r0 + (r1 - r0) * fv;
    };
    const glm::dvec4 rgba = evalTransfer(f.transfer, bil(0) / vmax);
    if (rgba.a <= 0) return;
    const glm::dvec3 g(bil(1), bil(2), bil(3));
    const double len = glm::length(g);
    const glm::dvec2 shade = len > 1e-9 ? f.phong.factors(g / len) : f.phong.ambientOnly();
    const glm::dvec3 lit = glm::min(glm::dvec3(rgba) * shade.x + shade.y, 1.0);
    r += glm::dvec4(lit * rgba.a, rgba.a) * (1 - r.a);
  }
  Ray average4(const Ray (&c)[4]) const { return (c[0] + c[1] + c[2] + c[3]) * 0.25; }
  glm::dvec3 rgb(const Ray& r) const { return glm::dvec3(r); }
};

template <class Arith>
struct Tracer {
  using Ray = typename Arith::Ray;
  const Frame& f;
  const Camera& camera;
  CameraBasis basis;
  SliceView view;
  Arith A;
  int slices;
  double rate;

  Tracer(const Frame& frame, const Camera& cam)
      : f(frame), camera(cam), basis(cameraBasis(cam, "")), view(*frame.volume, frame.geometry.frame), A(frame, view),
        slices(frame.geometry.slices()), rate(frame.plan.rate) {}

  // Lateral offset per unit depth of the ray through image point (x, y), in slice coordinates.
  bool slope(double x, double y, glm::dvec2& a) const {
    const glm::dvec3 d = f.geometry.frame.dirToSlice(basis.direction(x, y, camera.image));
    if (d.z <= 1e-9) return false;
    a = {d.x / d.z, d.y / d.z};
    return true;
  }

  // Traces the ray through image point (x, y) with footprint h pixels from slice s0 on, starting
  // from composite r; returns the (box-filtered) composite of it and its descendants.
  Ray trace(double x, double y, double h, int s0, Ray r, int depth, int64_t& count, std::vector<int64_t>& perSlice,
            int64_t& rays, int& maxDepth) const {
    ++rays;
    maxDepth = std::max(maxDepth, depth);
    glm::dvec2 a, ax, ay;
    if (!slope(x, y, a)) return r;
    const double ez = f.geometry.e_z;
    const glm::dvec2 eye{f.geometry.eye_slice.x, f.geometry.eye_slice.y};
    // Slices where the ray lies inside the slice plane's [0, dims - 1]^2.
    double lo = 0, hi = slices - 1;
    for (int k = 0; k < 2; ++k) {
      const double maxc = (k == 0 ? view.dims.x : view.dims.y) - 1.0;
      // eye + a (ez + s) in [0, maxc]
      if (std::abs(a[k]) < 1e-15) {
        if (eye[k] < 0 || eye[k] > maxc) return r;
        continue;
      }
      double s1 = (0 - eye[k]) / a[k] - ez, s2 = (maxc - eye[k]) / a[k] - ez;
      if (s1 > s2) std::swap(s1, s2);
      lo = std::max(lo, s1);
      hi = std::min(hi, s2);
    }
    const int sIn = std::max(s0, int(std::ceil(lo - 1e-9))), sOut = int(std::floor(hi + 1e-9));
    if (sIn > sOut) return r;
    // Spacing to the neighbouring rays grows linearly with depth: split where it passes 1/rate.
    int sSplit = slices;  // first slice that needs the children
    if (h > kMinFootprint && slope(x + h, y, ax) && slope(x, y + h, ay)) {
      const double k = std::max(glm::length(ax - a), glm::length(ay - a));
      if (k > 0) {
        const double dSplit = 1.0 / (rate * k);
        sSplit = int(std::clamp(std::floor(dSplit - ez) + 1, -1.0, double(slices)));
        sSplit = std::max(sSplit, 0);
      }
    }
    const int last = std::min(sOut, sSplit - 1);
    for (int s = sIn; s <= last; ++s) {
      const double d = ez + s;
      A.sample(r, eye.x + a.x * d, eye.y + a.y * d, s);
      ++count;
      ++perSlice[s];
    }
    if (sSplit > sOut) return r;
    // Split: four children through the quarters' centres, each from the parent's composite.
    const int from = std::max(sIn, sSplit);
    Ray c[4];
    const double q = h / 4;
    for (int j = -1, n = 0; j <= 1; j += 2)
      for (int i = -1; i <= 1; i += 2, ++n)
        c[n] = trace(x + i * q, y + j * q, h / 2, from, r, depth + 1, count, perSlice, rays, maxDepth);
    return A.average4(c);
  }
};

template <class Arith>
NovinsResult runNovins(const Frame& frame, const Camera& camera, int threads) {
  using Ray = typename Arith::Ray;
  const auto t0 = std::chrono::steady_clock::now();
  const Tracer<Arith> tr(frame, camera);
  const int W = camera.image.x, H = camera.image.y;
  if (threads <= 0) threads = std::max(1u, std::thread::hardware_concurrency());
  threads = std::max(1, std::min(threads, H));
  std::vector<Ray> pixels(size_t(W) * H, tr.A.zero());
  struct Local {
    int64_t count = 0, rays = 0;
    int maxDepth = 0;
    std::vector<int64_t> perSlice;
  };
  std::vector<Local> locals(threads);
  std::atomic<int> nextRow{0};
  auto work = [&](int t) {
    Local& L = locals[t];
    L.perSlice.assign(tr.slices, 0);
    for (int y; (y = nextRow.fetch_add(1)) < H;)
      for (int x = 0; x < W; ++x)
        pixels[size_t(y) * W + x] =
            tr.trace(x + 0.5, y + 0.5, 1.0, 0, tr.A.zero(), 0, L.count, L.perSlice, L.rays, L.maxDepth);
  };
  std::vector<std::thread> pool;
  for (int t = 1; t < threads; ++t) pool.emplace_back(work, t);
  work(0);
  for (auto& th : pool) th.join();

  NovinsResult res;
  res.counts.samples_per_slice.assign(tr.slices, 0);
  for (const Local& L : locals) {
    res.counts.samples += L.count;
    res.rays += L.rays;
    res.max_split_depth = std::max(res.max_split_depth, L.maxDepth);
    for (int s = 0; s < tr.slices; ++s) res.counts.samples_per_slice[s] += L.perSlice[s];
  }
  res.image = OIIO::ImageBuf(OIIO::ImageSpec(W, H, 3, OIIO::TypeDesc::FLOAT));
  for (int y = 0; y < H; ++y)
    for (int x = 0; x < W; ++x) {
      const glm::dvec3 c = tr.A.rgb(pixels[size_t(y) * W + x]);
      const float px[3] = {float(c.r), float(c.g), float(c.b)};
      res.image.setpixel(x, y, px, 3);
    }
  res.counts.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return res;
}

}  // namespace

NovinsResult renderNovins(const Frame& frame, int threads) {
  return runNovins<NovinsFixed>(frame, frame.camera, threads);
}

NovinsResult renderNovinsDouble(const Frame& frame, int threads) {
  return runNovins<NovinsDouble>(frame, frame.camera, threads);
}

}  // namespace ercube
