// The VCD writer: output parsed back by a tiny VCD reader and checked value by value.
#include <gtest/gtest.h>

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>
#include <string>
#include <vector>

#include "sim/kernel.h"

using sim::Cycle;

namespace {

struct Vcd {
  std::string timescale;
  std::map<std::string, std::string> idOf;                                              // full dotted name -> id
  std::map<std::string, unsigned> widthOf;                                              // full dotted name -> width
  std::map<std::string, std::vector<std::pair<std::uint64_t, std::uint64_t>>> changes;  // by id
  std::vector<std::uint64_t> times;
  bool enddefs = false;

  // Value of `name` at time t (the last change at or before t); -1 if none yet.
  long long at(const std::string& name, std::uint64_t t) const {
    const auto& ch = changes.at(idOf.at(name));
    long long v = -1;
    for (auto [tt, x] : ch)
      if (tt <= t) v = (long long)x;
    return v;
  }
};

Vcd parseVcd(const std::string& path) {
  std::ifstream f(path);
  EXPECT_TRUE(f.good()) << path;
  std::vector<std::string> tok;
  for (std::string w; f >> w;) tok.push_back(w);
  Vcd v;
  std::vector<std::string> scope;
  std::uint64_t now = 0;
  for (std::size_t i = 0; i < tok.size(); ++i) {
    const std::string& w = tok[i];
    if (!v.enddefs) {
      if (w == "$timescale") {
        while (tok[++i] != "$end") v.timescale += tok[i];
      } else if (w == "$scope") {
        EXPECT_EQ(tok[i + 1], "module");
        scope.push_back(tok[i + 2]);
        EXPECT_EQ(tok[i + 3], "$end");
        i += 3;
      } else if (w == "$upscope") {
        scope.pop_back();
        ++i;
      } else if (w == "$var") {
        EXPECT_EQ(tok[i + 1], "wire");
        std::string name;
        for (auto& s : scope) name += s + ".";
        name += tok[i + 4];
        v.idOf[name] = tok[i + 3];
        v.widthOf[name] = unsigned(std::stoul(tok[i + 2]));
        EXPECT_EQ(tok[i + 5], "$end");
        i += 5;
      } else if (w == "$enddefinitions") {
        v.enddefs = true;
        ++i;
      } else if (w == "$date" || w == "$version" || w == "$comment") {
        while (tok[++i] != "$end") {}
      }
      continue;
    }
    if (w == "$dumpvars" || w == "$end") continue;
    if (w[0] == '#') {
      now = std::stoull(w.substr(1));
      if (!v.times.empty()) {
        EXPECT_GT(now, v.times.back()) << "time must increase";
      }
      v.times.push_back(now);
    } else if (w[0] == 'b') {
      v.changes[tok[i + 1]].emplace_back(now, std::stoull(w.substr(1), nullptr, 2));
      ++i;
    } else if (w[0] == '0' || w[0] == '1') {
      v.changes[w.substr(1)].emplace_back(now, std::uint64_t(w[0] - '0'));
    } else {
      ADD_FAILURE() << "unexpected token " << w;
    }
  }
  return v;
}

// Counts up to 30, toggles a bit, then sleeps for good.
struct Counter : sim::Module {
  sim::Register<std::uint32_t> count{*this, "count", 0};
  sim::Register<bool> toggle{*this, "toggle", false};
  using Module::Module;
  void evaluate(Cycle now) override {
    if (now >= 30) return sleep();
    count.write(count.read() + 1);
    toggle.write(!toggle.read());
    busy();
  }
};

std::string tmpPath(const char* name) {
  return (std::filesystem::temp_directory_path() / (std::string(name) + "_" + std::to_string(::getpid()) + ".vcd"))
      .string();
}

}  // namespace

TEST(Vcd, WindowedValuesReadBack) {
  std::string path = tmpPath("ercube_vcd");
  {
    sim::Simulator s;
    sim::Module top(s, "top");
    sim::Module pe(top, sim::indexed("pe", 3));
    Counter c(pe, "ctr");
    Counter other(top, "untraced");
    s.traceVcd(path, 5, 40);
    s.trace(c.count);
    s.trace(c.toggle);
    s.run(100);  // cycles 31..99 are skipped in one step; the window ends inside that stretch
    EXPECT_GT(s.skippedCycles(), 60u);
  }
  Vcd v = parseVcd(path);
  EXPECT_TRUE(v.enddefs);
  EXPECT_EQ(v.timescale, "1ns");
  ASSERT_EQ(v.idOf.count("top.pe[3].ctr.count"), 1u);
  ASSERT_EQ(v.idOf.count("top.pe[3].ctr.toggle"), 1u);
  EXPECT_EQ(v.idOf.size(), 2u);
  EXPECT_EQ(v.widthOf["top.pe[3].ctr.count"], 32u);
  EXPECT_EQ(v.widthOf["top.pe[3].ctr.toggle"], 1u);
  ASSERT_FALSE(v.times.empty());
  EXPECT_EQ(v.times.front(), 5u);  // nothing before the window
  EXPECT_EQ(v.times.back(), 40u);  // closed at the window's end
  // Value at time t = value read by modules during cycle t.
  for (std::uint64_t t = 5; t < 40; ++t) {
    EXPECT_EQ(v.at("top.pe[3].ctr.count", t), (long long)std::min<std::uint64_t>(t, 30)) << t;
    EXPECT_EQ(v.at("top.pe[3].ctr.toggle", t), (long long)(std::min<std::uint64_t>(t, 30) % 2)) << t;
  }
  // Only changes are written: count changes in 6..30, plus the initial dump at 5.
  EXPECT_EQ(v.changes[v.idOf["top.pe[3].ctr.count"]].size(), 26u);
  std::filesystem::remove(path);
}

TEST(Vcd, OffUnlessAskedFor) {
  std::string path = tmpPath("ercube_vcd_off");
  std::filesystem::remove(path);
  {
    sim::Simulator s;
    Counter c(s, "c");
    s.trace(c.count);  // traced but no traceVcd(): nothing written
    s.run(10);
  }
  EXPECT_FALSE(std::filesystem::exists(path));
}

TEST(Vcd, ChannelOccupancyAndCustomTrace) {
  std::string path = tmpPath("ercube_vcd_ch");
  struct Src : sim::Module {
    sim::Out<int> out{*this, "out"};
    using Module::Module;
    void evaluate(Cycle now) override {
      if (now < 3)
        out.push(int(now)), busy();
      else
        sleep();
    }
  };
  struct Dst : sim::Module {
    sim::In<int> in{*this, "in"};
    using Module::Module;
    void evaluate(Cycle) override {
      if (in.canPop())
        in.pop(), busy();
      else
        sleep();
    }
  };
  {
    sim::Simulator s;
    Src a(s, "a");
    Dst b(s, "b");
    sim::Channel<int> ch(s, "link", 4, 1);
    ch.connect(a.out, b.in);
    s.traceVcd(path, 0, 20);
    s.trace(ch, 8);
    s.trace("kernel.now", 16, [&s] { return s.now(); });
    s.run(20);
  }
  Vcd v = parseVcd(path);
  // Occupancy seen during cycle t: words pushed before t and not popped before t.
  std::vector<int> expect{0, 1, 2, 3, 3, 2, 1, 0, 0, 0};
  for (std::uint64_t t = 0; t < expect.size(); ++t) EXPECT_EQ(v.at("link.occupancy", t), expect[t]) << t;
  // The custom trace is sampled only in executed cycles; its value jumps over skipped ones.
  EXPECT_EQ(v.at("kernel.now", 3), 3);
  std::filesystem::remove(path);
}
