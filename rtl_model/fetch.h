#pragma once
#include <string>
// Fetch: the address generator of a PE's voxel memory. It walks the slices in processing order,
// rows in order and, in each row, the columns this PE owns under the skew, and requests each
// voxel. It runs at most `slice_lead` slices ahead of the gradient stage (the slice buffers).
#include "rtl_model/control.h"
#include "rtl_model/memory.h"
#include "rtl_model/progress.h"
#include "sim/kernel.h"

namespace ercube::rtl {

class Fetch : public sim::Module {
 public:
  struct Params {
    unsigned bandwidth = 1;   // requests per cycle
    unsigned slice_lead = 2;  // slices ahead of the gradient stage
  };
  Fetch(sim::Module& parent, const std::string& name, const Control& control, int pe, Params params);

  sim::Out<MemoryRequest> request{*this, "request"};
  const sim::Register<int>* gradient_slice = nullptr;  // the gradient stage's current slice t
  ProgressIn neighbour_gradients{*this, "gradient"};   // the neighbours' gradient slices (progress.h)

  bool done() const { return t_ >= control_.program().ns; }
  void evaluate(sim::Cycle) override;
  std::string state() const {
    return "fetch t=" + std::to_string(t_) + " v=" + std::to_string(v_) + " u=" + std::to_string(u_);
  }

 private:
  bool needed(int t) const;  // the slice, or a neighbour, is sampled
  void advanceToNeeded();
  void startRow();
  static MemoryRequest endOfSlice(int t);  // the marker the gradient stage advances on

  const Control& control_;
  int pe_;
  Params params_;
  int t_ = 0, v_ = 0, u_ = 0;  // next voxel to request
  int skippedEnd_ = -1;        // end marker owed for a run of skipped slices, or -1
  int stallLead_;
  sim::Counter* leapt_ = nullptr;  // with space leaping: voxels not read
  sim::StallCause neighbourLead_{"neighbour_lead"};
  sim::StallCause outFull_{"out_full"};
};

}  // namespace ercube::rtl
