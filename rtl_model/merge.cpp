#include "rtl_model/merge.h"

#include <algorithm>

#include "rtl_model/numerics.h"
#include "rtl_model/storage.h"

namespace ercube::rtl {

Merge::Merge(sim::Module& parent, const std::string& name, const Control& control, int pe, Params params)
    : sim::Module(parent, name), control_(control), pe_(pe), params_(params),
      accumulators_(*this, "accumulators", accumulatorEntryBytes(control.program().datapath), params.entries,
                    2 * control.accumulatorSetsPerBank()),
      ports_(params.buffer_ports, params.buffer_ports), toComposite_(*this, "to_composite", params.outbox_depth, 8),
      toLink_(*this, "to_link", params.outbox_depth, 8), toReadout_(*this, "to_readout", params.outbox_depth, 8),
      outStall_(stallCause("out_full")) {
  tokens_.assign(std::max(0, control.phaseCount()), 0);
}

// A contribution is a read-modify-write of its accumulator (one read and one write port); a
// token only counts.
bool Merge::accept(const Message& msg) {
  if (msg.kind == MsgKind::Token) {
    if (msg.level < 0 || msg.level >= int(tokens_.size()))  // only a corrupted token can do this
      throw sim::ModelError(path() + ": token from pe[" + std::to_string(msg.src) + "] for phase " +
                            std::to_string(msg.level) + ", which the frame does not have");
    ++tokens_[msg.level];
    return true;
  }
  if (msg.level < nextPhase_ || msg.level == finishing_)  // the barrier guarantees this never happens
    throw sim::ModelError(path() + ": contribution for phase " + std::to_string(msg.level) + " from pe[" +
                          std::to_string(msg.src) + "] arrived after the phase's barrier");
  const sim::Cycle t = now();
  if (!ports_.canRead(t) || !ports_.canWrite(t)) return false;
  ports_.read(t);
  ports_.write(t);
  const uint64_t set = control_.accumulatorSet(msg.level, msg.a, msg.b), key = rayKey(msg.level, msg.a, msg.b);
  RayValue* acc = accumulators_.find(set, key);
  RayValue sum = msg.value;
  if (acc)
    for (int k = 0; k < num::kRayChannels; ++k) sum[k] += (*acc)[k];
  if (on_accumulate) on_accumulate(sum, msg.level, msg.a, msg.b, t);
  accumulators_.put(set, key, sum);
  return true;
}

void Merge::acceptInputs(bool& worked) {
  for (sim::In<Message>* in : {&from_composite, &from_link})
    while (in->canPop() && accept(in->peek())) {
      in->pop();
      worked = true;
    }
}

// The barrier is complete: walk the phase's accumulators in address order, one a cycle. A ray
// no contribution reached needs no accumulator (its first sample starts from zero), except in
// the phase that finishes into the readout: there every front-level ray anchored here is walked,
// zero or not, so that every one is read out exactly once.
void Merge::startPhase(int phase) {
  finishing_ = phase;
  pending_.clear();
  pendingPos_ = 0;
  const Control::Phase ph = control_.phase(phase);
  if (!control_.program().backToFront() && !ph.split && ph.to == 0) {
    for (const Control::RayRef& r : control_.anchoredRays(0, pe_)) pending_.push_back(rayKey(phase, r.m, r.n));
    return;
  }
  // In coordinate order (the key order): the walk reads the valid entries of the phase's bank,
  // and the sort stands for its order (the model abstracts how the walk finds the next one).
  accumulators_.validKeys([phase](uint64_t key) { return rayKeyLevel(key) == phase; }, pending_);
  std::sort(pending_.begin(), pending_.end());
}

// One accumulator, rounded once: the Bartlett sum by 16, a split child by its parent count.
void Merge::finish(int phase, uint64_t key, const RayValue& sum) {
  outCount_ = outPos_ = 0;
  const int m = rayKeyM(key), n = rayKeyN(key);
  const Control::Phase ph = control_.phase(phase);
  const int shift = ph.split ? (m & 1) + (n & 1) : num::kBartlettShift;
  RayValue v;
  for (int k = 0; k < num::kRayChannels; ++k) v[k] = num::roundShift(sum[k], shift);
  const bool mergeDown = !control_.program().backToFront() && !ph.split;
  const bool zero = isZeroRay(v);
  if (zero && !(mergeDown && ph.to == 0)) return;  // nothing to hand on (the readout takes every ray)
  if (!mergeDown) {
    Outgoing& o = outgoing_[outCount_++];
    o.kind = Outgoing::ToComposite;
    o.deposit = {false, ph.to, m, n, v};
    return;
  }
  if (ph.to == 0) {
    Outgoing& o = outgoing_[outCount_++];
    o.kind = Outgoing::ToReadout;
    o.word = {false, m, n, colourOnly(v)};
    return;
  }
  // Merging down to the baseplane: straight on into the next phase's accumulators.
  const LevelRegs& target = control_.program().levels[ph.to - 1];
  num::forEachBartlettParent(m, n, [&](int pm, int pn, int w) {
    if (!target.holds(pm, pn)) return;
    Message c;
    c.kind = MsgKind::Contribution;
    c.src = int16_t(pe_);
    c.dst = int16_t(control_.anchorPe(ph.to - 1, pm, pn));
    c.level = phase + 1;
    c.a = pm;
    c.b = pn;
    for (int k = 0; k < num::kRayChannels; ++k) c.value[k] = w * v[k];
    Outgoing& o = outgoing_[outCount_++];
    o.kind = c.dst == pe_ ? Outgoing::Local : Outgoing::ToLink;
    o.msg = c;
  });
}

// Places what the last finished accumulator produced; true when all of it is placed.
bool Merge::drainOutgoing() {
  while (outPos_ < outCount_) {
    const Outgoing& o = outgoing_[outPos_];
    switch (o.kind) {
      case Outgoing::ToComposite:
        if (toComposite_.full()) return false;
        toComposite_.push(o.deposit);
        break;
      case Outgoing::ToReadout:
        if (toReadout_.full()) return false;
        toReadout_.push(o.word);
        break;
      case Outgoing::ToLink:
        if (toLink_.full()) return false;
        toLink_.push(o.msg);
        break;
      case Outgoing::Local:
        if (!accept(o.msg)) return false;
        break;
    }
    ++outPos_;
  }
  outCount_ = outPos_ = 0;
  return true;
}

// Every ray of the phase is out: tell the next stage. False while its outbox is full.
bool Merge::endPhase() {
  const Control::Phase ph = control_.phase(finishing_);
  const bool mergeDown = !control_.program().backToFront() && !ph.split;
  if (!mergeDown) {
    if (toComposite_.full()) return false;
    toComposite_.push({true, ph.to, 0, 0, {}});
  } else if (ph.to == 0) {
    if (toReadout_.full()) return false;
    toReadout_.push({true, 0, 0, {}});
  } else {
    if (control_.pes() > 1 && toLink_.full()) return false;
    Message token;
    token.kind = MsgKind::Token;
    token.src = token.dst = int16_t(pe_);
    token.level = finishing_ + 1;
    ++tokens_[finishing_ + 1];
    if (control_.pes() > 1) toLink_.push(token);
  }
  ++nextPhase_;
  finishing_ = -1;
  return true;
}

bool Merge::flushOutputs() {
  bool moved = sim::flush(toComposite_, to_composite);
  moved |= sim::flush(toLink_, to_link);
  moved |= sim::flush(toReadout_, to_readout);
  return moved;
}

void Merge::evaluate(sim::Cycle) {
  bool worked = false;
  bool blocked = false;
  // The last accumulator's results first: they hold the walk up.
  if (!drainOutgoing()) blocked = true;
  acceptInputs(worked);
  if (finishing_ < 0 && nextPhase_ < int(tokens_.size()) && tokens_[nextPhase_] == control_.pes()) {
    startPhase(nextPhase_);
    worked = true;
  }
  for (unsigned k = 0; !blocked && finishing_ >= 0 && k < params_.throughput; ++k) {
    if (pendingPos_ == pending_.size()) {
      if (endPhase())
        worked = true;
      else
        blocked = true;
      break;
    }
    if (!ports_.canRead(now())) break;
    ports_.read(now());
    RayValue sum{};
    const uint64_t key = pending_[pendingPos_++];
    accumulators_.take(control_.accumulatorSet(finishing_, rayKeyM(key), rayKeyN(key)), key, sum);  // absent: zero
    finish(finishing_, key, sum);
    worked = true;
    if (!drainOutgoing()) blocked = true;
  }
  worked |= flushOutputs();
  if (worked) busy();
  const bool inputsWaiting = from_composite.anyVisible() || from_link.anyVisible();
  const bool outputsEmpty = toComposite_.empty() && toLink_.empty() && toReadout_.empty();
  const bool walking = finishing_ >= 0 && !blocked;
  if (inputsWaiting || walking || outCount_ > 0) {
    if (blocked) stall(outStall_);
  } else if (!worked) {
    if (outputsEmpty)
      sleep();
    else
      sleepStalled(outStall_);
  }
}

}  // namespace ercube::rtl
