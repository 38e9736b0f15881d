// ercube: a cycle-accurate simulator of a Cube-style perspective volume-rendering array.
#include <cstdio>
#include <exception>
#include <new>
#include <string_view>

#include <CLI/CLI.hpp>

#include "host/cli/commands.h"
#include "host/util/error.h"
#include "host/util/huge_pages.h"
#include "host/util/interrupt.h"

namespace {

bool isArrayCommand(std::string_view command) {
  for (const char* c : {"sim", "sweep", "bench", "difftest", "faults", "regress"})
    if (command == c) return true;
  return false;
}

void addSceneOptions(CLI::App* cmd, ercube::SceneArgs& a) {
  // The scene loader reports a missing file itself, in the one-line "ercube: FILE: ..." form.
  cmd->add_option("scene", a.scene, "scene file (TOML); the embedded default scene when omitted");
  cmd->add_option("-p,--param", a.overrides, "override a scene key, e.g. -p camera.eye=[128,128,-64]");
  cmd->add_option("--method", a.method, "under | over | er | er-f2b | novins | er-box (same as -p render.method=...)");
}

// Each subcommand: its options, bound to its arguments.
CLI::App* addRenderCommand(CLI::App& app, ercube::RenderArgs& render) {
  auto* renderCmd = app.add_subcommand("render", "render a scene with the golden model and write images and a report");
  addSceneOptions(renderCmd, render.scene);
  renderCmd->add_flag("--reference", render.reference, "also render the high-quality reference and report the error");
  renderCmd->add_option("--out", render.out, "output folder")->capture_default_str();
  return renderCmd;
}

CLI::App* addInfoCommand(CLI::App& app, ercube::InfoArgs& info) {
  auto* infoCmd = app.add_subcommand("info", "print the geometry and predicted sample counts without rendering");
  addSceneOptions(infoCmd, info.scene);
  infoCmd->add_flag("--json", info.json, "one JSON object on standard output");
  infoCmd->add_flag("--arch", info.arch, "print every [arch] key (default, range, unit, meaning) as a Markdown table");
  return infoCmd;
}

CLI::App* addSimCommand(CLI::App& app, ercube::SimArgs& simArgs) {
  auto* simCmd =
      app.add_subcommand("sim", "run the cycle-accurate PE array and check it bit for bit against the golden model");
  addSceneOptions(simCmd, simArgs.scene);
  simCmd->add_option("--pes", simArgs.pes, "number of PEs (overrides arch.pes)")->check(CLI::Range(1, 1024));
  simCmd->add_option("--vcd", simArgs.vcd, "write a VCD waveform (stage valid/stall signals, first 10000 cycles)");
  simCmd->add_option("--trace", simArgs.trace, "comma-separated fragments of the signal names to trace");
  simCmd->add_option("--window", simArgs.window, "cycle window A:B of the waveform");
  simCmd->add_option("--inject-fault", simArgs.fault,
                     "flip one bit: SITE[@CYCLE][:PE][/BIT]; SITE is link, buffer, link.voxel, link.record, link.ray, "
                     "link.contribution, link.token, queue, memory.records, memory.composite, memory.accumulators, "
                     "memory.readout or register");
  simCmd->add_flag("--reference", simArgs.reference, "also render the high-quality reference and report the error");
  simCmd
      ->add_option("--threads", simArgs.threads,
                   "simulate the array on T threads (contiguous groups of PEs; the same cycles and frame for every T)")
      ->capture_default_str()
      ->check(CLI::Range(1, 1024));
  simCmd->add_option("--out", simArgs.out, "output folder")->capture_default_str();
  return simCmd;
}

CLI::App* addSweepCommand(CLI::App& app, ercube::SweepArgs& sweep) {
  auto* sweepCmd = app.add_subcommand(
      "sweep",
      "run an architecture-exploration sweep (docs/exploration.md); resumes where it stopped (points another build "
      "ran are run again)");
  sweepCmd->add_option("sweep", sweep.sweep, "sweep file (TOML)")->required();
  sweepCmd->add_option("--jobs,-j", sweep.jobs, "points run in parallel (default: all cores)")
      ->check(CLI::Range(1, 4096));
  sweepCmd->add_option("--shard", sweep.shard, "run only slice I of N (points with index mod N == I), e.g. 3/8");
  sweepCmd->add_option("--out", sweep.out, "output folder (default out/sweep/<sweep file name>)");
  return sweepCmd;
}

CLI::App* addMergeCommand(CLI::App& app, ercube::SweepMergeArgs& sweepMerge) {
  auto* mergeCmd =
      app.add_subcommand("sweep-merge", "merge the output folders of sharded sweep runs into one results.csv/json");
  mergeCmd->add_option("dirs", sweepMerge.dirs, "sweep output folders")->required();
  mergeCmd->add_option("--out", sweepMerge.out, "merged output folder")->required();
  return mergeCmd;
}

CLI::App* addRegressCommand(CLI::App& app, ercube::RegressArgs& regress) {
  auto* regressCmd = app.add_subcommand(
      "regress", "run the regression scenes and compare cycles, counts and baseplane checksums with the records");
  regressCmd->add_flag("--update", regress.update, "rewrite the records from this run (on purpose)");
  regressCmd->add_option("--records", regress.records,
                         "records file (default traces/golden/records.json under the current directory if it "
                         "holds traces/scenes/regress, else under the source tree)");
  regressCmd->add_option("--scenes", regress.scenes, "scene folder (default traces/scenes/regress, found likewise)");
  return regressCmd;
}

CLI::App* addDifftestCommand(CLI::App& app, ercube::DifftestArgs& difftest) {
  auto* difftestCmd = app.add_subcommand(
      "difftest", "random small scenes through the array and the golden model, bit for bit; shrinks a failing case");
  difftestCmd->add_option("--seed", difftest.seed, "first case's seed (case i uses SEED + i)")->capture_default_str();
  difftestCmd->add_option("--count", difftest.count, "number of cases")
      ->capture_default_str()
      ->check(CLI::Range(1, 100000000));
  difftestCmd->add_option("--jobs,-j", difftest.jobs, "cases run in parallel (default: all cores)")
      ->check(CLI::Range(1, 4096));
  difftestCmd->add_option(
      "--inject-fault", difftest.fault,
      "flip one bit in every case (the check must catch it): SITE[@CYCLE][:PE][/BIT], as for ercube sim");
  difftestCmd->add_flag("--list", difftest.list,
                        "print each case and the ercube sim command that runs it; run nothing");
  difftestCmd
      ->add_option("--sim-threads", difftest.sim_threads,
                   "also run each case's array on T threads: any difference from one thread (cycles, counters, "
                   "baseplane) is a mismatch")
      ->capture_default_str()
      ->check(CLI::Range(1, 64));
  difftestCmd->add_option("--out", difftest.out, "output folder (summary.json, shrunk failing scenes)")
      ->capture_default_str();
  return difftestCmd;
}

CLI::App* addFaultsCommand(CLI::App& app, ercube::FaultsArgs& faults) {
  auto* faultsCmd = app.add_subcommand("faults",
                                       "a fault campaign: N single-bit faults at random sites, cycles, PEs and bits, "
                                       "each classified; resumes where it stopped");
  addSceneOptions(faultsCmd, faults.scene);
  faultsCmd->add_option("--count", faults.count, "number of faults")
      ->capture_default_str()
      ->check(CLI::Range(1, 10000000));
  faultsCmd->add_option("--seed", faults.seed, "the campaign's seed (fault i is drawn from SEED and i)")
      ->capture_default_str();
  faultsCmd->add_option("--jobs,-j", faults.jobs, "faults run in parallel (default: all cores)")
      ->check(CLI::Range(1, 4096));
  faultsCmd->add_option("--sites", faults.sites,
                        "comma-separated sites (default: every per-kind site, as for --inject-fault)");
  faultsCmd->add_option("--out", faults.out, "output folder (faults/, faults.csv, summary.csv)")->capture_default_str();
  return faultsCmd;
}

CLI::App* addBenchCommand(CLI::App& app, ercube::BenchArgs& bench) {
  auto* benchCmd = app.add_subcommand("bench",
                                      "measure golden-model and array speed and peak memory per scene, each case in "
                                      "its own process (docs/performance.md)");
  benchCmd->add_option("--sizes", bench.sizes, "N of the N³ checker and neuron scenes")
      ->delimiter(',')
      ->capture_default_str()
      ->check(CLI::Range(4, 1024));
  benchCmd
      ->add_option("--volumes", bench.volumes,
                   "checker, checker-shaded (every sample visible), neuron, mri-head (default all; mri-head skipped "
                   "when absent)")
      ->delimiter(',');
  benchCmd->add_option("--threads", bench.threads, "golden-model thread counts (0: all cores; default 1,0)")
      ->delimiter(',')
      ->check(CLI::Range(0, 256));
  benchCmd->add_flag("--sim", bench.sim, "run the array at every size (256³ on 64 PEs: about a minute)");
  benchCmd
      ->add_option("--sim-max-size", bench.sim_max_size, "without --sim, run the array only up to this N (0: never)")
      ->capture_default_str();
  benchCmd->add_option("--pes", bench.pes, "P of the array cases")->capture_default_str()->check(CLI::Range(1, 1024));
  benchCmd->add_option("--sim-threads", bench.sim_threads, "threads of the array cases (ercube sim --threads)")
      ->capture_default_str()
      ->check(CLI::Range(1, 1024));
  benchCmd->add_flag("--scaling", bench.scaling,
                     "the array's cost against N (--sizes, default 32..256) and P, a missing view and an empty volume");
  benchCmd->add_option("--scaling-pes", bench.scaling_pes, "P of the N table and the light scenes")
      ->capture_default_str()
      ->check(CLI::Range(1, 1024));
  benchCmd->add_option("--scaling-n", bench.scaling_n, "N of the P table and the light scenes")
      ->capture_default_str()
      ->check(CLI::Range(4, 1024));
  benchCmd->add_option("--scaling-p", bench.scaling_p, "P values of the P table")
      ->delimiter(',')
      ->capture_default_str()
      ->check(CLI::Range(1, 1024));
  benchCmd->add_option("--repeat", bench.repeat, "best of R runs per case")
      ->capture_default_str()
      ->check(CLI::Range(1, 100));
  benchCmd->add_flag("--quick", bench.quick, "checker and neuron only, one thread, P = 4 (a smoke run)");
  benchCmd->add_option("--json", bench.json, "write every case's figures as JSON (- for standard output)");
  benchCmd->add_option("--csv", bench.csv, "write every case's figures as CSV (- for standard output)");
  return benchCmd;
}
}  // namespace

int main(int argc, char** argv) {
  // First: the commands that run the array may execute ercube again with huge pages for the heap
  // (host/util/huge_pages.h), which take up to a fifth off the array's time. The others are short, and a
  // second start of the process (265 shared libraries: about 0.3 s) would cost them more.
  if (argc > 1 && isArrayCommand(argv[1])) ercube::useHugePages(argv);
  CLI::App app{"ercube: cycle-accurate simulator of a Cube-style ER-Perspective volume-rendering array"};
  app.require_subcommand(1);
  app.set_version_flag("--version", "ercube 0.1.0");

  ercube::RenderArgs render;
  CLI::App* renderCmd = addRenderCommand(app, render);
  ercube::InfoArgs info;
  CLI::App* infoCmd = addInfoCommand(app, info);
  ercube::SimArgs simArgs;
  CLI::App* simCmd = addSimCommand(app, simArgs);
  ercube::SweepArgs sweep;
  CLI::App* sweepCmd = addSweepCommand(app, sweep);
  ercube::SweepMergeArgs sweepMerge;
  CLI::App* mergeCmd = addMergeCommand(app, sweepMerge);
  ercube::RegressArgs regress;
  CLI::App* regressCmd = addRegressCommand(app, regress);
  ercube::DifftestArgs difftest;
  CLI::App* difftestCmd = addDifftestCommand(app, difftest);
  ercube::FaultsArgs faults;
  CLI::App* faultsCmd = addFaultsCommand(app, faults);
  ercube::BenchArgs bench;
  CLI::App* benchCmd = addBenchCommand(app, bench);
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    if (e.get_exit_code() == 0) return app.exit(e);  // --help, --version
    // One line, like every other error (CLI11 would add a second one).
    std::fprintf(stderr, "ercube: %s (see ercube --help)\n", e.what());
    return ercube::kExitUsage;
  }
  // Ctrl-C leaves no half-written output and exits with kExitInterrupted (host/util/interrupt.h).
  ercube::installInterruptHandler();
  try {
    if (*renderCmd) return ercube::runRender(render);
    if (*infoCmd) return ercube::runInfo(info);
    if (*simCmd) return ercube::runSim(simArgs);
    if (*sweepCmd) return ercube::runSweepCommand(sweep);
    if (*mergeCmd) return ercube::runSweepMerge(sweepMerge);
    if (*regressCmd) return ercube::runRegress(regress);
    if (*difftestCmd) return ercube::runDifftest(difftest);
    if (*faultsCmd) return ercube::runFaults(faults);
    if (*benchCmd) {
      bench.sizes_given = benchCmd->count("--sizes") > 0;
      bench.pes_given = benchCmd->count("--pes") > 0;
      return ercube::runBench(bench);
    }
  } catch (const ercube::Error& e) {
    std::fprintf(stderr, "ercube: %s\n", e.what());
    return ercube::interrupted() ? ercube::kExitInterrupted : e.exitCode();
  } catch (const std::bad_alloc&) {
    // The scene limits (docs/scene-format.md, "Limits") keep the buffers below what they allow;
    // this is a machine with less memory than that.
    std::fprintf(stderr,
                 "ercube: out of memory (a smaller volume.size, camera.image or render.base_rate needs less)\n");
    return ercube::kExitFailure;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "ercube: internal error: %s\n", e.what());
    return ercube::kExitFailure;
  }
  return ercube::kExitUsage;
}
