#pragma once
// Architecture parameters of the array ([arch] keys of a scene, docs/architecture.md). Every
// stage has a latency (cycles from input to output) and a throughput (items per cycle); every
// queue a depth; every memory a number of entries (0: "auto", sized by the host to the frame)
// and ports per cycle; the links and the host interface a width in words.
#include <cstdint>

namespace ercube::rtl {

struct StageParams {
  unsigned latency = 1;     // cycles through the stage
  unsigned throughput = 1;  // items accepted per cycle
};

// Entries of each on-chip memory of a PE. 0 means "auto": the host sizes the memory to the frame
// before the run (host/driver/run.cpp, checkStorage, storageNeeds) and the report says how large it made it.
struct MemoryEntries {
  uint64_t voxel_fifo = 0;        // Gradient: own voxels waiting for their neighbours
  uint64_t composite_buffer = 0;  // Composite: rays resident at the PE
  uint64_t accumulators = 0;      // Merge: rays of the next level being summed
  uint64_t readout = 0;           // Readout: finished baseplane rays
};

struct ArchParams {
  int pes = 16;                       // P, 1 .. 1024
  unsigned memory_latency = 4;        // cycles from voxel-read request to data
  unsigned memory_bandwidth = 1;      // voxel reads per cycle per memory module
  unsigned link_latency = 1;          // cycles per hop between neighbouring PEs
  unsigned link_width = 8;            // words per cycle per link direction
  unsigned link_word_bits = 32;       // bits per link word
  unsigned fifo_depth = 16;           // stage-to-stage channels
  unsigned outbox_depth = 4;          // Composite's and Merge's output queues, each
  unsigned link_queue_depth = 8;      // Link: messages waiting for each direction
  unsigned buffer_ports = 1;          // read and write ports per cycle of each unbanked buffer
  unsigned host_words_per_cycle = 4;  // 16-bit words per cycle over the host interface
  unsigned slice_lead = 2;            // how many slices fetch may run ahead of gradient (buffer depth)
  unsigned leap_block = 8;            // space leaping's block edge, voxels (render.space_leaping; host/frame/leap.h)
  MemoryEntries entries;
  StageParams gradient{2, 1};
  StageParams interp{3, 1};
  StageParams classify{1, 1};
  StageParams shade{2, 1};
  StageParams composite{2, 1};
  StageParams merge{1, 1};
};

}  // namespace ercube::rtl
