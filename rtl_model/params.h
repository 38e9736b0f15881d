#pragma once
// Architecture parameters of the array ([arch] keys of a scene, docs/architecture.md). Every
// stage has a latency (cycles from input to output) and a throughput (items per cycle).
#include <cstdint>

namespace ercube::rtl {

struct StageParams {
  unsigned latency = 1;     // cycles through the stage
  unsigned throughput = 1;  // items accepted per cycle
};

struct ArchParams {
  int pes = 16;                   // P, 1 .. 1024
  unsigned memory_latency = 4;    // cycles from voxel-read request to data
  unsigned memory_bandwidth = 1;  // voxel reads per cycle per memory module
  unsigned link_latency = 1;      // cycles per hop between neighbouring PEs
  unsigned link_width = 4;        // messages per cycle per link direction
  unsigned fifo_depth = 16;       // local stage-to-stage FIFOs
  unsigned slice_lead = 2;        // how many slices fetch may run ahead of gradient (buffer depth)
  StageParams gradient{2, 1};
  StageParams interp{3, 1};
  StageParams classify{1, 1};
  StageParams shade{2, 1};
  StageParams composite{2, 1};
  StageParams merge{1, 1};
};

}  // namespace ercube::rtl
