#include "host/driver/run.h"

#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <map>
#include <optional>
#include <string_view>

#include <fmt/format.h>

#include "host/util/error.h"
#include "host/output/image.h"
#include "host/util/progress.h"
#include "host/baselines/novins.h"
#include "host/output/report.h"
#include "host/driver/program.h"
#include "host/scene/arch.h"
#include "host/scene/resolve.h"
#include "host/util/huge_pages.h"
#include "rtl_model/storage.h"
#include "rtl_model/termination.h"

namespace ercube {
namespace {

bool endsWith(const std::string& s, const std::string& suffix) {
  return s.size() >= suffix.size() && s.compare(s.size() - suffix.size(), suffix.size(), suffix) == 0;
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

// Sums a per-PE counter "array.pe[k].<name>" over all PEs, by <name>; peak buffer bytes by PE.
std::map<std::string, uint64_t> sumOverPes(const sim::Stats& stats, std::map<int, uint64_t>& peakBytes) {
  std::map<std::string, uint64_t, std::less<>> sums;
  for (const auto& [name, c] : stats.counters()) {
    int pe = 0;
    std::string_view rest;
    if (!perPeCounter(name, pe, rest)) continue;
    auto it = sums.find(rest);
    if (it == sums.end()) it = sums.emplace(std::string(rest), 0).first;
    it->second += c.value();
    if (rest.size() > 11 && rest.substr(rest.size() - 11) == ".peak_bytes") peakBytes[pe] += c.value();
  }
  return {sums.begin(), sums.end()};
}

// Every storage element of a PE ("<stage>.<name>", from its peak_bytes counter) with its peak
// bytes on the busiest PE, and the two LUTs.
nlohmann::json storagePerPe(const sim::Stats& stats, uint64_t lutBytes) {
  std::map<std::string, uint64_t, std::less<>> peak;
  for (const auto& [name, c] : stats.counters()) {
    int pe = 0;
    std::string_view rest;
    if (!perPeCounter(name, pe, rest) || rest.size() <= 11 || rest.substr(rest.size() - 11) != ".peak_bytes") continue;
    const std::string element(rest.substr(0, rest.size() - 11));
    peak[element] = std::max(peak[element], c.value());
  }
  nlohmann::json j = nlohmann::json::object();
  for (const auto& [name, b] : peak) j[name] = b;
  j["luts"] = lutBytes;
  return j;
}

// Link traffic per direction of every PE: the busiest link's words, its average words a cycle,
// and the message sizes.
nlohmann::json linkReport(const rtl::ArrayResult& run, const rtl::ArchParams& arch) {
  uint64_t busiest = 0;
  std::string which;
  for (const auto& [name, c] : run.stats.counters())
    if ((endsWith(name, ".link.words_right") || endsWith(name, ".link.words_left")) && c.value() >= busiest) {
      busiest = c.value();
      // "array.pe[3].link.words_right" -> "pe[3].link.right"
      const bool right = endsWith(name, "right");
      which = name.substr(6, name.size() - 6 - (right ? 12 : 11)) + (right ? ".right" : ".left");
    }
  const auto& f = run.message_format;
  return {{"busiest", which},
          {"busiest_words", busiest},
          {"busiest_words_per_cycle", run.cycles_render ? double(busiest) / double(run.cycles_render) : 0.0},
          {"busiest_utilisation",
           run.cycles_render ? double(busiest) / (double(run.cycles_render) * arch.link_width) : 0.0},
          {"width_words", arch.link_width},
          {"word_bits", arch.link_word_bits},
          {"message_bits",
           {{"density", f.bits[0]},
            {"record", f.bits[1]},
            {"ray", f.bits[2]},
            {"contribution", f.bits[3]},
            {"token", f.bits[4]}}}};
}

}  // namespace

bool perPeCounter(const std::string& name, int& pe, std::string_view& rest) {
  static constexpr std::string_view kPrefix = "array.pe[";
  if (name.compare(0, kPrefix.size(), kPrefix) != 0) return false;
  size_t i = kPrefix.size();
  pe = 0;
  const size_t digits = i;
  for (; i < name.size() && name[i] >= '0' && name[i] <= '9'; ++i) pe = 10 * pe + (name[i] - '0');
  if (i == digits || i + 1 >= name.size() || name[i] != ']' || name[i + 1] != '.') return false;
  rest = std::string_view(name).substr(i + 2);
  return true;
}

// The array's baseplane against the golden model's: every ray of the front level read out
// exactly once and nothing else (a ray the array lost would otherwise read as zero, which most
// rays of most frames are), then the values bit for bit. Counts the differing rays and describes
// the first.
FrameComparison compareBaseplanes(const rtl::ArrayResult& run, const FixedBaseplane& golden, const Level& front) {
  FrameComparison c;
  auto note = [&](const std::string& what) {
    if (c.differing_rays++ == 0) c.first_difference = what;
  };
  if (run.width != golden.width || run.height != golden.height) {
    c.first_difference = fmt::format("baseplane sizes differ: array {}x{}, golden {}x{}", run.width, run.height,
                                     golden.width, golden.height);
    c.differing_rays = int64_t(golden.width) * golden.height;
    return c;
  }
  for (const auto& r : run.stray_rays)
    note(fmt::format("pe[{}] read out ray ({}, {}), which is not a ray of region 0 (rays ({}..{}, {}..{}))", r.pe, r.m,
                     r.n, front.m_lo, front.m_hi, front.n_lo, front.n_hi));
  for (int y = 0; y < run.height; ++y)
    for (int x = 0; x < run.width; ++x) {
      const size_t i = size_t(y) * run.width + x;
      const unsigned reads = run.baseplane_reads[i];
      if (reads != 1) {
        note(reads == 0
                 ? fmt::format("ray ({}, {}) of region 0 (baseplane pixel ({}, {})) was never read out", x + front.m_lo,
                               y + front.n_lo, x, y)
                 : fmt::format(
                       "ray ({}, {}) of region 0 (baseplane pixel ({}, {})) was read out {} times, last from pe[{}]",
                       x + front.m_lo, y + front.n_lo, x, y, reads, run.baseplane_pe[i]));
        continue;
      }
      const auto& a = run.baseplane[i];
      const auto& b = golden.at(x, y);
      bool same = true;
      for (size_t k = 0; k < 4; ++k) same = same && int64_t(a[k]) == int64_t(b[k]);
      if (same) continue;
      note(fmt::format(
          "first difference at baseplane pixel ({}, {}) = ray ({}, {}) of region 0: array RGBA ({}, {}, {}, {}), "
          "golden ({}, {}, {}, {}); read from pe[{}]",
          x, y, x + front.m_lo, y + front.n_lo, a[0], a[1], a[2], a[3], b[0], b[1], b[2], b[3], run.baseplane_pe[i]));
    }
  return c;
}

// A memory given fewer entries than the frame needs is refused before the run: one line naming
// the memory, the PE, the entries needed and the capacity (exit 65).
rtl::MemoryEntries checkStorage(const rtl::Program& program, const rtl::ArchParams& arch, const std::string& source) {
  const rtl::Control control(program, arch.pes);
  const rtl::MemoryEntries& e = arch.entries;
  const std::vector<rtl::StorageNeed> needs = rtl::storageNeeds(control, arch.slice_lead);
  for (const rtl::StorageNeed& n : needs) {
    const uint64_t given = n.memory == "voxel_fifo"         ? e.voxel_fifo
                           : n.memory == "composite_buffer" ? e.composite_buffer
                           : n.memory == "accumulators"     ? e.accumulators
                                                            : e.readout;
    if (given == 0 || given >= n.entries) continue;
    throw Error(
        fmt::format("{}: arch.{}_entries: pe[{}] needs {} entries for this frame, the capacity is {} (use \"auto\" "
                    "or at least {})",
                    source, n.memory, n.pe, n.entries, given, n.entries));
  }
  return rtl::resolveEntries(e, needs);
}

namespace {

std::string csvOf(const nlohmann::json& j, const std::string& prefix = "") {
  std::string out;
  for (auto it = j.begin(); it != j.end(); ++it) {
    const std::string key = prefix.empty() ? it.key() : prefix + "." + it.key();
    if (it->is_object())
      out += csvOf(*it, key);
    else if (it->is_number() || it->is_boolean())
      out += key + "," + it->dump() + "\n";
    else if (it->is_string())
      out += key + ",\"" + it->get<std::string>() + "\"\n";
  }
  return out;
}

OIIO::ImageBuf arrayBaseplaneImage(const rtl::ArrayResult& run, int bits) {
  FixedBaseplane plane;
  plane.width = run.width;
  plane.height = run.height;
  plane.rays.reserve(run.baseplane.size());
  for (const auto& r : run.baseplane)
    plane.rays.push_back({uint32_t(r[0]), uint32_t(r[1]), uint32_t(r[2]), uint32_t(r[3])});
  return baseplaneImage(plane, bits);
}

}  // namespace

void addLutReport(nlohmann::json& report, const LutLoss& loss) {
  report["lut_lost_opacity_fraction"] = loss.lost_opacity_fraction;
  report["lut_lost_colour_fraction"] = loss.lost_colour_fraction;
  report["lut_saturated_fraction"] = loss.saturated_fraction;
  report["lut"] = {{"visible_entries", loss.visible_entries},
                   {"alpha_bits_needed", loss.alpha_bits_needed},
                   {"color_bits_needed", loss.color_bits_needed}};
}

void printWarnings(const std::vector<std::string>& warnings) {
  for (const auto& w : warnings) std::fprintf(stderr, "ercube: warning: %s\n", w.c_str());
}

nlohmann::json imageErrorReport(const OIIO::ImageBuf& image, const ReferenceImage& ref, int slices) {
  return errorReport(compareImages(image, ref.image), compareImages(image, ref.image, halfMask(ref, slices, true)),
                     compareImages(image, ref.image, halfMask(ref, slices, false)));
}

std::unique_ptr<RenderOutcome> renderScene(const Scene& scene, bool reference) {
  auto r = std::make_unique<RenderOutcome>();
  r->scene = scene;
  const Method method = scene.render.method;
  // A generated volume's size is known: plan the frame (and refuse an eye inside the volume or an
  // absurd plan) before making it. A read volume's size is known once it is read.
  std::optional<FramePlan> plan;
  if (!scene.volume.generator.empty()) plan = planFrame(scene, scene.volume.size, method);
  r->volume = loadVolume(scene.volume, scene.datapath.voxel_bits);
  if (!plan) plan = planFrame(scene, r->volume.size, method);
  r->frame = prepareFrame(scene, r->volume, std::move(*plan));
  std::optional<NovinsResult> novins;
  if (method == Method::Novins) {
    // Image order: the renderer writes the final image itself; it stands in for the baseplane.
    novins = renderNovins(r->frame, scene.render.threads);
    r->golden.counts = novins->counts;
    r->golden.bits = scene.datapath.buffer_bits;
    r->golden.baseplane.width = scene.camera.image.x;
    r->golden.baseplane.height = scene.camera.image.y;
    r->image = novins->image;
    r->baseplane = novins->image;
  } else {
    r->golden = renderGolden(r->frame, scene.render.threads);
    r->baseplane = baseplaneImage(r->golden.baseplane, r->golden.bits);
    r->image = finalImage(r->baseplane, r->frame);
  }

  nlohmann::json& report = r->report;
  report = geometryReport(r->frame.geometry, r->frame.plan);
  const LutLoss loss = classificationLoss(scene.transfer, r->frame.datapath);
  addLutReport(report, loss);
  r->warnings = lutWarnings(loss, r->frame.datapath, scene.source);
  report["scene"] = scene.source;
  report["samples_total"] = r->golden.counts.samples;
  report["samples_per_slice"] = r->golden.counts.samples_per_slice;
  report["planned_samples_total"] = method == Method::Novins ? r->golden.counts.samples : r->frame.plan.samples();
  if (novins) report["novins"] = {{"rays", novins->rays}, {"max_split_depth", novins->max_split_depth}};
  report["seconds"] = r->golden.counts.seconds;
  if (!novins) report["golden_kernel"] = r->golden.kernel_name;
  report["huge_pages"] = hugePagesName(hugePagesState());  // the heap's pages: they change the speed only
  if (r->frame.leap_block > 0) {
    const LeapSummary& l = r->golden.leap;
    report["space_leaping"] = {{"block", l.block},
                               {"blocks", l.blocks},
                               {"transparent_blocks", l.transparent_blocks},
                               {"storage_bits", l.storage_bits},
                               {"table_seconds", l.seconds},
                               {"samples_leapt", r->golden.counts.samples_leapt}};
  }
  report["samples_per_second"] =
      r->golden.counts.seconds > 0 ? r->golden.counts.samples / r->golden.counts.seconds : 0.0;
  report["baseplane_size"] = {r->golden.baseplane.width, r->golden.baseplane.height};
  report["image_size"] = {scene.camera.image.x, scene.camera.image.y};
  if (reference) {
    // The reference sees the volume at its source's precision (16 bits), not at the datapath's
    // voxel_bits: rounding the voxels is an error of the datapath, and the reference measures it.
    std::optional<Volume> fine;
    Frame truth = r->frame;
    if (r->volume.bits < kReferenceVoxelBits) {
      fine = loadVolume(scene.volume, kReferenceVoxelBits);
      truth.volume = &*fine;
    }
    r->reference = renderReference(truth, scene.reference, scene.render.threads);
    report["error"] = imageErrorReport(r->image, *r->reference, r->frame.geometry.slices());
    report["reference"] = {{"seconds", r->reference->seconds},
                           {"samples", r->reference->samples},
                           {"supersample", scene.reference.supersample},
                           {"step", scene.reference.step},
                           {"filter", scene.reference.filter == ReferenceFilter::Box ? "box" : "gaussian"},
                           {"integration", scene.reference.segments ? "segments" : "points"},
                           {"voxel_bits", std::max(r->volume.bits, kReferenceVoxelBits)}};
  }
  return r;
}

namespace {

// What every run writes: the final and baseplane images (PNG, and EXR for the floats), the
// resolved scene and, with a reference, its image, its depth per pixel and the difference image
// (whose true range goes into the report). Returns the report to write.
nlohmann::json writeFrame(OutputFiles& files, const OIIO::ImageBuf& image, const OIIO::ImageBuf& baseplane,
                          const RenderOutcome& r, nlohmann::json report) {
  files.image(image, "image.png");
  files.image(image, "image.exr");  // the float image, unclamped and unquantised
  files.image(baseplane, "baseplane.png");
  files.image(baseplane, "baseplane.exr");  // float rays (host/scripts/reproduce_paper.py reads them)
  files.text(toToml(r.scene), "scene.toml");
  if (r.reference) {
    files.image(r.reference->image, "reference.png");
    // The reference's opacity-weighted mean slice index per pixel (-1: empty), for depth masks.
    const glm::ivec2 size = r.scene.camera.image;
    OIIO::ImageBuf depth(OIIO::ImageSpec(size.x, size.y, 1, OIIO::TypeDesc::FLOAT));
    for (int y = 0; y < size.y; ++y)
      for (int x = 0; x < size.x; ++x) {
        const float d = float(r.reference->mean_depth[size_t(y) * size.x + x]);
        depth.setpixel(x, y, &d, 1);
      }
    files.image(depth, "reference_depth.exr");
    double range = 0;
    files.image(differenceImage(image, r.reference->image, range), "difference.png");
    report["error"]["difference_range"] = range;
  }
  return report;
}

}  // namespace

void writeRenderOutputs(const RenderOutcome& r, const std::filesystem::path& out) {
  OutputFiles files(out);
  const nlohmann::json report = writeFrame(files, r.image, r.baseplane, r, r.report);
  files.text(report.dump(2) + "\n", "report.json");
  files.commit();
}

namespace {

// What the array cannot do: a golden-only method, or a fault on a PE it does not have.
void checkArrayMethod(const Scene& scene) {
  if (goldenOnly(scene.render.method))
    throw Error(
        fmt::format("{}: render.method {}: the array implements the slice-order methods under, over, er, "
                    "er-f2b, er-image and er-image-f2b only (use ercube render for this baseline)",
                    scene.source, methodName(scene.render.method)));
}
void checkFaultPe(const SimOptions& options, const rtl::ArchParams& arch) {
  if (options.fault && options.fault->pe >= arch.pes)
    throw Error(fmt::format("--inject-fault: PE {} does not exist (P = {})", options.fault->pe, arch.pes), kExitUsage);
}
// ... or on a field the frame does not have.
void checkFaultField(const SimOptions& options, const rtl::Program& program) {
  if (!options.fault) return;
  const int bits = rtl::faultFieldBits(options.fault->where, program.datapath);
  if (bits == 0)
    throw Error(
        fmt::format(
            "--inject-fault {}: this frame has no such field (it needs render.classification = \"preintegrated\")",
            rtl::faultSiteName(options.fault->where)),
        kExitUsage);
  if (options.fault->bit >= bits)
    throw Error(fmt::format("--inject-fault {}: BIT must be below the field's {} bits, got {}",
                            rtl::faultSiteName(options.fault->where), bits, options.fault->bit),
                kExitUsage);
}

// A fault may stop the array for good (a lost message leaves a stage waiting): a watchdog of a
// hundred times the frame's work per PE (samples, voxels, rays of every level) plus a million
// cycles turns that into a hang, never an endless run. A deadlock (every stage asleep) ends at
// once: the kernel skips to the limit.
sim::Cycle watchdogCycles(const RenderOutcome& g, const rtl::Program& program, const rtl::ArchParams& arch,
                          bool faulted) {
  if (!faulted) return sim::kNever;
  uint64_t work = uint64_t(g.frame.plan.samples()) + g.volume.voxels.size();
  for (const auto& l : program.levels)
    work += uint64_t(std::max(0, l.m_hi - l.m_lo + 1)) * uint64_t(std::max(0, l.n_hi - l.n_lo + 1));
  return sim::Cycle(100) * (work / uint64_t(arch.pes) + 1) + 1000000;
}

// On a terminal: a bar of the samples composited against the plan's, the cycle and the time
// left, redrawn at most four times a second.
rtl::Array::Progress terminalProgress(int64_t plannedSamples) {
  struct Bar {
    std::chrono::steady_clock::time_point start = std::chrono::steady_clock::now();
    double drawn = -1;
  };
  auto bar = std::make_shared<Bar>();
  const double planned = double(std::max<int64_t>(1, plannedSamples));
  return [bar, planned](sim::Cycle c, uint64_t composited) {
    const double elapsed = std::chrono::duration<double>(std::chrono::steady_clock::now() - bar->start).count();
    if (elapsed - bar->drawn < 0.25) return;
    bar->drawn = elapsed;
    const double fraction = std::min(1.0, double(composited) / planned);
    std::fprintf(stderr, "\r  simulating %s %3.0f %%  cycle %llu  %s left   ", progressBar(fraction).c_str(),
                 100 * fraction, static_cast<unsigned long long>(c), durationText(timeLeft(elapsed, fraction)).c_str());
  };
}

// The bare general link site (`--inject-fault link`) must pick a word that reaches the frame.
// Back to front it strikes a front-level ray state, which later opaque samples may cover; front
// to back a contribution of the merges down to the baseplane, the last merge's first (the
// earlier a merge, the more its roundings can swallow), moving to the merge before when none of
// a merge's contributions crosses a link, and last to the rear level's ray states. A masked
// strike moves on to the next eligible word, up to kReachAttempts; `masked` lists the ones
// passed over. Other faults, and runs without one, run once.
template <class RunArray>
rtl::ArrayResult runChoosingTheStrike(const SimOptions& options, const rtl::Program& program, const RenderOutcome& g,
                                      RunArray runArray, std::vector<std::string>& masked) {
  constexpr int kReachAttempts = 8;
  const bool choosing = options.fault && options.fault->choose && options.fault->where == rtl::FaultSpec::Where::Link;
  const int levels = program.levelCount();
  const bool mergesDown = !program.backToFront() && levels > 1;
  std::optional<rtl::FaultSpec> fault = options.fault;
  if (choosing && mergesDown) fault->phase = 2 * (levels - 1) - 1;
  rtl::ArrayResult run = runArray(fault);
  for (int attempt = 1; choosing && attempt < kReachAttempts && run.hang.empty();) {
    if (run.fault.empty()) {  // nothing eligible crossed a link: the merge before, then ray states
      if (!mergesDown || fault->phase < 0) break;
      fault->phase = fault->phase > levels - 1 ? fault->phase - 1 : -1;
      fault->skip = 0;
      run = runArray(fault);
      continue;
    }
    if (compareBaseplanes(run, g.golden.baseplane, g.frame.plan.levels.front()).differing_rays != 0) break;
    masked.push_back(run.fault);
    fault->skip = attempt++;
    run = runArray(fault);
  }
  return run;
}

// A hung array read nothing out: its baseplane is all zero rays, none read.
void blankBaseplane(rtl::ArrayResult& run, const Level& front) {
  run.width = std::max(0, front.m_hi - front.m_lo + 1);
  run.height = std::max(0, front.n_hi - front.n_lo + 1);
  run.baseplane.assign(size_t(run.width) * size_t(run.height), rtl::RayValue{0, 0, 0, 0});
  run.baseplane_pe.assign(run.baseplane.size(), -1);
  run.baseplane_reads.assign(run.baseplane.size(), 0);
}

// The bit-exact comparison of the baseplanes, complete readout included, and with a fault what
// came of it.
void compareWithGolden(SimOutcome& s, const SimOptions& options) {
  const RenderOutcome& g = *s.render;
  const std::string& hang = s.run.hang;  // names the stuck stage and PE
  const FrameComparison cmp = compareBaseplanes(s.run, g.golden.baseplane, g.frame.plan.levels.front());
  s.differing_rays = cmp.differing_rays;
  s.first_difference = cmp.first_difference;
  if (!hang.empty()) {
    s.first_difference = "the array hung after the fault: " + hang;
    s.differing_rays = std::max<int64_t>(s.differing_rays, 1);
  }
  s.bit_exact = s.differing_rays == 0;
  if (options.fault)
    s.fault_outcome = !hang.empty()         ? "hang"
                      : s.run.fault.empty() ? "did-not-strike"
                      : s.bit_exact         ? "masked"
                                            : "detected";
}

nlohmann::json faultReport(const SimOutcome& s, const rtl::FaultSpec& f) {
  const rtl::ArrayResult& run = s.run;
  return {{"site", rtl::faultSiteName(f.where)},
          {"pe", run.fault_pe >= 0 ? nlohmann::json(run.fault_pe) : nlohmann::json(f.pe >= 0 ? f.pe : -1)},
          {"cycle", run.fault_cycle == sim::kNever ? nlohmann::json(nullptr) : nlohmann::json(run.fault_cycle)},
          {"bit", run.fault_bit >= 0 ? nlohmann::json(run.fault_bit) : nlohmann::json(nullptr)},
          {"outcome", s.fault_outcome},
          {"what", run.fault},
          {"attempts", s.masked_attempts.size() + 1},
          {"masked_attempts", s.masked_attempts}};
}

// Cycles spent in each region (front to back), from when the last PE finished each level.
nlohmann::json cyclesPerRegion(const rtl::ArrayResult& run, const rtl::Program& program) {
  nlohmann::json perRegion = nlohmann::json::array();
  const int L = int(run.level_end.size());
  for (int i = 0; i < L; ++i) {
    const int prev = program.backToFront() ? i + 1 : i - 1;
    const sim::Cycle start = (prev >= 0 && prev < L) ? run.level_end[size_t(prev)] : 0;
    perRegion.push_back(run.level_end[size_t(i)] >= start ? run.level_end[size_t(i)] - start : 0);
  }
  return perRegion;
}

using PeSums = std::map<std::string, uint64_t>;

// Each stage's busy share of the render's PE-cycles, and its stall cycles by cause.
void addStageFigures(nlohmann::json& report, const PeSums& sums, uint64_t render, int pes) {
  auto sum = [&](const std::string& name) {
    auto it = sums.find(name);
    return it == sums.end() ? uint64_t{0} : it->second;
  };
  nlohmann::json util = nlohmann::json::object(), stalls = nlohmann::json::object();
  for (const std::string st :
       {"memory", "fetch", "gradient", "interp", "classify", "shade", "composite", "merge", "link", "readout"}) {
    util[st] = render ? double(sum(st + ".busy")) / (double(pes) * render) : 0.0;
    const std::string prefix = st + ".stall.";
    for (const auto& [name, v] : sums)
      if (name.rfind(prefix, 0) == 0 && v > 0) stalls[st + "." + name.substr(prefix.size())] = v;
  }
  report["utilization"] = util;
  report["stall_cycles"] = stalls;
}

// The storage a PE needs at its peak (buffers, queues, LUTs, and the leap and termination
// tables), and what leaping and termination saved.
void addStorageFigures(nlohmann::json& report, const PeSums& sums, const rtl::ArrayResult& run,
                       const rtl::Program& program, const rtl::ArchParams& arch) {
  auto sum = [&](const std::string& name) {
    auto it = sums.find(name);
    return it == sums.end() ? uint64_t{0} : it->second;
  };
  const uint64_t lutWords =
      4 * (program.classification.size() + program.preintegrated.size()) + 2 * program.shading.size();
  report["storage_per_pe"] = storagePerPe(run.stats, 2 * lutWords);
  if (program.leap.block > 0) {
    // Every PE holds the whole table (a ray may be routed past any block), two densities a block.
    const uint64_t tableBytes = program.leap.bytes(program.datapath.voxel_bits);
    report["storage_per_pe"]["leap_table"] = tableBytes;
    nlohmann::json& leap = report["space_leaping"];
    leap["array_samples_leapt"] = sum("interp.samples_leapt");
    leap["array_voxels_leapt"] = sum("fetch.voxels_leapt");
    leap["table_bytes_per_pe"] = tableBytes;
    leap["table_load_words"] = program.leap.loadWords();
  }
  if (!program.backToFront() && program.opaque_code > 0) {
    // Early termination: a bit and a count a ray of every level in each PE (rtl_model/termination.h).
    const uint64_t tableBytes = rtl::terminationTableBytes(program, arch.fifo_depth);
    report["storage_per_pe"]["termination_table"] = tableBytes;
    report["early_termination"] = {{"array_samples_not_issued", sum("interp.samples_terminated")},
                                   {"rays_terminated", sum("composite.rays_terminated")},
                                   {"table_bytes_per_pe", tableBytes}};
  }
  uint64_t peak = 0;
  for (const auto& [name, b] : report["storage_per_pe"].items()) peak += b.get<uint64_t>();
  report["peak_buffer_bytes_per_pe"] = peak;
  report["memory_entries"] = {{"voxel_fifo", run.entries.voxel_fifo},
                              {"composite_buffer", run.entries.composite_buffer},
                              {"accumulators", run.entries.accumulators},
                              {"readout", run.entries.readout}};
}

// The render's report plus the array's figures: the check, cycles, samples, stages, traffic,
// storage and the simulator's own speed.
nlohmann::json simReport(const SimOutcome& s, const SimOptions& options, const rtl::Program& program,
                         const rtl::ArchParams& arch) {
  const RenderOutcome& g = *s.render;
  const rtl::ArrayResult& run = s.run;
  std::map<int, uint64_t> peakBytes;
  const PeSums sums = sumOverPes(run.stats, peakBytes);
  auto sum = [&](const std::string& name) {
    auto it = sums.find(name);
    return it == sums.end() ? uint64_t{0} : it->second;
  };
  nlohmann::json report = g.report;
  if (g.reference) report["error"] = imageErrorReport(s.image, *g.reference, g.frame.geometry.slices());
  report["bit_exact"] = s.bit_exact;
  report["differing_rays"] = s.differing_rays;
  if (!s.first_difference.empty()) report["first_difference"] = s.first_difference;
  if (!run.fault.empty()) report["fault_injected"] = run.fault;
  if (options.fault) report["fault"] = faultReport(s, *options.fault);
  report["pes"] = arch.pes;
  report["cycles"] = run.cycles;
  report["cycles_load"] = run.cycles_load;
  report["cycles_render"] = run.cycles_render;
  report["cycles_readout"] = run.cycles_readout;
  const uint64_t samples = sum("interp.samples");
  report["samples"] = samples;
  // Efficiency figures are of the render: the load and readout do not depend on the method.
  report["samples_per_pe_cycle"] = run.cycles_render ? double(samples) / (double(arch.pes) * run.cycles_render) : 0.0;
  report["cycles_over_samples_per_pe"] = samples ? double(run.cycles_render) * arch.pes / double(samples) : 0.0;
  report["cycles_per_region"] = cyclesPerRegion(run, program);
  addStageFigures(report, sums, run.cycles_render, arch.pes);
  report["voxel_reads"] = sum("memory.reads");
  report["link_words"] = {{"right", sum("link.words_right")}, {"left", sum("link.words_left")}};
  report["link_bits"] = {{"right", sum("link.bits_right")}, {"left", sum("link.bits_left")}};
  report["link_relays"] = sum("link.relayed");
  report["ray_hops"] = sum("composite.ray_hops");
  report["link"] = linkReport(run, arch);
  uint64_t reads = 0, writes = 0;
  for (const auto& [name, v] : sums) {
    if (name == "memory.reads") continue;
    if (endsWith(name, ".reads")) reads += v;
    if (endsWith(name, ".writes")) writes += v;
  }
  report["buffer_reads"] = reads;
  report["buffer_writes"] = writes;
  report["host_io_words"] = run.host_words_load + run.host_words_readout;
  report["host_io"] = {{"words_load", run.host_words_load},
                       {"words_readout", run.host_words_readout},
                       {"words_per_cycle", arch.host_words_per_cycle}};
  addStorageFigures(report, sums, run, program, arch);
  report["sim_seconds"] = run.sim_seconds;
  report["simulated_cycles_per_s"] = run.sim_seconds > 0 ? double(run.cycles_render) / run.sim_seconds : 0.0;
  report["sim_threads"] = run.threads;  // the load and readout are counted, not simulated
  report["golden_seconds"] = g.golden.counts.seconds;
  report["baseplane_checksum"] = baseplaneChecksum(run.baseplane);
  return report;
}

}  // namespace

std::unique_ptr<SimOutcome> simulateScene(const Scene& scene, const SimOptions& options) {
  checkArrayMethod(scene);
  rtl::ArchParams arch = archParams(scene);
  checkFaultPe(options, arch);
  auto s = std::make_unique<SimOutcome>();
  s->render = renderScene(scene, options.reference);
  const RenderOutcome& g = *s->render;
  const Frame& frame = g.frame;
  const rtl::Program program = arrayProgram(frame);
  checkFaultField(options, program);
  arch.entries = checkStorage(program, arch, scene.source);  // "auto" resolved once, here
  const auto memories = rtl::skewVolume(g.volume.voxels, g.volume.size.x, g.volume.size.y, g.volume.size.z, arch.pes);
  const bool tty = options.progress && isatty(fileno(stderr));
  const sim::Cycle watchdog = watchdogCycles(g, program, arch, options.fault.has_value());
  auto runArray = [&](const std::optional<rtl::FaultSpec>& fault) {
    rtl::Array array(program, arch, memories, options.threads);
    return array.run(options.waveform, fault, watchdog,
                     tty ? terminalProgress(frame.plan.samples()) : rtl::Array::Progress{});
  };
  s->run = runChoosingTheStrike(options, program, g, runArray, s->masked_attempts);
  if (!s->run.hang.empty()) blankBaseplane(s->run, frame.plan.levels.front());
  if (tty) std::fprintf(stderr, "\r%90s\r", "");
  compareWithGolden(*s, options);
  s->baseplane = arrayBaseplaneImage(s->run, g.golden.bits);
  s->image = finalImage(s->baseplane, frame);
  s->report = simReport(*s, options, program, arch);
  return s;
}

void writeSimOutputs(const SimOutcome& s, const std::filesystem::path& out) {
  OutputFiles files(out);
  const nlohmann::json report = writeFrame(files, s.image, s.baseplane, *s.render, s.report);
  files.text(report.dump(2) + "\n", "report.json");
  files.text("key,value\n" + csvOf(report), "report.csv");
  files.text(s.run.stats.toJson().dump(1) + "\n", "stats.json");
  files.commit();
}

}  // namespace ercube
