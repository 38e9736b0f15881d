#pragma once
// A PE's voxel memory module: the host loads its part of the skewed volume (skew.h); reads are
// pipelined with a latency (the request channel) and a bandwidth (reads per cycle).
#include <cstdint>
#include <vector>

#include "rtl_model/messages.h"
#include "sim/kernel.h"

namespace ercube::rtl {

struct MemoryRequest {
  VoxelWord voxel;      // where the word goes (density filled in by the memory)
  int64_t address = 0;  // word address inside this module; -1: end of slice voxel.t (no read)
};

class VoxelMemory : public sim::Module {
 public:
  struct Params {
    unsigned bandwidth = 1;  // reads served per cycle
  };
  VoxelMemory(sim::Module& parent, const std::string& name, Params params);

  sim::In<MemoryRequest> request{*this, "request"};
  sim::Out<VoxelWord> to_gradient{*this, "to_gradient"};  // this PE's own voxels
  sim::Out<VoxelWord> to_link{*this, "to_link"};          // copies for the neighbours' gradients

  std::vector<uint16_t> words;  // loaded by the host interface
  void evaluate(sim::Cycle) override;

 private:
  Params params_;
  sim::Counter& reads_;
  sim::StallCause outFull_{"out_full"};
};

}  // namespace ercube::rtl
