#include "host/output/report.h"

namespace ercube {

std::string axisName(int axis) { return std::string(1, "xyz"[axis]); }

nlohmann::json geometryReport(const Geometry& g, const RayPlan& plan) {
  nlohmann::json j;
  j["method"] = methodName(plan.method);
  j["volume_size"] = {g.volume_size.x, g.volume_size.y, g.volume_size.z};
  j["major_axis"] = axisName(g.major_axis);
  j["flipped"] = g.frame.flip_s;
  j["e_z"] = g.e_z;
  nlohmann::json regions = nlohmann::json::array();
  for (const Region& r : g.regions) regions.push_back({r.first_slice, r.last_slice});
  j["regions"] = regions;
  j["slice_extent"] = {g.frame.dims.x, g.frame.dims.y, g.frame.dims.z};
  j["predicted_samples_total"] = predictedSamples(plan.method, g.e_z, g.slices(), plan.rate, plan.region_start, g.near);
  if (followsImage(plan.method)) {
    j["eye_inside"] = g.eye_inside;
    j["region_start"] = plan.region_start;  // d* / 2, or where ER's regions start
    j["image_level"] = plan.image_level;
  }
  return j;
}

nlohmann::json predictionsByMethod(const Geometry& g, double rate) {
  nlohmann::json j;
  if (g.eye_inside) return j;  // the paper's methods cannot render it
  for (Method m : {Method::Under, Method::Over, Method::Er})
    j[methodName(m)] = predictedSamples(m, g.e_z, g.slices(), rate);
  return j;
}

nlohmann::json errorReport(const ImageError& whole, const ImageError& front, const ImageError& rear) {
  auto one = [](const ImageError& e) {
    return nlohmann::json{{"rmse", e.rmse}, {"psnr_db", e.psnr_db}, {"max_abs", e.max_abs}, {"pixels", e.pixels}};
  };
  nlohmann::json j = one(whole);
  j["front_half"] = one(front);
  j["rear_half"] = one(rear);
  return j;
}

}  // namespace ercube
