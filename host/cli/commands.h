#pragma once
// The subcommands of `ercube`. Each returns the process exit code; user errors are thrown as
// ercube::Error and reported by main().
#include <cstdint>
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

namespace ercube {

struct SceneArgs {
  std::filesystem::path scene;         // empty: the embedded default scene
  std::vector<std::string> overrides;  // -p key=value
  std::optional<std::string> method;   // --method
};

struct RenderArgs {
  SceneArgs scene;
  bool reference = false;
  std::filesystem::path out = "out/render";
};
int runRender(const RenderArgs& args);

struct InfoArgs {
  SceneArgs scene;
  bool json = false;
  bool arch = false;  // --arch: the [arch] key table (docs/scene-format.md), nothing else
};
int runInfo(const InfoArgs& args);

struct SimArgs {
  SceneArgs scene;
  std::optional<int> pes;     // --pes (overrides arch.pes)
  std::filesystem::path vcd;  // --vcd FILE
  std::string trace;          // --trace SIGNALS (comma-separated name fragments)
  std::string window;         // --window A:B
  std::string fault;          // --inject-fault SPEC
  bool reference = false;     // --reference
  unsigned threads = 1;       // --threads (the array's PE groups on threads)
  std::filesystem::path out = "out/sim";
};
int runSim(const SimArgs& args);

struct SweepArgs {
  std::filesystem::path sweep;  // the sweep file
  int jobs = 0;                 // --jobs (0: all cores)
  std::string shard;            // --shard I/N
  std::filesystem::path out;    // --out (default out/sweep/<sweep file stem>)
};
int runSweepCommand(const SweepArgs& args);

struct SweepMergeArgs {
  std::vector<std::filesystem::path> dirs;
  std::filesystem::path out;
};
int runSweepMerge(const SweepMergeArgs& args);

struct RegressArgs {
  bool update = false;            // --update: rewrite the records from this run
  std::filesystem::path records;  // --records FILE (default <root>/traces/golden/records.json)
  std::filesystem::path scenes;   // --scenes DIR (default <root>/traces/scenes/regress)
};
int runRegress(const RegressArgs& args);  // host/cli/cmd_regress.cpp

struct DifftestArgs {
  uint64_t seed = 1;         // --seed: case i uses seed + i
  int count = 100;           // --count
  int jobs = 0;              // --jobs (0: all cores)
  std::string fault;         // --inject-fault SPEC (every case should then fail)
  bool list = false;         // --list: print the cases as ercube sim commands, run nothing
  unsigned sim_threads = 1;  // --sim-threads: also run each case on T threads, compare
  std::filesystem::path out = "out/difftest";
};
int runDifftest(const DifftestArgs& args);  // host/cli/cmd_difftest.cpp

struct FaultsArgs {
  SceneArgs scene;
  int count = 100;    // --count
  uint64_t seed = 1;  // --seed
  int jobs = 0;       // --jobs (0: all cores)
  std::string sites;  // --sites LIST (default: every per-kind site)
  std::filesystem::path out = "out/faults";
};
int runFaults(const FaultsArgs& args);  // host/cli/cmd_faults.cpp

// The folder that holds traces/: the working folder when `marker` (a folder under it) is there,
// else the source tree ercube was built from (compiled in), so that `ercube regress` and
// `ercube bench` find their scenes when run from anywhere.
std::filesystem::path sourceTree(const std::filesystem::path& marker);  // host/cli/source_tree.cpp

struct BenchArgs {
  std::vector<int> sizes{64, 128, 256};  // --sizes: N of the N³ scenes (--scaling: the N table)
  bool sizes_given = false;
  std::vector<std::string> volumes;  // --volumes (default checker, neuron, mri-head)
  std::vector<int> threads;          // --threads (default 1 and 0 = all cores)
  bool sim = false;                  // --sim: the array at every size, not only <= sim_max_size
  int sim_max_size = 64;             // --sim-max-size
  int pes = 64;                      // --pes: P of the array cases
  unsigned sim_threads = 1;          // --sim-threads: the array cases' threads (ercube sim --threads)
  bool pes_given = false;
  bool scaling = false;                                 // --scaling: cost against N, P, missing rays, an empty volume
  int scaling_pes = 16;                                 // --scaling-pes: P of the N table and the two light scenes
  int scaling_n = 64;                                   // --scaling-n: N of the P table and the two light scenes
  std::vector<int> scaling_p{1, 4, 16, 64, 256, 1024};  // --scaling-p
  int repeat = 1;                                       // --repeat: best of R runs per case
  bool quick = false;                                   // --quick: checker and neuron, one thread, P = 4
  std::filesystem::path json, csv;                      // --json FILE, --csv FILE ("-": standard output)
};
int runBench(const BenchArgs& args);  // host/cli/cmd_bench.cpp

}  // namespace ercube
