#include "host/tools/sweep.h"

#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <exception>
#include <fstream>
#include <map>
#include <mutex>
#include <regex>
#include <set>
#include <sstream>
#include <thread>

#include <fmt/format.h>
#include <toml++/toml.h>

#include "host/util/error.h"
#include "host/util/interrupt.h"
#include "host/util/progress.h"
#include "host/driver/run.h"
#include "host/scene/scene.h"
#include "host/scene/arch.h"

namespace ercube {
namespace fs = std::filesystem;

namespace {

// ---------------------------------------------------------------------------------------------
// Energy table

// The embedded copy of traces/energy/horowitz45nm.toml (used when a sweep names no table).
constexpr const char* kDefaultEnergy = R"toml(
source = "M. Horowitz, Computing's energy problem (and what we can do about it), ISSCC 2014, 45 nm"
[sram]
capacity_bytes = [8192, 32768, 1048576]
read_pj_64bit = [10.0, 20.0, 100.0]
write_factor = 1.0
[multiply]
int8_pj = 0.2
int32_pj = 3.1
[add]
int8_pj = 0.03
int32_pj = 0.1
[link]
pj_per_word = 6.4
[voxel_memory]
kind = "dram"
dram_pj_64bit = 1950.0
)toml";

EnergyTable energyFrom(const toml::table& t, const std::string& file) {
  EnergyTable e;
  e.file = file;
  auto num = [&](const char* key, double& into) {
    auto n = t.at_path(key);
    if (!n) return;
    if (!n.is_number() || !(n.value<double>().value() >= 0) || !std::isfinite(n.value<double>().value()))
      throw Error(fmt::format("{}: {}: expected a finite non-negative number", file, key));
    into = n.value<double>().value();
  };
  auto list = [&](const char* key) {
    std::vector<double> v;
    auto n = t.at_path(key);
    const auto* a = n.as_array();
    if (!a || a->empty()) throw Error(fmt::format("{}: {}: expected a non-empty array of numbers", file, key));
    for (auto&& x : *a) {
      if (!x.is_number() || !(x.value<double>().value() > 0) || !std::isfinite(x.value<double>().value()))
        throw Error(fmt::format("{}: {}: expected finite positive numbers", file, key));
      v.push_back(x.value<double>().value());
    }
    return v;
  };
  if (auto s = t["source"].value<std::string>()) e.source = *s;
  e.sram_bytes = list("sram.capacity_bytes");
  e.sram_read_pj = list("sram.read_pj_64bit");
  if (e.sram_bytes.size() != e.sram_read_pj.size())
    throw Error(fmt::format("{}: sram.read_pj_64bit: expected as many entries as sram.capacity_bytes", file));
  if (!std::is_sorted(e.sram_bytes.begin(), e.sram_bytes.end()))
    throw Error(fmt::format("{}: sram.capacity_bytes: expected increasing capacities", file));
  num("sram.write_factor", e.sram_write_factor);
  num("multiply.int8_pj", e.mult8_pj);
  num("multiply.int32_pj", e.mult32_pj);
  num("add.int8_pj", e.add8_pj);
  num("add.int32_pj", e.add32_pj);
  num("link.pj_per_word", e.link_word_pj);
  num("voxel_memory.dram_pj_64bit", e.dram_pj_64bit);
  if (auto k = t.at_path("voxel_memory.kind").value<std::string>()) {
    if (*k != "dram" && *k != "sram")
      throw Error(fmt::format("{}: voxel_memory.kind: expected \"dram\" or \"sram\"", file));
    e.voxel_memory = *k;
  }
  return e;
}

// ---------------------------------------------------------------------------------------------
// Sweep file

std::string quoted(const std::string& s) {
  std::string out = "\"";
  for (char c : s) {
    if (c == '"' || c == '\\') out += '\\';
    out += c;
  }
  return out + "\"";
}

// A float as the shortest text that reads back as the same double (0.95, not
// 0.94999999999999996), kept a TOML float (1.0, not 1).
std::string floatText(double x) {
  std::string s = fmt::format("{}", x);
  if (s.find_first_of(".eEn") == std::string::npos) s += ".0";  // 'n': inf and nan
  return s;
}

std::string valueText(const toml::node& n) {
  if (const auto* s = n.as_string()) return quoted(s->get());
  if (const auto* d = n.as_floating_point()) return floatText(d->get());
  std::ostringstream os;
  if (const auto* a = n.as_array())
    os << toml::toml_formatter(*a, toml::format_flags::none);
  else if (const auto* t = n.as_table())
    os << toml::toml_formatter(*t, toml::format_flags::none);
  else
    n.visit([&](auto&& v) { os << v; });
  return os.str();
}

// Leaves of a table as dotted keys. Stage tables such as arch.interp = {latency = 2} become
// arch.interp.latency; an array of values is a leaf.
void flatten(const toml::table& t, const std::string& prefix,
             std::vector<std::pair<std::string, const toml::node*>>& out) {
  for (auto&& [k, v] : t) {
    const std::string key = prefix.empty() ? std::string(k.str()) : prefix + "." + std::string(k.str());
    if (const auto* sub = v.as_table())
      flatten(*sub, key, out);
    else
      out.emplace_back(key, &v);
  }
}

std::string fnv1a(const std::string& s) {
  uint64_t h = 1469598103934665603ull;
  for (unsigned char c : s) {
    h ^= c;
    h *= 1099511628211ull;
  }
  return fmt::format("{:016x}", h);
}

// ---------------------------------------------------------------------------------------------
// Running one point

double vecDistance(const toml::table& t, const char* a, const char* b) {
  const auto* x = t.at_path(a).as_array();
  const auto* y = t.at_path(b).as_array();
  if (!x || !y || x->size() != 3 || y->size() != 3) return 0;
  double d = 0;
  for (size_t i = 0; i < 3; ++i) {
    const double v = x->get(i)->value<double>().value_or(0) - y->get(i)->value<double>().value_or(0);
    d += v * v;
  }
  return std::sqrt(d);
}

// The VLSI figures and the energy estimate of one run (docs/exploration.md, "VLSI requirements").
// What the busiest PE's storage elements hold at capacity (their declared entries), plus the LUTs.
uint64_t capacityBytesPerPe(const sim::Stats& stats, uint64_t lutBytes) {
  std::map<int, uint64_t> perPe;
  for (const auto& [name, c] : stats.counters()) {
    int pe = 0;
    std::string_view rest;
    if (perPeCounter(name, pe, rest) && rest.size() > 15 && rest.substr(rest.size() - 15) == ".capacity_bytes")
      perPe[pe] += c.value();
  }
  uint64_t most = 0;
  for (const auto& [pe, b] : perPe) most = std::max(most, b);
  return most + lutBytes;
}

// What one PE's counters say about a buffer of its stages (stage.buffer): its peak, the most over
// PEs; its accesses, summed over PEs.
struct BufferUse {
  uint64_t peakBytes = 0, peakEntries = 0, reads = 0, writes = 0;
};

struct ArrayTraffic {
  std::map<std::string, BufferUse> bufs;  // stage.buffer -> max over PEs / sums
  std::map<int, uint64_t> rightByPe, leftByPe;
};

ArrayTraffic arrayTraffic(const sim::Stats& stats) {
  ArrayTraffic t;
  auto& bufs = t.bufs;
  for (const auto& [name, c] : stats.counters()) {
    int pe = 0;
    std::string_view restView;
    if (!perPeCounter(name, pe, restView)) continue;
    const std::string rest(restView);
    const uint64_t v = c.value();
    auto suffix = [&](const char* sfx) {
      const std::string x(sfx);
      return rest.size() > x.size() && rest.compare(rest.size() - x.size(), x.size(), x) == 0
                 ? rest.substr(0, rest.size() - x.size())
                 : std::string();
    };
    if (auto b = suffix(".peak_bytes"); !b.empty())
      bufs[b].peakBytes = std::max(bufs[b].peakBytes, v);
    else if (auto b2 = suffix(".peak_entries"); !b2.empty())
      bufs[b2].peakEntries = std::max(bufs[b2].peakEntries, v);
    else if (rest == "link.words_right")
      t.rightByPe[pe] = v;
    else if (rest == "link.words_left")
      t.leftByPe[pe] = v;
    else if (rest != "memory.reads") {
      if (auto b3 = suffix(".reads"); !b3.empty())
        bufs[b3].reads += v;
      else if (auto b4 = suffix(".writes"); !b4.empty())
        bufs[b4].writes += v;
    }
  }
  return t;
}

// The buffers' energy: each buffer's peak as a row column, and its figures in `storage`.
double bufferEnergy(const std::map<std::string, BufferUse>& bufs, const EnergyTable& E, nlohmann::json& row,
                    nlohmann::json& storage) {
  double sramPj = 0;
  for (const auto& [name, b] : bufs) {
    if (b.peakBytes == 0 && b.reads == 0 && b.writes == 0) continue;
    const double entryBits = b.peakEntries ? 8.0 * double(b.peakBytes) / double(b.peakEntries) : 64.0;
    const double access = E.sramPj(double(b.peakBytes), entryBits);
    const double pj = access * (double(b.reads) + E.sram_write_factor * double(b.writes));
    sramPj += pj;
    row["storage." + name] = b.peakBytes;
    storage[name] = {
        {"peak_bytes_per_pe", b.peakBytes}, {"entry_bits", entryBits}, {"reads", b.reads}, {"writes", b.writes},
        {"pj_per_access", access},          {"energy_pj", pj}};
  }
  return sramPj;
}

// Multiplies per sample (docs/exploration.md): interpolation 3 lerps x 4 fields (density and
// the three gradient components) = 12; shading 3; premultiplying colour by opacity 4;
// compositing 4.
struct Multiplies {
  double interp, shade, premul, comp;
  explicit Multiplies(double samples)
      : interp(12 * samples), shade(3 * samples), premul(4 * samples), comp(4 * samples) {}
  double total() const { return interp + shade + premul + comp; }
  double energyPj(const EnergyTable& E, const num::Datapath& dp) const {
    return interp * E.multPj(dp.weight_bits, dp.voxel_bits + 1) + shade * E.multPj(dp.color_bits, dp.color_bits) +
           premul * E.multPj(dp.color_bits, dp.alpha_bits) + comp * E.multPj(dp.buffer_bits, dp.alpha_bits);
  }
};

// One PE's voxel memory module: its share of the volume, in bytes.
double voxelModuleBytes(const nlohmann::json& rep, const num::Datapath& dp, int P) {
  const auto& vs = rep["volume_size"];
  return vs[0].get<double>() * vs[1].get<double>() * vs[2].get<double>() / P * std::ceil(dp.voxel_bits / 8.0);
}

double voxelMemoryPj(double voxelReads, double moduleBytes, const EnergyTable& E, const num::Datapath& dp) {
  return voxelReads *
         (E.voxel_memory == "dram" ? E.dram_pj_64bit * dp.voxel_bits / 64.0 : E.sramPj(moduleBytes, dp.voxel_bits));
}

uint64_t busiest(const std::map<int, uint64_t>& byPe) {
  uint64_t most = 0;
  for (const auto& [pe, v] : byPe) most = std::max(most, v);
  return most;
}

void vlsiFigures(const SimOutcome& s, const Scene& scene, const SweepSpec& spec, nlohmann::json& row,
                 nlohmann::json& detail) {
  const auto& rep = s.report;
  const int P = rep["pes"].get<int>();
  // Bandwidths are per render cycle (the links and voxel memories work while the PEs render);
  // power is per frame of a loaded volume, render and readout, as frames_per_s.
  const double cycles = std::max<double>(1, rep["cycles_render"].get<double>());
  const double frameCycles =
      std::max<double>(1, rep["cycles_render"].get<double>() + rep["cycles_readout"].get<double>());
  const double samples = rep["samples"].get<double>();
  const ArrayTraffic traffic = arrayTraffic(s.run.stats);
  const uint64_t lutBytes = rep["storage_per_pe"]["luts"].get<uint64_t>();
  const EnergyTable& E = spec.energy;
  const num::Datapath& dp = scene.datapath;

  nlohmann::json storage = nlohmann::json::object();
  const double sramPj = bufferEnergy(traffic.bufs, E, row, storage);
  row["storage.luts"] = lutBytes;
  // One classification and one shading LUT read per sample, 32-bit entries, half the LUT bytes each.
  const double lutPj = 2 * samples * E.sramPj(lutBytes / 2.0, 32);
  storage["luts"] = {{"peak_bytes_per_pe", lutBytes}, {"reads", uint64_t(2 * samples)}, {"energy_pj", lutPj}};

  const Multiplies mul(samples);
  const double multPj = mul.energyPj(E, dp);
  const double right = rep["link_words"]["right"].get<double>(), left = rep["link_words"]["left"].get<double>();
  const double linkPj = (right + left) * E.link_word_pj;
  const double voxelReads = rep["voxel_reads"].get<double>();
  const double moduleBytes = voxelModuleBytes(rep, dp, P);
  const double voxelPj = voxelMemoryPj(voxelReads, moduleBytes, E, dp);
  const double totalPj = sramPj + lutPj + multPj + linkPj + voxelPj;

  row["voxel_memory_bytes_per_pe"] = moduleBytes;
  row["link_bw_right"] = right / cycles / P;  // words per cycle per link, averaged over links
  row["link_bw_left"] = left / cycles / P;
  row["link_bw_right_max"] = double(busiest(traffic.rightByPe)) / cycles;  // the busiest link's average
  row["link_bw_left_max"] = double(busiest(traffic.leftByPe)) / cycles;
  row["voxel_bw"] = voxelReads / cycles / P;  // voxel reads per cycle per memory module
  row["multiplies"] = mul.total();
  row["energy_pj.buffers"] = sramPj;
  row["energy_pj.luts"] = lutPj;
  row["energy_pj.multiply"] = multPj;
  row["energy_pj.link"] = linkPj;
  row["energy_pj.voxel_memory"] = voxelPj;
  row["energy_uj_per_frame"] = totalPj * 1e-6;
  row["energy_pj_per_sample"] = samples > 0 ? totalPj / samples : 0.0;
  row["power_mw"] = totalPj * 1e-12 * (spec.clock_mhz * 1e6 / frameCycles) * 1e3;
  detail["storage"] = storage;
  detail["multiplies"] = {{"interp", mul.interp},
                          {"shade", mul.shade},
                          {"premultiply", mul.premul},
                          {"composite", mul.comp},
                          {"per_sample", 23}};
  detail["energy_table"] = {{"file", E.file}, {"source", E.source}};
}

void writeAtomically(const fs::path& file, const std::string& text);

// The columns of the frame itself, array or not: method, volume, eye distance, error.
void frameColumns(nlohmann::json& row, const nlohmann::json& rep, const Scene& scene) {
  row["method"] = rep["method"];
  row["volume"] = fmt::format("{}x{}x{}", rep["volume_size"][0].get<int>(), rep["volume_size"][1].get<int>(),
                              rep["volume_size"][2].get<int>());
  row["eye_distance"] = vecDistance(scene.resolved, "camera.eye", "camera.look_at");
  if (rep.contains("error")) {
    row["rmse"] = rep["error"]["rmse"];
    row["psnr_db"] = rep["error"]["psnr_db"];
    row["max_abs"] = rep["error"]["max_abs"];
  }
}

}  // namespace

// FNV-1a (64 bits) of the running executable's bytes, in hex; "" where /proc/self/exe cannot be
// read. Computed once (about 20 ms for the 20 MB binary).
const std::string& buildId() {
  static const std::string id = [] {
    std::ifstream in("/proc/self/exe", std::ios::binary);
    if (!in) return std::string();
    uint64_t h = 14695981039346656037ull;
    std::vector<char> buf(size_t{1} << 20);
    while (in.read(buf.data(), std::streamsize(buf.size())) || in.gcount() > 0) {
      for (std::streamsize i = 0; i < in.gcount(); ++i) h = (h ^ uint8_t(buf[size_t(i)])) * 1099511628211ull;
    }
    return fmt::format("{:016x}", h);
  }();
  return id;
}

namespace {

// A point file's fields that say which point it is, before anything has run.
nlohmann::json pointIdentity(const SweepSpec& spec, const SweepPoint& p) {
  nlohmann::json j;
  j["index"] = p.index;
  j["id"] = p.id;
  j["keys"] = spec.keys;
  nlohmann::json values = nlohmann::json::object();
  for (const auto& [k, v] : p.values) values[k] = v;
  j["values"] = values;
  j["overrides"] = p.overrides;
  j["base"] = spec.base.empty() ? "<default>" : spec.base.string();
  j["ercube_version"] = kErcubeVersion;
  j["build"] = buildId();
  return j;
}

// The baselines the array does not implement: the golden model's figures only (the array's
// columns stay empty), so that a map of speed against error can hold every method.
void runGoldenPoint(const SweepSpec& spec, const Scene& scene, nlohmann::json& row, nlohmann::json& j) {
  const auto r = renderScene(scene, spec.reference);
  const auto& rep = r->report;
  frameColumns(row, rep, scene);
  row["samples"] = rep["samples_total"];
  j["report"] = rep;
  row["golden_seconds"] = rep["seconds"];
}

// The array's cycles, throughput and traffic.
void arrayColumns(nlohmann::json& row, const nlohmann::json& rep, const SweepSpec& spec, const sim::Stats& stats) {
  row["pes"] = rep["pes"];
  row["cycles"] = rep["cycles"];
  row["cycles_load"] = rep["cycles_load"];
  row["cycles_render"] = rep["cycles_render"];
  row["cycles_readout"] = rep["cycles_readout"];
  // A new view re-renders the loaded volume: frames/s counts the render and the readout.
  const double cycles = rep["cycles_render"].get<double>() + rep["cycles_readout"].get<double>();
  row["frames_per_s"] = cycles > 0 ? spec.clock_mhz * 1e6 / cycles : 0.0;
  row["samples"] = rep["samples"];
  row["samples_per_pe_cycle"] = rep["samples_per_pe_cycle"];
  row["bit_exact"] = rep["bit_exact"];
  row["voxel_reads"] = rep["voxel_reads"];
  row["link_words_right"] = rep["link_words"]["right"];
  row["link_words_left"] = rep["link_words"]["left"];
  row["buffer_reads"] = rep["buffer_reads"];
  row["buffer_writes"] = rep["buffer_writes"];
  row["peak_buffer_bytes_per_pe"] = rep["peak_buffer_bytes_per_pe"];
  // The tables every PE holds: the LUTs and, with space leaping, the leap table; with early
  // termination, the terminated rays' bits.
  const uint64_t leapBytes = rep["storage_per_pe"].value("leap_table", uint64_t{0});
  const uint64_t markBytes = rep["storage_per_pe"].value("termination_table", uint64_t{0});
  row["capacity_bytes_per_pe"] =
      capacityBytesPerPe(stats, rep["storage_per_pe"]["luts"].get<uint64_t>() + leapBytes + markBytes);
}

// The columns of early termination and space leaping when the frame used them, and the stalls.
void featureColumns(nlohmann::json& row, const nlohmann::json& rep) {
  if (rep.contains("early_termination")) {
    const auto& t = rep["early_termination"];
    row["term.samples_not_issued"] = t["array_samples_not_issued"];
    row["term.rays_terminated"] = t["rays_terminated"];
    row["term.table_bytes_per_pe"] = t["table_bytes_per_pe"];
  }
  if (rep.contains("space_leaping")) {
    const auto& l = rep["space_leaping"];
    row["leap.samples_leapt"] = l["array_samples_leapt"];
    row["leap.voxels_leapt"] = l["array_voxels_leapt"];
    row["leap.transparent_blocks"] = l["transparent_blocks"];
    row["leap.blocks"] = l["blocks"];
    row["leap.table_bytes_per_pe"] = l["table_bytes_per_pe"];
    row["leap.table_load_words"] = l["table_load_words"];
  }
  for (auto it = rep["stall_cycles"].begin(); it != rep["stall_cycles"].end(); ++it) row["stall." + it.key()] = *it;
}

void runArrayPoint(const SweepSpec& spec, const Scene& scene, nlohmann::json& row, nlohmann::json& j) {
  SimOptions options;
  options.reference = spec.reference;
  auto s = simulateScene(scene, options);
  const auto& rep = s->report;
  frameColumns(row, rep, scene);
  arrayColumns(row, rep, spec, s->run.stats);
  featureColumns(row, rep);
  nlohmann::json detail;
  vlsiFigures(*s, scene, spec, row, detail);
  j["vlsi"] = detail;
  j["report"] = rep;
  row["sim_seconds"] = rep["sim_seconds"];
  row["golden_seconds"] = rep["golden_seconds"];
}

nlohmann::json runPoint(const SweepSpec& spec, const SweepPoint& p, const fs::path& pointsDir) {
  nlohmann::json j = pointIdentity(spec, p);
  nlohmann::json row = nlohmann::json::object();
  const auto t0 = std::chrono::steady_clock::now();
  try {
    const Scene scene = loadScene(spec.base, p.overrides);
    j["scene_toml"] = toToml(scene);
    writeAtomically(pointsDir / (p.id + ".scene.toml"), toToml(scene));
    if (goldenOnly(scene.render.method))
      runGoldenPoint(spec, scene, row, j);
    else
      runArrayPoint(spec, scene, row, j);
  } catch (const Error& e) {
    j["error"] = e.what();
  } catch (const std::exception& e) {
    j["error"] = std::string("internal error: ") + e.what();
  }
  row["wall_seconds"] = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  j["row"] = row;
  return j;
}

void writeAtomically(const fs::path& file, const std::string& text) {
  WritingOutputs guard;  // Ctrl-C waits for the rename (host/util/interrupt.h)
  const fs::path tmp =
      file.string() + fmt::format(".tmp.{}.{}", getpid(), std::hash<std::thread::id>{}(std::this_thread::get_id()));
  {
    std::ofstream out(tmp, std::ios::binary);
    out << text;
    out.flush();
    if (!out) {
      out.close();
      std::error_code ec;
      fs::remove(tmp, ec);
      throw Error(fmt::format("{}: cannot write", file.string()), kExitCantCreate);
    }
  }
  std::error_code ec;
  fs::rename(tmp, file, ec);
  if (ec) {
    fs::remove(tmp, ec);
    throw Error(fmt::format("{}: cannot write ({})", file.string(), ec.message()), kExitCantCreate);
  }
}

std::string readText(const fs::path& file) {
  std::ifstream in(file, std::ios::binary);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

std::string csvField(const nlohmann::json& v) {
  std::string s;
  if (v.is_null()) return "";
  if (v.is_string())
    s = v.get<std::string>();
  else
    s = v.dump();
  if (s.find_first_of(",\"\n") != std::string::npos) {
    std::string q = "\"";
    for (char c : s) q += c == '"' ? std::string("\"\"") : std::string(1, c);
    return q + "\"";
  }
  return s;
}

// The value of a swept key in the CSV: strings without their TOML quotes.
nlohmann::json sweptValue(const std::string& text) {
  try {
    auto t = toml::parse(std::string_view("v = " + text));
    const auto* n = t.get("v");
    if (n->is_string()) return n->value<std::string>().value();
    if (n->is_integer()) return n->value<int64_t>().value();
    if (n->is_floating_point()) return n->value<double>().value();
    if (n->is_boolean()) return n->value<bool>().value();
  } catch (const toml::parse_error&) {}
  return text;
}

void writeResults(std::vector<nlohmann::json> points, const fs::path& out) {
  std::sort(points.begin(), points.end(), [](const auto& a, const auto& b) {
    return a["index"].template get<int>() < b["index"].template get<int>();
  });
  std::vector<std::string> keys;
  for (const auto& p : points)
    for (const auto& k : p["keys"])
      if (std::find(keys.begin(), keys.end(), k.get<std::string>()) == keys.end()) keys.push_back(k.get<std::string>());
  const std::vector<std::string> fixed = {"method",
                                          "pes",
                                          "volume",
                                          "eye_distance",
                                          "cycles",
                                          "cycles_load",
                                          "cycles_render",
                                          "cycles_readout",
                                          "frames_per_s",
                                          "samples",
                                          "samples_per_pe_cycle",
                                          "bit_exact",
                                          "rmse",
                                          "psnr_db",
                                          "max_abs",
                                          "voxel_reads",
                                          "link_words_right",
                                          "link_words_left",
                                          "buffer_reads",
                                          "buffer_writes",
                                          "peak_buffer_bytes_per_pe",
                                          "capacity_bytes_per_pe",
                                          "voxel_memory_bytes_per_pe",
                                          "link_bw_right",
                                          "link_bw_left",
                                          "link_bw_right_max",
                                          "link_bw_left_max",
                                          "voxel_bw",
                                          "multiplies",
                                          "energy_uj_per_frame",
                                          "energy_pj_per_sample",
                                          "power_mw"};
  std::set<std::string> stall, storage, energy, leap;
  for (const auto& p : points)
    for (auto it = p["row"].begin(); it != p["row"].end(); ++it) {
      if (it.key().rfind("stall.", 0) == 0) stall.insert(it.key());
      if (it.key().rfind("leap.", 0) == 0) leap.insert(it.key());
      if (it.key().rfind("storage.", 0) == 0) storage.insert(it.key());
      if (it.key().rfind("energy_pj.", 0) == 0) energy.insert(it.key());
    }
  std::vector<std::string> cols = {"index", "id"};
  cols.insert(cols.end(), keys.begin(), keys.end());
  cols.insert(cols.end(), fixed.begin(), fixed.end());
  cols.insert(cols.end(), energy.begin(), energy.end());
  cols.insert(cols.end(), storage.begin(), storage.end());
  cols.insert(cols.end(), leap.begin(), leap.end());
  cols.insert(cols.end(), stall.begin(), stall.end());
  cols.push_back("error");
  cols.push_back("ercube_version");
  for (const auto& t : timingColumns()) cols.push_back(t);

  std::string csv;
  for (size_t i = 0; i < cols.size(); ++i) {
    if (i) csv += ",";
    csv += csvField(cols[i]);
  }
  csv += "\n";
  nlohmann::json rows = nlohmann::json::array(), meta = nlohmann::json::array();
  for (const auto& p : points) {
    nlohmann::json r = nlohmann::json::object();
    r["index"] = p["index"];
    r["id"] = p["id"];
    for (const auto& k : keys)
      r[k] = p["values"].contains(k) ? sweptValue(p["values"][k].get<std::string>()) : nlohmann::json();
    const bool ok = !p.contains("error");
    for (auto it = p["row"].begin(); it != p["row"].end(); ++it) r[it.key()] = *it;
    if (ok) {
      for (const auto& c : stall)
        if (!r.contains(c)) r[c] = 0;
    } else {
      r["error"] = p["error"];
    }
    r["ercube_version"] = p.value("ercube_version", "");
    for (size_t i = 0; i < cols.size(); ++i) {
      if (i) csv += ",";
      if (r.contains(cols[i])) csv += csvField(r[cols[i]]);
    }
    csv += "\n";
    rows.push_back(r);
    meta.push_back({{"index", p["index"]},
                    {"id", p["id"]},
                    {"overrides", p["overrides"]},
                    {"base", p.value("base", "")},
                    {"scene_toml", p.value("scene_toml", "")},
                    {"vlsi", p.value("vlsi", nlohmann::json::object())},
                    {"ercube_version", p.value("ercube_version", "")}});
  }
  nlohmann::json all = {{"ercube_version", kErcubeVersion},
                        {"columns", cols},
                        {"timing_columns", timingColumns()},
                        {"rows", rows},
                        {"points", meta}};
  fs::create_directories(out);
  writeAtomically(out / "results.csv", csv);
  writeAtomically(out / "results.json", all.dump(1) + "\n");
}

std::vector<nlohmann::json> readPoints(const fs::path& dir, std::set<std::string>& seen) {
  std::vector<nlohmann::json> out;
  const fs::path pts = dir / "points";
  if (!fs::is_directory(pts))
    throw Error(fmt::format("{}: no points/ folder (not a sweep output)", dir.string()), kExitNoInput);
  std::vector<fs::path> files;
  for (const auto& e : fs::directory_iterator(pts))
    if (e.path().extension() == ".json") files.push_back(e.path());
  std::sort(files.begin(), files.end());
  for (const auto& f : files) {
    nlohmann::json j;
    try {
      j = nlohmann::json::parse(readText(f));
    } catch (const nlohmann::json::exception& e) {
      throw Error(fmt::format("{}: not a point file: {}", f.string(), e.what()));
    }
    if (!j.contains("index") || !j.contains("id"))
      throw Error(fmt::format("{}: not a point file (no index or id)", f.string()));
    if (seen.insert(j["id"].get<std::string>()).second) out.push_back(std::move(j));
  }
  return out;
}

}  // namespace

double EnergyTable::sramPj(double capacityBytes, double accessBits) const {
  // Power law between neighbouring table entries (log-log), extended by the end segments.
  const double c = std::max(capacityBytes, 64.0);
  double pj;
  if (sram_bytes.size() == 1) {
    pj = sram_read_pj[0] * std::sqrt(c / sram_bytes[0]);
  } else {
    size_t i = 0;
    while (i + 2 < sram_bytes.size() && c > sram_bytes[i + 1]) ++i;
    const double k = std::log(sram_read_pj[i + 1] / sram_read_pj[i]) / std::log(sram_bytes[i + 1] / sram_bytes[i]);
    pj = sram_read_pj[i] * std::pow(c / sram_bytes[i], k);
  }
  return pj * accessBits / 64.0;
}

double EnergyTable::multPj(int aBits, int bBits) const {
  const double k = std::log(mult32_pj / mult8_pj) / std::log(4.0);
  return mult8_pj * std::pow(std::sqrt(double(aBits) * bBits) / 8.0, k);
}

EnergyTable defaultEnergyTable() { return energyFrom(toml::parse(std::string_view(kDefaultEnergy)), "<default>"); }

EnergyTable loadEnergyTable(const fs::path& file) {
  if (!fs::exists(file)) throw Error(fmt::format("{}: no such energy table", file.string()), kExitNoInput);
  try {
    return energyFrom(toml::parse_file(file.string()), file.string());
  } catch (const toml::parse_error& e) {
    throw Error(
        fmt::format("{}:{}:{}: {}", file.string(), e.source().begin.line, e.source().begin.column, e.description()));
  }
}

const std::vector<std::string>& timingColumns() {
  static const std::vector<std::string> cols = {"golden_seconds", "sim_seconds", "wall_seconds"};
  return cols;
}

std::pair<int, int> parseShard(const std::string& text) {
  static const std::regex re(R"((\d+)/(\d+))");
  std::smatch m;
  if (std::regex_match(text, m, re)) {
    const long i = std::stol(m[1]), n = std::stol(m[2]);
    if (n >= 1 && n <= 100000 && i < n) return {int(i), int(n)};
  }
  throw Error(fmt::format("--shard {}: expected I/N with 0 <= I < N, e.g. --shard 3/8", text), kExitUsage);
}

namespace {

using RawPoint = std::vector<std::pair<std::string, std::string>>;  // (key, value text)

// The sweep file as a TOML table, or a one-line error naming the file (and line and column).
toml::table parseSweepFile(const fs::path& file) {
  const std::string src = file.string();
  std::error_code ec;
  if (!fs::is_regular_file(file, ec))
    throw Error(
        fmt::format("{}: cannot open sweep file: {}", src, fs::exists(file, ec) ? "not a file" : "no such file"),
        kExitNoInput);
  toml::table t;
  try {
    t = toml::parse_file(src);
  } catch (const toml::parse_error& e) {
    throw Error(fmt::format("{}:{}:{}: {}", src, e.source().begin.line, e.source().begin.column, e.description()));
  }
  return t;
}

// The top-level keys: base, reference, clock_mhz, energy; the others' types (set, grid, points).
// Returns the base scene as the sweep names it (for the points' ids).
std::string readSweepKeys(const toml::table& t, const std::string& src, SweepSpec& spec) {
  const fs::path dir = spec.file.parent_path();
  std::string baseText = "<default>";
  for (auto&& [k, v] : t) {
    const std::string key(k.str());
    if (key == "base") {
      if (!v.is_string())
        throw Error(fmt::format("{}: base: expected a string (a scene file relative to the sweep file)", src));
      baseText = v.value<std::string>().value();
      spec.base = fs::path(baseText).is_absolute() ? fs::path(baseText) : dir / baseText;
      if (!fs::exists(spec.base))
        throw Error(fmt::format("{}: base: no such scene file {}", src, spec.base.string()), kExitNoInput);
    } else if (key == "reference") {
      if (!v.is_boolean()) throw Error(fmt::format("{}: reference: expected true or false", src));
      spec.reference = v.value<bool>().value();
    } else if (key == "clock_mhz") {
      if (!v.is_number() || !(v.value<double>().value() > 0) || !std::isfinite(v.value<double>().value()))
        throw Error(fmt::format("{}: clock_mhz: expected a finite positive number", src));
      spec.clock_mhz = v.value<double>().value();
    } else if (key == "energy") {
      if (!v.is_string())
        throw Error(fmt::format("{}: energy: expected a string (an energy table relative to the sweep file)", src));
      const fs::path e(v.value<std::string>().value());
      spec.energy = loadEnergyTable(e.is_absolute() ? e : dir / e);
    } else if (key == "set") {
      if (!v.is_table()) throw Error(fmt::format("{}: set: expected a table of key = value", src));
    } else if (key == "grid") {
      if (!v.is_table()) throw Error(fmt::format("{}: grid: expected a table of key = [values]", src));
    } else if (key == "points") {
      if (!v.is_array_of_tables()) throw Error(fmt::format("{}: points: expected [[points]] tables", src));
    } else if (key != "name" && key != "description") {
      throw Error(fmt::format(
          "{}: {}: unknown key{} (known: name, description, base, set, grid, points, reference, "
          "clock_mhz, energy)",
          src, key,
          didYouMean(key,
                     {"name", "description", "base", "set", "grid", "points", "reference", "clock_mhz", "energy"})));
    }
  }
  return baseText;
}

// [grid]: every combination of the axes' values, the last key varying fastest.
std::vector<RawPoint> gridPoints(const toml::table& g, const std::string& src, SweepSpec& spec) {
  std::vector<RawPoint> raw;
  std::vector<std::pair<std::string, const toml::node*>> leaves;
  flatten(g, "", leaves);
  std::vector<std::pair<std::string, std::vector<std::string>>> axes;
  for (const auto& [k, v] : leaves) {
    const auto* a = v->as_array();
    if (!a || a->empty()) throw Error(fmt::format("{}: grid.{}: expected a non-empty array of values", src, k));
    std::vector<std::string> vals;
    for (auto&& x : *a) vals.push_back(valueText(x));
    axes.emplace_back(k, vals);
    spec.keys.push_back(k);
  }
  raw.push_back({});
  for (const auto& [k, vals] : axes) {  // the last key varies fastest
    std::vector<RawPoint> next;
    for (const auto& r : raw)
      for (const auto& val : vals) {
        auto x = r;
        x.emplace_back(k, val);
        next.push_back(std::move(x));
      }
    raw = std::move(next);
  }
  return raw;
}

// [[points]]: each table a point; the keys in the order they first appear.
std::vector<RawPoint> listedPoints(const toml::array& ps, SweepSpec& spec, std::vector<std::string>& where) {
  std::vector<RawPoint> raw;
  int i = 0;
  for (auto&& n : ps) {
    std::vector<std::pair<std::string, const toml::node*>> leaves;
    flatten(*n.as_table(), "", leaves);
    RawPoint r;
    for (const auto& [k, v] : leaves) {
      r.emplace_back(k, valueText(*v));
      if (std::find(spec.keys.begin(), spec.keys.end(), k) == spec.keys.end()) spec.keys.push_back(k);
    }
    raw.push_back(std::move(r));
    where.push_back(fmt::format("points[{}]", i++));
  }
  return raw;
}

// A point's overrides, its id (a hash of the base and every override), and a check that its scene
// loads (no volume is read), so a typo fails before any run.
void addPoints(const std::vector<RawPoint>& raw, const std::vector<std::string>& where, const std::string& baseText,
               const std::string& src, SweepSpec& spec) {
  std::set<std::string> ids;
  for (size_t i = 0; i < raw.size(); ++i) {
    SweepPoint p;
    p.index = int(i);
    p.values = raw[i];
    p.overrides = spec.set;
    for (const auto& [k, v] : raw[i]) p.overrides.push_back(k + "=" + v);
    p.overrides.push_back("render.threads=1");
    std::string h = "base=" + baseText + "\nreference=" + (spec.reference ? "true" : "false") + "\n";
    for (const auto& o : p.overrides) h += o + "\n";
    p.id = fnv1a(h);
    if (!ids.insert(p.id).second)
      throw Error(fmt::format("{}: {}: point {} repeats an earlier point", src, where[i], i));
    // Validate the point now (no volume is loaded), so a typo fails before any run.
    try {
      const Scene scene = loadScene(spec.base, p.overrides);
      (void)archParams(scene);
    } catch (const Error& e) {
      std::string key;
      for (const auto& [k, v] : raw[i])
        if (std::string(e.what()).find(k) != std::string::npos) key = "." + k;
      throw Error(fmt::format("{}: {}{}: {}", src, where[i], key, e.what()), e.exitCode());
    }
    spec.points.push_back(std::move(p));
  }
}

}  // namespace

SweepSpec loadSweep(const fs::path& file) {
  const std::string src = file.string();
  const toml::table t = parseSweepFile(file);
  SweepSpec spec;
  spec.file = file;
  spec.energy = defaultEnergyTable();
  const std::string baseText = readSweepKeys(t, src, spec);
  if (t.contains("grid") && t.contains("points"))
    throw Error(fmt::format("{}: points: give either [grid] or [[points]], not both", src));
  std::vector<std::pair<std::string, const toml::node*>> setLeaves;
  if (const auto* s = t["set"].as_table()) flatten(*s, "", setLeaves);
  for (const auto& [k, v] : setLeaves) spec.set.push_back(k + "=" + valueText(*v));
  // Each point: its (key, value text) list, and where each value came from for messages.
  std::vector<RawPoint> raw;
  std::vector<std::string> where;
  if (const auto* g = t["grid"].as_table()) {
    raw = gridPoints(*g, src, spec);
    where.assign(raw.size(), "grid");
  } else if (const auto* ps = t["points"].as_array()) {
    raw = listedPoints(*ps, spec, where);
  } else {
    raw.push_back({});
    where.push_back("set");
  }
  addPoints(raw, where, baseText, src, spec);
  return spec;
}

namespace {

// The shard's points, and those of them that have no point file yet.
struct ShardWork {
  std::vector<const SweepPoint*> mine, todo;
  int skipped = 0;  // mine with a point file of this build already
  int stale = 0;    // mine with a point file of another build (or none recorded): run again
};

// Whether a point file was written by this executable. A file from another build (an older
// model, another commit) would mix its figures into this run's table, so it is run again.
bool writtenByThisBuild(const fs::path& file) {
  try {
    const auto j = nlohmann::json::parse(readText(file));
    return j.value("build", std::string()) == buildId();
  } catch (const std::exception&) {
    return false;  // unreadable: run it again
  }
}

ShardWork shardWork(const SweepSpec& spec, const SweepRunOptions& options, const fs::path& pointsDir) {
  ShardWork w;
  for (const auto& p : spec.points) {
    if (p.index % options.shards != options.shard) continue;
    w.mine.push_back(&p);
    const fs::path file = pointsDir / (p.id + ".json");
    const bool exists = fs::exists(file);
    if (exists && writtenByThisBuild(file)) {
      ++w.skipped;
      continue;
    }
    w.stale += exists;
    w.todo.push_back(&p);
  }
  return w;
}

// Each finished point on stderr: a progress bar on a terminal, else one line a point; nothing
// when quiet.
struct SweepProgress {
  bool quiet, tty;
  int skipped;
  size_t shardSize, toRun;
  std::chrono::steady_clock::time_point t0 = std::chrono::steady_clock::now();
  int done = 0;

  // Called with the workers' mutex held.
  void report(const SweepPoint& p, const nlohmann::json& j) {
    ++done;
    const double el = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    const double eta = el / done * double(toRun - done);
    if (quiet) return;
    if (tty) {
      const double fraction = double(skipped + done) / double(std::max<size_t>(1, shardSize));
      std::fprintf(stderr, "\r%s %d/%zu points, ETA %s   ", progressBar(fraction).c_str(), skipped + done, shardSize,
                   durationText(eta).c_str());
      if (j.contains("error"))
        std::fprintf(stderr, "\npoint %d failed: %s\n", p.index, j["error"].get<std::string>().c_str());
    } else {
      std::string what = j.contains("error") ? "FAILED: " + j["error"].get<std::string>()
                         : j["row"].contains("cycles")
                             ? fmt::format("{} cycles", j["row"]["cycles"].get<uint64_t>())
                             : fmt::format("{} samples, golden model only", j["row"].value("samples", int64_t{0}));
      std::string vals;
      for (const auto& [k, v] : p.values) vals += " " + k + "=" + v;
      std::fprintf(stderr, "ercube sweep: [%d/%zu] point %d (%s)%s: %s, %.1f s\n", skipped + done, shardSize, p.index,
                   p.id.c_str(), vals.c_str(), what.c_str(), j["row"].value("wall_seconds", 0.0));
    }
  }
};

// Runs the points on `jobs` threads, each written to its point file as it finishes. The first
// point file that cannot be written stops the sweep and is thrown here.
void runPoints(const SweepSpec& spec, const std::vector<const SweepPoint*>& todo, const fs::path& pointsDir, int jobs,
               SweepProgress& progress) {
  std::atomic<size_t> next{0};
  std::mutex mu;
  std::exception_ptr writeError;
  auto worker = [&] {
    for (size_t i; (i = next++) < todo.size();) {
      const SweepPoint& p = *todo[i];
      nlohmann::json j = runPoint(spec, p, pointsDir);
      try {
        writeAtomically(pointsDir / (p.id + ".json"), j.dump(1) + "\n");
      } catch (...) {
        std::lock_guard<std::mutex> lock(mu);
        if (!writeError) writeError = std::current_exception();
        next = todo.size();
        return;
      }
      std::lock_guard<std::mutex> lock(mu);
      progress.report(p, j);
    }
  };
  std::vector<std::thread> threads;
  for (int i = 0; i < jobs && !todo.empty(); ++i) threads.emplace_back(worker);
  for (auto& th : threads) th.join();
  if (writeError) std::rethrow_exception(writeError);
}

// The shard's point files, this run's and earlier ones; `failed` counts those holding an error.
std::vector<nlohmann::json> readShardPoints(const std::vector<const SweepPoint*>& mine, const fs::path& pointsDir,
                                            int& failed) {
  std::vector<nlohmann::json> points;
  for (const SweepPoint* p : mine) {
    auto j = nlohmann::json::parse(readText(pointsDir / (p->id + ".json")));
    if (j.contains("error")) ++failed;
    points.push_back(std::move(j));
  }
  return points;
}

}  // namespace

SweepRunResult runSweep(const SweepSpec& spec, const SweepRunOptions& options) {
  if (options.shards < 1 || options.shard < 0 || options.shard >= options.shards)
    throw Error(fmt::format("--shard {}/{}: expected I/N with 0 <= I < N", options.shard, options.shards), kExitUsage);
  const fs::path pointsDir = options.out / "points";
  fs::create_directories(pointsDir);
  {
    std::error_code ec;
    fs::copy_file(spec.file, options.out / "sweep.toml", fs::copy_options::overwrite_existing, ec);
  }
  SweepRunResult res;
  const ShardWork work = shardWork(spec, options, pointsDir);
  res.skipped = work.skipped;
  res.stale = work.stale;
  res.total = int(work.mine.size());
  int jobs = options.jobs > 0 ? options.jobs : int(std::max(1u, std::thread::hardware_concurrency()));
  jobs = std::max(1, std::min<int>(jobs, int(work.todo.size())));
  const bool tty = !options.quiet && isatty(fileno(stderr));
  if (!options.quiet && work.stale > 0)
    std::fprintf(stderr,
                 "ercube sweep: %d point files in %s were written by another ercube build: running them again\n",
                 work.stale, pointsDir.string().c_str());
  if (!options.quiet)
    std::fprintf(stderr, "ercube sweep: %zu points in this shard, %d already done, %zu to run on %d jobs\n",
                 work.mine.size(), res.skipped, work.todo.size(), work.todo.empty() ? 0 : jobs);

  SweepProgress progress{options.quiet, tty, res.skipped, work.mine.size(), work.todo.size()};
  runPoints(spec, work.todo, pointsDir, jobs, progress);
  if (tty && !work.todo.empty()) std::fprintf(stderr, "\n");
  res.ran = progress.done;
  writeResults(readShardPoints(work.mine, pointsDir, res.failed), options.out);
  return res;
}

int mergeSweeps(const std::vector<fs::path>& dirs, const fs::path& out) {
  if (dirs.empty()) throw Error("sweep-merge: expected at least one sweep output folder");
  std::set<std::string> seen;
  std::vector<nlohmann::json> points;
  for (const auto& d : dirs) {
    auto p = readPoints(d, seen);
    points.insert(points.end(), std::make_move_iterator(p.begin()), std::make_move_iterator(p.end()));
  }
  std::set<int> indices;
  int failed = 0;
  for (const auto& p : points) {
    if (!indices.insert(p["index"].get<int>()).second)
      throw Error(
          fmt::format("sweep-merge: point index {} appears with two different ids (outputs of different sweeps?)",
                      p["index"].get<int>()));
    if (p.contains("error")) ++failed;
  }
  // Merging into one of the inputs is fine; otherwise the merged folder gets the point files too.
  fs::create_directories(out / "points");
  for (const auto& d : dirs) {
    if (fs::equivalent(d, out)) continue;
    for (const auto& e : fs::directory_iterator(d / "points")) {
      const auto name = e.path().filename().string();
      if (name.find(".tmp.") != std::string::npos) continue;
      fs::copy_file(e.path(), out / "points" / name, fs::copy_options::skip_existing);
    }
  }
  writeResults(std::move(points), out);
  return failed;
}

}  // namespace ercube
