#include "host/scene/resolve.h"

#include <fmt/format.h>

#include <algorithm>

#include "host/scene/arch.h"
#include "host/util/error.h"

namespace ercube {

namespace {

void checkLevels(const Scene& scene, const RayPlan& plan) {
  for (size_t i = 0; i < plan.levels.size(); ++i) {
    const Level& l = plan.levels[i];
    const int64_t rays = l.m_hi < l.m_lo || l.n_hi < l.n_lo ? 0 : int64_t(l.width()) * l.height();
    if (rays > kMaxLevelRays)
      throw Error(
          fmt::format("{}: render.base_rate: level {} needs a {} x {} ray buffer, over the memory limit of {} rays "
                      "(kMaxLevelRays, docs/scene-format.md); lower render.base_rate or volume.size, or narrow "
                      "camera.fov_deg",
                      scene.source, i, l.width(), l.height(), kMaxLevelRays));
  }
}

}  // namespace

FramePlan planFrame(const Scene& scene, glm::ivec3 size, Method method) {
  FramePlan p;
  p.volume_size = size;
  p.method = method;
  p.geometry = computeGeometry(scene.camera, size, scene.source, method);
  p.plan = planRays(p.geometry, scene.camera, method, scene.render.base_rate);
  checkLevels(scene, p.plan);
  return p;
}

Frame prepareFrame(const Scene& scene, const Volume& volume, FramePlan plan) {
  if (plan.volume_size != volume.size)
    throw Error(
        fmt::format("{}: volume.size: the frame was planned for {} x {} x {} voxels, the volume has {} x {} x {}",
                    scene.source, plan.volume_size.x, plan.volume_size.y, plan.volume_size.z, volume.size.x,
                    volume.size.y, volume.size.z),
        kExitFailure);
  Frame f;
  f.volume = &volume;
  f.camera = scene.camera;
  f.geometry = std::move(plan.geometry);
  f.plan = std::move(plan.plan);
  f.datapath = scene.datapath;
  f.datapath.voxel_bits = volume.bits;
  if (f.datapath.preint_bits > 0) f.datapath.preint_bits = std::min(f.datapath.preint_bits, volume.bits);
  f.classification = buildClassificationLut(scene.transfer, f.datapath);
  if (f.datapath.preint_bits > 0) f.preintegrated = buildPreintegratedLut(scene.transfer, f.datapath);
  f.phong = phongModel(scene.light, scene.camera, f.geometry);
  f.shading = buildShadingLut(f.phong, f.datapath);
  f.transfer = scene.transfer;
  f.early_termination = isFrontToBack(plan.method) ? scene.render.early_termination : 0;
  if (scene.render.space_leaping && f.datapath.preint_bits == 0 && plan.method != Method::Novins)
    f.leap_block = int(archParams(scene).leap_block);
  return f;
}

Frame prepareFrame(const Scene& scene, const Volume& volume, Method method) {
  return prepareFrame(scene, volume, planFrame(scene, volume.size, method));
}

}  // namespace ercube
