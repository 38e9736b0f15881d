// The ercube command line, run as a process: `info --json`, `render` outputs and report.json,
// the reference comparison, reproducibility from the written scene, and failures.
#include <gtest/gtest.h>

#include <fmt/format.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <random>
#include <sstream>
#include <string>

#include <fcntl.h>
#include <signal.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <thread>
#include <vector>

#include <nlohmann/json.hpp>

namespace fs = std::filesystem;
using nlohmann::json;

namespace {

const std::string kSmall =
    " -p volume.size=[32,32,32] -p camera.eye=[16,16,-8] -p camera.look_at=[16,16,16] -p camera.image=[64,64]";

struct RunResult {
  int code = -1;
  std::string out, err;
};

std::string slurp(const fs::path& p) {
  std::ifstream in(p);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

class Cli : public ::testing::Test {
 protected:
  void SetUp() override {
    std::random_device rd;
    dir = fs::temp_directory_path() / ("ercube_test_cli_" + std::to_string(rd()) + std::to_string(rd()));
    fs::create_directories(dir);
  }
  void TearDown() override {
    std::error_code ec;
    fs::remove_all(dir, ec);
  }
  // Runs `ercube <args>` with stdout and stderr captured.
  RunResult ercube(const std::string& args) {
    const fs::path o = dir / "stdout.txt", e = dir / "stderr.txt";
    const std::string cmd =
        std::string("'") + ERCUBE_BINARY + "' " + args + " >'" + o.string() + "' 2>'" + e.string() + "'";
    RunResult r;
    const int status = std::system(cmd.c_str());
    r.code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
    r.out = slurp(o);
    r.err = slurp(e);
    return r;
  }
  json report(const fs::path& out) { return json::parse(slurp(out / "report.json")); }
  // A failing run: non-zero exit, nothing on stdout, no output folder.
  void expectFailure(const std::string& args, const fs::path& out) {
    const RunResult r = ercube(args + " --out '" + out.string() + "'");
    EXPECT_NE(r.code, 0) << args;
    EXPECT_FALSE(fs::exists(out)) << args;
    EXPECT_FALSE(r.err.empty()) << args;
  }
  // The error message format: one line, starting "ercube:" (`args` includes any --out).
  void expectOneLineMessage(const std::string& args, const std::string& mentions) {
    const RunResult r = ercube(args);
    EXPECT_NE(r.code, 0);
    EXPECT_EQ(r.err.rfind("ercube:", 0), 0u) << r.err;
    ASSERT_FALSE(r.err.empty());
    EXPECT_EQ(r.err.find('\n'), r.err.size() - 1) << "more than one line: " << r.err;
    EXPECT_NE(r.err.find(mentions), std::string::npos) << r.err;
  }
  fs::path dir;
};

}  // namespace

// The [arch] table in docs/scene-format.md is `ercube info --arch`: the one declaration.
TEST_F(Cli, ArchTableInTheDocsIsTheDeclaration) {
  const RunResult r = ercube("info --arch");
  ASSERT_EQ(r.code, 0) << r.err;
  const std::string doc = slurp(fs::path(ERCUBE_SOURCE_DIR) / "docs/scene-format.md");
  const std::string begin = "<!-- ercube info --arch -->\n", end = "<!-- end ercube info --arch -->";
  const size_t a = doc.find(begin), b = doc.find(end);
  ASSERT_NE(a, std::string::npos);
  ASSERT_NE(b, std::string::npos);
  EXPECT_EQ(doc.substr(a + begin.size(), b - a - begin.size()), r.out);
  EXPECT_NE(r.out.find("| `composite_buffer_entries` | \"auto\""), std::string::npos);
}

// ercube info lists the entries every memory of the array needs, without rendering.
TEST_F(Cli, InfoPrintsTheMemoriesTheArrayNeeds) {
  const RunResult r = ercube("info --json" + kSmall);
  ASSERT_EQ(r.code, 0) << r.err;
  const json j = json::parse(r.out);
  for (const char* m : {"voxel_fifo", "composite_buffer", "accumulators", "readout"}) {
    ASSERT_TRUE(j["array_memory_needs"].contains(m)) << m;
    EXPECT_GT(j["array_memory_needs"][m]["entries"].get<uint64_t>(), 0u) << m;
  }
  // The figure info gives is the one sim refuses below.
  const uint64_t need = j["array_memory_needs"]["readout"]["entries"].get<uint64_t>();
  expectOneLineMessage(
      "sim" + kSmall + " -p arch.readout_entries=" + std::to_string(need - 1) + " --out '" + (dir / "o").string() + "'",
      fmt::format("needs {} entries for this frame, the capacity is {}", need, need - 1));
  EXPECT_FALSE(fs::exists(dir / "o"));
}

// ercube info gives the LUTs every PE holds: the classification LUT (or, pre-integrated, the
// segment LUT instead) and the shading LUT, in the host words the array loads them in.
TEST_F(Cli, InfoGivesTheLutSizes) {
  const json post = json::parse(ercube("info --json" + kSmall).out)["luts"];
  EXPECT_EQ(post["classification_entries"].get<int64_t>(), 256);  // 8-bit voxels
  EXPECT_EQ(post["preintegrated_entries"].get<int64_t>(), 0);
  EXPECT_EQ(post["shading_entries"].get<int64_t>(), 1 + 6 * 32 * 32);  // normal_bits 5
  EXPECT_EQ(post["host_words"].get<int64_t>(), 4 * 256 + 2 * (1 + 6 * 32 * 32));
  const json pre = json::parse(
      ercube("info --json -p render.classification=preintegrated -p datapath.preint_bits=6" + kSmall).out)["luts"];
  EXPECT_EQ(pre["classification_entries"].get<int64_t>(), 0);
  EXPECT_EQ(pre["preintegrated_entries"].get<int64_t>(), 64 * 64);
  const RunResult text = ercube("info" + kSmall);
  EXPECT_NE(text.out.find("LUTs a PE    classification 256 entries, shading 6145 entries"), std::string::npos)
      << text.out;
}

TEST_F(Cli, InfoJsonIsOneObject) {
  const RunResult r = ercube("info --json" + kSmall);
  ASSERT_EQ(r.code, 0) << r.err;
  ASSERT_FALSE(r.out.empty());
  EXPECT_EQ(r.out.find('\n'), r.out.size() - 1) << "one line expected";
  const json j = json::parse(r.out);  // throws (fails the test) on anything but one JSON value
  ASSERT_TRUE(j.is_object());
  for (const char* k : {"method", "volume_size", "major_axis", "e_z", "regions", "predicted_samples_total"})
    EXPECT_TRUE(j.contains(k)) << k;
  EXPECT_EQ(j["method"], "er-image");  // the default, ER itself on this minified view
  EXPECT_EQ(j["volume_size"], json::array({32, 32, 32}));
  EXPECT_EQ(j["major_axis"], "z");
  EXPECT_DOUBLE_EQ(j["e_z"].get<double>(), 8);
  // Regions of e_z 8 in 32 slices: [0,7], [8,23], [24,31] (rear depth 64 > 8 + 31).
  EXPECT_EQ(j["regions"], json::parse("[[0,7],[8,23],[24,31]]"));
  EXPECT_GT(j["predicted_samples_total"].get<double>(), 32.0 * 32 * 32);
  EXPECT_LT(j["predicted_samples_total"].get<double>(), 4.0 * 32 * 32 * 32);
  // The method option changes the prediction.
  const RunResult u = ercube("info --json --method under" + kSmall);
  ASSERT_EQ(u.code, 0) << u.err;
  const json ju = json::parse(u.out);
  EXPECT_EQ(ju["method"], "under");
  EXPECT_LT(ju["predicted_samples_total"].get<double>(), j["predicted_samples_total"].get<double>());
  EXPECT_DOUBLE_EQ(ju["predicted_samples_total"].get<double>(),
                   j["predicted_samples_by_method"]["under"].get<double>());
}

TEST_F(Cli, RenderWritesImagesSceneAndReport) {
  const fs::path out = dir / "r1";
  const RunResult r = ercube("render" + kSmall + " --out '" + out.string() + "'");
  ASSERT_EQ(r.code, 0) << r.err;
  for (const char* f : {"image.png", "baseplane.png", "scene.toml", "report.json"}) {
    EXPECT_TRUE(fs::exists(out / f)) << f;
    EXPECT_GT(fs::file_size(out / f), 0u) << f;
  }
  EXPECT_FALSE(fs::exists(out / "reference.png"));
  const json j = report(out);
  for (const char* k :
       {"samples_total", "samples_per_slice", "predicted_samples_total", "seconds", "method", "regions"})
    EXPECT_TRUE(j.contains(k)) << k;
  EXPECT_FALSE(j.contains("error"));
  const auto perSlice = j["samples_per_slice"].get<std::vector<int64_t>>();
  EXPECT_EQ(perSlice.size(), 32u);
  int64_t sum = 0;
  for (int64_t c : perSlice) sum += c;
  EXPECT_EQ(sum, j["samples_total"].get<int64_t>());
  EXPECT_EQ(j["samples_total"].get<int64_t>(), j["planned_samples_total"].get<int64_t>());  // no early termination
  EXPECT_GE(j["seconds"].get<double>(), 0);
  // The prediction is the same number `info` gives.
  const json info = json::parse(ercube("info --json" + kSmall).out);
  EXPECT_DOUBLE_EQ(j["predicted_samples_total"].get<double>(), info["predicted_samples_total"].get<double>());
  // Within the lattice tolerance of Eq. 12 (see test_geometry): the plan is a few % below it.
  EXPECT_NEAR(double(sum), info["predicted_samples_total"].get<double>(),
              0.1 * info["predicted_samples_total"].get<double>());
}

// `ercube sim --threads 2`: the same cycles, frame and counters as one thread, said at the end.
TEST_F(Cli, SimOnTwoThreadsGivesTheSameRun) {
  const fs::path one = dir / "t1", two = dir / "t2";
  const RunResult a = ercube("sim --pes 5" + kSmall + " --out '" + one.string() + "'");
  const RunResult b = ercube("sim --pes 5 --threads 2" + kSmall + " --out '" + two.string() + "'");
  ASSERT_EQ(a.code, 0) << a.err;
  ASSERT_EQ(b.code, 0) << b.err;
  EXPECT_EQ(a.out.find("threads"), std::string::npos) << a.out;
  EXPECT_NE(b.out.find("cycles/s on 2 threads)"), std::string::npos) << b.out;
  const json ja = report(one), jb = report(two);
  EXPECT_EQ(ja["sim_threads"], 1);
  EXPECT_EQ(jb["sim_threads"], 2);
  for (const char* k : {"cycles", "cycles_render", "samples", "bit_exact"}) EXPECT_EQ(ja[k], jb[k]) << k;
  EXPECT_EQ(slurp(one / "baseplane.png"), slurp(two / "baseplane.png"));
  json sa = json::parse(slurp(one / "stats.json"))["counters"], sb = json::parse(slurp(two / "stats.json"))["counters"];
  EXPECT_EQ(sa, sb);
}

// With space leaping the summary says what was leapt, the figures are the report's, and the
// run on two threads (the slice-progress sidebands crossing between them) is the same run.
TEST_F(Cli, SimWithLeapingSaysWhatItLeaptOnAnyThreadCount) {
  const std::string leap =
      kSmall + " -p volume.generator=\\\"neuron\\\" -p render.space_leaping=true -p arch.leap_block=4";
  const fs::path one = dir / "l1", two = dir / "l2";
  const RunResult a = ercube("sim --pes 7" + leap + " --out '" + one.string() + "'");
  const RunResult b = ercube("sim --pes 7 --threads 2" + leap + " --out '" + two.string() + "'");
  ASSERT_EQ(a.code, 0) << a.err;
  ASSERT_EQ(b.code, 0) << b.err;
  const json r = report(one);
  const auto& l = r["space_leaping"];
  const int64_t leapt = l["array_samples_leapt"].get<int64_t>(), taken = r["samples"].get<int64_t>();
  ASSERT_GT(leapt, 0);
  EXPECT_NE(a.out.find(fmt::format("space leaping: {} of {} samples leapt", leapt, leapt + taken)), std::string::npos)
      << a.out;
  EXPECT_NE(a.out.find(fmt::format("{} voxel reads saved", l["array_voxels_leapt"].get<int64_t>())), std::string::npos)
      << a.out;
  json sa = json::parse(slurp(one / "stats.json"))["counters"], sb = json::parse(slurp(two / "stats.json"))["counters"];
  EXPECT_EQ(sa, sb);
  EXPECT_EQ(slurp(one / "baseplane.png"), slurp(two / "baseplane.png"));
}

TEST_F(Cli, SimWithTerminationSaysWhatItPassedOverOnAnyThreadCount) {
  const std::string term = kSmall + " -p render.method=\\\"er-f2b\\\" -p render.early_termination=0.5";
  const fs::path one = dir / "t1", two = dir / "t2";
  const RunResult a = ercube("sim --pes 7" + term + " --out '" + one.string() + "'");
  const RunResult b = ercube("sim --pes 7 --threads 2" + term + " --out '" + two.string() + "'");
  ASSERT_EQ(a.code, 0) << a.err;
  ASSERT_EQ(b.code, 0) << b.err;
  const json r = report(one);
  const auto& t = r["early_termination"];
  const int64_t skipped = t["array_samples_not_issued"].get<int64_t>(), issued = r["samples"].get<int64_t>();
  ASSERT_GT(skipped, 0);
  EXPECT_NE(a.out.find(fmt::format("early termination: {} rays terminated; {} of {} samples not issued",
                                   t["rays_terminated"].get<int64_t>(), skipped, skipped + issued)),
            std::string::npos)
      << a.out;
  json sa = json::parse(slurp(one / "stats.json"))["counters"], sb = json::parse(slurp(two / "stats.json"))["counters"];
  EXPECT_EQ(sa, sb);
  EXPECT_EQ(slurp(one / "baseplane.png"), slurp(two / "baseplane.png"));
}

TEST_F(Cli, ReferenceAddsErrorMeasures) {
  const fs::path out = dir / "ref";
  const RunResult r = ercube("render --reference" + kSmall + " --out '" + out.string() + "'");
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_TRUE(fs::exists(out / "reference.png"));
  EXPECT_TRUE(fs::exists(out / "difference.png"));
  const json j = report(out);
  ASSERT_TRUE(j.contains("error"));
  const json& e = j["error"];
  for (const char* k : {"rmse", "psnr_db", "max_abs", "front_half", "rear_half"}) EXPECT_TRUE(e.contains(k)) << k;
  for (const char* half : {"front_half", "rear_half"})
    for (const char* k : {"rmse", "psnr_db", "max_abs", "pixels"}) EXPECT_TRUE(e[half].contains(k)) << half << "." << k;
  EXPECT_GE(e["rmse"].get<double>(), 0);
  EXPECT_LE(e["rmse"].get<double>(), e["max_abs"].get<double>());
  EXPECT_LE(e["max_abs"].get<double>(), 255);
  EXPECT_LE(e["front_half"]["pixels"].get<int64_t>() + e["rear_half"]["pixels"].get<int64_t>(),
            e["pixels"].get<int64_t>());
  EXPECT_EQ(e["pixels"].get<int64_t>(), 64 * 64);
}

TEST_F(Cli, WrittenSceneReproducesTheRun) {
  const fs::path a = dir / "a", b = dir / "b";
  ASSERT_EQ(ercube("render --method over -p datapath.weight_bits=6" + kSmall + " --out '" + a.string() + "'").code, 0);
  const RunResult r = ercube("render '" + (a / "scene.toml").string() + "' --out '" + b.string() + "'");
  ASSERT_EQ(r.code, 0) << r.err;
  const json ja = report(a), jb = report(b);
  EXPECT_EQ(jb["method"], "over");
  EXPECT_EQ(ja["samples_total"], jb["samples_total"]);
  EXPECT_EQ(ja["samples_per_slice"], jb["samples_per_slice"]);
  EXPECT_EQ(ja["regions"], jb["regions"]);
  EXPECT_EQ(ja["baseplane_size"], jb["baseplane_size"]);
  // The same pixels: the resolved scene is complete.
  EXPECT_EQ(slurp(a / "baseplane.png"), slurp(b / "baseplane.png"));
  EXPECT_EQ(slurp(a / "image.png"), slurp(b / "image.png"));
  // And it resolves to itself.
  const RunResult c = ercube("render '" + (b / "scene.toml").string() + "' --out '" + (dir / "c").string() + "'");
  ASSERT_EQ(c.code, 0) << c.err;
  EXPECT_EQ(slurp(b / "scene.toml").substr(slurp(b / "scene.toml").find('\n')),
            slurp(dir / "c" / "scene.toml").substr(slurp(dir / "c" / "scene.toml").find('\n')));
}

// Bad input: non-zero exit, no output folder, and (but for the missing file, see below) a
// one-line message starting "ercube:" that names the offending key.
TEST_F(Cli, BadInputFailsWithoutOutput) {
  expectFailure("render '" + (dir / "missing.toml").string() + "'", dir / "o1");
  const struct {
    std::string args, mentions;
  } cases[] = {
      {"render -p camera.fov_deg=abc" + kSmall, "camera.fov_deg"},
      {"render" + kSmall + " -p camera.eye=[16,16,16]", "camera.eye"},
      {"render -p camera.bogus=1" + kSmall, "camera.bogus"},
      {"render --method sideways" + kSmall, "render.method"},
  };
  int k = 0;
  for (const auto& c : cases) {
    fs::path out = dir / "o";
    out += std::to_string(++k + 1);
    const RunResult r = ercube(c.args + " --out '" + out.string() + "'");
    EXPECT_NE(r.code, 0) << c.args;
    EXPECT_FALSE(fs::exists(out)) << c.args;
    EXPECT_EQ(r.err.rfind("ercube:", 0), 0u) << r.err;
    ASSERT_FALSE(r.err.empty()) << c.args;
    EXPECT_EQ(r.err.find('\n'), r.err.size() - 1) << "more than one line: " << r.err;
    EXPECT_NE(r.err.find(c.mentions), std::string::npos) << r.err;
    EXPECT_TRUE(r.out.empty()) << r.out;
  }
  expectOneLineMessage("info -p volume.size=[1,2]", "volume.size");
}

// A missing scene file is reported by the scene loader, not by the command-line parser.
TEST_F(Cli, MissingSceneFileIsAOneLineMessage) {
  expectOneLineMessage("render '" + (dir / "missing.toml").string() + "' --out '" + (dir / "never").string() + "'",
                       "missing.toml");
  EXPECT_FALSE(fs::exists(dir / "never"));
}

// ---------------------------------------------------------------------------------------------
// Bad input (README, "Exit codes"): one line naming the file or key and what was expected, the
// code of its kind (64 usage, 65 bad data, 66 missing input, 73 unwritable output, 130 Ctrl-C),
// nothing on stdout and no output folder.

namespace {

constexpr int kUsage = 64, kDataErr = 65, kNoInput = 66, kCantCreate = 73, kInterrupted = 130;

class BadInput : public Cli {
 protected:
  // Runs `args --out DIR/never` (unless args has its own --out) and checks everything above.
  void expectError(const std::string& args, int code, std::initializer_list<std::string> mentions) {
    const fs::path never = dir / "never";
    const bool ownOut = args.find("--out") != std::string::npos || args.rfind("info", 0) == 0;
    const RunResult r = ercube(args + (ownOut ? "" : " --out '" + never.string() + "'"));
    EXPECT_EQ(r.code, code) << args << "\n" << r.err;
    ASSERT_FALSE(r.err.empty()) << args;
    EXPECT_EQ(r.err.rfind("ercube: ", 0), 0u) << r.err;
    EXPECT_EQ(r.err.find('\n'), r.err.size() - 1) << "more than one line: " << r.err;
    for (const auto& m : mentions) EXPECT_NE(r.err.find(m), std::string::npos) << "'" << m << "' not in: " << r.err;
    EXPECT_TRUE(r.out.empty()) << r.out;
    EXPECT_FALSE(fs::exists(never)) << args;
  }
  fs::path write(const std::string& name, const std::string& text) {
    const fs::path p = dir / name;
    std::ofstream(p) << text;
    return p;
  }
  std::string q(const fs::path& p) { return "'" + p.string() + "'"; }
};

}  // namespace

TEST_F(BadInput, InvalidTomlNamesFileAndLine) {
  const fs::path f = write("syntax.toml", "[camera]\neye = [1.0, 2.0, -3.0]\nfov_deg = = 90\n");
  expectError("render " + q(f), kDataErr, {f.string() + ":3:"});
  const fs::path s = write("syntax-sweep.toml", "[grid\n\"arch.pes\" = [2]\n");
  expectError("sweep " + q(s), kDataErr, {s.string() + ":1:"});
}

TEST_F(BadInput, UnknownKeysSuggestTheClosest) {
  const fs::path f = write("typo.toml", "[camera]\nfvo_deg = 90.0\n");
  expectError("render " + q(f), kDataErr, {f.string(), "camera.fvo_deg: unknown key; did you mean camera.fov_deg?"});
  expectError("render -p camera.fvo_deg=90" + kSmall, kDataErr,
              {"-p camera.fvo_deg=90", "camera.fvo_deg: unknown key; did you mean camera.fov_deg?"});
  expectError("info -p rendr.method=er", kDataErr, {"rendr: unknown key; did you mean render?"});
  // [arch], in a file and in -p, for every command (not only sim).
  const fs::path a = write("arch.toml", "[arch]\npse = 4\n");
  expectError("render " + q(a), kDataErr, {a.string(), "arch.pse: unknown key; did you mean arch.pes?"});
  expectError("sim -p arch.interp.latncy=3" + kSmall, kDataErr,
              {"arch.interp.latncy: unknown key; did you mean arch.interp.latency?"});
  expectError("info -p arch.link_widht=2" + kSmall, kDataErr,
              {"arch.link_widht: unknown key; did you mean arch.link_width?"});
  // Sweep files: their own keys and the scene keys they set.
  const fs::path s1 = write("s1.toml", "bsae = \"x.toml\"\n");
  expectError("sweep " + q(s1), kDataErr, {s1.string(), "bsae: unknown key; did you mean base?"});
  const fs::path s2 = write("s2.toml", "[grid]\n\"camera.fvo_deg\" = [60.0, 90.0]\n");
  expectError("sweep " + q(s2), kDataErr, {s2.string(), "did you mean camera.fov_deg?"});
  const fs::path s3 = write("s3.toml", "[set]\n\"arch.fifo_dpeth\" = 8\n");
  expectError("sweep " + q(s3), kDataErr, {s3.string(), "did you mean arch.fifo_depth?"});
  // Nothing close: the known keys only.
  expectError("info -p camera.zoom=2", kDataErr, {"camera.zoom: unknown key (known here: eye"});
}

TEST_F(BadInput, WrongTypesNameTheKey) {
  expectError("render -p camera.fov_deg=wide" + kSmall, kDataErr, {"camera.fov_deg: expected a number, got", "wide"});
  const fs::path f = write("types.toml", "[camera]\nimage = \"large\"\n");
  expectError("render " + q(f), kDataErr, {f.string(), "camera.image: expected an array of 2 numbers"});
  expectError("sim -p arch.pes=\\\"four\\\"" + kSmall, kDataErr,
              {"arch.pes: expected an integer in [1, 1024], got", "four"});
  expectError("info -p datapath.color_bits=6.5", kDataErr, {"datapath.color_bits: expected an integer"});
  expectError("info -p camera=3", kDataErr, {"camera: expected a table"});
}

TEST_F(BadInput, MissingFilesAreNoInput) {
  expectError("render " + q(dir / "missing.toml"), kNoInput, {"missing.toml: cannot open scene file: no such file"});
  expectError("render " + q(dir), kNoInput, {dir.string() + ": cannot open scene file: is a folder"});
  expectError("render -p volume.file=" + q(dir / "head.nii.gz"), kNoInput,
              {"volume.file", "head.nii.gz: no such file"});
  const fs::path rel = write("rel.toml", "[volume]\nfile = \"absent.raw\"\n");
  expectError("info " + q(rel), kNoInput, {rel.string(), "volume.file: absent.raw: no such file"});
  expectError("sweep " + q(dir / "missing-sweep.toml"), kNoInput, {"missing-sweep.toml: cannot open sweep file"});
  expectError("sweep " + q(dir), kNoInput, {"cannot open sweep file: not a file"});
  const fs::path s = write("s.toml", "base = \"absent-scene.toml\"\n");
  expectError("sweep " + q(s), kNoInput, {s.string(), "base: no such scene file"});
  // A path through a regular file cannot be read as root either.
  expectError("render " + q(s / "x.toml"), kNoInput, {"x.toml: cannot open scene file"});
}

TEST_F(BadInput, NonFiniteNumbersAreRefused) {
  const fs::path f = write("nan.toml", "[camera]\nfov_deg = nan\n");
  expectError("render " + q(f), kDataErr, {f.string(), "camera.fov_deg", "got nan"});
  const fs::path g = write("inf.toml", "[camera]\neye = [128.0, inf, -64.0]\n");
  expectError("render " + q(g), kDataErr, {g.string(), "camera.eye: expected finite numbers", "inf"});
  expectError("render" + kSmall + " -p camera.fov_deg=inf", kDataErr, {"camera.fov_deg", "got inf"});
  expectError("render" + kSmall + " -p camera.eye=[nan,16,-8]", kDataErr,
              {"camera.eye: expected finite numbers", "nan"});
  expectError("render" + kSmall + " -p camera.look_at=[16,-inf,16]", kDataErr, {"camera.look_at: expected finite"});
  expectError("render" + kSmall + " -p light.direction=[nan,0,-1]", kDataErr, {"light.direction: expected finite"});
  expectError("render" + kSmall + " -p transfer.points=[[0,0,0,0,0],[1,nan,0,0,1]]", kDataErr,
              {"transfer.points: expected numbers in [0, 1]", "nan"});
  expectError("render" + kSmall + " -p render.base_rate=nan", kDataErr, {"render.base_rate"});
  const fs::path s = write("clock.toml", "clock_mhz = inf\n");
  expectError("sweep " + q(s), kDataErr, {s.string(), "clock_mhz: expected a finite positive number"});
}

TEST_F(BadInput, FieldOfViewInsideZeroTo180) {
  for (const char* fov : {"0", "0.0", "-10", "180", "180.0", "200"})
    expectError(std::string("render") + kSmall + " -p camera.fov_deg=" + fov, kDataErr,
                {"camera.fov_deg: expected a number in (0, 179]"});
  EXPECT_EQ(ercube("info" + kSmall + " -p camera.fov_deg=179").code, 0);
  EXPECT_EQ(ercube("info" + kSmall + " -p camera.fov_deg=0.5").code, 0);
}

TEST_F(BadInput, CameraMustHaveAViewDirectionAndAnUp) {
  expectError("render" + kSmall + " -p camera.up=[0,0,1]", kDataErr,
              {"camera.up: expected a vector not parallel to the view direction"});
  expectError("render" + kSmall + " -p camera.up=[0,0,-3]", kDataErr, {"camera.up"});
  expectError("info" + kSmall + " -p camera.up=[0,0,0]", kDataErr, {"camera.up"});
  expectError("render" + kSmall + " -p camera.look_at=[16,16,-8]", kDataErr,
              {"camera.look_at: expected a point other than camera.eye"});
}

// The paper's methods need the eye outside the volume and looking toward it: an eye inside is
// refused before any output, with the methods that can render it named; er-image renders it.
TEST_F(BadInput, EyeInsideTheVolumeIsRefused) {
  const std::string inside = kSmall + " -p camera.eye=[16,16,10] -p camera.look_at=[16,16,40]";
  for (const char* cmd : {"render", "sim", "info"})
    for (const char* m : {"er", "under", "over", "er-f2b"})
      expectError(cmd + inside + " -p render.method=" + m, kDataErr,
                  {"camera.eye: expected a point at least 0.25 voxel outside the volume", "[16, 16, 10]",
                   fmt::format("render.method \"{}\" cannot render from inside the volume: \"er-image\"", m)});
  expectError("render" + kSmall + " -p render.method=er -p camera.look_at=[16,16,-40]", kDataErr,
              {"camera.eye", "looking toward it"});
  // The default method, er-image, renders it.
  for (const std::string& cmd : {"render --out " + q(dir / "r"), "sim --out " + q(dir / "s"), std::string("info")}) {
    const auto r = ercube(cmd + inside);
    EXPECT_EQ(r.code, 0) << cmd << ": " << r.err;
  }
  expectError("render" + inside + " -p render.method=\"er-image\" -p camera.near=40", kDataErr,
              {"camera.near: the volume lies behind the near plane"});
  expectError("render" + kSmall + " -p camera.near=0.1", kDataErr, {"camera.near: expected a number in [0.25"});
}

TEST_F(BadInput, ProcessorCountInRange) {
  for (const char* p : {"0", "-1", "1025", "100000"})
    expectError(std::string("sim --pes ") + p + kSmall, kUsage, {"--pes"});
  for (const char* p : {"0", "1025"})
    expectError(std::string("sim -p arch.pes=") + p + kSmall, kDataErr,
                {"arch.pes: expected an integer in [1, 1024], got " + std::string(p)});
  const fs::path f = write("p0.toml", "[arch]\npes = 0\n");
  expectError("render " + q(f), kDataErr, {f.string(), "arch.pes"});
}

TEST_F(BadInput, ThreadCountInRange) {
  for (const char* t : {"0", "-2", "1025", "two"})
    expectError(std::string("sim --threads ") + t + kSmall, kUsage, {"--threads"});
}

TEST_F(BadInput, DatapathWidthsInRange) {
  const struct {
    const char* set;
    const char* mentions;
  } cases[] = {
      {"datapath.voxel_bits=4", "datapath.voxel_bits: expected an integer in [8, 16], got 4"},
      {"datapath.voxel_bits=17", "datapath.voxel_bits"},
      {"datapath.weight_bits=0", "datapath.weight_bits: expected an integer in [1, 15]"},
      {"datapath.weight_bits=16", "datapath.weight_bits"},
      {"datapath.color_bits=3", "datapath.color_bits"},
      {"datapath.alpha_bits=17", "datapath.alpha_bits"},
      {"datapath.buffer_bits=25", "datapath.buffer_bits"},
      {"datapath.normal_bits=9", "datapath.normal_bits"},
      {"datapath.normal_bits=0", "datapath.normal_bits"},
  };
  for (const auto& c : cases) expectError(std::string("render") + kSmall + " -p " + c.set, kDataErr, {c.mentions});
}

// Sizes whose buffers would not fit are refused by the scene, before anything is allocated.
TEST_F(BadInput, AbsurdSizesHitTheMemoryLimits) {
  expectError("render" + kSmall + " -p camera.image=[0,64]", kDataErr,
              {"camera.image: expected two integers in [1, 16384]"});
  expectError("render" + kSmall + " -p camera.image=[16384,16384]", kDataErr,
              {"camera.image: 16384 x 16384 = 268435456 pixels exceeds the memory limit of 16777216 pixels"});
  expectError("render" + kSmall + " -p camera.image=[1000000,64]", kDataErr, {"camera.image"});
  expectError("render -p volume.size=[100000,100000,100000]", kDataErr,
              {"volume.size: 100000 x 100000 x 100000", "exceeds the memory limit of 1073741824 voxels"});
  expectError("sim -p volume.size=[4096,4096,4096]", kDataErr, {"volume.size", "memory limit"});
  expectError("info -p volume.generator=neuron -p volume.size=[2048,2048,512]", kDataErr,
              {"volume.size", "memory limit"});
  expectError("render -p volume.size=[0,64,64]", kDataErr, {"volume.size: expected three integers in [2, 4096]"});
  // A plan whose baseplane would hold 32753 x 32753 rays (eye far away, 8 rays per voxel).
  const auto t0 = std::chrono::steady_clock::now();
  expectError(
      "sim -p volume.size=[2048,2048,64] -p render.base_rate=8 -p camera.eye=[1024,1024,-4000] "
      "-p camera.look_at=[1024,1024,32] -p camera.fov_deg=60",
      kDataErr, {"render.base_rate: level 0 needs a 32753 x 32753 ray buffer, over the memory limit of 67108864 rays"});
  EXPECT_LT(std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count(), 3.0);  // nothing generated
  expectError("render -p volume.generator=chekcer", kDataErr, {"volume.generator", "did you mean checker?"});
}

TEST_F(BadInput, UnwritableOutputFolderFailsBeforeTheWork) {
  const fs::path file = write("plain-file", "x");
  expectError("render" + kSmall + " --out /proc/ercube-test", kCantCreate,
              {"/proc/ercube-test: cannot create the output folder"});
  expectError("render" + kSmall + " --out " + q(file / "out"), kCantCreate,
              {(file / "out").string() + ": cannot create the output folder: " + file.string() + " is not a folder"});
  expectError("sim" + kSmall + " --out " + q(file / "a" / "b"), kCantCreate, {"cannot create the output folder"});
  expectError("sim" + kSmall + " --vcd " + q(file / "w.vcd"), kCantCreate, {"cannot create the output folder"});
  const fs::path s = write("s.toml", "[set]\n\"volume.size\" = [16, 16, 16]\n");
  expectError("sweep " + q(s) + " --out " + q(file / "sweep"), kCantCreate, {"cannot create the output folder"});
  EXPECT_EQ(slurp(file), "x");
  // Checked before the work: the default scene with its reference takes several seconds to render.
  const auto t0 = std::chrono::steady_clock::now();
  expectError("render --reference --out " + q(file / "slow"), kCantCreate, {"cannot create the output folder"});
  EXPECT_LT(std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count(), 3.0);
}

// The outputs of a run are written as a set: when one cannot be written none is left, nor any
// temporary, and the folder keeps what it held.
TEST_F(BadInput, NoPartialOutputWhenAWriteFails) {
  const fs::path out = dir / "o";
  fs::create_directories(out / "report.json");  // a folder where the report goes
  const RunResult r = ercube("render" + kSmall + " --out " + q(out));
  EXPECT_EQ(r.code, kCantCreate) << r.err;
  EXPECT_NE(r.err.find("report.json: cannot write"), std::string::npos) << r.err;
  std::vector<std::string> left;
  for (const auto& e : fs::directory_iterator(out)) left.push_back(e.path().filename().string());
  EXPECT_EQ(left, std::vector<std::string>{"report.json"});
}

TEST_F(BadInput, UsageErrorsAreOneLine) {
  expectError("render --bogus", kUsage, {"--bogus"});
  expectError("", kUsage, {});
  expectError("sim --pes four", kUsage, {"--pes"});
  expectError("render -p camera.fov_deg", kUsage, {"-p camera.fov_deg: expected key=value"});
  expectError("sim" + kSmall + " --window 9:3 --vcd " + q(dir / "w.vcd"), kUsage, {"--window 9:3"});
  expectError("sim" + kSmall + " --inject-fault wire", kUsage, {"--inject-fault wire"});
  expectError("sweep " + q(write("s.toml", "")) + " --shard 3/2", kUsage, {"--shard 3/2"});
}

// Ctrl-C during a run that takes several seconds: exit code 130, "ercube: interrupted", and no
// output folder, half-written file or temporary left.
// Whether process `pid` has a handler for SIGINT (the SigCgt mask of /proc/<pid>/status).
static bool catchesSigint(pid_t pid) {
  std::ifstream in("/proc/" + std::to_string(pid) + "/status");
  for (std::string line; std::getline(in, line);)
    if (line.rfind("SigCgt:", 0) == 0) return (std::stoull(line.substr(7), nullptr, 16) >> (SIGINT - 1)) & 1;
  return false;
}

TEST_F(BadInput, InterruptedRunLeavesNothing) {
  extern char** environ;
  const struct {
    std::vector<std::string> args;
  } runs[] = {
      // The default 256^3 scene with its reference at 512^2: about 12 s here (at 256^2, 4 s, the
      // golden model had grown fast enough to finish it once before the interrupt arrived).
      {{"render", "--reference", "-p", "camera.image=[512,512]"}},
      // The waveform is written as the array runs: removed too. 144^3 keeps the array busy for
      // several seconds (96^3 finished before the interrupt once the array got faster).
      {{"sim", "-p", "volume.size=[144,144,144]", "-p", "camera.eye=[72,72,-36]", "-p", "camera.look_at=[72,72,72]",
        "--vcd", (dir / "waves.vcd").string()}},
  };
  int k = 0;
  for (const auto& run : runs) {
    const fs::path out = dir / ("interrupted" + std::to_string(k++)), err = dir / "interrupted.err";
    std::vector<std::string> args = {ERCUBE_BINARY};
    args.insert(args.end(), run.args.begin(), run.args.end());
    args.insert(args.end(), {"--out", out.string()});
    std::vector<char*> argv;
    for (auto& a : args) argv.push_back(a.data());
    argv.push_back(nullptr);
    posix_spawn_file_actions_t fa;
    posix_spawn_file_actions_init(&fa);
    posix_spawn_file_actions_addopen(&fa, STDOUT_FILENO, "/dev/null", O_WRONLY, 0);
    posix_spawn_file_actions_addopen(&fa, STDERR_FILENO, err.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    pid_t pid = 0;
    ASSERT_EQ(posix_spawn(&pid, argv[0], &fa, nullptr, argv.data(), environ), 0);
    posix_spawn_file_actions_destroy(&fa);
    // Interrupt it mid-work: once it catches SIGINT (its handler is installed; /proc shows the
    // caught-signal mask), plus the time it takes to get into the work. A fixed wait alone lost
    // the race on a loaded machine under the sanitizers, whose start-up takes seconds.
    const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(60);
    while (!catchesSigint(pid) && std::chrono::steady_clock::now() < deadline)
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
    std::this_thread::sleep_for(std::chrono::milliseconds(1500));
    int status = 0;
    ASSERT_EQ(waitpid(pid, &status, WNOHANG), 0)
        << run.args[0] << " finished before the interrupt: the test's run is too small"
        << " (exit " << (WIFEXITED(status) ? WEXITSTATUS(status) : -1) << ")";
    kill(pid, SIGINT);
    ASSERT_EQ(waitpid(pid, &status, 0), pid);
    ASSERT_TRUE(WIFEXITED(status)) << "killed by signal " << WTERMSIG(status);
    EXPECT_EQ(WEXITSTATUS(status), kInterrupted) << run.args[0] << ": " << slurp(err);
    EXPECT_EQ(slurp(err).substr(slurp(err).rfind("ercube:")), "ercube: interrupted\n") << slurp(err);
    EXPECT_FALSE(fs::exists(out)) << run.args[0];
    EXPECT_FALSE(fs::exists(dir / "waves.vcd"));
    for (const auto& e : fs::directory_iterator(dir))
      EXPECT_EQ(e.path().filename().string().find(".partial"), std::string::npos) << e.path();
  }
}

// A transfer function too faint for the opacity width: render, sim and info warn on stderr with
// one line, and the run still succeeds (exit 0) with the figures in the report.
TEST_F(Cli, FaintFogWarnsButSucceeds) {
  // 0.0001 x 4095 = 0.41 rounds to zero at the default 12 bits; 0.0001 x 8191 = 0.82 does not.
  const std::string fog = kSmall + " -p 'transfer.points=[[0,1,1,1,0.0001],[1,1,1,1,0.0001]]'";
  const std::string expected =
      "ercube: warning: <default>: datapath.alpha_bits = 12 rounds the opacity of 100.0 % of the "
      "visible density entries to zero: those samples vanish; datapath.alpha_bits = 13 keeps them\n";
  for (const std::string cmd : {"info", "render", "sim --pes 2"}) {
    SCOPED_TRACE(cmd);
    const fs::path out = dir / ("out-" + cmd.substr(0, 4));
    const RunResult r = ercube(cmd + fog + (cmd == "info" ? "" : " --out '" + out.string() + "'"));
    EXPECT_EQ(r.code, 0) << r.err;
    EXPECT_EQ(r.err, expected);
    if (cmd != "info") {
      EXPECT_DOUBLE_EQ(report(out)["lut_lost_opacity_fraction"].get<double>(), 1.0);
    }
  }
  const RunResult clean = ercube("info" + kSmall + " -p 'transfer.points=[[0,1,1,1,0.01],[1,1,1,1,0.01]]'");
  EXPECT_EQ(clean.err, "");
}
