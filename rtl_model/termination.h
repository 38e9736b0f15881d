#pragma once
// Early ray termination in the array (front to back, `render.early_termination`): a PE's table
// of the rays it knows to be opaque, two bits a ray of every level (docs/architecture.md, "Early
// termination in the array").
//
// An opaque ray's entry still travels its route, from the PE of one sample to the PE of the next,
// and is retired after its last sample where it always was. What termination saves is the
// samples: when an opaque entry arrives, Composite sets the ray's bit, and Interp, seeing it,
// does not issue the ray's later samples there. It passes each over instead: a pass-over (the
// sample's coordinates, no payload) goes straight to Composite, which moves the entry on as if the
// sample had been composited (it would not have changed an opaque ray): no interpolation, no LUT
// reads, no compositing. A pass-over takes the entry ahead of the samples in the pipeline, so it
// must not overtake a sample of the same ray still there (the entry would leave before that
// sample took it): each ray has a count of its samples issued here and not yet composited, and
// Interp passes a sample over only when it is zero. The bits are never cleared within a frame (a
// ray's address is distinct in every level).
#include <cstdint>
#include <vector>

#include "rtl_model/control.h"
#include "sim/kernel.h"

namespace ercube::rtl {

// Rays of a level's lattice, and of every level of a frame.
inline uint64_t latticeRays(const LevelRegs& l) {
  return l.m_hi < l.m_lo || l.n_hi < l.n_lo ? 0 : uint64_t(l.m_hi - l.m_lo + 1) * uint64_t(l.n_hi - l.n_lo + 1);
}
inline uint64_t terminationTableRays(const Program& p) {
  uint64_t rays = 0;
  for (const LevelRegs& l : p.levels) rays += latticeRays(l);
  return rays;
}
// Bits a ray's count of samples in the pipeline needs: up to three channels of fifo_depth
// words between Interp and Composite, plus one in each stage's output register.
inline unsigned terminationCountBits(unsigned fifoDepth) {
  unsigned bits = 1;
  while ((uint64_t(1) << bits) <= uint64_t(3) * fifoDepth + 3) ++bits;
  return bits;
}
// Bytes of the table in each PE: a ray's opaque bit and its count.
inline uint64_t terminationTableBytes(const Program& p, unsigned fifoDepth) {
  return (terminationTableRays(p) * (1 + terminationCountBits(fifoDepth)) + 7) / 8;
}

// A sample Interp passed over, to the compositing stage.
struct PassOver {
  int level = 0, index = 0;  // as in SampleToken
  int m = 0, n = 0;
};

class TerminationMarks {
 public:
  explicit TerminationMarks(const Control& control) : control_(control) {
    for (const LevelRegs& l : control.program().levels) {
      const uint64_t rays = latticeRays(l);
      opaque_.emplace_back((rays + 63) / 64, 0);
      pending_.emplace_back(rays, 0);
    }
  }

  // Composite's write, as an opaque entry arrives.
  void setOpaque(int level, int m, int n, sim::Cycle now) {
    if (!holds(level, m, n)) return;
    const uint64_t a = control_.compositeAddress(level, m, n);
    auto& w = opaque_[size_t(level)][a >> 6];
    if ((w >> (a & 63)) & 1) return;
    w |= uint64_t(1) << (a & 63);
    note(level, a, now);
  }
  // Interp issues a sample of the ray; Composite composites one.
  void issued(int level, int m, int n) {
    if (!holds(level, m, n)) return;
    uint8_t& c = pending_[size_t(level)][control_.compositeAddress(level, m, n)];
    if (c == UINT8_MAX) throw sim::ModelError("termination table: a ray's count of samples in the pipeline overflows");
    ++c;
  }
  void composited(int level, int m, int n, sim::Cycle now) {
    if (!holds(level, m, n)) return;
    const uint64_t a = control_.compositeAddress(level, m, n);
    --pending_[size_t(level)][a];
    note(level, a, now);
  }
  // Interp's question in cycle `now`: is the ray opaque, with none of its samples in the
  // pipeline here? What Composite wrote in this same cycle is not seen yet (a register between
  // the stages), so nothing depends on the order the two are evaluated in.
  bool passable(int level, int m, int n, sim::Cycle now) const {
    if (!holds(level, m, n)) return false;  // a ray outside the level's lattice has no bits
    const uint64_t a = control_.compositeAddress(level, m, n);
    if (!((opaque_[size_t(level)][a >> 6] >> (a & 63)) & 1) || pending_[size_t(level)][a] != 0) return false;
    if (now != noteCycle_) return true;
    for (const Written& w : written_)  // set opaque, or composited its last pending sample, just now
      if (w.level == level && w.address == a) return false;
    return true;
  }

 private:
  struct Written {
    int level;
    uint64_t address;
  };
  bool holds(int level, int m, int n) const { return control_.program().levels[size_t(level)].holds(m, n); }
  void note(int level, uint64_t a, sim::Cycle now) {
    if (now != noteCycle_) {
      noteCycle_ = now;
      written_.clear();
    }
    written_.push_back({level, a});
  }
  const Control& control_;
  std::vector<std::vector<uint64_t>> opaque_;  // per level, by compositing-buffer address
  std::vector<std::vector<uint8_t>> pending_;  // the same: samples issued and not yet composited
  sim::Cycle noteCycle_ = sim::kNever;
  std::vector<Written> written_;  // what Composite wrote in noteCycle_
};

}  // namespace ercube::rtl
