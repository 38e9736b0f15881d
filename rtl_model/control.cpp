#include "rtl_model/control.h"

#include <algorithm>
#include <stdexcept>

namespace ercube::rtl {

int Control::nextSample(int level, int index, int m, int n) const {
  const auto& slices = p_.levels[level].slices;
  for (int j = index + 1; j < int(slices.size()); ++j)
    if (takes(level, j, m, n)) return j;
  return -1;
}

// The blocks' transparency from the table and the classification LUT, then the voxels whose
// record or density some block that is not transparent may read (recordNeeded, densityNeeded).
void Control::deriveLeaping() {
  const LeapRegs& t = p_.leap;
  if (t.block <= 0) return;
  if (p_.datapath.preint_bits > 0 || t.lo.size() != size_t(t.count()) || t.hi.size() != size_t(t.count()) ||
      t.blocks[0] < p_.nu / t.block + 1 || t.blocks[1] < p_.nv / t.block + 1 ||
      t.blocks[2] < (p_.ns + t.block - 1) / t.block)
    throw std::invalid_argument("leap table does not fit the frame (or the frame is pre-integrated)");
  std::vector<int64_t> opaqueBelow(p_.classification.size() + 1, 0);
  for (size_t i = 0; i < p_.classification.size(); ++i)
    opaqueBelow[i + 1] = opaqueBelow[i] + (p_.classification[i][3] != 0);
  clear_.assign(size_t(t.count()), 0);
  for (size_t b = 0; b < clear_.size(); ++b) {
    const size_t lo = std::min<size_t>(t.lo[b], p_.classification.size()),
                 hi = std::min<size_t>(t.hi[b], p_.classification.size() - 1);
    clear_[b] = lo > hi || opaqueBelow[hi + 1] == opaqueBelow[lo];
    transparentBlocks_ += clear_[b];
  }
  // A record (u, v) of slice s is read by the footprints starting at columns u - 1 and u, rows
  // v - 1 and v: blocks u / B or (u + 1) / B along u, and likewise along v.
  const int B = t.block;
  records_.reset(p_.nu, p_.nv, p_.ns);
  densities_.reset(p_.nu, p_.nv, p_.ns);
  for (int s = 0; s < p_.ns; ++s) {
    if (!p_.slice_has_samples[size_t(s)]) continue;
    const int64_t sBase = int64_t(s / B) * t.blocks[1];
    for (int v = 0; v < p_.nv; ++v)
      for (int u = 0; u < p_.nu; ++u) {
        bool needed = false;
        for (int bv = v / B; bv <= (v + 1) / B && !needed; ++bv)
          for (int bu = u / B; bu <= (u + 1) / B && !needed; ++bu)
            needed = !clear_[size_t((sBase + bv) * t.blocks[0] + bu)];
        if (needed) records_.set(s, u, v);
      }
  }
  // A density is read by its own record's gradient and by its six neighbours'.
  const auto rec = [&](int s, int u, int v) {
    return s >= 0 && s < p_.ns && u >= 0 && u < p_.nu && v >= 0 && v < p_.nv && records_.test(s, u, v);
  };
  for (int s = 0; s < p_.ns; ++s)
    for (int v = 0; v < p_.nv; ++v)
      for (int u = 0; u < p_.nu; ++u) {
        if (rec(s, u, v) || rec(s, u - 1, v) || rec(s, u + 1, v) || rec(s, u, v - 1) || rec(s, u, v + 1) ||
            rec(s - 1, u, v) || rec(s + 1, u, v))
          densities_.set(s, u, v);
      }
}

Control::Control(const Program& program, int pes) : p_(program), pes_(pes) {
  ownerOf_.resize(size_t(int64_t(p_.nu) + p_.nv + p_.ns + 2 * kOwnerMargin));
  columnGroup_.resize(size_t(p_.nu));
  for (size_t u = 0; u < columnGroup_.size(); ++u) columnGroup_[u] = int32_t(u) / pes_;
  for (size_t i = 0; i < ownerOf_.size(); ++i) ownerOf_[i] = int16_t(floorMod(int64_t(i) - kOwnerMargin, pes_));
  ordinal_.assign(size_t(p_.ns) + 1, 0);
  for (int t = 0; t < p_.ns; ++t) ordinal_[size_t(t) + 1] = ordinal_[size_t(t)] + (sliceNeeded(t) ? 1 : 0);
  deriveLeaping();
  // First sample of every ray of every level: one pass over the slices' windows.
  for (const LevelRegs& l : p_.levels) {
    const int64_t w = std::max(0, l.m_hi - l.m_lo + 1), h = std::max(0, l.n_hi - l.n_lo + 1);
    std::vector<int32_t> first(size_t(w * h), -1);
    for (int j = int(l.slices.size()) - 1; j >= 0; --j) {
      const SliceRegs& s = l.slices[size_t(j)];
      for (int n = std::max(s.n_lo, l.n_lo); n <= std::min(s.n_hi, l.n_hi); ++n)
        for (int m = std::max(s.m_lo, l.m_lo); m <= std::min(s.m_hi, l.m_hi); ++m)
          if (!leapt(s, m, n)) first[size_t(n - l.n_lo) * size_t(w) + size_t(m - l.m_lo)] = j;
    }
    first_.push_back(std::move(first));
  }
  anchored_.resize(p_.levels.size());
  anchoredOnce_ = std::make_unique<std::once_flag[]>(p_.levels.size());
  const auto latticeSize = [](const LevelRegs& l) {
    return l.m_hi < l.m_lo || l.n_hi < l.n_lo ? uint64_t(0)
                                              : uint64_t(l.m_hi - l.m_lo + 1) * uint64_t(l.n_hi - l.n_lo + 1);
  };
  for (const LevelRegs& l : p_.levels) compositeAddresses_ = std::max(compositeAddresses_, latticeSize(l));
  for (int ph = 0; ph < phaseCount(); ++ph) phaseTarget_.push_back(phase(ph).to);
  chooseAccumulatorGeometry();
}

// Tries every power-of-two number of sets from 1 to twice the largest target level's rays per
// PE, counting per PE and set the rays of each phase anchored there (the fullest set gives the
// ways), and keeps the fewest entries within kMaxAccumulatorWays ways (or, if no number of sets
// gets there, the fewest ways).
void Control::chooseAccumulatorGeometry() {
  if (phaseTarget_.empty()) return;
  std::vector<std::vector<int32_t>> anchors;  // per phase, in lattice-address order
  uint64_t perPe = 1;
  for (int level : phaseTarget_) {
    const LevelRegs& l = p_.levels[size_t(level)];
    std::vector<int32_t> a;
    for (int m = l.m_lo; m <= l.m_hi; ++m)
      for (int n = l.n_lo; n <= l.n_hi; ++n) a.push_back(int32_t(anchorPe(level, m, n)));
    perPe = std::max(perPe, (uint64_t(a.size()) + uint64_t(pes_) - 1) / uint64_t(pes_));
    anchors.push_back(std::move(a));
  }
  bool found = false;
  std::vector<uint32_t> count;
  for (int bits = 0; (uint64_t(1) << bits) <= 2 * perPe; ++bits) {
    const uint64_t sets = uint64_t(1) << bits;
    uint64_t ways = 1;
    int busiest = 0;
    for (const std::vector<int32_t>& a : anchors) {
      count.assign(size_t(pes_) * size_t(sets), 0);
      for (size_t addr = 0; addr < a.size(); ++addr) {
        const uint32_t c = ++count[size_t(a[addr]) * size_t(sets) + size_t(hashedSet(addr, bits))];
        if (c > ways) {
          ways = c;
          busiest = a[addr];
        }
      }
    }
    const bool fits = ways <= kMaxAccumulatorWays;
    const bool better = !found ||
                        (fits && (accWays_ > kMaxAccumulatorWays || sets * ways < accSetsPerBank_ * accWays_)) ||
                        (!fits && accWays_ > kMaxAccumulatorWays && ways < accWays_);
    if (better) {
      found = true;
      accSetBits_ = bits;
      accSetsPerBank_ = sets;
      accWays_ = ways;
      accBusiestPe_ = busiest;
    }
  }
}

bool Control::firstSample(int level, int index, int m, int n) const {
  const int first = firstSampleIndex(level, m, n);
  return first < 0 || first >= index;
}

const std::vector<Control::RayRef>& Control::anchoredRays(int level, int pe) const {
  auto& perPe = anchored_[size_t(level)];
  std::call_once(anchoredOnce_[size_t(level)], [&] {
    perPe.resize(size_t(pes_));
    const LevelRegs& l = p_.levels[size_t(level)];
    for (int n = l.n_lo; n <= l.n_hi; ++n)
      for (int m = l.m_lo; m <= l.m_hi; ++m) {
        const bool sampled = firstSampleIndex(level, m, n) >= 0;
        perPe[size_t(anchorPe(level, m, n))].push_back({m, n, sampled});
      }
  });
  return perPe[size_t(pe)];
}

int Control::holdingPe(int level, int m, int n) const {
  const auto& slices = p_.levels[level].slices;
  if (slices.empty()) return floorMod(int64_t(m) + n, pes_);
  // The level's frontmost slice.
  const SliceRegs* front = &slices.front();
  for (const auto& s : slices)
    if (s.slice < front->slice) front = &s;
  return samplePe(*front, m, n);
}

int Control::anchorPe(int level, int m, int n) const {
  const int first = firstSampleIndex(level, m, n);
  return first >= 0 ? samplePe(p_.levels[level].slices[first], m, n) : holdingPe(level, m, n);
}

int Control::phaseCount() const {
  const int L = p_.levelCount();
  return p_.backToFront() ? L - 1 : 2 * (L - 1);
}

Control::Phase Control::phase(int p) const {
  const int L = p_.levelCount();
  if (p_.backToFront()) return {L - 1 - p, L - 2 - p, false};
  if (p < L - 1) return {p, p + 1, true};
  const int q = p - (L - 1);
  return {L - 1 - q, L - 2 - q, false};
}

int Control::phaseAfterLevel(int level) const {
  const int L = p_.levelCount();
  if (L == 1) return -1;
  if (p_.backToFront()) return level == 0 ? -1 : L - 1 - level;
  return level;  // split phase `level`, or for the last level the first merge-down phase L-1
}

}  // namespace ercube::rtl
