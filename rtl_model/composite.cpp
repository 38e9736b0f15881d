#include "rtl_model/composite.h"

#include <algorithm>
#include <vector>

#include "rtl_model/numerics.h"

namespace ercube::rtl {

// The levels' lattices, for the buffer's placement of its entries (the order the stage visits
// its rays: rows, and in a row every P-th column, not addresses).
static std::vector<DirectMappedMemory<RayValue>::Lattice> bufferLayout(const Program& p, int pes) {
  std::vector<DirectMappedMemory<RayValue>::Lattice> layout;
  for (const LevelRegs& l : p.levels)
    layout.push_back(
        {uint64_t(std::max(1, l.m_hi - l.m_lo + 1)), uint64_t(std::max(1, l.n_hi - l.n_lo + 1)), uint64_t(pes)});
  return layout;
}

Composite::Composite(sim::Module& parent, const std::string& name, const Control& control, int pe, Params params)
    : sim::Module(parent, name), control_(control), pe_(pe), params_(params),
      byA_(num::unormMax(control.program().datapath.alpha_bits)),
      byB_(num::unormMax(control.program().datapath.buffer_bits)),
      byC_(num::unormMax(control.program().datapath.color_bits)),
      byCA_(num::unormMax(control.program().datapath.color_bits) *
            num::unormMax(control.program().datapath.alpha_bits)),
      buffer_(*this, "buffer", compositeEntryBytes(control.program().datapath), params.buffer_entries,
              bufferLayout(control.program(), control.pes())),
      ports_(params.buffer_ports, params.buffer_ports), toLink_(*this, "to_link", params.outbox_depth, 8),
      toMerge_(*this, "to_merge", params.outbox_depth, 8), loop_(*this, "loop", params.outbox_depth, 8),
      toReadout_(*this, "to_readout", params.outbox_depth, 8), hazardStall_(stallCause("ray_hazard")),
      barrierStall_(stallCause("merge_barrier")), outStall_(stallCause("out_full")), composited_(counter("samples")),
      hops_(counter("ray_hops")) {
  const int L = control.program().levelCount();
  firstLevel_ = currentLevel_ = control.program().backToFront() ? L - 1 : 0;
  levelEnd_.assign(L, 0);
  if (control.program().datapath.preint_bits > 0) preintReads_ = &counter("preint_lut_reads");
  if (control.terminates()) {
    terminated_ = &counter("rays_terminated");
    passedOver_ = &counter("samples_passed_over");
  }
}

void Composite::sendContribution(int phase, int level, int m, int n, const RayValue& value) {
  Outgoing& o = retiring_[retiringCount_++];
  o.final = false;
  o.msg = Message{};
  o.msg.kind = MsgKind::Contribution;
  o.msg.src = int16_t(pe_);
  o.msg.dst = int16_t(control_.anchorPe(level, m, n));
  o.msg.level = phase;
  o.msg.a = m;
  o.msg.b = n;
  o.msg.value = value;
}

// §2.3: back to front, a ray adds its value with Bartlett weights to the up to 2 x 2 parents
// whose 3 x 3 footprints hold it; front to back it hands its value to the 3 x 3 children it
// interpolates (each child divides by its own number of parents, docs/architecture.md). The
// contributions wait in `retiring_` and enter the outboxes as they have room.
void Composite::retire(int level, int m, int n, const RayValue& value) {
  retiringCount_ = retiringPos_ = 0;
  const int phase = control_.phaseAfterLevel(level);
  if (phase < 0) {
    Outgoing& o = retiring_[retiringCount_++];
    o.final = true;
    o.word = {false, m, n, colourOnly(value)};
    return;
  }
  // A zero ray hands nothing on: its parents' (children's) sums and first samples are the same
  // without it. Rays that never meet the volume are zero, and on a wide view there are many.
  if (isZeroRay(value)) return;
  const Control::Phase ph = control_.phase(phase);
  const LevelRegs& target = control_.program().levels[ph.to];
  if (ph.split) {
    for (int cn = 2 * n - 1; cn <= 2 * n + 1; ++cn)
      for (int cm = 2 * m - 1; cm <= 2 * m + 1; ++cm)
        if (target.holds(cm, cn)) sendContribution(phase, ph.to, cm, cn, value);
    return;
  }
  num::forEachBartlettParent(m, n, [&](int pm, int pn, int w) {
    if (!target.holds(pm, pn)) return;
    RayValue weighted;
    for (int k = 0; k < num::kRayChannels; ++k) weighted[k] = w * value[k];
    sendContribution(phase, ph.to, pm, pn, weighted);
  });
}

// Moves the retirement's words into their outboxes while they have room; true when all are in.
bool Composite::drainRetirement() {
  while (retiringPos_ < retiringCount_) {
    const Outgoing& o = retiring_[retiringPos_];
    if (o.final) {
      if (toReadout_.full()) return false;
      toReadout_.push(o.word);
    } else {
      auto& box = o.msg.dst == pe_ ? toMerge_ : toLink_;
      if (box.full()) return false;
      box.push(o.msg);
    }
    ++retiringPos_;
  }
  retiringCount_ = retiringPos_ = 0;
  return true;
}

// The end-of-level marker: the rays of `level` anchored here that the level never sampled are
// retired now, with their deposit; when the level retires into the readout, also those never
// deposited, as zero, so that every front-level ray is read out exactly once. The stage walks
// them in address order, one buffer read a cycle (stepLevelEnd). Every ray the level sampled
// was retired at its last sample: nothing else of the level is left.
void Composite::beginLevelEnd(int level) {
  endingLevel_ = level;
  endingKeys_.clear();
  endingPos_ = 0;
  std::vector<uint64_t> resident;  // the level's entries, in address order
  buffer_.addressesOf(uint8_t(level), resident);
  if (control_.phaseAfterLevel(level) >= 0) {
    // Into the next phase: a ray without a deposit would contribute zero, so only the resident.
    for (uint64_t a : resident) {
      int m = 0, n = 0;
      control_.rayAt(level, a, m, n);
      endingKeys_.push_back(rayKey(level, m, n));
    }
    return;
  }
  // Into the readout: every unsampled ray anchored here, deposited or not. Nothing the level
  // sampled may be left: every resident ray of the level must be one of the walk's.
  size_t walked = 0;
  for (const Control::RayRef& r : control_.anchoredRays(level, pe_)) {
    if (r.sampled) continue;
    endingKeys_.push_back(rayKey(level, r.m, r.n));
    walked += std::binary_search(resident.begin(), resident.end(), control_.compositeAddress(level, r.m, r.n));
  }
  if (resident.size() != walked)
    throw sim::ModelError(path() + ": level " + std::to_string(level) + " ended with " +
                          std::to_string(resident.size() - walked) + " sampled rays still in the compositing buffer");
}

// One step of the walk; true when the level is over. `blocked` names what held it up.
bool Composite::stepLevelEnd(int& blocked) {
  if (!drainRetirement()) {
    blocked = outStall_;
    return false;
  }
  if (endingPos_ < endingKeys_.size()) {
    if (!ports_.canRead(now())) return false;
    ports_.read(now());
    RayValue taken{};
    const uint64_t key = endingKeys_[endingPos_++];
    const int m = rayKeyM(key), n = rayKeyN(key);
    buffer_.take(control_.compositeAddress(endingLevel_, m, n), uint8_t(endingLevel_),
                 taken);  // absent: never deposited, zero
    retire(endingLevel_, m, n, taken);
    if (!drainRetirement()) blocked = outStall_;
    return false;
  }
  // Then this PE's barrier token for the phase, on the same routes as its contributions.
  const int phase = control_.phaseAfterLevel(endingLevel_);
  const int next = endingLevel_ + (control_.program().backToFront() ? -1 : 1);
  const bool last = next < 0 || next >= control_.program().levelCount();
  const bool needLink = phase >= 0 && control_.pes() > 1;
  if ((phase >= 0 && toMerge_.full()) || (needLink && toLink_.full()) || (last && toReadout_.full())) {
    blocked = outStall_;
    return false;
  }
  if (phase >= 0) {
    Message token;
    token.kind = MsgKind::Token;
    token.src = token.dst = int16_t(pe_);
    token.level = phase;
    toMerge_.push(token);
    if (needLink) toLink_.push(token);
  }
  finishLevel(endingLevel_);
  return true;
}

void Composite::finishLevel(int level) {
  levelEnd_[level] = now();
  const int L = control_.program().levelCount();
  const int next = control_.program().backToFront() ? level - 1 : level + 1;
  if (next < 0 || next >= L) {
    finished_ = true;
    toReadout_.push({true, 0, 0, {}});
  }
  currentLevel_ = next;
  endingLevel_ = -1;
}

bool Composite::flushOutputs() {
  bool moved = sim::flush(toLink_, to_link);
  moved |= sim::flush(toMerge_, to_merge);
  moved |= sim::flush(loop_, loop_out);
  moved |= sim::flush(toReadout_, to_readout);
  return moved;
}

void Composite::write(int level, int m, int n, RayValue value) {
  if (on_buffer_write) on_buffer_write(value, level, m, n, now());
  buffer_.put(control_.compositeAddress(level, m, n), uint8_t(level), value);
  if (marks && control_.opaque(value)) marks->setOpaque(level, m, n, now());  // Interp may pass its samples over
}

// A ray's entry after its sample here: to the PE of its next sample (`box` the loop or the link's
// outbox), or, after its last, retired.
void Composite::moveOn(int level, int m, int n, int dst, sim::Queue<Message>* box, const RayValue& ray) {
  if (!box) {
    retire(level, m, n, ray);
    drainRetirement();
    return;
  }
  Message st;
  st.kind = MsgKind::RayState;
  st.src = int16_t(pe_);
  st.dst = int16_t(dst);
  st.level = level;
  st.a = m;
  st.b = n;
  st.value = ray;
  if (on_outbox) on_outbox(st, now());
  box->push(st);
  if (dst != pe_) hops_.add();
}

// The samples Interp passed over (termination.h), in its order: each moves its opaque ray's
// entry on as a composited sample would, without compositing, sharing the buffer's read port with
// the samples. One of a level waits for the level (its rays' deposits), as the level's samples do.
void Composite::passOvers(bool& worked, int& blocked) {
  const Program& p = control_.program();
  for (unsigned done = 0; done < params_.throughput; ++done) {
    const PassOver* front = passed.front();
    if (!front) return;
    const PassOver& o = *front;
    if (endingLevel_ >= 0 || o.level != currentLevel_ || (o.level != firstLevel_ && readyLevel_ != o.level)) return;
    if (!drainRetirement()) {
      blocked = outStall_;
      return;
    }
    const int next = control_.nextSample(o.level, o.index, o.m, o.n);
    const int dst = next >= 0 ? control_.samplePe(p.levels[size_t(o.level)].slices[size_t(next)], o.m, o.n) : -1;
    sim::Queue<Message>* box = next < 0 ? nullptr : dst == pe_ ? &loop_ : &toLink_;
    if (box && box->full()) {
      blocked = box->fullCause();
      return;
    }
    if (!ports_.canRead(now())) return;
    RayValue ray{};
    if (!buffer_.take(control_.compositeAddress(o.level, o.m, o.n), uint8_t(o.level), ray)) {
      blocked = hazardStall_;  // the entry is still on its way (the loop, or from the previous PE)
      return;
    }
    ports_.read(now());
    passedOver_->add();
    moveOn(o.level, o.m, o.n, dst, box, ray);
    passed.drop();
    worked = true;
  }
}

// Whether the pass-over at the head of its stream was issued before the sample at the head of
// its own, in Interp's slice order (a pass-over of a slice goes before that slice's samples).
bool Composite::passOverIsOlder() const {
  const PassOver* o = passed.front();
  if (!o) return false;
  const SampleToken* s = samples.front();
  return !s || (s->level == o->level && !s->marker && s->index >= o->index);
}

// Arriving rays and deposits are buffer writes: as many a cycle as the write ports allow, the
// stage's own loop first. Deposit markers write nothing.
void Composite::acceptInputs(bool& worked) {
  const sim::Cycle t = now();
  for (sim::In<Message>* in : {&loop_in, &rays})
    for (const Message* r; ports_.canWrite(t) && (r = in->front()); worked = true) {
      write(r->level, r->a, r->b, r->value);
      ports_.write(t);
      in->drop();
    }
  while (const Deposit* front = deposits.front()) {
    const Deposit& d = *front;
    if (d.marker) {
      readyLevel_ = d.level;
    } else {
      if (!ports_.canWrite(t)) break;
      write(d.level, d.m, d.n, d.value);
      ports_.write(t);
    }
    deposits.drop();
    worked = true;
  }
}

// Over (back to front) or under (front to back, with early ray termination), at buffer
// precision (docs/numerics.md).
void Composite::composite(const SampleToken& s, RayValue& ray) const {
  const Program& p = control_.program();
  const num::Datapath& dp = p.datapath;
  const int64_t mb = num::unormMax(dp.buffer_bits), ma = num::unormMax(dp.alpha_bits);
  if (control_.opaque(ray)) return;  // terminated
  int64_t a = s.rgba[num::kAlpha];
  num::Rgba<int64_t> colour{s.colour[0], s.colour[1], s.colour[2], s.colour[3]};
  std::array<int64_t, 3> lit{s.rgba[0], s.rgba[1], s.rgba[2]};  // Shade lit them in place
  if (dp.preint_bits > 0) a = classifySegment(s, ray, colour, lit);
  if (p.backToFront()) {
    for (int k = 0; k < 4; ++k) ray[k] = std::min(mb, colour[k] + num::scaleRound(ray[k], ma - a, byA_));
  } else {
    const int64_t transparency = mb - ray[num::kAlpha];
    for (int k = 0; k < 4; ++k) ray[k] = std::min(mb, ray[k] + num::scaleRound(colour[k], transparency, byB_));
    if (control_.opaque(ray)) completeOpaque(ray, lit);
  }
  ray[num::kDensityChannel] = s.preint_index;
}

// Early ray termination completes the ray this sample made opaque (docs/numerics.md, section 7, "Early ray
// termination"): the light its later samples would have added through the remaining
// transparency is taken to be this sample's lit colour, and the ray becomes fully opaque. One
// more multiply-add a channel, once a ray.
void Composite::completeOpaque(RayValue& ray, const std::array<int64_t, 3>& lit) const {
  const int64_t mb = num::unormMax(control_.program().datapath.buffer_bits);
  const int64_t transparency = mb - ray[num::kAlpha];
  for (int k = 0; k < 3; ++k) ray[k] = int32_t(std::min(mb, ray[k] + num::scaleRound(lit[k], transparency, byC_)));
  ray[num::kAlpha] = int32_t(mb);
}

// Pre-integrated classification: the LUT entry of the segment from the ray's last sample to this
// one (front nearer the eye), lit and premultiplied at buffer precision as Shade lights a sample
// (docs/numerics.md, 5.1), and lit alone (`lit`). Returns the opacity.
int64_t Composite::classifySegment(const SampleToken& s, const RayValue& ray, num::Rgba<int64_t>& colour,
                                   std::array<int64_t, 3>& lit) const {
  const Program& p = control_.program();
  const num::Datapath& dp = p.datapath;
  const int64_t mb = num::unormMax(dp.buffer_bits), mc = num::unormMax(dp.color_bits);
  const int64_t last = ray[num::kDensityChannel];
  const int64_t front = p.backToFront() ? s.preint_index : last, back = p.backToFront() ? last : s.preint_index;
  const auto& e = p.preintegrated[size_t((front << dp.preint_bits) + back)];
  preintReads_->add();
  const int64_t a = e[num::kAlpha];
  for (int k = 0; k < 3; ++k) {
    lit[k] = num::clampTo(num::scaleRound(e[k], s.shade[0], byC_) + s.shade[1], 0, mc);
    colour[k] = num::scaleRound(lit[k], a * mb, byCA_);
  }
  colour[num::kAlpha] = num::scaleRound(a, mb, byA_);
  return a;
}

// The read-modify-write of sample s into its ray's entry (composite), which then moves on to the
// ray's next sample. False while the ray's outbox is full or its entry is still on its way
// (`blocked` says which), or while the read port is taken this cycle. Always inlined: called out
// of line it cost Array::run 0.3 % more instructions (callgrind, the 48³ checker on 16 PEs).
[[gnu::always_inline]] inline bool Composite::compositeSample(const SampleToken& s, int& blocked) {
  // Where the ray goes next, to check its outbox before the read-modify-write.
  const int next = control_.nextSample(s.level, s.index, s.m, s.n);
  const int dst = next >= 0 ? control_.samplePe(control_.program().levels[s.level].slices[next], s.m, s.n) : -1;
  sim::Queue<Message>* box = next < 0 ? nullptr : dst == pe_ ? &loop_ : &toLink_;
  if (box && box->full()) {
    blocked = box->fullCause();
    return false;
  }
  if (!ports_.canRead(now())) return false;
  RayValue ray{};
  if (!buffer_.take(control_.compositeAddress(s.level, s.m, s.n), uint8_t(s.level), ray) &&
      !control_.firstSample(s.level, s.index, s.m, s.n)) {
    blocked = hazardStall_;  // the ray's previous update is still on its way
    return false;
  }
  ports_.read(now());
  const bool wasOpaque = terminated_ && control_.opaque(ray);
  composite(s, ray);
  composited_.add();
  if (marks) marks->composited(s.level, s.m, s.n, now());
  if (terminated_ && !wasOpaque && control_.opaque(ray)) terminated_->add();
  moveOn(s.level, s.m, s.n, dst, box, ray);
  return true;
}

// Sleep only when nothing can change before an input arrives or a full output drains: with
// inputs behind a used port, a level end in progress, or an output that moved this cycle (an
// outbox with room again, or one that merely reached its channel's width), stay awake.
inline void Composite::sleepOrStall(bool worked, bool flushed, int blocked) {
  const bool outputsEmpty = toLink_.empty() && toMerge_.empty() && loop_.empty() && toReadout_.empty();
  const bool pendingOut = retiringPos_ < retiringCount_;
  const bool inputsWaiting = loop_in.anyVisible() || rays.anyVisible() || deposits.anyVisible() || passed.anyVisible();
  const bool walking = endingLevel_ >= 0 && blocked < 0;
  if (inputsWaiting || walking || (flushed && (pendingOut || !outputsEmpty || blocked >= 0))) {
    if (blocked >= 0) stall(blocked);
  } else if (blocked >= 0) {
    sleepStalled(blocked);
  } else if (!worked) {
    if (outputsEmpty)
      sleep();
    else
      sleepStalled(outStall_);
  }
}

void Composite::evaluate(sim::Cycle) {
  bool worked = false;
  acceptInputs(worked);
  bool flushed = flushOutputs();
  worked |= flushed;
  int blocked = -1;
  // The two streams share the buffer's read port in Interp's order: the pass-over first when it
  // was issued before the head sample, else after the samples. Served only after them, they
  // waited for a cycle without a sample, and their opaque rays' entries reached the next PE late;
  // that PE, not knowing the ray opaque yet, issued its sample, which then waited for the entry
  // at the head of the sample stream (docs/architecture.md, "Early termination in the array").
  if (marks && passOverIsOlder()) passOvers(worked, blocked);
  for (unsigned done = 0; done < params_.throughput;) {
    if (endingLevel_ >= 0) {
      const size_t before = endingPos_;
      if (stepLevelEnd(blocked)) {
        worked = true;
        ++done;
        continue;
      }
      worked |= endingPos_ != before;
      break;
    }
    if (!drainRetirement()) {
      blocked = outStall_;
      break;
    }
    const SampleToken* front = samples.front();
    if (!front) break;
    const SampleToken& s = *front;
    // A level starts once its merged or split rays are all in (the first level has none); the
    // end-of-level marker waits too, since it retires the rays the level never sampled.
    if (s.level != firstLevel_ && readyLevel_ != s.level) {
      blocked = barrierStall_;
      break;
    }
    if (s.marker) {
      // The level's passed-over samples go first (they reach this stage before the marker).
      if (const PassOver* o = passed.front(); o && o->level == s.level) break;
      beginLevelEnd(s.level);
    } else {
      if (!compositeSample(s, blocked)) break;
      ++done;  // a sample takes a slot, the marker none
    }
    samples.drop();
    worked = true;
  }
  if (marks) passOvers(worked, blocked);  // what the read port has left
  flushed |= flushOutputs();
  worked |= flushed;
  if (worked) busy();
  sleepOrStall(worked, flushed, blocked);
}

}  // namespace ercube::rtl
