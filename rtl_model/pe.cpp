#include "rtl_model/pe.h"

namespace ercube::rtl {

template <class T>
sim::Channel<T>& ProcessingElement::channel(const std::string& name, sim::Out<T>& from, sim::In<T>& to,
                                            unsigned latency, unsigned width, size_t capacity) {
  auto ch = std::make_shared<sim::Channel<T>>(*this, name, latency, width, capacity);
  ch->connect(from, to);
  auto& ref = *ch;
  channels_.push_back(std::move(ch));
  return ref;
}

ProcessingElement::ProcessingElement(sim::Module& array, int i, const Control& control, const ArchParams& a)
    : sim::Module(array, sim::indexed("pe", size_t(i))), index(i),
      marks(control.terminates() ? std::make_unique<TerminationMarks>(control) : nullptr),
      memory(*this, "memory", {a.memory_bandwidth}),
      fetch(*this, "fetch", control, i, {a.memory_bandwidth, a.slice_lead}),
      gradient(*this, "gradient", control, i, {a.gradient.throughput, a.slice_lead, a.entries.voxel_fifo}),
      interp(*this, "interp", control, i, {a.interp.throughput, a.slice_lead}),
      composite(*this, "composite", control, i,
                {a.composite.throughput, a.outbox_depth, a.buffer_ports, a.entries.composite_buffer}),
      merge(*this, "merge", control, i, {a.merge.throughput, a.outbox_depth, a.buffer_ports, a.entries.accumulators}),
      link(*this, "link", control, i, {a.link_width, a.link_word_bits, a.link_queue_depth}),
      readout(*this, "readout", !control.program().backToFront() && control.program().levelCount() > 1 ? 2 : 1,
              {a.buffer_ports, a.entries.readout}) {
  const unsigned depth = a.fifo_depth;
  // Memory pipeline: requests take memory_latency cycles; reads fan out to gradient and link.
  channel("mem_request", fetch.request, memory.request, a.memory_latency, a.memory_bandwidth,
          size_t(a.memory_latency + 1) * a.memory_bandwidth);
  channel("mem_to_gradient", memory.to_gradient, gradient.own, 1, a.memory_bandwidth, depth);
  channel("mem_to_link", memory.to_link, link.from_memory, 1, a.memory_bandwidth, depth);
  channel("gradient_to_interp", gradient.to_interp, interp.own, a.gradient.latency, a.gradient.throughput, depth);
  channel("gradient_to_link", gradient.to_link, link.from_gradient, a.gradient.latency, a.gradient.throughput, depth);
  channel("link_to_gradient", link.to_gradient, gradient.neighbours, 1, 2 * a.link_width, 4 * depth);
  channel("link_to_interp", link.to_interp, interp.neighbours, 1, 2 * a.link_width, 4 * depth);
  channel("interp_to_composite", interp.passed_out, composite.passed, 1, 1, depth);
  // interp_to_classify, classify_to_shade and shade_to_composite: the thread group's lanes
  // (sample_stages.h).
  channel("composite_loop", composite.loop_out, composite.loop_in, a.composite.latency, a.composite.throughput, depth);
  channel("composite_to_link", composite.to_link, link.from_composite, 1, 2, depth);
  channel("composite_to_merge", composite.to_merge, merge.from_composite, 1, 4, depth);
  channel("composite_to_readout", composite.to_readout, readout.from_composite, 1, 4, depth);
  channel("link_to_composite", link.to_composite, composite.rays, 1, 2 * a.link_width, 4 * depth);
  channel("link_to_merge", link.to_merge, merge.from_link, 1, 2 * a.link_width, 4 * depth);
  channel("merge_to_composite", merge.to_composite, composite.deposits, a.merge.latency, a.merge.throughput, depth);
  channel("merge_to_link", merge.to_link, link.from_merge, 1, 2, depth);
  channel("merge_to_readout", merge.to_readout, readout.from_merge, 1, 4, depth);
  // Stage-to-stage progress registers bound the slice and record buffers.
  fetch.gradient_slice = &gradient.slice;
  gradient.slice.watch(fetch);
  gradient.interp_slice = &interp.slice;
  interp.slice.watch(gradient);
  interp.marks = composite.marks = marks.get();
}

std::vector<FillProbe> ProcessingElement::fillProbes() const {
  std::vector<FillProbe> out;
  gradient.fillProbes(out);
  interp.fillProbes(out);
  composite.fillProbes(out);
  merge.fillProbes(out);
  link.fillProbes(out);
  readout.fillProbes(out);
  for (const auto& ch : channels_) {
    const sim::detail::ChannelBase* c = ch.get();
    out.push_back({c->path(), [c] { return uint64_t(c->occupancy()); }});
  }
  return out;
}

std::vector<sim::Module*> ProcessingElement::stages() {
  return {&memory, &fetch, &gradient, &interp, &composite, &merge, &link, &readout};
}

}  // namespace ercube::rtl
