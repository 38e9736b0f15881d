#include "rtl_model/gradient.h"

namespace ercube::rtl {

Gradient::Gradient(sim::Module& parent, const std::string& name, const Control& control, int pe, Params params)
    : sim::Module(parent, name), control_(control), params_(params),
      voxelFifo_(*this, "voxel_fifo", params.voxel_fifo, 2),
      neighbourBuffer_(*this, "neighbour_buffer", control, pe, 2 * int(params.slice_lead) + 3, 2),
      operandStall_(stallCause("operand")), leadStall_(stallCause("record_buffer_full")), records_(counter("records")) {
}

int32_t Gradient::density(int t, int u, int v) {
  const Program& p = control_.program();
  if (t < 0 || t >= p.ns || u < 0 || v < 0 || u >= p.nu || v >= p.nv) return 0;
  const int32_t* d = neighbourBuffer_.peek(t, u, v);
  return d ? *d : -1;
}

// Slices before t-1 are no longer needed by any gradient of slice t or later.
void Gradient::advanceSlice(int t) {
  if (t == current_) return;
  current_ = t;
  slice.write(t);
  neighbourBuffer_.expireBelow(t - 1);
}

// The neighbour buffer has one write port per bank (the left and the right neighbour's voxels
// live in different banks); the own-voxel FIFO takes one word a cycle while it has room.
void Gradient::acceptInputs(bool& worked) {
  bool bankWritten[3] = {false, false, false};
  int turn = 0;
  while (const VoxelWord* front = neighbours.front()) {
    const VoxelWord& w = *front;
    if (turn > 1) break;  // two banks: the left and the right neighbour's voxels
    const int bank = neighbourBuffer_.bank(w.t, w.u, w.v, turn);
    if (bankWritten[bank]) break;
    bankWritten[bank] = true;
    ++turn;
    neighbourBuffer_.put(w.t, w.u, w.v, w.density);
    neighbours.drop();
    worked = true;
  }
  if (own.canPop() && !voxelFifo_.full()) {
    voxelFifo_.push(own.pop());
    worked = true;
  }
}

// The run-ahead bound holds for every word, the end markers and the voxels of slices without
// samples included: the slice register (which bounds Fetch, and through the neighbours'
// fetch their gradients) must never pass interp + slice_lead, or a neighbour's records could
// outrun this PE's record buffer where a run of PEs has no samples (ercube difftest seed 566:
// 37 PEs, 4 x 4 rays). The stall cause that holds word w back, or -1.
inline int Gradient::runAheadStall(const VoxelWord& w, int slowestNeighbour) {
  const int t = w.u < 0 ? w.t + 1 : w.t;
  if (t > interp_slice->read() + int(params_.slice_lead)) return leadStall_;
  // The neighbours' record buffers hold this slice's records too (progress.h).
  if (control_.neighbourLead(t, slowestNeighbour, params_.slice_lead)) return neighbourLead_.id(*this);
  return -1;
}

// Whether a sample that is taken reads voxel w's record: not in a slice without samples, nor
// (space leaping) where no taken sample has it as a corner. Otherwise w was read only for the
// neighbours' gradients.
inline bool Gradient::recordWanted(const VoxelWord& w) const {
  return control_.program().slice_has_samples[control_.sliceAt(w.t)] && control_.recordNeeded(w.t, w.u, w.v);
}

// The six operands are in: count their reads (those inside the volume) now, once.
inline void Gradient::countOperandReads(const VoxelWord& w, int ahead) {
  const Program& p = control_.program();
  auto inside = [&](int t, int u, int v) { return t >= 0 && t < p.ns && u >= 0 && v >= 0 && u < p.nu && v < p.nv; };
  const uint64_t reads = uint64_t(inside(w.t, w.u - 1, w.v)) + inside(w.t, w.u + 1, w.v) + inside(w.t, w.u, w.v - 1) +
                         inside(w.t, w.u, w.v + 1) + inside(w.t - ahead, w.u, w.v) + inside(w.t + ahead, w.u, w.v);
  neighbourBuffer_.countReads(reads);
}

// Voxel w's record: its density and its central-difference gradient, to this PE's interpolation
// stage and to both neighbours. False, with `blocked` set, while an operand has not arrived or an
// output is full.
inline bool Gradient::emitRecord(const VoxelWord& w, int& blocked) {
  // g_s = d(s+1) - d(s-1); in processing order s+1 is t-1 back to front, t+1 front to back.
  const int ahead = control_.program().backToFront() ? -1 : 1;
  const int32_t du0 = density(w.t, w.u - 1, w.v), du1 = density(w.t, w.u + 1, w.v);
  const int32_t dv0 = density(w.t, w.u, w.v - 1), dv1 = density(w.t, w.u, w.v + 1);
  const int32_t ds0 = density(w.t - ahead, w.u, w.v), ds1 = density(w.t + ahead, w.u, w.v);
  if (du0 < 0 || du1 < 0 || dv0 < 0 || dv1 < 0 || ds0 < 0 || ds1 < 0) {
    blocked = operandStall_;
    return false;
  }
  if (!to_interp.canPush() || !to_link.canPush()) {
    blocked = outFull_.id(*this);
    return false;
  }
  countOperandReads(w, ahead);
  const VoxelRecord r{w.t, w.u, w.v, w.density, {du1 - du0, dv1 - dv0, ds1 - ds0}};
  to_interp.push(r);
  to_link.push(r);
  records_.add();
  return true;
}

void Gradient::evaluate(sim::Cycle) {
  bool worked = false;
  acceptInputs(worked);
  const int slowestNeighbour = neighbour_interps.slowest();
  int blocked = -1;
  for (unsigned done = 0; done < params_.throughput && !voxelFifo_.empty();) {
    const VoxelWord w = voxelFifo_.front();
    blocked = runAheadStall(w, slowestNeighbour);
    if (blocked >= 0) break;
    if (w.u < 0) {  // end of slice w.t: this PE may own nothing of the next one
      advanceSlice(w.t + 1);
      voxelFifo_.pop();
      worked = true;
      continue;
    }
    if (!recordWanted(w)) {
      voxelFifo_.pop();
      continue;
    }
    advanceSlice(w.t);
    if (!emitRecord(w, blocked)) break;
    voxelFifo_.pop();
    worked = true;
    ++done;
  }
  if (worked) busy();
  progress.publish(current_);  // owed while a sideband is full: its Out port wakes us
  // Words still waiting behind a used write port: stay awake (no input event would wake us).
  const bool inputsWaiting = neighbours.anyVisible() || (own.anyVisible() && !voxelFifo_.full());
  if (blocked >= 0) {
    if (inputsWaiting)
      stall(blocked);
    else
      sleepStalled(blocked);
  } else if (voxelFifo_.empty() && !inputsWaiting) {
    sleep();
  }
}

}  // namespace ercube::rtl
