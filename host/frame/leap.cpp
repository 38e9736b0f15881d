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
  // two where u + 1 starts a block; the same along v. Each row's range per block along u first,
  // then into the one or two blocks along v that read the row.
  std::vector<uint16_t> rowLo(size_t(t.blocks.x)), rowHi(size_t(t.blocks.x));
  for (int s = 0; s < d.z; ++s) {
    const int64_t sBase = int64_t(s / block) * t.blocks.y;
    for (int v = 0; v < d.y; ++v) {
      std::fill(rowLo.begin(), rowLo.end(), UINT16_MAX);
      std::fill(rowHi.begin(), rowHi.end(), 0);
      const uint16_t* row = view.data + view.offset + int64_t(v) * view.stride_v + int64_t(s) * view.stride_s;
      for (int u = 0, bu = 0, next = block - 1; u < d.x; ++u) {
        // bu = u / block; voxel u also belongs to block bu + 1 when u + 1 = (bu + 1) * block.
        const uint16_t x = row[int64_t(u) * view.stride_u];
        rowLo[size_t(bu)] = std::min(rowLo[size_t(bu)], x);
        rowHi[size_t(bu)] = std::max(rowHi[size_t(bu)], x);
        if (u == next) {
          ++bu;
          next += block;
          rowLo[size_t(bu)] = std::min(rowLo[size_t(bu)], x);
          rowHi[size_t(bu)] = std::max(rowHi[size_t(bu)], x);
        }
      }
      const int bv0 = v / block, bv1 = (v + 1) / block;
      for (int bv = bv0; bv <= bv1; ++bv) {
        const size_t base = size_t((sBase + bv) * t.blocks.x);
        for (size_t bu = 0; bu < rowLo.size(); ++bu) {
          t.lo[base + bu] = std::min(t.lo[base + bu], rowLo[bu]);
          t.hi[base + bu] = std::max(t.hi[base + bu], rowHi[bu]);
        }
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
