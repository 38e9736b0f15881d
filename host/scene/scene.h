#pragma once
// A scene: what to render and how (docs/scene-format.md). A scene is built in three layers, each
// overriding the one before: the embedded defaults, a TOML file, and `-p key=value` overrides.
// The merged table is kept (`resolved`) so every run can write the scene it actually used.
#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

#include <toml++/toml.h>

#include "host/frame/view.h"
#include "host/volume/volume.h"
#include "rtl_model/numerics.h"

namespace ercube {

// Post-classification looks each sample's density up; pre-integrated classification looks up
// the segment between a ray's consecutive samples (docs/numerics.md).
enum class Classification { Post, Preintegrated };

struct RenderSettings {
  Method method = Method::ErImage;  // the paper's ER wherever ER has a ray a pixel (docs/exploration.md)
  Classification classification = Classification::Post;
  double base_rate = 1;          // rays per voxel at region rears (ER), or at the front / rear
  double early_termination = 0;  // front-to-back: stop a ray at this opacity (0 = never)
  bool space_leaping = false;    // skip transparent blocks of arch.leap_block voxels (host/frame/leap.h)
  int threads = 0;               // golden and reference renderers (0 = all cores)
};

// The reference's pixel filter: Box averages the s x s rays inside the pixel; Gaussian weights rays
// on the same s-per-pixel grid with exp(-r^2 / (2 sigma^2)), sigma = 0.5 pixel, over the 2 x 2-pixel
// square centred on the pixel (so each ray also counts for its neighbours), normalised.
enum class ReferenceFilter { Box, Gaussian };

struct ReferenceSettings {
  int supersample = 2;  // rays per pixel along each image axis
  double step = 0.25;   // sample spacing along the major axis, voxels
  ReferenceFilter filter = ReferenceFilter::Box;
  // Points: the transfer function at each sample, over one step. Segments: the density linear
  // between consecutive samples and integrated exactly along each step (SegmentIntegrator), so
  // that features thinner than a step are not missed.
  bool segments = true;
};

// The method named `name` ("er", "er-f2b", ...); throws Error starting with `where` for any other.
Method parseMethod(const std::string& name, const std::string& where);

struct Scene {
  std::string source;  // file name, or "<default>", for messages
  VolumeSpec volume;
  Camera camera;
  RenderSettings render;
  std::vector<TransferPoint> transfer;
  Light light;
  num::Datapath datapath;
  ReferenceSettings reference;
  toml::table arch;      // [arch] as given; rtl_model parameters are read from it by `ercube sim`
  toml::table resolved;  // defaults + file + overrides, exactly what was used
};

// Largest final image (width x height) a scene may ask for: each image of a run is held as
// 4 floats per pixel, several at once with the reference (docs/scene-format.md, "Limits").
inline constexpr int64_t kMaxImagePixels = int64_t{1} << 24;  // 4096 x 4096

// The embedded default scene (TOML text), also the source of every default value.
const char* defaultSceneToml();

// Loads `file` (or only the defaults when empty), applies `overrides` ("a.b=value", the value
// written as in TOML; bare words are taken as strings) and validates everything.
// Throws Error with "<file>: <key>: expected ..., got ..." on any problem.
Scene loadScene(const std::filesystem::path& file, const std::vector<std::string>& overrides);

// The resolved scene as TOML text.
std::string toToml(const Scene& scene);

}  // namespace ercube
