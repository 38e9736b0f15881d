// The synthetic volumes: the paper's checkerboard antialiasing scene (§3.2), a neuron-like
// stand-in for the LGN neuron of Fig 1, an impulse and a soft sphere. All are deterministic:
// the neuron draws from std::mt19937 and turns its raw 32-bit output into floats itself, and no
// generator calls a libm function whose last bit may differ between platforms (only sqrt).
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <random>
#include <vector>

#include <fmt/format.h>
#include <glm/geometric.hpp>
#include <glm/vec3.hpp>

#include "host/util/error.h"
#include "host/volume/volume.h"

namespace ercube {
namespace {

// A zero volume of the given size, after checking the request is sane.
Volume blankVolume(const char* what, glm::ivec3 size, int bits) {
  if (bits < 8 || bits > 16) throw Error(fmt::format("{} generator: bits must be in 8..16, got {}", what, bits));
  if (size.x < 1 || size.y < 1 || size.z < 1)
    throw Error(fmt::format("{} generator: size must be positive, got {}x{}x{}", what, size.x, size.y, size.z));
  const uint64_t n = uint64_t(size.x) * uint64_t(size.y) * uint64_t(size.z);
  if (n > kMaxVolumeVoxels)
    throw Error(fmt::format("{} generator: {}x{}x{} exceeds the {} voxel limit", what, size.x, size.y, size.z,
                            kMaxVolumeVoxels));
  Volume v;
  v.size = size;
  v.bits = bits;
  v.voxels.assign(static_cast<size_t>(n), 0);
  return v;
}

// Densities in [0,1] to voxels: round(d * (2^bits - 1)).
void storeDensities(Volume& v, const std::vector<float>& density) {
  for (size_t i = 0; i < density.size(); ++i) v.voxels[i] = quantise(density[i], 0.0, 1.0, v.bits);
}

float clamp01(float x) { return std::min(1.0f, std::max(0.0f, x)); }

// Uniform float in [0, 1) from the top 24 bits of one raw engine output (same on every platform).
float uniform01(std::mt19937& rng) { return float(rng() >> 8) * (1.0f / 16777216.0f); }
float uniformIn(std::mt19937& rng, float lo, float hi) { return lo + (hi - lo) * uniform01(rng); }

// Uniformly distributed unit vector, by rejection from the cube (no trigonometry).
glm::vec3 randomUnit(std::mt19937& rng) {
  for (;;) {
    glm::vec3 p(uniformIn(rng, -1, 1), uniformIn(rng, -1, 1), uniformIn(rng, -1, 1));
    const float l2 = glm::dot(p, p);
    if (l2 > 1e-4f && l2 <= 1.0f) return p / std::sqrt(l2);
  }
}

// Rasterises a tapered capsule (p0, r0) -> (p1, r1) into `density` as max(old, profile), where
// the profile falls linearly from 1 to 0 over one voxel around the surface: clamp(r + 0.5 - dist).
// Only the capsule's bounding box is visited.
void drawTube(std::vector<float>& density, glm::ivec3 size, glm::vec3 p0, float r0, glm::vec3 p1, float r1,
              float peak) {
  const float reach = std::max(r0, r1) + 1.0f;
  const glm::vec3 lo = glm::min(p0, p1) - reach, hi = glm::max(p0, p1) + reach;
  const int x0 = std::max(0, int(std::floor(lo.x))), x1 = std::min(size.x - 1, int(std::ceil(hi.x)));
  const int y0 = std::max(0, int(std::floor(lo.y))), y1 = std::min(size.y - 1, int(std::ceil(hi.y)));
  const int z0 = std::max(0, int(std::floor(lo.z))), z1 = std::min(size.z - 1, int(std::ceil(hi.z)));
  const glm::vec3 d = p1 - p0;
  const float dd = glm::dot(d, d);
  for (int z = z0; z <= z1; ++z)
    for (int y = y0; y <= y1; ++y)
      for (int x = x0; x <= x1; ++x) {
        const glm::vec3 q{float(x), float(y), float(z)};
        const float t = dd > 0 ? clamp01(glm::dot(q - p0, d) / dd) : 0.0f;
        const glm::vec3 c = p0 + t * d;
        const float dist = std::sqrt(glm::dot(q - c, q - c));
        const float r = r0 + t * (r1 - r0);
        const float val = peak * clamp01(r + 0.5f - dist);
        float& dst = density[(size_t(z) * size.y + y) * size.x + x];
        dst = std::max(dst, val);
      }
}

}  // namespace

Volume makeChecker(glm::ivec3 size, int cube, int bits) {
  Volume v = blankVolume("checker", size, bits);
  if (cube < 1) throw Error(fmt::format("checker generator: cube must be >= 1, got {}", cube));
  const uint16_t floorV = quantise(kCheckerFloorDensity, 0.0, 1.0, bits);
  const uint16_t wallV = quantise(kCheckerWallDensity, 0.0, 1.0, bits);
  const int rear0 = std::max(0, size.z - cube);
  for (int z = 0; z < size.z; ++z)
    for (int y = 0; y < size.y; ++y)
      for (int x = 0; x < size.x; ++x) {
        const int cx = x / cube, cy = y / cube, cz = z / cube;
        uint16_t val = 0;
        if (y < cube && (cx + cz) % 2 == 0) val = std::max(val, floorV);   // floor
        if (x < cube && (cy + cz) % 2 == 0) val = std::max(val, wallV);    // left wall
        if (z >= rear0 && (cx + cy) % 2 == 0) val = std::max(val, wallV);  // rear wall
        v.voxels[v.index(x, y, z)] = val;
      }
  return v;
}

Volume makeImpulse(glm::ivec3 size, int bits) {
  Volume v = blankVolume("impulse", size, bits);
  v.voxels[v.index(size.x / 2, size.y / 2, size.z / 2)] = v.maxValue();
  return v;
}

Volume makeSphere(glm::ivec3 size, int bits) {
  Volume v = blankVolume("sphere", size, bits);
  const glm::dvec3 c = (glm::dvec3(size) - 1.0) / 2.0;  // half-integers: exact, so symmetric
  const double radius = 0.4 * std::min({size.x, size.y, size.z});
  for (int z = 0; z < size.z; ++z)
    for (int y = 0; y < size.y; ++y)
      for (int x = 0; x < size.x; ++x) {
        const glm::dvec3 q = glm::dvec3(x, y, z) - c;
        const double d = std::sqrt(glm::dot(q, q));
        const double density = std::min(1.0, std::max(0.0, radius + 0.5 - d));
        v.voxels[v.index(x, y, z)] = quantise(density, 0.0, 1.0, bits);
      }
  return v;
}

namespace {

// The neuron as it grows: the densities drawn so far, and what every branch is drawn against.
struct NeuronCanvas {
  std::vector<float>& density;
  glm::ivec3 size;
  glm::vec3 fsize;
  float minSize;
};

struct Branch {
  glm::vec3 pos, dir;
  float radius;
  float budget;  // remaining length, voxels
  int depth;
  bool rear;  // keeps heading to large z until it gets there
};

// The dendrites leaving the soma (centre soma, radius somaR).
std::vector<Branch> primaryBranches(std::mt19937& rng, const NeuronCanvas& n, glm::vec3 soma, float somaR) {
  std::vector<Branch> stack;
  const int primaries = 6 + int(rng() % 4);
  for (int i = 0; i < primaries; ++i) {
    Branch b;
    b.rear = i < 2;  // the first two always run to the rear: thin features far from the viewer
    b.dir = b.rear ? glm::normalize(glm::vec3(uniformIn(rng, -0.3f, 0.3f), uniformIn(rng, -0.3f, 0.3f), 1.0f))
                   : randomUnit(rng);
    b.pos = soma + b.dir * (somaR * 0.8f);
    b.radius = uniformIn(rng, 1.2f, 1.5f);
    b.budget = b.rear ? 2.0f * n.fsize.z : uniformIn(rng, 0.2f, 0.4f) * n.minSize;
    b.depth = 0;
    stack.push_back(b);
  }
  return stack;
}

// The end of branch b's next segment of length len in direction dir (both updated), kept inside
// [lo, hi]. Returns true when the segment reached a face of the volume.
bool segmentEnd(const Branch& b, float len, glm::vec3& dir, glm::vec3 lo, glm::vec3 hi, glm::vec3& next) {
  next = b.pos + dir * len;
  bool leaves = false;
  for (int a = 0; a < 3; ++a)
    if (next[a] < lo[a] || next[a] > hi[a]) {
      if (b.rear && a < 2) {  // a rear-bound dendrite bounces off the side faces
        dir[a] = -dir[a];
        next[a] = b.pos[a] + dir[a] * len;
      } else {
        leaves = true;
      }
      next[a] = std::min(hi[a], std::max(lo[a], next[a]));
    }
  return leaves;
}

// Grows branch b segment by segment until its length runs out or it leaves the volume, pushing
// the side branches it forks onto `stack`. Counts the segments drawn in `segments`.
void growBranch(Branch b, std::mt19937& rng, NeuronCanvas& n, std::vector<Branch>& stack, int& segments) {
  const glm::vec3 lo(1.0f), hi = n.fsize - 2.0f;
  while (b.budget > 0) {
    const float len = uniformIn(rng, 2.5f, 5.0f);
    glm::vec3 dir = b.dir + 0.25f * randomUnit(rng);
    if (b.rear) dir.z = std::max(dir.z, 0.6f);
    dir = glm::normalize(dir);
    glm::vec3 next;
    const bool leaves = segmentEnd(b, len, dir, lo, hi, next);
    const float r1 = std::max(0.6f, b.radius * 0.95f);
    drawTube(n.density, n.size, b.pos, b.radius, next, r1, 0.9f);
    ++segments;
    b.pos = next;
    b.dir = dir;
    b.radius = r1;
    b.budget -= len;
    if (b.rear && b.pos.z >= std::min(0.9f * n.fsize.z, hi.z - 1.0f)) {
      b.rear = false;  // arrived: wander a little further, then stop
      b.budget = std::min(b.budget, 4.0f);
    }
    if (leaves) break;                                               // reached a face of the volume
    if (b.depth < 3 && uniform01(rng) < (b.rear ? 0.08f : 0.12f)) {  // fork a thinner side branch
      Branch c = b;
      c.rear = false;
      c.dir = glm::normalize(b.dir + 0.9f * randomUnit(rng));
      c.radius = std::max(0.6f, b.radius * 0.8f);
      c.budget = uniformIn(rng, 0.08f, 0.25f) * n.minSize;
      c.depth = b.depth + 1;
      stack.push_back(c);
    }
  }
}

}  // namespace

Volume makeNeuron(glm::ivec3 size, unsigned seed, int bits) {
  Volume v = blankVolume("neuron", size, bits);
  std::vector<float> density(v.count(), 0.0f);
  std::mt19937 rng(seed);
  NeuronCanvas canvas{density, size, glm::vec3(size), float(std::min({size.x, size.y, size.z}))};
  const glm::vec3 fsize = canvas.fsize;

  // Soma: a ball near the front centre (small z; the viewer looks along +z).
  const glm::vec3 soma(fsize.x * uniformIn(rng, 0.45f, 0.55f), fsize.y * uniformIn(rng, 0.45f, 0.55f),
                       fsize.z * uniformIn(rng, 0.18f, 0.24f));
  const float somaR = std::max(1.5f, 0.06f * canvas.minSize);
  drawTube(density, size, soma, somaR, soma, somaR, 1.0f);

  std::vector<Branch> stack = primaryBranches(rng, canvas, soma, somaR);
  int segments = 0;
  while (!stack.empty() && segments < 20000) {
    Branch b = stack.back();
    stack.pop_back();
    growBranch(b, rng, canvas, stack, segments);
  }
  storeDensities(v, density);
  return v;
}

// The thin-shell case of docs/numerics.md: density 1 at the centre falling linearly to 0 at half
// the smallest edge, so a transfer function opaque over a narrow density band draws a thin
// spherical shell (0.004 of the range is 0.13 voxel on 64^3).
Volume makeRamp(glm::ivec3 size, int bits) {
  Volume v = blankVolume("ramp", size, bits);
  const glm::dvec3 c = (glm::dvec3(size) - 1.0) / 2.0;
  const double radius = 0.5 * std::min({size.x, size.y, size.z});
  for (int z = 0; z < size.z; ++z)
    for (int y = 0; y < size.y; ++y)
      for (int x = 0; x < size.x; ++x) {
        const glm::dvec3 q = glm::dvec3(x, y, z) - c;
        v.voxels[v.index(x, y, z)] = quantise(std::max(0.0, 1.0 - std::sqrt(glm::dot(q, q)) / radius), 0.0, 1.0, bits);
      }
  return v;
}

}  // namespace ercube
