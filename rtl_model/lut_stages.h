#pragma once
// Classification and shading: the two look-up-table stages of the pipeline (docs/numerics.md).
// Classify maps the interpolated density to RGBA through the classification LUT; Shade addresses
// the shading LUT with the gradient (a cube map of its direction), lights the colour and
// premultiplies it by opacity at compositing-buffer precision.
#include <functional>

#include "rtl_model/messages.h"
#include "rtl_model/numerics.h"
#include "rtl_model/program.h"
#include "sim/kernel.h"

namespace ercube::rtl {

// A one-in, one-out pipeline stage; its latency is that of its output channel.
class PipelineStage : public sim::Module {
 public:
  PipelineStage(sim::Module& parent, const std::string& name, const Program& program, unsigned throughput)
      : sim::Module(parent, name), program_(program), throughput_(throughput) {}
  sim::In<SampleToken> in{*this, "in"};
  sim::Out<SampleToken> out{*this, "out"};
  // Fault injection: called on every sample in the stage's output register.
  std::function<void(SampleToken&, sim::Cycle)> on_output;
  void evaluate(sim::Cycle) override;

 protected:
  virtual void apply(SampleToken& s) const = 0;
  const Program& program_;

 private:
  unsigned throughput_;
  sim::StallCause outFull_{"out_full"};
};

class Classify final : public PipelineStage {
 public:
  using PipelineStage::PipelineStage;

 private:
  void apply(SampleToken& s) const override;
};

class Shade final : public PipelineStage {
 public:
  Shade(sim::Module& parent, const std::string& name, const Program& program, unsigned throughput);

 private:
  void apply(SampleToken& s) const override;
  // Multipliers by the reciprocals of the format maxima: dividing by a constant, as hardware
  // would (num::Divisor gives the same integers as the division).
  num::Divisor byC_, byCA_, byA_;
};

}  // namespace ercube::rtl
