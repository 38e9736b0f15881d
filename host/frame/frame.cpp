#include "host/frame/frame.h"

namespace ercube {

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
