#include "host/scene/arch.h"

#include <algorithm>
#include <cmath>
#include <sstream>
#include <string>
#include <vector>

#include <fmt/format.h>

#include "host/util/error.h"

namespace ercube {

// Every [arch] key, declared once: name, default (from rtl::ArchParams), range, unit and a line
// of documentation. archParams parses and checks against it, its errors list it, and
// `ercube info --arch` prints it (docs/scene-format.md is generated from that output).
const std::vector<ArchKey>& archKeys() {
  using A = rtl::ArchParams;
  static const std::vector<ArchKey> keys = {
      {"pes", "", 1, 1024, "PEs", "P, the PEs of the ring (ercube sim --pes overrides)",
       [](A& a, uint64_t v) { a.pes = int(v); }, [](const A& a) { return uint64_t(a.pes); }},
      {"memory_latency", "", 1, 1000, "cycles", "from a voxel request to its data",
       [](A& a, uint64_t v) { a.memory_latency = unsigned(v); }, [](const A& a) { return uint64_t(a.memory_latency); }},
      {"memory_bandwidth", "", 1, 16, "voxels/cycle", "voxel reads per cycle per memory module",
       [](A& a, uint64_t v) { a.memory_bandwidth = unsigned(v); },
       [](const A& a) { return uint64_t(a.memory_bandwidth); }},
      {"link_latency", "", 1, 1000, "cycles", "from a message's last word to its arrival at the neighbour",
       [](A& a, uint64_t v) { a.link_latency = unsigned(v); }, [](const A& a) { return uint64_t(a.link_latency); }},
      {"link_width", "", 1, 64, "words/cycle", "words per cycle per link direction",
       [](A& a, uint64_t v) { a.link_width = unsigned(v); }, [](const A& a) { return uint64_t(a.link_width); }},
      {"link_word_bits", "", 8, 256, "bits", "bits per link word",
       [](A& a, uint64_t v) { a.link_word_bits = unsigned(v); }, [](const A& a) { return uint64_t(a.link_word_bits); }},
      {"fifo_depth", "", 2, 4096, "entries", "stage-to-stage channels inside a PE",
       [](A& a, uint64_t v) { a.fifo_depth = unsigned(v); }, [](const A& a) { return uint64_t(a.fifo_depth); }},
      {"outbox_depth", "", 1, 4096, "entries", "each output queue of Composite and Merge",
       [](A& a, uint64_t v) { a.outbox_depth = unsigned(v); }, [](const A& a) { return uint64_t(a.outbox_depth); }},
      {"link_queue_depth", "", 1, 4096, "messages", "messages waiting for each link direction",
       [](A& a, uint64_t v) { a.link_queue_depth = unsigned(v); },
       [](const A& a) { return uint64_t(a.link_queue_depth); }},
      {"buffer_ports", "", 1, 16, "accesses/cycle",
       "read and write ports of the compositing buffer, accumulators and readout",
       [](A& a, uint64_t v) { a.buffer_ports = unsigned(v); }, [](const A& a) { return uint64_t(a.buffer_ports); }},
      {"host_words_per_cycle", "", 1, 1024, "16-bit words/cycle",
       "host interface: volume, tables and registers in, baseplane out",
       [](A& a, uint64_t v) { a.host_words_per_cycle = unsigned(v); },
       [](const A& a) { return uint64_t(a.host_words_per_cycle); }},
      {"slice_lead", "", 1, 8, "slices", "how far Fetch runs ahead of Gradient, and Gradient ahead of Interp",
       [](A& a, uint64_t v) { a.slice_lead = unsigned(v); }, [](const A& a) { return uint64_t(a.slice_lead); }},
      {"leap_block", "", 1, 64, "voxels", "edge of the min-max blocks of render.space_leaping (both models leap)",
       [](A& a, uint64_t v) { a.leap_block = unsigned(v); }, [](const A& a) { return uint64_t(a.leap_block); }},
      {"voxel_fifo_entries", "auto", 1, uint64_t(1) << 32, "entries", "Gradient's own-voxel FIFO, or \"auto\"",
       [](A& a, uint64_t v) { a.entries.voxel_fifo = v; }, [](const A& a) { return a.entries.voxel_fifo; }},
      {"composite_buffer_entries", "auto", 1, uint64_t(1) << 32, "entries",
       "Composite's compositing buffer, or \"auto\"", [](A& a, uint64_t v) { a.entries.composite_buffer = v; },
       [](const A& a) { return a.entries.composite_buffer; }},
      {"accumulators_entries", "auto", 1, uint64_t(1) << 32, "entries", "Merge's accumulators, or \"auto\"",
       [](A& a, uint64_t v) { a.entries.accumulators = v; }, [](const A& a) { return a.entries.accumulators; }},
      {"readout_entries", "auto", 1, uint64_t(1) << 32, "entries", "Readout's baseplane buffer, or \"auto\"",
       [](A& a, uint64_t v) { a.entries.readout = v; }, [](const A& a) { return a.entries.readout; }},
  };
  return keys;
}

namespace {
struct StageKey {
  const char* name;
  rtl::StageParams rtl::ArchParams::*field;
};
const StageKey kStages[] = {{"gradient", &rtl::ArchParams::gradient},   {"interp", &rtl::ArchParams::interp},
                            {"classify", &rtl::ArchParams::classify},   {"shade", &rtl::ArchParams::shade},
                            {"composite", &rtl::ArchParams::composite}, {"merge", &rtl::ArchParams::merge}};
}  // namespace

rtl::ArchParams archParams(const Scene& scene) {
  rtl::ArchParams a;
  const std::string& src = scene.source;
  auto describe = [](const toml::node& n) {
    std::ostringstream got;
    if (n.is_table())
      got << "a table";
    else
      n.visit([&](auto&& v) { got << v; });
    return got.str();
  };
  auto number = [&](const std::string& key, const toml::node& n, int64_t lo, int64_t hi) {
    if (!n.is_integer() || *n.value<int64_t>() < lo || *n.value<int64_t>() > hi)
      throw Error(fmt::format("{}: arch.{}: expected an integer in [{}, {}], got {}", src, key, lo, hi, describe(n)));
    return *n.value<int64_t>();
  };
  for (auto&& [k, v] : scene.arch) {
    const std::string key(k.str());
    const ArchKey* decl = nullptr;
    for (const ArchKey& d : archKeys())
      if (key == d.name) decl = &d;
    if (decl) {
      if (!decl->special.empty() && v.is_string() && *v.value<std::string>() == decl->special) continue;  // "auto": 0
      if (!decl->special.empty() && !v.is_integer())
        throw Error(fmt::format("{}: arch.{}: expected an integer in [{}, {}] or \"{}\", got {}", src, key, decl->lo,
                                decl->hi, decl->special, describe(v)));
      decl->set(a, uint64_t(number(key, v, int64_t(decl->lo), int64_t(decl->hi))));
      continue;
    }
    bool known = false;
    for (const auto& st : kStages)
      if (key == st.name) {
        const auto* t = v.as_table();
        if (!t) throw Error(fmt::format("{}: arch.{}: expected a table with latency and throughput", src, key));
        for (auto&& [sk, sv] : *t) {
          const std::string sub(sk.str());
          if (sub == "latency")
            (a.*st.field).latency = unsigned(number(key + ".latency", sv, 1, 1000));
          else if (sub == "throughput")
            (a.*st.field).throughput = unsigned(number(key + ".throughput", sv, 1, 16));
          else
            throw Error(fmt::format("{}: arch.{}.{}: unknown key{} (known: latency, throughput)", src, key, sub,
                                    didYouMean(sub, {"latency", "throughput"}, "arch." + key + ".")));
        }
        known = true;
      }
    if (!known) {
      std::vector<std::string> names;
      for (const ArchKey& d : archKeys()) names.emplace_back(d.name);
      for (const auto& st : kStages) names.emplace_back(st.name);
      std::string list;
      for (const auto& n : names) list += (list.empty() ? "" : ", ") + n;
      throw Error(
          fmt::format("{}: arch.{}: unknown key{} (known: {})", src, key, didYouMean(key, names, "arch."), list));
    }
  }
  return a;
}

std::string archKeyTable() {
  const rtl::ArchParams defaults;
  std::string out = "| key | default | range | unit | meaning |\n|---|---|---|---|---|\n";
  for (const ArchKey& d : archKeys()) {
    const std::string def = d.special.empty() ? std::to_string(d.get(defaults)) : "\"" + d.special + "\"";
    out += fmt::format("| `{}` | {} | {} .. {} | {} | {} |\n", d.name, def, d.lo, d.hi, d.unit, d.doc);
  }
  for (const auto& st : kStages) {
    const rtl::StageParams p = defaults.*st.field;
    out += fmt::format(
        "| `{}` | {{ latency = {}, throughput = {} }} | 1 .. 1000, 1 .. 16 | cycles, items/cycle | the {} stage |\n",
        st.name, p.latency, p.throughput, st.name);
  }
  return out;
}

}  // namespace ercube
