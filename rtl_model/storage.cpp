#include "rtl_model/storage.h"

#include <algorithm>

namespace ercube::rtl {
namespace {

StorageNeed largest(const std::string& memory, const std::vector<uint64_t>& perPe, unsigned entryBytes) {
  StorageNeed n{memory, 0, 0, entryBytes};
  for (size_t k = 0; k < perPe.size(); ++k)
    if (perPe[k] > n.entries) { n.entries = perPe[k]; n.pe = int(k); }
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
    if (slices[size_t(j)].contains(m, n)) return c.samplePe(slices[size_t(j)], m, n);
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
  needs.push_back({"composite_buffer", c.compositeAddresses(), 0, compositeEntryBytes(p.datapath), "direct-mapped by lattice address"});

  // Rays anchored at each PE, per target level of a phase.
  const int phases = c.phaseCount();
  std::vector<uint64_t> acc(size_t(P), 0);
  if (phases > 0) {
    std::vector<std::vector<uint64_t>> anchored(size_t(phases), std::vector<uint64_t>(size_t(P), 0));
    for (int ph = 0; ph < phases; ++ph) {
      // Phase ph sums the rays of its target level at their anchors (Composite::retire,
      // Merge::finish for the merge-down phases).
      const int level = c.phase(ph).to;
      const LevelRegs& l = p.levels[size_t(level)];
      for (int n = l.n_lo; n <= l.n_hi; ++n)
        for (int m = l.m_lo; m <= l.m_hi; ++m) ++anchored[size_t(ph)][size_t(c.anchorPe(level, m, n))];
    }
    // While a PE finishes phase ph, contributions of phase ph + 1 may already arrive.
    for (int ph = 0; ph < phases; ++ph)
      for (int k = 0; k < P; ++k) {
        const uint64_t next = ph + 1 < phases ? anchored[size_t(ph + 1)][size_t(k)] : 0;
        acc[size_t(k)] = std::max(acc[size_t(k)], anchored[size_t(ph)][size_t(k)] + next);
      }
  }
  needs.push_back(largest("accumulators", acc, 10));
  needs.back().layout = "fully associative";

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
    uint64_t* field = n.memory == "voxel_fifo" ? &e.voxel_fifo
                      : n.memory == "composite_buffer" ? &e.composite_buffer
                      : n.memory == "accumulators" ? &e.accumulators
                                                   : &e.readout;
    if (*field == 0) *field = n.entries;
  }
  return e;
}

}  // namespace ercube::rtl
