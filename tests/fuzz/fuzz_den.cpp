// libFuzzer target: the VolPack .den reader (ercube::readDen, and loadVolume's dispatch to it).
#include "host/volume/volume.h"
#include "tests/fuzz/fuzz_common.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const auto file = ercube::fuzz::writeFile("volume.den", data, size);
  ercube::VolumeSpec spec;
  spec.generator.clear();
  spec.file = file;
  const int bits = size ? 8 + data[size - 1] % 9 : 8;
  ercube::fuzz::expectErrorOrSuccess(file.string(), [&] { (void)ercube::loadVolume(spec, bits); });
  return 0;
}
