#pragma once
// One processing element: its stages, its voxel memory, its buffers and the channels between
// them. A PE reaches nothing outside itself except through `link` (its left and right ports)
// and the host interface (memory load, readout); see docs/architecture.md for the block diagram.
#include <memory>

#include "rtl_model/composite.h"
#include "rtl_model/control.h"
#include "rtl_model/fetch.h"
#include "rtl_model/gradient.h"
#include "rtl_model/interp.h"
#include "rtl_model/link.h"
#include "rtl_model/memory.h"
#include "rtl_model/merge.h"
#include "rtl_model/params.h"
#include "rtl_model/readout.h"
#include "rtl_model/termination.h"

namespace ercube::rtl {

class ProcessingElement : public sim::Module {
 public:
  ProcessingElement(sim::Module& array, int index, const Control& control, const ArchParams& arch);

  const int index;
  // Early termination's table of terminated rays (null without), read by Interp, written by
  // Composite; declared first, as the stages keep a pointer to it.
  std::unique_ptr<TerminationMarks> marks;
  VoxelMemory memory;
  Fetch fetch;
  Gradient gradient;
  Interp interp;
  // (Classify and Shade, between Interp and Composite, are kinds of the PE's thread group:
  // sample_stages.h.)
  Composite composite;
  Merge merge;
  Link link;
  Readout readout;

  // The stage modules, for statistics and waveforms (Classify and Shade: SampleStages::instances).
  std::vector<sim::Module*> stages();
  // Every queue's and memory's fill and every channel's occupancy, for waveforms.
  std::vector<FillProbe> fillProbes() const;
  // Closes the queues' full-cycle figures at the end of a run.
  void settle(sim::Cycle now) {
    gradient.settle(now);
    composite.settle(now);
    merge.settle(now);
    link.settle(now);
  }

 private:
  template <class T>
  sim::Channel<T>& channel(const std::string& name, sim::Out<T>& from, sim::In<T>& to, unsigned latency, unsigned width,
                           size_t capacity = 0);
  // shared_ptr keeps each channel's own deleter: ChannelBase is not polymorphic.
  std::vector<std::shared_ptr<sim::detail::ChannelBase>> channels_;
};

}  // namespace ercube::rtl
