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
//
// ER at the image's resolution (er-image, er-image-f2b) finds the depth d* = 1 / (t rate) where
// a pixel's footprint, t d on the slice plane at depth d, reaches 1/rate voxel. In front of it
// one level with D = d* has rays t d apart (at least one per pixel: t is the smallest footprint
// over the image); behind it the paper's regions begin, [d* 2^(i-1), d* 2^i) with D = d* 2^i, so
// that level 0's rays are the Bartlett merges of level 1's as between any two regions (§2.3).
// Where ER's own front rays are already at least one per pixel (d* <= 2 e_z), it is ER.
#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include <glm/mat3x3.hpp>
#include <glm/vec2.hpp>
#include <glm/vec3.hpp>

#include "host/frame/view.h"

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
  int first_slice;    // frontmost slice (may exceed last_slice: an empty region)
  int last_slice;     // rearmost slice
  double rear_depth;  // e_z 2^(i+1), where the region's rays are on the lattice
};

struct Geometry {
  SliceFrame frame;
  glm::ivec3 volume_size{0};    // x, y, z
  int major_axis = 2;           // 0 = x, 1 = y, 2 = z
  double e_z = 0;               // eye to front face along the major axis, voxels (negative: inside)
  glm::dvec3 eye_slice{0};      // the eye in slice coordinates (eye_slice.z = -e_z)
  double near = 1;              // camera.near: slices at depth e_z + s < near are clipped
  bool eye_inside = false;      // e_z < 0.25: only the image-following methods get here
  std::vector<Region> regions;  // ER's regions (§2.2), front to back, enclosing the whole volume
  int slices() const { return frame.dims.z; }
  // The depth the first regions and the baseplane are measured from: the front face, or the
  // near plane when the eye is inside.
  double frontDepth() const { return eye_inside ? near : e_z; }
  bool clipped(int s) const { return e_z + s < near; }
};

// Region boundaries for an eye e_z in front of a volume `slices` deep: as many regions as needed
// to enclose slice slices-1, each e_z 2^i slices thick (§2.2).
std::vector<Region> regionBoundaries(double e_z, int slices);
// The same with regions starting at depth `start` (>= e_z) instead of e_z: region i holds depths
// [start 2^i, start 2^(i+1)); region 0 also takes every slice in front of `start`.
std::vector<Region> regionBoundaries(double e_z, int slices, double start);

// Chooses the major axis (the axis most parallel to the view direction among those the eye is
// outside of), the flip and e_z. An eye inside the volume (or nearer to it than 0.25 voxel along
// every axis it looks along) is refused, unless the method follows the image (followsImage): then
// the major axis is the view's largest component and e_z is negative or small, and the slices
// nearer to the eye than camera.near are clipped.
Geometry computeGeometry(const Camera& camera, glm::ivec3 volume_size, const std::string& source,
                         Method method = Method::Er);

// One slice's work for one level: the lattice origin and step in Q47.16, and the window of ray
// indices whose sample lies inside the slice (and inside the camera frustum).
struct SliceSetup {
  int slice = 0;
  int64_t origin_u = 0, origin_v = 0;            // position of ray (0, 0) in this slice
  int64_t step = 0;                              // distance between neighbouring rays in this slice
  int m_lo = 0, m_hi = -1, n_lo = 0, n_hi = -1;  // inclusive ray-index window
  int64_t samples() const { return m_hi < m_lo || n_hi < n_lo ? 0 : int64_t(m_hi - m_lo + 1) * (n_hi - n_lo + 1); }
};

struct Level {
  double lattice_depth = 1;                      // D
  glm::dvec2 phase{0};                           // lattice phase, voxels at depth D
  int m_lo = 0, m_hi = -1, n_lo = 0, n_hi = -1;  // rays held in the compositing buffer
  std::vector<SliceSetup> slices;                // rear to front, the order they are processed back to front
  int width() const { return m_hi - m_lo + 1; }
  int height() const { return n_hi - n_lo + 1; }
};

// The rays a method casts. levels[0] is the front level, whose buffer is the baseplane.
struct RayPlan {
  Method method = Method::Er;
  double rate = 1;
  std::vector<Level> levels;
  // er-image: the depth d* / 2 where its regions start (e_z, or near with the eye inside, when
  // it is ER), and whether levels[0] is at the image's density (rays t d apart, d* > 2 e_z).
  double region_start = 0;
  bool image_level = false;
  // over-bartlett: levels = {ER's front lattice, no samples; ER's rear lattice, every slice}, and
  // the one filter between them is a Bartlett filter of width 2^wide_k (wide_k = ER's merges).
  int wide_k = 0;
  int64_t samples() const;
  std::vector<int64_t> samplesPerSlice(int slices) const;  // front to back
  // Baseplane lattice at depth baseplaneDepth (the front face s = 0, or the near plane when the
  // eye is inside): position of ray (m_lo, n_lo) and spacing.
  glm::dvec2 baseplaneOrigin{0};
  double baseplaneSpacing = 1;
  double baseplaneDepth = 1;
};

RayPlan planRays(const Geometry& g, const Camera& camera, Method method, double rate);

// Predicted sample totals from Eqs. 10 (over), 11 (under) and 12 (ER, per slice in region i:
// (N * e_z 2^(i+1) / (e_z + s))^2), summed over the slices s = 0 .. N-1 that exist.
// er-image: regions start at depth region_start (0: e_z, as ER), with level 0's rays
// region_start / (2 e_z) times denser than ER's in front of it.
// Slices nearer than `near` to the eye are clipped (0 in the vector).
double predictedSamples(Method method, double e_z, int n, double rate = 1, double region_start = 0, double near = 0);
std::vector<double> predictedSamplesPerSlice(Method method, double e_z, int n, double rate = 1, double region_start = 0,
                                             double near = 0);
// The smallest distance between neighbouring pixels' rays on the slice plane one voxel in front
// of the eye (t above): a pixel's footprint at depth d is at least t d.
double pixelFootprintSlope(const Geometry& g, const Camera& camera);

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
