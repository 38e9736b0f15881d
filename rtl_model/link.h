#pragma once
// A PE's link interface: the only way out of a PE besides the host interface. It sends this
// PE's voxels and records to both neighbours, routes ray states and contributions around the
// ring (each hop to the neighbour on the shorter side), relays barrier tokens, and delivers what
// arrives for this PE to its stages. Each direction is a wire of `width` words of `word_bits`
// bits a cycle: a message of b bits occupies ⌈b / word_bits⌉ consecutive word slots (messages
// are packed back to back), and reaches the neighbour `link_latency` cycles after the cycle of
// its last word. Messages wait for their wire in a bounded queue per direction, relayed ones
// first.
#include <functional>
#include <vector>

#include "rtl_model/control.h"
#include "rtl_model/messages.h"
#include "rtl_model/store.h"
#include "sim/kernel.h"
#include "sim/queue.h"

namespace ercube::rtl {

// The bits of each message kind for a frame on P PEs (docs/architecture.md, "Links").
MessageFormat messageFormat(const Program& program, int pes);

class Link : public sim::Module {
 public:
  struct Params {
    unsigned width = 8;        // words per cycle per direction
    unsigned word_bits = 32;   // bits per word
    unsigned queue_depth = 8;  // messages waiting per direction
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

  // Fault injection: called on every message as it leaves on a link; may change it, and returns
  // false to lose it.
  std::function<bool(Message&, int pe, sim::Cycle)> on_send;

  unsigned wordsOf(MsgKind k) const { return words_[size_t(k)]; }
  void evaluate(sim::Cycle now) override;
  void fillProbes(std::vector<FillProbe>& out) const {
    for (const sim::Queue<Message>* q : {&right_, &left_})
      out.push_back({q->path(), [q] { return uint64_t(q->size()); }});
  }
  void settle(sim::Cycle now) {
    right_.settle(now);
    left_.settle(now);
  }
  std::string state() const {
    return "link queues=" + std::to_string(right_.size()) + "/" + std::to_string(left_.size()) +
           " in=" + std::to_string(left_in.anyVisible()) + "/" + std::to_string(right_in.anyVisible()) +
           " wires=" + std::to_string(wire_[kRight].inFlight) + "/" + std::to_string(wire_[kLeft].inFlight);
  }

 private:
  enum Dir { kRight = 0, kLeft = 1 };
  // One direction's wire: the next free word slot (counted from cycle 0, `width` a cycle) and
  // the message whose last word is still on its way.
  struct Wire {
    uint64_t nextWord = 0;
    bool inFlight = false;
    sim::Cycle done = 0;
    Message msg;
  };
  bool send(Dir d, sim::Cycle now);
  bool receive(sim::In<Message>& in, Dir travelling);
  bool enqueueLocal(const Message& m);
  bool room(Dir d, size_t n = 1) const { return queue_[d]->space() >= n; }
  Message neighbourMessage(MsgKind kind, int t, int u, int v, std::array<int64_t, 4> value) const;
  // Takes words from a local stage into messages for both neighbours while there is room.
  template <class T, class Pack>
  bool sendToNeighbours(sim::In<T>& in, Pack pack) {
    bool took = false;
    for (const T* w; (w = in.front()) && enqueueLocal(pack(*w)); took = true) in.drop();
    return took;
  }

  const Control& control_;
  int pe_;
  Params params_;
  num::Divisor byWidth_;             // a message's last word slot to its cycle, without a division
  std::array<unsigned, 5> words_{};  // by MsgKind
  std::array<unsigned, 5> bits_{};
  sim::Queue<Message> right_, left_;
  sim::Queue<Message>* queue_[2] = {&right_, &left_};
  Wire wire_[2];
  sim::Counter* wordCount_[2];
  sim::Counter* bitCount_[2];
  sim::Counter* messages_[2];
  sim::Counter& relayed_;
  sim::StallCause linkFull_{"link_full"};
  // The neighbours, and for each destination whether its messages leave to the right
  // (Control::goesRight): asked for every message, and each a division.
  int rightPe_, leftPe_;
  std::vector<uint8_t> rightwards_;
};

}  // namespace ercube::rtl
