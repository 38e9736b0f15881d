// ercube sim: program the array, run it cycle by cycle, and hold its baseplane to the golden
// model bit for bit.
#include <cstdio>
#include <regex>
#include <sstream>

#include <fmt/format.h>

#include "host/cli/commands.h"
#include "host/util/error.h"
#include "host/output/image.h"
#include "host/util/interrupt.h"
#include "host/output/report.h"
#include "host/driver/run.h"

namespace ercube {

Scene sceneFrom(const SceneArgs& a, std::vector<std::string> extra);

// SITE[@CYCLE][:PE][/BIT], SITE one of rtl::faultSites() (the bit's range depends on the frame's
// widths and is checked in runSim).
rtl::FaultSpec parseFault(const std::string& spec) {
  static const std::regex re(R"(([a-z.]+)(?:@(\d{1,18}))?(?::(\d{1,4}))?(?:/(\d{1,2}))?)");
  std::smatch m;
  const rtl::FaultSite* site = nullptr;
  if (!std::regex_match(spec, m, re) || !(site = rtl::faultSiteNamed(m[1]))) {
    std::string names;
    for (const rtl::FaultSite& s : rtl::faultSites()) {
      if (!names.empty()) names += "|";
      names += s.name;
    }
    throw Error(
        fmt::format("--inject-fault {}: expected SITE[@CYCLE][:PE][/BIT] with SITE one of {}, e.g. link@2000:3/7", spec,
                    names),
        kExitUsage);
  }
  rtl::FaultSpec f;
  f.where = site->where;
  if (m[2].matched) f.cycle = std::stoull(m[2]);
  if (m[3].matched) f.pe = std::stoi(m[3]);
  // Bare `link` or `buffer`: the general site, which picks a word that reaches the frame.
  f.choose = !m[2].matched && !m[3].matched && !m[4].matched;
  if (m[4].matched) f.bit = std::stoi(m[4]);
  return f;
}

namespace {

rtl::Waveform parseWaveform(const SimArgs& a) {
  rtl::Waveform w;
  w.file = a.vcd.string();
  if ((!a.trace.empty() || !a.window.empty()) && w.file.empty())
    throw Error("--trace and --window need --vcd FILE", kExitUsage);
  std::stringstream ss(a.trace);
  for (std::string s; std::getline(ss, s, ',');)
    if (!s.empty()) w.signals.push_back(s);
  if (!a.window.empty()) {
    static const std::regex re(R"((\d+):(\d+))");
    std::smatch m;
    if (!std::regex_match(a.window, m, re) || std::stoull(m[1]) >= std::stoull(m[2]))
      throw Error(fmt::format("--window {}: expected A:B with A < B, e.g. 0:10000", a.window), kExitUsage);
    w.begin = std::stoull(m[1]);
    w.end = std::stoull(m[2]);
  }
  return w;
}

SimOptions simOptions(const SimArgs& args) {
  SimOptions options;
  if (!args.fault.empty()) options.fault = parseFault(args.fault);
  options.waveform = parseWaveform(args);
  options.reference = args.reference;
  options.progress = true;
  options.threads = args.threads;
  return options;
}

// The waveform is written as the array runs: check it can be, and drop it on Ctrl-C.
void prepareWaveformFile(const std::filesystem::path& vcd) {
  checkOutputFolder(vcd.parent_path());
  std::error_code ec;
  if (std::filesystem::is_directory(vcd, ec))
    throw Error(fmt::format("--vcd {}: is a folder, expected a file name", vcd.string()), kExitUsage);
  removeOnInterrupt(vcd);
}

// The run's cycles and verdict, and what space leaping and early termination left out.
void printRun(const Scene& scene, const SimOutcome& s) {
  const auto& rep = s.report;
  std::printf(
      "%s on %d PEs: %llu cycles (load %llu, render %llu = %.2f x samples/P, readout %llu), %s, %.2f s "
      "simulated (%.0f cycles/s%s)\n",
      methodName(scene.render.method).c_str(), rep["pes"].get<int>(), static_cast<unsigned long long>(s.run.cycles),
      static_cast<unsigned long long>(s.run.cycles_load), static_cast<unsigned long long>(s.run.cycles_render),
      rep["cycles_over_samples_per_pe"].get<double>(), static_cast<unsigned long long>(s.run.cycles_readout),
      s.bit_exact ? "bit-exact with the golden model" : "DIFFERS from the golden model", s.run.sim_seconds,
      rep["simulated_cycles_per_s"].get<double>(),
      s.run.threads > 1 ? fmt::format(" on {} threads", s.run.threads).c_str() : "");
  if (rep.contains("space_leaping")) {
    // The render's ratio above counts the samples taken; say what leaping left out.
    const auto& l = rep["space_leaping"];
    const double leapt = l["array_samples_leapt"].get<double>(), taken = rep["samples"].get<double>();
    std::printf(
        "space leaping: %.0f of %.0f samples leapt (%.0f %%), %llu voxel reads saved; table %llu bytes a PE, "
        "%llu load words\n",
        leapt, leapt + taken, leapt + taken > 0 ? 100 * leapt / (leapt + taken) : 0.0,
        static_cast<unsigned long long>(l["array_voxels_leapt"].get<uint64_t>()),
        static_cast<unsigned long long>(l["table_bytes_per_pe"].get<uint64_t>()),
        static_cast<unsigned long long>(l["table_load_words"].get<uint64_t>()));
  }
  if (rep.contains("early_termination")) {
    const auto& t = rep["early_termination"];
    const double skipped = t["array_samples_not_issued"].get<double>(), issued = rep["samples"].get<double>();
    std::printf(
        "early termination: %llu rays terminated; %.0f of %.0f samples not issued (%.0f %%); table %llu "
        "bytes a PE\n",
        static_cast<unsigned long long>(t["rays_terminated"].get<uint64_t>()), skipped, skipped + issued,
        skipped + issued > 0 ? 100 * skipped / (skipped + issued) : 0.0,
        static_cast<unsigned long long>(t["table_bytes_per_pe"].get<uint64_t>()));
  }
}

// A frame that differs fails; so does a fault that struck and left the frame bit-exact, or never
// struck: neither is a pass.
int simExitCode(const SimOutcome& s, const SimOptions& options) {
  if (!s.bit_exact) {
    std::fprintf(stderr, "ercube sim: %s (%lld rays differ)\n", s.first_difference.c_str(),
                 static_cast<long long>(s.differing_rays));
    return kExitMismatch;
  }
  if (s.fault_outcome == "masked") {
    std::fprintf(stderr, "ercube sim: the fault struck (%s) but was masked: the frame is bit-exact\n",
                 s.run.fault.c_str());
    return kExitFaultMasked;
  }
  if (s.fault_outcome == "did-not-strike") {
    std::fprintf(stderr, "ercube sim: the fault did not strike (no %s word at or after cycle %llu%s)\n",
                 rtl::faultSiteName(options.fault->where), static_cast<unsigned long long>(options.fault->cycle),
                 options.fault->pe >= 0 ? fmt::format(" on pe[{}]", options.fault->pe).c_str() : "");
    return kExitFaultDidNotStrike;
  }
  return 0;
}

}  // namespace

int runSim(const SimArgs& args) {
  std::vector<std::string> extra;
  if (args.pes) extra.push_back(fmt::format("arch.pes={}", *args.pes));
  const Scene scene = sceneFrom(args.scene, extra);
  const SimOptions options = simOptions(args);
  checkOutputFolder(args.out);  // before the work, not after it
  if (!args.vcd.empty()) prepareWaveformFile(args.vcd);
  // Bad input fails before anything is printed: the only stderr line is then the error.
  auto s = simulateScene(scene, options);
  printWarnings(s->render->warnings);
  s->report["command"] = "sim";
  writeSimOutputs(*s, args.out);
  printRun(scene, *s);
  if (!s->run.fault.empty()) std::printf("fault injected: %s\n", s->run.fault.c_str());
  if (options.fault) std::printf("fault outcome: %s\n", s->fault_outcome.c_str());
  std::printf("wrote %s/: image.png, baseplane.png, scene.toml, report.json, report.csv, stats.json%s\n",
              args.out.string().c_str(), args.reference ? ", reference.png, difference.png" : "");
  return simExitCode(*s, options);
}

}  // namespace ercube
