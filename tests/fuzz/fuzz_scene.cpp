// libFuzzer target: the scene parser, ercube::loadScene (host/scene/scene.h). The first byte picks how
// the rest is fed: as a TOML scene file, as one `-p key=value` override, or split at newlines into
// several overrides. A scene that loads is also written back out (toToml).
#include <string>
#include <vector>

#include "host/scene/scene.h"
#include "tests/fuzz/fuzz_common.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  if (size < 1) return 0;
  const int mode = data[0] % 3;
  const uint8_t* body = data + 1;
  const size_t n = size - 1;
  if (mode == 0) {
    const auto file = ercube::fuzz::writeFile("scene.toml", body, n);
    ercube::fuzz::expectErrorOrSuccess(file.string(), [&] {
      const ercube::Scene s = ercube::loadScene(file, {});
      (void)ercube::toToml(s);
    });
  } else {
    const std::string text(reinterpret_cast<const char*>(body), n);
    std::vector<std::string> overrides;
    if (mode == 1) {
      overrides.push_back(text);
    } else {
      size_t start = 0;
      for (size_t i = 0; i <= text.size(); ++i)
        if (i == text.size() || text[i] == '\n') overrides.push_back(text.substr(start, i - start)), start = i + 1;
    }
    ercube::fuzz::expectErrorOrSuccess("-p ", [&] {
      const ercube::Scene s = ercube::loadScene({}, overrides);
      (void)ercube::toToml(s);
    });
  }
  return 0;
}
