#pragma once
// What a frame looks at and how it is rendered, without the scene file around it: the method, the
// camera, the transfer function's points and the light. The frame plan and the golden model take
// these (host/frame/frame.h); the scene (host/scene/scene.h) reads them from TOML.
#include <string>

#include <glm/vec2.hpp>
#include <glm/vec3.hpp>
#include <glm/vec4.hpp>

namespace ercube {

// Novins and ErBox are baselines of the golden model only (docs/paper-reproduction.md): novins is
// image-order adaptive splitting (host/baselines/novins.h), er-box ER with a 2x2 box merge; the array refuses both.
// ErImage and ErImageFrontToBack are ER at the image's resolution (host/frame/geometry.h): rays at least
// one per pixel in front of the depth where a pixel covers a voxel, the paper's regions behind it.
// OverBartlett is §3.1's comparator, also golden-only: every slice sampled on ER's rear lattice,
// then one Bartlett filter as wide as ER's cascade of merges (2^k for k merges).
enum class Method { Under, Over, Er, ErFrontToBack, Novins, ErBox, ErImage, ErImageFrontToBack, OverBartlett };
std::string methodName(Method m);
// The golden model's baselines, which the array does not implement (novins, er-box, over-bartlett).
bool goldenOnly(Method m);
// Front to back: rays split between levels and may terminate early (er-f2b, er-image-f2b).
bool isFrontToBack(Method m);
// The methods whose lattices follow the image as well as the voxels, and may so have the eye
// inside the volume (every other slice-order method needs it outside).
bool followsImage(Method m);

struct TransferPoint {
  double density;   // normalised density, 0..1
  glm::dvec4 rgba;  // colour and opacity, each 0..1
};

struct Camera {
  glm::dvec3 eye{0, 0, -64};
  glm::dvec3 look_at{0, 0, 0};
  glm::dvec3 up{0, 1, 0};
  double fov_deg = 90;         // full vertical field of view
  glm::ivec2 image{256, 256};  // final image width, height in pixels
  // Slices nearer to the eye than this, along the major axis, are clipped (voxels). Only matters
  // when the eye is that close to (or inside) the volume.
  double near = 1;
};

struct Light {
  glm::dvec3 direction{0.3, 0.5, -1};  // toward the light, world coordinates
  double ambient = 0.25;
  double diffuse = 0.65;
  double specular = 0.35;
  double shininess = 24;
};

}  // namespace ercube
