#pragma once
// The PEs' control logic: which PE owns a voxel or a sample, where a ray goes next, and which
// merge (or split) phase follows a level. These are pure functions of the register file and P,
// the same in every PE, like address generators in hardware.
#include <algorithm>
#include <cstdint>
#include <memory>
#include <mutex>
#include <vector>

#include "rtl_model/messages.h"
#include "rtl_model/numerics.h"
#include "rtl_model/program.h"
#include "rtl_model/skew.h"

namespace ercube::rtl {

class Control {
 public:
  Control(const Program& program, int pes);

  const Program& program() const { return p_; }
  int pes() const { return pes_; }

  // Processing position t of slice s, and back.
  int sliceOrder(int s) const { return p_.backToFront() ? p_.ns - 1 - s : s; }
  int sliceAt(int t) const { return p_.backToFront() ? p_.ns - 1 - t : t; }

  // Whether processing slice t is fetched at all: it, or a slice beside it, holds samples (the
  // others are skipped, and nothing of them is ever stored).
  bool sliceNeeded(int t) const {
    const auto& has = p_.slice_has_samples;
    const int s = sliceAt(t);
    return has[size_t(s)] || (s > 0 && has[size_t(s - 1)]) || (s + 1 < int(has.size()) && has[size_t(s + 1)]);
  }

  // Fetched slices before processing slice t (0 <= t <= ns): the slice buffers' slots count only
  // those (slice_buffer.h), and so does the bound between neighbours (neighbourLead).
  int sliceOrdinal(int t) const { return ordinal_[size_t(std::clamp(t, 0, p_.ns))]; }
  // Whether a stage at slice t that fills a neighbour's slice buffer (Fetch its neighbour buffer,
  // Gradient its record buffer) must wait for that neighbour, last seen at slice `seen`: with
  // `sliceLead` the stages' run-ahead (arch.slice_lead), the buffers hold 2 sliceLead + 3 and
  // 2 sliceLead + 2 fetched slices from the oldest one still read, so a word at most 2 sliceLead
  // + 1 fetched slices past the neighbour's slice never lands on a slot still in use
  // (progress.h, docs/architecture.md "Storage").
  bool neighbourLead(int t, int seen, unsigned sliceLead) const {
    return sliceOrdinal(t) > sliceOrdinal(seen) + 2 * int(sliceLead) + 1;
  }

  // The PE owning voxel (u, v, s) (skew.h); defined for any integer u, v. A table over the
  // diagonal u + v + s of the volume and a margin around it stands in for the division (the
  // stages ask several times a sample); farther out, the division.
  // u / P, the column's place in its row among a PE's residue (slice buffers' addressing), for
  // u >= 0: a table over the volume's columns, the division beyond.
  // Slice s's term in the skew's diagonal u + v + s (the slice axis may run reversed).
  int diagonalTerm(int s) const { return p_.flip_s ? p_.ns - 1 - s : s; }
  int columnGroup(int u) const { return size_t(u) < columnGroup_.size() ? columnGroup_[size_t(u)] : u / pes_; }
  int owner(int u, int v, int s) const {
    const int64_t d = int64_t(u) + v + diagonalTerm(s);
    const uint64_t i = uint64_t(d + kOwnerMargin);
    return i < ownerOf_.size() ? ownerOf_[i] : floorMod(d, pes_);
  }

  // A sample at column c, row r (the voxel at or below-left of its position) is computed by the
  // owner of voxel (c + 1, r): its four corners then sit on that PE and its two neighbours.
  static int column(const SliceRegs& sr, int m) { return num::Position::ofRay(sr.origin_u, sr.step, m).voxel(); }
  static int row(const SliceRegs& sr, int n) { return num::Position::ofRay(sr.origin_v, sr.step, n).voxel(); }
  int samplePe(const SliceRegs& sr, int m, int n) const { return owner(column(sr, m) + 1, row(sr, n), sr.slice); }

  // Space leaping (Program::leap): whether sample (m, n) of a slice lies in a transparent block
  // (its footprint's densities all classify with zero opacity), and so is not taken at all. A
  // sample that is not taken leaves its ray as a computed transparent one would, so a ray is
  // routed past it, straight to the PE of its next sample that is taken. The transparency of
  // each block is derived once from the table's least and greatest density and the
  // classification LUT (a prefix count of its opaque entries), as the PEs' control logic would
  // on loading them.
  bool leaping() const { return !clear_.empty(); }
  bool leapt(const SliceRegs& sr, int m, int n) const {
    if (clear_.empty()) return false;
    const LeapRegs& t = p_.leap;
    const int64_t block = (int64_t(sr.slice / t.block) * t.blocks[1] + (row(sr, n) + 1) / t.block) * t.blocks[0] +
                          (column(sr, m) + 1) / t.block;
    return clear_[size_t(block)] != 0;
  }
  // The slice at `index` of a level takes sample (m, n): the ray lies in its window and the
  // sample is not leapt.
  bool takes(int level, int index, int m, int n) const {
    const SliceRegs& sr = p_.levels[size_t(level)].slices[size_t(index)];
    return sr.contains(m, n) && !leapt(sr, m, n);
  }
  // Which voxels the PEs read with leaping: the record of voxel (u, v) of processing slice t is
  // needed when some block whose samples may read it is not transparent (and the slice has
  // samples); its density when its record or the record of one of its six neighbours is (the
  // central differences, docs/numerics.md). Fetch, Gradient and Interp skip the rest; every PE
  // asks the same question, so what one PE skips no other waits for. Without leaping, all.
  bool recordNeeded(int t, int u, int v) const { return clear_.empty() || records_.test(sliceAt(t), u, v); }
  bool densityNeeded(int t, int u, int v) const { return clear_.empty() || densities_.test(sliceAt(t), u, v); }
  int64_t transparentBlocks() const { return transparentBlocks_; }

  // Position in the level's processing order of the next slice after `index` that takes ray
  // (m, n)'s sample, or -1.
  int nextSample(int level, int index, int m, int n) const;
  // True when no slice before `index` in the level samples ray (m, n).
  bool firstSample(int level, int index, int m, int n) const;

  // Early ray termination in the array (termination.h): front to back with an opacity limit.
  bool terminates() const { return !p_.backToFront() && p_.opaque_code > 0; }
  bool opaque(const RayValue& ray) const { return terminates() && ray[num::kAlpha] >= p_.opaque_code; }
  // Position of the previous slice before `index` that takes ray (m, n)'s sample, or -1.
  int previousSample(int level, int index, int m, int n) const {
    for (int j = index - 1; j >= 0; --j)
      if (takes(level, j, m, n)) return j;
    return -1;
  }
  // Position of the first slice of the level that samples ray (m, n), or -1 (a ray of the level
  // lattice no slice samples: it is held at its anchor and only passes through).
  int firstSampleIndex(int level, int m, int n) const {
    const LevelRegs& l = p_.levels[size_t(level)];
    if (!l.holds(m, n)) return nextSample(level, -1, m, n);
    return first_[size_t(level)][size_t(n - l.n_lo) * size_t(l.m_hi - l.m_lo + 1) + size_t(m - l.m_lo)];
  }

  // The PE where ray (m, n) of a level starts: that of its first sample, or, for a ray the level
  // never samples, a holding PE near its position (it only passes through to the next phase).
  int anchorPe(int level, int m, int n) const;
  int holdingPe(int level, int m, int n) const;
  // The rays of a level anchored at `pe`, in address order (n, then m): every one is deposited
  // at its anchor, and every unsampled one retired there, zero or not, so that every ray of the
  // front level reaches the readout exactly once. Built on first use.
  struct RayRef {
    int m = 0, n = 0;
    bool sampled = false;
  };
  const std::vector<RayRef>& anchoredRays(int level, int pe) const;

  // The address generator of the compositing buffer (rtl_model/store.h, docs/architecture.md
  // "Storage"): a ray's address is its lattice address in its level, column-major (m, then n),
  // so that address order is coordinate order, the order the level-end walk visits. The buffer
  // has an entry for every ray of the largest level: one level is resident at a time (a level's
  // rays are all retired at the level's end, before the next level's deposits can arrive), so no
  // two live rays share an address.
  uint64_t compositeAddresses() const { return compositeAddresses_; }
  uint64_t compositeAddress(int level, int m, int n) const {
    const LevelRegs& l = p_.levels[size_t(level)];
    return uint64_t(m - l.m_lo) * uint64_t(l.n_hi - l.n_lo + 1) + uint64_t(n - l.n_lo);
  }
  // The ray at an address of a level (the inverse).
  void rayAt(int level, uint64_t address, int& m, int& n) const {
    const LevelRegs& l = p_.levels[size_t(level)];
    const uint64_t h = uint64_t(l.n_hi - l.n_lo + 1);
    m = l.m_lo + int(address / h);
    n = l.n_lo + int(address % h);
  }

  // The address generator of the accumulators (rtl_model/store.h, docs/architecture.md
  // "Storage"): two banks, for the phase being summed and the next (whose contributions may
  // arrive before this PE has finished the current one), of accumulatorSetsPerBank() sets of
  // accumulatorWays() ways. A ray's set in its phase's bank is a hash of its lattice address in
  // the phase's target level (the top bits of the address times 2^64/phi: a constant multiplier
  // in hardware). The rays anchored at one PE follow no simple pattern in the lattice (a ray
  // entering the volume through a side is anchored where it enters, and along a grazing side
  // many neighbours enter at one PE), and the hash spreads them over the sets. The geometry is
  // the one of fewest entries, with at most kMaxAccumulatorWays ways, that holds in every set of
  // every PE the rays of a phase anchored there: those are the only keys the bank ever holds
  // (every contribution goes to its ray's anchor), so it holds whatever the timing.
  static constexpr uint64_t kMaxAccumulatorWays = 32;
  uint64_t accumulatorSetsPerBank() const { return accSetsPerBank_; }
  uint64_t accumulatorWays() const { return accWays_; }
  int accumulatorBusiestPe() const { return accBusiestPe_; }
  uint64_t accumulatorSet(int phase, int m, int n) const {
    return uint64_t(phase & 1) * accSetsPerBank_ +
           hashedSet(compositeAddress(phaseTarget_[size_t(phase)], m, n), accSetBits_);
  }
  static uint64_t hashedSet(uint64_t address, int bits) {
    return bits == 0 ? 0 : (address * 0x9E3779B97F4A7C15ull) >> (64 - bits);
  }

  // Routing on the ring: a message from src to dst goes right when that is not longer.
  bool goesRight(int src, int dst) const { return floorMod(int64_t(dst) - src, pes_) <= pes_ / 2; }
  int right(int pe) const { return floorMod(pe + 1, pes_); }
  int left(int pe) const { return floorMod(pe - 1, pes_); }

  // Phases: the barriers between levels. Back to front: phase p merges level L-1-p into L-2-p.
  // Front to back: phases 0 .. L-2 split level p into p+1; then L-1 more merge level L-1-q into
  // L-2-q (q = p - (L-1)) down to the baseplane.
  struct Phase {
    int from = 0, to = 0;
    bool split = false;
  };
  int phaseCount() const;
  Phase phase(int p) const;
  // The phase that ends a level after its samples, or -1 when the level is the last processed.
  int phaseAfterLevel(int level) const;

 private:
  const Program& p_;
  int pes_;
  static constexpr int kOwnerMargin = 64;
  std::vector<int32_t> columnGroup_;  // [u]: u / P for u in [0, nu)
  std::vector<int16_t> ownerOf_;      // [d + kOwnerMargin]: d mod P, for d in [-margin, nu + nv + ns + margin)
  uint64_t compositeAddresses_ = 1;
  std::vector<int> phaseTarget_;  // per phase: the level its accumulators sum
  uint64_t accSetsPerBank_ = 1, accWays_ = 1;
  int accSetBits_ = 0, accBusiestPe_ = 0;
  void chooseAccumulatorGeometry();
  // One bit per voxel of the slice frame, indexed by slice s (not processing order).
  struct VoxelBits {
    int nu = 0, nv = 0;
    std::vector<uint64_t> words;
    void reset(int u, int v, int s) {
      nu = u;
      nv = v;
      words.assign((size_t(u) * size_t(v) * size_t(s) + 63) / 64, 0);
    }
    size_t index(int s, int u, int v) const { return (size_t(s) * size_t(nv) + size_t(v)) * size_t(nu) + size_t(u); }
    bool test(int s, int u, int v) const {
      const size_t i = index(s, u, v);
      return (words[i >> 6] >> (i & 63)) & 1;
    }
    void set(int s, int u, int v) {
      const size_t i = index(s, u, v);
      words[i >> 6] |= uint64_t(1) << (i & 63);
    }
  };
  void deriveLeaping();
  std::vector<int32_t> ordinal_;  // [t]: sliceOrdinal, t = 0 .. ns
  std::vector<uint8_t> clear_;    // per leap block: transparent (empty: no leaping)
  int64_t transparentBlocks_ = 0;
  VoxelBits records_, densities_;                                   // recordNeeded, densityNeeded
  std::vector<std::vector<int32_t>> first_;                         // per level, lattice-indexed: firstSampleIndex
  mutable std::vector<std::vector<std::vector<RayRef>>> anchored_;  // [level][pe], lazily
  mutable std::unique_ptr<std::once_flag[]> anchoredOnce_;          // per level: PEs on threads share it
};

}  // namespace ercube::rtl
