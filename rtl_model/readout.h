#pragma once
// The baseplane buffer: finished front-level rays wait here, with their coordinates, for the host
// interface to read them out at the end of the frame (a FIFO: its address is its write pointer).
// One write port (buffer_ports): rays arriving together from Composite and Merge take turns.
#include <functional>

#include "rtl_model/messages.h"
#include "rtl_model/store.h"
#include "sim/kernel.h"

namespace ercube::rtl {

class Readout : public sim::Module {
 public:
  struct Params {
    unsigned ports = 1;    // writes per cycle
    uint64_t entries = 1;  // baseplane rays held (rtl_model/storage.h)
  };
  Readout(sim::Module& parent, const std::string& name, int expectedDone, Params params)
      : sim::Module(parent, name), buffer_(*this, "baseplane", 11, params.entries), ports_(params.ports, params.ports),
        expectedDone_(expectedDone) {}

  sim::In<FinalWord> from_composite{*this, "from_composite"};
  sim::In<FinalWord> from_merge{*this, "from_merge"};

  bool finished() const { return done_ >= expectedDone_; }
  FifoMemory<FinalWord>& buffer() { return buffer_; }
  void fillProbes(std::vector<FillProbe>& out) const { out.push_back(buffer_.probe()); }
  // Fault injection: called on every entry as it is written; may change it, and returns how many
  // copies to write (1; 0 drops the ray, 2 writes it twice).
  std::function<int(FinalWord&, sim::Cycle)> on_write;

  void evaluate(sim::Cycle now) override {
    bool worked = false;
    for (auto* in : {&from_composite, &from_merge})
      while (in->canPop()) {
        if (!in->peek().done && !ports_.canWrite(now)) break;
        FinalWord w = in->pop();
        worked = true;
        if (w.done) {
          ++done_;
          continue;
        }
        ports_.write(now);
        const int copies = on_write ? on_write(w, now) : 1;
        for (int c = 0; c < copies; ++c) buffer_.push(w);
      }
    const bool waiting = from_composite.anyVisible() || from_merge.anyVisible();
    if (worked) busy();
    if (!waiting) sleep();
  }

 private:
  FifoMemory<FinalWord> buffer_;  // finished rays with their coordinates, in arrival order
  Ports ports_;
  int done_ = 0, expectedDone_;
};

}  // namespace ercube::rtl
