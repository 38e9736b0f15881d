// Determinism (docs/verification.md#determinism): the same scene gives the same bytes and the
// same counts whatever the thread count and however often it is run. The golden model and the
// reference with render.threads = 1 and 2 (and 2 again), the written images and report of
// `ercube render`; `ercube sim` (simulateScene) run twice, its cycles, every counter and every
// written file; a sweep with jobs = 1 and 2, its results.csv without the timing columns.
// Across machines the same holds through the checksums of traces/golden/records.json
// (`ercube regress`).
#include <unistd.h>

#include <algorithm>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <map>
#include <set>
#include <sstream>
#include <string>
#include <vector>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>
#include <OpenImageIO/imagebuf.h>

#include "host/driver/run.h"
#include "host/scene/scene.h"
#include "host/tools/sweep.h"

namespace fs = std::filesystem;
using namespace ercube;

namespace {

// Report keys that hold wall-clock times or rates derived from them; everything else in a
// report is a count, a checksum, a geometry figure or an error measure, and must repeat exactly.
const std::set<std::string> kRenderTimingKeys = {"seconds", "samples_per_second"};
const std::set<std::string> kReferenceTimingKeys = {"seconds"};
// A sim report is the render report plus the array's figures.
const std::set<std::string> kSimTimingKeys = {"seconds", "samples_per_second", "sim_seconds", "simulated_cycles_per_s",
                                              "golden_seconds"};
// Values of the kernel's statistics that are wall-clock measurements (sim/kernel.cpp).
const std::set<std::string> kStatsTimingValues = {"kernel.wall_seconds", "kernel.cycles_per_second",
                                                  "kernel.module_cycles_per_second", "kernel.evaluations_per_second"};

fs::path tempDir(const std::string& name) {
  const fs::path d = fs::temp_directory_path() / ("ercube_test_determinism_" + name + "_" + std::to_string(::getpid()));
  fs::remove_all(d);
  fs::create_directories(d);
  return d;
}

std::string readBytes(const fs::path& f) {
  std::ifstream in(f, std::ios::binary);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

// The pixels of an image as raw float bytes: equal means bit-identical (NaN included).
std::string pixelBytes(const OIIO::ImageBuf& img) {
  const OIIO::ImageSpec& s = img.spec();
  std::vector<float> px(size_t(s.width) * s.height * s.nchannels);
  EXPECT_TRUE(img.get_pixels(img.roi(), OIIO::TypeDesc::FLOAT, px.data()));
  std::string out(px.size() * sizeof(float), '\0');
  std::memcpy(out.data(), px.data(), out.size());
  return out;
}

// `report` without its timing keys (which must be there: the lists above name real keys).
nlohmann::json withoutTiming(nlohmann::json report, const std::set<std::string>& keys) {
  for (const auto& k : keys) {
    EXPECT_TRUE(report.contains(k)) << "timing key " << k << " is not in the report";
    report.erase(k);
  }
  if (report.contains("reference"))
    for (const auto& k : kReferenceTimingKeys) report["reference"].erase(k);
  return report;
}

// The resolved scene without its render.threads line (the one key the runs differ in).
std::string withoutThreads(const std::string& toml) {
  std::stringstream in(toml);
  std::string line, out;
  while (std::getline(in, line))
    if (line.rfind("threads", 0) != 0) out += line + "\n";
  return out;
}

// Every file a run wrote, by name, as bytes; report.json parsed and report.csv / stats.json with
// their timing entries dropped, scene.toml without its threads line.
std::map<std::string, std::string> writtenFiles(const fs::path& dir, const std::set<std::string>& reportTiming) {
  std::map<std::string, std::string> files;
  for (const auto& e : fs::directory_iterator(dir)) {
    const std::string name = e.path().filename().string();
    std::string bytes = readBytes(e.path());
    if (name == "report.json") {
      bytes = withoutTiming(nlohmann::json::parse(bytes), reportTiming).dump(1);
    } else if (name == "stats.json") {
      nlohmann::json j = nlohmann::json::parse(bytes);
      for (const auto& v : kStatsTimingValues) j["values"].erase(v);
      bytes = j.dump(1);
    } else if (name == "report.csv") {
      std::stringstream in(bytes);
      std::string line;
      bytes.clear();
      while (std::getline(in, line)) {
        bool timing = false;
        for (const auto& k : reportTiming) timing |= line.rfind(k + ",", 0) == 0;
        for (const auto& k : kReferenceTimingKeys) timing |= line.rfind("reference." + k + ",", 0) == 0;
        if (!timing) bytes += line + "\n";
      }
    } else if (name == "scene.toml") {
      bytes = withoutThreads(bytes);
    }
    files[name] = bytes;
  }
  return files;
}

void expectSameFiles(const std::map<std::string, std::string>& a, const std::map<std::string, std::string>& b,
                     const std::string& what) {
  ASSERT_EQ(a.size(), b.size()) << what;
  for (const auto& [name, bytes] : a) {
    ASSERT_TRUE(b.count(name)) << what << ": " << name << " missing";
    EXPECT_TRUE(bytes == b.at(name)) << what << ": " << name << " differs (" << bytes.size() << " vs "
                                     << b.at(name).size() << " bytes)";
  }
}

// Wide and shallow, so that every slice has enough samples for the golden model to split its
// rows over two threads (golden.cpp: one thread per 32768 samples of a slice, at least 4 rows
// each), while staying small enough for the sanitizer build.
std::vector<std::string> wideScene(const std::string& method, int threads) {
  return {"volume.size=[256, 256, 6]",
          "camera.eye=[128.0, 128.0, -96.0]",
          "camera.look_at=[128.0, 128.0, 3.0]",
          "camera.fov_deg=110.0",
          "camera.image=[48, 48]",
          "render.method=\"" + method + "\"",
          "render.threads=" + std::to_string(threads)};
}

struct RenderRun {
  std::unique_ptr<RenderOutcome> r;
  std::map<std::string, std::string> files;
};

RenderRun renderAndWrite(const std::vector<std::string>& overrides, const fs::path& out) {
  RenderRun run;
  run.r = renderScene(loadScene("", overrides), true);
  writeRenderOutputs(*run.r, out);
  run.files = writtenFiles(out, kRenderTimingKeys);
  return run;
}

void expectSameRender(const RenderRun& a, const RenderRun& b, const std::string& what) {
  const GoldenResult& ga = a.r->golden;
  const GoldenResult& gb = b.r->golden;
  EXPECT_EQ(ga.baseplane.width, gb.baseplane.width) << what;
  EXPECT_EQ(ga.baseplane.height, gb.baseplane.height) << what;
  EXPECT_TRUE(ga.baseplane.rays == gb.baseplane.rays) << what << ": golden baseplane rays differ";
  EXPECT_EQ(ga.counts.samples, gb.counts.samples) << what;
  EXPECT_EQ(ga.counts.samples_per_slice, gb.counts.samples_per_slice) << what;
  EXPECT_TRUE(pixelBytes(a.r->baseplane) == pixelBytes(b.r->baseplane)) << what << ": baseplane image differs";
  EXPECT_TRUE(pixelBytes(a.r->image) == pixelBytes(b.r->image)) << what << ": final image differs";
  ASSERT_TRUE(a.r->reference && b.r->reference);
  EXPECT_TRUE(pixelBytes(a.r->reference->image) == pixelBytes(b.r->reference->image)) << what << ": reference differs";
  EXPECT_EQ(a.r->reference->mean_depth, b.r->reference->mean_depth) << what;
  EXPECT_EQ(a.r->reference->samples, b.r->reference->samples) << what;
  EXPECT_EQ(withoutTiming(a.r->report, kRenderTimingKeys), withoutTiming(b.r->report, kRenderTimingKeys)) << what;
  expectSameFiles(a.files, b.files, what);
}

// results.csv with the columns named by timingColumns() dropped; also checks that each of them
// is a column of the file.
std::string csvWithoutTiming(const fs::path& f) {
  std::stringstream in(readBytes(f));
  std::string line, out;
  std::vector<bool> keep;
  auto cells = [](const std::string& l) {
    std::vector<std::string> v;
    std::string cur;
    bool q = false;
    for (char c : l) {
      if (c == '"') q = !q;
      if (c == ',' && !q) {
        v.push_back(cur);
        cur.clear();
      } else {
        cur += c;
      }
    }
    v.push_back(cur);
    return v;
  };
  while (std::getline(in, line)) {
    const auto c = cells(line);
    if (keep.empty()) {
      for (const auto& name : c) keep.push_back(std::count(timingColumns().begin(), timingColumns().end(), name) == 0);
      for (const auto& t : timingColumns())
        EXPECT_NE(std::find(c.begin(), c.end(), t), c.end()) << t << " is not a column";
    }
    EXPECT_EQ(c.size(), keep.size()) << line;
    for (size_t i = 0; i < c.size() && i < keep.size(); ++i)
      if (keep[i]) out += c[i] + ",";
    out += "\n";
  }
  return out;
}

}  // namespace

TEST(Determinism, GoldenAndReferenceAreIdenticalAcrossThreadCounts) {
  const fs::path d = tempDir("render");
  const RenderRun one = renderAndWrite(wideScene("er", 1), d / "t1");
  const RenderRun two = renderAndWrite(wideScene("er", 2), d / "t2");
  const RenderRun again = renderAndWrite(wideScene("er", 2), d / "t2again");
  // The scene really splits slices over two threads (see wideScene).
  const auto& perSlice = one.r->golden.counts.samples_per_slice;
  ASSERT_FALSE(perSlice.empty());
  EXPECT_GE(*std::min_element(perSlice.begin(), perSlice.end()), 2 * 32768);
  for (const char* f : {"image.png", "image.exr", "baseplane.png", "baseplane.exr", "reference.png",
                        "reference_depth.exr", "difference.png", "report.json", "scene.toml"})
    EXPECT_TRUE(one.files.count(f)) << f;
  expectSameRender(one, two, "threads 1 vs 2");
  expectSameRender(two, again, "threads 2, twice");
  // With the same thread count even the resolved scene file is byte for byte the same.
  EXPECT_EQ(readBytes(d / "t2" / "scene.toml"), readBytes(d / "t2again" / "scene.toml"));
  fs::remove_all(d);
}

TEST(Determinism, NovinsIsIdenticalAcrossThreadCounts) {
  // The image-order baseline hands rows to threads through an atomic counter: a different
  // interleaving on every run, the same pixels and counts.
  const fs::path d = tempDir("novins");
  const RenderRun one = renderAndWrite(wideScene("novins", 1), d / "t1");
  const RenderRun two = renderAndWrite(wideScene("novins", 2), d / "t2");
  expectSameRender(one, two, "novins threads 1 vs 2");
  EXPECT_EQ(one.r->report["novins"], two.r->report["novins"]);
  fs::remove_all(d);
}

TEST(Determinism, SimRunsRepeatExactly) {
  const fs::path d = tempDir("sim");
  const std::vector<std::string> base = {"volume.size=[16, 16, 16]", "camera.eye=[8.0, 8.0, -8.0]",
                                         "camera.look_at=[8.0, 8.0, 8.0]", "camera.image=[16, 16]", "arch.pes=4"};
  std::vector<std::unique_ptr<SimOutcome>> runs;
  std::vector<std::map<std::string, std::string>> files;
  for (int threads : {2, 2, 1}) {
    auto o = base;
    o.push_back("render.threads=" + std::to_string(threads));
    SimOptions options;
    options.reference = true;
    runs.push_back(simulateScene(loadScene("", o), options));
    const fs::path out = d / ("run" + std::to_string(runs.size()));
    writeSimOutputs(*runs.back(), out);
    files.push_back(writtenFiles(out, kSimTimingKeys));
  }
  const SimOutcome& a = *runs[0];
  ASSERT_TRUE(a.bit_exact) << a.first_difference;
  ASSERT_GT(a.run.cycles, 0u);
  ASSERT_FALSE(a.run.stats.counters().empty());
  for (size_t i = 1; i < runs.size(); ++i) {
    const SimOutcome& b = *runs[i];
    const std::string what = "run " + std::to_string(i + 1) + " vs run 1";
    EXPECT_TRUE(b.bit_exact) << what;
    EXPECT_EQ(a.run.cycles, b.run.cycles) << what;
    EXPECT_EQ(a.run.level_end, b.run.level_end) << what;
    EXPECT_TRUE(a.run.baseplane == b.run.baseplane) << what << ": array baseplanes differ";
    EXPECT_EQ(a.run.baseplane_pe, b.run.baseplane_pe) << what;
    // Every counter, by name.
    const auto& ca = a.run.stats.counters();
    const auto& cb = b.run.stats.counters();
    ASSERT_EQ(ca.size(), cb.size()) << what;
    for (auto ia = ca.begin(), ib = cb.begin(); ia != ca.end(); ++ia, ++ib) {
      ASSERT_EQ(ia->first, ib->first) << what;
      EXPECT_EQ(ia->second.value(), ib->second.value()) << what << ": counter " << ia->first;
    }
    // Histograms and the values that are not wall-clock measurements.
    EXPECT_EQ(a.run.stats.toJson()["histograms"], b.run.stats.toJson()["histograms"]) << what;
    for (const auto& [name, v] : a.run.stats.values()) {
      if (!kStatsTimingValues.count(name)) {
        EXPECT_EQ(v, b.run.stats.value(name)) << what << ": value " << name;
      }
    }
    EXPECT_EQ(withoutTiming(a.report, kSimTimingKeys), withoutTiming(b.report, kSimTimingKeys)) << what;
    expectSameFiles(files[0], files[i], what);
  }
  fs::remove_all(d);
}

TEST(Determinism, SweepCsvIsIdenticalAcrossJobCounts) {
  const fs::path d = tempDir("sweep");
  const fs::path file = d / "sweep.toml";
  std::ofstream(file) << R"(
reference = true
[set]
volume.size = [16, 16, 16]
camera.eye = [8.0, 8.0, -8.0]
camera.look_at = [8.0, 8.0, 8.0]
camera.image = [16, 16]
[grid]
render.method = ["under", "er"]
arch.pes = [2, 3]
)";
  const SweepSpec spec = loadSweep(file);
  std::vector<std::string> csv;
  for (int jobs : {1, 2}) {
    SweepRunOptions o;
    o.out = d / ("jobs" + std::to_string(jobs));
    o.jobs = jobs;
    o.quiet = true;
    const SweepRunResult r = runSweep(spec, o);
    EXPECT_EQ(r.ran, 4);
    EXPECT_EQ(r.failed, 0);
    csv.push_back(csvWithoutTiming(o.out / "results.csv"));
  }
  EXPECT_EQ(std::count(csv[0].begin(), csv[0].end(), '\n'), 5);  // header and four points
  EXPECT_EQ(csv[0], csv[1]);
  // The timing columns are the last ones: with them cut off, the files agree byte for byte.
  auto cut = [](const std::string& text) {
    std::stringstream in(text);
    std::string line, out;
    while (std::getline(in, line)) {
      size_t end = line.size();
      for (size_t k = 0; k < timingColumns().size(); ++k) end = line.rfind(',', end - 1);
      out += line.substr(0, end) + "\n";
    }
    return out;
  };
  EXPECT_EQ(cut(readBytes(d / "jobs1" / "results.csv")), cut(readBytes(d / "jobs2" / "results.csv")));
  fs::remove_all(d);
}
