#pragma once
// From a scene to a programmed array: the register file and LUTs (rtl::Program) from the host's
// frame set-up, the skewed memory images, and the architecture parameters from [arch].
#include <functional>
#include <string>
#include <vector>

#include "host/frame/frame.h"
#include "rtl_model/params.h"
#include "rtl_model/program.h"

namespace ercube {

rtl::Program arrayProgram(const FrameSetup& frame);
// One [arch] key: its name, the string it also accepts ("auto": the host sizes the memory), its
// range and unit, a line of documentation, and how it sets and reads rtl::ArchParams.
struct ArchKey {
  const char* name;
  std::string special;  // "" or "auto"
  uint64_t lo, hi;
  const char* unit;
  const char* doc;
  std::function<void(rtl::ArchParams&, uint64_t)> set;
  std::function<uint64_t(const rtl::ArchParams&)> get;
};
const std::vector<ArchKey>& archKeys();

// [arch] keys (docs/architecture.md); unknown keys and bad values throw Error naming the key.
rtl::ArchParams archParams(const Scene& scene);
// The declaration as a Markdown table (ercube info --arch; docs/scene-format.md).
std::string archKeyTable();

}  // namespace ercube
