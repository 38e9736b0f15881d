// libFuzzer target: the NIfTI-1 reader (ercube::readNifti through loadVolume). The first byte
// picks the file form: the rest written as a .nii, gzip-compressed into a .nii.gz (so the header
// and data go through znzlib's gzip path), or written as-is to a .nii.gz (corrupt gzip streams).
#include <string>
#include <vector>

#include <zlib.h>

#include "host/volume/volume.h"
#include "tests/fuzz/fuzz_common.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  if (size < 1) return 0;
  const int mode = data[0] % 3;
  const int bits = 8 + (data[0] / 3) % 9;
  const uint8_t* body = data + 1;
  const size_t n = size - 1;
  ercube::VolumeSpec spec;
  spec.generator.clear();
  if (mode == 0) {
    spec.file = ercube::fuzz::writeFile("volume.nii", body, n);
  } else if (mode == 1) {
    // A gzip member (windowBits 15 + 16) of the body.
    std::vector<uint8_t> gz(compressBound(uLong(n)) + 64);
    z_stream zs{};
    if (deflateInit2(&zs, 6, Z_DEFLATED, 15 + 16, 8, Z_DEFAULT_STRATEGY) != Z_OK) std::abort();
    zs.next_in = const_cast<Bytef*>(body);
    zs.avail_in = uInt(n);
    zs.next_out = gz.data();
    zs.avail_out = uInt(gz.size());
    if (deflate(&zs, Z_FINISH) != Z_STREAM_END) std::abort();
    gz.resize(zs.total_out);
    deflateEnd(&zs);
    spec.file = ercube::fuzz::writeFile("volume.nii.gz", gz.data(), gz.size());
  } else {
    spec.file = ercube::fuzz::writeFile("volume.nii.gz", body, n);
  }
  ercube::fuzz::expectErrorOrSuccess(spec.file.string(), [&] { (void)ercube::loadVolume(spec, bits); });
  return 0;
}
