#include "rtl_model/storage.h"

#include <algorithm>

namespace ercube::rtl {
namespace {

StorageNeed largest(const std::string& memory, const std::vector<uint64_t>& perPe, unsigned entryBytes) {
  StorageNeed n{memory, 0, 0, entryBytes, {}};
  for (size_t k = 0; k < perPe.size(); ++k)
    if (perPe[k] > n.entries) {
      n.entries = perPe[k];
      n.pe = int(k);
    }
  n.entries = std::max<uint64_t>(n.entries, 1);
  return n;
}

// The PE at which a front-level ray is written into the readout buffer.
int readoutPe(const Control& c, int m, int n) {
  const Program& p = c.program();
  const int L = p.levelCount();
  if (!p.backToFront() && L > 1) return c.anchorPe(0, m, n);  // the last merge-down phase's anchor
  const auto& slices = p.levels[0].slices;
  for (int j = int(slices.size()) - 1; j >= 0; --j)
    if (c.takes(0, j, m, n)) return c.samplePe(slices[size_t(j)], m, n);
  return c.anchorPe(0, m, n);  // never sampled: retired where it was held
}

}  // namespace

std::vector<StorageNeed> storageNeeds(const Control& c, unsigned sliceLead) {
  const Program& p = c.program();
  const int P = c.pes();
  std::vector<StorageNeed> needs;
  const uint64_t ownPerSlice = uint64_t((p.nu + P - 1) / P) * uint64_t(p.nv);
  needs.push_back({"voxel_fifo", (sliceLead + 2) * (ownPerSlice + 1), 0, 2, "FIFO"});

  // An entry per ray of the largest level (Control::compositeAddress).
  needs.push_back({"composite_buffer", c.compositeAddresses(), 0, compositeEntryBytes(p.datapath),
                   "direct-mapped by lattice address"});

  // Two banks (a phase and the next) of the geometry Control chose from the anchors.
  const uint64_t banks = c.phaseCount() > 0 ? 2 : 1;
  needs.push_back({"accumulators", banks * c.accumulatorSetsPerBank() * c.accumulatorWays(), c.accumulatorBusiestPe(),
                   accumulatorEntryBytes(p.datapath),
                   std::to_string(banks) + " banks x " + std::to_string(c.accumulatorSetsPerBank()) + " sets x " +
                       std::to_string(c.accumulatorWays()) + " ways, hashed"});

  std::vector<uint64_t> out(size_t(P), 0);
  const LevelRegs& front = p.levels.front();
  for (int n = front.n_lo; n <= front.n_hi; ++n)
    for (int m = front.m_lo; m <= front.m_hi; ++m) ++out[size_t(readoutPe(c, m, n))];
  needs.push_back(largest("readout", out, 11));  // RGBA and the ray's coordinates
  needs.back().layout = "FIFO";
  return needs;
}

MemoryEntries resolveEntries(const MemoryEntries& given, const std::vector<StorageNeed>& needs) {
  MemoryEntries e = given;
  for (const StorageNeed& n : needs) {
    uint64_t* field = n.memory == "voxel_fifo"         ? &e.voxel_fifo
                      : n.memory == "composite_buffer" ? &e.composite_buffer
                      : n.memory == "accumulators"     ? &e.accumulators
                                                       : &e.readout;
    if (*field == 0) *field = n.entries;
  }
  return e;
}

}  // namespace ercube::rtl
