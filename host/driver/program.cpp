#include "host/driver/program.h"

#include <algorithm>
#include <cmath>

#include "host/frame/leap.h"

namespace ercube {

rtl::Program arrayProgram(const Frame& f) {
  rtl::Program p;
  const SliceFrame& fr = f.geometry.frame;
  p.nu = fr.dims.x;
  p.nv = fr.dims.y;
  p.ns = fr.dims.z;
  p.flip_s = fr.flip_s;
  p.axis = fr.axis;
  p.volume_size = {f.volume->size.x, f.volume->size.y, f.volume->size.z};
  const bool b2f = !isFrontToBack(f.plan.method);
  p.order = b2f ? rtl::Order::BackToFront : rtl::Order::FrontToBack;
  p.slice_has_samples.assign(size_t(p.ns), false);
  for (const Level& l : f.plan.levels) {
    rtl::LevelRegs lr{l.m_lo, l.m_hi, l.n_lo, l.n_hi, {}};
    for (const SliceSetup& s : l.slices) {
      lr.slices.push_back({s.slice, s.origin_u, s.origin_v, s.step, s.m_lo, s.m_hi, s.n_lo, s.n_hi});
      if (s.samples() > 0) p.slice_has_samples[size_t(s.slice)] = true;
    }
    // The host's plan lists slices rear to front; front to back reverses them.
    if (!b2f) std::reverse(lr.slices.begin(), lr.slices.end());
    p.levels.push_back(std::move(lr));
  }
  p.datapath = f.datapath;
  // One classification LUT: per sample (post) or per segment (pre-integrated).
  if (f.datapath.preint_bits > 0)
    p.preintegrated = f.preintegrated.rgba;
  else
    p.classification = f.classification.rgba;
  p.shading = f.shading.entries;
  p.opaque_code =
      f.early_termination > 0 ? std::llround(f.early_termination * num::unormMax(f.datapath.buffer_bits)) : 0;
  // Space leaping: the host's min-max table, loaded into every PE with the LUTs (the PEs derive
  // the blocks' transparency from it themselves, rtl::Control::leapt).
  if (f.leap_block > 0) {
    const LeapTable t = buildLeapTable(SliceView(*f.volume, fr), f.leap_block, f.classification);
    p.leap.block = t.block;
    p.leap.blocks = {t.blocks.x, t.blocks.y, t.blocks.z};
    p.leap.lo = t.lo;
    p.leap.hi = t.hi;
  }
  return p;
}

}  // namespace ercube
