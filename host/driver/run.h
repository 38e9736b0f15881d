#pragma once
// One run of a scene, as a library call: `ercube render`, `ercube sim`, sweeps and the tests all
// go through these. Nothing here writes files until write*Outputs is called.
#include <filesystem>
#include <memory>
#include <optional>
#include <string>
#include <string_view>

#include <fmt/format.h>
#include <nlohmann/json.hpp>
#include <OpenImageIO/imagebuf.h>

#include "host/frame/frame.h"
#include "host/golden/golden.h"
#include "host/baselines/reference.h"
#include "host/scene/resolve.h"
#include "host/scene/scene.h"
#include "host/volume/volume.h"
#include "rtl_model/array.h"

namespace ercube {

// Splits a per-PE counter's name "array.pe[k].<rest>" into k and <rest>; false for any other
// name. By hand, not with std::regex, which cost a fifth of a small run: a frame has tens of
// thousands of counters.
bool perPeCounter(const std::string& name, int& pe, std::string_view& rest);

struct RenderOutcome {
  Scene scene;
  Volume volume;
  Frame frame;
  GoldenResult golden;
  OIIO::ImageBuf baseplane, image;  // the golden model's
  std::optional<ReferenceImage> reference;
  nlohmann::json report;
  std::vector<std::string> warnings;  // precision lost in the tables (lutWarnings); not errors
};

// The LUT's losses as report fields (`lut` and the top-level lut_* figures).
void addLutReport(nlohmann::json& report, const LutLoss& loss);
// Prints each warning as one line on stderr: "ercube: warning: ...".
void printWarnings(const std::vector<std::string>& warnings);

// Loads the volume, renders with the golden model and, when asked, the reference (adding the
// `error` object to the report).
std::unique_ptr<RenderOutcome> renderScene(const Scene& scene, bool reference);
void writeRenderOutputs(const RenderOutcome& r, const std::filesystem::path& out);

struct SimOptions {
  rtl::Waveform waveform;
  std::optional<rtl::FaultSpec> fault;
  bool reference = false;  // also measure the error of the array's image against the reference
  bool progress = false;   // a cycle counter on stderr
  unsigned threads = 1;    // the array's PE groups on threads (rtl::Array's constructor)
};

struct SimOutcome {
  std::unique_ptr<RenderOutcome> render;  // golden model (and reference)
  rtl::ArrayResult run;
  bool bit_exact = false;
  int64_t differing_rays = 0;
  std::string first_difference;
  // With --inject-fault: "detected" (the check failed), "masked" (it struck, and the frame is
  // still bit-exact), "hang" (the array stopped: a deadlock or the watchdog) or "did-not-strike".
  std::string fault_outcome;
  std::vector<std::string> masked_attempts;  // the bare link site: earlier strikes that were masked
  OIIO::ImageBuf baseplane, image;           // the array's
  nlohmann::json report;
};

// Programs the array from the scene, runs it and the golden model, and compares them.
std::unique_ptr<SimOutcome> simulateScene(const Scene& scene, const SimOptions& options);
// The array's baseplane against the golden model's (complete readout, then bit for bit).
struct FrameComparison {
  int64_t differing_rays = 0;
  std::string first_difference;
};
FrameComparison compareBaseplanes(const rtl::ArrayResult& run, const FixedBaseplane& golden, const Level& front);
// Refuses (Error, exit 65) a frame whose memories have fewer entries than it needs; returns the
// entries with "auto" resolved.
rtl::MemoryEntries checkStorage(const rtl::Program& program, const rtl::ArchParams& arch, const std::string& source);
void writeSimOutputs(const SimOutcome& s, const std::filesystem::path& out);

// The error object of a report: image against reference, whole and per half of the volume.
nlohmann::json imageErrorReport(const OIIO::ImageBuf& image, const ReferenceImage& ref, int slices);

// FNV-1a over the baseplane's codes: the regression records' checksum.
// FNV-1a over the low four bytes of every colour and opacity code (the first four channels),
// taken by shifts: independent of byte order and of the integer type holding the codes, so the
// golden model's rays (FixedRay) and the array's (rtl::RayValue, which has a fifth channel the
// readout leaves zero) give the same checksum for the same codes.
template <class Ray>
std::string baseplaneChecksum(const std::vector<Ray>& rays) {
  uint64_t h = 1469598103934665603ull;
  for (const auto& r : rays)
    for (int k = 0; k < 4; ++k)
      for (int b = 0; b < 4; ++b) {
        const auto code = r[size_t(k)];
        h ^= uint64_t(int64_t(code) >> (8 * b)) & 0xFF;
        h *= 1099511628211ull;
      }
  return fmt::format("{:016x}", h);
}

}  // namespace ercube
