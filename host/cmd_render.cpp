// ercube render and ercube info.
#include <cstdio>
#include <iostream>

#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include "host/commands.h"
#include "host/error.h"
#include "host/frame.h"
#include "host/golden.h"
#include "host/image.h"
#include "host/reference.h"
#include "host/report.h"
#include "host/scene.h"
#include "host/volume.h"

namespace ercube {
namespace {

Scene sceneFrom(const SceneArgs& a) {
  auto overrides = a.overrides;
  if (a.method) overrides.push_back("render.method=\"" + *a.method + "\"");
  return loadScene(a.scene, overrides);
}

// Pixels whose reference contribution lies mostly in the front (or rear) half of the volume.
std::vector<bool> halfMask(const ReferenceImage& ref, int slices, bool front) {
  std::vector<bool> mask(ref.mean_depth.size());
  for (size_t i = 0; i < mask.size(); ++i) {
    const double d = ref.mean_depth[i];
    mask[i] = d >= 0 && (front ? d < slices / 2.0 : d >= slices / 2.0);
  }
  return mask;
}

}  // namespace

int runRender(const RenderArgs& args) {
  const Scene scene = sceneFrom(args.scene);
  const Volume volume = loadVolume(scene.volume, scene.datapath.voxel_bits);
  const Method method = scene.render.method;
  const FrameSetup frame = prepareFrame(scene, volume, method);

  std::fprintf(stderr, "ercube render: %s, %dx%dx%d, %s-major, e_z %.3g, %zu regions\n", methodName(method).c_str(),
               volume.size.x, volume.size.y, volume.size.z, axisName(frame.geometry.major_axis).c_str(),
               frame.geometry.e_z, frame.geometry.regions.size());
  const GoldenResult golden = renderGolden(frame, scene.render.threads);
  const OIIO::ImageBuf baseplane = baseplaneImage(golden.baseplane, golden.bits);
  const OIIO::ImageBuf image = finalImage(baseplane, frame.geometry, scene.camera, frame.plan);

  nlohmann::json report = geometryReport(frame.geometry, method, scene.render.base_rate);
  report["command"] = "render";
  report["scene"] = scene.source;
  report["samples_total"] = golden.counts.samples;
  report["samples_per_slice"] = golden.counts.samples_per_slice;
  report["planned_samples_total"] = frame.plan.samples();
  report["seconds"] = golden.counts.seconds;
  report["samples_per_second"] = golden.counts.seconds > 0 ? golden.counts.samples / golden.counts.seconds : 0.0;
  report["baseplane_size"] = {golden.baseplane.width, golden.baseplane.height};
  report["image_size"] = {scene.camera.image.x, scene.camera.image.y};

  std::optional<ReferenceImage> ref;
  if (args.reference) {
    std::fprintf(stderr, "ercube render: reference (%dx%d pixels, %dx%d rays each, step %.3g)...\n",
                 scene.camera.image.x, scene.camera.image.y, scene.reference.supersample,
                 scene.reference.supersample, scene.reference.step);
    ref = renderReference(frame, scene.camera, scene.reference, scene.render.threads);
    const int n = frame.geometry.slices();
    report["error"] = errorReport(compareImages(image, ref->image), compareImages(image, ref->image, halfMask(*ref, n, true)),
                                  compareImages(image, ref->image, halfMask(*ref, n, false)));
    report["reference"] = {{"seconds", ref->seconds}, {"samples", ref->samples},
                           {"supersample", scene.reference.supersample}, {"step", scene.reference.step}};
  }

  // Everything is computed; only now touch the output folder.
  std::filesystem::create_directories(args.out);
  writeImage(image, args.out / "image.png");
  writeImage(baseplane, args.out / "baseplane.png");
  writeTextFile(toToml(scene), args.out / "scene.toml");
  if (ref) {
    writeImage(ref->image, args.out / "reference.png");
    report["error"]["difference_range"] = writeDifferenceImage(image, ref->image, args.out / "difference.png");
  }
  writeTextFile(report.dump(2) + "\n", args.out / "report.json");

  std::printf("%s: %lld samples in %.3f s (%.1f M samples/s)", methodName(method).c_str(),
              static_cast<long long>(golden.counts.samples), golden.counts.seconds,
              report["samples_per_second"].get<double>() / 1e6);
  if (ref)
    std::printf(", rmse %.2f, psnr %.1f dB, max %.0f against the reference", report["error"]["rmse"].get<double>(),
                report["error"]["psnr_db"].get<double>(), report["error"]["max_abs"].get<double>());
  std::printf("\nwrote %s/{image.png, baseplane.png, scene.toml, report.json%s}\n", args.out.string().c_str(),
              ref ? ", reference.png, difference.png" : "");
  return 0;
}

int runInfo(const InfoArgs& args) {
  const Scene scene = sceneFrom(args.scene);
  // Only the volume's size is needed; a file is opened just to read it.
  glm::ivec3 size = scene.volume.size;
  if (!scene.volume.file.empty()) size = loadVolume(scene.volume, scene.datapath.voxel_bits).size;
  const Geometry g = computeGeometry(scene.camera, size, scene.source);
  nlohmann::json j = geometryReport(g, scene.render.method, scene.render.base_rate);
  j["predicted_samples_by_method"] = predictionsByMethod(g, scene.render.base_rate);
  nlohmann::json planned;
  for (Method m : {Method::Under, Method::Over, Method::Er})
    planned[methodName(m)] = planRays(g, scene.camera, m, scene.render.base_rate).samples();
  j["planned_samples_by_method"] = planned;
  if (args.json) {
    std::cout << j.dump() << "\n";
    return 0;
  }
  std::cout << fmt::format("volume       {} x {} x {}\n", size.x, size.y, size.z)
            << fmt::format("major axis   {}{}\n", axisName(g.major_axis), g.frame.flip_s ? " (flipped)" : "")
            << fmt::format("e_z          {}\n", g.e_z) << fmt::format("regions      {}:", g.regions.size());
  for (const Region& r : g.regions) std::cout << fmt::format(" [{}, {}]", r.first_slice, r.last_slice);
  std::cout << "\nsamples      predicted (Eqs. 10-12)   planned\n";
  for (Method m : {Method::Under, Method::Over, Method::Er})
    std::cout << fmt::format("  {:<6}     {:>20.0f}   {:>10}\n", methodName(m), j["predicted_samples_by_method"][methodName(m)].get<double>(),
                             planned[methodName(m)].get<int64_t>());
  return 0;
}

}  // namespace ercube
