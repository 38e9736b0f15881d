#include "host/util/huge_pages.h"

#include <cstdlib>
#include <fstream>
#include <sstream>
#include <string_view>

#include <sys/auxv.h>
#include <unistd.h>

namespace ercube {

namespace {

constexpr std::string_view kTunable = "glibc.malloc.hugetlb";

// The value of glibc.malloc.hugetlb in a GLIBC_TUNABLES string (tunables are name=value,
// separated by colons), if it is there.
std::optional<std::string> tunableValue(const std::string& tunables) {
  std::istringstream in(tunables);
  std::optional<std::string> value;
  for (std::string item; std::getline(in, item, ':');) {
    const auto eq = item.find('=');
    if (eq != std::string::npos && item.compare(0, eq, kTunable) == 0) value = item.substr(eq + 1);
  }
  return value;  // the last one wins, as in glibc
}

bool policyIs(const std::string& policy, const char* mode) {
  return policy.find(std::string("[") + mode + "]") != std::string::npos;
}

}  // namespace

const char* hugePagesName(HugePages state) {
  switch (state) {
    case HugePages::Advised:
      return "advised";
    case HugePages::KernelAlways:
      return "kernel-always";
    case HugePages::Unavailable:
      return "unavailable";
    case HugePages::Off:
      return "off";
  }
  return "?";
}

HugePagePlan planHugePages(const HugePageEnvironment& env) {
  HugePagePlan plan;
  // The kernel's policy first: the tunable only asks, and "always" gives huge pages unasked.
  if (policyIs(env.thp_policy, "always")) {
    plan.state = HugePages::KernelAlways;
    return plan;
  }
  if (!policyIs(env.thp_policy, "madvise")) {
    plan.state = HugePages::Unavailable;
    return plan;
  }
  plan.state = HugePages::Off;
  if (env.sanitized) return plan;  // a sanitizer's allocator is its own: the tunable does nothing
  if (const auto v = env.glibc_tunables ? tunableValue(*env.glibc_tunables) : std::nullopt) {
    // Set already, by ercube's own exec or by the user, whose choice stands. Only 1 asks for
    // transparent huge pages; 2 asks for hugetlbfs pages, which glibc silently goes without
    // when the machine reserves none (vm.nr_hugepages = 0 here: measured, no huge page at all).
    if (std::strtol(v->c_str(), nullptr, 0) == 1) plan.state = HugePages::Advised;
    return plan;
  }
  const bool underValgrind = env.ld_preload && env.ld_preload->find("vgpreload") != std::string::npos;
  // After ercube's own exec the tunable is gone only if glibc dropped it (secure mode): never a
  // second exec. valgrind does not follow an exec unless told to.
  if (env.executed_again || env.secure || underValgrind || (env.opt_out && *env.opt_out == "0")) return plan;
  plan.state = HugePages::Advised;
  plan.reexec = true;
  plan.tunables = env.glibc_tunables && !env.glibc_tunables->empty() ? *env.glibc_tunables + ":" : "";
  plan.tunables.append(kTunable).append("=1");
  return plan;
}

HugePageEnvironment currentHugePageEnvironment() {
  auto env = [](const char* name) -> std::optional<std::string> {
    const char* v = std::getenv(name);
    return v ? std::optional<std::string>(v) : std::nullopt;
  };
  HugePageEnvironment e;
  e.glibc_tunables = env("GLIBC_TUNABLES");
  e.opt_out = env("ERCUBE_HUGE_PAGES");
  e.ld_preload = env("LD_PRELOAD");
  e.executed_again = std::getenv(kExecutedAgain) != nullptr;
  e.secure = ::getauxval(AT_SECURE) != 0;
  std::ifstream policy("/sys/kernel/mm/transparent_hugepage/enabled");
  std::getline(policy, e.thp_policy);
#if defined(__SANITIZE_ADDRESS__) || defined(__SANITIZE_THREAD__)
  e.sanitized = true;
#endif
  return e;
}

void useHugePages(char** argv) {
  const HugePagePlan plan = planHugePages(currentHugePageEnvironment());
  if (!plan.reexec) return;
  const char* old = std::getenv("GLIBC_TUNABLES");
  const std::optional<std::string> saved = old ? std::optional<std::string>(old) : std::nullopt;
  if (::setenv("GLIBC_TUNABLES", plan.tunables.c_str(), 1) == 0 && ::setenv(kExecutedAgain, "1", 1) == 0)
    ::execv("/proc/self/exe", argv);
  // Still here: the exec failed. Run on without huge pages, with the environment as it was (so
  // that hugePagesState() says "off" and children do not inherit a tunable this process lacks).
  if (saved)
    ::setenv("GLIBC_TUNABLES", saved->c_str(), 1);
  else
    ::unsetenv("GLIBC_TUNABLES");
  ::unsetenv(kExecutedAgain);
}

HugePages hugePagesState() {
  const HugePagePlan plan = planHugePages(currentHugePageEnvironment());
  // A plan that still says "execute again" was not carried out (useHugePages was not called,
  // or its exec failed): this heap asked for nothing.
  const bool execSkippedOrFailed = plan.reexec;
  return execSkippedOrFailed ? HugePages::Off : plan.state;
}

}  // namespace ercube
