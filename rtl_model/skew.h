#pragma once
// Cube-4 skewed voxel memory (Pfister and Kaufman, 1996): voxel (x, y, z) lives in the memory of
// PE (x + y + z) mod P. Any beam of P consecutive voxels along any axis then touches each memory
// once, so X-, Y- and Z-major views are all read conflict-free from one load.
//
// In slice coordinates (u, v, s) the sum becomes u + v + s' with s' = s or ns-1-s (the flipped
// axis): neighbouring voxels along any axis are owned by neighbouring PEs, which is what lets
// every operand of a PE arrive over a link to its left or right neighbour.
#include <cstdint>

#include "rtl_model/numerics.h"

namespace ercube::rtl {

// a mod p in [0, p) for p > 0. One division, and a 32-bit one when a fits (the model's
// coordinates always do): this sits under every buffer address and every owner lookup, and a
// 64-bit division costs several times a 32-bit one.
constexpr int floorMod(int64_t a, int p) {
  if (a >= INT32_MIN && a <= INT32_MAX) {
    const int r = int32_t(a) % p;
    return r < 0 ? r + p : r;
  }
  const int64_t r = a % p;
  return static_cast<int>(r < 0 ? r + p : r);
}

// The memory module (and PE) holding volume voxel (x, y, z).
constexpr int skewedModule(int x, int y, int z, int pes) { return floorMod(int64_t(x) + y + z, pes); }

// The voxel's address inside its module: voxels of one module are packed by (z, y) line, each
// line holding the voxels x = x0, x0 + P, ... of that module.
constexpr int64_t skewedAddress(int x, int y, int z, int size_x, int size_y, int pes) {
  const int64_t perLine = (size_x + pes - 1) / pes;
  return (int64_t(z) * size_y + y) * perLine + x / pes;
}
constexpr int64_t skewedModuleWords(int size_x, int size_y, int size_z, int pes) {
  return int64_t(size_z) * size_y * ((size_x + pes - 1) / pes);
}

}  // namespace ercube::rtl
