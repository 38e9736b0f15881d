#include "rtl_model/link.h"

#include <algorithm>

namespace ercube::rtl {

namespace {
// Bits to tell `n` values apart (at least 1).
unsigned bitsFor(int64_t n) {
  unsigned b = 1;
  while (b < 62 && (int64_t{1} << b) < n) ++b;
  return b;
}
}  // namespace

MessageFormat messageFormat(const Program& p, int pes) {
  const num::Datapath& dp = p.datapath;
  const unsigned kind = 3, pe = bitsFor(pes);
  const int phases = p.backToFront() ? p.levelCount() - 1 : 2 * (p.levelCount() - 1);
  const unsigned level = bitsFor(std::max(p.levelCount(), phases + 1));
  const unsigned voxel = bitsFor(p.ns) + bitsFor(p.nu) + bitsFor(p.nv);
  unsigned ray = 2;
  for (const LevelRegs& l : p.levels)
    ray = std::max(ray, bitsFor(int64_t(l.m_hi) - l.m_lo + 1) + bitsFor(int64_t(l.n_hi) - l.n_lo + 1));
  const unsigned vb = unsigned(dp.voxel_bits), bb = unsigned(dp.buffer_bits);
  MessageFormat f;
  f.header_bits = kind + pe + level + ray;
  f.bits[size_t(MsgKind::Density)] = kind + pe + voxel + vb;
  f.bits[size_t(MsgKind::Record)] = kind + pe + voxel + vb + 3 * (vb + 1);  // central differences: one bit more
  // With pre-integration a ray also carries its last sample's index (pb bits, 0 without).
  const unsigned pb = unsigned(dp.preint_bits), pbWeighted = pb > 0 ? pb + 2 : 0;
  f.bits[size_t(MsgKind::RayState)] = kind + pe + level + ray + 4 * bb + pb;
  f.bits[size_t(MsgKind::Contribution)] = kind + pe + level + ray + 4 * (bb + 2) + pbWeighted;  // Bartlett taps up to 4
  f.bits[size_t(MsgKind::Token)] = kind + pe + level;  // source and phase; every PE is a destination
  return f;
}

Link::Link(sim::Module& parent, const std::string& name, const Control& control, int pe, Params params)
    : sim::Module(parent, name), control_(control), pe_(pe), params_(params),
      byWidth_(std::max<int64_t>(params.width, 1)), right_(*this, "queue_right", params.queue_depth, 16),
      left_(*this, "queue_left", params.queue_depth, 16), relayed_(counter("relayed")), rightPe_(control.right(pe)),
      leftPe_(control.left(pe)) {
  for (int dst = 0; dst < control.pes(); ++dst) rightwards_.push_back(control.goesRight(pe, dst));
  const MessageFormat f = messageFormat(control.program(), control.pes());
  for (size_t k = 0; k < bits_.size(); ++k) {
    bits_[k] = f.bits[k];
    words_[k] = (f.bits[k] + params.word_bits - 1) / params.word_bits;
  }
  wordCount_[kRight] = &counter("words_right");
  wordCount_[kLeft] = &counter("words_left");
  bitCount_[kRight] = &counter("bits_right");
  bitCount_[kLeft] = &counter("bits_left");
  messages_[kRight] = &counter("messages_right");
  messages_[kLeft] = &counter("messages_left");
}

// One cycle of a wire: finish the message in flight when its last word has gone, then start
// messages while word slots of this cycle are left.
bool Link::send(Dir d, sim::Cycle now) {
  auto& out = d == kRight ? right_out : left_out;
  Wire& w = wire_[d];
  const uint64_t W = params_.width;
  bool worked = false;
  w.nextWord = std::max<uint64_t>(w.nextWord, uint64_t(now) * W);
  for (;;) {
    if (w.inFlight) {
      if (w.done > now || !out.canPush()) break;
      out.push(w.msg);
      w.inFlight = false;
      worked = true;
      continue;
    }
    if (queue_[d]->empty() || w.nextWord >= uint64_t(now + 1) * W) break;
    w.msg = queue_[d]->pop();
    if (on_send && !on_send(w.msg, pe_, now)) {  // lost on the wire (fault injection)
      worked = true;
      continue;
    }
    const unsigned words = words_[size_t(w.msg.kind)];
    w.nextWord += words;
    w.done = sim::Cycle(byWidth_.divide(int64_t(w.nextWord - 1)));
    w.inFlight = true;
    wordCount_[d]->add(words);
    bitCount_[d]->add(bits_[size_t(w.msg.kind)]);
    messages_[d]->add();
    worked = true;
  }
  return worked;
}

// Handles messages arriving on one side. Returns true if any was taken.
bool Link::receive(sim::In<Message>& in, Dir travelling) {
  bool took = false;
  while (const Message* front = in.front()) {
    const Message& m = *front;
    switch (m.kind) {
      case MsgKind::Density: {
        if (!to_gradient.canPush()) return took;
        to_gradient.push({m.t, m.a, m.b, int32_t(m.value[0])});
        break;
      }
      case MsgKind::Record: {
        if (!to_interp.canPush()) return took;
        to_interp.push(
            {m.t, m.a, m.b, int32_t(m.value[0]), {int32_t(m.value[1]), int32_t(m.value[2]), int32_t(m.value[3])}});
        break;
      }
      case MsgKind::RayState:
      case MsgKind::Contribution: {
        if (m.dst == pe_) {
          auto& out = m.kind == MsgKind::RayState ? to_composite : to_merge;
          if (!out.canPush()) return took;
          out.push(m);
        } else {
          if (!room(travelling)) return took;
          queue_[travelling]->push(m);
          relayed_.add();
        }
        break;
      }
      case MsgKind::Token: {
        // A token reaches every PE once, along the side its source's messages take.
        const int next = travelling == kRight ? rightPe_ : leftPe_;
        const bool forward = next != m.src && (travelling == kRight) == control_.goesRight(m.src, next);
        if (!to_merge.canPush() || (forward && !room(travelling))) return took;
        to_merge.push(m);
        if (forward) queue_[travelling]->push(m);
        break;
      }
    }
    in.drop();
    took = true;
  }
  return took;
}

bool Link::enqueueLocal(const Message& m) {
  const int P = control_.pes();
  if (m.kind == MsgKind::Token) {
    const bool left = P >= 3;  // with two PEs the right neighbour is everyone else
    if (!room(kRight) || (left && !room(kLeft))) return false;
    queue_[kRight]->push(m);
    if (left) queue_[kLeft]->push(m);
    return true;
  }
  if (m.kind == MsgKind::Density || m.kind == MsgKind::Record) {
    // To both neighbours; with one or two PEs they are the same PE.
    const bool left = leftPe_ != rightPe_;
    if (!room(kRight) || (left && !room(kLeft))) return false;
    Message r = m;
    r.dst = int16_t(rightPe_);
    queue_[kRight]->push(r);
    if (left) {
      r.dst = int16_t(leftPe_);
      queue_[kLeft]->push(r);
    }
    return true;
  }
  const Dir d = rightwards_[size_t(m.dst)] ? kRight : kLeft;
  if (!room(d)) return false;
  queue_[d]->push(m);
  return true;
}

Message Link::neighbourMessage(MsgKind kind, int t, int u, int v, std::array<int64_t, 4> value) const {
  Message m;
  m.kind = kind;
  m.src = int16_t(pe_);
  m.t = t;
  m.a = u;
  m.b = v;
  for (size_t k = 0; k < value.size(); ++k) m.value[k] = value[k];
  return m;
}

void Link::evaluate(sim::Cycle now) {
  bool worked = false;
  worked |= send(kRight, now);
  worked |= send(kLeft, now);
  // Relay and deliver what arrives.
  worked |= receive(left_in, kRight);
  worked |= receive(right_in, kLeft);
  // Local traffic: ray states and contributions first, then records, then voxels.
  for (sim::In<Message>* in : {&from_composite, &from_merge})
    for (const Message* m; (m = in->front()) && enqueueLocal(*m); worked = true) in->drop();
  worked |= sendToNeighbours(from_gradient, [&](const VoxelRecord& r) {
    return neighbourMessage(MsgKind::Record, r.t, r.u, r.v, {r.density, r.gradient[0], r.gradient[1], r.gradient[2]});
  });
  worked |= sendToNeighbours(from_memory, [&](const VoxelWord& w) {
    return neighbourMessage(MsgKind::Density, w.t, w.u, w.v, {w.density, 0, 0, 0});
  });
  const bool flying = wire_[kRight].inFlight || wire_[kLeft].inFlight;
  if (worked || flying) {
    busy();  // a wire still carrying a message's words is busy
    return;
  }
  if (right_.empty() && left_.empty())
    sleep();
  else
    sleepStalled(linkFull_.id(*this));
}

}  // namespace ercube::rtl
