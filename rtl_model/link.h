#pragma once
// A PE's link interface: the only way out of a PE besides the host interface. It sends this
// PE's voxels and records to both neighbours, routes ray states and contributions around the
// ring (each hop to the neighbour on the shorter side), relays barrier tokens, and delivers what
// arrives for this PE to its stages. Relayed traffic goes first; each direction carries at most
// `width` messages per cycle.
#include <deque>
#include <functional>

#include "rtl_model/control.h"
#include "rtl_model/messages.h"
#include "sim/kernel.h"

namespace ercube::rtl {

class Link : public sim::Module {
 public:
  struct Params {
    unsigned width = 4;           // messages per cycle per direction
    unsigned queue_depth = 32;    // per direction
  };
  Link(sim::Module& parent, const std::string& name, const Control& control, int pe, Params params);

  // From this PE's stages.
  sim::In<VoxelWord> from_memory{*this, "from_memory"};
  sim::In<VoxelRecord> from_gradient{*this, "from_gradient"};
  sim::In<Message> from_composite{*this, "from_composite"};
  sim::In<Message> from_merge{*this, "from_merge"};
  // The ring: messages arriving from the left travel rightwards, and vice versa.
  sim::In<Message> left_in{*this, "left_in"};
  sim::In<Message> right_in{*this, "right_in"};
  sim::Out<Message> left_out{*this, "left_out"};
  sim::Out<Message> right_out{*this, "right_out"};
  // To this PE's stages.
  sim::Out<VoxelWord> to_gradient{*this, "to_gradient"};
  sim::Out<VoxelRecord> to_interp{*this, "to_interp"};
  sim::Out<Message> to_composite{*this, "to_composite"};
  sim::Out<Message> to_merge{*this, "to_merge"};

  // Fault injection: called on every message as it leaves on a link; may change it.
  std::function<void(Message&, int pe, sim::Cycle)> on_send;

  void evaluate(sim::Cycle now) override;

 private:
  enum Dir { kRight = 0, kLeft = 1 };
  bool receive(sim::In<Message>& in, Dir travelling);
  bool enqueueLocal(const Message& m);
  bool room(Dir d, size_t n = 1) const { return queue_[d].size() + n <= params_.queue_depth; }
  Message neighbourMessage(MsgKind kind, int t, int u, int v, std::array<int64_t, 4> value) const;
  // Packs up to `width` words from a local stage into messages for both neighbours.
  template <class T, class Pack>
  bool sendToNeighbours(sim::In<T>& in, Pack pack) {
    bool took = false;
    for (unsigned k = 0; k < params_.width && in.canPop(); ++k) {
      if (!enqueueLocal(pack(in.peek()))) break;
      in.pop();
      took = true;
    }
    return took;
  }

  const Control& control_;
  int pe_;
  Params params_;
  std::deque<Message> queue_[2];
  sim::Counter* words_[2];
  sim::Counter& relayed_;
};

}  // namespace ercube::rtl
