#include "host/tools/difftest.h"

#include <algorithm>
#include <cmath>
#include <random>

#include <fmt/format.h>
#include <glm/geometric.hpp>

#include "host/util/error.h"
#include "host/frame/geometry.h"
#include "host/driver/run.h"
#include "host/scene/scene.h"

namespace ercube {

namespace {

// Draws over std::mt19937_64, whose output sequence the standard fixes; the distributions of
// <random> are implementation-defined, so the mapping to ranges is done here. Reals are
// quantised to 1/1024 so a case prints exactly and reads back as the same scene.
class Draw {
 public:
  explicit Draw(uint64_t seed) : rng_(seed) {}
  int integer(int lo, int hi) { return lo + int(rng_() % uint64_t(hi - lo + 1)); }
  double unit() { return double(rng_() >> 11) * 0x1p-53; }
  double real(double lo, double hi) { return quantise(lo + (hi - lo) * unit()); }
  bool chance(double p) { return unit() < p; }
  // Log-uniform in [lo, hi]: as many close eyes as far ones.
  double logUniform(double lo, double hi) { return std::max(lo, quantise(lo * std::pow(hi / lo, unit()))); }
  template <class T>
  const T& pick(const std::vector<T>& v) {
    return v[size_t(integer(0, int(v.size()) - 1))];
  }

 private:
  static double quantise(double x) { return std::round(x * 1024) / 1024; }
  std::mt19937_64 rng_;
};

// A TOML float: always with a decimal point or exponent, so `1` is not read as an integer.
std::string real(double x) {
  std::string s = fmt::format("{}", x);
  if (s.find_first_of(".en") == std::string::npos) s += ".0";
  return s;
}

std::string vec3(glm::dvec3 v) { return fmt::format("[{},{},{}]", real(v.x), real(v.y), real(v.z)); }

glm::dvec3 extent(const DiffCase& c) { return glm::dvec3(c.size - 1); }

glm::dvec3 eyeOf(const DiffCase& c) {
  const glm::dvec3 ext = extent(c);
  if (c.inside) return ext * c.inside_at;
  const int a = c.axis, b = (a + 1) % 3, d = (a + 2) % 3;
  glm::dvec3 eye;
  eye[a] = c.positive ? ext[a] + c.ez : -c.ez;
  eye[b] = c.across.x * ext[b];
  eye[d] = c.across.y * ext[d];
  return eye;
}

glm::dvec3 lookAtOf(const DiffCase& c) {
  if (c.inside) return eyeOf(c) + c.inside_view;
  return extent(c) * (0.5 + c.look_jitter);
}

glm::dvec3 unitVector(Draw& d) {
  for (;;) {
    const glm::dvec3 v{d.real(-1, 1), d.real(-1, 1), d.real(-1, 1)};
    const double l = glm::length(v);
    if (l > 0.2 && l <= 1) return v;
  }
}

// The draws of a case, in the order randomCase makes them: a seed's case depends on that order.

void drawVolume(Draw& d, DiffCase& c) {
  c.size = {d.integer(4, 48), d.integer(4, 48), d.integer(4, 48)};
  c.generator = d.pick<std::string>({"checker", "checker", "neuron", "neuron", "impulse", "sphere"});
  c.cube = d.integer(1, 8);
  c.neuron_seed = unsigned(d.integer(1, 1 << 20));
}

void drawMethod(Draw& d, DiffCase& c) {
  c.method = d.pick<std::string>({"under", "over", "er", "er-f2b"});
  if (c.method == "er-f2b" && d.chance(0.5)) c.early_termination = d.real(0.3, 1.0);
  if (d.chance(0.3)) c.base_rate = d.pick<double>({0.5, 1.5, 2.0});
}

// The eye outside the volume: the face it looks through and its distance e_z.
void drawOutsideEye(Draw& d, DiffCase& c) {
  c.axis = d.integer(0, 2);
  c.positive = d.chance(0.5);
  // A fifth of the eyes closer than a voxel (many regions), the rest log-uniform out to far
  // enough that the rays are nearly parallel.
  const int n = c.size[c.axis];
  c.ez = d.chance(0.2) ? d.real(0.3, 1.0) : d.logUniform(1.0, 16.0 * n);
  // Oversampling with a close eye asks for ((N + e_z) / e_z)^2 rays per voxel at the front (Eq. 10):
  // move such eyes back until the case fits the budget, so the run stays small.
  const int widest = std::max(c.size.x, std::max(c.size.y, c.size.z));
  const Method method = parseMethod(c.method, "difftest");
  // Far back the samples tend to widest^3 (k rate)^2, k = 2 for ER's one region (Eq. 12), which can
  // exceed the budget by itself (ER at rate 2 on a 48-voxel edge): then the eye, once past any
  // distance that could help, starts again from where it was drawn at half the rate. Without that it
  // moved back to infinity (seed 4492). A case that fits on the way keeps its draw.
  const double drawn = c.ez, farthest = 1e6 * widest;
  while (predictedSamples(method, c.ez, widest, c.base_rate) > kCaseSampleBudget) {
    if (c.ez > farthest) {
      c.base_rate /= 2;
      c.ez = drawn;
      continue;
    }
    c.ez = std::ceil(c.ez * 1.5 * 1024) / 1024;
  }
}

// Where across the face the eye is, where it looks, its up vector, field of view and image.
void drawView(Draw& d, DiffCase& c) {
  c.across = {d.real(-0.5, 1.5), d.real(-0.5, 1.5)};
  c.look_jitter = {d.real(-0.25, 0.25), d.real(-0.25, 0.25), d.real(-0.25, 0.25)};
  const glm::dvec3 view = glm::normalize(lookAtOf(c) - eyeOf(c));
  do c.up = unitVector(d);
  while (glm::length(glm::cross(glm::normalize(c.up), view)) < 0.3);
  c.fov_deg = d.chance(0.25) ? d.real(120, 150) : d.real(10, 150);
  c.image = {d.integer(4, 40), d.integer(4, 40)};
}

void drawTransfer(Draw& d, DiffCase& c) {
  if (!d.chance(0.7)) return;
  const int points = d.integer(2, 5);
  std::vector<double> density;
  for (int i = 0; i < points; ++i) density.push_back(d.real(0, 1));
  std::sort(density.begin(), density.end());
  for (double x : density) {
    // Some opacities near 1: rays that saturate early.
    const double alpha = d.chance(0.3) ? d.real(0.9, 1.0) : d.real(0, 1);
    c.transfer.push_back({x, d.real(0, 1), d.real(0, 1), d.real(0, 1), alpha});
  }
}

void drawWidths(Draw& d, DiffCase& c) {
  if (!d.chance(0.5)) return;
  c.voxel_bits = d.integer(8, 16);
  c.weight_bits = d.integer(1, 15);
  c.color_bits = d.integer(4, 16);
  c.alpha_bits = d.integer(4, 16);
  c.buffer_bits = d.integer(std::max(8, std::max(c.color_bits, c.alpha_bits)), 24);
  c.normal_bits = d.integer(1, 8);
}

void drawLight(Draw& d, DiffCase& c) {
  if (!d.chance(0.4)) return;
  c.custom_light = true;
  c.light_direction = unitVector(d);
  c.ambient = d.real(0, 1);
  c.diffuse = d.real(0, 1);
  c.specular = d.real(0, 1);
  c.shininess = d.real(1, 100);
}

void drawArch(Draw& d, DiffCase& c) {
  c.pes = std::clamp(int(std::lround(std::exp2(d.real(0, 6)))), 1, 64);
  if (!d.chance(0.4)) return;
  c.link_width = d.integer(1, 4);
  c.link_latency = d.integer(1, 3);
  c.memory_latency = d.integer(1, 8);
  c.fifo_depth = d.integer(2, 16);
  // The bounded queues and links at and near their smallest (issue: the smallest capacities
  // must give the same bits as the defaults).
  c.outbox_depth = d.chance(0.5) ? 1 : d.integer(1, 8);
  c.link_queue_depth = d.chance(0.5) ? 1 : d.integer(1, 8);
  c.link_word_bits = d.chance(0.5) ? 8 : 8 << d.integer(0, 3);
  c.buffer_ports = d.integer(1, 2);
}

// A third of the ER cases at the image's resolution, and a third of those from inside the
// volume, looking within about 25 degrees of an axis with a field of view that keeps every
// pixel's ray going forward along it (slice order needs that).
void drawImageLevel(Draw& d, DiffCase& c) {
  if (!((c.method == "er" || c.method == "er-f2b") && d.chance(1.0 / 3))) return;
  c.method = c.method == "er" ? "er-image" : "er-image-f2b";
  if (!d.chance(1.0 / 3)) return;
  c.inside = true;
  c.inside_at = {d.real(0.1, 0.9), d.real(0.1, 0.9), d.real(0.1, 0.9)};
  glm::dvec3 view{d.real(-0.3, 0.3), d.real(-0.3, 0.3), d.real(-0.3, 0.3)};
  // Toward the farther face, so that at least half the extent (1.5 voxels) lies past the eye.
  c.positive = c.inside_at[c.axis] <= 0.5;
  view[c.axis] = c.positive ? 1 : -1;
  c.inside_view = view;
  c.fov_deg = d.real(10, 60);
  const glm::dvec3 forward = glm::normalize(view);
  while (glm::length(glm::cross(glm::normalize(c.up), forward)) < 0.3) c.up = unitVector(d);
}

}  // namespace

DiffCase randomCase(uint64_t seed) {
  Draw d(seed);
  DiffCase c;
  c.seed = seed;
  drawVolume(d, c);
  drawMethod(d, c);
  drawOutsideEye(d, c);
  drawView(d, c);
  drawTransfer(d, c);
  drawWidths(d, c);
  drawLight(d, c);
  drawArch(d, c);
  // Drawn last, so that every earlier draw of a seed stays what it was.
  if (d.chance(0.25)) c.preint_bits = d.integer(2, 8);
  drawImageLevel(d, c);
  // Space leaping in a third of the post-classified cases, with blocks from one voxel (a block
  // edge between every two voxels) to 16. Drawn last, as above.
  if (c.preint_bits == 0 && d.chance(1.0 / 3)) c.leap_block = d.integer(1, 16);
  return c;
}

std::vector<std::string> caseOverrides(const DiffCase& c) {
  std::vector<std::string> o;
  o.push_back(fmt::format("volume.generator=\"{}\"", c.generator));
  o.push_back(fmt::format("volume.size=[{},{},{}]", c.size.x, c.size.y, c.size.z));
  if (c.generator == "checker") o.push_back(fmt::format("volume.cube={}", c.cube));
  if (c.generator == "neuron") o.push_back(fmt::format("volume.seed={}", c.neuron_seed));
  o.push_back("camera.eye=" + vec3(eyeOf(c)));
  o.push_back("camera.look_at=" + vec3(lookAtOf(c)));
  o.push_back("camera.up=" + vec3(c.up));
  o.push_back("camera.fov_deg=" + real(c.fov_deg));
  o.push_back(fmt::format("camera.image=[{},{}]", c.image.x, c.image.y));
  o.push_back(fmt::format("render.method=\"{}\"", c.method));
  o.push_back("render.early_termination=" + real(c.early_termination));
  o.push_back("render.base_rate=" + real(c.base_rate));
  o.push_back("render.threads=1");
  if (!c.transfer.empty()) {
    std::string points = "transfer.points=[";
    for (const auto& p : c.transfer)
      points += fmt::format("[{},{},{},{},{}],", real(p[0]), real(p[1]), real(p[2]), real(p[3]), real(p[4]));
    points.back() = ']';
    o.push_back(points);
  }
  const std::pair<const char*, int> widths[] = {{"voxel_bits", c.voxel_bits},   {"weight_bits", c.weight_bits},
                                                {"color_bits", c.color_bits},   {"alpha_bits", c.alpha_bits},
                                                {"buffer_bits", c.buffer_bits}, {"normal_bits", c.normal_bits}};
  for (const auto& [key, bits] : widths)
    if (bits) o.push_back(fmt::format("datapath.{}={}", key, bits));
  if (c.leap_block) {
    o.push_back("render.space_leaping=true");
    o.push_back(fmt::format("arch.leap_block={}", c.leap_block));
  }
  if (c.preint_bits) {
    o.push_back("render.classification=\"preintegrated\"");
    o.push_back(fmt::format("datapath.preint_bits={}", c.preint_bits));
  }
  if (c.custom_light) {
    o.push_back("light.direction=" + vec3(c.light_direction));
    o.push_back("light.ambient=" + real(c.ambient));
    o.push_back("light.diffuse=" + real(c.diffuse));
    o.push_back("light.specular=" + real(c.specular));
    o.push_back("light.shininess=" + real(c.shininess));
  }
  o.push_back(fmt::format("arch.pes={}", c.pes));
  const std::pair<const char*, int> arch[] = {
      {"link_width", c.link_width},         {"link_latency", c.link_latency}, {"memory_latency", c.memory_latency},
      {"fifo_depth", c.fifo_depth},         {"outbox_depth", c.outbox_depth}, {"link_queue_depth", c.link_queue_depth},
      {"link_word_bits", c.link_word_bits}, {"buffer_ports", c.buffer_ports}};
  for (const auto& [key, value] : arch)
    if (value) o.push_back(fmt::format("arch.{}={}", key, value));
  return o;
}

DiffVerdict runCase(const DiffCase& c, const std::optional<rtl::FaultSpec>& fault, unsigned simThreads) {
  DiffVerdict v;
  try {
    const Scene scene = loadScene("", caseOverrides(c));
    SimOptions options;
    options.fault = fault;
    const auto s = simulateScene(scene, options);
    v.samples = s->report["samples"].get<int64_t>();
    v.cycles = s->run.cycles;
    v.image_level = s->report.value("image_level", false);
    if (s->report.contains("space_leaping"))
      v.samples_leapt = s->report["space_leaping"]["array_samples_leapt"].get<int64_t>();
    if (!s->bit_exact) {
      v.kind = DiffVerdict::Kind::Mismatch;
      v.detail = fmt::format("{} ({} rays differ)", s->first_difference, s->differing_rays);
    } else if (simThreads > 1 && !fault) {
      options.threads = simThreads;
      const auto t = simulateScene(scene, options);
      std::string differs;
      if (t->run.cycles != s->run.cycles)
        differs = fmt::format("{} cycles against {}", t->run.cycles, s->run.cycles);
      else if (t->run.baseplane != s->run.baseplane)
        differs = "another baseplane";
      else
        for (const auto& [name, counter] : s->run.stats.counters())
          if (t->run.stats.counters().at(name).value() != counter.value()) {
            differs =
                fmt::format("{} = {} against {}", name, t->run.stats.counters().at(name).value(), counter.value());
            break;
          }
      if (!differs.empty()) {
        v.kind = DiffVerdict::Kind::Mismatch;
        v.detail = fmt::format("on {} threads: {}", simThreads, differs);
      }
    }
  } catch (const Error& e) {
    v.kind = DiffVerdict::Kind::Invalid;
    v.detail = e.what();
  } catch (const std::exception& e) {
    v.kind = DiffVerdict::Kind::Failure;
    v.detail = e.what();
  }
  return v;
}

namespace {

// Simpler neighbours of a case, most helpful first.
std::vector<DiffCase> simplerCases(const DiffCase& c) {
  std::vector<DiffCase> out;
  auto with = [&](auto change) {
    DiffCase s = c;
    change(s);
    out.push_back(s);
  };
  for (int p : {1, c.pes / 2, c.pes - 1})
    if (p >= 1 && p < c.pes) with([&](DiffCase& s) { s.pes = p; });
  for (int a = 0; a < 3; ++a)
    for (int n : {4, c.size[a] / 2, c.size[a] - 1})
      if (n >= 4 && n < c.size[a]) with([&](DiffCase& s) { s.size[a] = n; });
  for (int a = 0; a < 2; ++a)
    for (int n : {4, c.image[a] / 2})
      if (n >= 4 && n < c.image[a]) with([&](DiffCase& s) { s.image[a] = n; });
  if (!c.transfer.empty()) with([](DiffCase& s) { s.transfer.clear(); });
  int DiffCase::*widths[] = {&DiffCase::voxel_bits,     &DiffCase::weight_bits,  &DiffCase::color_bits,
                             &DiffCase::alpha_bits,     &DiffCase::buffer_bits,  &DiffCase::normal_bits,
                             &DiffCase::link_width,     &DiffCase::link_latency, &DiffCase::memory_latency,
                             &DiffCase::fifo_depth,     &DiffCase::outbox_depth, &DiffCase::link_queue_depth,
                             &DiffCase::link_word_bits, &DiffCase::buffer_ports};
  for (auto field : widths)
    if (c.*field) with([&](DiffCase& s) { s.*field = 0; });
  if (c.custom_light) with([](DiffCase& s) { s.custom_light = false; });
  if (c.early_termination != 0) with([](DiffCase& s) { s.early_termination = 0; });
  if (c.leap_block) with([](DiffCase& s) { s.leap_block = 0; });
  if (c.base_rate != 1) with([](DiffCase& s) { s.base_rate = 1; });
  if (c.look_jitter != glm::dvec3(0)) with([](DiffCase& s) { s.look_jitter = glm::dvec3(0); });
  if (c.across != glm::dvec2(0.5)) with([](DiffCase& s) { s.across = glm::dvec2(0.5); });
  for (glm::dvec3 up : {glm::dvec3(0, 1, 0), glm::dvec3(0, 0, 1), glm::dvec3(1, 0, 0)})
    if (c.up != up) with([&](DiffCase& s) { s.up = up; });
  if (c.fov_deg != 90) with([](DiffCase& s) { s.fov_deg = 90; });
  if (c.inside)
    with([](DiffCase& s) {
      s.inside_view = glm::dvec3(0);
      s.inside_view[s.axis] = s.positive ? 1 : -1;
    });
  if (c.ez != std::round(c.ez) && c.ez > 1) with([](DiffCase& s) { s.ez = std::round(s.ez); });
  if (c.generator != "impulse") with([](DiffCase& s) { s.generator = "impulse"; });
  if (c.generator == "checker" && c.cube > 1) with([](DiffCase& s) { s.cube = 1; });
  return out;
}

}  // namespace

DiffCase shrinkCase(const DiffCase& failing, const std::function<bool(const DiffCase&)>& stillFails, int maxTries) {
  DiffCase current = failing;
  int tries = 0;
  for (bool progress = true; progress && tries < maxTries;) {
    progress = false;
    for (const DiffCase& candidate : simplerCases(current)) {
      if (tries++ >= maxTries) break;
      if (stillFails(candidate)) {
        current = candidate;
        progress = true;
        break;
      }
    }
  }
  return current;
}

std::string describeCase(const DiffCase& c) {
  static const char* axes = "xyz";
  const std::string eye =
      c.inside ? fmt::format("eye inside at ({:.3g}, {:.3g}, {:.3g}) looking ({:.2g}, {:.2g}, {:.2g})", c.inside_at.x,
                             c.inside_at.y, c.inside_at.z, c.inside_view.x, c.inside_view.y, c.inside_view.z)
               : fmt::format("eye {} voxel outside {}{}", c.ez, c.positive ? '+' : '-', axes[c.axis]);
  std::string s =
      fmt::format("seed {}: {}x{}x{} {}, {} on {} PE{}, {}, fov {}, image {}x{}", c.seed, c.size.x, c.size.y, c.size.z,
                  c.generator, c.method, c.pes, c.pes == 1 ? "" : "s", eye, c.fov_deg, c.image.x, c.image.y);
  if (c.early_termination != 0) s += fmt::format(", early termination {}", c.early_termination);
  if (c.base_rate != 1) s += fmt::format(", base rate {}", c.base_rate);
  if (c.preint_bits) s += fmt::format(", pre-integrated ({} bits)", c.preint_bits);
  if (c.leap_block) s += fmt::format(", space leaping (blocks of {})", c.leap_block);
  if (c.weight_bits)
    s += fmt::format(", widths v{} w{} c{} a{} b{} n{}", c.voxel_bits, c.weight_bits, c.color_bits, c.alpha_bits,
                     c.buffer_bits, c.normal_bits);
  if (c.link_width)
    s += fmt::format(", link {}x{}b latency {} memory {} fifo {} outbox {} link queue {} ports {}", c.link_width,
                     c.link_word_bits, c.link_latency, c.memory_latency, c.fifo_depth, c.outbox_depth,
                     c.link_queue_depth, c.buffer_ports);
  return s;
}

}  // namespace ercube
