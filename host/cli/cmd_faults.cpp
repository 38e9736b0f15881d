// ercube faults: a fault campaign. One clean run of the scene gives its render cycles; then N
// single-bit faults, each at a random site, cycle, PE and bit drawn from the seed, each run
// through the array and classified as the bit-exact check sees it (detected, masked, hang,
// did-not-strike). Every fault's result is its own file in OUT/faults/, written when the fault
// has run, so an interrupted campaign resumes where it stopped; faults.csv and summary.csv are
// written from all of them at the end (docs/verification.md).
#include <atomic>
#include <fstream>
#include <chrono>
#include <cstdio>
#include <map>
#include <mutex>
#include <random>
#include <sstream>
#include <thread>

#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include "host/cli/commands.h"
#include "host/util/error.h"
#include "host/output/image.h"
#include "host/util/interrupt.h"
#include "host/driver/run.h"

namespace ercube {

Scene sceneFrom(const SceneArgs& a, std::vector<std::string> extra);  // host/cli/cmd_sim.cpp

namespace fs = std::filesystem;

namespace {

using Clock = std::chrono::steady_clock;

struct PlannedFault {
  int index = 0;
  rtl::FaultSpec spec;
};

std::vector<const rtl::FaultSite*> campaignSites(const std::string& list, const num::Datapath& dp) {
  std::vector<const rtl::FaultSite*> sites;
  if (list.empty()) {
    // The per-kind sites the frame has; the general `link` and `buffer` choose their word, which
    // a random campaign should not.
    for (const rtl::FaultSite& s : rtl::faultSites())
      if (std::string(s.name) != "link" && std::string(s.name) != "buffer" && rtl::faultFieldBits(s.where, dp) > 0)
        sites.push_back(&s);
    return sites;
  }
  std::stringstream ss(list);
  for (std::string name; std::getline(ss, name, ',');) {
    const rtl::FaultSite* s = rtl::faultSiteNamed(name);
    if (!s) throw Error(fmt::format("--sites: unknown site '{}' (ercube sim --help lists them)", name), kExitUsage);
    if (rtl::faultFieldBits(s->where, dp) == 0)
      throw Error(
          fmt::format(
              "--sites: this frame has no field for site '{}' (it needs render.classification = \"preintegrated\")",
              name),
          kExitUsage);
    sites.push_back(s);
  }
  if (sites.empty()) throw Error("--sites: expected at least one site", kExitUsage);
  return sites;
}

// Fault i of the campaign: a function of the seed and i alone, so that a resumed or re-run
// campaign injects the same faults.
PlannedFault planFault(uint64_t seed, int i, const std::vector<const rtl::FaultSite*>& sites, sim::Cycle cycles,
                       int pes, const num::Datapath& dp) {
  std::mt19937_64 rng(seed * 0x9E3779B97F4A7C15ull + uint64_t(i));
  PlannedFault f;
  f.index = i;
  f.spec.where = sites[rng() % sites.size()]->where;
  f.spec.cycle = cycles > 0 ? rng() % cycles : 0;
  f.spec.pe = int(rng() % uint64_t(pes));
  f.spec.bit = int(rng() % uint64_t(rtl::faultFieldBits(f.spec.where, dp)));
  return f;
}

nlohmann::json runFault(const Scene& scene, const PlannedFault& f) {
  SimOptions options;
  options.fault = f.spec;
  const auto s = simulateScene(scene, options);
  return {{"index", f.index},
          {"site", rtl::faultSiteName(f.spec.where)},
          {"cycle", f.spec.cycle},
          {"pe", f.spec.pe},
          {"bit", f.spec.bit},
          {"outcome", s->fault_outcome},
          {"struck_cycle",
           s->run.fault_cycle == sim::kNever ? nlohmann::json(nullptr) : nlohmann::json(s->run.fault_cycle)},
          {"differing_rays", s->differing_rays},
          {"what", s->run.fault},
          {"detail", s->first_difference}};
}

std::string csvField(const std::string& s) {
  if (s.find_first_of(",\"\n") == std::string::npos) return s;
  std::string q = "\"";
  for (char c : s) q += c == '"' ? std::string("\"\"") : std::string(1, c);
  return q + "\"";
}

// What the clean run tells the campaign: the render cycles the faults are drawn from, and the PEs.
struct CleanRun {
  sim::Cycle cycles = 0;
  int pes = 0;
};

// The clean run: the frame must be bit-exact before faults mean anything, and its render
// cycles bound the cycles the faults are drawn from.
CleanRun runClean(const Scene& scene) {
  const auto clean = simulateScene(scene, SimOptions{});
  if (!clean->bit_exact)
    throw Error(fmt::format("{}: the clean run is not bit-exact ({}); a fault campaign needs a frame that passes",
                            scene.source, clean->first_difference),
                kExitMismatch);
  return {clean->run.cycles_render, clean->report["pes"].get<int>()};
}

fs::path faultFile(const fs::path& dir, int i) { return dir / fmt::format("{:06}.json", i); }

// Every fault of the campaign, its result where OUT/faults/ already holds it, and the ones to run.
struct Campaign {
  std::vector<PlannedFault> planned;
  std::vector<nlohmann::json> results;
  std::vector<int> todo;
  int resumed = 0;
};

// Reads fault f's file of an earlier run into `result`; true when it is this campaign's fault.
bool readEarlierResult(const fs::path& file, const PlannedFault& f, nlohmann::json& result) {
  if (!fs::exists(file)) return false;
  try {
    std::ifstream in(file);
    result = nlohmann::json::parse(in);
    if (result.value("site", "") == rtl::faultSiteName(f.spec.where) &&
        result.value("cycle", sim::Cycle(0)) == f.spec.cycle)
      return true;
  } catch (const std::exception&) {}
  // A file from another campaign (other seed or scene) or a broken one: run it again.
  return false;
}

Campaign planCampaign(const FaultsArgs& args, const std::vector<const rtl::FaultSite*>& sites, const CleanRun& clean,
                      const num::Datapath& dp, const fs::path& dir) {
  Campaign c;
  c.results.resize(size_t(args.count));
  for (int i = 0; i < args.count; ++i) {
    c.planned.push_back(planFault(args.seed, i, sites, clean.cycles, clean.pes, dp));
    if (readEarlierResult(faultFile(dir, i), c.planned.back(), c.results[size_t(i)])) {
      ++c.resumed;
      continue;
    }
    c.todo.push_back(i);
  }
  return c;
}

// Runs the campaign's remaining faults on `jobs` threads, each result written to its file as soon
// as it is known; the first error stops the others and is thrown here.
void runRemainingFaults(const Scene& scene, Campaign& c, const fs::path& dir, int jobs) {
  std::atomic<size_t> next{0};
  std::atomic<int> done{0};
  std::mutex mu;
  std::exception_ptr error;
  const auto t0 = Clock::now();
  auto worker = [&] {
    for (size_t k; !interrupted() && (k = next++) < c.todo.size();) {
      const int i = c.todo[k];
      try {
        nlohmann::json r = runFault(scene, c.planned[size_t(i)]);
        writeTextFile(r.dump() + "\n", faultFile(dir, i));
        c.results[size_t(i)] = std::move(r);
      } catch (...) {
        std::lock_guard lock(mu);
        if (!error) error = std::current_exception();
        next = c.todo.size();
        return;
      }
      const int n = ++done;
      if (n % 50 == 0 || n == int(c.todo.size())) {
        std::lock_guard lock(mu);
        std::fprintf(stderr, "ercube faults: %d/%zu run, %.1f s\n", n, c.todo.size(),
                     std::chrono::duration<double>(Clock::now() - t0).count());
      }
    }
  };
  std::vector<std::thread> threads;
  for (int j = 0; j < jobs; ++j) threads.emplace_back(worker);
  for (auto& t : threads) t.join();
  if (error) std::rethrow_exception(error);
}

struct Tally {
  int injected = 0, struck = 0, detected = 0, masked = 0, hang = 0, missed = 0;
  void add(const std::string& outcome) {
    ++injected;
    struck += outcome != "did-not-strike";
    detected += outcome == "detected";
    masked += outcome == "masked";
    hang += outcome == "hang";
    missed += outcome == "did-not-strike";
  }
};

struct Tallies {
  std::map<std::string, Tally> bySite;
  Tally all;
};

// faults.csv: one row per fault; and the tally per site as the rows go by.
std::string faultsCsv(const std::vector<nlohmann::json>& results, Tallies& tallies) {
  std::string csv = "index,site,cycle,pe,bit,outcome,struck_cycle,differing_rays,what\n";
  for (const nlohmann::json& r : results) {
    const std::string site = r["site"], outcome = r["outcome"];
    csv += fmt::format("{},{},{},{},{},{},{},{},{}\n", r["index"].get<int>(), site, r["cycle"].get<uint64_t>(),
                       r["pe"].get<int>(), r["bit"].get<int>(), outcome,
                       r["struck_cycle"].is_null() ? "" : std::to_string(r["struck_cycle"].get<uint64_t>()),
                       r["differing_rays"].get<int64_t>(), csvField(r["what"].get<std::string>()));
    tallies.bySite[site].add(outcome);
    tallies.all.add(outcome);
  }
  return csv;
}

// Prints the tally per site and returns it as summary.csv.
std::string printSummary(const Tallies& tallies, sim::Cycle cleanCycles) {
  std::string summary = "site,injected,struck,detected,masked,hang,did_not_strike,clean_cycles_render\n";
  std::printf("%-20s %8s %8s %8s %8s %8s %8s\n", "site", "injected", "struck", "detected", "masked", "hang", "missed");
  auto row = [&](const std::string& name, const Tally& t) {
    summary += fmt::format("{},{},{},{},{},{},{},{}\n", name, t.injected, t.struck, t.detected, t.masked, t.hang,
                           t.missed, cleanCycles);
    std::printf("%-20s %8d %8d %8d %8d %8d %8d\n", name.c_str(), t.injected, t.struck, t.detected, t.masked, t.hang,
                t.missed);
  };
  for (const auto& [name, t] : tallies.bySite) row(name, t);
  row("all", tallies.all);
  return summary;
}

}  // namespace

int runFaults(const FaultsArgs& args) {
  const Scene scene = sceneFrom(args.scene, {});
  const auto sites = campaignSites(args.sites, scene.datapath);
  checkOutputFolder(args.out);
  const fs::path dir = args.out / "faults";
  fs::create_directories(dir);

  const CleanRun clean = runClean(scene);
  Campaign campaign = planCampaign(args, sites, clean, scene.datapath, dir);
  std::fprintf(
      stderr, "ercube faults: clean run %llu render cycles on %d PEs; %d faults, %d already done, %zu to run\n",
      static_cast<unsigned long long>(clean.cycles), clean.pes, args.count, campaign.resumed, campaign.todo.size());

  const int cores = int(std::max(1u, std::thread::hardware_concurrency()));
  const int jobs =
      std::max(1, std::min<int>(args.jobs > 0 ? args.jobs : cores, int(std::max<size_t>(1, campaign.todo.size()))));
  runRemainingFaults(scene, campaign, dir, jobs);
  throwIfInterrupted();  // what ran is in OUT/faults/: the next run resumes

  Tallies tallies;
  const std::string csv = faultsCsv(campaign.results, tallies);
  const std::string summary = printSummary(tallies, clean.cycles);
  std::printf("clean run: %llu render cycles on %d PEs (%s); per-fault rows in %s\n",
              static_cast<unsigned long long>(clean.cycles), clean.pes, scene.source.c_str(),
              (args.out / "faults.csv").string().c_str());
  writeTextFile(csv, args.out / "faults.csv");
  writeTextFile(summary, args.out / "summary.csv");
  return 0;
}

}  // namespace ercube
