#include "rtl_model/sample_stages.h"

namespace ercube::rtl {

namespace {
// "<pe path>.<suffix>" for every PE of the group.
std::vector<std::string> perPe(const std::vector<ProcessingElement*>& pes, const std::string& suffix) {
  std::vector<std::string> paths;
  for (const ProcessingElement* pe : pes) paths.push_back(pe->path() + "." + suffix);
  return paths;
}
}  // namespace

SampleStages::SampleStages(sim::Module& parent, int group, const std::vector<ProcessingElement*>& pes,
                           const Program& program, const ArchParams& a)
    : first_(pes.front()->index) {
  sim::Simulator& sim = parent.simulator();
  const size_t depth = a.fifo_depth;
  toClassify_ = std::make_unique<sim::Lane<SampleToken>>(sim, perPe(pes, "interp_to_classify"), a.interp.latency,
                                                         a.interp.throughput, depth);
  toShade_ = std::make_unique<sim::Lane<SampleToken>>(sim, perPe(pes, "classify_to_shade"), a.classify.latency,
                                                      a.classify.throughput, depth);
  toComposite_ = std::make_unique<sim::Lane<SampleToken>>(sim, perPe(pes, "shade_to_composite"), a.shade.latency,
                                                          a.shade.throughput, depth);
  // "array.classify[g]" and "array.shade[g]": no hierarchy node of their own, which would add an
  // evaluation (its first and last) to the kernel's count.
  classify_ = std::make_unique<ClassifyStages>(parent, sim::indexed("classify", size_t(group)), perPe(pes, "classify"),
                                               ClassifyLut(program), a.classify.throughput);
  shade_ = std::make_unique<ShadeStages>(parent, sim::indexed("shade", size_t(group)), perPe(pes, "shade"),
                                         ShadeLut(program), a.shade.throughput);
  classify_->connect(*toClassify_, *toShade_);
  shade_->connect(*toShade_, *toComposite_);
  for (size_t k = 0; k < pes.size(); ++k) {
    ProcessingElement& pe = *pes[k];
    const auto i = sim::KindBase::Index(k);
    toClassify_->connect(k, pe.interp, {*classify_, i});
    toShade_->connect(k, {*classify_, i}, {*shade_, i});
    toComposite_->connect(k, {*shade_, i}, pe.composite);
    pe.interp.out = {*toClassify_, k};
    pe.composite.samples = {*toComposite_, k};
  }
}

std::vector<SampleStages::Instance> SampleStages::instances() const {
  std::vector<Instance> out;
  for (sim::KindBase::Index i = 0; i < classify_->size(); ++i) {
    out.push_back({classify_.get(), i});
    out.push_back({shade_.get(), i});
  }
  return out;
}

void SampleStages::fillProbes(std::vector<FillProbe>& out) const {
  for (const sim::Lane<SampleToken>* lane : {toClassify_.get(), toShade_.get(), toComposite_.get()})
    for (size_t k = 0; k < lane->size(); ++k)
      out.push_back({lane->path(k), [lane, k] { return uint64_t(lane->occupancy(k)); }});
}

}  // namespace ercube::rtl
