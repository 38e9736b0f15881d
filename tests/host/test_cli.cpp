// The ercube command line, run as a process: `info --json`, `render` outputs and report.json,
// the reference comparison, reproducibility from the written scene, and failures.
#include <gtest/gtest.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <random>
#include <sstream>
#include <string>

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
    const std::string cmd = std::string("'") + ERCUBE_BINARY + "' " + args + " >'" + o.string() + "' 2>'" + e.string() + "'";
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

TEST_F(Cli, InfoJsonIsOneObject) {
  const RunResult r = ercube("info --json" + kSmall);
  ASSERT_EQ(r.code, 0) << r.err;
  ASSERT_FALSE(r.out.empty());
  EXPECT_EQ(r.out.find('\n'), r.out.size() - 1) << "one line expected";
  const json j = json::parse(r.out);  // throws (fails the test) on anything but one JSON value
  ASSERT_TRUE(j.is_object());
  for (const char* k : {"method", "volume_size", "major_axis", "e_z", "regions", "predicted_samples_total"})
    EXPECT_TRUE(j.contains(k)) << k;
  EXPECT_EQ(j["method"], "er");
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
  EXPECT_DOUBLE_EQ(ju["predicted_samples_total"].get<double>(), j["predicted_samples_by_method"]["under"].get<double>());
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
  for (const char* k : {"samples_total", "samples_per_slice", "predicted_samples_total", "seconds", "method", "regions"})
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
  EXPECT_NEAR(double(sum), info["predicted_samples_total"].get<double>(), 0.1 * info["predicted_samples_total"].get<double>());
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
  EXPECT_LE(e["front_half"]["pixels"].get<int64_t>() + e["rear_half"]["pixels"].get<int64_t>(), e["pixels"].get<int64_t>());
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
  const struct { std::string args, mentions; } cases[] = {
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
