#include "rtl_model/fetch.h"

#include "rtl_model/skew.h"

namespace ercube::rtl {

Fetch::Fetch(sim::Module& parent, const std::string& name, const Control& control, int pe, Params params)
    : sim::Module(parent, name), control_(control), pe_(pe), params_(params),
      stallLead_(stallCause("slice_buffer_full")) {
  if (control.leaping()) leapt_ = &counter("voxels_leapt");
  advanceToNeeded();
  startRow();
}

bool Fetch::needed(int t) const { return control_.sliceNeeded(t); }

// Skipped slices are announced with one end marker for the last of them: the gradient stage's
// slice register, which bounds how far fetch may run ahead, must pass them too, or a run of more
// than slice_lead skipped slices would wait for it forever.
void Fetch::advanceToNeeded() {
  const int from = t_;
  while (t_ < control_.program().ns && !needed(t_)) ++t_;
  if (t_ > from && t_ < control_.program().ns) skippedEnd_ = t_ - 1;
}

// The first column of row v_ this PE owns: u = (pe - v - s') mod P (skew.h).
void Fetch::startRow() {
  if (done()) return;
  const int s = control_.sliceAt(t_);
  u_ = floorMod(int64_t(pe_) - control_.owner(0, v_, s), control_.pes());
}

MemoryRequest Fetch::endOfSlice(int t) {
  MemoryRequest end;
  end.voxel = {t, -1, -1, 0};
  end.address = -1;
  return end;
}

void Fetch::evaluate(sim::Cycle) {
  const Program& p = control_.program();
  const int slowestNeighbour = neighbour_gradients.slowest();
  unsigned issued = 0;
  while (issued < params_.bandwidth && !done()) {
    if (skippedEnd_ >= 0) {
      if (!request.canPush()) return issued ? busy() : sleepStalled(outFull_.id(*this));
      request.push(endOfSlice(skippedEnd_));
      skippedEnd_ = -1;
      ++issued;
      continue;
    }
    if (t_ > gradient_slice->read() + int(params_.slice_lead)) return issued ? busy() : sleepStalled(stallLead_);
    // The neighbours' neighbour buffers hold this slice's voxels too (progress.h).
    if (control_.neighbourLead(t_, slowestNeighbour, params_.slice_lead))
      return issued ? busy() : sleepStalled(neighbourLead_.id(*this));
    if (u_ >= p.nu) {  // row finished
      if (v_ + 1 >= p.nv) {
        // Slice finished: tell the gradient stage, which may own no voxel of the next slices.
        if (!request.canPush()) return issued ? busy() : sleepStalled(outFull_.id(*this));
        request.push(endOfSlice(t_));
        ++issued;
        v_ = 0;
        ++t_;
        advanceToNeeded();
      } else {
        ++v_;
      }
      startRow();
      continue;
    }
    if (!control_.densityNeeded(t_, u_, v_)) {
      // Space leaping: no taken sample reads this voxel, its record or its neighbours'. The
      // address generator passes it without a memory cycle (it reads the leap table a block at
      // a time, Control::densityNeeded).
      leapt_->add();
      u_ += control_.pes();
      continue;
    }
    if (!request.canPush()) return issued ? busy() : sleepStalled(outFull_.id(*this));
    const int s = control_.sliceAt(t_);
    int xyz[3];
    xyz[p.axis[0]] = u_;
    xyz[p.axis[1]] = v_;
    xyz[p.axis[2]] = p.flip_s ? p.ns - 1 - s : s;
    MemoryRequest r;
    r.voxel = {t_, u_, v_, 0};
    r.address = skewedAddress(xyz[0], xyz[1], xyz[2], p.volume_size[0], p.volume_size[1], control_.pes());
    request.push(r);
    u_ += control_.pes();
    ++issued;
  }
  if (issued)
    busy();
  else if (done())
    sleep();
}

}  // namespace ercube::rtl
