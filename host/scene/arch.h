#pragma once
// The scene's [arch] table: the array's architecture parameters (rtl::ArchParams), each key
// declared once with its range, unit and documentation.
#include <functional>
#include <string>
#include <vector>

#include "host/scene/scene.h"
#include "rtl_model/params.h"

namespace ercube {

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
