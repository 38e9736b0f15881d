#pragma once
// The golden model: slice-order ER-Perspective (Algorithm 1) and its relatives, written as plain
// nested loops over levels, slices, rows and rays, with no notion of processing elements or
// cycles. The fixed-point renderer is the reference the array is held to bit for bit; the
// double-precision renderer runs the same method exactly, to measure the fixed-point error.
// (The fixed-point rows may also run several rays at a time, GoldenKernel below: the same bits.)
#include <array>
#include <cstdint>
#include <vector>

#include <glm/vec4.hpp>

#include "host/frame/frame.h"
#include "host/frame/leap.h"

namespace ercube {

// A baseplane of premultiplied RGBA rays. Fixed: unorm codes of `bits` bits. Real: 0..1.
template <class T>
struct Baseplane {
  int width = 0, height = 0;
  std::vector<T> rays;  // row-major, ray (m_lo, n_lo) first
  const T& at(int x, int y) const { return rays[size_t(y) * width + x]; }
};
using FixedRay = std::array<uint32_t, 4>;
using FixedBaseplane = Baseplane<FixedRay>;
using RealBaseplane = Baseplane<glm::dvec4>;

struct RenderCounts {
  int64_t samples = 0;                     // samples taken (composited or classified)
  int64_t samples_leapt = 0;               // skipped in transparent blocks (render.space_leaping)
  std::vector<int64_t> samples_per_slice;  // front to back
  double seconds = 0;
};

// The space-leaping table of a frame (host/frame/leap.h); block 0: no leaping.
struct LeapSummary {
  int block = 0;
  int64_t blocks = 0, transparent_blocks = 0;
  uint64_t storage_bits = 0;  // two densities a block
  double seconds = 0;         // building it (not in RenderCounts::seconds)
};

// How the golden model takes a row of samples: Auto, several rays at a time where the datapath's
// widths allow it exactly (host/golden/golden.cpp, BatchedRows; AVX2 where the processor has it, else
// the baseline instruction set; else the scalar loop), or Scalar, one sample at a time: the
// readable definition, which the batched path equals bit for bit. Baseline is Auto without AVX2
// (for the tests, which run on machines that have it).
enum class GoldenKernel { Auto, Scalar, Baseline };

struct GoldenResult {
  FixedBaseplane baseplane;
  GoldenKernel kernel = GoldenKernel::Scalar;  // what the rows were taken with
  const char* kernel_name = "scalar";          // "batched-avx2", "batched-baseline" or "scalar" (report.json)
  int bits = 16;
  RenderCounts counts;
  LeapSummary leap;
};
// With frame.leap_block > 0 it builds the frame's leap table and skips transparent blocks;
// `table` (tests) leaps by that table instead, whatever frame.leap_block says.
GoldenResult renderGolden(const Frame& frame, int threads, const LeapTable* table = nullptr,
                          GoldenKernel kernel = GoldenKernel::Auto);

struct DoubleResult {
  RealBaseplane baseplane;
  RenderCounts counts;
};
DoubleResult renderDouble(const Frame& frame, int threads);

// 3x3 Bartlett merge of one compositing buffer into the next coarser one (§2.3), on unorm codes:
// exposed for the tests of §3.1 and Eq. 7. `child` holds width x height rays starting at index
// (m_lo, n_lo); the result covers parents [pm_lo, pm_hi] x [pn_lo, pn_hi].
std::vector<int64_t> bartlettMerge(const std::vector<int64_t>& child, int m_lo, int n_lo, int width, int height,
                                   int pm_lo, int pm_hi, int pn_lo, int pn_hi);
// The er-box ablation's 2x2 box merge (parent m averages children 2m, 2m+1), same conventions.
std::vector<int64_t> boxMerge(const std::vector<int64_t>& child, int m_lo, int n_lo, int width, int height, int pm_lo,
                              int pm_hi, int pn_lo, int pn_hi);
std::vector<int64_t> scalarMerge(bool box, const std::vector<int64_t>& child, int m_lo, int n_lo, int width, int height,
                                 int pm_lo, int pm_hi, int pn_lo, int pn_hi);

// The front-to-back split (§2.3) of a buffer of width x height rays from (m_lo, n_lo) (colour and
// opacity codes; the last index 0) into the finer level's rays [cm_lo, cm_hi] x [cn_lo, cn_hi],
// row-major: on the scalar loop's ray buffer, or (channelBuffer) on the batched rows' channel
// buffer, plane by plane. Exposed for the test that the two are the same.
std::vector<std::array<int64_t, 4>> bilinearSplit(bool channelBuffer, const std::vector<std::array<int64_t, 4>>& parent,
                                                  int m_lo, int n_lo, int width, int height, int cm_lo, int cm_hi,
                                                  int cn_lo, int cn_hi);
// The 3x3 Bartlett merge (§2.3) the same way: children width x height from (m_lo, n_lo) into the
// parents [pm_lo, pm_hi] x [pn_lo, pn_hi], on either buffer.
std::vector<std::array<int64_t, 4>> bartlettMerge(bool channelBuffer, const std::vector<std::array<int64_t, 4>>& child,
                                                  int m_lo, int n_lo, int width, int height, int pm_lo, int pm_hi,
                                                  int pn_lo, int pn_hi);

// The batched rows' division by a frame constant (BatchedRows::quotient, host/golden/golden.cpp), exposed
// for its test: floor(n / den) for 0 <= n < 2^51 and a quotient below 2^31, in double precision.
int64_t reciprocalQuotient(int64_t n, int64_t den);
// Its single-precision form (BatchedRows::floatQuotient): floor(n / den) for 0 <= n < 2^22; and
// whether the lighting's first division takes it for this datapath (colour codes of at most 11 bits).
int64_t floatReciprocalQuotient(int64_t n, int64_t den);
bool floatLightExact(const num::Datapath& dp);
// Whether the cube-map index's two divisions take it (voxel_bits + 1 + normal_bits <= 22).
bool floatIndexExact(const num::Datapath& dp);

}  // namespace ercube
