// num::Divisor, the multiply-and-shift division of the hot loops, against the hardware division
// it replaces: it must give the same integer for every dividend the datapath can produce.
#include <gtest/gtest.h>

#include <cstdint>
#include <limits>
#include <random>
#include <stdexcept>
#include <vector>

#include "rtl_model/numerics.h"
#include "rtl_model/skew.h"

namespace num = ercube::num;

namespace {

// Dividends around the places a wrong magic number or shift would show first: 0, the multiples
// of d and their neighbours, powers of two, and the top of the range.
std::vector<int64_t> edgeDividends(int64_t d) {
  std::vector<int64_t> n = {
      0, 1, 2, d - 1, d, d + 1, std::numeric_limits<int64_t>::max(), std::numeric_limits<int64_t>::max() - 1};
  if (d <= std::numeric_limits<int64_t>::max() / 2) n.insert(n.end(), {2 * d - 1, 2 * d});
  for (int b = 1; b < 63; ++b) {
    const int64_t p = int64_t{1} << b;
    n.insert(n.end(), {p - 1, p, p + 1});
  }
  const int64_t top = std::numeric_limits<int64_t>::max() / d;
  for (int64_t q : {top, top - 1, int64_t{1} << 20, int64_t{12345}})
    if (q > 0 && q <= top) n.insert(n.end(), {q * d - 1, q * d, q * d + (q < top ? d - 1 : 0)});
  return n;
}

void expectExact(int64_t d, const std::vector<int64_t>& dividends) {
  const num::Divisor div(d);
  ASSERT_EQ(div.value(), d);
  for (int64_t n : dividends) {
    if (n < 0) continue;
    ASSERT_EQ(div.divide(n), n / d) << n << " / " << d;
  }
}

}  // namespace

// Every divisor the datapath uses at any width: 2^b - 1 (colour, alpha, buffer maxima), their
// products (colour x alpha), and every d up to 70,000 besides.
// Position: the voxel is the floor also left of the volume (the footprint at -1 reads the ring
// of zeros), the fraction is what lies past it, and the weight truncates the fraction; ofRay is
// origin + index x step exactly. Would catch a truncation toward zero (voxel 0 for -0.25) or a
// rounded weight.
TEST(Position, FloorFractionAndWeight) {
  const int64_t one = num::kPositionOne;
  const num::Position a{3 * one + one / 4};  // 3.25
  EXPECT_EQ(a.voxel(), 3);
  EXPECT_EQ(a.fraction(), one / 4);
  EXPECT_EQ(a.weight(8), 64);
  const num::Position b{-one / 4};  // -0.25
  EXPECT_EQ(b.voxel(), -1);
  EXPECT_EQ(b.fraction(), 3 * one / 4);
  EXPECT_EQ(b.weight(2), 3);
  const num::Position c{one - 1};  // just below 1: the weight truncates, never reaching 1.0
  EXPECT_EQ(c.voxel(), 0);
  EXPECT_EQ(c.weight(8), 255);
  EXPECT_EQ(num::Position::ofRay(-5 * one, 3 * one / 2, 7).q, -5 * one + 7 * (3 * one / 2));
  EXPECT_EQ(num::Position::ofRay(-5 * one, 3 * one / 2, 7).voxel(), 5);  // -5 + 10.5
}

TEST(Divisor, EqualsDivisionForEveryDatapathDivisor) {
  std::vector<int64_t> divisors;
  for (int64_t d = 1; d <= 70000; ++d) divisors.push_back(d);
  for (int a = 1; a <= 31; ++a)
    for (int b = 1; b <= 31; ++b) divisors.push_back(num::unormMax(a) * num::unormMax(b));
  for (int b = 1; b <= 61; ++b)
    divisors.insert(divisors.end(), {int64_t{1} << b, (int64_t{1} << b) - 1, (int64_t{1} << b) + 1});
  divisors.insert(divisors.end(), {(int64_t{1} << 62) - 1, int64_t{1} << 62});  // the largest allowed
  for (int64_t d : divisors) expectExact(d, edgeDividends(d));
}

TEST(Divisor, EqualsDivisionOnRandomOperands) {
  std::mt19937_64 rng(20261214);
  for (int i = 0; i < 20000; ++i) {
    const int64_t d = int64_t(rng() >> (2 + rng() % 61)) + 1;  // 1 .. 2^62, every magnitude
    std::vector<int64_t> n;
    for (int k = 0; k < 50; ++k) n.push_back(int64_t(rng() >> (1 + rng() % 63)));
    expectExact(d, n);
  }
}

// scaleRound with a Divisor is scaleRound: on the datapath's own operands at the widest formats.
TEST(Divisor, ScaleRoundIsUnchanged) {
  std::mt19937_64 rng(7);
  for (int c : {4, 8, 12, 16})
    for (int a : {4, 8, 16})
      for (int b : {8, 16, 24}) {
        const int64_t C = num::unormMax(c), A = num::unormMax(a), B = num::unormMax(b);
        const num::Divisor byC(C), byCA(C * A), byA(A), byB(B);
        for (int i = 0; i < 2000; ++i) {
          const int64_t x = int64_t(rng() % uint64_t(C + 1)), y = int64_t(rng() % uint64_t(A + 1)),
                        r = int64_t(rng() % uint64_t(B + 1));
          ASSERT_EQ(num::scaleRound(x, y, byC), num::scaleRound(x, y, C));
          ASSERT_EQ(num::scaleRound(x, y * B, byCA), num::scaleRound(x, y * B, C * A));
          ASSERT_EQ(num::scaleRound(r, A - y, byA), num::scaleRound(r, A - y, A));
          ASSERT_EQ(num::scaleRound(r, B - r, byB), num::scaleRound(r, B - r, B));
        }
      }
}

TEST(Divisor, RefusesDivisorsOutsideItsRange) {
  EXPECT_THROW(num::Divisor(0), std::invalid_argument);
  EXPECT_THROW(num::Divisor(-3), std::invalid_argument);
  EXPECT_THROW(num::Divisor((int64_t{1} << 62) + 1), std::invalid_argument);
}

// shadingIndex against the cube-map rule of docs/numerics.md section 6 written out with arrays
// (the form it had before it was rewritten with scalars for speed), on random gradients of
// every magnitude a 16-bit datapath produces, with ties between components, and every normal_bits.
TEST(ShadingIndex, MatchesTheCubeMapRule) {
  auto rule = [](int64_t g0, int64_t g1, int64_t g2, int nb) {
    const int64_t g[3] = {g0, g1, g2};
    const int64_t mag[3] = {g0 < 0 ? -g0 : g0, g1 < 0 ? -g1 : g1, g2 < 0 ? -g2 : g2};
    int axis = 0;
    if (mag[1] > mag[axis]) axis = 1;
    if (mag[2] > mag[axis]) axis = 2;
    const int64_t m = mag[axis];
    if (m == 0) return 0;
    const int64_t cells = int64_t{1} << nb;
    const int64_t a = g[(axis + 1) % 3], b = g[(axis + 2) % 3];
    const int64_t ia = ((a + m) * (cells - 1) + m) / (2 * m), ib = ((b + m) * (cells - 1) + m) / (2 * m);
    return int(1 + ((2 * axis + (g[axis] < 0 ? 1 : 0)) * cells + ia) * cells + ib);
  };
  std::mt19937_64 rng(99);
  const int64_t lim = (int64_t{1} << 17) - 1;
  for (int nb = 1; nb <= 8; ++nb)
    for (int i = 0; i < 100000; ++i) {
      const int shift = int(rng() % 18);  // every magnitude up to 2^17
      auto draw = [&] { return (int64_t(rng() % uint64_t(2 * lim + 1)) - lim) >> shift; };
      int64_t g[3] = {draw(), draw(), draw()};
      if (i % 5 == 0) g[(i / 5) % 3] = g[(i / 5 + 1) % 3];   // equal components
      if (i % 7 == 0) g[(i / 7) % 3] = -g[(i / 7 + 2) % 3];  // equal magnitudes, other sign
      if (i % 11 == 0) g[i % 3] = 0;
      ASSERT_EQ(num::shadingIndex(g[0], g[1], g[2], nb), rule(g[0], g[1], g[2], nb))
          << g[0] << " " << g[1] << " " << g[2];
    }
  EXPECT_EQ(num::shadingIndex(0, 0, 0, 5), 0);
}

// floorMod (rtl_model/skew.h) takes one 32-bit division where it can: it must agree with the
// two-division definition ((a % p) + p) % p everywhere, 64-bit operands included.
TEST(FloorMod, AgreesWithTheDefinition) {
  auto reference = [](int64_t a, int p) { return int(((a % p) + p) % p); };
  for (int p : {1, 2, 3, 7, 16, 64, 1024})
    for (int64_t a = -3000; a <= 3000; ++a)
      ASSERT_EQ(ercube::rtl::floorMod(a, p), reference(a, p)) << a << " mod " << p;
  for (int64_t a : {int64_t(INT32_MAX), int64_t(INT32_MAX) + 1, int64_t(INT32_MIN), int64_t(INT32_MIN) - 1,
                    int64_t(1) << 40, -(int64_t(1) << 40) - 5})
    for (int p : {1, 3, 64, 1000}) EXPECT_EQ(ercube::rtl::floorMod(a, p), reference(a, p)) << a << " mod " << p;
}

// roundShift is floor(x / 2^n + 1/2) for the shifts the datapath uses (0 included) and either
// sign of x.
TEST(RoundShift, IsFloorOfHalfUp) {
  for (int n = 0; n <= 40; ++n)
    for (int64_t x = -3000; x <= 3000; ++x) {
      const int64_t two = int64_t{1} << n;
      // floor((2x + 2^n) / 2^(n+1)), in exact integers.
      const int64_t expected = num::floorDiv(2 * x + two, 2 * two);
      ASSERT_EQ(num::roundShift(x, n), expected) << x << " >> " << n;
    }
  EXPECT_EQ(num::roundShift(std::numeric_limits<int64_t>::max() / 4, 62), 0);
  EXPECT_EQ(num::roundShift(int64_t{3} << 60, 62), 1);  // 0.75 rounds up
}
