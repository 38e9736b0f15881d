#include "host/baselines/reference.h"

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <optional>
#include <thread>

#include <glm/geometric.hpp>

namespace ercube {
namespace {

struct Tracer {
  const Frame& f;
  SliceView vol;
  double vmax;
  const SegmentIntegrator* segments;  // null: point samples

  double voxel(int u, int v, int s) const { return vol.at(u, v, s); }

  // Trilinear interpolation of fn over the 8 voxels around p.
  template <class Fn>
  auto trilinear(glm::dvec3 p, Fn fn) const {
    const glm::dvec3 base = glm::floor(p);
    const glm::dvec3 t = p - base;
    const int u = int(base.x), v = int(base.y), s = int(base.z);
    decltype(fn(0, 0, 0)) acc{};
    for (int c = 0; c < 8; ++c) {
      const int du = c & 1, dv = (c >> 1) & 1, ds = (c >> 2) & 1;
      const double w = (du ? t.x : 1 - t.x) * (dv ? t.y : 1 - t.y) * (ds ? t.z : 1 - t.z);
      acc += w * fn(u + du, v + dv, s + ds);
    }
    return acc;
  }

  glm::dvec3 gradientAt(int u, int v, int s) const {
    return {voxel(u + 1, v, s) - voxel(u - 1, v, s), voxel(u, v + 1, s) - voxel(u, v - 1, s),
            voxel(u, v, s + 1) - voxel(u, v, s - 1)};
  }

  // Front to back along origin + t dir, sampled every `step` along s inside the volume.
  // Returns premultiplied RGB, and adds to depthSum/weightSum for the mean depth.
  glm::dvec3 trace(glm::dvec3 origin, glm::dvec3 dir, double step, double& depthSum, double& weightSum,
                   int64_t& samples) const {
    const glm::dvec3 hi = glm::dvec3(vol.dims) - 1.0;
    double t0 = 0, t1 = 1e30;
    for (int k = 0; k < 3; ++k) {
      if (std::abs(dir[k]) < 1e-12) {
        if (origin[k] < 0 || origin[k] > hi[k]) return glm::dvec3(0);
        continue;
      }
      double a = (0 - origin[k]) / dir[k], b = (hi[k] - origin[k]) / dir[k];
      if (a > b) std::swap(a, b);
      t0 = std::max(t0, a);
      t1 = std::min(t1, b);
    }
    if (dir.z <= 1e-12) return glm::dvec3(0);
    t0 = std::max(t0, f.geometry.near / dir.z);  // camera.near, along the major axis
    if (t0 >= t1) return glm::dvec3(0);
    const double dt = step / dir.z;  // `step` voxels along the major axis per sample
    glm::dvec3 colour(0);
    double alpha = 0, previous = -1;  // the density at the sample before (none yet)
    for (double t = t0 + 0.5 * dt; t <= t1 && alpha < 0.9995; t += dt) {
      const glm::dvec3 p = origin + t * dir;
      ++samples;
      const double density = trilinear(p, [&](int u, int v, int s) { return voxel(u, v, s); }) / vmax;
      // Opacity per unit length along the major axis, as the slice-order methods assume: over a
      // step, from the sample itself (points, or the first sample) or from the segment the density
      // runs along since the sample before (segments).
      glm::dvec4 step_rgba;  // premultiplied unlit colour and opacity of this step
      if (segments && previous >= 0) {
        step_rgba = segments->integrate(previous, density, step);
      } else {
        const glm::dvec4 rgba = evalTransfer(f.transfer, density);
        const double a = rgba.a <= 0 ? 0 : 1 - std::pow(1 - std::min(rgba.a, 1.0), step);
        step_rgba = glm::dvec4(glm::dvec3(rgba) * a, a);
      }
      previous = density;
      const double a = step_rgba.a;
      if (a <= 0) continue;
      const glm::dvec3 g = trilinear(p, [&](int u, int v, int s) { return gradientAt(u, v, s); });
      const double len = glm::length(g);
      const glm::dvec2 shade = len > 1e-9 ? f.phong.factors(g / len) : f.phong.ambientOnly();
      // Lit as in the datapath: colour x (ambient + diffuse) + specular, at most 1, premultiplied.
      const glm::dvec3 lit = glm::min(glm::dvec3(step_rgba) * shade.x + a * shade.y, a);
      const double w = 1 - alpha;
      colour += w * lit;
      alpha += w * a;
      depthSum += w * a * p.z;
      weightSum += w * a;
    }
    return colour;
  }
};

// Rows [0, rows) on `threads` threads, each taking the next row until none is left; row(y,
// samples) adds the samples it traced to its thread's count. Returns their sum.
template <class Row>
int64_t forEachRow(int rows, int threads, Row row) {
  std::atomic<int> nextRow{0};
  std::atomic<int64_t> samples{0};
  std::vector<std::thread> pool;
  for (int k = 0; k < threads; ++k)
    pool.emplace_back([&] {
      int64_t local = 0;
      for (int y; (y = nextRow++) < rows;) row(y, local);
      samples += local;
    });
  for (auto& t : pool) t.join();
  return samples;
}

// The rays of one frame: from the eye through a point of the image plane (in pixels).
struct RayCaster {
  const Frame& f;
  const Tracer& tracer;
  const CameraBasis& basis;
  const Camera& camera;
  double step;
  glm::dvec3 trace(double px, double py, double& depthSum, double& weightSum, int64_t& samples) const {
    const glm::dvec3 dir = basis.direction(px, py, camera.image);
    return tracer.trace(f.geometry.eye_slice, f.geometry.frame.dirToSlice(dir), step, depthSum, weightSum, samples);
  }
};

// Box: each pixel the mean of its s x s rays, and of their depths weighted by opacity.
int64_t boxPixels(const RayCaster& rays, int ss, int threads, std::vector<glm::dvec3>& pixels,
                  std::vector<double>& depth) {
  const int W = rays.camera.image.x, H = rays.camera.image.y;
  return forEachRow(H, threads, [&](int y, int64_t& samples) {
    for (int x = 0; x < W; ++x) {
      glm::dvec3 sum(0);
      double depthSum = 0, weightSum = 0;
      for (int sy = 0; sy < ss; ++sy)
        for (int sx = 0; sx < ss; ++sx)
          sum += rays.trace(x + (sx + 0.5) / ss, y + (sy + 0.5) / ss, depthSum, weightSum, samples);
      pixels[size_t(y) * W + x] = sum / double(ss * ss);
      if (weightSum > 1e-6) depth[size_t(y) * W + x] = depthSum / weightSum;
    }
  });
}

// Gaussian: one grid of s rays per pixel along each axis over the image plus a one-pixel border
// (the footprint of an edge pixel), traced once; each pixel then gathers the rays within one
// pixel of its centre along x and y, weighted exp(-r^2 / (2 sigma^2)), sigma = 0.5 pixel.
int64_t gaussianPixels(const RayCaster& rays, int ss, int threads, std::vector<glm::dvec3>& pixels,
                       std::vector<double>& depth) {
  struct Ray {
    float r, g, b, depthSum, weightSum;
  };
  const int W = rays.camera.image.x, H = rays.camera.image.y;
  const int GW = (W + 2) * ss, GH = (H + 2) * ss;
  std::vector<Ray> grid(size_t(GW) * GH);
  const int64_t samples = forEachRow(GH, threads, [&](int gy, int64_t& local) {
    for (int gx = 0; gx < GW; ++gx) {
      double depthSum = 0, weightSum = 0;
      const glm::dvec3 c = rays.trace((gx + 0.5) / ss - 1, (gy + 0.5) / ss - 1, depthSum, weightSum, local);
      grid[size_t(gy) * GW + gx] = {float(c.r), float(c.g), float(c.b), float(depthSum), float(weightSum)};
    }
  });
  // Grid column x s + j lies (j + 0.5) / s - 1.5 pixels from pixel x's centre (likewise rows): the
  // footprint is the j with |offset| < 1, 2s of them for even s, 2s - 1 for odd s (symmetric).
  std::vector<int> taps;
  std::vector<double> w1;
  const double sigma = 0.5;
  for (int j = 0; j < 3 * ss; ++j) {
    const double d = (j + 0.5) / ss - 1.5;
    if (std::abs(d) >= 1) continue;
    taps.push_back(j);
    w1.push_back(std::exp(-d * d / (2 * sigma * sigma)));
  }
  forEachRow(H, threads, [&](int y, int64_t&) {
    for (int x = 0; x < W; ++x) {
      glm::dvec3 sum(0);
      double wsum = 0, depthSum = 0, weightSum = 0;
      for (size_t ky = 0; ky < taps.size(); ++ky)
        for (size_t kx = 0; kx < taps.size(); ++kx) {
          const Ray& r = grid[size_t(y * ss + taps[ky]) * GW + size_t(x * ss + taps[kx])];
          const double w = w1[kx] * w1[ky];
          sum += w * glm::dvec3(r.r, r.g, r.b);
          wsum += w;
          depthSum += w * r.depthSum;
          weightSum += w * r.weightSum;
        }
      pixels[size_t(y) * W + x] = sum / wsum;
      if (weightSum > 1e-6 * wsum) depth[size_t(y) * W + x] = depthSum / weightSum;
    }
  });
  return samples;
}

}  // namespace

ReferenceImage renderReference(const Frame& f, const ReferenceSettings& settings, int threads) {
  const Camera& camera = f.camera;
  const auto t0 = std::chrono::steady_clock::now();
  std::optional<SegmentIntegrator> integrator;
  if (settings.segments) integrator.emplace(f.transfer);
  const Tracer tracer{f, SliceView(*f.volume, f.geometry.frame), double(num::unormMax(f.volume->bits)),
                      integrator ? &*integrator : nullptr};
  const CameraBasis basis = cameraBasis(camera, "");
  const RayCaster rays{f, tracer, basis, camera, settings.step};
  const int W = camera.image.x, H = camera.image.y;
  std::vector<glm::dvec3> pixels(size_t(W) * H);
  ReferenceImage ref;
  ref.mean_depth.assign(pixels.size(), -1);
  if (threads <= 0) threads = std::max(1u, std::thread::hardware_concurrency());
  ref.samples = settings.filter == ReferenceFilter::Box
                    ? boxPixels(rays, settings.supersample, threads, pixels, ref.mean_depth)
                    : gaussianPixels(rays, settings.supersample, threads, pixels, ref.mean_depth);
  ref.image = OIIO::ImageBuf(OIIO::ImageSpec(W, H, 3, OIIO::TypeDesc::FLOAT));
  for (int y = 0; y < H; ++y)
    for (int x = 0; x < W; ++x) {
      const glm::dvec3 c = pixels[size_t(y) * W + x];
      const float px[3] = {float(c.r), float(c.g), float(c.b)};
      ref.image.setpixel(x, y, px, 3);
    }
  ref.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return ref;
}

}  // namespace ercube
