#include "rtl_model/memory.h"

namespace ercube::rtl {

VoxelMemory::VoxelMemory(sim::Module& parent, const std::string& name, Params params)
    : sim::Module(parent, name), params_(params), reads_(counter("reads")) {}

void VoxelMemory::evaluate(sim::Cycle) {
  unsigned served = 0;
  while (served < params_.bandwidth && request.canPop()) {
    if (!to_gradient.canPush() || !to_link.canPush()) return stall(outFull_.id(*this));
    MemoryRequest r = request.pop();
    if (r.address < 0) {  // end-of-slice marker: only the gradient stage needs it
      to_gradient.push(r.voxel);
      ++served;
      continue;
    }
    r.voxel.density = words[size_t(r.address)];
    reads_.add();
    to_gradient.push(r.voxel);
    to_link.push(r.voxel);
    ++served;
  }
  if (served)
    busy();
  else
    sleep();
}

}  // namespace ercube::rtl
