#include "host/frame/leap.h"

#include <algorithm>
#include <chrono>

namespace ercube {

namespace {

// Footprints that reach outside the volume read the ring of zeros: the first block along u
// (start -1) and the block of start dims.x - 1 (it reads voxel dims.x); likewise along v.
void markEdgeBlocksZero(LeapTable& t, glm::ivec3 d) {
  for (int bs = 0; bs < t.blocks.z; ++bs)
    for (int bv = 0; bv < t.blocks.y; ++bv)
      for (int bu = 0; bu < t.blocks.x; ++bu) {
        const bool edgeU = bu == 0 || bu == d.x / t.block, edgeV = bv == 0 || bv == d.y / t.block;
        if (edgeU || edgeV) t.lo[size_t((int64_t(bs) * t.blocks.y + bv) * t.blocks.x + bu)] = 0;
      }
}

// Each column u's least and greatest density over the rows that read block row bv, for the
// slices of block bs: colLo/colHi[bv W + u]. Voxel v is read by footprints starting at v - 1 and
// v (shifted: v and v + 1), one block row, or two where v + 1 starts one. Elementwise over whole
// rows of voxels, which gcc vectorises where u has unit stride.
void columnRanges(const SliceView& view, int block, int bs, std::vector<uint16_t>& colLo,
                  std::vector<uint16_t>& colHi) {
  const glm::ivec3 d = view.dims;
  const int W = d.x;
  std::fill(colLo.begin(), colLo.end(), UINT16_MAX);
  std::fill(colHi.begin(), colHi.end(), 0);
  for (int s = bs * block; s < std::min(d.z, (bs + 1) * block); ++s)
    for (int v = 0; v < d.y; ++v) {
      const uint16_t* row = view.data + view.offset + int64_t(v) * view.stride_v + int64_t(s) * view.stride_s;
      for (int bv = v / block; bv <= (v + 1) / block; ++bv) {
        uint16_t* lo = colLo.data() + size_t(bv) * size_t(W);
        uint16_t* hi = colHi.data() + size_t(bv) * size_t(W);
        if (view.stride_u == 1) {
          for (int u = 0; u < W; ++u) {
            lo[u] = std::min(lo[u], row[u]);
            hi[u] = std::max(hi[u], row[u]);
          }
        } else {
          for (int u = 0; u < W; ++u) {
            const uint16_t x = row[int64_t(u) * view.stride_u];
            lo[u] = std::min(lo[u], x);
            hi[u] = std::max(hi[u], x);
          }
        }
      }
    }
}

// Each block of block-slice bs from its columns: block bu reads columns bu block - 1 ..
// bu block + block - 1, those inside the volume (W of them).
void blockRanges(LeapTable& t, int bs, int W, const std::vector<uint16_t>& colLo, const std::vector<uint16_t>& colHi) {
  for (int bv = 0; bv < t.blocks.y; ++bv) {
    const uint16_t* lo = colLo.data() + size_t(bv) * size_t(W);
    const uint16_t* hi = colHi.data() + size_t(bv) * size_t(W);
    const size_t base = size_t((int64_t(bs) * t.blocks.y + bv) * t.blocks.x);
    for (int bu = 0; bu < t.blocks.x; ++bu) {
      uint16_t l = t.lo[base + size_t(bu)], h = t.hi[base + size_t(bu)];
      for (int u = std::max(0, bu * t.block - 1); u <= std::min(W - 1, bu * t.block + t.block - 1); ++u) {
        l = std::min(l, lo[u]);
        h = std::max(h, hi[u]);
      }
      t.lo[base + size_t(bu)] = l;
      t.hi[base + size_t(bu)] = h;
    }
  }
}

// A block is transparent when its range [lo, hi] holds no entry of nonzero opacity.
void classifyBlocks(LeapTable& t, const ClassificationLut& lut) {
  std::vector<int64_t> opaqueBelow(lut.rgba.size() + 1, 0);
  for (size_t i = 0; i < lut.rgba.size(); ++i) opaqueBelow[i + 1] = opaqueBelow[i] + (lut.rgba[i][3] != 0);
  const size_t n = size_t(t.blockCount());
  t.transparent.assign(n, 0);
  for (size_t i = 0; i < n; ++i) {
    const bool clear = opaqueBelow[size_t(t.hi[i]) + 1] == opaqueBelow[t.lo[i]];
    t.transparent[i] = clear;
    t.transparent_blocks += clear;
  }
}

}  // namespace

// A slice s feeds the blocks of s / block only. For each block of slices, each column's range
// over the rows that read a block row first (columnRanges), then each block's range from its
// columns (blockRanges). (Voxel by voxel into the blocks along u, with a test for the block
// boundary at each voxel, this was 21 instructions a voxel, five times the frame's own slab
// fill.) The same least and greatest densities, taken in another order.
LeapTable buildLeapTable(const SliceView& view, int block, const ClassificationLut& lut) {
  const auto t0 = std::chrono::steady_clock::now();
  LeapTable t;
  t.block = block;
  const glm::ivec3 d = view.dims;
  // Footprint starts run from -1 to dims - 1 along u and v (shifted by one: 0 .. dims).
  t.blocks = {d.x / block + 1, d.y / block + 1, (d.z + block - 1) / block};
  t.blockU_.resize(size_t(d.x) + 1);
  t.blockV_.resize(size_t(d.y) + 1);
  for (int i = 0; i <= d.x; ++i) t.blockU_[size_t(i)] = i / block;
  for (int i = 0; i <= d.y; ++i) t.blockV_[size_t(i)] = i / block;
  const size_t n = size_t(t.blockCount());
  t.lo.assign(n, UINT16_MAX);
  t.hi.assign(n, 0);
  markEdgeBlocksZero(t, d);
  std::vector<uint16_t> colLo(size_t(t.blocks.y) * size_t(d.x)), colHi(colLo.size());
  for (int bs = 0; bs < t.blocks.z; ++bs) {
    columnRanges(view, block, bs, colLo, colHi);
    blockRanges(t, bs, d.x, colLo, colHi);
  }
  classifyBlocks(t, lut);
  t.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return t;
}

}  // namespace ercube
