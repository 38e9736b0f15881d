#pragma once
#include <string>
// Ray-density resampling between levels (§2.3). Accumulators sum the weighted contributions of
// the rays retiring from a level; when every PE's barrier token for the phase has arrived (each
// PE sends its token after its last contribution, and links keep order, so nothing is still on
// its way) each accumulator is rounded once and the ray is handed to the compositing buffer for
// the next level. Back to front the weights are the 3 x 3 Bartlett taps (sum 16); front to back
// a split child is the mean of its 1, 2 or 4 parents. After the last front-to-back level the
// stage keeps merging, level by level, down to the baseplane.
#include <deque>
#include <vector>

#include "rtl_model/control.h"
#include "rtl_model/messages.h"
#include "rtl_model/store.h"
#include "sim/kernel.h"

namespace ercube::rtl {

class Merge : public sim::Module {
 public:
  struct Params {
    unsigned throughput = 1;  // accumulators finished per cycle
  };
  Merge(sim::Module& parent, const std::string& name, const Control& control, int pe, Params params);

  sim::In<Message> from_composite{*this, "from_composite"};
  sim::In<Message> from_link{*this, "from_link"};
  sim::Out<Deposit> to_composite{*this, "to_composite"};
  sim::Out<Message> to_link{*this, "to_link"};
  sim::Out<FinalWord> to_readout{*this, "to_readout"};

  const std::vector<sim::Cycle>& phaseEndCycles() const { return phaseEnd_; }
  void evaluate(sim::Cycle now) override;
  std::string state() const {
    std::string t;
    for (int x : tokens_) t += std::to_string(x) + ",";
    return "merge next_phase=" + std::to_string(nextPhase_) + " tokens=" + t + " accumulators=" + std::to_string(accumulators_.size());
  }

 private:
  void accept(const Message& msg);
  void startPhase(int phase);
  void finish(int phase, uint64_t key, const RayValue& sum);

  const Control& control_;
  int pe_;
  Params params_;
  KeyedStore<RayValue> accumulators_;
  std::vector<int> tokens_;
  int nextPhase_ = 0;
  int finishing_ = -1;                         // phase being finished
  std::vector<std::pair<uint64_t, RayValue>> pending_;  // its accumulators, in key order
  size_t pendingPos_ = 0;
  std::deque<Deposit> toComposite_;
  std::deque<Message> toLink_;
  std::deque<FinalWord> toReadout_;
  std::vector<sim::Cycle> phaseEnd_;
};

}  // namespace ercube::rtl
