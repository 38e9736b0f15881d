// The bounded array: every storage element has a capacity that the frame never exceeds, memories
// too small for a frame are refused before the run, links carry at most their width in words,
// and the host interface's cycles follow the words it moves.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <regex>

#include <unistd.h>

#include "host/util/error.h"
#include "host/driver/run.h"
#include "host/scene/scene.h"
#include "tests/host/regression_scenes.h"

namespace ercube {
namespace {

using testing_util::regressionScenes;

// Every "<element>.capacity_entries" has a "<element>.peak_entries" no larger; returns how many
// elements were checked.
int expectPeaksWithinCapacities(const sim::Stats& stats) {
  int checked = 0;
  for (const auto& [name, c] : stats.counters()) {
    if (!name.ends_with(".capacity_entries")) continue;
    const std::string element = name.substr(0, name.size() - std::string(".capacity_entries").size());
    EXPECT_TRUE(stats.hasCounter(element + ".peak_entries")) << element;
    if (!stats.hasCounter(element + ".peak_entries")) continue;
    EXPECT_LE(stats.get(element + ".peak_entries"), c.value()) << element;
    EXPECT_GE(c.value(), 1u) << element;
    ++checked;
  }
  return checked;
}

TEST(Storage, PeakNeverExceedsCapacityOnEveryRegressionScene) {
  const auto files = regressionScenes();
  ASSERT_GE(files.size(), 8u);
  for (const auto& f : files) {
    SCOPED_TRACE(f.filename().string());
    const auto s = simulateScene(loadScene(f, {}), SimOptions{});
    ASSERT_TRUE(s->bit_exact) << s->first_difference;
    const int pes = s->report["pes"].get<int>();
    // Per PE: voxel FIFO, neighbour and record buffers, compositing buffer, 4 composite outboxes,
    // accumulators, 3 merge outboxes, 2 link queues, the baseplane buffer.
    EXPECT_EQ(expectPeaksWithinCapacities(s->run.stats), 15 * pes);
    // storage_per_pe names every element, and the peak bytes add up.
    uint64_t sum = 0;
    for (const auto& [name, b] : s->report["storage_per_pe"].items()) sum += b.get<uint64_t>();
    EXPECT_EQ(s->report["peak_buffer_bytes_per_pe"].get<uint64_t>(), sum);
    EXPECT_TRUE(s->report["storage_per_pe"].contains("composite.buffer"));
    EXPECT_TRUE(s->report["storage_per_pe"].contains("link.queue_right"));
    EXPECT_TRUE(s->report["storage_per_pe"].contains("gradient.voxel_fifo"));
  }
}

// The smallest capacities still give the golden model's bits (only the cycles grow).
TEST(Storage, SmallestQueuesAndNarrowestLinksAreBitExact) {
  const std::vector<std::string> smallest = {"arch.outbox_depth=1", "arch.link_queue_depth=1", "arch.fifo_depth=2",
                                             "arch.link_width=1", "arch.link_word_bits=8"};
  for (const char* scene : {"checker-er-z-p4.toml", "checker-f2b-et-y-p6.toml", "checker-under-z-p8.toml"}) {
    SCOPED_TRACE(scene);
    const auto file = std::filesystem::path(ERCUBE_SOURCE_DIR) / "traces/scenes/regress" / scene;
    const auto base = simulateScene(loadScene(file, {}), SimOptions{});
    const auto tight = simulateScene(loadScene(file, smallest), SimOptions{});
    ASSERT_TRUE(tight->bit_exact) << tight->first_difference;
    EXPECT_EQ(tight->report["baseplane_checksum"], base->report["baseplane_checksum"]);
    EXPECT_GT(tight->run.cycles_render, base->run.cycles_render);
    expectPeaksWithinCapacities(tight->run.stats);
  }
}

TEST(Storage, MemoryTooSmallForTheFrameIsRefusedBeforeTheRun) {
  const auto file = std::filesystem::path(ERCUBE_SOURCE_DIR) / "traces/scenes/regress/checker-er-z-p4.toml";
  for (const char* memory : {"voxel_fifo", "composite_buffer", "accumulators", "readout"}) {
    SCOPED_TRACE(memory);
    try {
      (void)simulateScene(loadScene(file, {fmt::format("arch.{}_entries=1", memory)}), SimOptions{});
      ADD_FAILURE() << "not refused";
    } catch (const Error& e) {
      EXPECT_EQ(e.exitCode(), kExitDataErr);
      const std::string m = e.what();
      EXPECT_NE(m.find(fmt::format("arch.{}_entries: pe[", memory)), std::string::npos) << m;
      EXPECT_NE(m.find("the capacity is 1"), std::string::npos) << m;
      EXPECT_EQ(m.find('\n'), std::string::npos) << m;
      // The figure it names is enough: the frame runs with it, bit-exact.
      const std::regex needs(R"(needs (\d+) entries)");
      std::smatch g;
      ASSERT_TRUE(std::regex_search(m, g, needs)) << m;
      const auto s =
          simulateScene(loadScene(file, {fmt::format("arch.{}_entries={}", memory, g[1].str())}), SimOptions{});
      EXPECT_TRUE(s->bit_exact);
      EXPECT_EQ(s->report["memory_entries"][memory].get<uint64_t>(), std::stoull(g[1].str()));
    }
  }
}

TEST(Storage, AutoAndNumbersAreTheOnlyEntryValues) {
  const auto file = std::filesystem::path(ERCUBE_SOURCE_DIR) / "traces/scenes/regress/checker-er-z-p4.toml";
  EXPECT_NO_THROW((void)loadScene(file, {"arch.readout_entries=\"auto\""}));
  try {
    (void)loadScene(file, {"arch.readout_entries=\"big\""});
    ADD_FAILURE() << "accepted";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("arch.readout_entries: expected an integer in [1, 4294967296] or \"auto\""),
              std::string::npos)
        << e.what();
  }
}

// A wire carries at most link_width words a cycle, and a message's words are its bits rounded up.
TEST(Storage, LinksCarryAtMostTheirWidthInWords) {
  const auto file = std::filesystem::path(ERCUBE_SOURCE_DIR) / "traces/scenes/regress/checker-er-z-p4.toml";
  for (unsigned width : {1u, 2u, 8u}) {
    SCOPED_TRACE(width);
    const auto s = simulateScene(loadScene(file, {fmt::format("arch.link_width={}", width)}), SimOptions{});
    ASSERT_TRUE(s->bit_exact);
    const sim::Stats& st = s->run.stats;
    for (const auto& [name, c] : st.counters()) {
      if (!name.ends_with(".link.words_right") && !name.ends_with(".link.words_left")) continue;
      const std::string side = name.ends_with("right") ? "right" : "left";
      const std::string link =
          name.substr(0, name.size() - std::string(".words_right").size() + (side == "left" ? 1 : 0));
      const uint64_t words = c.value(), bits = st.get(link + ".bits_" + side),
                     msgs = st.get(link + ".messages_" + side);
      EXPECT_LE(words, s->run.cycles_render * width) << name;
      EXPECT_GE(words * 32, bits) << name;
      EXPECT_LT(words * 32, bits + 32 * msgs) << name;  // each message rounds up by less than a word
    }
    EXPECT_LE(s->report["link"]["busiest_utilisation"].get<double>(), 1.0);
  }
}

TEST(Storage, HostInterfaceCyclesFollowTheWordsItMoves) {
  const auto file = std::filesystem::path(ERCUBE_SOURCE_DIR) / "traces/scenes/regress/checker-er-z-p4.toml";
  const auto a = simulateScene(loadScene(file, {"arch.host_words_per_cycle=4"}), SimOptions{});
  const auto b = simulateScene(loadScene(file, {"arch.host_words_per_cycle=16"}), SimOptions{});
  for (const auto* s : {a.get(), b.get()}) {
    const uint64_t rate = s == a.get() ? 4 : 16;
    EXPECT_EQ(s->run.cycles_load, (s->run.host_words_load + rate - 1) / rate);
    EXPECT_EQ(s->run.cycles_readout, (s->run.host_words_readout + rate - 1) / rate);
    EXPECT_EQ(s->run.cycles, s->run.cycles_load + s->run.cycles_render + s->run.cycles_readout);
    EXPECT_EQ(s->report["host_io_words"].get<uint64_t>(), s->run.host_words_load + s->run.host_words_readout);
  }
  // The volume (32^3 voxels, skewed over 4 modules) is most of the load; every baseplane ray is
  // read out once, four words each.
  EXPECT_GE(a->run.host_words_load, 32u * 32 * 32);
  const uint64_t rays = uint64_t(a->run.width) * uint64_t(a->run.height);
  EXPECT_EQ(a->run.host_words_readout, 4 * rays);
  EXPECT_EQ(a->run.cycles_render, b->run.cycles_render);  // the render does not depend on the host rate
  EXPECT_LT(b->run.cycles, a->run.cycles);
}

}  // namespace
}  // namespace ercube

namespace ercube {
namespace {

// --vcd traces every queue's occupancy and every memory's fill as 32-bit signals beside the
// stages' valid and stall bits, and GTKWave's vcd2fst reads the file.
TEST(Storage, WaveformsCarryEveryFillAndGtkwaveReadsThem) {
  const auto file = std::filesystem::path(ERCUBE_SOURCE_DIR) / "traces/scenes/regress/checker-er-z-p4.toml";
  const auto dir = std::filesystem::temp_directory_path() / ("ercube-vcd-" + std::to_string(::getpid()));
  std::filesystem::create_directories(dir);
  SimOptions o;
  o.waveform.file = (dir / "w.vcd").string();
  o.waveform.begin = 0;
  o.waveform.end = 3000;
  const auto s = simulateScene(loadScene(file, {}), o);
  ASSERT_TRUE(s->bit_exact);
  std::ifstream in(o.waveform.file);
  std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  // pe[2]'s scopes, in the file's hierarchy: the memories and queues each have a 32-bit fill.
  for (const char* scope : {"voxel_fifo", "neighbour_buffer", "record_buffer", "buffer", "loop", "to_link", "to_merge",
                            "to_readout", "accumulators", "to_composite", "queue_right", "queue_left", "baseplane"})
    EXPECT_NE(text.find(std::string("$scope module ") + scope + " $end\n$var wire 32 "), std::string::npos) << scope;
  EXPECT_NE(text.find("$var wire 1 "), std::string::npos);  // valid and stall bits
  if (std::system("command -v vcd2fst >/dev/null 2>&1") != 0)
    GTEST_SKIP() << "vcd2fst (gtkwave) not installed; host/scripts/setup.sh installs it";
  const std::string cmd = "vcd2fst '" + o.waveform.file + "' '" + (dir / "w.fst").string() + "' >/dev/null 2>&1";
  EXPECT_EQ(std::system(cmd.c_str()), 0) << cmd;
  EXPECT_GT(std::filesystem::file_size(dir / "w.fst"), 0u);
  std::filesystem::remove_all(dir);
}

}  // namespace
}  // namespace ercube
