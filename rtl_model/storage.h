#pragma once
// The entries each memory of a PE needs for a frame, worked out by the host from the register
// file before the run, as a compiler for the chip would: `arch.<memory>_entries = "auto"` takes
// these, and a number below them is refused (host/driver/run.cpp, checkStorage). Each figure is the largest
// over the PEs, with the PE that needs it.
#include <cstdint>
#include <string>
#include <vector>

#include "rtl_model/control.h"
#include "rtl_model/params.h"

namespace ercube::rtl {

struct StorageNeed {
  std::string memory;    // arch key stem: voxel_fifo, composite_buffer, accumulators, readout
  uint64_t entries = 0;  // needed on the busiest PE
  int pe = 0;            // that PE
  unsigned entry_bytes = 0;
  std::string layout;  // how the memory is addressed, for `ercube info`
};

// voxel_fifo: the own voxels of slice_lead + 2 slices (Fetch runs slice_lead slices ahead of the
// Gradient stage's slice register, which lags by one) and their end markers.
// composite_buffer: one entry per ray of the largest level (it is addressed by the ray's
// lattice address, Control::compositeAddress); the report gives the peak the frame reached.
// accumulators: two banks (a phase and the next) of Control::accumulatorSetsPerBank() sets of
// Control::accumulatorWays() ways: the fullest set of the rays of a phase anchored at a PE.
// readout: the front-level rays that finish at the PE.
// A compositing-buffer entry: four channels of buffer_bits, and with pre-integration the last
// sample's index (the level tag is not counted, as no other memory's valid bits are).
inline unsigned compositeEntryBytes(const num::Datapath& dp) {
  return unsigned(4 * dp.buffer_bits + dp.preint_bits + 7) / 8;
}
// An accumulator entry: four weighted sums (80 bits), and with pre-integration the index's sum
// (four bits more than the index, as the sums' Bartlett weights total 16).
inline unsigned accumulatorEntryBytes(const num::Datapath& dp) {
  return 10 + (dp.preint_bits > 0 ? unsigned(dp.preint_bits + 4 + 7) / 8 : 0);
}

std::vector<StorageNeed> storageNeeds(const Control& control, unsigned sliceLead);

// The capacities the model uses: the given entries, or the needs where they are 0 ("auto").
MemoryEntries resolveEntries(const MemoryEntries& given, const std::vector<StorageNeed>& needs);

}  // namespace ercube::rtl
