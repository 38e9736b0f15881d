#include "host/cli/commands.h"

#ifndef ERCUBE_SOURCE_DIR
#define ERCUBE_SOURCE_DIR "."
#endif

namespace ercube {

std::filesystem::path sourceTree(const std::filesystem::path& marker) {
  if (std::filesystem::is_directory(marker)) return std::filesystem::current_path();
  return std::filesystem::path(ERCUBE_SOURCE_DIR);
}

}  // namespace ercube
