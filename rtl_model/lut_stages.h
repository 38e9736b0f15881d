#pragma once
// Classification and shading: the two look-up-table stages of the pipeline (docs/numerics.md).
// Classify maps the interpolated density to RGBA through the classification LUT; Shade addresses
// the shading LUT with the gradient (a cube map of its direction), lights the colour and
// premultiplies it by opacity at compositing-buffer precision.
//
// Each is a kind (sim/kind.h): one object holds the stage of every PE of a thread group and
// evaluates them in one typed loop a cycle, instance i of the PE the group's lanes give it
// (sample_stages.h). Its statistics are a module's under the PE's path ("array.pe[3].shade.busy").
#include <functional>
#include <string>
#include <vector>

#include "rtl_model/messages.h"
#include "rtl_model/numerics.h"
#include "rtl_model/program.h"
#include "sim/kernel.h"

namespace ercube::rtl {

// The classification LUT: density to RGBA (or, pre-integrated, the sample's table index).
class ClassifyLut {
 public:
  explicit ClassifyLut(const Program& program) : program_(&program) {}
  void operator()(SampleToken& s) const;

 private:
  const Program* program_;
};

// The shading LUT: gradient direction to (diffuse, specular) factors, applied and premultiplied.
class ShadeLut {
 public:
  explicit ShadeLut(const Program& program);
  void operator()(SampleToken& s) const;

 private:
  const Program* program_;
  // Multipliers by the reciprocals of the format maxima: dividing by a constant, as hardware
  // would (num::Divisor gives the same integers as the division).
  num::Divisor byC_, byCA_, byA_;
};

// A one-in, one-out pipeline stage of several PEs: instance i reads channel i of `in` and writes
// channel i of `out`, `throughput` samples a cycle; its latency is that of `out`.
template <class Lut>
class LutStages final : public sim::Kind<LutStages<Lut>> {
 public:
  using Index = sim::KindBase::Index;
  LutStages(sim::Module& parent, const std::string& name, std::vector<std::string> instancePaths, Lut lut,
            unsigned throughput)
      : sim::Kind<LutStages<Lut>>(parent, name, std::move(instancePaths)), on_output(this->size()),
        lut_(std::move(lut)), throughput_(throughput) {}
  void connect(sim::Lane<SampleToken>& in, sim::Lane<SampleToken>& out) {
    in_ = &in;
    out_ = &out;
  }
  // Fault injection: called on every sample in instance i's output register (empty: none).
  std::vector<std::function<void(SampleToken&, sim::Cycle)>> on_output;

  void step(Index i, sim::Cycle now) {
    unsigned moved = 0;
    for (const SampleToken* front; moved < throughput_ && (front = in_->front(i, now));) {
      if (!out_->canPush(i, now)) {
        if (moved) this->busy(i);
        return this->sleepStalled(i, outFull_.id(*this));
      }
      SampleToken& s = out_->pushSlot(i, now);  // the output register, filled in place
      s = *front;
      in_->drop(i, now);
      if (!s.marker) {
        lut_(s);
        if (on_output[i]) on_output[i](s, now);
      }
      ++moved;
    }
    if (moved)
      this->busy(i);
    else
      this->sleep(i);
  }

 private:
  Lut lut_;
  unsigned throughput_;
  sim::Lane<SampleToken>* in_ = nullptr;
  sim::Lane<SampleToken>* out_ = nullptr;
  sim::StallCause outFull_{"out_full"};
};

using ClassifyStages = LutStages<ClassifyLut>;
using ShadeStages = LutStages<ShadeLut>;

}  // namespace ercube::rtl
