// The progress line of long runs: the bar, the durations and the time left, and that ercube sim
// draws it on a terminal only.
#include <gtest/gtest.h>

#include <cstdio>
#include <cstdlib>
#include <unistd.h>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "host/util/progress.h"

namespace ercube {
namespace {

TEST(Progress, BarFillsWithTheFractionAndStaysInsideItsWidth) {
  EXPECT_EQ(progressBar(0, 4), "[....]");
  EXPECT_EQ(progressBar(0.5, 4), "[##..]");
  EXPECT_EQ(progressBar(0.99, 4), "[###.]");
  EXPECT_EQ(progressBar(1, 4), "[####]");
  EXPECT_EQ(progressBar(1.7, 4), "[####]");  // the plan's samples are a prediction: never past the end
  EXPECT_EQ(progressBar(-1, 4), "[....]");
}

TEST(Progress, DurationsAndTimeLeft) {
  EXPECT_EQ(durationText(42.4), "42s");
  EXPECT_EQ(durationText(185), "3m05s");
  EXPECT_EQ(durationText(4320), "1h12m");
  EXPECT_EQ(durationText(-1), "?");
  EXPECT_DOUBLE_EQ(timeLeft(10, 0.25), 30);
  EXPECT_DOUBLE_EQ(timeLeft(10, 1), 0);
  EXPECT_DOUBLE_EQ(timeLeft(10, 1.2), 0);
  EXPECT_LT(timeLeft(10, 0), 0);  // nothing done yet: unknown
}

std::string slurp(const std::filesystem::path& p) {
  std::ifstream f(p, std::ios::binary);
  std::stringstream ss;
  ss << f.rdbuf();
  return ss.str();
}

// On a terminal (a pseudo-terminal from script(1), part of every Debian system) ercube sim draws
// the bar; into a file it writes no progress at all, not even a carriage return.
TEST(Progress, SimDrawsTheBarOnATerminalOnly) {
  const auto dir = std::filesystem::temp_directory_path() / ("ercube_progress_" + std::to_string(::getpid()));
  std::filesystem::create_directories(dir);
  const std::string args = std::string("'") + ERCUBE_BINARY +
                           "' sim -p volume.size=[24,24,24] -p camera.eye=[12,12,-6] -p camera.look_at=[12,12,12] "
                           "-p camera.image=[32,32] --pes 4";
  const auto plain = dir / "plain.txt", tty = dir / "tty.txt";
  ASSERT_EQ(std::system((args + " --out '" + (dir / "a").string() + "' >/dev/null 2>'" + plain.string() + "'").c_str()),
            0);
  const std::string off = slurp(plain);
  EXPECT_EQ(off.find("simulating"), std::string::npos) << off;
  EXPECT_EQ(off.find('\r'), std::string::npos) << off;
  const std::string viaPty =
      "script -qec \"" + args + " --out '" + (dir / "b").string() + "'\" /dev/null >'" + tty.string() + "' 2>&1";
  ASSERT_EQ(std::system(viaPty.c_str()), 0);
  const std::string on = slurp(tty);
  EXPECT_NE(on.find("simulating ["), std::string::npos) << on;
  EXPECT_NE(on.find(" % "), std::string::npos) << on;
  EXPECT_NE(on.find("left"), std::string::npos) << on;
  std::filesystem::remove_all(dir);
}

}  // namespace
}  // namespace ercube
