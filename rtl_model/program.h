#pragma once
// What the host loads into the array before a frame: the register file (geometry of every level
// and slice, as computed by the host), the classification and shading LUTs, and the datapath
// widths. Every PE holds the same register contents; the model keeps one read-only copy of them.
// Nothing here is computed by the array: it is configuration, like a real chip's register file.
#include <array>
#include <cstdint>
#include <vector>

#include "rtl_model/numerics.h"

namespace ercube::rtl {

// One slice of one level: the lattice origin and step (Q47.16) and the window of ray indices
// whose sample lies in the slice.
struct SliceRegs {
  int slice = 0;
  int64_t origin_u = 0, origin_v = 0, step = 0;
  int m_lo = 0, m_hi = -1, n_lo = 0, n_hi = -1;
  bool contains(int m, int n) const { return m >= m_lo && m <= m_hi && n >= n_lo && n <= n_hi; }
  bool empty() const { return m_hi < m_lo || n_hi < n_lo; }
};

// A level: the rays of one exponential region (or the single level of under/oversampling).
struct LevelRegs {
  int m_lo = 0, m_hi = -1, n_lo = 0, n_hi = -1;  // rays held in compositing buffers
  std::vector<SliceRegs> slices;                 // in processing order
  bool holds(int m, int n) const { return m >= m_lo && m <= m_hi && n >= n_lo && n <= n_hi; }
};

enum class Order { BackToFront, FrontToBack };

// Space leaping (render.space_leaping): the host's min-max table over blocks of `block` voxels
// per edge, in slice coordinates (host/frame/leap.h). Block (bu, bv, bs) holds the samples whose
// footprint starts at column c, row r of slice s with ((c + 1) / block, (r + 1) / block,
// s / block) = (bu, bv, bs), and gives the least and greatest density those footprints read.
// The PEs derive from it and their classification LUT which blocks are transparent
// (Control::leapt); block 0: no table, nothing is leapt.
struct LeapRegs {
  int block = 0;
  std::array<int, 3> blocks{0, 0, 0};  // along u, v, s
  std::vector<uint16_t> lo, hi;        // [(bs * blocks[1] + bv) * blocks[0] + bu]
  int64_t count() const { return int64_t(blocks[0]) * blocks[1] * blocks[2]; }
  // What a PE holds (two densities a block) and what the host loads: the block edge and
  // counts, then two words a block.
  uint64_t bytes(int voxelBits) const { return (uint64_t(count()) * 2 * unsigned(voxelBits) + 7) / 8; }
  uint64_t loadWords() const { return block > 0 ? 4 + 2 * uint64_t(count()) : 0; }
};

struct Program {
  // Volume and slice frame: u, v, s extents; the volume axis carrying s is flipped or not. The
  // permutation itself only matters to the host, which lays out the memories (see skew.h).
  int nu = 0, nv = 0, ns = 0;
  bool flip_s = false;
  std::array<int, 3> axis{0, 1, 2};  // volume axis carrying u, v, s (for memory addresses)
  std::array<int, 3> volume_size{0, 0, 0};
  std::vector<bool> slice_has_samples;  // [ns]: some level samples this slice
  Order order = Order::BackToFront;
  // levels[0] is the front level (the baseplane). Back to front processes levels from the last
  // to 0 and merges between them; front to back processes 0 to the last, splitting, and then
  // merges all the way down to level 0 (no samples) to produce the baseplane.
  std::vector<LevelRegs> levels;
  num::Datapath datapath;
  std::vector<std::array<uint16_t, 4>> classification;  // [2^voxel_bits]
  std::vector<std::array<uint16_t, 2>> shading;         // [shadingLutSize(normal_bits)]
  // Pre-integrated classification (datapath.preint_bits = p > 0): [front * 2^p + back], the
  // premultiplied colour (color_bits) and opacity (alpha_bits) of a segment one slice long.
  std::vector<std::array<uint16_t, 4>> preintegrated;
  int64_t opaque_code = 0;  // front to back: early ray termination
  LeapRegs leap;

  int levelCount() const { return static_cast<int>(levels.size()); }
  bool backToFront() const { return order == Order::BackToFront; }
};

}  // namespace ercube::rtl
