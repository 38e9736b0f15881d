#pragma once
// The words that move between stages and over the links. A link message is one flit: its kind,
// route (source and destination PE) and payload. Its size in bits is given by MessageFormat
// (computed from the frame's widths, link.h), and a link moves it in words of link_word_bits.
#include <array>
#include <cstddef>
#include <climits>
#include <cstdint>

#include "rtl_model/numerics.h"

namespace ercube::rtl {

// A voxel read from memory: its slice-coordinate position and density.
struct VoxelWord {
  int t = 0;  // slice in processing order (0 = first processed)
  int u = 0, v = 0;
  int32_t density = 0;
};

// A voxel's density and central-difference gradient (§3: shading needs the gradient).
struct VoxelRecord {
  int t = 0;
  int u = 0, v = 0;
  int32_t density = 0;
  std::array<int32_t, 3> gradient{0, 0, 0};
};

// What Interp's record buffer keeps of a record: its position is the entry's address and tag.
struct RecordWord {
  int32_t density = 0;
  std::array<int32_t, 3> gradient{0, 0, 0};
};

// A sample flowing down the pipeline. A marker (end of a level) carries no sample. Every field
// fits 32 bits (densities and LUT entries 16, gradients 17, colours the buffer's 24): the token
// is copied through four stages a sample, and at 64 bits a field it was 144 bytes, not 80.
struct SampleToken {
  bool marker = false;
  int level = 0, index = 0;  // level and the slice's position in the level's processing order
  int m = 0, n = 0;
  int32_t density = 0;
  std::array<int32_t, 3> gradient{0, 0, 0};
  // After classification, the LUT entry; Shade lights its colour in place (not premultiplied,
  // colour precision), which Composite needs when this sample terminates its ray.
  num::Rgba<int32_t> rgba{0, 0, 0, 0};
  num::Rgba<int32_t> colour{0, 0, 0, 0};  // after shading: premultiplied, buffer precision
  // Pre-integrated classification: the density's LUT index (Classify) and the shading LUT's
  // (diffuse, specular) factors (Shade); the compositing stage classifies the segment, since
  // only the ray knows the index of its last sample.
  int32_t preint_index = 0;
  std::array<int32_t, 2> shade{0, 0};
};

// A ray's compositing state: premultiplied RGBA at buffer precision, and the pre-integration
// index of its last sample (num::kDensityChannel; 0 with post-classification). 32 bits a channel
// hold every value a ray, a contribution or an accumulator takes (at most 16 x (2^24 - 1)), and
// keep the words the stages copy small: with 64-bit channels the fifth one cost a single-thread
// run about 20 % (docs/performance.md).
using RayValue = std::array<int32_t, num::kRayChannels>;
// The widest buffer (24 bits, the scene's limit) times the Bartlett weights' total.
static_assert(16 * ((int64_t{1} << 24) - 1) <= INT32_MAX, "RayValue channels must hold a merge's sum");

// What the readout keeps of a finished ray: its colour and opacity (the baseplane has no use for
// the last index).
inline RayValue colourOnly(RayValue v) {
  v[num::kDensityChannel] = 0;
  return v;
}

inline bool isZeroRay(const RayValue& v) {
  int64_t any = 0;
  for (int64_t x : v) any |= x;
  return any == 0;
}

// From the merge stage to the compositing buffer: a finished merged (or split) ray, or, as a
// marker, "every ray of this level has been delivered".
struct Deposit {
  bool marker = false;
  int level = 0, m = 0, n = 0;
  RayValue value{};
};

// To the baseplane readout buffer: a finished front-level ray, or, as a marker, "no more".
struct FinalWord {
  bool done = false;
  int m = 0, n = 0;
  RayValue value{};
};

enum class MsgKind : uint8_t {
  Density,       // VoxelWord for a neighbour's gradient
  Record,        // VoxelRecord for a neighbour's interpolation
  RayState,      // a ray travelling to the PE of its next sample
  Contribution,  // a weighted child (merge) or parent (split) value for an accumulator
  Token,         // end of a phase at the source PE (barrier)
};

struct Message {
  MsgKind kind = MsgKind::Density;
  int16_t src = 0, dst = 0;  // PEs; Density and Record go to one neighbour, Token to everyone
  int level = 0;             // RayState: level; Contribution, Token: phase
  int a = 0, b = 0;          // u, v (voxels) or m, n (rays)
  int t = 0;                 // Density, Record: processing slice
  RayValue value{};          // density / record (d, g0, g1, g2) / ray state or contribution
};

// The size of each kind of link message in bits, at the widths the frame needs: a header (kind,
// destination PE, level or phase, coordinates) and the payload. Link words are counted from it.
struct MessageFormat {
  std::array<unsigned, 5> bits{};  // by MsgKind
  unsigned header_bits = 0;
  unsigned bitsOf(MsgKind k) const { return bits[std::size_t(k)]; }
};

}  // namespace ercube::rtl
