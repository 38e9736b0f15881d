// ercube sim: program the array, run it cycle by cycle, and hold its baseplane to the golden
// model bit for bit.
#include <unistd.h>

#include <cstdio>
#include <iostream>
#include <map>
#include <regex>

#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include "host/commands.h"
#include "host/error.h"
#include "host/frame.h"
#include "host/golden.h"
#include "host/image.h"
#include "host/report.h"
#include "host/sim_setup.h"
#include "rtl_model/array.h"

namespace ercube {
namespace {

rtl::FaultSpec parseFault(const std::string& spec) {
  static const std::regex re(R"((link|buffer)(?:@(\d+))?(?::(\d+))?)");
  std::smatch m;
  if (!std::regex_match(spec, m, re))
    throw Error(fmt::format("--inject-fault {}: expected link|buffer[@CYCLE][:PE], e.g. link@2000:3", spec));
  rtl::FaultSpec f;
  f.where = m[1] == "link" ? rtl::FaultSpec::Where::Link : rtl::FaultSpec::Where::Buffer;
  if (m[2].matched) f.cycle = std::stoull(m[2]);
  if (m[3].matched) f.pe = std::stoi(m[3]);
  return f;
}

rtl::Waveform parseWaveform(const SimArgs& a) {
  rtl::Waveform w;
  w.file = a.vcd.string();
  if (!a.trace.empty()) {
    std::stringstream ss(a.trace);
    for (std::string s; std::getline(ss, s, ',');)
      if (!s.empty()) w.signals.push_back(s);
  }
  if (!a.window.empty()) {
    static const std::regex re(R"((\d+):(\d+))");
    std::smatch m;
    if (!std::regex_match(a.window, m, re) || std::stoull(m[1]) >= std::stoull(m[2]))
      throw Error(fmt::format("--window {}: expected A:B with A < B, e.g. 0:10000", a.window));
    w.begin = std::stoull(m[1]);
    w.end = std::stoull(m[2]);
  }
  return w;
}

// Sums a per-PE counter "array.pe[k].<name>" over all PEs, by <name>.
std::map<std::string, uint64_t> sumOverPes(const sim::Stats& stats, std::map<int, uint64_t>* peakBytes) {
  static const std::regex re(R"(array\.pe\[(\d+)\]\.(.*))");
  std::map<std::string, uint64_t> sums;
  for (const auto& [name, c] : stats.counters()) {
    std::smatch m;
    if (!std::regex_match(name, m, re)) continue;
    const std::string rest = m[2];
    sums[rest] += c.value();
    if (peakBytes && rest.size() > 11 && rest.compare(rest.size() - 11, 11, ".peak_bytes") == 0)
      (*peakBytes)[std::stoi(m[1])] += c.value();
  }
  return sums;
}

bool endsWith(const std::string& s, const std::string& suffix) {
  return s.size() >= suffix.size() && s.compare(s.size() - suffix.size(), suffix.size(), suffix) == 0;
}

std::string csvOf(const nlohmann::json& j, const std::string& prefix = "") {
  std::string out;
  for (auto it = j.begin(); it != j.end(); ++it) {
    const std::string key = prefix.empty() ? it.key() : prefix + "." + it.key();
    if (it->is_object()) out += csvOf(*it, key);
    else if (it->is_number() || it->is_boolean() || it->is_string()) out += key + "," + (it->is_string() ? it->get<std::string>() : it->dump()) + "\n";
  }
  return out;
}

}  // namespace

int runSim(const SimArgs& args) {
  auto overrides = args.scene.overrides;
  if (args.scene.method) overrides.push_back("render.method=\"" + *args.scene.method + "\"");
  if (args.pes) overrides.push_back(fmt::format("arch.pes={}", *args.pes));
  const Scene scene = loadScene(args.scene.scene, overrides);
  const rtl::ArchParams arch = archParams(scene);
  std::optional<rtl::FaultSpec> fault;
  if (!args.fault.empty()) fault = parseFault(args.fault);
  const rtl::Waveform wave = parseWaveform(args);
  if (fault && fault->pe >= arch.pes) throw Error(fmt::format("--inject-fault {}: PE {} does not exist (P = {})", args.fault, fault->pe, arch.pes));

  const Volume volume = loadVolume(scene.volume, scene.datapath.voxel_bits);
  const Method method = scene.render.method;
  const FrameSetup frame = prepareFrame(scene, volume, method);
  std::fprintf(stderr, "ercube sim: %s, %dx%dx%d, %s-major, e_z %.3g, %zu regions, %d PEs\n", methodName(method).c_str(),
               volume.size.x, volume.size.y, volume.size.z, axisName(frame.geometry.major_axis).c_str(), frame.geometry.e_z,
               frame.geometry.regions.size(), arch.pes);
  const GoldenResult golden = renderGolden(frame, scene.render.threads);

  const rtl::Program program = arrayProgram(frame);
  rtl::Array array(program, arch, rtl::skewVolume(volume.voxels, volume.size.x, volume.size.y, volume.size.z, arch.pes));
  const bool tty = isatty(fileno(stderr));
  const rtl::ArrayResult run = array.run(wave, fault, sim::kNever, [&](sim::Cycle c) {
    if (tty) std::fprintf(stderr, "\r  simulating: cycle %llu", static_cast<unsigned long long>(c));
  });
  if (tty) std::fprintf(stderr, "\r%40s\r", "");

  // Bit-exact comparison of the baseplanes.
  bool exact = run.width == golden.baseplane.width && run.height == golden.baseplane.height;
  std::string mismatch;
  if (!exact) mismatch = fmt::format("baseplane sizes differ: array {}x{}, golden {}x{}", run.width, run.height, golden.baseplane.width, golden.baseplane.height);
  int64_t differing = 0;
  for (int y = 0; exact || (mismatch.empty() && y < run.height); ++y) {
    if (y >= run.height) break;
    for (int x = 0; x < run.width; ++x) {
      const auto& a = run.baseplane[size_t(y) * run.width + x];
      const auto& g = golden.baseplane.at(x, y);
      if (a[0] == g[0] && a[1] == g[1] && a[2] == g[2] && a[3] == g[3]) continue;
      if (differing++ == 0) {
        const Level& front = frame.plan.levels.front();
        mismatch = fmt::format("first difference at baseplane pixel ({}, {}) = ray ({}, {}) of region 0: array RGBA "
                               "({}, {}, {}, {}), golden ({}, {}, {}, {}); read from pe[{}]",
                               x, y, x + front.m_lo, y + front.n_lo, a[0], a[1], a[2], a[3], g[0], g[1], g[2], g[3],
                               run.baseplane_pe[size_t(y) * run.width + x]);
      }
    }
    exact = differing == 0;
  }
  exact = exact && differing == 0 && mismatch.empty();

  // Report.
  std::map<int, uint64_t> peakBytes;
  const auto sums = sumOverPes(run.stats, &peakBytes);
  auto sum = [&](const std::string& name) { auto it = sums.find(name); return it == sums.end() ? uint64_t{0} : it->second; };
  nlohmann::json report = geometryReport(frame.geometry, method, scene.render.base_rate);
  report["command"] = "sim";
  report["scene"] = scene.source;
  report["bit_exact"] = exact;
  report["differing_rays"] = differing;
  if (!mismatch.empty()) report["first_difference"] = mismatch;
  if (!run.fault.empty()) report["fault_injected"] = run.fault;
  report["pes"] = arch.pes;
  report["cycles"] = run.cycles;
  report["samples"] = sum("interp.samples");
  report["samples_total"] = golden.counts.samples;
  report["samples_per_slice"] = golden.counts.samples_per_slice;
  report["samples_per_pe_cycle"] = run.cycles ? double(sum("interp.samples")) / (double(arch.pes) * run.cycles) : 0.0;
  report["cycles_over_samples_per_pe"] = sum("interp.samples") ? double(run.cycles) * arch.pes / double(sum("interp.samples")) : 0.0;
  nlohmann::json perRegion = nlohmann::json::array();
  {
    // Cycles spent in each region, front to back, from when the last PE finished each level.
    const int L = int(run.level_end.size());
    const bool b2f = program.backToFront();
    for (int i = 0; i < L; ++i) {
      const int prev = b2f ? i + 1 : i - 1;
      const sim::Cycle start = (prev >= 0 && prev < L) ? run.level_end[size_t(prev)] : 0;
      perRegion.push_back(run.level_end[size_t(i)] >= start ? run.level_end[size_t(i)] - start : 0);
    }
  }
  report["cycles_per_region"] = perRegion;
  nlohmann::json util, stalls;
  for (const char* st : {"memory", "fetch", "gradient", "interp", "classify", "shade", "composite", "merge", "link", "readout"}) {
    util[st] = run.cycles ? double(sum(std::string(st) + ".busy")) / (double(arch.pes) * run.cycles) : 0.0;
    for (const auto& [name, v] : sums)
      if (name.rfind(std::string(st) + ".stall.", 0) == 0 && v > 0) stalls[name.substr(std::string(st).size() + 1 + 6).insert(0, std::string(st) + ".")] = v;
  }
  report["utilization"] = util;
  report["stall_cycles"] = stalls.is_null() ? nlohmann::json::object() : stalls;
  report["voxel_reads"] = sum("memory.reads");
  report["link_words"] = {{"right", sum("link.words_right")}, {"left", sum("link.words_left")}};
  report["link_relays"] = sum("link.relayed");
  report["ray_hops"] = sum("composite.ray_hops");
  uint64_t reads = 0, writes = 0;
  for (const auto& [name, v] : sums) {
    if (name == "memory.reads") continue;
    if (endsWith(name, ".reads")) reads += v;
    if (endsWith(name, ".writes")) writes += v;
  }
  report["buffer_reads"] = reads;
  report["buffer_writes"] = writes;
  uint64_t memWords = 0;
  for (size_t k = 0; k < size_t(arch.pes); ++k) memWords += rtl::skewedModuleWords(volume.size.x, volume.size.y, volume.size.z, arch.pes);
  uint64_t regWords = 0;
  for (const auto& l : program.levels) regWords += 4 + 7 * l.slices.size();
  const uint64_t lutWords = 4 * program.classification.size() + 2 * program.shading.size();
  report["host_io_words"] = memWords + uint64_t(arch.pes) * (lutWords + regWords) + 4 * uint64_t(run.width) * run.height;
  uint64_t peak = 0;
  for (const auto& [pe, b] : peakBytes) peak = std::max(peak, b);
  report["peak_buffer_bytes_per_pe"] = peak + 2 * lutWords;  // buffers plus the two LUTs
  report["sim_seconds"] = run.sim_seconds;
  report["simulated_cycles_per_s"] = run.sim_seconds > 0 ? double(run.cycles) / run.sim_seconds : 0.0;
  report["golden_seconds"] = golden.counts.seconds;
  report["baseplane_size"] = {run.width, run.height};

  // Output.
  std::filesystem::create_directories(args.out);
  rtl::ArrayResult shown = run;
  FixedBaseplane arrayPlane;
  arrayPlane.width = run.width;
  arrayPlane.height = run.height;
  for (const auto& r : run.baseplane) arrayPlane.rays.push_back({uint32_t(r[0]), uint32_t(r[1]), uint32_t(r[2]), uint32_t(r[3])});
  const OIIO::ImageBuf plane = baseplaneImage(arrayPlane, golden.bits);
  writeImage(finalImage(plane, frame.geometry, scene.camera, frame.plan), args.out / "image.png");
  writeImage(plane, args.out / "baseplane.png");
  writeTextFile(toToml(scene), args.out / "scene.toml");
  writeTextFile(report.dump(2) + "\n", args.out / "report.json");
  writeTextFile("key,value\n" + csvOf(report), args.out / "report.csv");
  writeTextFile(run.stats.toJson().dump(1) + "\n", args.out / "stats.json");

  std::printf("%s on %d PEs: %llu cycles (%.2f x samples/P), %s, %.2f s simulated (%.0f cycles/s)\n", methodName(method).c_str(),
              arch.pes, static_cast<unsigned long long>(run.cycles), report["cycles_over_samples_per_pe"].get<double>(),
              exact ? "bit-exact with the golden model" : "DIFFERS from the golden model", run.sim_seconds,
              report["simulated_cycles_per_s"].get<double>());
  if (!run.fault.empty()) std::printf("fault injected: %s\n", run.fault.c_str());
  std::printf("wrote %s/{image.png, baseplane.png, scene.toml, report.json, report.csv, stats.json}\n", args.out.string().c_str());
  if (!exact) {
    std::fprintf(stderr, "ercube sim: %s (%lld rays differ)\n", mismatch.c_str(), static_cast<long long>(differing));
    return kExitMismatch;
  }
  return 0;
}

}  // namespace ercube
