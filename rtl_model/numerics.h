#pragma once
// The fixed-point formats of the ercube datapath, defined once. The golden model (host/) and the
// array (rtl_model/) share this header and nothing else of each other's arithmetic: each builds
// its interpolation, compositing and merging from these primitives, so a rounding rule cannot
// drift between them without the bit-exact check seeing it. docs/numerics.md explains each
// format and rule; a raw shift or division in datapath code outside this header is a smell.
#include <array>
#include <cstdint>
#include <stdexcept>

namespace ercube::num {

// Widths of the datapath, all scene parameters ([datapath] table).
struct Datapath {
  int voxel_bits = 8;    // U<voxel_bits> density, 0 .. 2^v - 1
  int weight_bits = 8;   // U0.<weight_bits> interpolation weight, 1.0 = 2^w (never reached)
  int color_bits = 8;    // unorm colour of a sample: 2^c - 1 means 1.0
  int alpha_bits = 12;   // unorm opacity of a sample: 2^a - 1 means 1.0 (12: docs/numerics.md, section 1)
  int buffer_bits = 16;  // unorm colour and opacity of a ray in the compositing buffer
  int normal_bits = 5;   // the shading LUT has 2^n x 2^n cells per cube-map face
  // Classification: 0 is post-classification (one LUT entry per sample density); p > 0 is
  // pre-integrated classification, a 2^p x 2^p LUT indexed by the densities at the front and back
  // of each ray segment, each rescaled to p bits (preintIndex). A ray then carries its last
  // sample's index as a fifth channel (docs/numerics.md, "Pre-integrated classification").
  int preint_bits = 0;
};

// A ray's compositing state has this many channels: premultiplied R, G, B, A at buffer precision,
// and the pre-integration index of its last sample (always 0 with post-classification).
inline constexpr int kRayChannels = 5;
inline constexpr int kDensityChannel = 4;

// Ray positions in the slice plane: signed Q47.16 in an int64. The host computes each slice's
// origin and ray step in this format; a ray's position is origin + index * step, exactly.
inline constexpr int kPositionFracBits = 16;
inline constexpr int64_t kPositionOne = int64_t{1} << kPositionFracBits;

// A ray's position along one axis of the slice plane (Q47.16). Every datapath reads the same
// three things from it: the voxel its interpolation footprint starts at (the floor), the
// fraction past that voxel, and the interpolation weight (the fraction truncated to weight_bits).
struct Position {
  int64_t q = 0;  // the Q47.16 word

  // Ray `index` of a slice whose rays start at `origin` and are `step` apart (both Q47.16).
  static constexpr Position ofRay(int64_t origin, int64_t step, int64_t index) { return {origin + index * step}; }
  constexpr int voxel() const { return static_cast<int>(q >> kPositionFracBits); }
  constexpr int64_t fraction() const { return q & (kPositionOne - 1); }
  // U0.<weight_bits>, weight_bits <= kPositionFracBits: the far voxel's weight in lerpRound.
  constexpr int64_t weight(int weight_bits) const { return fraction() >> (kPositionFracBits - weight_bits); }
};

// The channels of a premultiplied colour and opacity, a sample's or a ray's (RGBA, each a unorm
// code: colour_bits and alpha_bits for a sample's classification, buffer_bits once lit and
// premultiplied); a ray carries kDensityChannel after them.
inline constexpr int kRed = 0, kGreen = 1, kBlue = 2, kAlpha = 3;
template <class Code>
using Rgba = std::array<Code, 4>;

// Largest code of an unsigned normalised (unorm) value of `bits` bits: it stands for 1.0.
constexpr int64_t unormMax(int bits) { return (int64_t{1} << bits) - 1; }

// Arithmetic right shift by n >= 0 with rounding half up (toward +infinity): floor(x/2^n + 1/2).
constexpr int64_t roundShift(int64_t x, int n) { return n == 0 ? x : (x + (int64_t{1} << (n - 1))) >> n; }

// floor(x / d) and ceil(x / d) for d > 0 and any sign of x.
constexpr int64_t floorDiv(int64_t x, int64_t d) { return x >= 0 ? x / d : -((-x + d - 1) / d); }
constexpr int64_t ceilDiv(int64_t x, int64_t d) { return -floorDiv(-x, d); }

// round(x * num / den) for x, num >= 0 and den > 0, ties up: the one rule for rescaling unorm
// values and multiplying them (a * b as unorm = scaleRound(a, b, max)).
constexpr int64_t scaleRound(int64_t x, int64_t num, int64_t den) { return (x * num + den / 2) / den; }

// floor(n / d) for a divisor fixed for a whole frame, by one 64 x 64 -> 128-bit multiply and a
// shift instead of a 64-bit division (Granlund and Montgomery, "Division by invariant integers
// using multiplication", PLDI 1994, Theorem 4.2): with l = ceil(log2 d) and
// m = ceil(2^(63+l) / d), m d - 2^(63+l) < d <= 2^l, so floor(n / d) = floor(m n / 2^(63+l)) for
// every 0 <= n < 2^63, and m < 2^64 because d > 2^(l-1). The result is the same integer as
// n / d: it changes the simulator's speed, not a single bit (tests/rtl_model/test_numerics.cpp).
__extension__ typedef unsigned __int128 Uint128;  // gcc and clang; __extension__ keeps -Wpedantic quiet

class Divisor {
 public:
  // 1 <= d <= 2^62.
  constexpr explicit Divisor(int64_t d) : d_(d) {
    if (d < 1 || d > (int64_t{1} << 62)) throw std::invalid_argument("num::Divisor: divisor outside 1 .. 2^62");
    while ((int64_t{1} << l_) < d) ++l_;
    const Uint128 twoPow = static_cast<Uint128>(1) << (63 + l_);
    m_ = static_cast<uint64_t>((twoPow + static_cast<uint64_t>(d) - 1) / static_cast<uint64_t>(d));
  }
  constexpr int64_t value() const { return d_; }
  // floor(n / d), 0 <= n < 2^63.
  constexpr int64_t divide(int64_t n) const {
    if (l_ == 0) return n;  // d = 1
    const uint64_t hi = static_cast<uint64_t>((static_cast<Uint128>(static_cast<uint64_t>(n)) * m_) >> 64);
    return static_cast<int64_t>(hi >> (l_ - 1));
  }

 private:
  int64_t d_;
  int l_ = 0;
  uint64_t m_ = 0;
};

// scaleRound with a Divisor: the same rounding, for the hot loops (x * num + den / 2 < 2^63).
constexpr int64_t scaleRound(int64_t x, int64_t num, const Divisor& den) {
  return den.divide(x * num + den.value() / 2);
}

// A density of `voxel_bits` rescaled to the pre-integrated LUT's index of `preint_bits`, rounded:
// round(d (2^p - 1) / (2^v - 1)), so 0 and the maximum map to 0 and the maximum.
constexpr int64_t preintIndex(int64_t density, int voxel_bits, int preint_bits) {
  return preint_bits == voxel_bits ? density : scaleRound(density, unormMax(preint_bits), unormMax(voxel_bits));
}

constexpr int64_t clampTo(int64_t x, int64_t lo, int64_t hi) { return x < lo ? lo : (x > hi ? hi : x); }

// Linear interpolation a + (b - a) * f / 2^fbits, rounded half up. The one rule for bilinear
// interpolation: first along u (rows v and v+1), then along v.
constexpr int64_t lerpRound(int64_t a, int64_t b, int64_t f, int fbits) { return a + roundShift((b - a) * f, fbits); }

// The 3-tap Bartlett weights (1, 2, 1) / 4 of §2.3, as integers; a 3x3 merge sums the products
// (total 16) and divides once: roundShift(sum, kBartlettShift).
inline constexpr int kBartlettTap[3] = {1, 2, 1};
inline constexpr int kBartlettShift = 4;  // log2(16)

// The parents of ray (m, n) one level coarser under the 3 x 3 Bartlett merge (§2.3: a parent
// (pm, pn) sits over child (2 pm, 2 pn)), each with the child's weight in it:
// visit(pm, pn, kBartlettTap[a] * kBartlettTap[b]). Parents in row order, then column order.
template <class Visit>
void forEachBartlettParent(int m, int n, Visit&& visit) {
  for (int pn = int(floorDiv(n - 1, 2)); pn <= int(floorDiv(n + 1, 2)); ++pn)
    for (int pm = int(floorDiv(m - 1, 2)); pm <= int(floorDiv(m + 1, 2)); ++pm) {
      const int a = m - 2 * pm, b = n - 2 * pn;
      if (a < -1 || a > 1 || b < -1 || b > 1) continue;
      visit(pm, pn, kBartlettTap[a + 1] * kBartlettTap[b + 1]);
    }
}

// Splitting for front-to-back (§2.3): the midpoint of two rays, rounded half up; the centre of four.
constexpr int64_t midpoint2(int64_t a, int64_t b) { return roundShift(a + b, 1); }
constexpr int64_t midpoint4(int64_t a, int64_t b, int64_t c, int64_t d) { return roundShift(a + b + c + d, 2); }

// Address of a gradient in the shading LUT: a cube map of the gradient direction. Cell 0 is the
// "no gradient" entry (ambient only); otherwise the face is the component of largest magnitude
// (ties to the lower axis) and its sign, and the two other components, divided by the largest,
// are quantised to S = 2^normal_bits steps over [-1, 1]:
//   index = 1 + (2 * axis + negative) * S^2 + i1 * S + i2,  i = round((g + |g_max|) (S-1) / (2 |g_max|)).
constexpr int shadingLutSize(int normal_bits) { return 1 + 6 * (1 << normal_bits) * (1 << normal_bits); }

constexpr int shadingIndex(int64_t g0, int64_t g1, int64_t g2, int normal_bits) {
  // Scalars, not arrays indexed by the axis: gcc vectorised the array form through a stack copy
  // that stalled store forwarding on every shaded sample.
  const int64_t m0 = g0 < 0 ? -g0 : g0, m1 = g1 < 0 ? -g1 : g1, m2 = g2 < 0 ? -g2 : g2;
  int axis = m1 > m0 ? 1 : 0;
  if (m2 > (axis == 1 ? m1 : m0)) axis = 2;
  const int64_t m = axis == 0 ? m0 : axis == 1 ? m1 : m2;
  if (m == 0) return 0;
  const int64_t major = axis == 0 ? g0 : axis == 1 ? g1 : g2;
  const int64_t a = axis == 0 ? g1 : axis == 1 ? g2 : g0;  // g[(axis + 1) % 3]
  const int64_t b = axis == 0 ? g2 : axis == 1 ? g0 : g1;  // g[(axis + 2) % 3]
  const int64_t cells = int64_t{1} << normal_bits;
  const int64_t ia = ((a + m) * (cells - 1) + m) / (2 * m);
  const int64_t ib = ((b + m) * (cells - 1) + m) / (2 * m);
  const int face = 2 * axis + (major < 0 ? 1 : 0);
  return static_cast<int>(1 + (face * cells + ia) * cells + ib);
}

}  // namespace ercube::num
