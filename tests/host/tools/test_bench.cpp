// `ercube bench`, run as a process on tiny scenes: it runs, prints its tables and writes one JSON
// record per case with the figures docs/performance.md quotes. Structure only, never speed.
#include <gtest/gtest.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <random>
#include <sstream>
#include <string>

#include <sys/wait.h>

#include <nlohmann/json.hpp>

namespace fs = std::filesystem;
using nlohmann::json;

namespace {

std::string slurp(const fs::path& p) {
  std::ifstream in(p);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

class Bench : public ::testing::Test {
 protected:
  void SetUp() override {
    std::random_device rd;
    dir = fs::temp_directory_path() / ("ercube_test_bench_" + std::to_string(rd()) + std::to_string(rd()));
    fs::create_directories(dir);
  }
  void TearDown() override {
    std::error_code ec;
    fs::remove_all(dir, ec);
  }
  int run(const std::string& args) {
    const std::string cmd = std::string("'") + ERCUBE_BINARY + "' bench " + args + " >'" + (dir / "out.txt").string() +
                            "' 2>'" + (dir / "err.txt").string() + "'";
    const int status = std::system(cmd.c_str());
    out = slurp(dir / "out.txt");
    err = slurp(dir / "err.txt");
    return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  }
  fs::path dir;
  std::string out, err;
};

TEST_F(Bench, QuickRunPrintsTablesAndRecords) {
  const fs::path j = dir / "bench.json", c = dir / "bench.csv";
  ASSERT_EQ(run("--sizes 16 --quick --json '" + j.string() + "' --csv '" + c.string() + "'"), 0) << err;
  EXPECT_NE(out.find("golden model"), std::string::npos) << out;
  EXPECT_NE(out.find("cycle-accurate array"), std::string::npos) << out;
  EXPECT_NE(out.find("M samples/s"), std::string::npos) << out;
  EXPECT_NE(err.find("[1/"), std::string::npos) << "a progress line per case: " << err;
  const json records = json::parse(slurp(j));
  ASSERT_TRUE(records.is_array());
  ASSERT_EQ(records.size(), 4u);  // render and sim, checker and neuron
  for (const auto& r : records) {
    EXPECT_FALSE(r.contains("error")) << r.dump();
    EXPECT_GT(r["samples"].get<double>(), 0) << r.dump();
    EXPECT_GT(r["peak_rss_mib"].get<double>(), 0) << r.dump();
    EXPECT_GT(r["volume_bytes"].get<double>(), 0) << r.dump();
    if (r["kind"] == "sim") {
      EXPECT_TRUE(r["bit_exact"].get<bool>()) << r.dump();
      EXPECT_GT(r["cycles"].get<double>(), 0);
      EXPECT_TRUE(r.contains("pe_cycles_per_s"));
      EXPECT_EQ(r["pes"], 4);
    } else {
      EXPECT_TRUE(r.contains("samples_per_s"));
      EXPECT_EQ(r["threads"], 1);
    }
  }
  const std::string csv = slurp(c);
  EXPECT_EQ(std::count(csv.begin(), csv.end(), '\n'), 5) << csv;  // header and four rows
}

// --sim-threads: the array cases on threads, with the same cycles and baseplane as one thread.
TEST_F(Bench, SimThreadsKeepTheCycles) {
  const fs::path one = dir / "one.json", two = dir / "two.json";
  ASSERT_EQ(run("--sizes 16 --quick --volumes checker --json '" + one.string() + "'"), 0) << err;
  ASSERT_EQ(run("--sizes 16 --quick --volumes checker --sim-threads 2 --json '" + two.string() + "'"), 0) << err;
  EXPECT_NE(out.find("P=4 T=2"), std::string::npos) << out;
  const json a = json::parse(slurp(one)), b = json::parse(slurp(two));
  ASSERT_EQ(a.size(), b.size());
  for (size_t i = 0; i < a.size(); ++i)
    if (a[i]["kind"] == "sim") {
      EXPECT_EQ(a[i]["sim_threads"], 1);
      EXPECT_EQ(b[i]["sim_threads"], 2);
      EXPECT_EQ(a[i]["cycles"], b[i]["cycles"]);
      EXPECT_EQ(a[i]["checksum"], b[i]["checksum"]);
      EXPECT_TRUE(b[i]["bit_exact"].get<bool>());
    }
}

TEST_F(Bench, BadSizeIsAUsageError) {
  EXPECT_EQ(run("--sizes 2"), 64) << err;
  EXPECT_EQ(run("--volumes teapot --sizes 16"), 64) << err;
}

}  // namespace
