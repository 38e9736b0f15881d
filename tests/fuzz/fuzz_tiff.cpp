// libFuzzer target: the TIFF stack reader (ercube::readTiffStack through loadVolume). The first
// byte picks a single (multi-page) .tif file or a folder holding the input twice as two slices.
#include <filesystem>

#include <OpenImageIO/imageio.h>

#include "host/volume/volume.h"
#include "tests/fuzz/fuzz_common.h"

// OIIO's worker threads make each tiny decode wait for a pool hand-off (~50 ms of wall time per
// input on a busy machine); one thread decodes the same bytes.
extern "C" int LLVMFuzzerInitialize(int*, char***) {
  OIIO::attribute("threads", 1);
  return 0;
}

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  if (size < 1) return 0;
  ercube::VolumeSpec spec;
  spec.generator.clear();
  if (data[0] & 1) {
    const auto dir = ercube::fuzz::scratch() / "stack";
    std::filesystem::create_directories(dir);
    ercube::fuzz::writeFile("stack/a.tif", data + 1, size - 1);
    ercube::fuzz::writeFile("stack/b.TIFF", data + 1, size - 1);
    spec.file = dir;
  } else {
    spec.file = ercube::fuzz::writeFile("volume.tif", data + 1, size - 1);
  }
  ercube::fuzz::expectErrorOrSuccess(spec.file.string(), [&] { (void)ercube::loadVolume(spec, 8); });
  return 0;
}
