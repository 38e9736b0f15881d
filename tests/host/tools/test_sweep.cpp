// ercube sweep: grid expansion, stable point ids, resume, shards and merge, sweep-file errors.
#include <algorithm>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "host/util/error.h"
#include "host/tools/sweep.h"

namespace fs = std::filesystem;
using namespace ercube;

namespace {

fs::path tempDir(const std::string& name) {
  const fs::path d = fs::temp_directory_path() / ("ercube_test_sweep_" + name + "_" + std::to_string(::getpid()));
  fs::remove_all(d);
  fs::create_directories(d);
  return d;
}

fs::path writeSweep(const fs::path& dir, const std::string& body) {
  const fs::path f = dir / "sweep.toml";
  std::ofstream(f) << body;
  return f;
}

// The tiny scene every sweep here runs on.
const std::string kTinySet = R"(
[set]
volume.size = [16, 16, 16]
camera.eye = [8.0, 8.0, -8.0]
camera.look_at = [8.0, 8.0, 8.0]
camera.image = [16, 16]
)";

const std::string kTiny = "reference = false\n" + kTinySet + R"([grid]
render.method = ["under", "er"]
arch.pes = [2, 4]
)";

std::string readText(const fs::path& f) {
  std::ifstream in(f);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

std::vector<std::string> splitCsv(const std::string& line) {
  std::vector<std::string> out;
  std::string cur;
  bool q = false;
  for (char c : line) {
    if (c == '"')
      q = !q;
    else if (c == ',' && !q) {
      out.push_back(cur);
      cur.clear();
    } else
      cur += c;
  }
  out.push_back(cur);
  return out;
}

// results.csv without the timing columns.
std::string deterministicCsv(const fs::path& f) {
  std::stringstream in(readText(f));
  std::string line, out;
  std::vector<bool> keep;
  while (std::getline(in, line)) {
    const auto cells = splitCsv(line);
    if (keep.empty())
      for (const auto& c : cells) {
        bool timing = false;
        for (const auto& t : timingColumns()) timing |= c == t;
        keep.push_back(!timing);
      }
    for (size_t i = 0; i < cells.size(); ++i)
      if (i < keep.size() && keep[i]) out += cells[i] + ",";
    out += "\n";
  }
  return out;
}

// results.csv as its header and rows of cells; col() finds a column by name.
struct Results {
  std::vector<std::string> head;
  std::vector<std::vector<std::string>> rows;
  size_t col(const std::string& name) const {
    const size_t i = size_t(std::find(head.begin(), head.end(), name) - head.begin());
    EXPECT_LT(i, head.size()) << name;
    return i;
  }
};

Results readResults(const fs::path& f) {
  std::stringstream in(readText(f));
  std::string line;
  Results r;
  if (std::getline(in, line)) r.head = splitCsv(line);
  while (std::getline(in, line)) r.rows.push_back(splitCsv(line));
  return r;
}

SweepRunOptions quiet(const fs::path& out, int shard = 0, int shards = 1) {
  SweepRunOptions o;
  o.out = out;
  o.jobs = 2;
  o.quiet = true;
  o.shard = shard;
  o.shards = shards;
  return o;
}

}  // namespace

TEST(Sweep, GridExpandsToTheCartesianProductWithStableIds) {
  const fs::path d = tempDir("grid");
  const SweepSpec a = loadSweep(writeSweep(d, kTiny));
  ASSERT_EQ(a.points.size(), 4u);
  EXPECT_EQ(a.keys, (std::vector<std::string>{"arch.pes", "render.method"}));
  EXPECT_EQ(a.points[1].values[1].second, "\"er\"");  // strings go into overrides quoted
  EXPECT_EQ(a.points[2].values[0].second, "4");
  const auto& o = a.points[3].overrides;
  EXPECT_NE(std::find(o.begin(), o.end(), "render.threads=1"), o.end());
  EXPECT_NE(std::find(o.begin(), o.end(), "volume.size=[ 16, 16, 16 ]"), o.end());
  const SweepSpec b = loadSweep(writeSweep(d, kTiny));
  for (size_t i = 0; i < 4; ++i) EXPECT_EQ(a.points[i].id, b.points[i].id);
  EXPECT_NE(a.points[0].id, a.points[1].id);
  fs::remove_all(d);
}

// Swept floats are written as the shortest text that reads back as the same double, in the
// point's values, its overrides and the progress line: 0.95, not 0.94999999999999996; and stay
// floats (1.0, not 1).
TEST(Sweep, FloatValuesAreShortAndStayFloats) {
  const fs::path d = tempDir("floats");
  const SweepSpec s = loadSweep(writeSweep(d, "reference = false\n" + kTinySet + R"([grid]
render.early_termination = [0.95, 0.98, 1.0]
)"));
  ASSERT_EQ(s.points.size(), 3u);
  EXPECT_EQ(s.points[0].values[0].second, "0.95");
  EXPECT_EQ(s.points[1].values[0].second, "0.98");
  EXPECT_EQ(s.points[2].values[0].second, "1.0");
  const auto& o = s.points[0].overrides;
  EXPECT_NE(std::find(o.begin(), o.end(), "render.early_termination=0.95"), o.end());
  fs::remove_all(d);
}

TEST(Sweep, ResumeRunsOnlyTheMissingPoint) {
  const fs::path d = tempDir("resume");
  const SweepSpec s = loadSweep(writeSweep(d, kTiny));
  auto r = runSweep(s, quiet(d / "out"));
  EXPECT_EQ(r.ran, 4);
  EXPECT_EQ(r.failed, 0);
  const std::string before = deterministicCsv(d / "out" / "results.csv");
  fs::remove(d / "out" / "points" / (s.points[2].id + ".json"));
  r = runSweep(s, quiet(d / "out"));
  EXPECT_EQ(r.ran, 1);
  EXPECT_EQ(r.skipped, 3);
  EXPECT_EQ(deterministicCsv(d / "out" / "results.csv"), before);
  EXPECT_TRUE(fs::exists(d / "out" / "points" / (s.points[0].id + ".scene.toml")));
  fs::remove_all(d);
}

// A point file another executable wrote (another commit, another model) is run again, so that a
// resumed sweep never mixes two builds' figures; one with no build recorded (older files) too.
TEST(Sweep, PointFilesOfAnotherBuildAreRunAgain) {
  const fs::path d = tempDir("rebuild");
  const SweepSpec s = loadSweep(writeSweep(d, kTiny));
  auto r = runSweep(s, quiet(d / "out"));
  EXPECT_EQ(r.ran, 4);
  ASSERT_FALSE(ercube::buildId().empty());
  const std::string before = deterministicCsv(d / "out" / "results.csv");
  auto rewrite = [&](const SweepPoint& p, auto change) {
    const fs::path f = d / "out" / "points" / (p.id + ".json");
    std::ifstream in(f);
    nlohmann::json j = nlohmann::json::parse(in);
    in.close();
    EXPECT_EQ(j["build"], ercube::buildId());
    change(j);
    std::ofstream(f) << j.dump();
  };
  rewrite(s.points[1], [](nlohmann::json& j) { j["build"] = "0123456789abcdef"; });
  rewrite(s.points[3], [](nlohmann::json& j) { j.erase("build"); });
  r = runSweep(s, quiet(d / "out"));
  EXPECT_EQ(r.ran, 2);
  EXPECT_EQ(r.stale, 2);
  EXPECT_EQ(r.skipped, 2);
  EXPECT_EQ(deterministicCsv(d / "out" / "results.csv"), before);
  r = runSweep(s, quiet(d / "out"));  // now every file is this build's
  EXPECT_EQ(r.ran, 0);
  EXPECT_EQ(r.stale, 0);
  fs::remove_all(d);
}

TEST(Sweep, ShardsMergeIntoTheUnshardedResults) {
  const fs::path d = tempDir("shard");
  const SweepSpec s = loadSweep(writeSweep(d, kTiny));
  runSweep(s, quiet(d / "all"));
  auto r0 = runSweep(s, quiet(d / "s0", 0, 2));
  auto r1 = runSweep(s, quiet(d / "s1", 1, 2));
  EXPECT_EQ(r0.total, 2);
  EXPECT_EQ(r1.total, 2);
  EXPECT_EQ(mergeSweeps({d / "s0", d / "s1"}, d / "merged"), 0);
  const std::string all = deterministicCsv(d / "all" / "results.csv");
  EXPECT_EQ(deterministicCsv(d / "merged" / "results.csv"), all);
  EXPECT_EQ(std::count(all.begin(), all.end(), '\n'), 5);
  EXPECT_NE(all.find("cycles"), std::string::npos);
  EXPECT_THROW(parseShard("2/2"), Error);
  EXPECT_THROW(parseShard("a/b"), Error);
  EXPECT_EQ(parseShard("1/8"), (std::pair<int, int>{1, 8}));
  fs::remove_all(d);
}

// The golden model's baselines (novins, er-box, over-bartlett) run in a sweep too: samples, error
// and golden seconds, with the array's columns empty, so one map can hold every method.
TEST(Sweep, GoldenOnlyMethodsFillTheGoldenColumns) {
  const fs::path d = tempDir("golden");
  const SweepSpec s = loadSweep(writeSweep(d, "reference = true\n" + kTinySet + R"([grid]
render.method = ["er", "novins", "er-box", "over-bartlett"]
)"));
  const auto r = runSweep(s, quiet(d / "out"));
  EXPECT_EQ(r.failed, 0);
  const Results res = readResults(d / "out" / "results.csv");
  auto col = [&](const std::string& name) { return res.col(name); };
  for (const auto& c : res.rows) {
    SCOPED_TRACE(c[col("method")]);
    EXPECT_GT(std::stoll(c[col("samples")]), 0);
    EXPECT_GT(std::stod(c[col("rmse")]), 0);
    EXPECT_GE(std::stod(c[col("golden_seconds")]), 0);
    EXPECT_TRUE(c[col("error")].empty());
    EXPECT_EQ(c[col("cycles")].empty(), c[col("method")] != "er");  // the array ran er only
  }
  EXPECT_EQ(res.rows.size(), 4u);
  fs::remove_all(d);
}

// With render.space_leaping a point fills the leap.* columns: the array's samples leapt and
// voxel reads saved, the table's blocks, bytes a PE and load words. They add up against the
// point without leaping.
TEST(Sweep, LeapingPointsFillTheLeapColumns) {
  const fs::path d = tempDir("leap");
  const SweepSpec s = loadSweep(writeSweep(d, "reference = false\n" + kTinySet + R"(volume.generator = "neuron"
render.method = "er"
[grid]
render.space_leaping = [false, true]
arch.leap_block = [4]
)"));
  const auto r = runSweep(s, quiet(d / "out"));
  EXPECT_EQ(r.failed, 0);
  const Results res = readResults(d / "out" / "results.csv");
  auto col = [&](const std::string& name) { return res.col(name); };
  const auto& rows = res.rows;
  ASSERT_EQ(rows.size(), 2u);
  const auto& off = rows[0][col("render.space_leaping")] == "false" ? rows[0] : rows[1];
  const auto& on = &off == &rows[0] ? rows[1] : rows[0];
  auto num = [&](const std::vector<std::string>& row, const char* name) { return std::stoll(row[col(name)]); };
  EXPECT_TRUE(off[col("leap.samples_leapt")].empty());
  EXPECT_GT(num(on, "leap.samples_leapt"), 0);
  EXPECT_EQ(num(on, "samples") + num(on, "leap.samples_leapt"), num(off, "samples"));
  EXPECT_EQ(num(on, "voxel_reads") + num(on, "leap.voxels_leapt"), num(off, "voxel_reads"));
  EXPECT_GT(num(on, "leap.transparent_blocks"), 0);
  EXPECT_LE(num(on, "leap.transparent_blocks"), num(on, "leap.blocks"));
  // The capacity holds the table (the auto-sized memories move as well: leaping moves anchors
  // and the PEs where rays retire, so the two points differ by more than the table).
  EXPECT_GT(num(on, "capacity_bytes_per_pe"), num(on, "leap.table_bytes_per_pe"));
  EXPECT_GT(num(on, "cycles_load"), num(off, "cycles_load"));
  EXPECT_LT(num(on, "cycles_render"), num(off, "cycles_render"));
  EXPECT_EQ(on[col("bit_exact")], "true");
  fs::remove_all(d);
}

TEST(Sweep, FailedPointsAreRecordedAndTheRestRuns) {
  const fs::path d = tempDir("fail");
  // A raw volume of the wrong length fails when it is read (ercube::Error), inside the run. (A
  // missing file fails sooner, when the sweep is loaded.)
  std::ofstream(d / "nonexistent.raw") << "abc";
  const SweepSpec s = loadSweep(
      writeSweep(d, std::string(kTiny) + "volume.file = [\"\", \"" + (d / "nonexistent.raw").string() + "\"]\n"));
  ASSERT_EQ(s.points.size(), 8u);
  const auto r = runSweep(s, quiet(d / "out"));
  EXPECT_EQ(r.ran, 8);
  EXPECT_EQ(r.failed, 4);
  EXPECT_NE(readText(d / "out" / "results.csv").find("nonexistent"), std::string::npos);
  fs::remove_all(d);
}

TEST(Sweep, BadSweepFilesNameTheFileAndKey) {
  const fs::path d = tempDir("bad");
  auto message = [&](const std::string& body) {
    try {
      loadSweep(writeSweep(d, body));
    } catch (const Error& e) {
      return std::string(e.what());
    }
    return std::string("no error");
  };
  const std::string f = (d / "sweep.toml").string();
  EXPECT_NE(message("[grid]\ncamera.fov = [90.0]\n").find(f + ": grid.camera.fov"), std::string::npos);
  EXPECT_NE(message("[grid]\narch.pes = 4\n").find(f + ": grid.arch.pes: expected a non-empty array"),
            std::string::npos);
  EXPECT_NE(message("[grid]\narch.bogus = [1]\n").find(f + ": grid.arch.bogus"), std::string::npos);
  EXPECT_NE(message("[[points]]\narch.pes = 2000\n").find(f + ": points[0].arch.pes"), std::string::npos);
  EXPECT_NE(message("gird = 1\n").find(f + ": gird: unknown key"), std::string::npos);
  EXPECT_NE(message("base = \"missing.toml\"\n").find(f + ": base: no such scene file"), std::string::npos);
  EXPECT_NE(message("clock_mhz = -1\n").find(f + ": clock_mhz"), std::string::npos);
  EXPECT_NE(message("energy = \"nope.toml\"\n").find("nope.toml: no such energy table"), std::string::npos);
  EXPECT_NE(loadSweep(writeSweep(d, "energy = \"" ERCUBE_SOURCE_DIR "/traces/energy/horowitz45nm.toml\"\n"))
                .energy.source.find("Horowitz"),
            std::string::npos);
  fs::remove_all(d);
}
