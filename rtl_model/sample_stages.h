#pragma once
// The sample pipeline of a thread group's PEs between Interp and Composite: Classify and Shade
// as kinds (lut_stages.h), and the three lanes that carry the samples into, between and out of
// them, channel k for the group's PE first() + k. Built by the Array after the PEs, as one
// group per thread (a lane's ends share a thread: sim/kind.h). Each lane channel is named as the
// PE's channel it replaces ("array.pe[3].interp_to_classify") and keeps its rules, so the
// cycles and every counter are those of the per-PE stage modules.
#include <memory>
#include <string>
#include <vector>

#include "rtl_model/lut_stages.h"
#include "rtl_model/params.h"
#include "rtl_model/pe.h"

namespace ercube::rtl {

class SampleStages {
 public:
  // pes: the group's PEs, consecutive, in index order.
  SampleStages(sim::Module& parent, int group, const std::vector<ProcessingElement*>& pes, const Program& program,
               const ArchParams& arch);

  int first() const { return first_; }
  int size() const { return int(classify_->size()); }
  ClassifyStages& classify() { return *classify_; }
  ShadeStages& shade() { return *shade_; }
  const sim::Module& classifyModule() const { return *classify_; }
  const sim::Module& shadeModule() const { return *shade_; }

  // The stage instances, as the waveforms and the deadlock report see a stage: a path, busy and
  // stall cycles so far, and whether it sleeps.
  struct Instance {
    const sim::KindBase* kind;
    sim::KindBase::Index index;
    const std::string& path() const { return kind->instancePath(index); }
    uint64_t busyCycles() const { return kind->busyCycles(index); }
    uint64_t stallCycles() const { return kind->stallCycles(index); }
    bool asleep() const { return kind->asleep(index); }
  };
  std::vector<Instance> instances() const;
  // Every lane channel's occupancy, for waveforms.
  void fillProbes(std::vector<FillProbe>& out) const;

 private:
  int first_;
  std::unique_ptr<sim::Lane<SampleToken>> toClassify_, toShade_, toComposite_;
  std::unique_ptr<ClassifyStages> classify_;
  std::unique_ptr<ShadeStages> shade_;
};

}  // namespace ercube::rtl
