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
    std::printf(", %lld leapt (%lld of %lld blocks of %d^3 transparent)",
                static_cast<long long>(r->golden.counts.samples_leapt),
                static_cast<long long>(r->golden.leap.transparent_blocks),
                static_cast<long long>(r->golden.leap.blocks), r->golden.leap.block);
  if (r->reference)
    std::printf(", rmse %.2f, psnr %.1f dB, max %.0f against the reference (difference.png spans 0..%.1f of 255)",
                rep["error"]["rmse"].get<double>(), rep["error"]["psnr_db"].get<double>(),
                rep["error"]["max_abs"].get<double>(), rep["error"]["difference_range"].get<double>());
  std::printf("\nwrote %s/{image.png, image.exr, baseplane.png, scene.toml, report.json%s}\n",
              args.out.string().c_str(), r->reference ? ", reference.png, difference.png" : "");
  return 0;
}

namespace {

// What `ercube info` needs of the volume: its size and voxel width. A file is opened just to
// read them.
struct VolumeShape {
  glm::ivec3 size;
  int voxelBits;
};

VolumeShape volumeShape(const Scene& scene) {
  if (scene.volume.file.empty()) return {scene.volume.size, scene.datapath.voxel_bits};
  const Volume v = loadVolume(scene.volume, scene.datapath.voxel_bits);
  return {v.size, v.bits};
}

// The samples each of `methods` would plan for this frame (null when there are none).
nlohmann::json plannedSamples(const Geometry& g, const Scene& scene, const std::vector<Method>& methods) {
  nlohmann::json planned;
  for (Method m : methods) planned[methodName(m)] = planRays(g, scene.camera, m, scene.render.base_rate).samples();
  return planned;
}

// What the array's memories need for this frame (rtl_model/storage.h), without rendering.
std::vector<rtl::StorageNeed> arrayMemoryNeeds(const Scene& scene, const FramePlan& frame, glm::ivec3 size,
                                               const rtl::ArchParams& arch) {
  Volume shape;  // the size is all the register file needs
  shape.size = size;
  Frame f;
  f.volume = &shape;
  f.geometry = frame.geometry;
  f.plan = frame.plan;
  f.datapath = scene.datapath;
  const rtl::Program program = arrayProgram(f);
  return rtl::storageNeeds(rtl::Control(program, arch.pes), arch.slice_lead);
}

nlohmann::json memoryNeedsJson(const std::vector<rtl::StorageNeed>& needs) {
  nlohmann::json m = nlohmann::json::object();
  for (const auto& n : needs)
    m[n.memory] = {{"entries", n.entries}, {"pe", n.pe}, {"bytes", n.entries * n.entry_bytes}, {"layout", n.layout}};
  return m;
}

// The tables every PE holds, in 16-bit host words as the array loads them (rtl::Array counts
// 4 a classification or pre-integrated entry, 2 a shading entry).
struct LutSizes {
  bool preint;
  int64_t classEntries, preintEntries, shadeEntries;
  int64_t hostWords() const { return 4 * (classEntries + preintEntries) + 2 * shadeEntries; }
  nlohmann::json json() const {
    return {{"classification_entries", classEntries},
            {"preintegrated_entries", preintEntries},
            {"shading_entries", shadeEntries},
            {"host_words", hostWords()}};
  }
};

LutSizes lutSizes(const Scene& scene, const num::Datapath& dp, int voxelBits) {
  const bool preint = scene.render.classification == Classification::Preintegrated;
  const int preintBits = preint ? std::min(dp.preint_bits, voxelBits) : 0;
  return {preint, preint ? 0 : int64_t{1} << voxelBits, preint ? int64_t{1} << (2 * preintBits) : 0,
          num::shadingLutSize(dp.normal_bits)};
}

// The frame's geometry and the samples of the compared methods (and of an er-image method).
void printFrame(glm::ivec3 size, const FramePlan& frame, Method method, const std::vector<Method>& compared,
                const nlohmann::json& j) {
  const Geometry& g = frame.geometry;
  const RayPlan& plan = frame.plan;
  std::cout << fmt::format("volume       {} x {} x {}\n", size.x, size.y, size.z)
            << fmt::format("major axis   {}{}\n", axisName(g.major_axis), g.frame.flip_s ? " (flipped)" : "")
            << fmt::format("e_z          {}\n", g.e_z) << fmt::format("regions      {}:", g.regions.size());
  for (const Region& r : g.regions) std::cout << fmt::format(" [{}, {}]", r.first_slice, r.last_slice);
  std::cout << "\nsamples      predicted (Eqs. 10-12)   planned\n";
  for (Method m : compared)
    std::cout << fmt::format("  {:<6}     {:>20.0f}   {:>10}\n", methodName(m),
                             j["predicted_samples_by_method"][methodName(m)].get<double>(),
                             j["planned_samples_by_method"][methodName(m)].get<int64_t>());
  if (followsImage(method))
    std::cout << fmt::format("  {:<12}{:>19.0f}   {:>10}   (regions from depth {:.4g}{})\n", methodName(method),
                             j["predicted_samples_total"].get<double>(), plan.samples(), plan.region_start,
                             plan.image_level ? ", rays at the image's density in front" : ": the paper's ER");
}

// The LUTs a PE holds and, for a method the array runs, its memories on the busiest PE.
void printStorage(const LutSizes& luts, Method method, bool arrayMethod, int pes,
                  const std::vector<rtl::StorageNeed>& needs) {
  std::cout << fmt::format("LUTs a PE    {} {} entries, shading {} entries: {} host words\n",
                           luts.preint ? "pre-integrated" : "classification",
                           luts.preint ? luts.preintEntries : luts.classEntries, luts.shadeEntries, luts.hostWords());
  if (!arrayMethod) return;
  std::cout << fmt::format("array memories for {} on {} PEs (entries on the busiest PE; arch.<memory>_entries):\n",
                           methodName(method), pes);
  for (const auto& n : needs)
    std::cout << fmt::format("  {:<18} {:>10} entries  {:>10} bytes  (pe[{}]; {})\n", n.memory, n.entries,
                             n.entries * n.entry_bytes, n.pe, n.layout);
}

}  // namespace

int runInfo(const InfoArgs& args) {
  if (args.arch) {
    std::cout << archKeyTable();
    return 0;
  }
  const Scene scene = sceneFrom(args.scene, {});
  const VolumeShape volume = volumeShape(scene);
  const FramePlan frame = planFrame(scene, volume.size, scene.render.method);
  const Geometry& g = frame.geometry;
  nlohmann::json j = geometryReport(g, frame.plan);
  j["predicted_samples_by_method"] = predictionsByMethod(g, scene.render.base_rate);
  // The paper's three methods for comparison (not when the eye is inside: they cannot render it).
  std::vector<Method> compared;
  if (!g.eye_inside) compared = {Method::Under, Method::Over, Method::Er};
  j["planned_samples_by_method"] = plannedSamples(g, scene, compared);
  // Precision the classification LUT loses (the volume's width when a file was read).
  num::Datapath dp = scene.datapath;
  dp.voxel_bits = volume.voxelBits;
  const LutLoss loss = classificationLoss(scene.transfer, dp);
  addLutReport(j, loss);
  const std::vector<std::string> warnings = lutWarnings(loss, dp, scene.source);
  const Method method = scene.render.method;
  const bool arrayMethod = !goldenOnly(method);
  std::vector<rtl::StorageNeed> needs;
  const rtl::ArchParams arch = archParams(scene);
  if (arrayMethod) {
    needs = arrayMemoryNeeds(scene, frame, volume.size, arch);
    j["array_memory_needs"] = memoryNeedsJson(needs);
    j["array_pes"] = arch.pes;
  }
  const LutSizes luts = lutSizes(scene, dp, volume.voxelBits);
  j["luts"] = luts.json();
  printWarnings(warnings);
  if (args.json) {
    std::cout << j.dump() << "\n";
    return 0;
  }
  printFrame(volume.size, frame, method, compared, j);
  printStorage(luts, method, arrayMethod, arch.pes, needs);
  return 0;
}

}  // namespace ercube
