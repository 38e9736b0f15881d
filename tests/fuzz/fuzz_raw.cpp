// libFuzzer target: the headerless raw reader through loadVolume with a scene-like spec. The first
// 8 bytes are the spec: size.x, size.y, size.z as little-endian int16 (negative and zero allowed),
// the sample type (u8, u16, u12, f32 or an unknown name) and the voxel bits; the rest is the file.
#include <string>

#include "host/volume/volume.h"
#include "tests/fuzz/fuzz_common.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  if (size < 8) return 0;
  static const char* kTypes[] = {"u8", "u16", "u12", "f32", "s8"};
  auto s16 = [&](int k) { return int(int16_t(uint16_t(data[2 * k] | (data[2 * k + 1] << 8)))); };
  ercube::VolumeSpec spec;
  spec.generator.clear();
  spec.size = {s16(0), s16(1), s16(2)};
  spec.type = kTypes[data[6] % 5];
  const int bits = 6 + data[7] % 12;  // 6..17: out-of-range bits must be an Error too
  spec.file = ercube::fuzz::writeFile("volume.raw", data + 8, size - 8);
  ercube::fuzz::expectErrorOrSuccess(spec.file.string(), [&] { (void)ercube::loadVolume(spec, bits); });
  return 0;
}
