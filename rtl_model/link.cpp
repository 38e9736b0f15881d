#include "rtl_model/link.h"

namespace ercube::rtl {

Link::Link(sim::Module& parent, const std::string& name, const Control& control, int pe, Params params)
    : sim::Module(parent, name), control_(control), pe_(pe), params_(params), relayed_(counter("relayed")) {
  words_[kRight] = &counter("words_right");
  words_[kLeft] = &counter("words_left");
}

// Handles messages arriving on one side. Returns true if any was taken.
bool Link::receive(sim::In<Message>& in, Dir travelling) {
  bool took = false;
  for (unsigned k = 0; k < params_.width && in.canPop(); ++k) {
    const Message& m = in.peek();
    switch (m.kind) {
      case MsgKind::Density: {
        if (!to_gradient.canPush()) return took;
        to_gradient.push({m.t, m.a, m.b, int32_t(m.value[0])});
        break;
      }
      case MsgKind::Record: {
        if (!to_interp.canPush()) return took;
        to_interp.push({m.t, m.a, m.b, int32_t(m.value[0]), {int32_t(m.value[1]), int32_t(m.value[2]), int32_t(m.value[3])}});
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
          queue_[travelling].push_back(m);
          relayed_.add();
        }
        break;
      }
      case MsgKind::Token: {
        // A token reaches every PE once, along the side its source's messages take.
        const int next = travelling == kRight ? control_.right(pe_) : control_.left(pe_);
        const bool forward = next != m.src && (travelling == kRight) == control_.goesRight(m.src, next);
        if (!to_merge.canPush() || (forward && !room(travelling))) return took;
        to_merge.push(m);
        if (forward) queue_[travelling].push_back(m);
        break;
      }
    }
    in.pop();
    took = true;
  }
  return took;
}

bool Link::enqueueLocal(const Message& m) {
  const int P = control_.pes();
  if (m.kind == MsgKind::Token) {
    const bool left = P >= 3;  // with two PEs the right neighbour is everyone else
    if (!room(kRight) || (left && !room(kLeft))) return false;
    queue_[kRight].push_back(m);
    if (left) queue_[kLeft].push_back(m);
    return true;
  }
  if (m.kind == MsgKind::Density || m.kind == MsgKind::Record) {
    // To both neighbours; with one or two PEs they are the same PE.
    const bool left = control_.left(pe_) != control_.right(pe_);
    if (!room(kRight) || (left && !room(kLeft))) return false;
    Message r = m;
    r.dst = int16_t(control_.right(pe_));
    queue_[kRight].push_back(r);
    if (left) {
      r.dst = int16_t(control_.left(pe_));
      queue_[kLeft].push_back(r);
    }
    return true;
  }
  const Dir d = control_.goesRight(pe_, m.dst) ? kRight : kLeft;
  if (!room(d)) return false;
  queue_[d].push_back(m);
  return true;
}

Message Link::neighbourMessage(MsgKind kind, int t, int u, int v, std::array<int64_t, 4> value) const {
  Message m;
  m.kind = kind;
  m.src = int16_t(pe_);
  m.t = t;
  m.a = u;
  m.b = v;
  m.value = value;
  return m;
}

void Link::evaluate(sim::Cycle now) {
  bool worked = false;
  // Send.
  for (Dir d : {kRight, kLeft}) {
    auto& out = d == kRight ? right_out : left_out;
    for (unsigned k = 0; k < params_.width && !queue_[d].empty() && out.canPush(); ++k) {
      Message m = queue_[d].front();
      queue_[d].pop_front();
      if (on_send) on_send(m, pe_, now);
      words_[d]->add(m.words());
      out.push(m);
      worked = true;
    }
  }
  // Relay and deliver what arrives.
  worked |= receive(left_in, kRight);
  worked |= receive(right_in, kLeft);
  // Local traffic: ray states and contributions first, then records, then voxels.
  for (unsigned k = 0; k < params_.width && from_composite.canPop() && enqueueLocal(from_composite.peek()); ++k) {
    from_composite.pop();
    worked = true;
  }
  for (unsigned k = 0; k < params_.width && from_merge.canPop() && enqueueLocal(from_merge.peek()); ++k) {
    from_merge.pop();
    worked = true;
  }
  worked |= sendToNeighbours(from_gradient, [&](const VoxelRecord& r) {
    return neighbourMessage(MsgKind::Record, r.t, r.u, r.v, {r.density, r.gradient[0], r.gradient[1], r.gradient[2]});
  });
  worked |= sendToNeighbours(from_memory, [&](const VoxelWord& w) {
    return neighbourMessage(MsgKind::Density, w.t, w.u, w.v, {w.density, 0, 0, 0});
  });
  if (worked) busy();
  else if (queue_[kRight].empty() && queue_[kLeft].empty()) sleep();
  else sleep("link_full");
}

}  // namespace ercube::rtl
