#pragma once
// Space leaping (render.space_leaping): a min-max table over blocks of the volume, in slice
// coordinates (host/frame/frame.h, SliceView). A sample interpolates the four voxels of its slice
// around it (§2.4), so its density lies between their least and greatest; when every density a
// block's samples can take classifies as transparent, those samples add nothing to their rays,
// and the golden model skips them without interpolating, classifying or shading. A skipped
// sample leaves its ray exactly as a computed transparent one does (post-classification only:
// a pre-integrated segment would carry the ray's last index, which needs the density).
#include <cstdint>
#include <vector>

#include <glm/vec3.hpp>

#include "host/frame/frame.h"
#include "host/frame/tables.h"

namespace ercube {

struct LeapTable {
  int block = 0;         // voxels per block edge (arch.leap_block)
  glm::ivec3 blocks{0};  // blocks along u, v, s
  // Per block: the least and greatest density its samples read, and whether every density in
  // between has zero opacity in the classification LUT. Block (bu, bv, bs) holds the samples
  // whose footprint starts at voxel (iu, iv) of slice s with (iu + 1, iv + 1, s) / block = (bu,
  // bv, bs): their footprints reach voxels bu * block - 1 .. bu * block + block - 1 along u (the
  // ring of zeros outside the volume included), and likewise along v, in their own slice.
  std::vector<uint16_t> lo, hi;
  std::vector<uint8_t> transparent;
  int64_t transparent_blocks = 0;
  double seconds = 0;  // building it

  bool empty() const { return block == 0; }
  int64_t blockCount() const { return int64_t(blocks.x) * blocks.y * blocks.z; }
  // Storage a table of this frame takes: two densities a block (the transparency is derived
  // from them and the LUT as the table is read).
  uint64_t bits(int voxelBits) const { return uint64_t(blockCount()) * 2u * unsigned(voxelBits); }

  // The first block of row v (footprint start iv = v) of slice s; add blockU(iu) for a sample.
  int64_t rowBase(int iv, int s) const { return (int64_t(s / block) * blocks.y + blockV_[size_t(iv + 1)]) * blocks.x; }
  int blockU(int iu) const { return blockU_[size_t(iu + 1)]; }
  bool skips(int64_t rowBase, int iu) const { return transparent[size_t(rowBase + blockU(iu))]; }

  std::vector<int32_t> blockU_, blockV_;  // (iu + 1) / block, iu = -1 .. dims.x - 1, as a table
};

// The table of `view`'s volume under the frame's classification LUT (`block` >= 1 voxels).
LeapTable buildLeapTable(const SliceView& view, int block, const ClassificationLut& lut);

}  // namespace ercube
