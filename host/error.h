#pragma once
// One exception type for every user-facing failure. Its message is the whole one-line report
// ("scene.toml: camera.fov_deg: expected a number in (0, 180), got 200"); main() prints it and
// returns kExitUsage or kExitFailure.
#include <stdexcept>
#include <string>

namespace ercube {

class Error : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

inline constexpr int kExitFailure = 1;   // bad input or a failed run
inline constexpr int kExitMismatch = 2;  // ercube sim: array and golden model differ
inline constexpr int kExitUsage = 64;    // command-line misuse (EX_USAGE)

}  // namespace ercube
