#include "host/frame/frame.h"

#include <fmt/format.h>

#include <algorithm>

#include "host/util/error.h"
#include "host/driver/sim_setup.h"

namespace ercube {

namespace {

void checkLevels(const Scene& scene, const RayPlan& plan) {
  for (size_t i = 0; i < plan.levels.size(); ++i) {
    const Level& l = plan.levels[i];
    const int64_t rays = l.m_hi < l.m_lo || l.n_hi < l.n_lo ? 0 : int64_t(l.width()) * l.height();
    if (rays > kMaxLevelRays)
      throw Error(fmt::format("{}: render.base_rate: level {} needs a {} x {} ray buffer, over the memory limit of {} rays "
                              "(kMaxLevelRays, docs/scene-format.md); lower render.base_rate or volume.size, or narrow "
                              "camera.fov_deg", scene.source, i, l.width(), l.height(), kMaxLevelRays));
  }
}

}  // namespace

void checkFrame(const Scene& scene, glm::ivec3 size, Method method) {
  const Geometry g = computeGeometry(scene.camera, size, scene.source, method);
  checkLevels(scene, planRays(g, scene.camera, method, scene.render.base_rate));
}

FrameSetup prepareFrame(const Scene& scene, const Volume& volume, Method method) {
  FrameSetup f;
  f.volume = &volume;
  f.geometry = computeGeometry(scene.camera, volume.size, scene.source, method);
  f.plan = planRays(f.geometry, scene.camera, method, scene.render.base_rate);
  checkLevels(scene, f.plan);
  f.datapath = scene.datapath;
  f.datapath.voxel_bits = volume.bits;
  if (f.datapath.preint_bits > 0) f.datapath.preint_bits = std::min(f.datapath.preint_bits, volume.bits);
  f.classification = buildClassificationLut(scene.transfer, f.datapath);
  if (f.datapath.preint_bits > 0) f.preintegrated = buildPreintegratedLut(scene.transfer, f.datapath);
  f.phong = phongModel(scene, f.geometry);
  f.shading = buildShadingLut(f.phong, f.datapath);
  f.transfer = scene.transfer;
  f.early_termination = isFrontToBack(method) ? scene.render.early_termination : 0;
  if (scene.render.space_leaping && f.datapath.preint_bits == 0 && method != Method::Novins)
    f.leap_block = int(archParams(scene).leap_block);
  return f;
}

SliceView::SliceView(const Volume& vol, const SliceFrame& frame) : data(vol.voxels.data()), dims(frame.dims) {
  const int64_t strides[3] = {1, vol.size.x, int64_t(vol.size.x) * vol.size.y};
  stride_u = strides[frame.axis[0]];
  stride_v = strides[frame.axis[1]];
  stride_s = strides[frame.axis[2]];
  if (frame.flip_s) {
    offset = (dims.z - 1) * stride_s;
    stride_s = -stride_s;
  }
}

}  // namespace ercube
