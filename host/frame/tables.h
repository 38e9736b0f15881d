#pragma once
// The look-up tables the host loads into the datapath: classification (density -> RGBA, from the
// scene's piecewise-linear transfer function) and Phong shading (gradient direction -> diffuse
// and specular factors, for this frame's light and view). The exact functions they tabulate are
// here too, for the double-precision renderers.
#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include <glm/vec2.hpp>
#include <glm/vec3.hpp>
#include <glm/vec4.hpp>

#include "host/frame/geometry.h"
#include "host/frame/view.h"
#include "rtl_model/numerics.h"

namespace ercube {

// The transfer function at normalised density x (linear between control points, clamped).
glm::dvec4 evalTransfer(const std::vector<TransferPoint>& tf, double x);

// Phong factors (ambient + diffuse |N.L|, specular |N.H|^n), two-sided, for a unit normal.
struct PhongModel {
  glm::dvec3 light{0, 0, -1};  // unit, slice coordinates
  glm::dvec3 half{0, 0, -1};   // unit, slice coordinates
  Light params;
  glm::dvec2 factors(glm::dvec3 unit_normal) const;  // (ambient + diffuse, specular)
  glm::dvec2 ambientOnly() const { return {params.ambient, 0}; }
};
PhongModel phongModel(const Light& light, const Camera& camera, const Geometry& g);

struct ClassificationLut {
  std::vector<std::array<uint16_t, 4>> rgba;  // [2^voxel_bits]: r, g, b in color_bits, a in alpha_bits
};
ClassificationLut buildClassificationLut(const std::vector<TransferPoint>& tf, const num::Datapath& dp);

// What rounding the transfer function into the LUT loses, over the density entries whose
// opacity is not zero in the transfer function: the fraction whose opacity rounds to zero (the
// sample vanishes), whose colour rounds to zero while the function's is not (it turns black),
// and whose values clamp at a format's maximum; and the widths that would keep every opacity
// and colour above zero (at most 16).
struct LutLoss {
  int64_t visible_entries = 0;  // entries with a non-zero opacity in the transfer function
  double lost_opacity_fraction = 0;
  double lost_colour_fraction = 0;
  double saturated_fraction = 0;
  int alpha_bits_needed = 0;  // the smallest alpha_bits that keeps every opacity
  int color_bits_needed = 0;
};
LutLoss classificationLoss(const std::vector<TransferPoint>& tf, const num::Datapath& dp);
// One warning line for lost opacities and one for clamped values (none when nothing is lost),
// naming the key to change.
std::vector<std::string> lutWarnings(const LutLoss& loss, const num::Datapath& dp, const std::string& source);

// Pre-integrated classification (Engel, Kraus and Ertl 2001): the colour and opacity of a ray
// segment one slice long (the unit of the transfer function's opacity, docs/numerics.md) along
// which the density runs linearly from `front` (nearer the eye) to `back`, for every pair of the
// 2^preint_bits density indices. exact[front * size + back] is (premultiplied unlit r, g, b,
// opacity) in 0..1, the integral of the extinction tau = -ln(1 - a) and the colour along the
// segment with its self-attenuation; rgba holds the colour divided by the opacity (the segment's
// mean colour, as the classification LUT's colour is not premultiplied either) in color_bits and
// the opacity in alpha_bits. A segment of one density is exactly that density's
// post-classification entry: opacity a, colour rgb a (rgba: rgb, a).
struct PreintegratedLut {
  int bits = 0;
  int size = 0;                               // 2^bits
  std::vector<glm::dvec4> exact;              // [size * size]
  std::vector<std::array<uint16_t, 4>> rgba;  // [size * size]
  // The exact entry at continuous indices (0 .. size - 1), bilinear between entries: the
  // double-precision model's lookup.
  glm::dvec4 at(double front, double back) const;
};
// The segment integral, the one integrator of the LUT and of the reference's segments. The
// density axis is cut into pieces at the transfer function's control points and at every
// 1/kPieces, each with the extinction and colour at its midpoint; a segment from `front` to `back`
// (normalised densities) crosses the pieces between them, each for the share of its `length`
// (slices) that its density span takes, front to back.
class SegmentIntegrator {
 public:
  static constexpr int kPieces = 1024;
  explicit SegmentIntegrator(const std::vector<TransferPoint>& tf);
  // (premultiplied unlit r, g, b, opacity) of the segment.
  glm::dvec4 integrate(double front, double back, double length) const;

 private:
  struct Piece {
    double lo, hi;  // density span
    double tau;     // extinction per slice, -ln(1 - a)
    glm::dvec3 rgb;
  };
  glm::dvec4 constant(double density, double length) const;
  std::vector<TransferPoint> tf_;
  std::vector<Piece> pieces_;  // in density order, covering 0..1
};
PreintegratedLut buildPreintegratedLut(const std::vector<TransferPoint>& tf, const num::Datapath& dp);

struct ShadingLut {
  std::vector<std::array<uint16_t, 2>> entries;  // [shadingLutSize]: diffuse, specular in color_bits
};
// The unit normal a shading-LUT cell stands for (cell 0 has none and returns 0).
glm::dvec3 shadingCellNormal(int index, int normal_bits);
ShadingLut buildShadingLut(const PhongModel& phong, const num::Datapath& dp);

}  // namespace ercube
