#include "rtl_model/merge.h"

#include <algorithm>

#include "rtl_model/numerics.h"

namespace ercube::rtl {

Merge::Merge(sim::Module& parent, const std::string& name, const Control& control, int pe, Params params)
    : sim::Module(parent, name), control_(control), pe_(pe), params_(params), accumulators_(*this, "accumulators", 10) {
  tokens_.assign(std::max(0, control.phaseCount()), 0);
  phaseEnd_.assign(tokens_.size(), 0);
}

void Merge::accept(const Message& msg) {
  if (msg.kind == MsgKind::Token) {
    ++tokens_[msg.level];
    return;
  }
  if (msg.level < nextPhase_ || msg.level == finishing_)  // the barrier guarantees this never happens
    throw sim::ModelError(path() + ": contribution for phase " + std::to_string(msg.level) + " from pe[" +
                          std::to_string(msg.src) + "] arrived after the phase's barrier");
  const uint64_t key = rayKey(msg.level, msg.a, msg.b);
  RayValue* acc = accumulators_.findMutable(key);
  if (!acc) {
    accumulators_.put(key, msg.value);
    return;
  }
  for (int k = 0; k < 4; ++k) (*acc)[k] += msg.value[k];
  accumulators_.put(key, *acc);
}

void Merge::startPhase(int phase) {
  finishing_ = phase;
  pending_.clear();
  pendingPos_ = 0;
  accumulators_.forEach([&](uint64_t key, const RayValue& v) {
    if (int(key >> 48) == phase) pending_.emplace_back(key, v);
  });
  std::sort(pending_.begin(), pending_.end(), [](const auto& x, const auto& y) { return x.first < y.first; });
  for (const auto& [key, v] : pending_) accumulators_.erase(key);
}

// One accumulator, rounded once: the Bartlett sum by 16, a split child by its parent count.
void Merge::finish(int phase, uint64_t key, const RayValue& sum) {
  const int m = int((key >> 24) & 0xFFFFFF) - (1 << 23), n = int(key & 0xFFFFFF) - (1 << 23);
  const Control::Phase ph = control_.phase(phase);
  const int shift = ph.split ? (m & 1) + (n & 1) : num::kBartlettShift;
  RayValue v;
  for (int k = 0; k < 4; ++k) v[k] = num::roundShift(sum[k], shift);
  const bool mergeDown = !control_.program().backToFront() && !ph.split;
  if (!mergeDown) {
    toComposite_.push_back({false, ph.to, m, n, v});
    return;
  }
  if (ph.to == 0) {
    toReadout_.push_back({false, m, n, v});
    return;
  }
  // Merging down to the baseplane: straight on into the next phase's accumulators.
  const LevelRegs& target = control_.program().levels[ph.to - 1];
  for (int pn = int(num::floorDiv(n - 1, 2)); pn <= int(num::floorDiv(n + 1, 2)); ++pn)
    for (int pm = int(num::floorDiv(m - 1, 2)); pm <= int(num::floorDiv(m + 1, 2)); ++pm) {
      const int a = m - 2 * pm, b = n - 2 * pn;
      if (a < -1 || a > 1 || b < -1 || b > 1 || !target.holds(pm, pn)) continue;
      Message c;
      c.kind = MsgKind::Contribution;
      c.src = int16_t(pe_);
      c.dst = int16_t(control_.anchorPe(ph.to - 1, pm, pn));
      c.level = phase + 1;
      c.a = pm;
      c.b = pn;
      const int w = num::kBartlettTap[a + 1] * num::kBartlettTap[b + 1];
      for (int k = 0; k < 4; ++k) c.value[k] = w * v[k];
      if (c.dst == pe_) accept(c); else toLink_.push_back(c);
    }
}

void Merge::evaluate(sim::Cycle) {
  bool worked = false;
  while (from_composite.canPop()) { accept(from_composite.pop()); worked = true; }
  while (from_link.canPop()) { accept(from_link.pop()); worked = true; }
  if (finishing_ < 0 && nextPhase_ < int(tokens_.size()) && tokens_[nextPhase_] == control_.pes()) {
    startPhase(nextPhase_);
    worked = true;
  }
  if (finishing_ >= 0) {
    const size_t waiting = toComposite_.size() + toLink_.size() + toReadout_.size();
    for (unsigned k = 0; k < params_.throughput && pendingPos_ < pending_.size() && waiting < 8; ++k, ++pendingPos_)
      finish(finishing_, pending_[pendingPos_].first, pending_[pendingPos_].second);
    if (pendingPos_ == pending_.size()) {
      // Every ray of the phase is out: tell the next stage.
      const Control::Phase ph = control_.phase(finishing_);
      const bool mergeDown = !control_.program().backToFront() && !ph.split;
      if (!mergeDown) {
        toComposite_.push_back({true, ph.to, 0, 0, {0, 0, 0, 0}});
      } else if (ph.to == 0) {
        toReadout_.push_back({true, 0, 0, {0, 0, 0, 0}});
      } else {
        Message token;
        token.kind = MsgKind::Token;
        token.src = token.dst = int16_t(pe_);
        token.level = finishing_ + 1;
        ++tokens_[finishing_ + 1];
        if (control_.pes() > 1) toLink_.push_back(token);
      }
      phaseEnd_[finishing_] = now();
      ++nextPhase_;
      finishing_ = -1;
    }
    worked = true;
  }
  while (!toComposite_.empty() && to_composite.canPush()) { to_composite.push(toComposite_.front()); toComposite_.pop_front(); worked = true; }
  while (!toLink_.empty() && to_link.canPush()) { to_link.push(toLink_.front()); toLink_.pop_front(); worked = true; }
  while (!toReadout_.empty() && to_readout.canPush()) { to_readout.push(toReadout_.front()); toReadout_.pop_front(); worked = true; }
  if (worked) busy();
  else if (toComposite_.empty() && toLink_.empty() && toReadout_.empty()) sleep();
  else sleep("out_full");
}

}  // namespace ercube::rtl
