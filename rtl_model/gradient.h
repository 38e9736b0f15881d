#pragma once
#include <string>
// Gradient estimation: central differences on the voxel grid (golden model: host/golden/golden.cpp).
// A PE owns voxel (u, v, s); under the skew its six neighbours belong to the PEs on its left and
// right, which send every voxel they read over the links. Own voxels wait in the slice buffer
// until the neighbours of the next processed slice have arrived. Records (density and gradient)
// go to the PE's own interpolation stage and to both neighbours.

#include "rtl_model/control.h"
#include "rtl_model/messages.h"
#include "rtl_model/progress.h"
#include "rtl_model/slice_buffer.h"
#include "sim/kernel.h"
#include "sim/queue.h"

namespace ercube::rtl {

class Gradient : public sim::Module {
 public:
  struct Params {
    unsigned throughput = 1;
    unsigned slice_lead = 2;  // slices ahead of the interpolation stage (record buffers)
    uint64_t voxel_fifo = 1;  // entries of the own-voxel FIFO (rtl_model/storage.h)
  };
  Gradient(sim::Module& parent, const std::string& name, const Control& control, int pe, Params params);

  sim::In<VoxelWord> own{*this, "own"};                // from this PE's memory
  sim::In<VoxelWord> neighbours{*this, "neighbours"};  // from the link
  sim::Out<VoxelRecord> to_interp{*this, "to_interp"};
  sim::Out<VoxelRecord> to_link{*this, "to_link"};
  sim::Register<int> slice{*this, "slice", 0};  // slice t being worked on (for fetch)
  const sim::Register<int>* interp_slice = nullptr;
  ProgressOut progress{*this, "progress"};        // this slice, to the neighbours' fetch (progress.h)
  ProgressIn neighbour_interps{*this, "interp"};  // the neighbours' interp slices

  void evaluate(sim::Cycle) override;
  void settle(sim::Cycle now) { voxelFifo_.settle(now); }  // close the queue figures at the end
  void fillProbes(std::vector<FillProbe>& out) const {
    out.push_back({voxelFifo_.path(), [this] { return uint64_t(voxelFifo_.size()); }});
    out.push_back(neighbourBuffer_.probe());
  }
  std::string state() const {
    return "gradient slice=" + std::to_string(current_) + " buffered=" + std::to_string(voxelFifo_.size()) +
           (voxelFifo_.empty()
                ? ""
                : " next=(" + std::to_string(voxelFifo_.front().t) + "," + std::to_string(voxelFifo_.front().u) + "," +
                      std::to_string(voxelFifo_.front().v) + ")");
  }

 private:
  int32_t density(int t, int u, int v);  // a neighbour's voxel, or 0 outside; -1 if not arrived
  void advanceSlice(int t);
  // A voxel's steps of evaluate, in the order it takes them.
  int runAheadStall(const VoxelWord& w, int slowestNeighbour);
  bool recordWanted(const VoxelWord& w) const;
  bool emitRecord(const VoxelWord& w, int& blocked);
  void countOperandReads(const VoxelWord& w, int ahead);

  const Control& control_;
  Params params_;
  void acceptInputs(bool& worked);

  sim::Queue<VoxelWord> voxelFifo_;  // own voxels, in order
  SliceBuffer<int32_t> neighbourBuffer_;
  int current_ = 0;
  int operandStall_, leadStall_;
  sim::StallCause outFull_{"out_full"};
  sim::StallCause neighbourLead_{"neighbour_lead"};
  sim::Counter& records_;
};

}  // namespace ercube::rtl
