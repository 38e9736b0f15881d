#pragma once
// Shared helpers of the rtl_model tests: small scenes (downscaled Fig 6 and Fig 7 of the paper),
// the six axis-aligned views, the methods, and a run through the library entry point.
#include <cmath>
#include <string>
#include <vector>

#include <fmt/format.h>

#include "host/driver/run.h"
#include "host/scene/scene.h"

namespace ercube::rtltest {

// A scene as -p overrides of the embedded default scene. `ez` is the eye's distance to the
// volume face it looks at, in voxels.
struct SceneSpec {
  std::string name;
  std::vector<std::string> volume;  // [volume] overrides
  int size;
  double ez;
  double fov;
};

// Fig 6 (the antialiasing checker) near and far, Fig 7 (checker cube 3 and the neuron).
inline std::vector<SceneSpec> scenes(int size = 24) {
  return {
      {"fig6near", {"volume.generator=\"checker\"", "volume.cube=4"}, size, size / 4.0, 127},
      {"fig6far", {"volume.generator=\"checker\"", "volume.cube=5"}, size, size / 2.0, 90},
      {"fig7checker", {"volume.generator=\"checker\"", "volume.cube=3"}, size, size / 4.0, 100},
      {"fig7neuron", {"volume.generator=\"neuron\"", "volume.seed=1"}, size, size / 4.0, 100},
  };
}

// The eye on one of the six sides of the volume (0: -x, 1: +x, 2: -y, 3: +y, 4: -z, 5: +z),
// looking at the centre.
inline const char* viewName(int view) {
  static const char* names[] = {"mx", "px", "my", "py", "mz", "pz"};
  return names[view];
}

inline std::vector<std::string> viewOverrides(const SceneSpec& s, int view) {
  const double c = (s.size - 1) / 2.0;
  double eye[3] = {c, c, c};
  const int axis = view / 2;
  eye[axis] = view % 2 == 0 ? -s.ez : s.size - 1 + s.ez;
  const char* up = axis == 1 ? "[0.0,0.0,1.0]" : "[0.0,1.0,0.0]";
  return {fmt::format("camera.eye=[{},{},{}]", eye[0], eye[1], eye[2]),
          fmt::format("camera.look_at=[{},{},{}]", c, c, c), fmt::format("camera.up={}", up)};
}

// Methods: the four, plus er-f2b with early ray termination.
inline const std::vector<std::string>& methods() {
  static const std::vector<std::string> m = {"under", "over", "er", "er-f2b", "er-f2b-et"};
  return m;
}

inline std::vector<std::string> methodOverrides(const std::string& m) {
  if (m == "er-f2b-et") return {"render.method=\"er-f2b\"", "render.early_termination=0.9"};
  return {"render.method=\"" + m + "\""};
}

inline Scene makeScene(const SceneSpec& s, int view, const std::string& method, int pes,
                       std::vector<std::string> extra = {}, int image = 32) {
  std::vector<std::string> o = s.volume;
  o.push_back(fmt::format("volume.size=[{0},{0},{0}]", s.size));
  for (auto& v : viewOverrides(s, view)) o.push_back(v);
  o.push_back(fmt::format("camera.fov_deg={}", s.fov));
  o.push_back(fmt::format("camera.image=[{0},{0}]", image));
  o.push_back("render.threads=1");
  for (auto& v : methodOverrides(method)) o.push_back(v);
  o.push_back(fmt::format("arch.pes={}", pes));
  for (auto& v : extra) o.push_back(v);
  return loadScene("", o);
}

}  // namespace ercube::rtltest
