// Volumes: the generators' contents, each reader on small files written here with exactly known
// quantised values, the real sample data shipped by Debian packages, and the error paths.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <limits>
#include <random>
#include <string>
#include <vector>

#include <nifti1_io.h>
#include <OpenImageIO/imageio.h>

#include "host/util/error.h"
#include "host/volume/volume.h"

namespace fs = std::filesystem;
using ercube::Volume;

namespace {

// round(v * (2^bits-1) / (2^B-1)) in exact integer arithmetic, independent of quantise().
uint16_t intRule(uint64_t v, int storedBits, int bits) {
  const uint64_t n = (uint64_t{1} << storedBits) - 1, m = (uint64_t{1} << bits) - 1;
  v = std::min(v, n);
  return static_cast<uint16_t>((2 * v * m + n) / (2 * n));
}

class TempDir : public ::testing::Test {
 protected:
  void SetUp() override {
    std::random_device rd;
    dir = fs::temp_directory_path() /
          ("ercube_test_volume_" + std::to_string(::testing::UnitTest::GetInstance()->random_seed()) + "_" +
           std::to_string(rd()));
    fs::create_directories(dir);
  }
  void TearDown() override {
    std::error_code ec;
    fs::remove_all(dir, ec);
  }
  fs::path write(const std::string& name, const std::vector<unsigned char>& bytes) {
    const fs::path p = dir / name;
    std::ofstream out(p, std::ios::binary);
    out.write(reinterpret_cast<const char*>(bytes.data()), std::streamsize(bytes.size()));
    return p;
  }
  fs::path dir;
};

// Expects `f()` to throw ercube::Error whose message contains every string in `parts`.
template <class F>
void expectError(F f, std::initializer_list<std::string> parts) {
  try {
    f();
    ADD_FAILURE() << "expected ercube::Error";
  } catch (const ercube::Error& e) {
    const std::string msg = e.what();
    EXPECT_EQ(msg.find('\n'), std::string::npos) << msg;
    for (const auto& p : parts) EXPECT_NE(msg.find(p), std::string::npos) << "'" << p << "' not in: " << msg;
  }
}

size_t nonZero(const Volume& v) {
  return size_t(std::count_if(v.voxels.begin(), v.voxels.end(), [](uint16_t x) { return x != 0; }));
}

}  // namespace

// ---------------------------------------------------------------------------------------------
// Quantisation

TEST(Quantise, IntegerAndRangeRule) {
  EXPECT_EQ(ercube::quantise(0, 0, 255, 8), 0);
  EXPECT_EQ(ercube::quantise(255, 0, 255, 8), 255);
  EXPECT_EQ(ercube::quantise(255, 0, 255, 12), 4095);
  EXPECT_EQ(ercube::quantise(128, 0, 255, 12), intRule(128, 8, 12));
  EXPECT_EQ(ercube::quantise(1, 0, 255, 16), 257);
  EXPECT_EQ(ercube::quantise(32768, 0, 65535, 8), 128);
  EXPECT_EQ(ercube::quantise(5000, 0, 4095, 8), 255);  // clamped
  EXPECT_EQ(ercube::quantise(-3, -1, 3, 8), 0);        // clamped
  EXPECT_EQ(ercube::quantise(1, -1, 3, 8), 128);       // 127.5 rounds up
  EXPECT_EQ(ercube::quantise(std::nan(""), 0, 1, 8), 0);
  EXPECT_EQ(ercube::quantise(7, 7, 7, 8), 0);  // degenerate range
  for (uint64_t v = 0; v < 65536; v += 97) EXPECT_EQ(ercube::quantise(double(v), 0, 65535, 10), intRule(v, 16, 10));
}

// ---------------------------------------------------------------------------------------------
// Generators

TEST(Generators, CheckerCells) {
  const Volume v = ercube::makeChecker({20, 20, 20}, 5, 8);
  ASSERT_EQ(v.size, glm::ivec3(20, 20, 20));
  ASSERT_EQ(v.bits, 8);
  ASSERT_EQ(v.count(), 8000u);
  const uint16_t floorV = 102, wallV = 230;  // round(0.4*255), round(0.9*255)
  EXPECT_EQ(v.at(7, 2, 7), floorV);          // floor cell (1,1): even
  EXPECT_EQ(v.at(5, 0, 5), floorV);
  EXPECT_EQ(v.at(7, 2, 12), 0);        // floor cell (1,2): odd
  EXPECT_EQ(v.at(7, 5, 7), 0);         // just above the floor layer
  EXPECT_EQ(v.at(1, 12, 12), wallV);   // left wall cell (y2,z2): even
  EXPECT_EQ(v.at(1, 12, 7), 0);        // left wall cell (y2,z1): odd
  EXPECT_EQ(v.at(5, 12, 12), 0);       // beside the left wall layer
  EXPECT_EQ(v.at(12, 12, 17), wallV);  // rear wall cell (x2,y2): even
  EXPECT_EQ(v.at(7, 12, 17), 0);       // rear wall cell (x1,y2): odd
  EXPECT_EQ(v.at(12, 12, 14), 0);      // in front of the rear wall layer
  EXPECT_EQ(v.at(2, 2, 2), wallV);     // floor and left wall overlap: the denser wins
  for (int z = 5; z < 15; ++z)         // the interior is empty
    for (int y = 5; y < 20; ++y)
      for (int x = 5; x < 20; ++x) ASSERT_EQ(v.at(x, y, z), 0) << x << "," << y << "," << z;
  // 12-bit densities.
  const Volume w = ercube::makeChecker({20, 20, 20}, 5, 12);
  EXPECT_EQ(w.at(7, 2, 7), 1638);    // round(0.4*4095)
  EXPECT_EQ(w.at(1, 12, 12), 3686);  // round(0.9*4095)
  // 3^3 subcubes, a size not divisible by the cube: the rear layer is the last 3 slices.
  const Volume c = ercube::makeChecker({16, 16, 16}, 3, 8);
  EXPECT_EQ(c.at(6, 6, 13), wallV);
  EXPECT_EQ(c.at(6, 6, 12), 0);
  EXPECT_EQ(c.at(3, 6, 15), 0);
}

TEST(Generators, Impulse) {
  const Volume v = ercube::makeImpulse({9, 8, 7}, 12);
  EXPECT_EQ(v.at(4, 4, 3), 4095);
  EXPECT_EQ(nonZero(v), 1u);
  const Volume w = ercube::makeImpulse({16, 16, 16}, 8);
  EXPECT_EQ(w.at(8, 8, 8), 255);
  EXPECT_EQ(nonZero(w), 1u);
}

TEST(Generators, SphereSymmetricWithFullCentre) {
  const glm::ivec3 s(32, 30, 28);
  const Volume v = ercube::makeSphere(s, 8);
  EXPECT_EQ(v.at(15, 14, 13), 255);
  EXPECT_EQ(v.at(16, 15, 14), 255);
  EXPECT_EQ(v.at(0, 0, 0), 0);
  EXPECT_EQ(v.at(31, 29, 27), 0);
  for (int z = 0; z < s.z; ++z)
    for (int y = 0; y < s.y; ++y)
      for (int x = 0; x < s.x; ++x) {
        const uint16_t a = v.at(x, y, z);
        ASSERT_EQ(a, v.at(s.x - 1 - x, y, z));
        ASSERT_EQ(a, v.at(x, s.y - 1 - y, z));
        ASSERT_EQ(a, v.at(x, y, s.z - 1 - z));
      }
  // Radius 0.4*28 = 11.2 about (15.5, 14.5, 13.5): the edge is soft over ~1 voxel.
  EXPECT_EQ(v.at(15, 14, 27), 0);                          // d = 13.5 > 11.7
  const Volume odd = ercube::makeSphere({21, 21, 21}, 8);  // centre (10,10,10), radius 8.4
  EXPECT_EQ(odd.at(10, 10, 10), 255);
  EXPECT_NEAR(odd.at(10, 10, 2), 230, 1);  // d = 8: density 8.4 + 0.5 - 8 = 0.9
  EXPECT_EQ(odd.at(10, 10, 1), 0);         // d = 9 > 8.9
  EXPECT_EQ(odd.at(10, 10, 3), 255);       // d = 7 < 7.9
}

TEST(Generators, NeuronDeterministicWithRearFeatures) {
  const glm::ivec3 s(64, 64, 64);
  const Volume a = ercube::makeNeuron(s, 7, 8), b = ercube::makeNeuron(s, 7, 8);
  EXPECT_EQ(a.voxels, b.voxels);
  const Volume c = ercube::makeNeuron(s, 8, 8);
  EXPECT_NE(a.voxels, c.voxels);
  EXPECT_GT(nonZero(a), 500u);
  EXPECT_LT(nonZero(a), a.count() / 4);
  size_t rear = 0, frontFull = 0, partial = 0;
  for (int z = 0; z < s.z; ++z)
    for (int y = 0; y < s.y; ++y)
      for (int x = 0; x < s.x; ++x) {
        const uint16_t val = a.at(x, y, z);
        if (val && 4 * z > 3 * s.z) ++rear;
        if (val == 255 && z < s.z / 3 && std::abs(x - 32) < 8 && std::abs(y - 32) < 8) ++frontFull;
        if (val > 0 && val < 200) ++partial;
      }
  EXPECT_GT(rear, 20u);                      // thin dendrites reach the back quarter
  EXPECT_GT(frontFull, 20u);                 // the soma sits near the front centre
  EXPECT_GT(partial, 100u);                  // antialiased profiles, not binary
  for (unsigned seed : {1u, 2u, 3u, 99u}) {  // rear features exist whatever the seed
    const Volume n = ercube::makeNeuron({48, 40, 56}, seed, 12);
    EXPECT_EQ(n.maxValue(), 4095);
    size_t r = 0;
    for (int z = 43; z < 56; ++z)
      for (int y = 0; y < 40; ++y)
        for (int x = 0; x < 48; ++x) r += n.at(x, y, z) != 0;
    EXPECT_GT(r, 10u) << "seed " << seed;
  }
  // The paper-sized case is quick (rasterising only each segment's bounding box).
  const Volume big = ercube::makeNeuron({128, 128, 128}, 1, 8);
  EXPECT_GT(nonZero(big), 2000u);
}

TEST(Generators, RejectBadParameters) {
  expectError([] { ercube::makeChecker({0, 4, 4}, 2, 8); }, {"checker", "size"});
  expectError([] { ercube::makeChecker({4, 4, 4}, 0, 8); }, {"checker", "cube"});
  expectError([] { ercube::makeSphere({4, 4, 4}, 7); }, {"sphere", "bits"});
  expectError([] { ercube::makeImpulse({4, 4, 4}, 17); }, {"impulse", "bits"});
}

// ---------------------------------------------------------------------------------------------
// Raw

class RawReader : public TempDir {};

TEST_F(RawReader, U8) {
  std::vector<unsigned char> b(4 * 3 * 2);
  for (size_t i = 0; i < b.size(); ++i) b[i] = static_cast<unsigned char>(i * 11);
  const fs::path p = write("a.raw", b);
  const Volume v8 = ercube::readRaw(p, {4, 3, 2}, "u8", 8);
  ASSERT_EQ(v8.size, glm::ivec3(4, 3, 2));
  for (size_t i = 0; i < b.size(); ++i) EXPECT_EQ(v8.voxels[i], b[i]);
  EXPECT_EQ(v8.at(1, 2, 1), b[1 + 4 * (2 + 3 * 1)]);  // x fastest, then y, then z
  const Volume v12 = ercube::readRaw(p, {4, 3, 2}, "u8", 12);
  for (size_t i = 0; i < b.size(); ++i) EXPECT_EQ(v12.voxels[i], intRule(b[i], 8, 12));
}

TEST_F(RawReader, U16LittleEndianAndU12) {
  const std::vector<uint16_t> vals = {0, 1, 257, 32768, 65535, 4095, 2048, 5000};
  std::vector<unsigned char> b;
  for (uint16_t x : vals) b.push_back(uint8_t(x & 0xff)), b.push_back(uint8_t(x >> 8));
  const fs::path p = write("b.raw", b);
  const Volume v = ercube::readRaw(p, {2, 2, 2}, "u16", 8);
  for (size_t i = 0; i < vals.size(); ++i) EXPECT_EQ(v.voxels[i], intRule(vals[i], 16, 8)) << i;
  EXPECT_EQ(v.voxels[3], 128);
  EXPECT_EQ(v.voxels[4], 255);
  const Volume v16 = ercube::readRaw(p, {8, 1, 1}, "u16", 16);
  for (size_t i = 0; i < vals.size(); ++i) EXPECT_EQ(v16.voxels[i], vals[i]);
  const Volume v12 = ercube::readRaw(p, {2, 4, 1}, "u12", 12);
  EXPECT_EQ(v12.voxels[5], 4095);
  EXPECT_EQ(v12.voxels[6], 2048);
  EXPECT_EQ(v12.voxels[7], 4095);  // 5000 clamped to the 12-bit range
  EXPECT_EQ(v12.voxels[2], 257);
  const Volume v12to8 = ercube::readRaw(p, {2, 4, 1}, "u12", 8);
  EXPECT_EQ(v12to8.voxels[6], intRule(2048, 12, 8));
  EXPECT_EQ(v12to8.voxels[2], intRule(257, 12, 8));
}

TEST_F(RawReader, F32ByRange) {
  const std::vector<float> vals = {-1.0f, 0.0f, 1.0f, 3.0f, std::nanf(""), 2.0f};
  std::vector<unsigned char> b;
  for (float f : vals) {
    uint32_t u;
    std::memcpy(&u, &f, 4);
    for (int k = 0; k < 4; ++k) b.push_back(uint8_t(u >> (8 * k)));
  }
  const fs::path p = write("c.raw", b);
  const Volume v = ercube::readRaw(p, {3, 2, 1}, "f32", 8);
  const std::vector<uint16_t> want = {0, 64, 128, 255, 0, 191};  // (f+1)*255/4: 63.75, 127.5, 191.25
  EXPECT_EQ(v.voxels, want);
}

TEST_F(RawReader, Errors) {
  const fs::path p = write("short.raw", std::vector<unsigned char>(47));
  expectError([&] { ercube::readRaw(p, {4, 4, 3}, "u8", 8); }, {"short.raw", "expected 48 bytes", "got 47"});
  expectError([&] { ercube::readRaw(p, {4, 4, 3}, "u16", 8); }, {"short.raw", "expected 96 bytes"});
  expectError([&] { ercube::readRaw(p, {47, 1, 1}, "s7", 8); }, {"short.raw", "u8, u16, u12 or f32"});
  expectError([&] { ercube::readRaw(dir / "nope.raw", {1, 1, 1}, "u8", 8); }, {"nope.raw", "no such file"});
}

// Dimensions whose byte count wraps around 2^64 (2^21 x 2^21 x 2^22 u8 = 2^64 = 0) matched an empty file
// and were only stopped by the allocator's check; they are now refused first, with their own message.
TEST_F(RawReader, DimensionsAreCheckedBeforeTheByteCount) {
  const fs::path empty = write("empty.raw", {});
  expectError(
      [&] {
        ercube::readRaw(empty, {1 << 21, 1 << 21, 1 << 22}, "u8", 8);
      },
      {"empty.raw", "expected raw dimensions in 1..65535", "2097152x2097152x4194304"});
}

// ---------------------------------------------------------------------------------------------
// VolPack .den

namespace {
// A .den as VolPack's write_den lays it out, little-endian or (swap) big-endian.
std::vector<unsigned char> denFile(int nx, int ny, int nz, const std::vector<unsigned char>& data, bool swap,
                                   int magic = 1) {
  std::vector<unsigned char> out;
  auto put16 = [&](int v) {
    const uint16_t u = uint16_t(v);
    if (swap)
      out.push_back(uint8_t(u >> 8)), out.push_back(uint8_t(u));
    else
      out.push_back(uint8_t(u)), out.push_back(uint8_t(u >> 8));
  };
  put16(magic);
  for (int rep = 0; rep < 3; ++rep) {  // orig, extr, map: min, max, len
    put16(0), put16(0), put16(0);
    put16(nx - 1), put16(ny - 1), put16(nz - 1);
    put16(nx), put16(ny), put16(nz);
  }
  put16(0);  // map_warps
  const uint32_t len = uint32_t(nx * ny * nz);
  for (int k = 0; k < 4; ++k) out.push_back(uint8_t(len >> (8 * (swap ? 3 - k : k))));
  out.insert(out.end(), data.begin(), data.end());
  return out;
}
}  // namespace

class DenReader : public TempDir {};

TEST_F(DenReader, BothByteOrders) {
  std::vector<unsigned char> data(5 * 3 * 2);
  for (size_t i = 0; i < data.size(); ++i) data[i] = static_cast<unsigned char>(255 - 7 * i);
  for (bool swap : {false, true}) {
    const fs::path p = write(swap ? "be.den" : "le.den", denFile(5, 3, 2, data, swap));
    EXPECT_EQ(fs::file_size(p), 62u + data.size());  // 29 shorts + int + densities
    const Volume v = ercube::readDen(p, 8);
    ASSERT_EQ(v.size, glm::ivec3(5, 3, 2)) << swap;
    for (size_t i = 0; i < data.size(); ++i) EXPECT_EQ(v.voxels[i], data[i]);
    EXPECT_EQ(v.at(4, 1, 1), data[4 + 5 * (1 + 3)]);
    const Volume w = ercube::readDen(p, 16);
    for (size_t i = 0; i < data.size(); ++i) EXPECT_EQ(w.voxels[i], data[i] * 257);
  }
}

TEST_F(DenReader, Errors) {
  const std::vector<unsigned char> data(24, 9);
  const fs::path bad = write("brain.den", denFile(4, 3, 2, data, false, 0x1234));
  expectError([&] { ercube::readDen(bad, 8); }, {"brain.den", "not a VolPack .den file", "0x1234"});
  std::vector<unsigned char> t = denFile(4, 3, 2, data, false);
  t.pop_back();
  const fs::path trunc = write("trunc.den", t);
  expectError([&] { ercube::readDen(trunc, 8); }, {"trunc.den", "truncated"});
  const fs::path hdr = write("hdr.den", std::vector<unsigned char>{1, 0, 5, 0});
  expectError([&] { ercube::readDen(hdr, 8); }, {"hdr.den", "truncated"});
  std::vector<unsigned char> inc = denFile(4, 3, 2, data, false);
  inc[58] = 25;  // map_length != product of map_len
  const fs::path incons = write("incons.den", inc);
  expectError([&] { ercube::readDen(incons, 8); }, {"incons.den", "inconsistent"});
  const fs::path empty = write("empty.den", {});
  expectError([&] { ercube::readDen(empty, 8); }, {"empty.den"});
}

// ---------------------------------------------------------------------------------------------
// NIfTI

namespace {
// Writes a NIfTI-1 file with libnifti; name ends .nii or .nii.gz.
template <class T>
void writeNifti(const fs::path& p, std::vector<int> dimsXYZT, int datatype, const std::vector<T>& vals, float slope = 0,
                float inter = 0) {
  int dims[8] = {int(dimsXYZT.size()), 1, 1, 1, 1, 1, 1, 1};
  for (size_t i = 0; i < dimsXYZT.size(); ++i) dims[i + 1] = dimsXYZT[i];
  nifti_image* nim = nifti_make_new_nim(dims, datatype, 1);
  ASSERT_NE(nim, nullptr);
  ASSERT_EQ(size_t(nim->nvox), vals.size());
  ASSERT_EQ(size_t(nim->nbyper), sizeof(T));
  std::memcpy(nim->data, vals.data(), vals.size() * sizeof(T));
  nim->scl_slope = slope;
  nim->scl_inter = inter;
  nim->nifti_type = NIFTI_FTYPE_NIFTI1_1;
  ASSERT_EQ(nifti_set_filenames(nim, p.string().c_str(), 0, 1), 0);
  nifti_image_write(nim);
  nifti_image_free(nim);
  ASSERT_TRUE(fs::exists(p)) << p;
}
}  // namespace

class NiftiReader : public TempDir {};

TEST_F(NiftiReader, U8UsesIntegerRuleBothCompressions) {
  std::vector<uint8_t> vals(4 * 3 * 2);
  for (size_t i = 0; i < vals.size(); ++i) vals[i] = uint8_t(10 + 9 * i);  // 10..217: not the full range
  for (const char* name : {"a.nii", "a.nii.gz"}) {
    const fs::path p = dir / name;
    writeNifti(p, {4, 3, 2}, DT_UINT8, vals);
    const Volume v = ercube::readNifti(p, 8);
    ASSERT_EQ(v.size, glm::ivec3(4, 3, 2)) << name;
    for (size_t i = 0; i < vals.size(); ++i) EXPECT_EQ(v.voxels[i], vals[i]) << name;
    const Volume w = ercube::readNifti(p, 12);
    for (size_t i = 0; i < vals.size(); ++i) EXPECT_EQ(w.voxels[i], intRule(vals[i], 8, 12));
  }
  EXPECT_LT(fs::file_size(dir / "a.nii.gz"), fs::file_size(dir / "a.nii"));
}

TEST_F(NiftiReader, OtherTypesByRangeWithScaling) {
  // i16 with slope -2, inter 100: physical values 100 - 2*raw; range 40..120 -> 0..255.
  const std::vector<int16_t> raw = {-10, 0, 10, 20, 30, 5};
  writeNifti(dir / "s.nii", {3, 2, 1}, DT_INT16, raw, -2.0f, 100.0f);
  const Volume v = ercube::readNifti(dir / "s.nii", 8);
  ASSERT_EQ(v.size, glm::ivec3(3, 2, 1));
  // physical: 120, 100, 80, 60, 40, 90 -> (p-40)*255/80
  EXPECT_EQ(v.voxels, (std::vector<uint16_t>{255, 191, 128, 64, 0, 159}));
  // u16 unscaled still uses min..max of the file.
  writeNifti(dir / "u.nii.gz", {2, 2, 1}, DT_UINT16, std::vector<uint16_t>{1000, 2000, 3000, 5000});
  const Volume u = ercube::readNifti(dir / "u.nii.gz", 12);
  EXPECT_EQ(u.voxels, (std::vector<uint16_t>{0, 1024, 2048, 4095}));  // (v-1000)*4095/4000
  // f64 and f32.
  writeNifti(dir / "d.nii", {4, 1, 1}, DT_FLOAT64, std::vector<double>{-0.5, 0.5, 0.0, 1.5});
  EXPECT_EQ(ercube::readNifti(dir / "d.nii", 8).voxels, (std::vector<uint16_t>{0, 128, 64, 255}));
  writeNifti(dir / "f.nii", {1, 1, 2}, DT_FLOAT32, std::vector<float>{2.0f, 4.0f});
  const Volume f = ercube::readNifti(dir / "f.nii", 16);
  ASSERT_EQ(f.size, glm::ivec3(1, 1, 2));
  EXPECT_EQ(f.voxels, (std::vector<uint16_t>{0, 65535}));
  // i32 with u8 + scaling takes the range path too.
  writeNifti(dir / "i.nii", {2, 1, 1}, DT_INT32, std::vector<int32_t>{-70000, 70000});
  EXPECT_EQ(ercube::readNifti(dir / "i.nii", 8).voxels, (std::vector<uint16_t>{0, 255}));
  writeNifti(dir / "us.nii", {3, 1, 1}, DT_UINT8, std::vector<uint8_t>{0, 1, 2}, 0.5f, 0.0f);
  EXPECT_EQ(ercube::readNifti(dir / "us.nii", 8).voxels, (std::vector<uint16_t>{0, 128, 255}));
}

TEST_F(NiftiReader, FourDimensionalTakesFirstVolume) {
  std::vector<uint8_t> vals(2 * 2 * 2 * 3);
  for (size_t i = 0; i < vals.size(); ++i) vals[i] = uint8_t(i < 8 ? 100 + i : 7);
  writeNifti(dir / "t.nii.gz", {2, 2, 2, 3}, DT_UINT8, vals);
  const Volume v = ercube::readNifti(dir / "t.nii.gz", 8);
  ASSERT_EQ(v.size, glm::ivec3(2, 2, 2));
  for (int i = 0; i < 8; ++i) EXPECT_EQ(v.voxels[size_t(i)], 100 + i);
}

TEST_F(NiftiReader, Errors) {
  std::vector<uint8_t> vals(8 * 8 * 8, 3);
  writeNifti(dir / "cut.nii", {8, 8, 8}, DT_UINT8, vals);
  fs::resize_file(dir / "cut.nii", 352 + 100);
  expectError([&] { ercube::readNifti(dir / "cut.nii", 8); }, {"cut.nii"});
  std::vector<unsigned char> junk(400);
  for (size_t i = 0; i < junk.size(); ++i) junk[i] = uint8_t(i * 37 + 11);
  expectError([&] { ercube::readNifti(write("junk.nii", junk), 8); }, {"junk.nii"});
  expectError([&] { ercube::readNifti(write("tiny.nii", {1, 2, 3}), 8); }, {"tiny.nii"});
  expectError([&] { ercube::readNifti(write("junk.nii.gz", junk), 8); }, {"junk.nii.gz"});
  expectError([&] { ercube::readNifti(dir / "missing.nii.gz", 8); }, {"missing.nii.gz", "no such file"});
  // A gzip file cut short.
  writeNifti(dir / "gz.nii.gz", {8, 8, 8}, DT_UINT8, vals);
  const auto n = fs::file_size(dir / "gz.nii.gz");
  fs::resize_file(dir / "gz.nii.gz", n / 2);
  expectError([&] { ercube::readNifti(dir / "gz.nii.gz", 8); }, {"gz.nii.gz"});
}

// ---------------------------------------------------------------------------------------------
// TIFF stacks

namespace {
template <class T>
void writeTiffPages(const fs::path& p, int w, int h, OIIO::TypeDesc type, const std::vector<std::vector<T>>& pages,
                    int channels = 1) {
  auto out = OIIO::ImageOutput::create(p.string());
  ASSERT_TRUE(out);
  OIIO::ImageSpec spec(w, h, channels, type);
  for (size_t i = 0; i < pages.size(); ++i) {
    ASSERT_TRUE(out->open(p.string(), spec, i == 0 ? OIIO::ImageOutput::Create : OIIO::ImageOutput::AppendSubimage))
        << out->geterror();
    ASSERT_TRUE(out->write_image(type, pages[i].data())) << out->geterror();
  }
  out->close();
}
}  // namespace

class TiffReader : public TempDir {};

TEST_F(TiffReader, MultiPageU8AndU16) {
  std::vector<std::vector<uint8_t>> pages(3, std::vector<uint8_t>(4 * 2));
  for (size_t z = 0; z < 3; ++z)
    for (size_t i = 0; i < 8; ++i) pages[z][i] = uint8_t(z * 80 + i * 3);
  writeTiffPages(dir / "m.tif", 4, 2, OIIO::TypeDesc::UINT8, pages);
  const Volume v = ercube::readTiffStack(dir / "m.tif", 8);
  ASSERT_EQ(v.size, glm::ivec3(4, 2, 3));
  for (int z = 0; z < 3; ++z)
    for (int y = 0; y < 2; ++y)
      for (int x = 0; x < 4; ++x) EXPECT_EQ(v.at(x, y, z), pages[size_t(z)][size_t(y * 4 + x)]);
  const Volume v12 = ercube::readTiffStack(dir / "m.tif", 12);
  EXPECT_EQ(v12.at(3, 1, 2), intRule(pages[2][7], 8, 12));

  std::vector<std::vector<uint16_t>> p16 = {{0, 1000, 65535}, {30000, 257, 12}};
  writeTiffPages(dir / "w.tiff", 3, 1, OIIO::TypeDesc::UINT16, p16);
  const Volume w = ercube::readTiffStack(dir / "w.tiff", 12);
  ASSERT_EQ(w.size, glm::ivec3(3, 1, 2));
  for (int z = 0; z < 2; ++z)
    for (int x = 0; x < 3; ++x) EXPECT_EQ(w.at(x, 0, z), intRule(p16[size_t(z)][size_t(x)], 16, 12));
}

TEST_F(TiffReader, FolderSortedByNameAndFloat) {
  const fs::path folder = dir / "stack";
  fs::create_directories(folder);
  // Written out of order; read in name order. slice_b is float data.
  writeTiffPages(folder / "slice_c.tif", 2, 2, OIIO::TypeDesc::FLOAT, std::vector<std::vector<float>>{{4, 4, 4, 4}});
  writeTiffPages(folder / "slice_a.tiff", 2, 2, OIIO::TypeDesc::FLOAT, std::vector<std::vector<float>>{{0, 1, 2, 3}});
  writeTiffPages(folder / "slice_b.TIF", 2, 2, OIIO::TypeDesc::FLOAT, std::vector<std::vector<float>>{{-4, -4, 0, 0}});
  write("stack/notes.txt", {'h', 'i'});
  const Volume v = ercube::readTiffStack(folder, 8);
  ASSERT_EQ(v.size, glm::ivec3(2, 2, 3));
  // Range -4..4 -> (f+4)*255/8.
  EXPECT_EQ(v.at(0, 0, 0), 128);  // 127.5
  EXPECT_EQ(v.at(1, 1, 0), 223);  // 223.125
  EXPECT_EQ(v.at(0, 0, 1), 0);
  EXPECT_EQ(v.at(1, 1, 1), 128);
  EXPECT_EQ(v.at(1, 0, 2), 255);
  // And through loadVolume.
  ercube::VolumeSpec spec;
  spec.file = folder;
  EXPECT_EQ(ercube::loadVolume(spec, 8).voxels, v.voxels);
}

TEST_F(TiffReader, RgbTakesChannelZero) {
  writeTiffPages(dir / "rgb.tif", 2, 1, OIIO::TypeDesc::UINT8,
                 std::vector<std::vector<uint8_t>>{{10, 20, 30, 40, 50, 60}}, 3);
  const Volume v = ercube::readTiffStack(dir / "rgb.tif", 8);
  ASSERT_EQ(v.size, glm::ivec3(2, 1, 1));
  EXPECT_EQ(v.at(0, 0, 0), 10);
  EXPECT_EQ(v.at(1, 0, 0), 40);
}

TEST_F(TiffReader, Errors) {
  const fs::path folder = dir / "mixed";
  fs::create_directories(folder);
  writeTiffPages(folder / "s0.tif", 4, 4, OIIO::TypeDesc::UINT8,
                 std::vector<std::vector<uint8_t>>{std::vector<uint8_t>(16)});
  writeTiffPages(folder / "s1.tif", 4, 3, OIIO::TypeDesc::UINT8,
                 std::vector<std::vector<uint8_t>>{std::vector<uint8_t>(12)});
  expectError([&] { ercube::readTiffStack(folder, 8); }, {"s1.tif", "4x3", "expected 4x4"});
  writeTiffPages(dir / "pages.tif", 2, 2, OIIO::TypeDesc::UINT8,
                 std::vector<std::vector<uint8_t>>{std::vector<uint8_t>(4)});
  {  // append a page of another size
    auto out = OIIO::ImageOutput::create((dir / "pages2.tif").string());
    OIIO::ImageSpec a(2, 2, 1, OIIO::TypeDesc::UINT8), b(3, 2, 1, OIIO::TypeDesc::UINT8);
    std::vector<uint8_t> px(6, 1);
    ASSERT_TRUE(out->open((dir / "pages2.tif").string(), a, OIIO::ImageOutput::Create));
    ASSERT_TRUE(out->write_image(OIIO::TypeDesc::UINT8, px.data()));
    ASSERT_TRUE(out->open((dir / "pages2.tif").string(), b, OIIO::ImageOutput::AppendSubimage));
    ASSERT_TRUE(out->write_image(OIIO::TypeDesc::UINT8, px.data()));
    out->close();
  }
  expectError([&] { ercube::readTiffStack(dir / "pages2.tif", 8); }, {"pages2.tif", "page 1", "3x2"});
  const fs::path empty = dir / "empty";
  fs::create_directories(empty);
  expectError([&] { ercube::readTiffStack(empty, 8); }, {"empty", "no .tif"});
  expectError([&] { ercube::readTiffStack(write("garbage.tif", {'I', 'I', 42, 0, 9, 9, 9}), 8); }, {"garbage.tif"});
  // A real TIFF cut short.
  writeTiffPages(dir / "big.tif", 64, 64, OIIO::TypeDesc::UINT8,
                 std::vector<std::vector<uint8_t>>(2, std::vector<uint8_t>(4096, 77)));
  fs::resize_file(dir / "big.tif", fs::file_size(dir / "big.tif") / 3);
  expectError([&] { ercube::readTiffStack(dir / "big.tif", 8); }, {"big.tif"});
}

namespace {
// A minimal little-endian TIFF: one page, one strip, 8-bit grey, the given compression tag, whose
// header may claim far more pixels than the strip holds (tests/fuzz/make_seeds.py writes the same).
std::vector<unsigned char> tinyTiff(uint32_t w, uint32_t h, uint16_t compression,
                                    const std::vector<unsigned char>& strip) {
  std::vector<unsigned char> t = {'I', 'I', 42, 0, 8, 0, 0, 0};
  // Appended, not t.insert(t.end(), ...): GCC 12 at -O3 takes that for a copy past the 8-byte
  // header (a -Warray-bounds false positive).
  std::copy(strip.begin(), strip.end(), std::back_inserter(t));
  if (t.size() % 2) t.push_back(0);
  const uint32_t ifd = uint32_t(t.size());
  t[4] = uint8_t(ifd), t[5] = uint8_t(ifd >> 8), t[6] = uint8_t(ifd >> 16), t[7] = uint8_t(ifd >> 24);
  const uint32_t e[][3] = {{256, 4, w}, {257, 4, h}, {258, 3, 8}, {259, 3, compression},           {262, 3, 1},
                           {273, 4, 8}, {277, 3, 1}, {278, 4, h}, {279, 4, uint32_t(strip.size())}};
  auto put = [&](uint32_t v, int n) {
    for (int i = 0; i < n; ++i) t.push_back(uint8_t(v >> (8 * i)));
  };
  put(std::size(e), 2);
  for (const auto& x : e) put(x[0], 2), put(x[1], 2), put(1, 4), put(x[2], 4);
  put(0, 4);
  return t;
}
}  // namespace

// Found by fuzz_tiff (tests/fuzz/corpus/fuzz_tiff/oom-huge-page-tiny-file): a ~150-byte TIFF whose
// header claims a 10592x60000 page made the reader allocate ~2.5 GB before libtiff noticed the
// strip was missing. The claimed samples are now checked against the file size first.
TEST_F(TiffReader, HeaderClaimingMoreThanTheFileHolds) {
  expectError(
      [&] { ercube::readTiffStack(write("huge.tif", tinyTiff(10592, 60000, 1, std::vector<unsigned char>(16))), 8); },
      {"huge.tif", "truncated TIFF", "635520000 bytes", "the file has"});
  expectError(
      [&] { ercube::readTiffStack(write("hugez.tif", tinyTiff(30000, 30000, 8, std::vector<unsigned char>(16))), 8); },
      {"hugez.tif", "900000000 bytes", "impossible for a", "2048:1"});
  // The same check on a slice of a folder names the slice.
  const fs::path folder = dir / "stack";
  fs::create_directories(folder);
  const auto bad = tinyTiff(4000, 4000, 1, std::vector<unsigned char>(16));
  std::ofstream(folder / "b.tif", std::ios::binary)
      .write(reinterpret_cast<const char*>(bad.data()), std::streamsize(bad.size()));
  expectError([&] { ercube::readTiffStack(folder, 8); }, {"b.tif", "truncated TIFF"});
  // A well-formed tiny file still reads.
  const Volume v = ercube::readTiffStack(write("ok.tif", tinyTiff(4, 2, 1, {0, 1, 2, 3, 4, 5, 6, 255})), 8);
  EXPECT_EQ(v.size, glm::ivec3(4, 2, 1));
  EXPECT_EQ(v.at(3, 1, 0), 255);
}

// OIIO's ImageInput::open falls back to every other format when the TIFF reader refuses a file;
// the stack reader takes TIFF only, so a PNG named .tif is an error naming the file.
TEST_F(TiffReader, OtherFormatsUnderATiffNameAreRefused) {
  const fs::path p = dir / "really_a_png.tif";
  auto out = OIIO::ImageOutput::create("png");
  ASSERT_TRUE(out);
  OIIO::ImageSpec spec(2, 2, 1, OIIO::TypeDesc::UINT8);
  const uint8_t px[4] = {1, 2, 3, 4};
  ASSERT_TRUE(out->open(p.string(), spec));
  ASSERT_TRUE(out->write_image(OIIO::TypeDesc::UINT8, px));
  out->close();
  expectError([&] { ercube::readTiffStack(p, 8); }, {"really_a_png.tif", "not a readable TIFF image"});
}

// ---------------------------------------------------------------------------------------------
// loadVolume

class LoadVolume : public TempDir {};

TEST_F(LoadVolume, GeneratorsAndDispatch) {
  ercube::VolumeSpec s;
  s.generator = "checker";
  s.size = {20, 20, 20};
  s.cube = 5;
  EXPECT_EQ(ercube::loadVolume(s, 8).voxels, ercube::makeChecker({20, 20, 20}, 5, 8).voxels);
  s.generator = "impulse";
  EXPECT_EQ(ercube::loadVolume(s, 10).at(10, 10, 10), 1023);
  s.generator = "sphere";
  EXPECT_EQ(ercube::loadVolume(s, 8).voxels, ercube::makeSphere({20, 20, 20}, 8).voxels);
  s.generator = "neuron";
  s.seed = 5;
  EXPECT_EQ(ercube::loadVolume(s, 8).voxels, ercube::makeNeuron({20, 20, 20}, 5, 8).voxels);

  ercube::VolumeSpec r;
  r.file = write("v.RAW", std::vector<unsigned char>{1, 2, 3, 4, 5, 6, 7, 8});
  r.size = {2, 2, 2};
  r.type = "u8";
  EXPECT_EQ(ercube::loadVolume(r, 8).voxels, (std::vector<uint16_t>{1, 2, 3, 4, 5, 6, 7, 8}));
  ercube::VolumeSpec d;
  d.file = write("v.den", denFile(2, 1, 1, {9, 250}, true));
  EXPECT_EQ(ercube::loadVolume(d, 8).voxels, (std::vector<uint16_t>{9, 250}));
  ercube::VolumeSpec n;
  n.file = dir / "v.nii.gz";
  writeNifti(n.file, {2, 1, 1}, DT_UINT8, std::vector<uint8_t>{0, 255});
  EXPECT_EQ(ercube::loadVolume(n, 16).voxels, (std::vector<uint16_t>{0, 65535}));
}

TEST_F(LoadVolume, Errors) {
  ercube::VolumeSpec s;
  s.generator = "tetrahedron";
  expectError([&] { ercube::loadVolume(s, 8); }, {"tetrahedron", "checker, neuron, impulse, sphere"});
  ercube::VolumeSpec m;
  m.file = dir / "brain.den";
  expectError([&] { ercube::loadVolume(m, 8); }, {"brain.den: no such file"});
  ercube::VolumeSpec u;
  u.file = write("volume.vtk", {1, 2, 3});
  expectError([&] { ercube::loadVolume(u, 8); }, {"volume.vtk", ".nii.gz", ".den", ".raw", ".tiff"});
  ercube::VolumeSpec none;
  none.generator.clear();
  expectError([&] { ercube::loadVolume(none, 8); }, {"volume"});
}

// ---------------------------------------------------------------------------------------------
// Real data shipped by Debian packages (mricron-data, libvolpack1-dev).

TEST(RealFiles, Ch2NiftiHead) {
  const fs::path p = "/usr/share/mricron/templates/ch2.nii.gz";
  if (!fs::exists(p)) GTEST_SKIP() << p << " not installed (mricron-data)";
  const Volume v = ercube::readNifti(p, 8);
  EXPECT_EQ(v.size, glm::ivec3(181, 217, 181));  // u8, scl_slope 1, scl_inter 0
  EXPECT_EQ(*std::max_element(v.voxels.begin(), v.voxels.end()), 254);
  EXPECT_EQ(*std::min_element(v.voxels.begin(), v.voxels.end()), 0);
  EXPECT_EQ(nonZero(v), 4151607u);
  EXPECT_EQ(v.at(90, 108, 90), 33);
}

TEST(RealFiles, BrainsmallDen) {
  const fs::path p = "/usr/share/doc/libvolpack1-dev/examples/brainsmall.den";
  if (!fs::exists(p)) GTEST_SKIP() << p << " not installed (libvolpack1-dev)";
  const Volume v = ercube::readDen(p, 8);
  EXPECT_EQ(v.size, glm::ivec3(128, 128, 84));
  EXPECT_EQ(*std::max_element(v.voxels.begin(), v.voxels.end()), 202);
  EXPECT_EQ(nonZero(v), 1193707u);
  EXPECT_EQ(v.at(64, 64, 42), 65);
  const Volume w = ercube::readDen(p, 12);
  EXPECT_EQ(w.at(64, 64, 42), intRule(65, 8, 12));
}
