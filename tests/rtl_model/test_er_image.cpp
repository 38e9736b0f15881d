// The array on ER at the image's resolution (er-image, er-image-f2b), bit for bit against the
// golden model: magnified views, where the front level runs at the image's density, on several P,
// and the eye inside the volume looking along each axis both ways, along a diagonal and from a voxel.
#include <string>
#include <vector>

#include <fmt/format.h>
#include <gtest/gtest.h>

#include "host/driver/run.h"
#include "host/scene/scene.h"

namespace ercube {
namespace {

void expectBitExact(const std::vector<std::string>& overrides, const std::string& what) {
  SCOPED_TRACE(what);
  const Scene scene = loadScene("", overrides);
  const auto s = simulateScene(scene, SimOptions{});
  EXPECT_TRUE(s->bit_exact) << s->first_difference;
  EXPECT_EQ(s->differing_rays, 0);
  const auto& r = s->report;
  const int64_t notIssued =
      r.contains("early_termination") ? r["early_termination"]["array_samples_not_issued"].get<int64_t>() : 0;
  EXPECT_EQ(r["samples"].get<int64_t>() + notIssued, r["planned_samples_total"].get<int64_t>());
  if (scene.render.early_termination == 0) {
    EXPECT_EQ(r["samples"].get<int64_t>(), r["samples_total"].get<int64_t>());
  }
}

std::vector<std::string> methodKeys(const std::string& m) {
  if (m == "er-image-f2b-et") return {"render.method=\"er-image-f2b\"", "render.early_termination=0.9"};
  return {"render.method=\"" + m + "\""};
}

const char* kMethods[] = {"er-image", "er-image-f2b", "er-image-f2b-et"};

// 20^3 checker and neuron, the eye 3 voxels in front, 100 degrees, a 40^2 image: a pixel covers
// 0.15 voxel at the front, so level 0 runs at the image's density down to d* = 10 and two
// regions follow.
TEST(ErImageArray, MagnifiedViewsBitExact) {
  for (const char* volume : {"volume.generator=\"checker\"", "volume.generator=\"neuron\""})
    for (const char* m : kMethods)
      for (int pes : {1, 3, 7, 16}) {
        std::vector<std::string> o = {volume,
                                      "volume.cube=3",
                                      "volume.size=[20,20,20]",
                                      "camera.eye=[9.5,9.5,-3]",
                                      "camera.look_at=[9.5,9.5,9.5]",
                                      "camera.fov_deg=100",
                                      "camera.image=[40,40]",
                                      "render.threads=1",
                                      fmt::format("arch.pes={}", pes)};
        for (auto& k : methodKeys(m)) o.push_back(k);
        expectBitExact(o, fmt::format("{} {} P={}", volume, m, pes));
      }
}

TEST(ErImageArray, EyeInsideBitExact) {
  const char* transfer =
      "transfer.points=[[0,0,0,0,0],[0.3,0,0,0,0],[0.4,1,0.6,0.3,0.6],[0.5,0.9,0.8,0.5,0.6],[0.6,0,0,0,0],[1,0,0,0,0]]";
  struct Eye {
    const char* name;
    const char* eye;
    const char* look;
    const char* up;
    const char* fov;
  };
  const Eye eyes[] = {
      {"on a voxel", "[9,14,6]", "[9,14,30]", "[0,1,0]", "60"},
      {"centre, diagonal", "[11.5,11.5,11.5]", "[30,30,30]", "[0,1,0]", "30"},
      {"centre, +x", "[11.5,11.5,11.5]", "[30,11.5,11.5]", "[0,1,0]", "60"},
      {"centre, -x", "[11.5,11.5,11.5]", "[0,11.5,11.5]", "[0,1,0]", "60"},
      {"centre, +y", "[11.5,11.5,11.5]", "[11.5,30,11.5]", "[0,0,1]", "60"},
      {"centre, -y", "[11.5,11.5,11.5]", "[11.5,0,11.5]", "[0,0,1]", "60"},
      {"centre, +z", "[11.5,11.5,11.5]", "[11.5,11.5,30]", "[0,1,0]", "60"},
      {"centre, -z", "[11.5,11.5,11.5]", "[11.5,11.5,0]", "[0,1,0]", "60"},
  };
  int view = 0;
  for (const Eye& e : eyes)
    for (const char* m : kMethods) {
      const int pes = 2 + (view++ % 6);  // 2 to 7 PEs across the views
      std::vector<std::string> o = {"volume.generator=\"ramp\"",
                                    "volume.size=[24,24,24]",
                                    fmt::format("camera.eye={}", e.eye),
                                    fmt::format("camera.look_at={}", e.look),
                                    fmt::format("camera.up={}", e.up),
                                    fmt::format("camera.fov_deg={}", e.fov),
                                    "camera.image=[24,24]",
                                    "render.threads=1",
                                    transfer,
                                    fmt::format("arch.pes={}", pes)};
      for (auto& k : methodKeys(m)) o.push_back(k);
      expectBitExact(o, fmt::format("{} {} P={}", e.name, m, pes));
    }
}

}  // namespace
}  // namespace ercube
