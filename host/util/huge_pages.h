#pragma once
// Transparent huge pages for ercube's heap (docs/performance.md, "Huge pages for the heap").
//
// The array's state is tens of MB spread over P PEs (record, slice and compositing buffers,
// voxel memories, and every module's channels and queues), and each cycle visits every PE's part
// of it: with 4 KiB pages most of those visits also miss in the TLB. glibc backs its heap with
// transparent huge pages when the tunable glibc.malloc.hugetlb=1 is set, but it reads
// GLIBC_TUNABLES only when a process starts. So when the kernel gives huge pages on request
// (THP policy "madvise") and the tunable is not set, ercube executes itself again, once, with it
// added, before it reads its arguments (only the libraries' static initialisers have run by
// then). ERCUBE_HUGE_PAGES=0 in the environment turns this off. Nothing depends on it but the
// speed: the cycles, frames and counters are the same either way.
#include <optional>
#include <string>

namespace ercube {

enum class HugePages {
  Advised,       // policy "madvise" and glibc.malloc.hugetlb=1: the heap asks for huge pages
  KernelAlways,  // the kernel's THP policy is "always": every anonymous mapping has them anyway
  Unavailable,   // the policy is "never", or not readable
  Off,           // not asked for: ERCUBE_HUGE_PAGES=0, glibc.malloc.hugetlb other than 1, a sanitizer, valgrind,
                 // a secure-mode process, or an exec that did not happen
};
const char* hugePagesName(HugePages state);  // "advised", "kernel-always", "unavailable", "off"

// The environment this decision reads; empty optionals are unset variables.
struct HugePageEnvironment {
  std::optional<std::string> glibc_tunables;  // GLIBC_TUNABLES
  std::optional<std::string> opt_out;         // ERCUBE_HUGE_PAGES
  std::optional<std::string> ld_preload;      // LD_PRELOAD (valgrind preloads its vgpreload_*.so)
  bool executed_again = false;                // kExecutedAgain is set: this image is ercube's own exec
  std::string thp_policy;  // /sys/kernel/mm/transparent_hugepage/enabled, e.g. "always [madvise] never"
  bool sanitized = false;  // built with a sanitizer (its allocator is not glibc's)
  bool secure = false;     // AT_SECURE (setuid, file capabilities): glibc drops the tunable
};

// Set in the environment of the exec: the new image never executes itself again, whatever
// glibc made of the tunable.
inline constexpr const char* kExecutedAgain = "ERCUBE_HUGE_PAGES_EXECUTED";

// What the process has, and whether it should execute itself again with `tunables` as its
// GLIBC_TUNABLES to get it. No side effects.
struct HugePagePlan {
  HugePages state = HugePages::Unavailable;
  bool reexec = false;
  std::string tunables;  // with reexec: GLIBC_TUNABLES for the new image (the old ones kept)
};
HugePagePlan planHugePages(const HugePageEnvironment& env);

// This process's environment.
HugePageEnvironment currentHugePageEnvironment();

// Called first in main(): may replace the process image (execv of /proc/self/exe with the same
// arguments and the tunable added). Returns if there is nothing to do or the exec fails.
void useHugePages(char** argv);

// What this process has, for reports.
HugePages hugePagesState();

}  // namespace ercube
