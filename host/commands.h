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
  std::filesystem::path scene;          // empty: the embedded default scene
  std::vector<std::string> overrides;   // -p key=value
  std::optional<std::string> method;    // --method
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
};
int runInfo(const InfoArgs& args);

struct SimArgs {
  SceneArgs scene;
  std::optional<int> pes;             // --pes (overrides arch.pes)
  std::filesystem::path vcd;          // --vcd FILE
  std::string trace;                  // --trace SIGNALS (comma-separated name fragments)
  std::string window;                 // --window A:B
  std::string fault;                  // --inject-fault SPEC
  bool reference = false;             // --reference
  std::filesystem::path out = "out/sim";
};
int runSim(const SimArgs& args);

struct SweepArgs {
  std::filesystem::path sweep;        // the sweep file
  int jobs = 0;                       // --jobs (0: all cores)
  std::string shard;                  // --shard I/N
  std::filesystem::path out;          // --out (default out/sweep/<sweep file stem>)
};
int runSweepCommand(const SweepArgs& args);

struct SweepMergeArgs {
  std::vector<std::filesystem::path> dirs;
  std::filesystem::path out;
};
int runSweepMerge(const SweepMergeArgs& args);

struct RegressArgs {
  bool update = false;                // --update: rewrite the records from this run
  std::filesystem::path records;      // --records FILE (default <root>/traces/golden/records.json)
  std::filesystem::path scenes;       // --scenes DIR (default <root>/traces/scenes/regress)
};
int runRegress(const RegressArgs& args);  // host/cmd_regress.cpp

struct DifftestArgs {
  uint64_t seed = 1;                  // --seed: case i uses seed + i
  int count = 100;                    // --count
  int jobs = 0;                       // --jobs (0: all cores)
  std::string fault;                  // --inject-fault SPEC (every case should then fail)
  bool list = false;                  // --list: print the cases as ercube sim commands, run nothing
  std::filesystem::path out = "out/difftest";
};
int runDifftest(const DifftestArgs& args);  // host/cmd_difftest.cpp

}  // namespace ercube
