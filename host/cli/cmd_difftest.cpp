// ercube difftest: random small scenes through the array and the golden model, bit for bit
// (docs/verification.md). Case i of a run uses seed SEED + i, so `--seed SEED+i --count 1` reruns
// it alone. A failing case is shrunk and written as a scene file that `ercube sim` reruns.
#include <atomic>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <map>
#include <mutex>
#include <thread>

#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include "host/cli/commands.h"
#include "host/tools/difftest.h"
#include "host/util/error.h"
#include "host/output/image.h"
#include "host/scene/scene.h"

namespace ercube {

namespace {

namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;

// How many failing cases are shrunk (each shrink runs up to a few hundred small simulations);
// the others are listed with their seeds.
constexpr int kShrinkAtMost = 3;

struct Tally {
  std::map<std::string, int> by_method, by_side, by_pes;
  int close_eyes = 0, far_eyes = 0, wide_fov = 0, custom_widths = 0, custom_arch = 0, early_termination = 0;
  int inside_eyes = 0, image_levels = 0, leaping = 0;
  int64_t samples = 0, samples_leapt = 0;
  uint64_t cycles = 0;

  void add(const DiffCase& c, const DiffVerdict& v) {
    ++by_method[c.method];
    ++by_side[fmt::format("{}{}", c.positive ? '+' : '-', "xyz"[c.axis])];
    ++by_pes[c.pes == 1 ? "1" : c.pes <= 4 ? "2-4" : c.pes <= 16 ? "5-16" : "17-64"];
    close_eyes += !c.inside && c.ez < 1;
    far_eyes += !c.inside && c.ez > 4 * c.size[c.axis];
    inside_eyes += c.inside;
    image_levels += v.image_level;
    wide_fov += c.fov_deg >= 120;
    custom_widths += c.weight_bits != 0;
    custom_arch += c.link_width != 0;
    early_termination += c.early_termination != 0;
    leaping += c.leap_block != 0;
    samples += v.samples;
    samples_leapt += v.samples_leapt;
    cycles += v.cycles;
  }

  nlohmann::json json() const {
    return {{"by_method", by_method},
            {"by_side", by_side},
            {"by_pes", by_pes},
            {"eye_closer_than_1_voxel", close_eyes},
            {"eye_farther_than_4N", far_eyes},
            {"fov_at_least_120", wide_fov},
            {"random_widths", custom_widths},
            {"random_arch", custom_arch},
            {"early_termination", early_termination},
            {"samples", samples},
            {"eye_inside", inside_eyes},
            {"image_density_front_level", image_levels},
            {"cycles", cycles},
            {"space_leaping", leaping},
            {"samples_leapt", samples_leapt}};
  }
};

const char* kindName(DiffVerdict::Kind k) {
  switch (k) {
    case DiffVerdict::Kind::Match:
      return "match";
    case DiffVerdict::Kind::Mismatch:
      return "mismatch";
    case DiffVerdict::Kind::Failure:
      return "failure";
    case DiffVerdict::Kind::Invalid:
      return "invalid scene";
  }
  return "?";
}

}  // namespace

rtl::FaultSpec parseFault(const std::string& spec);  // host/cli/cmd_sim.cpp

namespace {

// --list: each case's description and the `ercube sim` command that runs it.
void listCases(const std::vector<DiffCase>& cases) {
  for (const DiffCase& c : cases) {
    std::string command = "ercube sim";
    for (const auto& o : caseOverrides(c)) command += " -p '" + o + "'";
    std::printf("%s\n  %s\n", describeCase(c).c_str(), command.c_str());
  }
}

// Runs every case on `jobs` threads, with progress on stderr; returns the verdicts.
std::vector<DiffVerdict> runCases(const std::vector<DiffCase>& cases, const std::optional<rtl::FaultSpec>& fault,
                                  const DifftestArgs& args, int jobs) {
  std::vector<DiffVerdict> verdicts(cases.size());
  const auto t0 = Clock::now();
  std::atomic<size_t> next{0}, done{0}, failed{0};
  std::mutex progressMutex;
  auto worker = [&] {
    for (size_t i; (i = next++) < cases.size();) {
      verdicts[i] = runCase(cases[i], fault, args.sim_threads);
      failed += verdicts[i].kind != DiffVerdict::Kind::Match;
      const size_t n = ++done;
      if (n % 25 == 0 || n == cases.size()) {
        std::lock_guard lock(progressMutex);
        std::fprintf(stderr, "difftest: %zu/%zu cases, %zu failing, %.1f s\n", n, cases.size(), size_t(failed),
                     std::chrono::duration<double>(Clock::now() - t0).count());
      }
    }
  };
  std::vector<std::thread> threads;
  for (int j = 0; j < std::min<int>(jobs, args.count); ++j) threads.emplace_back(worker);
  for (auto& t : threads) t.join();
  return verdicts;
}

// A failing case shrunk to a simpler one that still fails, written as a scene file `ercube sim`
// reruns; the shrunk case, the file and the command go into the failure's entry `f`.
void shrinkAndWrite(const DiffCase& c, const std::optional<rtl::FaultSpec>& fault, const DifftestArgs& args,
                    nlohmann::json& f) {
  std::fprintf(stderr, "difftest: shrinking seed %llu...\n", static_cast<unsigned long long>(c.seed));
  const DiffCase small = shrinkCase(c, [&](const DiffCase& s) { return runCase(s, fault, args.sim_threads).failed(); });
  const fs::path file = args.out / fmt::format("case-{}.toml", c.seed);
  writeTextFile(toToml(loadScene("", caseOverrides(small))), file);
  const std::string rerun =
      fmt::format("ercube sim {}{}{}", file.string(), args.fault.empty() ? "" : " --inject-fault " + args.fault,
                  args.sim_threads > 1 ? fmt::format(" --threads {}", args.sim_threads) : "");
  std::printf("  shrunk to %s\n  wrote %s; rerun: %s\n", describeCase(small).c_str(), file.string().c_str(),
              rerun.c_str());
  f["shrunk"] = describeCase(small);
  f["scene_file"] = file.string();
  f["rerun"] = rerun;
}

// Each failing case on stdout and as an entry of summary.json; the first few shrunk.
nlohmann::json reportFailures(const std::vector<DiffCase>& cases, const std::vector<DiffVerdict>& verdicts,
                              const std::vector<size_t>& failing, const std::optional<rtl::FaultSpec>& fault,
                              const DifftestArgs& args) {
  nlohmann::json failures = nlohmann::json::array();
  int shrunk = 0;
  for (size_t i : failing) {
    const DiffCase& c = cases[i];
    const DiffVerdict& v = verdicts[i];
    nlohmann::json f = {{"seed", c.seed}, {"kind", kindName(v.kind)}, {"detail", v.detail}, {"case", describeCase(c)}};
    std::printf("difftest: case %s: %s: %s\n", describeCase(c).c_str(), kindName(v.kind), v.detail.c_str());
    if (v.kind != DiffVerdict::Kind::Invalid && shrunk++ < kShrinkAtMost) shrinkAndWrite(c, fault, args, f);
    failures.push_back(f);
  }
  return failures;
}

}  // namespace

int runDifftest(const DifftestArgs& args) {
  if (args.count < 1) throw Error(fmt::format("--count {}: expected at least 1", args.count));
  std::optional<rtl::FaultSpec> fault;
  if (!args.fault.empty()) fault = parseFault(args.fault);
  const int jobs = args.jobs > 0 ? args.jobs : int(std::max(1u, std::thread::hardware_concurrency()));

  std::vector<DiffCase> cases(size_t(args.count));
  for (size_t i = 0; i < cases.size(); ++i) cases[i] = randomCase(args.seed + i);
  if (args.list) {
    listCases(cases);
    return 0;
  }

  const auto t0 = Clock::now();
  const std::vector<DiffVerdict> verdicts = runCases(cases, fault, args, jobs);
  const double seconds = std::chrono::duration<double>(Clock::now() - t0).count();

  Tally tally;
  std::vector<size_t> failing;
  for (size_t i = 0; i < cases.size(); ++i) {
    tally.add(cases[i], verdicts[i]);
    if (verdicts[i].kind != DiffVerdict::Kind::Match) failing.push_back(i);
  }

  nlohmann::json summary = {{"seed", args.seed},  {"count", args.count},
                            {"jobs", jobs},       {"injected_fault", args.fault},
                            {"seconds", seconds}, {"coverage", tally.json()}};
  fs::create_directories(args.out);
  summary["failures"] = reportFailures(cases, verdicts, failing, fault, args);
  writeTextFile(summary.dump(2) + "\n", args.out / "summary.json");

  std::printf(
      "difftest: %d cases (seeds %llu..%llu), %zu failing; %lld samples, %llu cycles; %.1f s on %d jobs; "
      "wrote %s\n",
      args.count, static_cast<unsigned long long>(args.seed),
      static_cast<unsigned long long>(args.seed + uint64_t(args.count) - 1), failing.size(),
      static_cast<long long>(tally.samples), static_cast<unsigned long long>(tally.cycles), seconds, jobs,
      (args.out / "summary.json").string().c_str());
  if (failing.empty()) return 0;
  // An invalid scene is a defect of the case generator, not of the array: report it as such.
  for (size_t i : failing)
    if (verdicts[i].kind != DiffVerdict::Kind::Invalid) return kExitMismatch;
  throw Error(fmt::format("difftest: the case generator drew {} scene(s) the loader refused (first: seed {}: {})",
                          failing.size(), cases[failing[0]].seed, verdicts[failing[0]].detail));
}

}  // namespace ercube
