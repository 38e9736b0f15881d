// ercube regress: run every regression scene (traces/scenes/regress/*.toml) on the array and hold
// its figures to the records in traces/golden/records.json. One line per scene: OK, or each field
// that differs as old -> new. Exit 1 on any difference, missing or stale record, or a run that is
// not bit-exact with the golden model; --update rewrites the records from this run instead.
//
// Default paths: <root>/traces/scenes/regress and <root>/traces/golden/records.json, where <root>
// is the current directory when it holds traces/scenes/regress, else the source tree ercube was
// built from (ERCUBE_SOURCE_DIR, compiled in).
#include <algorithm>
#include <cstdio>
#include <fstream>
#include <sstream>

#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include "host/cli/commands.h"
#include "host/util/error.h"
#include "host/output/image.h"
#include "host/driver/run.h"

namespace ercube {
namespace {

namespace fs = std::filesystem;

// The recorded figures of one run. nlohmann::json keeps keys sorted: a stable order for diffs.
nlohmann::json recordOf(const nlohmann::json& report) {
  nlohmann::json r;
  r["baseplane_checksum"] = report["baseplane_checksum"];
  r["bit_exact"] = report["bit_exact"];
  r["cycles"] = report["cycles"];
  r["cycles_load"] = report["cycles_load"];
  r["cycles_render"] = report["cycles_render"];
  r["cycles_readout"] = report["cycles_readout"];
  r["host_io_words"] = report["host_io_words"];
  r["samples"] = report["samples"];
  r["voxel_reads"] = report["voxel_reads"];
  r["link_words_right"] = report["link_words"]["right"];
  r["link_words_left"] = report["link_words"]["left"];
  r["buffer_reads"] = report["buffer_reads"];
  r["buffer_writes"] = report["buffer_writes"];
  r["peak_buffer_bytes_per_pe"] = report["peak_buffer_bytes_per_pe"];
  return r;
}

nlohmann::json readRecords(const fs::path& file, bool mayBeMissing) {
  std::ifstream in(file);
  if (!in) {
    if (mayBeMissing) return nlohmann::json::object();
    throw Error(fmt::format("{}: cannot open the records (run ercube regress --update to create them)", file.string()),
                kExitNoInput);
  }
  try {
    nlohmann::json j = nlohmann::json::parse(in);
    if (!j.is_object())
      throw Error(fmt::format("{}: expected one JSON object keyed by scene file name", file.string()));
    return j;
  } catch (const nlohmann::json::parse_error& e) {
    throw Error(fmt::format("{}: {}", file.string(), e.what()));
  }
}

// The regression scenes of a folder, sorted by name.
std::vector<fs::path> regressionScenes(const fs::path& scenes) {
  if (!fs::is_directory(scenes)) throw Error(fmt::format("{}: no such scene folder", scenes.string()), kExitNoInput);
  std::vector<fs::path> files;
  for (const auto& e : fs::directory_iterator(scenes))
    if (e.is_regular_file() && e.path().extension() == ".toml") files.push_back(e.path());
  std::sort(files.begin(), files.end());
  if (files.empty()) throw Error(fmt::format("{}: no regression scenes (*.toml)", scenes.string()), kExitNoInput);
  return files;
}

// Each field where the record `rec` of scene `name` differs from the old records, as
// " key old -> new;". Returns false when the scene has no record or any field differs.
bool matchesRecord(const nlohmann::json& old, const std::string& name, const nlohmann::json& rec, std::string& line) {
  if (!old.contains(name)) {
    line += " no record;";
    return false;
  }
  bool same = true;
  const nlohmann::json& o = old[name];
  for (auto it = rec.begin(); it != rec.end(); ++it) {
    const bool has = o.contains(it.key());
    if (has && o[it.key()] == it.value()) continue;
    line += fmt::format(" {} {} -> {};", it.key(), has ? o[it.key()].dump() : "(none)", it.value().dump());
    same = false;
  }
  for (auto it = o.begin(); it != o.end(); ++it)
    if (!rec.contains(it.key())) {
      line += fmt::format(" {} {} -> (none);", it.key(), it.value().dump());
      same = false;
    }
  return same;
}

// What one run over the scenes found.
struct RegressRun {
  nlohmann::json fresh = nlohmann::json::object();  // this run's records
  int failures = 0, notExact = 0;
};

// Runs one scene, prints its line (OK, or what differs) and adds its record to `run`.
void regressScene(const fs::path& file, const nlohmann::json& old, bool update, RegressRun& run) {
  const std::string name = file.filename().string();
  const Scene scene = loadScene(file, {});
  const auto s = simulateScene(scene, SimOptions{});
  const nlohmann::json rec = recordOf(s->report);
  run.fresh[name] = rec;
  std::string line;
  bool bad = !s->bit_exact;
  run.notExact += !s->bit_exact;
  if (!s->bit_exact)
    line += fmt::format(" NOT BIT-EXACT ({} rays differ: {});", s->differing_rays, s->first_difference);
  if (!matchesRecord(old, name, rec, line)) bad = true;
  if (bad) {
    ++run.failures;
    if (!line.empty() && line.back() == ';') line.pop_back();
    std::printf("%-4s %s:%s\n", update ? "UPD" : "DIFF", name.c_str(), line.c_str());
  } else {
    std::printf("OK   %s (%llu cycles, checksum %s)\n", name.c_str(),
                static_cast<unsigned long long>(rec["cycles"].get<uint64_t>()),
                rec["baseplane_checksum"].get<std::string>().c_str());
  }
  std::fflush(stdout);
}

// --update: the records rewritten from this run, unless a scene is not bit-exact.
int writeRecords(const RegressRun& run, const fs::path& recordsFile, size_t scenes) {
  if (run.notExact) {
    std::printf("%d scenes are not bit-exact with the golden model: records not written\n", run.notExact);
    return kExitFailure;
  }
  if (!recordsFile.parent_path().empty()) fs::create_directories(recordsFile.parent_path());
  writeTextFile(run.fresh.dump(2) + "\n", recordsFile);
  std::printf("wrote %s (%zu records, %d changed)\n", recordsFile.string().c_str(), scenes, run.failures);
  return 0;
}

}  // namespace

int runRegress(const RegressArgs& args) {
  const fs::path root = sourceTree(fs::path("traces") / "scenes" / "regress");
  const fs::path scenes = args.scenes.empty() ? root / "traces" / "scenes" / "regress" : args.scenes;
  const fs::path recordsFile = args.records.empty() ? root / "traces" / "golden" / "records.json" : args.records;
  const std::vector<fs::path> files = regressionScenes(scenes);

  const nlohmann::json old = readRecords(recordsFile, args.update);
  RegressRun run;
  std::printf("ercube regress: %zu scenes in %s against %s\n", files.size(), scenes.string().c_str(),
              recordsFile.string().c_str());
  for (const fs::path& file : files) regressScene(file, old, args.update, run);
  for (auto it = old.begin(); it != old.end(); ++it)
    if (!run.fresh.contains(it.key())) {
      ++run.failures;
      std::printf("%-4s %s: stale record (no such scene)\n", args.update ? "DROP" : "DIFF", it.key().c_str());
    }
  if (args.update) return writeRecords(run, recordsFile, files.size());
  if (run.failures) {
    std::printf("%d of %zu scenes differ from the records (ercube regress --update rewrites them on purpose)\n",
                run.failures, files.size());
    return kExitFailure;
  }
  std::printf("all %zu scenes match the records\n", files.size());
  return 0;
}

}  // namespace ercube
