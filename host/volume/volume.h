#pragma once
// A scalar volume in the datapath's voxel format, and where volumes come from: the generators of
// the paper's test data (§3.2) and readers of real data. Voxel (x,y,z) sits at integer
// coordinates; the volume spans index 0..size-1 on each axis. Storage is x fastest, then y, then z.
#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

#include <glm/vec3.hpp>

namespace ercube {

struct Volume {
  glm::ivec3 size{0};
  int bits = 8;                  // voxel width: values lie in 0 .. 2^bits - 1
  std::vector<uint16_t> voxels;  // size.x * size.y * size.z values

  size_t index(int x, int y, int z) const { return (static_cast<size_t>(z) * size.y + y) * size.x + x; }
  uint16_t at(int x, int y, int z) const { return voxels[index(x, y, z)]; }
  uint16_t maxValue() const { return static_cast<uint16_t>((1u << bits) - 1); }
  size_t count() const { return voxels.size(); }
};

// What the [volume] table of a scene asks for.
struct VolumeSpec {
  std::string generator;        // "checker", "neuron", "impulse", "sphere" (or empty with file)
  std::filesystem::path file;   // .nii, .nii.gz, .den, .raw, .tif/.tiff stack, or a folder of TIFFs
  glm::ivec3 size{64, 64, 64};  // generator size, or raw-file dimensions
  int cube = 5;                 // checker subcube edge in voxels
  std::string type = "u8";      // raw sample type: u8, u16, u12 (in u16), f32
  unsigned seed = 1;            // neuron generator
};

// Generators. Densities are chosen so the default transfer functions colour them as in the paper.
inline constexpr double kCheckerFloorDensity = 0.4;  // blue floor subcubes
inline constexpr double kCheckerWallDensity = 0.9;   // white left and rear wall subcubes

Volume makeChecker(glm::ivec3 size, int cube, int bits);
Volume makeNeuron(glm::ivec3 size, unsigned seed, int bits);
Volume makeImpulse(glm::ivec3 size, int bits);  // one full-density voxel at size/2
Volume makeSphere(glm::ivec3 size, int bits);   // a solid sphere, soft edge, radius 0.4*min(size)
Volume makeRamp(glm::ivec3 size, int bits);     // radial: 1 at the centre to 0 at half the smallest edge

// Readers. Each returns the data quantised to `bits` (integer data scaled by its full range of
// its stored type or, for NIfTI/float data, by the file's min..max). Throw ercube::Error naming
// the file and what was expected on bad input.
Volume readNifti(const std::filesystem::path& file, int bits);
Volume readDen(const std::filesystem::path& file, int bits);
Volume readRaw(const std::filesystem::path& file, glm::ivec3 size, const std::string& type, int bits);
Volume readTiffStack(const std::filesystem::path& fileOrFolder, int bits);

// Dispatches on spec.generator or the file's extension.
Volume loadVolume(const VolumeSpec& spec, int bits);

// The one quantisation rule every reader and generator uses (docs/volumes.md): v is clamped to
// [lo, hi] and mapped linearly onto 0 .. 2^bits - 1 with rounding to nearest (halves away from
// zero), computed as round((v - lo) * (2^bits - 1) / (hi - lo)). Integer data of stored width B
// uses lo = 0, hi = 2^B - 1; float data uses the file's finite min..max. NaN maps to 0; a
// degenerate range (hi <= lo) maps everything to 0.
uint16_t quantise(double v, double lo, double hi, int bits);

// Largest volume a generator or reader will build (voxels); bigger headers are rejected before
// anything is allocated.
inline constexpr uint64_t kMaxVolumeVoxels = uint64_t{1} << 30;

// Names accepted as VolumeSpec::generator, in the order error messages list them.
inline constexpr const char* kVolumeGenerators[] = {"checker", "neuron", "impulse", "sphere", "ramp"};

}  // namespace ercube
