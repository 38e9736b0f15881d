#pragma once
#include <string>
// Ray-density resampling between levels (§2.3). Accumulators sum the weighted contributions of
// the rays retiring from a level; when every PE's barrier token for the phase has arrived (each
// PE sends its token after its last contribution, and links keep order, so nothing is still on
// its way) each accumulator is rounded once and the ray is handed to the compositing buffer for
// the next level. Back to front the weights are the 3 x 3 Bartlett taps (sum 16); front to back
// a split child is the mean of its 1, 2 or 4 parents. After the last front-to-back level the
// stage keeps merging, level by level, down to the baseplane.
#include <array>
#include <functional>
#include <vector>

#include "rtl_model/control.h"
#include "rtl_model/messages.h"
#include "rtl_model/store.h"
#include "sim/kernel.h"
#include "sim/queue.h"

namespace ercube::rtl {

class Merge : public sim::Module {
 public:
  struct Params {
    unsigned throughput = 1;    // accumulators finished per cycle
    unsigned outbox_depth = 4;  // each of the three output queues
    unsigned buffer_ports = 1;  // accumulator reads and writes per cycle
    uint64_t entries = 1;       // accumulator entries (rtl_model/storage.h)
  };
  Merge(sim::Module& parent, const std::string& name, const Control& control, int pe, Params params);

  sim::In<Message> from_composite{*this, "from_composite"};
  sim::In<Message> from_link{*this, "from_link"};
  sim::Out<Deposit> to_composite{*this, "to_composite"};
  sim::Out<Message> to_link{*this, "to_link"};
  sim::Out<FinalWord> to_readout{*this, "to_readout"};

  // Fault injection: called on every accumulator value as it is written.
  std::function<void(RayValue&, int phase, int m, int n, sim::Cycle)> on_accumulate;

  void evaluate(sim::Cycle now) override;
  void fillProbes(std::vector<FillProbe>& out) const {
    out.push_back(accumulators_.probe());
    out.push_back({toComposite_.path(), [this] { return uint64_t(toComposite_.size()); }});
    out.push_back({toLink_.path(), [this] { return uint64_t(toLink_.size()); }});
    out.push_back({toReadout_.path(), [this] { return uint64_t(toReadout_.size()); }});
  }
  void settle(sim::Cycle now) {
    toComposite_.settle(now);
    toLink_.settle(now);
    toReadout_.settle(now);
  }
  std::string state() const {
    std::string t;
    for (int x : tokens_) t += std::to_string(x) + ",";
    return "merge next_phase=" + std::to_string(nextPhase_) + " tokens=" + t +
           " accumulators=" + std::to_string(accumulators_.size()) + " outbox=" + std::to_string(toComposite_.size()) +
           "/" + std::to_string(toLink_.size()) + "/" + std::to_string(toReadout_.size());
  }

 private:
  bool accept(const Message& msg);  // false: the accumulator ports are used up this cycle
  void acceptInputs(bool& worked);
  void startPhase(int phase);
  void finish(int phase, uint64_t key, const RayValue& sum);
  bool drainOutgoing();
  bool endPhase();
  bool flushOutputs();

  const Control& control_;
  int pe_;
  Params params_;
  SetAssociativeMemory<RayValue> accumulators_;
  Ports ports_;
  std::vector<int> tokens_;
  int nextPhase_ = 0;
  int finishing_ = -1;             // phase being finished
  std::vector<uint64_t> pending_;  // its accumulators' addresses, walked in order
  size_t pendingPos_ = 0;
  // What finishing one accumulator produced and could not yet place: a deposit, a final word, or
  // up to 2 x 2 merge-down contributions (to this PE's accumulators or to the link).
  struct Outgoing {
    enum Kind { ToComposite, ToReadout, ToLink, Local } kind = ToComposite;
    Deposit deposit;
    FinalWord word;
    Message msg;
  };
  std::array<Outgoing, 4> outgoing_;
  size_t outCount_ = 0, outPos_ = 0;
  sim::Queue<Deposit> toComposite_;
  sim::Queue<Message> toLink_;
  sim::Queue<FinalWord> toReadout_;
  int outStall_;
};

}  // namespace ercube::rtl
