#pragma once
// The baseplane buffer: finished front-level rays wait here for the host interface to read them
// out at the end of the frame.
#include "rtl_model/messages.h"
#include "rtl_model/store.h"
#include "sim/kernel.h"

namespace ercube::rtl {

class Readout : public sim::Module {
 public:
  Readout(sim::Module& parent, const std::string& name, int expectedDone)
      : sim::Module(parent, name), buffer_(*this, "baseplane", 8), expectedDone_(expectedDone) {}

  sim::In<FinalWord> from_composite{*this, "from_composite"};
  sim::In<FinalWord> from_merge{*this, "from_merge"};

  bool finished() const { return done_ >= expectedDone_; }
  KeyedStore<RayValue>& buffer() { return buffer_; }
  // Fault injection: called on every entry as it is written; may change it.
  std::function<void(FinalWord&, sim::Cycle)> on_write;

  void evaluate(sim::Cycle now) override {
    bool worked = false;
    for (auto* in : {&from_composite, &from_merge})
      while (in->canPop()) {
        FinalWord w = in->pop();
        worked = true;
        if (w.done) { ++done_; continue; }
        if (on_write) on_write(w, now);
        buffer_.put(rayKey(0, w.m, w.n), w.value);
      }
    if (worked) busy(); else sleep();
  }

 private:
  KeyedStore<RayValue> buffer_;
  int done_ = 0, expectedDone_;
};

}  // namespace ercube::rtl
