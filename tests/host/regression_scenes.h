#pragma once
// The regression scenes (traces/scenes/regress/*.toml), sorted: what the storage, readout and
// fault tests run on every one of.
#include <algorithm>
#include <filesystem>
#include <vector>

namespace ercube::testing_util {

inline std::vector<std::filesystem::path> regressionScenes() {
  std::vector<std::filesystem::path> files;
  for (const auto& e :
       std::filesystem::directory_iterator(std::filesystem::path(ERCUBE_SOURCE_DIR) / "traces/scenes/regress"))
    if (e.path().extension() == ".toml") files.push_back(e.path());
  std::sort(files.begin(), files.end());
  return files;
}

}  // namespace ercube::testing_util
