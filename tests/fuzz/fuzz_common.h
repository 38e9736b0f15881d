#pragma once
// Shared by the libFuzzer targets (docs/fuzzing.md): a per-process scratch folder for readers that
// take a path, and the one rule of every target: ercube::Error is the expected outcome for bad
// input; anything else (another exception type, a crash, a sanitizer report, an allocation over
// -malloc_limit_mb) escapes and is a finding.
#include <unistd.h>

#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <string>
#include <system_error>

#include "host/util/error.h"

namespace ercube::fuzz {

// /dev/shm/ercube-fuzz-<pid>/ (or $TMPDIR), removed at exit.
inline const std::filesystem::path& scratch() {
  static const std::filesystem::path dir = [] {
    std::error_code ec;
    std::filesystem::path base = std::filesystem::is_directory("/dev/shm", ec) ? std::filesystem::path("/dev/shm")
                                                                               : std::filesystem::temp_directory_path();
    std::filesystem::path d = base / ("ercube-fuzz-" + std::to_string(::getpid()));
    std::filesystem::create_directories(d);
    std::atexit([] {
      std::error_code e;
      std::filesystem::remove_all(scratch(), e);
    });
    return d;
  }();
  return dir;
}

// Writes `n` bytes to scratch()/name and returns the path.
inline std::filesystem::path writeFile(const std::string& name, const uint8_t* data, size_t n) {
  const std::filesystem::path p = scratch() / name;
  std::ofstream out(p, std::ios::binary | std::ios::trunc);
  out.write(reinterpret_cast<const char*>(data), std::streamsize(n));
  out.close();
  if (!out) std::abort();  // the harness itself failed (disk full?)
  return p;
}

// Runs f(); an ercube::Error is the expected rejection of bad input, everything else propagates.
// The message must be one line and contain `names` (the file, or "-p KEY" for an override).
template <class F>
void expectErrorOrSuccess(const std::string& names, F&& f) {
  try {
    f();
  } catch (const ercube::Error& e) {
    const std::string m = e.what();
    if (m.empty() || m.find('\n') != std::string::npos || m.find(names) == std::string::npos) {
      std::fprintf(stderr, "fuzz: bad error message (expected one line naming '%s'): %s\n", names.c_str(), m.c_str());
      std::abort();
    }
  }
}

}  // namespace ercube::fuzz
