#pragma once
// The error bound of docs/numerics.md section 9, evaluated along every ray: shared by
// tests/host/golden/test_golden.cpp (the bound on ordinary scenes) and tests/host/golden/test_hard_cases.cpp
// (the bound on the hard cases of section 9.6).
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <vector>

#include <glm/geometric.hpp>

#include "host/frame/frame.h"
#include "host/frame/geometry.h"
#include "host/golden/golden.h"
#include "host/scene/scene.h"
#include "host/frame/tables.h"
#include "rtl_model/numerics.h"

namespace ercube::test {

// Baseplane as doubles in [0, 1] per channel.
inline std::vector<glm::dvec4> normalised(const GoldenResult& g) {
  std::vector<glm::dvec4> out;
  const double mb = double(num::unormMax(g.bits));
  for (const auto& r : g.baseplane.rays) out.push_back(glm::dvec4(r[0], r[1], r[2], r[3]) / mb);
  return out;
}

// ---------------------------------------------------------------------------------------------
// The error bound of docs/numerics.md, evaluated along every ray.
//
// BoundTracker walks the same plan as renderGolden/renderDouble and, for every sample, derives
// from the exact (double) sample and its neighbourhood a bound on how far the fixed-point sample
// can be from it; it then carries a bound on each ray's error through compositing and merging.
// It also recomputes the exact ray values, which must equal renderDouble's.
struct RayBounds {
  int width = 0, height = 0;
  std::vector<glm::dvec4> exact, bound;
};

class BoundTracker {
 public:
  explicit BoundTracker(const Frame& f)
      : f_(f), view_(*f.volume, f.geometry.frame), dims_(f.geometry.frame.dims),
        vmax_(double(num::unormMax(f.volume->bits))), mc_(double(num::unormMax(f.datapath.color_bits))),
        ma_(double(num::unormMax(f.datapath.alpha_bits))), mb_(double(num::unormMax(f.datapath.buffer_bits))) {
    const int cells = 1 << f.datapath.normal_bits;
    thetaCell_ = std::sqrt(2.0) / (cells - 1);
    const double p = f.phong.params.shininess;
    // Lipschitz constant of |cos t|^p in t: max p cos^(p-1) sin = sqrt(p) (1 - 1/p)^((p-1)/2), p >= 1.
    lipSpec_ = p >= 1 ? std::sqrt(p) * std::pow(1 - 1 / p, (p - 1) / 2) : 1e30;
    for (const auto& t : f.transfer) knots_.push_back(t.density);
  }

  RayBounds run() {
    const auto& levels = f_.plan.levels;
    const int L = int(levels.size());
    const bool f2b = isFrontToBack(f_.plan.method);
    Buf buf(levels[f2b ? 0 : L - 1]);
    if (!f2b) {
      for (int i = L - 1; i >= 0; --i) {
        for (const auto& ss : levels[i].slices) slice(levels[i], ss, buf, false);
        if (i > 0) buf = mergeBuf(buf, levels[i - 1]);
      }
    } else {
      for (int i = 0; i < L; ++i) {
        if (i > 0) buf = splitBuf(buf, levels[i]);
        for (auto it = levels[i].slices.rbegin(); it != levels[i].slices.rend(); ++it) slice(levels[i], *it, buf, true);
      }
      for (int i = L - 1; i > 0; --i) buf = mergeBuf(buf, levels[i - 1]);
    }
    RayBounds r;
    r.width = buf.w;
    r.height = buf.h;
    r.exact = buf.R;
    r.bound = buf.E;
    return r;
  }

  int64_t samples = 0;                    // samples renderDouble takes
  int64_t undetermined_terminations = 0;  // ray-slice steps where the bound cannot decide early termination

 private:
  struct Buf {
    int m_lo, n_lo, w, h;
    std::vector<glm::dvec4> R, E;
    explicit Buf(const Level& l)
        : m_lo(l.m_lo), n_lo(l.n_lo), w(std::max(0, l.width())), h(std::max(0, l.height())),
          R(size_t(w) * h, glm::dvec4(0)), E(size_t(w) * h, glm::dvec4(0)) {}
    int index(int m, int n) const {
      const int x = m - m_lo, y = n - n_lo;
      return x < 0 || y < 0 || x >= w || y >= h ? -1 : y * w + x;
    }
  };
  struct Sample {
    glm::dvec4 c, e;   // exact premultiplied sample and the bound on the fixed sample's error
    double alpha, ea;  // exact opacity and the bound on |a/amax - alpha|
  };

  double density(int x, int y, int s) const { return view_.at(x, y, s); }
  double gradient(int x, int y, int s, int k) const {
    if (x < 0 || y < 0 || x >= dims_.x || y >= dims_.y) return 0;  // the slab's zero ring
    if (k == 0) return view_.at(x + 1, y, s) - view_.at(x - 1, y, s);
    if (k == 1) return view_.at(x, y + 1, s) - view_.at(x, y - 1, s);
    return view_.at(x, y, s + 1) - view_.at(x, y, s - 1);
  }
  template <class G>
  static double bilinear(G g, int iu, int iv, double fu, double fv) {
    const double r0 = g(iu, iv) + (g(iu + 1, iv) - g(iu, iv)) * fu;
    const double r1 = g(iu, iv + 1) + (g(iu + 1, iv + 1) - g(iu, iv + 1)) * fu;
    return r0 + (r1 - r0) * fv;
  }
  // Largest adjacent differences along u and along v over the cells around (iu, iv) that the
  // fixed-point position (within one voxel of the exact one) can fall in.
  template <class G>
  static glm::dvec2 slopes(G g, int iu, int iv) {
    double gu = 0, gv = 0;
    for (int y = iv - 1; y <= iv + 2; ++y)
      for (int x = iu - 1; x <= iu + 1; ++x) gu = std::max(gu, std::abs(g(x + 1, y) - g(x, y)));
    for (int y = iv - 1; y <= iv + 1; ++y)
      for (int x = iu - 1; x <= iu + 2; ++x) gv = std::max(gv, std::abs(g(x, y + 1) - g(x, y)));
    return {gu, gv};
  }
  // Over [lo, hi] (normalised density): largest |TF_k(x) - TF_k(x0)| and largest |TF_k(x)|.
  void tfRange(double lo, double hi, double x0, glm::dvec4& dev, glm::dvec4& mag) const {
    const glm::dvec4 t0 = evalTransfer(f_.transfer, x0);
    dev = glm::dvec4(0);
    mag = glm::abs(t0);
    auto visit = [&](double x) {
      const glm::dvec4 t = evalTransfer(f_.transfer, x);
      dev = glm::max(dev, glm::abs(t - t0));
      mag = glm::max(mag, glm::abs(t));
    };
    visit(lo);
    visit(hi);
    for (double k : knots_)
      if (k > lo && k < hi) visit(k);
  }

  bool sample(const Level& l, const SliceSetup& ss, int m, int n, Sample& out) const {
    const double d = f_.geometry.e_z + ss.slice, rate = f_.plan.rate;
    const double u = f_.geometry.eye_slice.x + (m / rate + l.phase.x) * d / l.lattice_depth;
    const double v = f_.geometry.eye_slice.y + (n / rate + l.phase.y) * d / l.lattice_depth;
    const int iu = std::clamp(int(std::floor(u)), -1, dims_.x - 1), iv = int(std::floor(v));
    const double fu = u - iu, fv = v - iv;
    const int s = ss.slice;
    auto dens = [&](int x, int y) { return density(x, y, s); };
    const double dExact = bilinear(dens, iu, iv, fu, fv);
    // Position error per axis: origin and step rounded to 2^-17 each, then the weight truncated.
    const double wq = std::ldexp(1.0, -f_.datapath.weight_bits), pq = std::ldexp(1.0, -(num::kPositionFracBits + 1));
    const double epu = wq + (1 + std::abs(m)) * pq + 1e-12, epv = wq + (1 + std::abs(n)) * pq + 1e-12;
    const glm::dvec2 gd = slopes(dens, iu, iv);
    const double dd = 1 + gd.x * epu + gd.y * epv;  // density error, codes (1 = the lerp roundings)
    glm::dvec4 dev, mag;
    const double x0 = dExact / vmax_;
    tfRange((dExact - dd) / vmax_, (dExact + dd) / vmax_, x0, dev, mag);
    if (mag.a == 0) return false;  // the LUT alpha is exactly 0 and the exact alpha too
    const glm::dvec4 rgba = evalTransfer(f_.transfer, x0);
    glm::dvec4 e;  // classification error per channel: interpolation error + LUT rounding
    for (int k = 0; k < 4; ++k) e[k] = dev[k] + (mag[k] == 0 ? 0 : 0.5 / (k < 3 ? mc_ : ma_));
    // Shading.
    glm::dvec3 g, dg;
    for (int k = 0; k < 3; ++k) {
      auto gk = [&](int x, int y) { return gradient(x, y, s, k); };
      g[k] = bilinear(gk, iu, iv, fu, fv);
      const glm::dvec2 sl = slopes(gk, iu, iv);
      dg[k] = 1 + sl.x * epu + sl.y * epv;
    }
    const double len = glm::length(g), dlen = glm::length(dg);
    const glm::dvec2 shade = len > 1e-9 ? f_.phong.factors(g / len) : f_.phong.ambientOnly();
    const double kd = f_.phong.params.diffuse, ks = f_.phong.params.specular;
    double eD = kd, eS = ks;  // the whole range when the direction is not determined
    if (len > 1e-9 && dlen < len) {
      const double theta = std::asin(dlen / len) + thetaCell_;
      eD = std::min(kd, kd * theta);
      eS = std::min(ks, ks * lipSpec_ * theta);
    }
    eD += 0.5 / mc_;
    eS += 0.5 / mc_;
    const glm::dvec3 lit = glm::min(glm::dvec3(rgba) * shade.x + shade.y, 1.0);
    const double alpha = rgba.a, ea = e[3];
    out.alpha = alpha;
    out.ea = ea;
    out.c = glm::dvec4(lit * alpha, alpha);
    for (int k = 0; k < 3; ++k) {
      const double elit = std::min(1.0, e[k] * (shade.x + eD) + rgba[k] * eD + eS + 0.5 / mc_);
      out.e[k] = std::min(1.0, alpha + ea) * elit + lit[k] * ea + 0.5 / mb_;
    }
    out.e[3] = ea + 0.5 / mb_;
    return true;
  }

  void slice(const Level& l, const SliceSetup& ss, Buf& buf, bool f2b) {
    if (ss.samples() == 0) return;
    const double half = 0.5 / mb_;
    // Early ray termination (er-f2b, section 9.6): renderDouble stops a ray at R_a >= et, the
    // golden model at a fixed opacity >= opaqueCode / B, and the fixed opacity lies within E_a of
    // R_a. When the bound cannot tell whether both renderers stop or both go on, the one that
    // composites adds at most its remaining transparency, 1 - R_a + E_a, in this step.
    const double et = f2b ? f_.early_termination : 0;
    const double opaque = et > 0 ? double(std::llround(et * mb_)) / mb_ : 0;
    for (int n = ss.n_lo; n <= ss.n_hi; ++n)
      for (int m = ss.m_lo; m <= ss.m_hi; ++m) {
        const int i = buf.index(m, n);
        glm::dvec4& R = buf.R[i];
        glm::dvec4& E = buf.E[i];
        bool exactStops = false, undetermined = false;
        if (et > 0) {
          exactStops = R.a >= et;
          const bool fixedStops = R.a - E.a >= opaque, fixedGoes = R.a + E.a < opaque;
          undetermined = exactStops ? !fixedStops : !fixedGoes;
          if (undetermined) ++undetermined_terminations;
        }
        const double extra = undetermined ? 1 - R.a + E.a : 0;
        if (exactStops) {
          if (undetermined) E = glm::min(E + extra, 1.0);
          continue;  // renderDouble skips the ray and does not count the sample
        }
        ++samples;
        Sample s;
        if (!sample(l, ss, m, n, s)) continue;  // transparent in both: neither changes
        const glm::dvec4 before = E;
        if (!f2b) {
          const double keep = std::min(1.0, 1 - s.alpha + s.ea);
          for (int k = 0; k < 4; ++k) E[k] = std::min(1.0, keep * E[k] + R[k] * s.ea + s.e[k] + half);
          if (s.alpha > 0) R = s.c + R * (1 - s.alpha);
        } else {
          const double T = 1 - R.a;
          for (int k = 0; k < 3; ++k) E[k] = std::min(1.0, E[k] + (T + E[3]) * s.e[k] + s.c[k] * E[3] + half);
          E[3] = std::min(1.0, std::min(1.0, 1 - s.alpha + s.e[3]) * E[3] + T * s.e[3] + half);
          if (s.alpha > 0) R += s.c * (1 - R.a);
        }
        if (undetermined) E = glm::min(glm::max(E, before + extra), 1.0);
      }
  }

  Buf mergeBuf(const Buf& c, const Level& parent) const {
    Buf p(parent);
    for (int n = parent.n_lo; n <= parent.n_hi; ++n)
      for (int m = parent.m_lo; m <= parent.m_hi; ++m) {
        glm::dvec4 sum(0), esum(0);
        for (int b = -1; b <= 1; ++b)
          for (int a = -1; a <= 1; ++a) {
            const int i = c.index(2 * m + a, 2 * n + b);
            const int w = num::kBartlettTap[a + 1] * num::kBartlettTap[b + 1];
            sum += double(w) * (i < 0 ? glm::dvec4(0) : c.R[i]);
            if (i >= 0) esum += double(w) * c.E[i];
          }
        const int j = p.index(m, n);
        p.R[j] = sum / 16.0;
        p.E[j] = glm::min(esum / 16.0 + 0.5 / mb_, 1.0);
      }
    return p;
  }

  Buf splitBuf(const Buf& par, const Level& child) const {
    Buf c(child);
    auto R = [&](int m, int n) {
      const int i = par.index(m, n);
      return i < 0 ? glm::dvec4(0) : par.R[i];
    };
    auto E = [&](int m, int n) {
      const int i = par.index(m, n);
      return i < 0 ? glm::dvec4(0) : par.E[i];
    };
    const double half = 0.5 / mb_;
    for (int n = child.n_lo; n <= child.n_hi; ++n)
      for (int m = child.m_lo; m <= child.m_hi; ++m) {
        const int pm = int(num::floorDiv(m, 2)), pn = int(num::floorDiv(n, 2));
        const bool oddM = m - 2 * pm, oddN = n - 2 * pn;
        const int j = c.index(m, n);
        if (!oddM && !oddN) {
          c.R[j] = R(pm, pn);
          c.E[j] = E(pm, pn);
        } else if (oddM != oddN) {
          const int qm = pm + (oddM ? 1 : 0), qn = pn + (oddN ? 1 : 0);
          c.R[j] = (R(pm, pn) + R(qm, qn)) * 0.5;
          c.E[j] = glm::min((E(pm, pn) + E(qm, qn)) * 0.5 + half, 1.0);
        } else {
          c.R[j] = (R(pm, pn) + R(pm + 1, pn) + R(pm, pn + 1) + R(pm + 1, pn + 1)) * 0.25;
          c.E[j] = glm::min((E(pm, pn) + E(pm + 1, pn) + E(pm, pn + 1) + E(pm + 1, pn + 1)) * 0.25 + half, 1.0);
        }
      }
    return c;
  }

  const Frame& f_;
  SliceView view_;
  glm::ivec3 dims_;
  double vmax_, mc_, ma_, mb_;
  double thetaCell_ = 0, lipSpec_ = 0;
  std::vector<double> knots_;
};

struct Comparison {
  double maxErr = 0, rmsErr = 0, maxBound = 0, rmsBound = 0, worstRatio = 0;  // ratio: max err / bound
  int64_t exceed = 0;  // channel values whose error exceeds their bound
};

// Golden (codes / (2^buffer_bits - 1)) against `other`, with the per-ray bounds.
inline Comparison compare(const std::vector<glm::dvec4>& golden, const std::vector<glm::dvec4>& other,
                          const RayBounds& b) {
  Comparison c;
  EXPECT_EQ(golden.size(), other.size());
  EXPECT_EQ(golden.size(), b.bound.size());
  double se = 0, sb = 0;
  for (size_t i = 0; i < std::min(golden.size(), other.size()); ++i)
    for (int k = 0; k < 4; ++k) {
      const double e = std::abs(golden[i][k] - other[i][k]), bd = b.bound[i][k];
      c.maxErr = std::max(c.maxErr, e);
      c.maxBound = std::max(c.maxBound, bd);
      se += e * e;
      sb += bd * bd;
      if (e > bd) ++c.exceed;
      if (bd > 0)
        c.worstRatio = std::max(c.worstRatio, e / bd);
      else if (e > 0)
        c.worstRatio = 1e30;
    }
  const double count = 4.0 * std::max<size_t>(1, golden.size());
  c.rmsErr = std::sqrt(se / count);
  c.rmsBound = std::sqrt(sb / count);
  return c;
}

}  // namespace ercube::test
