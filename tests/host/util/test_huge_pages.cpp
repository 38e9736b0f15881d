// When ercube executes itself again with huge pages for its heap, and what it then reports
// (host/util/huge_pages.h).
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <string>

#include <unistd.h>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "host/util/huge_pages.h"

namespace ercube {
namespace {

HugePageEnvironment madvise() {
  HugePageEnvironment e;
  e.thp_policy = "always [madvise] never";
  return e;
}

// The plan for `e` executes nothing and says the heap has `state`.
void expectNoExec(const HugePageEnvironment& e, HugePages state) {
  const HugePagePlan p = planHugePages(e);
  EXPECT_FALSE(p.reexec);
  EXPECT_EQ(p.state, state);
}

TEST(HugePages, MadvisePolicyExecutesAgainWithTheTunable) {
  const HugePagePlan p = planHugePages(madvise());
  EXPECT_TRUE(p.reexec);
  EXPECT_EQ(p.state, HugePages::Advised);
  EXPECT_EQ(p.tunables, "glibc.malloc.hugetlb=1");
}

TEST(HugePages, OtherTunablesAreKept) {
  HugePageEnvironment e = madvise();
  e.glibc_tunables = "glibc.malloc.arena_max=2";
  const HugePagePlan p = planHugePages(e);
  ASSERT_TRUE(p.reexec);
  EXPECT_EQ(p.tunables, "glibc.malloc.arena_max=2:glibc.malloc.hugetlb=1");
}

TEST(HugePages, ATunableAlreadySetIsNeverExecutedAgain) {
  // Set by ercube's own exec (so no loop), or by the user, whose value stands.
  HugePageEnvironment e = madvise();
  e.glibc_tunables = "glibc.malloc.arena_max=2:glibc.malloc.hugetlb=1";
  expectNoExec(e, HugePages::Advised);
  e.glibc_tunables = "glibc.malloc.hugetlb=0";
  expectNoExec(e, HugePages::Off);
  e.glibc_tunables = "glibc.malloc.hugetlb=1:glibc.malloc.hugetlb=0";  // glibc takes the last
  EXPECT_EQ(planHugePages(e).state, HugePages::Off);
}

TEST(HugePages, TheTunablesValueIsANumberOfItsOwnName) {
  HugePageEnvironment e = madvise();
  // 2 asks for hugetlbfs pages, not transparent ones: with none reserved glibc uses plain pages.
  e.glibc_tunables = "glibc.malloc.hugetlb=2";
  EXPECT_EQ(planHugePages(e).state, HugePages::Off);
  e.glibc_tunables = "glibc.malloc.hugetlb=0x1";
  EXPECT_EQ(planHugePages(e).state, HugePages::Advised);
  e.glibc_tunables = "glibc.malloc.hugetlb=0x0";
  EXPECT_EQ(planHugePages(e).state, HugePages::Off);
  e.glibc_tunables = "glibc.malloc.hugetlb=";
  EXPECT_EQ(planHugePages(e).state, HugePages::Off);
  EXPECT_FALSE(planHugePages(e).reexec);
  // Another tunable whose name starts the same, and an entry without a value, are not it.
  e.glibc_tunables = "glibc.malloc.hugetlbX=0:glibc.malloc.hugetlb";
  EXPECT_TRUE(planHugePages(e).reexec);
  EXPECT_EQ(planHugePages(e).tunables, "glibc.malloc.hugetlbX=0:glibc.malloc.hugetlb:glibc.malloc.hugetlb=1");
}

// The image ercube executed never executes again: not even when glibc dropped the tunable (a
// secure-mode process, setuid or with file capabilities), which would otherwise loop for ever.
TEST(HugePages, NeverASecondExec) {
  HugePageEnvironment e = madvise();
  e.executed_again = true;
  expectNoExec(e, HugePages::Off);
  e = madvise();
  e.secure = true;
  expectNoExec(e, HugePages::Off);
}

TEST(HugePages, OtherPoliciesNeedNoExec) {
  HugePageEnvironment e;
  e.thp_policy = "[always] madvise never";
  expectNoExec(e, HugePages::KernelAlways);
  e.thp_policy = "always madvise [never]";
  expectNoExec(e, HugePages::Unavailable);
  e.thp_policy = "";  // no /sys/kernel/mm/transparent_hugepage (not Linux, or a container without it)
  EXPECT_EQ(planHugePages(e).state, HugePages::Unavailable);
  // The policy decides over the tunable, which only asks.
  e.thp_policy = "[always] madvise never";
  e.glibc_tunables = "glibc.malloc.hugetlb=0";
  EXPECT_EQ(planHugePages(e).state, HugePages::KernelAlways);
  e.thp_policy = "always madvise [never]";
  e.glibc_tunables = "glibc.malloc.hugetlb=1";
  EXPECT_EQ(planHugePages(e).state, HugePages::Unavailable);
}

TEST(HugePages, TurnedOffByTheUserASanitizerOrValgrind) {
  HugePageEnvironment e = madvise();
  e.opt_out = "0";
  expectNoExec(e, HugePages::Off);
  e = madvise();
  e.opt_out = "1";  // anything but 0 leaves it on
  EXPECT_TRUE(planHugePages(e).reexec);
  e = madvise();
  e.sanitized = true;
  EXPECT_FALSE(planHugePages(e).reexec);
  e.glibc_tunables = "glibc.malloc.hugetlb=1";  // the sanitizer's allocator ignores it
  EXPECT_EQ(planHugePages(e).state, HugePages::Off);
  e = madvise();
  e.ld_preload = "/usr/libexec/valgrind/vgpreload_core-amd64-linux.so";  // it would not follow the exec
  expectNoExec(e, HugePages::Off);
}

// The real binary: its report says what its heap has, as the policy of this machine decides.
// With the variables cleared, `sim` on a "madvise" machine must report "advised", which only the
// exec can give it; with ERCUBE_HUGE_PAGES=0 it must report "off", and so must `render`, which
// does not execute itself again (the golden model advises its own large buffers).
TEST(HugePages, TheBinaryReportsWhatItsHeapHas) {
  const HugePageEnvironment here = currentHugePageEnvironment();
  HugePageEnvironment clean;
  clean.thp_policy = here.thp_policy;
  clean.sanitized = here.sanitized;
  const HugePages expected = planHugePages(clean).state;
  const HugePages withoutExec = expected == HugePages::Advised ? HugePages::Off : expected;
  const std::string out = testing::TempDir() + "ercube_huge_pages_" + std::to_string(::getpid());
  struct Run {
    const char* command;
    bool optOut;
    HugePages want;
  };
  for (const Run& run :
       {Run{"sim", false, expected}, Run{"sim", true, withoutExec}, Run{"render", false, withoutExec}}) {
    const std::string cmd = std::string("env -u GLIBC_TUNABLES -u LD_PRELOAD -u ") + kExecutedAgain + " " +
                            (run.optOut ? "ERCUBE_HUGE_PAGES=0 " : "-u ERCUBE_HUGE_PAGES ") + "'" + ERCUBE_BINARY +
                            "' " + run.command + " -p 'volume.size=[8,8,8]' -p 'camera.image=[8,8]' --out '" + out +
                            "' > /dev/null 2>&1";
    ASSERT_EQ(std::system(cmd.c_str()), 0) << cmd;
    std::ifstream in(out + "/report.json");
    const auto report = nlohmann::json::parse(in);
    EXPECT_EQ(report.at("huge_pages").get<std::string>(), hugePagesName(run.want)) << cmd;
  }
  std::filesystem::remove_all(out);
}

}  // namespace
}  // namespace ercube
