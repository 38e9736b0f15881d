#include "rtl_model/composite.h"

#include <algorithm>
#include <vector>

#include "rtl_model/numerics.h"

namespace ercube::rtl {

namespace {
constexpr size_t kOutboxLimit = 8;  // entries waiting for an output before the stage stalls
}

Composite::Composite(sim::Module& parent, const std::string& name, const Control& control, int pe, Params params)
    : sim::Module(parent, name), control_(control), pe_(pe), params_(params),
      byA_(num::unormMax(control.program().datapath.alpha_bits)), byB_(num::unormMax(control.program().datapath.buffer_bits)),
      buffer_(*this, "buffer", 8),
      hazardStall_(stallCause("ray_hazard")), barrierStall_(stallCause("merge_barrier")),
      outStall_(stallCause("out_full")), composited_(counter("samples")), hops_(counter("ray_hops")) {
  const int L = control.program().levelCount();
  firstLevel_ = currentLevel_ = control.program().backToFront() ? L - 1 : 0;
  levelEnd_.assign(L, 0);
}

void Composite::sendContribution(int phase, int level, int m, int n, const RayValue& value) {
  Message c;
  c.kind = MsgKind::Contribution;
  c.src = int16_t(pe_);
  c.dst = int16_t(control_.anchorPe(level, m, n));
  c.level = phase;
  c.a = m;
  c.b = n;
  c.value = value;
  (c.dst == pe_ ? toMerge_ : toLink_).push_back(c);
}

// §2.3: back to front, a ray adds its value with Bartlett weights to the up to 2 x 2 parents
// whose 3 x 3 footprints hold it; front to back it hands its value to the 3 x 3 children it
// interpolates (each child divides by its own number of parents, docs/architecture.md).
void Composite::retire(int level, int m, int n, const RayValue& value) {
  const int phase = control_.phaseAfterLevel(level);
  if (phase < 0) {
    toReadout_.push_back({false, m, n, value});
    return;
  }
  const Control::Phase ph = control_.phase(phase);
  const LevelRegs& target = control_.program().levels[ph.to];
  if (ph.split) {
    for (int cn = 2 * n - 1; cn <= 2 * n + 1; ++cn)
      for (int cm = 2 * m - 1; cm <= 2 * m + 1; ++cm)
        if (target.holds(cm, cn)) sendContribution(phase, ph.to, cm, cn, value);
    return;
  }
  for (int pn = int(num::floorDiv(n - 1, 2)); pn <= int(num::floorDiv(n + 1, 2)); ++pn)
    for (int pm = int(num::floorDiv(m - 1, 2)); pm <= int(num::floorDiv(m + 1, 2)); ++pm) {
      const int a = m - 2 * pm, b = n - 2 * pn;
      if (a < -1 || a > 1 || b < -1 || b > 1 || !target.holds(pm, pn)) continue;
      const int w = num::kBartlettTap[a + 1] * num::kBartlettTap[b + 1];
      RayValue weighted;
      for (int k = 0; k < 4; ++k) weighted[k] = w * value[k];
      sendContribution(phase, ph.to, pm, pn, weighted);
    }
}

// The rays of `level` still in the buffer were never sampled by it: retire them, then the token.
void Composite::endLevel(int level) {
  std::vector<std::pair<uint64_t, RayValue>> holding;
  buffer_.forEach([&](uint64_t key, const RayValue& v) {
    if (int(key >> 48) == level) holding.emplace_back(key, v);
  });
  std::sort(holding.begin(), holding.end(), [](const auto& x, const auto& y) { return x.first < y.first; });
  for (const auto& [key, v] : holding) {
    RayValue taken;
    buffer_.take(key, taken);
    const int m = int((key >> 24) & 0xFFFFFF) - (1 << 23), n = int(key & 0xFFFFFF) - (1 << 23);
    retire(level, m, n, taken);
  }
  const int phase = control_.phaseAfterLevel(level);
  if (phase >= 0) {
    Message token;
    token.kind = MsgKind::Token;
    token.src = token.dst = int16_t(pe_);
    token.level = phase;
    toMerge_.push_back(token);
    if (control_.pes() > 1) toLink_.push_back(token);
  }
  levelEnd_[level] = now();
  const int L = control_.program().levelCount();
  const int next = control_.program().backToFront() ? level - 1 : level + 1;
  if (next < 0 || next >= L) {
    finished_ = true;
    toReadout_.push_back({true, 0, 0, {0, 0, 0, 0}});
  }
  currentLevel_ = next;
}

bool Composite::flushOutputs() {
  bool moved = false;
  while (!toLink_.empty() && to_link.canPush()) { to_link.push(toLink_.front()); toLink_.pop_front(); moved = true; }
  while (!toMerge_.empty() && to_merge.canPush()) { to_merge.push(toMerge_.front()); toMerge_.pop_front(); moved = true; }
  while (!loop_.empty() && loop_out.canPush()) { loop_out.push(loop_.front()); loop_.pop_front(); moved = true; }
  while (!toReadout_.empty() && to_readout.canPush()) { to_readout.push(toReadout_.front()); toReadout_.pop_front(); moved = true; }
  return moved;
}

void Composite::evaluate(sim::Cycle) {
  bool worked = false;
  while (rays.canPop()) {
    const Message r = rays.pop();
    buffer_.put(rayKey(r.level, r.a, r.b), r.value);
    worked = true;
  }
  while (loop_in.canPop()) {
    const Message r = loop_in.pop();
    buffer_.put(rayKey(r.level, r.a, r.b), r.value);
    worked = true;
  }
  while (deposits.canPop()) {
    const Deposit d = deposits.pop();
    if (d.marker) readyLevel_ = d.level;
    else buffer_.put(rayKey(d.level, d.m, d.n), d.value);
    worked = true;
  }
  bool flushed = flushOutputs();
  worked |= flushed;
  const Program& p = control_.program();
  const num::Datapath& dp = p.datapath;
  const int64_t mb = num::unormMax(dp.buffer_bits), ma = num::unormMax(dp.alpha_bits);
  int blocked = -1;
  for (unsigned done = 0; done < params_.throughput && samples.canPop();) {
    const size_t waiting = toLink_.size() + toMerge_.size() + loop_.size() + toReadout_.size();
    if (waiting >= kOutboxLimit) { blocked = outStall_; break; }
    const SampleToken& s = samples.peek();
    // A level starts once its merged or split rays are all in (the first level has none); the
    // end-of-level marker waits too, since it retires the rays the level never sampled.
    if (s.level != firstLevel_ && readyLevel_ != s.level) { blocked = barrierStall_; break; }
    if (s.marker) {
      endLevel(s.level);
      samples.pop();
      worked = true;
      ++done;
      continue;
    }
    const uint64_t key = rayKey(s.level, s.m, s.n);
    RayValue ray{0, 0, 0, 0};
    if (!buffer_.take(key, ray) && !control_.firstSample(s.level, s.index, s.m, s.n)) {
      blocked = hazardStall_;  // the ray's previous update is still on its way
      break;
    }
    if (p.backToFront()) {
      const int64_t a = s.rgba[3];
      for (int k = 0; k < 4; ++k) ray[k] = std::min(mb, s.colour[k] + num::scaleRound(ray[k], ma - a, byA_));
    } else if (!(p.opaque_code > 0 && ray[3] >= p.opaque_code)) {
      const int64_t transparency = mb - ray[3];
      for (int k = 0; k < 4; ++k) ray[k] = std::min(mb, ray[k] + num::scaleRound(s.colour[k], transparency, byB_));
    }
    composited_.add();
    const int next = control_.nextSample(s.level, s.index, s.m, s.n);
    if (next >= 0) {
      Message st;
      st.kind = MsgKind::RayState;
      st.src = int16_t(pe_);
      st.dst = int16_t(control_.samplePe(p.levels[s.level].slices[next], s.m, s.n));
      st.level = s.level;
      st.a = s.m;
      st.b = s.n;
      st.value = ray;
      if (st.dst == pe_) loop_.push_back(st);
      else { toLink_.push_back(st); hops_.add(); }
    } else {
      retire(s.level, s.m, s.n, ray);
    }
    samples.pop();
    worked = true;
    ++done;
  }
  flushed |= flushOutputs();
  worked |= flushed;
  if (worked) busy();
  // Sleep only when nothing can change before an input arrives or a full output drains: with
  // words still waiting for an output that merely reached its per-cycle width, stay awake.
  const bool outputsEmpty = toLink_.empty() && toMerge_.empty() && loop_.empty() && toReadout_.empty();
  if (blocked >= 0) {
    if (outputsEmpty || !flushed) sleepStalled(blocked);
    else stall(blocked);
  } else if (!worked) {
    if (outputsEmpty) sleep(); else sleep("out_full");
  }
}

}  // namespace ercube::rtl
