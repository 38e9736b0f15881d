#pragma once
#include <string>
// Bilinear interpolation in the slice (§2.4). Walks this PE's samples level by level, slice by
// slice, row by row: sample (m, n) with its position in column c, row r is taken by the owner of
// voxel (c+1, r), whose left and right neighbours hold the other corners (c, r) and (c+1, r+1)
// and send their records over the links. Density and gradient are interpolated with the same
// weights, along u first and then along v (docs/numerics.md). Emits a marker after each level.
#include <functional>
#include <utility>
#include <vector>

#include "rtl_model/control.h"
#include "rtl_model/messages.h"
#include "rtl_model/progress.h"
#include "rtl_model/slice_buffer.h"
#include "rtl_model/termination.h"
#include "sim/kernel.h"

namespace ercube::rtl {

class Interp : public sim::Module {
 public:
  struct Params {
    unsigned throughput = 1;
    unsigned slice_lead = 2;  // how far the gradient stage runs ahead (record buffer slots)
  };
  Interp(sim::Module& parent, const std::string& name, const Control& control, int pe, Params params);

  sim::In<VoxelRecord> own{*this, "own"};
  sim::In<VoxelRecord> neighbours{*this, "neighbours"};
  sim::LaneOut<SampleToken> out;                       // to Classify (a lane of the thread group: sample_stages.h)
  sim::Out<PassOver> passed_out{*this, "passed_out"};  // samples of opaque rays not issued, to Composite
  sim::Register<int> slice{*this, "slice", 0};         // slice t being sampled (for the gradient stage)
  ProgressOut progress{*this, "progress"};             // the same, to the neighbours' gradient (progress.h)

  // Fault injection: called on every record as it is written into the record buffer.
  std::function<void(VoxelRecord&, sim::Cycle)> on_record_write;
  // With early termination: this PE's table of terminated rays (set by the PE).
  TerminationMarks* marks = nullptr;
  uint64_t samplesTerminated() const { return terminatedCount_ ? terminatedCount_->value() : 0; }

  bool done() const { return levelPos_ >= int(levelOrder_.size()); }
  void evaluate(sim::Cycle) override;
  void fillProbes(std::vector<FillProbe>& out) const { out.push_back(records_.probe()); }
  std::string state() const {
    return "interp levelpos=" + std::to_string(levelPos_) + " index=" + std::to_string(index_) +
           " sample=" + std::to_string(next_) + "/" + std::to_string(samples_.size()) +
           (next_ < samples_.size()
                ? " at (" + std::to_string(samples_[next_].first) + "," + std::to_string(samples_[next_].second) + ")"
                : "");
  }

 private:
  void enterSlice();
  const RecordWord* corner(int t, int u, int v, bool& missing, int& reads);
  // The steps of a cycle (evaluate), in the order it takes them.
  void acceptRecords(bool& worked);
  bool emitMarker();
  bool passOver(int level, int m, int n);
  bool issueSample(int level, int m, int n, int& blocked);
  SampleToken interpolate(int level, int m, int n, const RecordWord* const (&q)[4], num::Position u,
                          num::Position v) const;

  const Control& control_;
  int pe_;
  Params params_;
  SliceBuffer<RecordWord> records_;
  std::vector<int> levelOrder_;
  int levelPos_ = 0, index_ = -1;  // level (position in levelOrder_) and slice position in it
  bool markerPending_ = false;
  bool started_ = false;
  std::vector<std::pair<int, int>> samples_;  // this PE's samples of the current slice
  size_t next_ = 0;
  int sliceNow_ = 0;  // what `slice` was last written
  int operandStall_, outStall_;
  sim::Counter& sampleCount_;
  sim::Counter* leaptCount_ = nullptr;       // with space leaping: samples not taken
  sim::Counter* terminatedCount_ = nullptr;  // with early termination: samples not issued
  RecordWord zero_{};
};

}  // namespace ercube::rtl
