#include "rtl_model/interp.h"

#include "rtl_model/numerics.h"

namespace ercube::rtl {

Interp::Interp(sim::Module& parent, const std::string& name, const Control& control, int pe, Params params)
    : sim::Module(parent, name), control_(control), pe_(pe), params_(params),
      records_(*this, "record_buffer", control, pe, 2 * int(params.slice_lead) + 2, 8),
      operandStall_(stallCause("operand")), outStall_(stallCause("out_full")), sampleCount_(counter("samples")) {
  if (control.leaping()) leaptCount_ = &counter("samples_leapt");
  if (control.terminates()) terminatedCount_ = &counter("samples_terminated");
  const int L = control.program().levelCount();
  for (int i = 0; i < L; ++i) levelOrder_.push_back(control.program().backToFront() ? L - 1 - i : i);
}

// Moves to the next slice (or emits the end-of-level marker) and lists this PE's samples in it.
void Interp::enterSlice() {
  samples_.clear();
  next_ = 0;
  while (!done()) {
    const LevelRegs& level = control_.program().levels[levelOrder_[levelPos_]];
    if (++index_ < int(level.slices.size())) break;
    markerPending_ = true;
    return;
  }
  if (done()) return;
  const LevelRegs& level = control_.program().levels[levelOrder_[levelPos_]];
  const SliceRegs& sr = level.slices[index_];
  const int t = control_.sliceOrder(sr.slice);
  slice.write(t);
  sliceNow_ = t;
  records_.expireBelow(t);
  if (sr.empty()) return;
  const int P = control_.pes();
  const int cLo = Control::column(sr, sr.m_lo), cHi = Control::column(sr, sr.m_hi);
  for (int n = sr.n_lo; n <= sr.n_hi; ++n) {
    const int r = Control::row(sr, n);
    for (int c = cLo + floorMod(int64_t(pe_) - control_.owner(cLo + 1, r, sr.slice), P); c <= cHi; c += P) {
      const int64_t lo = num::ceilDiv(int64_t(c) * num::kPositionOne - sr.origin_u, sr.step);
      const int64_t hi = num::ceilDiv(int64_t(c + 1) * num::kPositionOne - sr.origin_u, sr.step) - 1;
      for (int64_t m = std::max<int64_t>(lo, sr.m_lo); m <= std::min<int64_t>(hi, sr.m_hi); ++m) {
        if (control_.leapt(sr, int(m), n)) {  // a transparent block: not taken (Control::leapt)
          leaptCount_->add();
          continue;
        }
        samples_.emplace_back(int(m), n);
      }
    }
  }
}

const RecordWord* Interp::corner(int t, int u, int v, bool& missing, int& reads) {
  const Program& p = control_.program();
  if (u >= p.nu || v >= p.nv) return &zero_;  // outside the volume: empty, no read
  const RecordWord* r = records_.peek(t, u, v);
  if (!r) missing = true;
  ++reads;
  return r;
}

// The record buffer has one write port per bank: the records of the left neighbour, this PE
// and the right neighbour live in different banks. Always inlined: called out of line it cost
// Array::run 0.3 % more instructions (callgrind, the 48³ checker on 16 PEs).
[[gnu::always_inline]] inline void Interp::acceptRecords(bool& worked) {
  bool bankWritten[3] = {false, false, false};
  int turn = 0;
  for (sim::In<VoxelRecord>* in : {&own, &neighbours})
    while (const VoxelRecord* front = in->front()) {
      const VoxelRecord& r = *front;
      if (turn > 2) break;
      const int bank = records_.bank(r.t, r.u, r.v, turn);
      if (bankWritten[bank]) break;
      bankWritten[bank] = true;
      ++turn;
      if (on_record_write) {
        VoxelRecord written = r;
        on_record_write(written, now());
        records_.put(r.t, r.u, r.v, {written.density, written.gradient});
      } else {
        records_.put(r.t, r.u, r.v, {r.density, r.gradient});
      }
      in->drop();
      worked = true;
    }
}

// The end-of-level marker, then the next level's first slice; false while `out` is full.
inline bool Interp::emitMarker() {
  if (!out.canPush()) return false;
  SampleToken marker;
  marker.marker = true;
  marker.level = levelOrder_[levelPos_];
  out.push(marker);
  markerPending_ = false;
  ++levelPos_;
  index_ = -1;
  enterSlice();
  return true;
}

// An opaque ray: the sample is not issued but passed over, without an issue slot, like the
// leapt ones; Composite moves the ray's entry on (termination.h). False while `passed_out` is full.
inline bool Interp::passOver(int level, int m, int n) {
  if (!passed_out.canPush()) return false;
  passed_out.push({level, index_, m, n});
  terminatedCount_->add();
  ++next_;
  return true;
}

// §2.4: the sample at (u, v) from its four corner records q (c, r), (c+1, r), (c, r+1),
// (c+1, r+1), density and gradient with the same weights, along u first and then along v
// (docs/numerics.md).
inline SampleToken Interp::interpolate(int level, int m, int n, const RecordWord* const (&q)[4], num::Position u,
                                       num::Position v) const {
  const num::Datapath& dp = control_.program().datapath;
  const int64_t fu = u.weight(dp.weight_bits), fv = v.weight(dp.weight_bits);
  auto bilinear = [&](auto field) {
    const int64_t r0 = num::lerpRound(field(*q[0]), field(*q[1]), fu, dp.weight_bits);
    const int64_t r1 = num::lerpRound(field(*q[2]), field(*q[3]), fu, dp.weight_bits);
    return num::lerpRound(r0, r1, fv, dp.weight_bits);
  };
  SampleToken s;
  s.level = level;
  s.index = index_;
  s.m = m;
  s.n = n;
  s.density = int32_t(bilinear([](const RecordWord& x) { return int64_t(x.density); }));
  for (int k = 0; k < 3; ++k)
    s.gradient[k] = int32_t(bilinear([k](const RecordWord& x) { return int64_t(x.gradient[k]); }));
  return s;
}

// Issues sample (m, n) of the current slice; false, with `blocked` set, while one of its corner
// records has not arrived or `out` is full (nothing is read or counted then). Left to the compiler,
// which calls it: forced inline into evaluate it cost Array::run 0.7 % more instructions.
inline bool Interp::issueSample(int level, int m, int n, int& blocked) {
  const SliceRegs& sr = control_.program().levels[level].slices[index_];
  const num::Position u = num::Position::ofRay(sr.origin_u, sr.step, m),
                      v = num::Position::ofRay(sr.origin_v, sr.step, n);
  const int c = u.voxel(), r = v.voxel();
  const int t = control_.sliceOrder(sr.slice);
  bool missing = false;
  int reads = 0;
  const RecordWord* q[4] = {corner(t, c, r, missing, reads), corner(t, c + 1, r, missing, reads),
                            corner(t, c, r + 1, missing, reads), corner(t, c + 1, r + 1, missing, reads)};
  if (missing) {
    blocked = operandStall_;
    return false;
  }
  if (!out.canPush()) {
    blocked = outStall_;
    return false;
  }
  records_.countReads(uint64_t(reads));
  out.push(interpolate(level, m, n, q, u, v));
  if (marks) marks->issued(level, m, n);
  sampleCount_.add();
  ++next_;
  return true;
}

void Interp::evaluate(sim::Cycle) {
  bool worked = false;
  acceptRecords(worked);
  const bool inputsWaiting = own.anyVisible() || neighbours.anyVisible();
  if (!started_) {
    started_ = true;
    enterSlice();
  }
  int blocked = -1;
  unsigned passedNow = 0;
  bool passWidth = false;
  for (unsigned issued = 0; issued < params_.throughput && !done();) {
    if (markerPending_) {
      if (!emitMarker()) {
        blocked = outStall_;
        break;
      }
      worked = true;
      ++issued;
      continue;
    }
    if (next_ >= samples_.size()) {
      enterSlice();
      continue;
    }
    const int level = levelOrder_[levelPos_];
    const auto [m, n] = samples_[next_];
    if (marks && marks->passable(level, m, n, now())) {
      if (!passOver(level, m, n)) {
        blocked = outStall_;
        passWidth = passedNow > 0;  // the channel's width this cycle, not its capacity: no event
        break;
      }
      ++passedNow;
      worked = true;
      continue;
    }
    if (!issueSample(level, m, n, blocked)) break;
    worked = true;
    ++issued;
  }
  if (worked) busy();
  progress.publish(sliceNow_);  // owed while a sideband is full: its Out port wakes us
  if (blocked >= 0) {
    // Words behind a used write port, or pass-overs behind their channel's width: no event would
    // wake us.
    if (inputsWaiting || passWidth)
      stall(blocked);
    else
      sleepStalled(blocked);
  } else if (done() && !inputsWaiting) {
    sleep();
  }
}

}  // namespace ercube::rtl
