#pragma once
#include <string>
// Compositing: each sample is composited into its ray's entry of the PE's compositing buffer,
// back to front (over) or front to back (under, with early ray termination). The entry then
// moves to the PE of the ray's next sample (through the loopback when that is this PE, over the
// links otherwise); after a ray's last sample in a level it is retired into the next phase's
// accumulators (§2.3) or, on the front level, into the baseplane readout. A sample whose ray has
// not arrived yet stalls (the read-modify-write hazard). At the end of a level the rays the
// level never sampled are retired too, and this PE's barrier token follows them.
#include <array>
#include <functional>

#include "rtl_model/control.h"
#include "rtl_model/messages.h"
#include "rtl_model/numerics.h"
#include "rtl_model/storage.h"
#include "rtl_model/store.h"
#include "rtl_model/termination.h"
#include "sim/kernel.h"
#include "sim/queue.h"

namespace ercube::rtl {

class Composite : public sim::Module {
 public:
  struct Params {
    unsigned throughput = 1;
    unsigned outbox_depth = 4;    // each of the four output queues
    unsigned buffer_ports = 1;    // compositing-buffer reads and writes per cycle
    uint64_t buffer_entries = 1;  // compositing-buffer entries (rtl_model/storage.h)
  };
  Composite(sim::Module& parent, const std::string& name, const Control& control, int pe, Params params);

  sim::LaneIn<SampleToken> samples;              // from Shade (a lane of the thread group: sample_stages.h)
  sim::In<Message> rays{*this, "rays"};          // ray states from other PEs
  sim::In<Deposit> deposits{*this, "deposits"};  // merged or split rays
  sim::In<Message> loop_in{*this, "loop_in"};    // own ray states, after the stage latency
  sim::In<PassOver> passed{*this, "passed"};     // samples of opaque rays Interp did not issue
  sim::Out<Message> loop_out{*this, "loop_out"};
  sim::Out<Message> to_link{*this, "to_link"};
  sim::Out<Message> to_merge{*this, "to_merge"};
  sim::Out<FinalWord> to_readout{*this, "to_readout"};

  // Fault injection: called on every ray value written into the compositing buffer, and on every
  // ray state entering an outbox (the loop or the link's).
  std::function<void(RayValue&, int level, int m, int n, sim::Cycle)> on_buffer_write;
  std::function<void(Message&, sim::Cycle)> on_outbox;
  // With early termination: this PE's table of terminated rays (set by the PE).
  TerminationMarks* marks = nullptr;

  const std::vector<sim::Cycle>& levelEndCycles() const { return levelEnd_; }
  uint64_t samplesComposited() const { return composited_.value(); }
  void evaluate(sim::Cycle now) override;
  void fillProbes(std::vector<FillProbe>& out) const {
    out.push_back(buffer_.probe());
    for (const sim::Queue<Message>* q : {&toLink_, &toMerge_, &loop_})
      out.push_back({q->path(), [q] { return uint64_t(q->size()); }});
    out.push_back({toReadout_.path(), [this] { return uint64_t(toReadout_.size()); }});
  }
  void settle(sim::Cycle now) {
    toLink_.settle(now);
    toMerge_.settle(now);
    loop_.settle(now);
    toReadout_.settle(now);
  }
  std::string head() const {
    std::string p;
    if (passed.anyVisible()) {
      const PassOver& o = passed.peek();
      p = " passed=(" + std::to_string(o.level) + "," + std::to_string(o.index) + "," + std::to_string(o.m) + "," +
          std::to_string(o.n) + ")";
    }
    if (!samples.anyVisible()) return p + " head=none";
    const SampleToken& t = samples.peek();
    return p + " head=(" + std::to_string(t.level) + "," + std::to_string(t.index) + "," + std::to_string(t.m) + "," +
           std::to_string(t.n) + (t.marker ? ",marker" : "") + ")";
  }
  std::string state() const {
    return "composite level=" + std::to_string(currentLevel_) + " ready=" + std::to_string(readyLevel_) +
           " buffered=" + std::to_string(buffer_.size()) + " outbox=" + std::to_string(toLink_.size()) + "/" +
           std::to_string(toMerge_.size()) + "/" + std::to_string(loop_.size()) + "/" +
           std::to_string(toReadout_.size()) + " retiring=" + std::to_string(retiringCount_ - retiringPos_) +
           (finished_ ? " finished" : "") + head();
  }

 private:
  // A message or final word that a retirement produced, waiting for room in its outbox.
  struct Outgoing {
    bool final = false;
    Message msg;
    FinalWord word;
  };
  void acceptInputs(bool& worked);
  void write(int level, int m, int n, RayValue value);  // a compositing-buffer write
  void retire(int level, int m, int n, const RayValue& value);
  void passOvers(bool& worked, int& blocked);
  bool passOverIsOlder() const;
  void moveOn(int level, int m, int n, int dst, sim::Queue<Message>* box, const RayValue& ray);
  void sendContribution(int phase, int level, int m, int n, const RayValue& value);
  bool drainRetirement();
  bool flushOutputs();
  void beginLevelEnd(int level);
  bool stepLevelEnd(int& blocked);
  void finishLevel(int level);
  void composite(const SampleToken& s, RayValue& ray) const;
  bool compositeSample(const SampleToken& s, int& blocked);   // a sample's step of evaluate
  void sleepOrStall(bool worked, bool flushed, int blocked);  // how evaluate's cycle ends
  int64_t classifySegment(const SampleToken& s, const RayValue& ray, num::Rgba<int64_t>& colour,
                          std::array<int64_t, 3>& lit) const;
  void completeOpaque(RayValue& ray, const std::array<int64_t, 3>& lit) const;

  const Control& control_;
  int pe_;
  Params params_;
  num::Divisor byA_, byB_;   // the compositing divisions by the alpha and buffer maxima
  num::Divisor byC_, byCA_;  // and by the colour maximum and its product with alpha's (pre-integrated lighting)
  DirectMappedMemory<RayValue> buffer_;
  Ports ports_;
  sim::Queue<Message> toLink_, toMerge_, loop_;
  sim::Queue<FinalWord> toReadout_;
  // The retirement in progress: up to 3 x 3 contributions (a split) or one final word, which
  // enter their outboxes as room frees up.
  std::array<Outgoing, 9> retiring_;
  size_t retiringCount_ = 0, retiringPos_ = 0;
  // The end of a level: the rays the level never sampled, walked one buffer read at a time.
  int endingLevel_ = -1;
  std::vector<uint64_t> endingKeys_;
  size_t endingPos_ = 0;
  int readyLevel_ = -1;  // the last level whose deposits are complete
  int firstLevel_;       // processed first: starts without deposits
  int currentLevel_;
  bool finished_ = false;
  std::vector<sim::Cycle> levelEnd_;
  int hazardStall_, barrierStall_, outStall_;
  sim::Counter* preintReads_ = nullptr;  // pre-integrated LUT reads (only then)
  sim::Counter* terminated_ = nullptr;   // with early termination: rays that became opaque here
  sim::Counter* passedOver_ = nullptr;   // and their samples passed over (termination.h)
  sim::Counter& composited_;
  sim::Counter& hops_;
};

}  // namespace ercube::rtl
