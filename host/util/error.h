#pragma once
// One exception type for every user-facing failure. Its message is the whole one-line report
// ("scene.toml: camera.fov_deg: expected a number in (0, 179], got 200") and it carries the exit
// code main() returns: bad input data unless the thrower says otherwise (README, "Exit codes").
#include <stdexcept>
#include <string>
#include <vector>

namespace ercube {

inline constexpr int kExitFailure = 1;            // a failed run: an internal error, or failed sweep points
inline constexpr int kExitMismatch = 2;           // ercube sim: array and golden model differ (or hung after a fault)
inline constexpr int kExitFaultMasked = 3;        // ercube sim --inject-fault: it struck, the frame is still bit-exact
inline constexpr int kExitFaultDidNotStrike = 4;  // ercube sim --inject-fault: no word to strike
inline constexpr int kExitUsage = 64;             // EX_USAGE: command-line misuse (options, -p syntax)
inline constexpr int kExitDataErr = 65;           // EX_DATAERR: bad input data (scene, volume, sweep, records)
inline constexpr int kExitNoInput = 66;           // EX_NOINPUT: an input file is missing or unreadable
inline constexpr int kExitCantCreate = 73;        // EX_CANTCREAT: an output cannot be written
inline constexpr int kExitInterrupted = 130;      // 128 + SIGINT

class Error : public std::runtime_error {
 public:
  explicit Error(const std::string& what, int exitCode = kExitDataErr)
      : std::runtime_error(what), exit_code_(exitCode) {}
  int exitCode() const { return exit_code_; }

 private:
  int exit_code_;
};

// "; did you mean PREFIXkey?" for the known key closest to `key` by edit distance (adjacent
// transpositions count as one edit), or "" when none is within a third of the key's length.
std::string didYouMean(const std::string& key, const std::vector<std::string>& known, const std::string& prefix = "");

}  // namespace ercube
