#pragma once
// Viewing geometry of slice-order ER-Perspective ray casting (§2.2, §2.4, §3.3).
//
// Slice coordinates (u, v, s): s runs along the major axis, away from the eye, s = 0 being the
// front face; u and v are the other two volume axes. They are reached from volume coordinates by
// an index permutation and at most one flip, never by moving voxels.
//
// Rays live on lattices ("levels"). A level's rays are straight lines through the eye; ray (m, n)
// of a level with lattice depth D passes, at depth d = e_z + s from the eye along the major axis,
//   u = eye_u + (m / rate + phase_u) * d / D,    v likewise,
// so at depth D neighbouring rays are 1/rate voxels apart. ER has one level per exponential
// region (D = e_z 2^(i+1), the region's rear); undersampling one level with D = e_z (the front
// face), oversampling one with D = e_z + N - 1 (the rear slice).
#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include <glm/mat3x3.hpp>
#include <glm/vec2.hpp>
#include <glm/vec3.hpp>

#include "host/scene.h"

namespace ercube {

// The permutation and flip from volume (x, y, z) to slice (u, v, s) coordinates.
struct SliceFrame {
  std::array<int, 3> axis{0, 1, 2};  // volume axis that carries u, v and s
  bool flip_s = false;               // s runs against the volume axis
  glm::ivec3 dims{0};                // extents along u, v, s

  glm::ivec3 toVolume(int u, int v, int s) const;
  glm::dvec3 pointToSlice(glm::dvec3 world) const;
  glm::dvec3 dirToSlice(glm::dvec3 dir) const;
};

// An exponential region (§2.2): the slices whose depth d = e_z + s lies in [e_z 2^i, e_z 2^(i+1)).
struct Region {
  int first_slice;   // frontmost slice (may exceed last_slice: an empty region)
  int last_slice;    // rearmost slice
  double rear_depth; // e_z 2^(i+1), where the region's rays are on the lattice
};

struct Geometry {
  SliceFrame frame;
  glm::ivec3 volume_size{0};  // x, y, z
  int major_axis = 2;        // 0 = x, 1 = y, 2 = z
  double e_z = 0;            // eye to front face along the major axis, voxels
  glm::dvec3 eye_slice{0};   // the eye in slice coordinates (eye_slice.z = -e_z)
  std::vector<Region> regions;  // front to back, enclosing the whole volume
  int slices() const { return frame.dims.z; }
};

// Region boundaries for an eye e_z in front of a volume `slices` deep: as many regions as needed
// to enclose slice slices-1, each e_z 2^i slices thick (§2.2).
std::vector<Region> regionBoundaries(double e_z, int slices);

// Chooses the major axis (the axis most parallel to the view direction among those the eye is
// outside of), the flip and e_z. Throws Error when the eye is inside the volume.
Geometry computeGeometry(const Camera& camera, glm::ivec3 volume_size, const std::string& source);

// One slice's work for one level: the lattice origin and step in Q47.16, and the window of ray
// indices whose sample lies inside the slice (and inside the camera frustum).
struct SliceSetup {
  int slice = 0;
  int64_t origin_u = 0, origin_v = 0;  // position of ray (0, 0) in this slice
  int64_t step = 0;                    // distance between neighbouring rays in this slice
  int m_lo = 0, m_hi = -1, n_lo = 0, n_hi = -1;  // inclusive ray-index window
  int64_t samples() const {
    return m_hi < m_lo || n_hi < n_lo ? 0 : int64_t(m_hi - m_lo + 1) * (n_hi - n_lo + 1);
  }
};

struct Level {
  double lattice_depth = 1;       // D
  glm::dvec2 phase{0};            // lattice phase, voxels at depth D
  int m_lo = 0, m_hi = -1, n_lo = 0, n_hi = -1;  // rays held in the compositing buffer
  std::vector<SliceSetup> slices; // rear to front, the order they are processed back to front
  int width() const { return m_hi - m_lo + 1; }
  int height() const { return n_hi - n_lo + 1; }
};

// The rays a method casts. levels[0] is the front level, whose buffer is the baseplane.
struct RayPlan {
  Method method = Method::Er;
  double rate = 1;
  std::vector<Level> levels;
  int64_t samples() const;
  std::vector<int64_t> samplesPerSlice(int slices) const;  // front to back
  // Baseplane lattice at the front face (s = 0): position of ray (m_lo, n_lo) and spacing.
  glm::dvec2 baseplaneOrigin{0};
  double baseplaneSpacing = 1;
};

RayPlan planRays(const Geometry& g, const Camera& camera, Method method, double rate);

// Predicted sample totals from Eqs. 10 (over), 11 (under) and 12 (ER, per slice in region i:
// (N * e_z 2^(i+1) / (e_z + s))^2), summed over the slices s = 0 .. N-1 that exist.
double predictedSamples(Method method, double e_z, int n, double rate = 1);
std::vector<double> predictedSamplesPerSlice(Method method, double e_z, int n, double rate = 1);

// The homography taking final-image pixel coordinates (x, y, 1) (pixel centres at +0.5) to
// baseplane pixel coordinates (index relative to ray (m_lo, n_lo), times w).
glm::dmat3 imageToBaseplane(const Geometry& g, const Camera& camera, const RayPlan& plan);

// Camera basis and per-pixel ray directions in world coordinates.
struct CameraBasis {
  glm::dvec3 forward, right, up;
  double tan_half_fov, aspect;
  glm::dvec3 direction(double px, double py, glm::ivec2 image) const;
};
CameraBasis cameraBasis(const Camera& camera, const std::string& source);

}  // namespace ercube
