// Geometry of ER-Perspective: exponential region boundaries (§2.2, §3.3), the ray lattices that
// planRays builds, and the sample counts of Eqs. 10-14 against the counts of the plan.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <vector>

#include <fmt/format.h>

#include "host/util/error.h"
#include "host/frame/geometry.h"
#include "host/scene/scene.h"
#include "rtl_model/numerics.h"

using ercube::Camera;
using ercube::Geometry;
using ercube::Method;
using ercube::Region;

namespace {

// The number of regions the algorithm needs: the smallest R with e_z 2^R > e_z + N - 1, i.e.
// region R-1 (depths [e_z 2^(R-1), e_z 2^R)) holds the rear slice N-1 at depth e_z + N - 1.
int regionsNeeded(double e_z, int n) {
  int r = 0;
  while (e_z * std::ldexp(1.0, r) <= e_z + n - 1) ++r;
  return r;
}

// Checks every property §2.2 asks of the regions of an eye e_z in front of `n` slices.
void checkRegions(double e_z, int n) {
  SCOPED_TRACE(fmt::format("e_z {}, N {}", e_z, n));
  const std::vector<Region> regions = ercube::regionBoundaries(e_z, n);
  ASSERT_EQ(int(regions.size()), regionsNeeded(e_z, n));
  int next = 0;  // first slice not yet covered
  for (size_t i = 0; i < regions.size(); ++i) {
    const Region& r = regions[i];
    const double lo = e_z * std::ldexp(1.0, int(i)), hi = e_z * std::ldexp(1.0, int(i) + 1);
    EXPECT_DOUBLE_EQ(r.rear_depth, hi) << "region " << i;
    // Contiguous: each region starts where the previous one ended (empty regions allowed when
    // e_z 2^i < 1, then first_slice = last_slice + 1).
    EXPECT_EQ(r.first_slice, next) << "region " << i;
    EXPECT_LE(r.first_slice, r.last_slice + 1) << "region " << i;
    // Every slice's depth lies in [e_z 2^i, e_z 2^(i+1)), and no slice outside the region does.
    for (int s = r.first_slice; s <= r.last_slice; ++s) {
      EXPECT_GE(e_z + s, lo) << "slice " << s << " region " << i;
      EXPECT_LT(e_z + s, hi) << "slice " << s << " region " << i;
    }
    if (r.first_slice > 0) {
      EXPECT_LT(e_z + r.first_slice - 1, lo) << "region " << i;
    }
    if (r.last_slice < n - 1) {
      EXPECT_GE(e_z + r.last_slice + 1, hi) << "region " << i;
    }
    next = r.last_slice + 1;
  }
  EXPECT_EQ(next, n) << "regions must cover slices 0..N-1 exactly";
  // The paper counts ceil(log2((N + e_z) / e_z)) regions (Eq. 12's upper limit + 1, slices 0..N).
  // With slices 0..N-1 the rear slice is at depth e_z + N - 1, so ours can be one fewer exactly
  // when a region boundary e_z 2^R falls in (e_z + N - 1, e_z + N): the paper's extra region
  // would then hold no slice of ours.
  const int paper = int(std::ceil(std::log2((n + e_z) / e_z) - 1e-12));
  const int ours = int(regions.size());
  bool boundaryInGap = false;
  for (int k = 0; k < 64; ++k) {
    const double b = e_z * std::ldexp(1.0, k);
    if (b > e_z + n - 1 && b < e_z + n) boundaryInGap = true;
  }
  EXPECT_EQ(paper, boundaryInGap ? ours + 1 : ours) << "paper " << paper << " ours " << ours;
}

// A camera at (c, c, -e_z), c = (N-1)/2, looking along +z, whose frustum just covers the front
// face [0, N-1]^2 (plus `extra` voxels on each side).
Camera faceCamera(int n, double e_z, double extra = 0.25) {
  Camera c;
  const double mid = (n - 1) / 2.0;
  c.eye = {mid, mid, -e_z};
  c.look_at = {mid, mid, mid};
  c.up = {0, 1, 0};
  c.fov_deg = 2 * std::atan((mid + extra) / e_z) * 180 / M_PI;
  c.image = {64, 64};
  return c;
}

// Lattice depth of a method's level for slice s (see geometry.h).
double latticeDepth(const Geometry& g, Method m, int s) {
  switch (m) {
    case Method::Under:
      return g.e_z;
    case Method::Over:
      return g.e_z + g.slices() - 1;
    default:
      for (const Region& r : g.regions)
        if (s >= r.first_slice && s <= r.last_slice) return r.rear_depth;
  }
  return 0;
}

}  // namespace

// ---------------------------------------------------------------------------------------------
// Region boundaries

TEST(Regions, PaperExampleSevenSlicesEyeThree) {
  // Fig. 4: a 7^3 volume, eye 3 voxels in front: region 0 is 3 slices, region 1 would be 6 and is
  // cut at the rear of the volume.
  const auto r = ercube::regionBoundaries(3, 7);
  ASSERT_EQ(r.size(), 2u);
  EXPECT_EQ(r[0].first_slice, 0);
  EXPECT_EQ(r[0].last_slice, 2);
  EXPECT_DOUBLE_EQ(r[0].rear_depth, 6);
  EXPECT_EQ(r[1].first_slice, 3);
  EXPECT_EQ(r[1].last_slice, 6);  // 3 .. 8 clipped to the volume
  EXPECT_DOUBLE_EQ(r[1].rear_depth, 12);
}

TEST(Regions, EyeSixtyFourBefore256) {
  const auto r = ercube::regionBoundaries(64, 256);
  ASSERT_EQ(r.size(), 3u);
  EXPECT_EQ(r[0].first_slice, 0);
  EXPECT_EQ(r[0].last_slice, 63);
  EXPECT_EQ(r[1].first_slice, 64);
  EXPECT_EQ(r[1].last_slice, 191);
  EXPECT_EQ(r[2].first_slice, 192);
  EXPECT_EQ(r[2].last_slice, 255);
  EXPECT_DOUBLE_EQ(r[2].rear_depth, 512);
  // Fig. 5: 7 slices deep, eye 2 in front: regions of 2 and 4 slices, then a cut one.
  const auto f = ercube::regionBoundaries(2, 7);
  ASSERT_EQ(f.size(), 3u);
  EXPECT_EQ(f[0].last_slice, 1);
  EXPECT_EQ(f[1].last_slice, 5);
  EXPECT_EQ(f[2].first_slice, 6);
  EXPECT_EQ(f[2].last_slice, 6);
}

TEST(Regions, IntegerAndFractionalEyeDistances) {
  for (int n : {7, 64, 256}) {
    for (double e_z : {1.0, 2.0, 3.0, 4.0, 7.0, 16.0, 64.0, 100.0, 256.0, 1000.0}) checkRegions(e_z, n);
    for (double e_z : {0.25, 0.3, 0.75, 1.5, 2.5, 10.3, 31.7, 63.999}) checkRegions(e_z, n);
  }
  // A boundary in (e_z + N - 1, e_z + N): e_z 2.5, N 8 -> boundary 10 in (9.5, 10.5).
  checkRegions(2.5, 8);
  EXPECT_EQ(ercube::regionBoundaries(2.5, 8).size(), 2u);
  // Very close eyes produce empty regions (e_z 2^i < 1 slice thick), which stay well formed.
  const auto r = ercube::regionBoundaries(0.3, 16);
  ASSERT_GE(r.size(), 2u);
  EXPECT_EQ(r[0].first_slice, 0);
  EXPECT_EQ(r[0].last_slice, 0);
  EXPECT_EQ(r[1].first_slice, 1);
  EXPECT_EQ(r[1].last_slice, 0);  // depths [0.6, 1.2): no slice
}

TEST(Regions, ComputeGeometryUsesThem) {
  Camera c = faceCamera(64, 10.3);
  const Geometry g = ercube::computeGeometry(c, {64, 64, 64}, "test");
  EXPECT_EQ(g.major_axis, 2);
  EXPECT_FALSE(g.frame.flip_s);
  EXPECT_DOUBLE_EQ(g.e_z, 10.3);
  EXPECT_DOUBLE_EQ(g.eye_slice.z, -10.3);
  const auto r = ercube::regionBoundaries(10.3, 64);
  ASSERT_EQ(g.regions.size(), r.size());
  for (size_t i = 0; i < r.size(); ++i) {
    EXPECT_EQ(g.regions[i].first_slice, r[i].first_slice);
    EXPECT_EQ(g.regions[i].last_slice, r[i].last_slice);
  }
}

// ---------------------------------------------------------------------------------------------
// Sample counts (§3.3)
//
// Derivation of the tolerances. With the frustum covering the front face (and planRays' 2-voxel
// margin clipped to the slice), every slice's ray window is the whole slice [0, N-1]^2. A level
// with lattice depth D puts rays at spacing h = (e_z + s) / D in slice s (held in Q47.16 as
// `step`), so the number of rays along one axis is the number of lattice points in a closed
// interval of length N-1: floor(L) or floor(L) + 1 with L = (N-1) / h, exactly. The paper's
// Eqs. 9-12 count N K rays per axis with K = D' / (e_z + s) rays per voxel, where D' = D for
// under (D = e_z) and ER (D = e_z 2^(i+1)) and D' = e_z + N for over (the paper's volume has
// slices 0..N, ours 0..N-1, so D = e_z + N - 1). Per axis therefore
//     |count - N K| <= |N K - L| + 1 =: delta,   |N K - L| = K (under, ER), (2N + e_z - 1)/(e_z+s) (over),
// and per slice, with P = N K (sqrt of the prediction), |count_u count_v - P^2| <= 2 P delta + delta^2.
// The total is within the sum of the per-slice tolerances of Eq. 10/11/12's total.
TEST(SampleCounts, PerSliceMatchEquationsUpToLattice) {
  const int n = 64;
  for (double e_z : {4.0, 8.0, 10.3, 16.0, 32.0, 64.0, 128.0, 256.0}) {
    const Camera cam = faceCamera(n, e_z);
    const Geometry g = ercube::computeGeometry(cam, {n, n, n}, "test");
    for (Method m : {Method::Under, Method::Over, Method::Er, Method::ErFrontToBack}) {
      SCOPED_TRACE(fmt::format("e_z {}, method {}", e_z, ercube::methodName(m)));
      const ercube::RayPlan plan = ercube::planRays(g, cam, m, 1.0);
      const auto pred = ercube::predictedSamplesPerSlice(m, e_z, n);
      const auto count = plan.samplesPerSlice(n);
      double totalTol = 0, predTotal = 0;
      int64_t total = 0;
      int slicesSeen = 0;
      for (const auto& level : plan.levels)
        for (const auto& ss : level.slices) {
          ++slicesSeen;
          const int s = ss.slice;
          const double d = e_z + s, D = latticeDepth(g, m, s);
          // Exact lattice count from the fixed-point step actually used; the step is rounded to
          // 2^-17, so L moves by at most L 2^-17 / (h - 2^-17).
          const double L = (n - 1) * double(ercube::num::kPositionOne) / double(ss.step);
          const double h = d / D, stepErr = std::ldexp(1.0, -17);
          EXPECT_NEAR(L, (n - 1) / h, (n - 1) / h * stepErr / (h - stepErr) + 1e-9) << "slice " << s;
          const int cu = ss.m_hi - ss.m_lo + 1, cv = ss.n_hi - ss.n_lo + 1;
          for (int c : {cu, cv}) {
            EXPECT_GE(c, std::floor(L)) << "slice " << s;
            EXPECT_LE(c, std::floor(L) + 1) << "slice " << s;
          }
          const double K = m == Method::Over ? (n + e_z) / d : D / d;
          const double P = n * K;
          const double delta = (m == Method::Over ? (2.0 * n + e_z - 1) / d : K) + 1 + 4e-3;
          const double tol = 2 * P * delta + delta * delta;
          EXPECT_NEAR(double(count[s]), pred[s], tol) << "slice " << s;
          EXPECT_NEAR(P * P, pred[s], 1e-6 * pred[s]) << "slice " << s;
          totalTol += tol;
        }
      EXPECT_EQ(slicesSeen, n);
      for (int s = 0; s < n; ++s) total += count[s], predTotal += pred[s];
      EXPECT_EQ(total, plan.samples());
      EXPECT_NEAR(predTotal, ercube::predictedSamples(m, e_z, n), 1e-9 * predTotal);
      EXPECT_NEAR(double(total), predTotal, totalTol);
      // The dominant term is systematic (N vs N - 1 voxels per axis), so the lattice-corrected
      // prediction sum (L_s)^2 is much closer: per axis within 1, so per slice within 2L + 1.
      double corrected = 0, correctedTol = 0;
      for (const auto& level : plan.levels)
        for (const auto& ss : level.slices) {
          const double L = (n - 1) * double(ercube::num::kPositionOne) / double(ss.step);
          corrected += L * L;
          correctedTol += 2 * L + 1;
        }
      EXPECT_NEAR(double(total), corrected, correctedTol);
    }
  }
}

// Eqs. 13-14: ER takes between N^2 and 4N^2 samples per slice. With voxel centres on 0..N-1 a
// rate-1 lattice of spacing h in [1/2, 1) has between N - 1 (h just below 1) and 2(N-1) + 1
// rays per axis, so the guaranteed band is [(N-1)^2, (2N-1)^2], inside [(N-1)^2, 4N^2].
TEST(SampleCounts, ErPerSliceBetweenNSquaredAndFourNSquared) {
  for (int n : {16, 64}) {
    for (double e_z : {n / 16.0, n / 8.0, n / 4.0, n / 2.0, 0.75 * n, double(n), 2.0 * n, 4.0 * n, 10.3}) {
      SCOPED_TRACE(fmt::format("N {}, e_z {}", n, e_z));
      const Camera cam = faceCamera(n, e_z);
      const Geometry g = ercube::computeGeometry(cam, {n, n, n}, "test");
      for (Method m : {Method::Er, Method::ErFrontToBack}) {
        const auto count = ercube::planRays(g, cam, m, 1.0).samplesPerSlice(n);
        for (int s = 0; s < n; ++s) {
          EXPECT_GE(count[s], int64_t(n - 1) * (n - 1)) << "slice " << s;
          EXPECT_LE(count[s], int64_t(2 * n - 1) * (2 * n - 1)) << "slice " << s;
        }
        // The ray spacing restarts at 1/2 at each region's front (Fig. 4): h = (e_z + s) / D is
        // in [1/2, 1/2 + 1/D) on a region's first slice and below 1 everywhere.
        const auto plan = ercube::planRays(g, cam, m, 1.0);
        for (size_t i = 0; i < g.regions.size(); ++i) {
          const auto& r = g.regions[i];
          if (r.first_slice > r.last_slice) continue;
          for (const auto& ss : plan.levels[i].slices) {
            const double h = double(ss.step) / double(ercube::num::kPositionOne);
            EXPECT_GE(h, 0.5 - 1e-5) << "slice " << ss.slice;
            EXPECT_LT(h, 1.0) << "slice " << ss.slice;
            if (ss.slice == r.first_slice) {
              EXPECT_LT(h, 0.5 + 1 / r.rear_depth + 1e-5) << "slice " << ss.slice;
            }
          }
        }
      }
      // Under- and oversampling lie outside that band for close eyes (the reason for ER).
      if (e_z <= n / 4.0) {
        const auto under = ercube::planRays(g, cam, Method::Under, 1.0).samplesPerSlice(n);
        const auto over = ercube::planRays(g, cam, Method::Over, 1.0).samplesPerSlice(n);
        EXPECT_LT(under[n - 1], int64_t(n - 1) * (n - 1));
        EXPECT_GT(over[0], int64_t(2 * n) * (2 * n));
      }
    }
  }
}

TEST(SampleCounts, RateScalesTheLattice) {
  const int n = 32;
  const Camera cam = faceCamera(n, 8);
  const Geometry g = ercube::computeGeometry(cam, {n, n, n}, "test");
  for (double rate : {0.5, 2.0}) {
    const ercube::RayPlan plan = ercube::planRays(g, cam, Method::Er, rate);
    for (const auto& level : plan.levels)
      for (const auto& ss : level.slices) {
        const double D = latticeDepth(g, Method::Er, ss.slice);
        EXPECT_NEAR(double(ss.step) / double(ercube::num::kPositionOne), (8 + ss.slice) / (D * rate), 1e-5);
      }
    EXPECT_NEAR(double(plan.samples()), ercube::predictedSamples(Method::Er, 8, n, rate),
                0.2 * ercube::predictedSamples(Method::Er, 8, n, rate));
  }
}

// ---------------------------------------------------------------------------------------------
// Ray lattices

// §2.3/§2.4: the rear level's rays start on voxel coordinates, and the centre child of every
// merge is its parent's continuation: ray 2m of level i+1 and ray m of level i are one line.
TEST(Lattice, RearOnVoxelsAndMergeCentresContinue) {
  for (double ex : {31.5, 31.0, 30.3}) {
    Camera cam = faceCamera(64, 10.3, 2);
    cam.eye.x = ex;
    cam.eye.y = ex - 0.2;
    const Geometry g = ercube::computeGeometry(cam, {64, 64, 64}, "test");
    const auto plan = ercube::planRays(g, cam, Method::Er, 1.0);
    const int L = int(plan.levels.size());
    ASSERT_EQ(L, int(g.regions.size()));
    auto posAt = [&](int level, int m, double depth) {
      const auto& l = plan.levels[level];
      return g.eye_slice.x + (m + l.phase.x) * depth / l.lattice_depth;
    };
    // Rear level at its lattice depth: integer positions.
    const double Drear = plan.levels[L - 1].lattice_depth;
    for (int m = -5; m <= 5; ++m) {
      const double u = posAt(L - 1, m, Drear);
      EXPECT_NEAR(u, std::round(u), 1e-9) << "ex " << ex << " m " << m;
    }
    for (int i = 0; i + 1 < L; ++i)
      for (int m = -5; m <= 5; ++m) EXPECT_NEAR(posAt(i, m, 40), posAt(i + 1, 2 * m, 40), 1e-9);
    // Level i's rays are one voxel apart at its rear depth, half a voxel at its front.
    for (int i = 0; i < L; ++i) {
      const double D = plan.levels[i].lattice_depth;
      EXPECT_NEAR(posAt(i, 1, D) - posAt(i, 0, D), 1, 1e-12);
      EXPECT_NEAR(posAt(i, 1, D / 2) - posAt(i, 0, D / 2), 0.5, 1e-12);
    }
    // Every merge parent of a sampled ray is held: children 2m-1..2m+1 of the parents cover.
    for (int i = 1; i < L; ++i) {
      const auto& c = plan.levels[i];
      const auto& p = plan.levels[i - 1];
      if (c.m_lo > c.m_hi) continue;
      EXPECT_LE(p.m_lo, ercube::num::floorDiv(c.m_lo + 1, 2));
      EXPECT_GE(p.m_hi, ercube::num::ceilDiv(c.m_hi - 1, 2));
    }
  }
}

TEST(Lattice, NarrowFrustumWindowsFollowTheFootprint) {
  // A narrow view: the ray window of every slice is the footprint plus the 2-voxel margin.
  Camera cam = faceCamera(64, 32, 0);
  cam.fov_deg = 20;
  const Geometry g = ercube::computeGeometry(cam, {64, 64, 64}, "test");
  const auto plan = ercube::planRays(g, cam, Method::Er, 1.0);
  const double t = std::tan(10 * M_PI / 180);
  for (const auto& level : plan.levels)
    for (const auto& ss : level.slices) {
      const double d = 32 + ss.slice, half = t * d + 2;
      const double h = double(ss.step) / double(ercube::num::kPositionOne);
      const double o = double(ss.origin_u) / double(ercube::num::kPositionOne);
      const double lo = o + ss.m_lo * h, hi = o + ss.m_hi * h;
      EXPECT_GE(lo, 31.5 - std::min(half, 31.5) - 1e-6);
      EXPECT_LE(hi, 31.5 + std::min(half, 31.5) + 1e-6);
      EXPECT_LT(lo - h, std::max(0.0, 31.5 - half) + 1e-6);  // the window is maximal
      EXPECT_GT(hi + h, std::min(63.0, 31.5 + half) - 1e-6);
    }
}

TEST(Geometry, EyeInsideVolumeIsAnError) {
  Camera cam = faceCamera(32, 8);
  cam.eye = {16, 16, 16};
  try {
    ercube::computeGeometry(cam, {32, 32, 32}, "scene.toml");
    ADD_FAILURE() << "expected ercube::Error";
  } catch (const ercube::Error& e) {
    EXPECT_NE(std::string(e.what()).find("camera.eye"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("scene.toml"), std::string::npos) << e.what();
  }
  cam.eye = {16, 16, -0.1};  // closer than 0.25 voxel to the face
  EXPECT_THROW(ercube::computeGeometry(cam, {32, 32, 32}, "s"), ercube::Error);
}

TEST(Geometry, PredictedSamplesClosedForms) {
  // Eq. 11 and Eq. 10 per slice, directly.
  const int n = 16;
  const double e = 4;
  const auto under = ercube::predictedSamplesPerSlice(Method::Under, e, n);
  const auto over = ercube::predictedSamplesPerSlice(Method::Over, e, n);
  const auto er = ercube::predictedSamplesPerSlice(Method::Er, e, n);
  for (int s = 0; s < n; ++s) {
    EXPECT_NEAR(under[s], std::pow(n * e / (e + s), 2), 1e-9);
    EXPECT_NEAR(over[s], std::pow((n * n + n * e) / (e + s), 2), 1e-9);
    EXPECT_GE(er[s], double(n) * n - 1e-9);  // Eq. 14
    EXPECT_LE(er[s], 4.0 * n * n + 1e-9);    // Eq. 13
  }
  EXPECT_NEAR(er[0], 4.0 * n * n, 1e-9);  // region 0's front: two rays per voxel
  EXPECT_NEAR(er[4], 4.0 * n * n, 1e-9);  // region 1's front (depth 8)
  EXPECT_NEAR(er[3], std::pow(n * 8.0 / 7, 2), 1e-9);
}
