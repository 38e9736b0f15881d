#pragma once
// From a scene to its one Frame (host/frame/frame.h). The geometry and ray plan come first and
// need only the volume's size, so a generated volume's scene is checked before the volume is made;
// the tables follow once the volume (and so its bit width) is known. Nothing is computed twice.
#include <glm/vec3.hpp>

#include "host/frame/frame.h"
#include "host/scene/scene.h"

namespace ercube {

// The part of a frame that depends only on the scene and the volume's size.
struct FramePlan {
  glm::ivec3 volume_size{0};
  Method method = Method::Er;
  Geometry geometry;
  RayPlan plan;
};

// The geometry and ray plan of `scene` for a volume of `size`, refused (Error naming the key to
// change) when the eye is inside the volume or a level's buffer exceeds kMaxLevelRays. Cheap: run
// before a volume is generated, so an absurd scene allocates nothing.
FramePlan planFrame(const Scene& scene, glm::ivec3 size, Method method);
// The same check, when only the refusal matters.
inline void checkFrame(const Scene& scene, glm::ivec3 size, Method method) { (void)planFrame(scene, size, method); }

// The whole frame from a plan made for this volume's size (Error otherwise): datapath, LUTs,
// shading, termination and leaping settings.
Frame prepareFrame(const Scene& scene, const Volume& volume, FramePlan plan);
// planFrame, then the frame.
Frame prepareFrame(const Scene& scene, const Volume& volume, Method method);

}  // namespace ercube
