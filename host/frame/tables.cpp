#include "host/frame/tables.h"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <thread>

#include <glm/geometric.hpp>

namespace ercube {

glm::dvec4 evalTransfer(const std::vector<TransferPoint>& tf, double x) {
  if (x <= tf.front().density) return tf.front().rgba;
  for (size_t i = 1; i < tf.size(); ++i) {
    if (x <= tf[i].density) {
      const double span = tf[i].density - tf[i - 1].density;
      const double t = span > 0 ? (x - tf[i - 1].density) / span : 1;
      return glm::mix(tf[i - 1].rgba, tf[i].rgba, t);
    }
  }
  return tf.back().rgba;
}

glm::dvec2 PhongModel::factors(glm::dvec3 n) const {
  const double diffuse = params.ambient + params.diffuse * std::abs(glm::dot(n, light));
  const double specular = params.specular * std::pow(std::abs(glm::dot(n, half)), params.shininess);
  return {std::min(diffuse, 1.0), std::min(specular, 1.0)};
}

PhongModel phongModel(const Light& light, const Camera& camera, const Geometry& g) {
  PhongModel p;
  p.params = light;
  p.light = glm::normalize(g.frame.dirToSlice(light.direction));
  const glm::dvec3 toEye = -glm::normalize(g.frame.dirToSlice(camera.look_at - camera.eye));
  p.half = glm::normalize(p.light + toEye);
  return p;
}

ClassificationLut buildClassificationLut(const std::vector<TransferPoint>& tf, const num::Datapath& dp) {
  const int64_t vmax = num::unormMax(dp.voxel_bits), cmax = num::unormMax(dp.color_bits),
                amax = num::unormMax(dp.alpha_bits);
  ClassificationLut lut;
  lut.rgba.resize(vmax + 1);
  for (int64_t i = 0; i <= vmax; ++i) {
    const glm::dvec4 c = evalTransfer(tf, double(i) / vmax);
    for (int k = 0; k < 3; ++k) lut.rgba[i][k] = static_cast<uint16_t>(std::lround(c[k] * cmax));
    lut.rgba[i][3] = static_cast<uint16_t>(std::lround(c[3] * amax));
  }
  return lut;
}

LutLoss classificationLoss(const std::vector<TransferPoint>& tf, const num::Datapath& dp) {
  const int64_t vmax = num::unormMax(dp.voxel_bits), cmax = num::unormMax(dp.color_bits),
                amax = num::unormMax(dp.alpha_bits);
  LutLoss loss;
  int64_t lostA = 0, lostC = 0, saturated = 0;
  double smallestA = 1, smallestC = 1;  // the smallest non-zero opacity and colour component
  for (int64_t i = 0; i <= vmax; ++i) {
    const glm::dvec4 c = evalTransfer(tf, double(i) / vmax);
    if (c[3] <= 0) continue;
    ++loss.visible_entries;
    lostA += std::lround(c[3] * amax) == 0;
    smallestA = std::min(smallestA, c[3]);
    bool colourLost = false, clamped = c[3] > 1;
    for (int k = 0; k < 3; ++k) {
      if (c[k] > 0) {
        colourLost |= std::lround(c[k] * cmax) == 0;
        smallestC = std::min(smallestC, c[k]);
      }
      clamped |= c[k] > 1;
    }
    lostC += colourLost;
    saturated += clamped;
  }
  if (loss.visible_entries == 0) return loss;
  const double n = double(loss.visible_entries);
  loss.lost_opacity_fraction = double(lostA) / n;
  loss.lost_colour_fraction = double(lostC) / n;
  loss.saturated_fraction = double(saturated) / n;
  // round(x (2^b - 1)) >= 1 exactly when x (2^b - 1) >= 1/2.
  auto bitsFor = [](double smallest) {
    for (int b = 1; b <= 16; ++b)
      if (smallest * double(num::unormMax(b)) >= 0.5) return b;
    return 17;  // more than any datapath width
  };
  loss.alpha_bits_needed = bitsFor(smallestA);
  loss.color_bits_needed = bitsFor(smallestC);
  return loss;
}

std::vector<std::string> lutWarnings(const LutLoss& loss, const num::Datapath& dp, const std::string& source) {
  std::vector<std::string> w;
  auto keeps = [](int bits, const char* key) {
    return bits <= 16 ? fmt::format("datapath.{} = {} keeps them", key, bits)
                      : fmt::format("no datapath.{} up to 16 keeps them", key);
  };
  if (loss.lost_opacity_fraction > 0)
    w.push_back(fmt::format(
        "{}: datapath.alpha_bits = {} rounds the opacity of {:.1f} % of the visible density entries to "
        "zero: those samples vanish; {}",
        source, dp.alpha_bits, 100 * loss.lost_opacity_fraction, keeps(loss.alpha_bits_needed, "alpha_bits")));
  // A colour component that rounds to zero under a visible opacity is reported (lut_lost_colour_
  // fraction) but not warned about: the ramps of ordinary transfer functions start at zero, and
  // the sample still shows, only a shade darker.
  if (loss.saturated_fraction > 0)
    w.push_back(
        fmt::format("{}: the transfer function exceeds 1 on {:.1f} % of the visible density entries; the LUT clamps "
                    "them",
                    source, 100 * loss.saturated_fraction));
  return w;
}

namespace {

// Opacity 1 has no finite extinction; this one leaves 1e-9 of the light through a slice.
constexpr double kMaxOpacity = 1 - 1e-9;

double extinction(double opacity) { return -std::log1p(-std::min(opacity, kMaxOpacity)); }

}  // namespace

SegmentIntegrator::SegmentIntegrator(const std::vector<TransferPoint>& tf) : tf_(tf) {
  std::vector<double> cuts;
  for (int k = 0; k <= kPieces; ++k) cuts.push_back(double(k) / kPieces);
  for (const TransferPoint& p : tf) cuts.push_back(p.density);
  std::sort(cuts.begin(), cuts.end());
  cuts.erase(std::unique(cuts.begin(), cuts.end()), cuts.end());
  for (size_t i = 0; i + 1 < cuts.size(); ++i) {
    const glm::dvec4 c = evalTransfer(tf, 0.5 * (cuts[i] + cuts[i + 1]));
    pieces_.push_back({cuts[i], cuts[i + 1], extinction(c.a), glm::min(glm::dvec3(c), 1.0)});
  }
}

glm::dvec4 SegmentIntegrator::constant(double density, double length) const {
  const glm::dvec4 c = evalTransfer(tf_, density);
  const double a = 1 - std::exp(-extinction(c.a) * length);
  return {glm::min(glm::dvec3(c), 1.0) * a, a};
}

glm::dvec4 SegmentIntegrator::integrate(double front, double back, double length) const {
  const double span = std::abs(back - front);
  if (span < 1e-12) return constant(front, length);
  const double lo = std::min(front, back), hi = std::max(front, back);
  // The pieces the segment crosses, in the order it crosses them (front to back).
  auto first = std::upper_bound(pieces_.begin(), pieces_.end(), lo, [](double x, const Piece& p) { return x < p.hi; });
  auto last = std::upper_bound(first, pieces_.end(), hi, [](double x, const Piece& p) { return x <= p.lo; });
  glm::dvec3 colour(0);
  double transparency = 1;
  auto cross = [&](const Piece& p) {
    if (p.tau == 0) return;
    const double share = (std::min(p.hi, hi) - std::max(p.lo, lo)) / span;
    const double a = 1 - std::exp(-p.tau * share * length);
    colour += transparency * a * p.rgb;
    transparency *= 1 - a;
  };
  if (back >= front)
    for (auto it = first; it != last; ++it) cross(*it);
  else
    for (auto it = last; it != first;) cross(*--it);
  return {colour, 1 - transparency};
}

glm::dvec4 PreintegratedLut::at(double front, double back) const {
  auto corner = [&](int f, int b) { return exact[size_t(f) * size + size_t(b)]; };
  const double fc = std::clamp(front, 0.0, double(size - 1)), bc = std::clamp(back, 0.0, double(size - 1));
  const int f0 = std::min(int(fc), size - 2), b0 = std::min(int(bc), size - 2);
  const double tf = fc - f0, tb = bc - b0;
  return glm::mix(glm::mix(corner(f0, b0), corner(f0, b0 + 1), tb),
                  glm::mix(corner(f0 + 1, b0), corner(f0 + 1, b0 + 1), tb), tf);
}

PreintegratedLut buildPreintegratedLut(const std::vector<TransferPoint>& tf, const num::Datapath& dp) {
  PreintegratedLut lut;
  lut.bits = dp.preint_bits;
  lut.size = 1 << dp.preint_bits;
  const size_t entries = size_t(lut.size) * size_t(lut.size);
  lut.exact.resize(entries);
  lut.rgba.resize(entries);
  const SegmentIntegrator integrator(tf);
  const int64_t cmax = num::unormMax(dp.color_bits), amax = num::unormMax(dp.alpha_bits);
  const double imax = double(lut.size - 1);
  // Rows of front indices on every core: the table is the same whatever the split.
  const int threads = int(std::clamp(std::thread::hardware_concurrency(), 1u, 8u));
  std::vector<std::thread> team;
  for (int k = 0; k < threads; ++k)
    team.emplace_back([&, k] {
      for (int f = k; f < lut.size; f += threads)
        for (int b = 0; b < lut.size; ++b) {
          const size_t i = size_t(f) * lut.size + size_t(b);
          const glm::dvec4 e = integrator.integrate(f / imax, b / imax, 1.0);
          lut.exact[i] = e;
          // The colour is stored divided by the opacity, as post-classification's is: a faint
          // segment's premultiplied colour would keep a code or two of colour precision.
          for (int c = 0; c < 3; ++c)
            lut.rgba[i][c] = e.a > 0 ? static_cast<uint16_t>(std::lround(std::min(1.0, e[c] / e.a) * cmax)) : 0;
          lut.rgba[i][3] = static_cast<uint16_t>(std::lround(e[3] * amax));
        }
    });
  for (auto& t : team) t.join();
  return lut;
}

glm::dvec3 shadingCellNormal(int index, int normal_bits) {
  if (index == 0) return glm::dvec3(0);
  const int cells = 1 << normal_bits;
  const int rest = index - 1;
  const int face = rest / (cells * cells), ia = (rest / cells) % cells, ib = rest % cells;
  const int axis = face / 2;
  glm::dvec3 g;
  g[axis] = (face % 2) ? -1.0 : 1.0;
  g[(axis + 1) % 3] = -1 + 2.0 * ia / (cells - 1);
  g[(axis + 2) % 3] = -1 + 2.0 * ib / (cells - 1);
  return glm::normalize(g);
}

ShadingLut buildShadingLut(const PhongModel& phong, const num::Datapath& dp) {
  const int64_t cmax = num::unormMax(dp.color_bits);
  ShadingLut lut;
  lut.entries.resize(num::shadingLutSize(dp.normal_bits));
  for (size_t i = 0; i < lut.entries.size(); ++i) {
    const glm::dvec2 f = i == 0 ? phong.ambientOnly() : phong.factors(shadingCellNormal(int(i), dp.normal_bits));
    lut.entries[i] = {static_cast<uint16_t>(std::lround(f.x * cmax)), static_cast<uint16_t>(std::lround(f.y * cmax))};
  }
  return lut;
}

}  // namespace ercube
