#pragma once
// report.json: one JSON object per run. Key names are shared by `ercube info --json`,
// `ercube render` and `ercube sim` (docs/reports.md lists them).
#include <nlohmann/json.hpp>

#include "host/frame/geometry.h"
#include "host/golden/golden.h"
#include "host/output/image.h"
#include "host/scene/scene.h"

namespace ercube {

std::string axisName(int axis);

// method, volume_size, major_axis, e_z, regions, predicted_samples_total (and, for info, the
// prediction of every method).
nlohmann::json geometryReport(const Geometry& g, const RayPlan& plan);
nlohmann::json predictionsByMethod(const Geometry& g, double rate);

nlohmann::json errorReport(const ImageError& whole, const ImageError& front, const ImageError& rear);

}  // namespace ercube
