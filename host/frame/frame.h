#pragma once
// The frame: everything the host resolves once from the scene before rendering (geometry, ray plan,
// tables, camera). The golden model, the array's program, the reference, the baselines and the final
// warp are all driven from one of these (host/scene/resolve.h makes it).
#include <cstdint>

#include "host/frame/geometry.h"
#include "host/frame/tables.h"
#include "host/frame/view.h"
#include "host/volume/volume.h"

namespace ercube {

struct Frame {
  const Volume* volume = nullptr;
  Camera camera;  // the view the geometry was computed from; the warp and the reference use it too
  Geometry geometry;
  RayPlan plan;
  ClassificationLut classification;
  PreintegratedLut preintegrated;  // built when datapath.preint_bits > 0
  ShadingLut shading;
  PhongModel phong;
  num::Datapath datapath;
  std::vector<TransferPoint> transfer;
  double early_termination = 0;
  // render.space_leaping: arch.leap_block, the edge of the golden model's min-max blocks
  // (host/frame/leap.h); 0: no leaping (also with pre-integration, where a sample cannot be skipped).
  int leap_block = 0;
};

// Largest compositing buffer (rays of one level, the baseplane among them) a frame may need: the
// golden model and the array hold 4 words per ray, several levels at once (docs/scene-format.md,
// "Limits").
inline constexpr int64_t kMaxLevelRays = int64_t{1} << 26;

// Slice-coordinate access to the volume by strides: the index permutation and flip of the slice
// frame, applied to addresses, never to the data (§1: no volume rotation).
struct SliceView {
  const uint16_t* data = nullptr;
  int64_t offset = 0, stride_u = 0, stride_v = 0, stride_s = 0;
  glm::ivec3 dims{0};
  SliceView(const Volume& vol, const SliceFrame& frame);
  int at(int u, int v, int s) const {  // zero outside the volume
    if (u < 0 || v < 0 || s < 0 || u >= dims.x || v >= dims.y || s >= dims.z) return 0;
    return data[offset + u * stride_u + v * stride_v + s * stride_s];
  }
};

}  // namespace ercube
