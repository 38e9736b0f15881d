#include "host/util/huge_pages.h"

#include <cstdlib>
#include <fstream>
#include <sstream>

#include <unistd.h>

namespace ercube {

namespace {

constexpr const char* kTunable = "glibc.malloc.hugetlb";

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
  if (const auto v = env.glibc_tunables ? tunableValue(*env.glibc_tunables) : std::nullopt) {
    // Set already: by ercube's own exec, or by the user, whose choice stands.
    plan.state = *v != "0" ? HugePages::Advised : HugePages::Off;
    return plan;
  }
  if (policyIs(env.thp_policy, "always")) {
    plan.state = HugePages::KernelAlways;
    return plan;
  }
  if (!policyIs(env.thp_policy, "madvise")) {
    plan.state = HugePages::Unavailable;
    return plan;
  }
  const bool underValgrind = env.ld_preload && env.ld_preload->find("vgpreload") != std::string::npos;
  if ((env.opt_out && *env.opt_out == "0") || env.sanitized || underValgrind) {
    // valgrind does not follow an exec unless told to, and a sanitizer's allocator is its own.
    plan.state = HugePages::Off;
    return plan;
  }
  plan.state = HugePages::Advised;
  plan.reexec = true;
  plan.tunables = env.glibc_tunables && !env.glibc_tunables->empty() ? *env.glibc_tunables + ":" : "";
  plan.tunables += std::string(kTunable) + "=1";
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
  if (::setenv("GLIBC_TUNABLES", plan.tunables.c_str(), 1) != 0) return;
  ::execv("/proc/self/exe", argv);
  // Still here: the exec failed. Run on without huge pages, with the environment as it was (so
  // that hugePagesState() says "off" and children do not inherit a tunable this process lacks).
  if (saved)
    ::setenv("GLIBC_TUNABLES", saved->c_str(), 1);
  else
    ::unsetenv("GLIBC_TUNABLES");
}

// A process whose plan still says "execute again" did not (useHugePages was not called, or its
// exec failed): its heap has no huge pages.
HugePages hugePagesState() {
  const HugePagePlan plan = planHugePages(currentHugePageEnvironment());
  return plan.reexec ? HugePages::Off : plan.state;
}

}  // namespace ercube
