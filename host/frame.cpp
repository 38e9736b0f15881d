#include "host/frame.h"

namespace ercube {

FrameSetup prepareFrame(const Scene& scene, const Volume& volume, Method method) {
  FrameSetup f;
  f.volume = &volume;
  f.geometry = computeGeometry(scene.camera, volume.size, scene.source);
  f.plan = planRays(f.geometry, scene.camera, method, scene.render.base_rate);
  f.datapath = scene.datapath;
  f.datapath.voxel_bits = volume.bits;
  f.classification = buildClassificationLut(scene.transfer, f.datapath);
  f.phong = phongModel(scene, f.geometry);
  f.shading = buildShadingLut(f.phong, f.datapath);
  f.transfer = scene.transfer;
  f.early_termination = method == Method::ErFrontToBack ? scene.render.early_termination : 0;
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
