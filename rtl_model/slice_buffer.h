#pragma once
// Row and slice buffers: storage for the voxels (or voxel records) of a few consecutive slices,
// for the voxels this PE and its two neighbours own. Under the skew those are three residues of
// each row, so the buffer is a dense array indexed by (slice slot, row, column / P, residue):
// one SRAM word per entry, with a tag for the slice it holds. The consumer says which slices it
// no longer needs (expireBelow); writing over an entry of a slice still needed is a model error,
// so a too-small buffer cannot silently corrupt a frame.
#include <algorithm>
#include <cstdint>
#include <string>
#include <vector>

#include "rtl_model/control.h"
#include "rtl_model/store.h"
#include "sim/kernel.h"

namespace ercube::rtl {

template <class V>
class SliceBuffer {
 public:
  SliceBuffer(sim::Module& owner, const std::string& name, const Control& control, int pe, int slots,
              unsigned entryBytes)
      : owner_(owner), name_(name), control_(control), pe_(pe), slots_(slots),
        perRow_((control.program().nu + control.pes() - 1) / control.pes()),
        data_(size_t(slots) * control.program().nv * perRow_ * 3), live_(size_t(slots), 0),
        stats_(owner, name, entryBytes, data_.size()) {
    // A slice's slot counts only the slices that are fetched: across a run of skipped slices a
    // neighbour may be a few fetched slices ahead but many slices ahead (ercube difftest seed
    // 1312), and "slice mod slots" would then land it on a slice still live.
    const Program& prog = control.program();
    const int P = control.pes();
    slotOf_.resize(size_t(prog.ns));
    slotStart_.resize(size_t(prog.ns));
    diagonalOf_.resize(size_t(prog.ns));
    for (int t = 0; t < prog.ns; ++t) {
      slotOf_[size_t(t)] = control.sliceOrdinal(t) % slots;
      slotStart_[size_t(t)] = size_t(slotOf_[size_t(t)]) * prog.nv * perRow_ * 3;
      diagonalOf_[size_t(t)] = control.diagonalTerm(control.sliceAt(t)) + kMargin;
    }
    columnGroupOf_.resize(size_t(prog.nu));
    for (int u = 0; u < prog.nu; ++u) columnGroupOf_[size_t(u)] = control.columnGroup(u);
    // residueOf_[u + v + diagonal]: (owner - pe + 1) mod P for every voxel of the volume and a
    // margin around it.
    residueOf_.resize(size_t(prog.nu) + prog.nv + prog.ns + 2 * kMargin);
    for (size_t i = 0; i < residueOf_.size(); ++i) residueOf_[i] = int16_t(floorMod(int64_t(i) - kMargin - pe + 1, P));
  }

  void put(int t, int u, int v, const V& value) {
    Entry& e = data_[index(t, u, v)];
    prefetchAhead(e);
    const size_t slot = size_t(slotOf_[size_t(t)]);
    if (e.t != t) {
      if (e.t >= expired_)
        throw sim::ModelError(owner_.path() + "." + name_ + ": slice " + std::to_string(t) + " overwrites live slice " +
                              std::to_string(e.t) + " (too few slots)");
      if (slotTag_.size() != live_.size()) slotTag_.assign(live_.size(), -1);
      if (slotTag_[slot] != t) {
        slotTag_[slot] = t;
        liveTotal_ -= live_[slot];
        live_[slot] = 0;
      }
      ++live_[slot];
      stats_.occupancy(++liveTotal_);
    }
    e.t = t;
    e.value = value;
    stats_.write();
  }
  // Slices below t will not be read again.
  void expireBelow(int t) { expired_ = std::max(expired_, t); }
  // Looks an entry up without counting a read: a stage checks that all its operands are in
  // before it reads them, and counts the reads with countReads() when it issues.
  const V* peek(int t, int u, int v) const {
    const Entry& e = data_[index(t, u, v)];
    prefetchAhead(e);
    return e.t == t ? &e.value : nullptr;
  }
  void countReads(uint64_t n) { stats_.read(n); }
  // The bank an entry lives in: the residue of its owner, 0, 1, 2 for PEs pe-1, pe, pe+1. Each
  // bank has one write port: the words of the three owners arrive on separate paths. On a ring
  // of one or two PEs the owners coincide, and so would the banks; the three paths still exist,
  // so there the bank is the arrival's turn in the cycle (the caller passes it).
  int bank(int t, int u, int v, int turn) const { return control_.pes() < 3 ? turn : residue(t, u, v); }
  size_t entries() const { return data_.size(); }
  // Entries of slices not yet expired (the fill a waveform shows).
  FillProbe probe() const {
    return {owner_.path() + "." + name_, [this] {
              uint64_t live = 0;
              for (size_t i = 0; i < live_.size(); ++i)
                if (i < slotTag_.size() && slotTag_[i] >= expired_) live += live_[i];
              return live;
            }};
  }

 private:
  struct Entry {
    int t = -1;
    V value{};
  };
  // The stages write and read a slice row by row, column group by column group, so the entries
  // they come to next follow the one they touch (the three owners of a column group side by
  // side, the next group after them, the next row after the last group). With ten streams like
  // this on each of P PEs, more than the cache's prefetcher follows, every new line was a miss
  // to memory (docs/performance.md); asking for the line kPrefetchBytes ahead hides it. A hint
  // only: nothing is read, so an address past the end is harmless.
  static constexpr uintptr_t kPrefetchBytes = 256;
  static void prefetchAhead(const Entry& e) {
    __builtin_prefetch(reinterpret_cast<const void*>(reinterpret_cast<uintptr_t>(&e) + kPrefetchBytes), 1, 2);
  }
  // Several times a sample (four corners, six gradient operands, three record writes a voxel), so
  // from tables of the slice's slot and diagonal and the column's group, not from Control's
  // general functions.
  size_t index(int t, int u, int v) const {
    const int r = residue(t, u, v);
    if (r > 2) throw sim::ModelError(owner_.path() + "." + name_ + ": voxel not owned by a neighbour");
    const size_t group =
        size_t(u) < columnGroupOf_.size() ? size_t(columnGroupOf_[size_t(u)]) : size_t(control_.columnGroup(u));
    return slotStart_[size_t(t)] + (size_t(v) * perRow_ + group) * 3 + size_t(r);
  }

  // (owner - pe + 1) mod P: the owner's residue among this PE's neighbours (0, 1, 2 for pe - 1,
  // pe, pe + 1).
  int residue(int t, int u, int v) const {
    const uint64_t i = uint64_t(int64_t(u) + v + diagonalOf_[size_t(t)]);
    if (i < residueOf_.size()) return residueOf_[i];
    const int P = control_.pes();
    int r = control_.owner(u, v, control_.sliceAt(t)) - pe_ + 1;
    if (r < 0)
      r += P;
    else if (r >= P)
      r -= P;
    return r;
  }

  sim::Module& owner_;
  std::string name_;
  const Control& control_;
  int pe_, slots_, perRow_;
  int expired_ = 0;
  std::vector<Entry> data_;
  std::vector<uint64_t> live_;
  uint64_t liveTotal_ = 0;  // the sum of live_
  std::vector<int> slotTag_;
  std::vector<int> slotOf_;             // [t]: the slot of processing slice t
  static constexpr int kMargin = 4;     // the diagonal table's margin: the stages ask one voxel outside
  std::vector<size_t> slotStart_;       // [t]: the first entry of slice t's slot
  std::vector<int32_t> diagonalOf_;     // [t]: the skew's slice term plus kMargin
  std::vector<int32_t> columnGroupOf_;  // [u]: u / P
  std::vector<int16_t> residueOf_;      // [u + v + diagonalOf_[t]]
  BufferStats stats_;
};

}  // namespace ercube::rtl
