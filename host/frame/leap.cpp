#include "host/frame/leap.h"

#include <algorithm>
#include <chrono>

namespace ercube {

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
  // Footprints that reach outside the volume read the ring of zeros: the first block along u
  // (start -1) and the block of start dims.x - 1 (it reads voxel dims.x); likewise along v.
  for (int bs = 0; bs < t.blocks.z; ++bs)
    for (int bv = 0; bv < t.blocks.y; ++bv)
      for (int bu = 0; bu < t.blocks.x; ++bu) {
        const bool edgeU = bu == 0 || bu == d.x / block, edgeV = bv == 0 || bv == d.y / block;
        if (edgeU || edgeV) t.lo[size_t((int64_t(bs) * t.blocks.y + bv) * t.blocks.x + bu)] = 0;
      }
  // Voxel u is read by footprints starting at u - 1 and u (shifted: u and u + 1): one block, or
  // two where u + 1 starts a block; the same along v. A slice s feeds the blocks of s / block only.
  // For each block of slices, each column u's range over the rows that read a block row bv first
  // (elementwise over whole rows of voxels, which gcc vectorises where u has unit stride), then
  // each block's range from its columns. (Voxel by voxel into the blocks along u, with a test for
  // the block boundary at each voxel, this was 21 instructions a voxel, five times the frame's own
  // slab fill.) The same least and greatest densities, taken in another order.
  const int W = d.x;
  std::vector<uint16_t> colLo(size_t(t.blocks.y) * size_t(W)), colHi(size_t(t.blocks.y) * size_t(W));
  for (int bs = 0; bs < t.blocks.z; ++bs) {
    std::fill(colLo.begin(), colLo.end(), UINT16_MAX);
    std::fill(colHi.begin(), colHi.end(), 0);
    for (int s = bs * block; s < std::min(d.z, (bs + 1) * block); ++s)
      for (int v = 0; v < d.y; ++v) {
        const uint16_t* row = view.data + view.offset + int64_t(v) * view.stride_v + int64_t(s) * view.stride_s;
        const int bv0 = v / block, bv1 = (v + 1) / block;
        for (int bv = bv0; bv <= bv1; ++bv) {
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
    // Block bu's columns: bu block - 1 .. bu block + block - 1, those inside the volume.
    for (int bv = 0; bv < t.blocks.y; ++bv) {
      const uint16_t* lo = colLo.data() + size_t(bv) * size_t(W);
      const uint16_t* hi = colHi.data() + size_t(bv) * size_t(W);
      const size_t base = size_t((int64_t(bs) * t.blocks.y + bv) * t.blocks.x);
      for (int bu = 0; bu < t.blocks.x; ++bu) {
        uint16_t l = t.lo[base + size_t(bu)], h = t.hi[base + size_t(bu)];
        for (int u = std::max(0, bu * block - 1); u <= std::min(W - 1, bu * block + block - 1); ++u) {
          l = std::min(l, lo[u]);
          h = std::max(h, hi[u]);
        }
        t.lo[base + size_t(bu)] = l;
        t.hi[base + size_t(bu)] = h;
      }
    }
  }
  // Opaque entries below each density: a range [lo, hi] is transparent when it holds none.
  std::vector<int64_t> opaqueBelow(lut.rgba.size() + 1, 0);
  for (size_t i = 0; i < lut.rgba.size(); ++i) opaqueBelow[i + 1] = opaqueBelow[i] + (lut.rgba[i][3] != 0);
  t.transparent.assign(n, 0);
  for (size_t i = 0; i < n; ++i) {
    const bool clear = opaqueBelow[size_t(t.hi[i]) + 1] == opaqueBelow[t.lo[i]];
    t.transparent[i] = clear;
    t.transparent_blocks += clear;
  }
  t.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return t;
}

}  // namespace ercube
