#include "host/sim_setup.h"

#include <algorithm>
#include <cmath>
#include <sstream>
#include <string>
#include <vector>

#include <fmt/format.h>

#include "host/error.h"

namespace ercube {

rtl::Program arrayProgram(const FrameSetup& f) {
  rtl::Program p;
  const SliceFrame& fr = f.geometry.frame;
  p.nu = fr.dims.x;
  p.nv = fr.dims.y;
  p.ns = fr.dims.z;
  p.flip_s = fr.flip_s;
  p.axis = fr.axis;
  p.volume_size = {f.volume->size.x, f.volume->size.y, f.volume->size.z};
  const bool b2f = f.plan.method != Method::ErFrontToBack;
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
  p.classification = f.classification.rgba;
  p.shading = f.shading.entries;
  p.opaque_code = f.early_termination > 0 ? std::llround(f.early_termination * num::unormMax(f.datapath.buffer_bits)) : 0;
  return p;
}

namespace {
struct ArchKey {
  const char* name;
  unsigned rtl::ArchParams::*field;
  unsigned lo, hi;
};
}  // namespace

rtl::ArchParams archParams(const Scene& scene) {
  rtl::ArchParams a;
  const std::string& src = scene.source;
  const ArchKey scalars[] = {
      {"memory_latency", &rtl::ArchParams::memory_latency, 1, 1000},
      {"memory_bandwidth", &rtl::ArchParams::memory_bandwidth, 1, 16},
      {"link_latency", &rtl::ArchParams::link_latency, 1, 1000},
      {"link_width", &rtl::ArchParams::link_width, 1, 64},
      {"fifo_depth", &rtl::ArchParams::fifo_depth, 2, 4096},
      {"slice_lead", &rtl::ArchParams::slice_lead, 1, 8},
  };
  struct StageKey { const char* name; rtl::StageParams rtl::ArchParams::*field; };
  const StageKey stages[] = {{"gradient", &rtl::ArchParams::gradient}, {"interp", &rtl::ArchParams::interp},
                             {"classify", &rtl::ArchParams::classify}, {"shade", &rtl::ArchParams::shade},
                             {"composite", &rtl::ArchParams::composite}, {"merge", &rtl::ArchParams::merge}};
  auto number = [&](const std::string& key, const toml::node& n, int64_t lo, int64_t hi) {
    if (!n.is_integer() || *n.value<int64_t>() < lo || *n.value<int64_t>() > hi) {
      std::ostringstream got;
      if (n.is_table()) got << "a table";
      else n.visit([&](auto&& v) { got << v; });
      throw Error(fmt::format("{}: arch.{}: expected an integer in [{}, {}], got {}", src, key, lo, hi, got.str()));
    }
    return *n.value<int64_t>();
  };
  for (auto&& [k, v] : scene.arch) {
    const std::string key(k.str());
    if (key == "pes") { a.pes = int(number(key, v, 1, 1024)); continue; }
    bool known = false;
    for (const auto& s : scalars)
      if (key == s.name) { a.*s.field = unsigned(number(key, v, s.lo, s.hi)); known = true; }
    for (const auto& st : stages)
      if (key == st.name) {
        const auto* t = v.as_table();
        if (!t) throw Error(fmt::format("{}: arch.{}: expected a table with latency and throughput", src, key));
        for (auto&& [sk, sv] : *t) {
          const std::string sub(sk.str());
          if (sub == "latency") (a.*st.field).latency = unsigned(number(key + ".latency", sv, 1, 1000));
          else if (sub == "throughput") (a.*st.field).throughput = unsigned(number(key + ".throughput", sv, 1, 16));
          else
            throw Error(fmt::format("{}: arch.{}.{}: unknown key{} (known: latency, throughput)", src, key, sub,
                                    didYouMean(sub, {"latency", "throughput"}, "arch." + key + ".")));
        }
        known = true;
      }
    if (!known) {
      std::vector<std::string> names = {"pes"};
      for (const auto& sc : scalars) names.emplace_back(sc.name);
      for (const auto& st : stages) names.emplace_back(st.name);
      throw Error(fmt::format("{}: arch.{}: unknown key{} (known: pes, memory_latency, memory_bandwidth, link_latency, "
                              "link_width, fifo_depth, slice_lead, gradient, interp, classify, shade, composite, merge)",
                              src, key, didYouMean(key, names, "arch.")));
    }
  }
  return a;
}

}  // namespace ercube
