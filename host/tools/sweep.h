#pragma once
// Architecture-exploration sweeps (docs/exploration.md): a sweep file names a base scene, fixed
// overrides and a grid (or a list) of points; every point is one `simulateScene` run whose
// figures, VLSI requirements and energy estimate land in DIR/points/<id>.json and then in
// DIR/results.{csv,json}.
#include <atomic>
#include <filesystem>
#include <string>
#include <utility>
#include <vector>

#include <nlohmann/json.hpp>

namespace ercube {

inline constexpr const char* kErcubeVersion = "0.1.0";

// pJ per action, from a table such as traces/energy/horowitz45nm.toml.
struct EnergyTable {
  std::string source;                      // citation
  std::string file;                        // where it was read from ("<default>" for the embedded copy)
  std::vector<double> sram_bytes;          // SRAM capacities ...
  std::vector<double> sram_read_pj;        // ... and the energy of one 64-bit read at each
  double sram_write_factor = 1.0;          // write energy = read energy x this
  double mult8_pj = 0.2, mult32_pj = 3.1;  // integer multiplies, interpolated as a power of the width
  double add8_pj = 0.03, add32_pj = 0.1;
  double link_word_pj = 6.4;          // one word over one neighbour link
  double dram_pj_64bit = 1950;        // voxel memory is DRAM: one 64-bit access
  std::string voxel_memory = "dram";  // "dram" or "sram" (SRAM of the module's size)

  double sramPj(double capacityBytes, double accessBits) const;  // one access of accessBits
  double multPj(int aBits, int bBits) const;
};
EnergyTable defaultEnergyTable();
EnergyTable loadEnergyTable(const std::filesystem::path& file);  // throws Error naming file and key

struct SweepPoint {
  int index = 0;
  std::vector<std::pair<std::string, std::string>> values;  // swept key -> TOML text of its value
  std::vector<std::string> overrides;                       // everything applied to the base scene
  std::string id;                                           // hash of the resolved override list
};

struct SweepSpec {
  std::filesystem::path file;
  std::filesystem::path base;     // empty: the embedded default scene
  std::vector<std::string> set;   // [set] as key=value
  std::vector<std::string> keys;  // swept keys, in order of first appearance
  std::vector<SweepPoint> points;
  bool reference = true;
  double clock_mhz = 100;
  EnergyTable energy;
};

// Parses and validates a sweep file; errors read "<file>: <key>: ...".
SweepSpec loadSweep(const std::filesystem::path& file);

struct SweepRunOptions {
  std::filesystem::path out = "out/sweep";
  int jobs = 0;  // 0: all cores
  int shard = 0, shards = 1;
  bool quiet = false;  // no progress output (tests)
};

struct SweepRunResult {
  int total = 0;    // points in this shard
  int ran = 0;      // simulated now
  int skipped = 0;  // already had a point file written by this build
  int stale = 0;    // had a point file of another build, run again (counted in ran too)
  int failed = 0;   // point files holding an "error" (this run's or earlier ones)
};

// Runs the shard's points that have no point file of this build yet (a file written by another
// executable is run again: its figures may come from another model), then writes
// results.{csv,json} of the shard's points.
SweepRunResult runSweep(const SweepSpec& spec, const SweepRunOptions& options);

// A hash of the running executable's bytes (FNV-1a, 16 hex digits; "" where it cannot be read),
// recorded in every point file as "build".
const std::string& buildId();

// Reads every DIR/points/*.json of `dirs` and writes out/results.{csv,json} as one run would.
// Returns the number of failed points.
int mergeSweeps(const std::vector<std::filesystem::path>& dirs, const std::filesystem::path& out);

// "I/N" -> (I, N); throws Error on anything else.
std::pair<int, int> parseShard(const std::string& text);

// Columns of results.csv that change from run to run (timings); everything else is deterministic.
const std::vector<std::string>& timingColumns();

}  // namespace ercube
