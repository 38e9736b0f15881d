#include "rtl_model/lut_stages.h"

#include "rtl_model/numerics.h"

namespace ercube::rtl {

void ClassifyLut::operator()(SampleToken& s) const {
  const num::Datapath& dp = program_->datapath;
  if (dp.preint_bits > 0) {  // the segment is classified where the ray is (Composite)
    s.preint_index = int32_t(num::preintIndex(s.density, dp.voxel_bits, dp.preint_bits));
    return;
  }
  const auto& e = program_->classification[size_t(s.density)];
  for (int k = 0; k < 4; ++k) s.rgba[k] = e[k];
}

ShadeLut::ShadeLut(const Program& program)
    : program_(&program), byC_(num::unormMax(program.datapath.color_bits)),
      byCA_(num::unormMax(program.datapath.color_bits) * num::unormMax(program.datapath.alpha_bits)),
      byA_(num::unormMax(program.datapath.alpha_bits)) {}

void ShadeLut::operator()(SampleToken& s) const {
  const num::Datapath& dp = program_->datapath;
  const int64_t mb = num::unormMax(dp.buffer_bits), mc = num::unormMax(dp.color_bits);
  const auto& lut =
      program_->shading[size_t(num::shadingIndex(s.gradient[0], s.gradient[1], s.gradient[2], dp.normal_bits))];
  if (dp.preint_bits > 0) {  // lit in the compositing stage, once the segment's entry is known
    s.shade = {lut[0], lut[1]};
    return;
  }
  const int64_t a = s.rgba[num::kAlpha];
  for (int k = 0; k < 3; ++k) {
    const int64_t lit = num::clampTo(num::scaleRound(s.rgba[k], lut[0], byC_) + lut[1], 0, mc);
    s.colour[k] = int32_t(num::scaleRound(lit, a * mb, byCA_));
    s.rgba[k] = int32_t(lit);  // what Composite completes a ray with if this sample terminates it
  }
  s.colour[num::kAlpha] = int32_t(num::scaleRound(a, mb, byA_));
}

}  // namespace ercube::rtl
