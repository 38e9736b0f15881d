// ercube render and ercube info.
#include <cstdio>
#include <fstream>
#include <iostream>

#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include "host/cli/commands.h"
#include "host/util/error.h"
#include "host/output/image.h"
#include "host/output/report.h"
#include "host/driver/run.h"
#include "host/driver/program.h"
#include "host/scene/arch.h"
#include "rtl_model/storage.h"

namespace ercube {

Scene sceneFrom(const SceneArgs& a, std::vector<std::string> extra) {
  auto overrides = a.overrides;
  if (a.method) overrides.push_back("render.method=\"" + *a.method + "\"");
  overrides.insert(overrides.end(), extra.begin(), extra.end());
  return loadScene(a.scene, overrides);
}

int runRender(const RenderArgs& args) {
  const Scene scene = sceneFrom(args.scene, {});
  checkOutputFolder(args.out);  // before the work, not after it
  auto r = renderScene(scene, args.reference);
  printWarnings(r->warnings);
  r->report["command"] = "render";
  writeRenderOutputs(*r, args.out);
  auto rep = r->report;
  if (r->reference) {
    // The difference image is scaled for display; its true range is in the written report.
    std::ifstream written(args.out / "report.json");
    rep = nlohmann::json::parse(written);
  }
  std::printf("%s: %lld samples in %.3f s (%.1f M samples/s)", methodName(scene.render.method).c_str(),
              static_cast<long long>(r->golden.counts.samples), r->golden.counts.seconds,
              rep["samples_per_second"].get<double>() / 1e6);
  if (r->frame.leap_block > 0)
    std::printf(", %lld leapt (%lld of %lld blocks of %d^3 transparent)", static_cast<long long>(r->golden.counts.samples_leapt),
                static_cast<long long>(r->golden.leap.transparent_blocks), static_cast<long long>(r->golden.leap.blocks),
                r->golden.leap.block);
  if (r->reference)
    std::printf(", rmse %.2f, psnr %.1f dB, max %.0f against the reference (difference.png spans 0..%.1f of 255)",
                rep["error"]["rmse"].get<double>(), rep["error"]["psnr_db"].get<double>(),
                rep["error"]["max_abs"].get<double>(), rep["error"]["difference_range"].get<double>());
  std::printf("\nwrote %s/{image.png, image.exr, baseplane.png, scene.toml, report.json%s}\n", args.out.string().c_str(),
              r->reference ? ", reference.png, difference.png" : "");
  return 0;
}

int runInfo(const InfoArgs& args) {
  if (args.arch) {
    std::cout << archKeyTable();
    return 0;
  }
  const Scene scene = sceneFrom(args.scene, {});
  // Only the volume's size is needed; a file is opened just to read it.
  glm::ivec3 size = scene.volume.size;
  int voxelBits = scene.datapath.voxel_bits;
  if (!scene.volume.file.empty()) {
    const Volume v = loadVolume(scene.volume, scene.datapath.voxel_bits);
    size = v.size;
    voxelBits = v.bits;
  }
  const FramePlan frame = planFrame(scene, size, scene.render.method);
  const Geometry& g = frame.geometry;
  const RayPlan& plan = frame.plan;
  nlohmann::json j = geometryReport(g, plan);
  j["predicted_samples_by_method"] = predictionsByMethod(g, scene.render.base_rate);
  nlohmann::json planned;
  // The paper's three methods for comparison (not when the eye is inside: they cannot render it).
  std::vector<Method> compared;
  if (!g.eye_inside) compared = {Method::Under, Method::Over, Method::Er};
  for (Method m : compared) planned[methodName(m)] = planRays(g, scene.camera, m, scene.render.base_rate).samples();
  j["planned_samples_by_method"] = planned;
  // Precision the classification LUT loses (the volume's width when a file was read).
  num::Datapath dp = scene.datapath;
  dp.voxel_bits = voxelBits;
  const LutLoss loss = classificationLoss(scene.transfer, dp);
  addLutReport(j, loss);
  const std::vector<std::string> warnings = lutWarnings(loss, dp, scene.source);
  // What the array's memories need for this frame (rtl_model/storage.h), without rendering.
  const Method method = scene.render.method;
  const bool arrayMethod = !goldenOnly(method);
  std::vector<rtl::StorageNeed> needs;
  const rtl::ArchParams arch = archParams(scene);
  if (arrayMethod) {
    Volume shape;  // the size is all the register file needs
    shape.size = size;
    Frame f;
    f.volume = &shape;
    f.geometry = g;
    f.plan = plan;
    f.datapath = scene.datapath;
    const rtl::Program program = arrayProgram(f);
    needs = rtl::storageNeeds(rtl::Control(program, arch.pes), arch.slice_lead);
    nlohmann::json m = nlohmann::json::object();
    for (const auto& n : needs)
      m[n.memory] = {{"entries", n.entries}, {"pe", n.pe}, {"bytes", n.entries * n.entry_bytes}, {"layout", n.layout}};
    j["array_memory_needs"] = m;
    j["array_pes"] = arch.pes;
  }
  // The tables every PE holds, in 16-bit host words as the array loads them (rtl::Array counts
  // 4 a classification or pre-integrated entry, 2 a shading entry).
  const bool preint = scene.render.classification == Classification::Preintegrated;
  const int preintBits = preint ? std::min(dp.preint_bits, voxelBits) : 0;
  const int64_t classEntries = preint ? 0 : int64_t{1} << voxelBits, preintEntries = preint ? int64_t{1} << (2 * preintBits) : 0;
  const int64_t shadeEntries = num::shadingLutSize(dp.normal_bits);
  j["luts"] = {{"classification_entries", classEntries}, {"preintegrated_entries", preintEntries},
               {"shading_entries", shadeEntries}, {"host_words", 4 * (classEntries + preintEntries) + 2 * shadeEntries}};
  printWarnings(warnings);
  if (args.json) {
    std::cout << j.dump() << "\n";
    return 0;
  }
  std::cout << fmt::format("volume       {} x {} x {}\n", size.x, size.y, size.z)
            << fmt::format("major axis   {}{}\n", axisName(g.major_axis), g.frame.flip_s ? " (flipped)" : "")
            << fmt::format("e_z          {}\n", g.e_z) << fmt::format("regions      {}:", g.regions.size());
  for (const Region& r : g.regions) std::cout << fmt::format(" [{}, {}]", r.first_slice, r.last_slice);
  std::cout << "\nsamples      predicted (Eqs. 10-12)   planned\n";
  for (Method m : compared)
    std::cout << fmt::format("  {:<6}     {:>20.0f}   {:>10}\n", methodName(m),
                             j["predicted_samples_by_method"][methodName(m)].get<double>(), planned[methodName(m)].get<int64_t>());
  if (followsImage(method))
    std::cout << fmt::format("  {:<12}{:>19.0f}   {:>10}   (regions from depth {:.4g}{})\n", methodName(method),
                             j["predicted_samples_total"].get<double>(), plan.samples(), plan.region_start,
                             plan.image_level ? ", rays at the image's density in front" : ": the paper's ER");
  std::cout << fmt::format("LUTs a PE    {} {} entries, shading {} entries: {} host words\n",
                           preint ? "pre-integrated" : "classification", preint ? preintEntries : classEntries, shadeEntries,
                           j["luts"]["host_words"].get<int64_t>());
  if (arrayMethod) {
    std::cout << fmt::format("array memories for {} on {} PEs (entries on the busiest PE; arch.<memory>_entries):\n",
                             methodName(method), arch.pes);
    for (const auto& n : needs)
      std::cout << fmt::format("  {:<18} {:>10} entries  {:>10} bytes  (pe[{}]; {})\n", n.memory, n.entries,
                               n.entries * n.entry_bytes, n.pe, n.layout);
  }
  return 0;
}

}  // namespace ercube
