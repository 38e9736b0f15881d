#include "host/scene/scene.h"

#include <algorithm>
#include <cmath>
#include <fstream>
#include <map>
#include <set>
#include <sstream>

#include <fmt/format.h>
#include <glm/geometric.hpp>

#include "host/util/error.h"
#include "host/scene/arch.h"

namespace ercube {
namespace {

// Every key a scene may hold lives here, with its default. An [arch] table is passed through to
// the array model, which checks its own keys.
constexpr const char* kDefaultScene =
    R"toml(# ercube embedded default scene: the paper's antialiasing test volume (§3.2) as in Fig 6, left
[volume]
generator = "checker"     # checker | neuron | impulse | sphere | ramp, or give file = "..."
size = [256, 256, 256]    # generator size, or the dimensions of a raw file
cube = 5                  # checker subcube edge, voxels
type = "u8"               # raw files: u8 | u12 | u16 | f32
seed = 1                  # neuron generator
file = ""

[camera]
eye = [128.0, 128.0, -64.0] # voxel units; voxel centres on integer coordinates
look_at = [128.0, 128.0, 128.0]
up = [0.0, 1.0, 0.0]
fov_deg = 127.0           # full vertical field of view
image = [256, 256]
near = 1.0                # slices nearer to the eye than this (voxels, along the major axis) are clipped

[render]
method = "er-image"       # under | over | er | er-f2b | er-image | er-image-f2b | novins | er-box | over-bartlett
base_rate = 1.0           # rays per voxel at region rears
early_termination = 0.0   # er-f2b, er-image-f2b: stop rays at this opacity (0 = off)
classification = "post"   # post: a LUT entry per sample | preintegrated: per segment between samples
space_leaping = false     # skip blocks of arch.leap_block voxels whose densities all classify transparent (both models)
threads = 0               # 0 = all cores

[transfer]
# piecewise-linear density (0..1) -> r, g, b, a
points = [
  [0.00, 0.0, 0.0, 0.0, 0.0],
  [0.25, 0.0, 0.0, 0.0, 0.0],
  [0.40, 0.15, 0.30, 1.0, 0.85],
  [0.60, 0.55, 0.60, 0.9, 0.85],
  [0.90, 1.0, 1.0, 1.0, 0.9],
  [1.00, 1.0, 1.0, 1.0, 0.9],
]

[light]
direction = [0.3, 0.5, -1.0]  # toward the light, world coordinates
ambient = 0.25
diffuse = 0.65
specular = 0.35
shininess = 24.0

[datapath]
voxel_bits = 8
weight_bits = 8
color_bits = 8
alpha_bits = 12
buffer_bits = 16
normal_bits = 5
preint_bits = 8           # render.classification = "preintegrated": LUT index width (at most voxel_bits)

[reference]
supersample = 2
step = 0.25
filter = "box"   # box: the s x s rays inside the pixel, equal weights; gaussian: sigma 0.5 pixel over 2 x 2 pixels
integration = "segments"  # segments: exact along each step, density linear between samples | points
)toml";

// Every number in an array key (coordinates, directions, sizes) is finite and at most this in
// magnitude (docs/scene-format.md, "Limits"): beyond it double-precision ray set-up loses the voxel.
constexpr double kMaxCoordinate = 1e6;

// Which layer set each key of the merged table ("camera.eye" -> "-p camera.eye=[1,2,3]" or the
// file), while loadScene runs on this thread. An error that names the scene's own source then
// names the override or file that supplied the bad value instead (fuzz_scene found
// "<default>: camera.eye: ..." for a bad -p camera.eye).
struct Origins {
  std::map<std::string, std::string> bySource;
  const std::string* base = nullptr;  // Scene::source
};
thread_local Origins* tOrigins = nullptr;

// The layer that set `key` (or the table holding it), when `source` is the scene's own source.
std::string originOf(const std::string& source, const std::string& key) {
  if (!tOrigins || !tOrigins->base || source != *tOrigins->base) return source;
  for (std::string k = key;;) {
    if (auto it = tOrigins->bySource.find(k); it != tOrigins->bySource.end()) return it->second;
    const auto dot = k.rfind('.');
    if (dot == std::string::npos) return source;
    k.resize(dot);
  }
}

void recordOrigin(const std::string& key, const std::string& source) {
  if (!tOrigins) return;
  auto& m = tOrigins->bySource;
  for (auto it = m.lower_bound(key + "."); it != m.end() && it->first.starts_with(key + ".");) it = m.erase(it);
  m[key] = source;
}

// Messages are one line: a key, value or -p argument may hold newlines and other control
// characters (TOML "a\nb", a -p argument spanning lines), which are written as \n, \r, \xNN.
std::string oneLine(const std::string& s) {
  std::string out;
  for (const char c : s) {
    const auto u = static_cast<unsigned char>(c);
    if (c == '\n')
      out += "\\n";
    else if (c == '\r')
      out += "\\r";
    else if (u < 0x20 && c != '\t')
      out += fmt::format("\\x{:02x}", u);
    else
      out += c;
  }
  return out;
}

[[noreturn]] void fail(const std::string& source, const std::string& key, const std::string& what) {
  throw Error(oneLine(fmt::format("{}: {}: {}", originOf(source, key), key, what)));
}

std::string describe(const toml::node& n) {
  if (n.is_table()) return "a table";
  std::ostringstream os;
  n.visit([&](auto&& v) { os << v; });
  // toml++ may spread an array over lines (it does for one holding nan): messages are one line.
  std::string one;
  for (char c : os.str()) {
    if (c == '\n' || ((c == ' ' || c == '\t') && !one.empty() && (one.back() == ' ' || one.back() == '['))) continue;
    one += c;
  }
  return one;
}

// Writes every leaf of `from` into `into`, reporting keys the defaults do not have.
void mergeInto(toml::table& into, const toml::table& from, const std::string& source, const std::string& prefix,
               bool checkKnown) {
  for (auto&& [k, v] : from) {
    const std::string key = prefix.empty() ? std::string(k.str()) : prefix + "." + std::string(k.str());
    // No scene or [arch] key has control characters, and a NUL would cut std::exception::what()
    // short ("<default>: arch.\x02" was all fuzz_scene got back for a key "\x02\0\0\0pes").
    if (std::any_of(k.str().begin(), k.str().end(),
                    [](char c) { return static_cast<unsigned char>(c) < 0x20 || c == 0x7f; }))
      fail(source, key, "expected a key without control characters");
    toml::node* existing = into.get(k.str());
    if (prefix.empty() && k.str() == "arch") {
      if (!v.is_table()) fail(source, key, "expected a table");
      if (!existing) into.insert("arch", toml::table{});
      mergeInto(*into.get_as<toml::table>("arch"), *v.as_table(), source, key, false);
      continue;
    }
    if (checkKnown && !existing) {
      std::string known;
      std::vector<std::string> names;
      for (auto&& [kk, _] : into) {
        known += (known.empty() ? "" : ", ") + std::string(kk.str());
        names.emplace_back(kk.str());
      }
      if (prefix.empty()) names.emplace_back("arch");
      fail(source, key,
           fmt::format("unknown key{} (known here: {}{})",
                       didYouMean(std::string(k.str()), names, prefix.empty() ? "" : prefix + "."), known,
                       prefix.empty() ? ", arch" : ""));
    }
    if (v.is_table() && existing && existing->is_table()) {
      mergeInto(*existing->as_table(), *v.as_table(), source, key, checkKnown);
    } else if (v.is_table() != (existing && existing->is_table()) && checkKnown) {
      fail(source, key, existing->is_table() ? "expected a table" : "expected a value, got a table");
    } else {
      into.insert_or_assign(k.str(), v);
      recordOrigin(key, source);
    }
  }
}

// Parses the value of an override "a.b.c=value": TOML syntax, or a bare word as a string.
toml::table overrideTable(const std::string& spec) {
  if (spec.find_first_of("\n\r") != std::string::npos)
    throw Error(fmt::format("-p {}: expected key=value on one line", oneLine(spec)), kExitUsage);
  const auto eq = spec.find('=');
  if (eq == std::string::npos || eq == 0)
    throw Error(fmt::format("-p {}: expected key=value, e.g. -p camera.eye=[128,128,-64]", oneLine(spec)), kExitUsage);
  // Spaces around the key are the shell's quoting, not part of it ("-p ' camera.fov_deg=60'").
  std::string key = spec.substr(0, eq);
  const std::string text = spec.substr(eq + 1);
  key.erase(0, key.find_first_not_of(" \t"));
  key.erase(key.find_last_not_of(" \t") + 1);
  if (key.empty())
    throw Error(fmt::format("-p {}: expected key=value, e.g. -p camera.eye=[128,128,-64]", oneLine(spec)), kExitUsage);
  toml::table value;
  try {
    value = toml::parse(std::string_view("v = " + text));
  } catch (const toml::parse_error&) {
    value = toml::table{{"v", text}};
  }
  // Build the nested table a.b.c = value.
  std::vector<std::string> parts;
  std::stringstream ss(key);
  for (std::string p; std::getline(ss, p, '.');) {
    if (p.empty()) throw Error(fmt::format("-p {}: empty key component", oneLine(spec)), kExitUsage);
    parts.push_back(p);
  }
  toml::table leaf;
  leaf.insert("__v", *value.get("v"));
  toml::table root;
  toml::table* cur = &root;
  for (size_t i = 0; i + 1 < parts.size(); ++i) {
    cur->insert(parts[i], toml::table{});
    cur = cur->get_as<toml::table>(parts[i]);
  }
  cur->insert(parts.back(), *leaf.get("__v"));
  return root;
}

// Typed readers with one-line errors naming the key.
struct Reader {
  const toml::table& t;
  const std::string& source;

  const toml::node& node(const std::string& key) const {
    auto n = t.at_path(key);
    if (!n) fail(source, key, "missing");
    return *n.node();
  }
  double number(const std::string& key, double lo, double hi, bool openLo = false) const {
    const auto& n = node(key);
    if (!n.is_number()) fail(source, key, fmt::format("expected a number, got {}", describe(n)));
    const double v = n.value<double>().value();
    if (!(openLo ? v > lo : v >= lo) || v > hi || !std::isfinite(v))
      fail(source, key, fmt::format("expected a number in {}{}, {}], got {}", openLo ? "(" : "[", lo, hi, v));
    return v;
  }
  int integer(const std::string& key, int lo, int hi) const {
    const auto& n = node(key);
    if (!n.is_integer()) fail(source, key, fmt::format("expected an integer, got {}", describe(n)));
    const int64_t v = n.value<int64_t>().value();
    if (v < lo || v > hi) fail(source, key, fmt::format("expected an integer in [{}, {}], got {}", lo, hi, v));
    return static_cast<int>(v);
  }
  bool boolean(const std::string& key) const {
    const auto& n = node(key);
    if (!n.is_boolean()) fail(source, key, fmt::format("expected true or false, got {}", describe(n)));
    return n.value<bool>().value();
  }
  std::string string(const std::string& key) const {
    const auto& n = node(key);
    if (!n.is_string()) fail(source, key, fmt::format("expected a string, got {}", describe(n)));
    return n.value<std::string>().value();
  }
  std::vector<double> numbers(const std::string& key, size_t count) const {
    const auto& n = node(key);
    const auto* a = n.as_array();
    if (!a || a->size() != count)
      fail(source, key, fmt::format("expected an array of {} numbers, got {}", count, describe(n)));
    std::vector<double> out;
    for (auto&& e : *a) {
      if (!e.is_number()) fail(source, key, fmt::format("expected numbers, got {}", describe(n)));
      const double v = e.value<double>().value();
      if (!std::isfinite(v) || std::abs(v) > kMaxCoordinate)
        fail(source, key,
             fmt::format("expected finite numbers of magnitude at most {:g}, got {}", kMaxCoordinate, describe(n)));
      out.push_back(v);
    }
    return out;
  }
  glm::dvec3 vec3(const std::string& key) const {
    auto v = numbers(key, 3);
    return {v[0], v[1], v[2]};
  }
};

// [volume]: a generator or a file, its size, type and seed.
void validateVolume(Scene& s, const Reader& r) {
  s.volume.generator = r.string("volume.generator");
  s.volume.file = r.string("volume.file");
  if (!s.volume.file.empty() && s.source != "<default>" && s.volume.file.is_relative()) {
    // Relative volume paths are relative to the scene file.
    const auto base = std::filesystem::path(s.source).parent_path();
    if (!std::filesystem::exists(s.volume.file) && std::filesystem::exists(base / s.volume.file))
      s.volume.file = base / s.volume.file;
  }
  if (!s.volume.file.empty()) {
    std::error_code ec;
    if (!std::filesystem::exists(s.volume.file, ec))
      throw Error(fmt::format("{}: volume.file: {}: no such file or folder", originOf(s.source, "volume.file"),
                              oneLine(s.volume.file.string())),
                  kExitNoInput);
    s.volume.generator.clear();
  }
  // The defaults name a generator, so both are empty only when a layer set volume.generator to
  // "": that layer takes the blame (found by fuzz_scene, corpus/fuzz_scene/override-empty-generator).
  if (s.volume.generator.empty() && s.volume.file.empty())
    fail(s.source, "volume.generator",
         "expected checker, neuron, impulse or sphere (or a volume.file), got an empty string");
  if (!s.volume.generator.empty()) {
    const std::vector<std::string> names(std::begin(kVolumeGenerators), std::end(kVolumeGenerators));
    if (std::find(names.begin(), names.end(), s.volume.generator) == names.end())
      fail(s.source, "volume.generator",
           fmt::format("expected checker, neuron, impulse or sphere, got \"{}\"{}", s.volume.generator,
                       didYouMean(s.volume.generator, names)));
  }
  const auto size = r.numbers("volume.size", 3);
  for (int i = 0; i < 3; ++i)
    if (size[i] < 2 || size[i] != std::floor(size[i]))
      fail(s.source, "volume.size", fmt::format("expected three integers in [2, 4096], got {}", size[i]));
  if (!s.volume.generator.empty()) {
    // A generated volume is allocated whole: refuse a size the memory limit does not allow before
    // anything is allocated (2 bytes per voxel, 6 for the neuron's float densities).
    const double voxels = size[0] * size[1] * size[2];
    if (voxels > double(kMaxVolumeVoxels))
      fail(s.source, "volume.size",
           fmt::format(
               "{:.0f} x {:.0f} x {:.0f} = {:.4g} voxels exceeds the memory limit of {} voxels (kMaxVolumeVoxels, "
               "docs/scene-format.md)",
               size[0], size[1], size[2], voxels, kMaxVolumeVoxels));
  }
  for (int i = 0; i < 3; ++i) {
    if (size[i] > 4096)
      fail(s.source, "volume.size", fmt::format("expected three integers in [2, 4096], got {}", size[i]));
    s.volume.size[i] = static_cast<int>(size[i]);
  }
  s.volume.cube = r.integer("volume.cube", 1, 4096);
  s.volume.type = r.string("volume.type");
  if (s.volume.type != "u8" && s.volume.type != "u12" && s.volume.type != "u16" && s.volume.type != "f32")
    fail(s.source, "volume.type",
         fmt::format("expected \"u8\", \"u12\", \"u16\" or \"f32\", got \"{}\"", s.volume.type));
  s.volume.seed = static_cast<unsigned>(r.integer("volume.seed", 0, 1 << 30));
}

// [camera]: eye, look-at, up, field of view, near plane and image size.
void validateCamera(Scene& s, const Reader& r) {
  s.camera.eye = r.vec3("camera.eye");
  s.camera.look_at = r.vec3("camera.look_at");
  s.camera.up = r.vec3("camera.up");
  const glm::dvec3 view = s.camera.look_at - s.camera.eye;
  if (glm::length(view) < 1e-9)
    fail(s.source, "camera.look_at",
         fmt::format("expected a point other than camera.eye, got [{}, {}, {}] for both", s.camera.eye.x,
                     s.camera.eye.y, s.camera.eye.z));
  // The same test cameraBasis makes, relative to the lengths: up must give the image a "right".
  if (glm::length(glm::cross(s.camera.up, view)) <= 1e-9 * glm::length(s.camera.up) * glm::length(view))
    fail(s.source, "camera.up",
         fmt::format(
             "expected a vector not parallel to the view direction look_at - eye = [{}, {}, {}], got [{}, {}, {}]",
             view.x, view.y, view.z, s.camera.up.x, s.camera.up.y, s.camera.up.z));
  s.camera.fov_deg = r.number("camera.fov_deg", 0, 179, true);
  s.camera.near = r.number("camera.near", 0.25, 1e6);
  const auto img = r.numbers("camera.image", 2);
  for (int i = 0; i < 2; ++i) {
    if (img[i] < 1 || img[i] > 16384 || img[i] != std::floor(img[i]))
      fail(s.source, "camera.image", fmt::format("expected two integers in [1, 16384], got {}", img[i]));
    s.camera.image[i] = static_cast<int>(img[i]);
  }
  if (int64_t(s.camera.image.x) * s.camera.image.y > kMaxImagePixels)
    fail(
        s.source, "camera.image",
        fmt::format("{} x {} = {} pixels exceeds the memory limit of {} pixels (kMaxImagePixels, docs/scene-format.md)",
                    s.camera.image.x, s.camera.image.y, int64_t(s.camera.image.x) * s.camera.image.y, kMaxImagePixels));
}

// [render]: method, base rate, termination, threads, classification, leaping.
void validateRender(Scene& s, const Reader& r) {
  s.render.method = parseMethod(r.string("render.method"), originOf(s.source, "render.method") + ": render.method");
  s.render.base_rate = r.number("render.base_rate", 0.125, 8);
  s.render.early_termination = r.number("render.early_termination", 0, 1);
  s.render.threads = r.integer("render.threads", 0, 256);
  const std::string classification = r.string("render.classification");
  if (classification == "post")
    s.render.classification = Classification::Post;
  else if (classification == "preintegrated")
    s.render.classification = Classification::Preintegrated;
  else
    fail(s.source, "render.classification",
         fmt::format("expected \"post\" or \"preintegrated\", got \"{}\"", classification));
  if (s.render.classification == Classification::Preintegrated && s.render.method == Method::Novins)
    fail(s.source, "render.classification",
         "\"preintegrated\" is built for the slice-order methods (under, over, er, er-f2b, er-box), not novins");
  s.render.space_leaping = r.boolean("render.space_leaping");
  // A transparent segment still moves the ray's last index on, and that needs its density: a
  // pre-integrated sample cannot be skipped unseen. Novins walks rays in image order, not slices.
  if (s.render.space_leaping && s.render.classification == Classification::Preintegrated)
    fail(s.source, "render.space_leaping",
         "expected false with render.classification = \"preintegrated\" (a skipped segment would lose its ray's last "
         "index)");
  if (s.render.space_leaping && s.render.method == Method::Novins)
    fail(s.source, "render.space_leaping",
         "expected false with render.method = \"novins\" (leaping is built for the slice-order methods)");
}

// [transfer]: the transfer function's points, in increasing density.
void validateTransfer(Scene& s) {
  const auto* pts = s.resolved.at_path("transfer.points").as_array();
  if (!pts || pts->size() < 2)
    fail(s.source, "transfer.points", "expected an array of at least two [density, r, g, b, a]");
  s.transfer.clear();
  for (auto&& p : *pts) {
    const auto* a = p.as_array();
    if (!a || a->size() != 5)
      fail(s.source, "transfer.points", fmt::format("expected [density, r, g, b, a], got {}", describe(p)));
    double v[5];
    for (int i = 0; i < 5; ++i) {
      auto x = (*a)[i].value<double>();
      if (!x || !(*x >= 0 && *x <= 1))  // NaN fails too
        fail(s.source, "transfer.points", fmt::format("expected numbers in [0, 1], got {}", describe(p)));
      v[i] = *x;
    }
    if (!s.transfer.empty() && v[0] < s.transfer.back().density)
      fail(s.source, "transfer.points", "expected densities in increasing order");
    s.transfer.push_back({v[0], {v[1], v[2], v[3], v[4]}});
  }
}

// [light]: direction and the Phong coefficients.
void validateLight(Scene& s, const Reader& r) {
  s.light.direction = r.vec3("light.direction");
  if (glm::dvec3(0) == s.light.direction) fail(s.source, "light.direction", "expected a non-zero vector");
  s.light.ambient = r.number("light.ambient", 0, 1);
  s.light.diffuse = r.number("light.diffuse", 0, 1);
  s.light.specular = r.number("light.specular", 0, 1);
  s.light.shininess = r.number("light.shininess", 0, 1000);
}

// [datapath]: the fixed-point widths.
void validateDatapath(Scene& s, const Reader& r) {
  s.datapath.voxel_bits = r.integer("datapath.voxel_bits", 8, 16);  // what the generators and readers take
  s.datapath.weight_bits = r.integer("datapath.weight_bits", 1, 15);
  s.datapath.color_bits = r.integer("datapath.color_bits", 4, 16);
  s.datapath.alpha_bits = r.integer("datapath.alpha_bits", 4, 16);
  s.datapath.buffer_bits = r.integer("datapath.buffer_bits", 8, 24);
  s.datapath.normal_bits = r.integer("datapath.normal_bits", 1, 8);
  if (s.datapath.buffer_bits < s.datapath.color_bits || s.datapath.buffer_bits < s.datapath.alpha_bits)
    fail(s.source, "datapath.buffer_bits", "expected at least color_bits and alpha_bits");
  // 0 means post-classification everywhere downstream; the frame caps it at the volume's width.
  const int preintBits = r.integer("datapath.preint_bits", 2, 10);  // 10: a 1 M-entry LUT, built in about 10 s
  s.datapath.preint_bits = s.render.classification == Classification::Preintegrated ? preintBits : 0;
}

// [reference]: the double-precision reference's sampling, filter and integration.
void validateReference(Scene& s, const Reader& r) {
  s.reference.supersample = r.integer("reference.supersample", 1, 8);
  s.reference.step = r.number("reference.step", 0.01, 1);
  const std::string filter = r.string("reference.filter");
  if (filter == "box")
    s.reference.filter = ReferenceFilter::Box;
  else if (filter == "gaussian")
    s.reference.filter = ReferenceFilter::Gaussian;
  else
    fail(s.source, "reference.filter", fmt::format("expected \"box\" or \"gaussian\", got \"{}\"", filter));
  const std::string integration = r.string("reference.integration");
  if (integration == "segments")
    s.reference.segments = true;
  else if (integration == "points")
    s.reference.segments = false;
  else
    fail(s.source, "reference.integration",
         fmt::format("expected \"segments\" or \"points\", got \"{}\"", integration));
}

// [arch]: the array model's parameters, checked here too so that a typo fails every command.
void validateArch(Scene& s) {
  if (auto* arch = s.resolved.get_as<toml::table>("arch")) s.arch = *arch;
  // archParams names the scene's source; name the layer (file or -p) that set the [arch] key.
  try {
    (void)archParams(s);
  } catch (const Error& e) {
    // The message is "SOURCE: arch.KEY[.SUB]: ..."; a quoted key may itself hold ':' or '.', so
    // the key is the longest recorded [arch] key the message starts with.
    const std::string m = e.what(), prefix = s.source + ": arch.";
    if (!m.starts_with(prefix) || !tOrigins) throw;
    const size_t at = s.source.size() + 2;
    std::string key;
    for (const auto& [k, from] : tOrigins->bySource)
      if (k.starts_with("arch.") && k.size() > key.size() && m.size() > at + k.size() &&
          m.compare(at, k.size(), k) == 0 && (m[at + k.size()] == ':' || m[at + k.size()] == '.'))
        key = k;
    if (key.empty()) throw;
    throw Error(oneLine(originOf(s.source, key) + m.substr(s.source.size())), e.exitCode());
  }
}

// Every key of the resolved scene, table by table, in the order the errors are reported.
void validate(Scene& s) {
  const Reader r{s.resolved, s.source};
  validateVolume(s, r);
  validateCamera(s, r);
  validateRender(s, r);
  validateTransfer(s);
  validateLight(s, r);
  validateDatapath(s, r);
  validateReference(s, r);
  validateArch(s);
}

}  // namespace

Method parseMethod(const std::string& name, const std::string& where) {
  for (Method m : {Method::Under, Method::Over, Method::Er, Method::ErFrontToBack, Method::Novins, Method::ErBox,
                   Method::ErImage, Method::ErImageFrontToBack, Method::OverBartlett})
    if (methodName(m) == name) return m;
  throw Error(
      fmt::format("{}: expected one of under, over, er, er-f2b, novins, er-box, er-image, er-image-f2b, "
                  "over-bartlett, got \"{}\"",
                  where, oneLine(name)));
}

const char* defaultSceneToml() { return kDefaultScene; }

Scene loadScene(const std::filesystem::path& file, const std::vector<std::string>& overrides) {
  Scene s;
  s.resolved = toml::parse(std::string_view(kDefaultScene), std::string_view("<default>"));
  s.source = "<default>";
  Origins origins{{}, &s.source};
  tOrigins = &origins;
  struct Reset {
    ~Reset() { tOrigins = nullptr; }
  } reset;
  if (!file.empty()) {
    s.source = file.string();
    std::error_code ec;
    if (std::filesystem::is_directory(file, ec))
      throw Error(fmt::format("{}: cannot open scene file: is a folder", file.string()), kExitNoInput);
    std::ifstream in(file);
    if (!in)
      throw Error(fmt::format("{}: cannot open scene file{}", file.string(),
                              std::filesystem::exists(file, ec) ? " (unreadable)" : ": no such file"),
                  kExitNoInput);
    std::stringstream text;
    text << in.rdbuf();
    toml::table t;
    try {
      t = toml::parse(text.str(), file.string());
    } catch (const toml::parse_error& e) {
      throw Error(oneLine(
          fmt::format("{}:{}:{}: {}", file.string(), e.source().begin.line, e.source().begin.column, e.description())));
    }
    mergeInto(s.resolved, t, s.source, "", true);
  }
  for (const auto& o : overrides) mergeInto(s.resolved, overrideTable(o), "-p " + o, "", true);
  validate(s);
  return s;
}

std::string toToml(const Scene& scene) {
  // [arch] with every key of the declaration (host/scene/arch.cpp), the defaults filled in.
  toml::table resolved = scene.resolved;
  if (!resolved.contains("arch")) resolved.insert("arch", toml::table{});
  toml::table& arch = *resolved.get_as<toml::table>("arch");
  const rtl::ArchParams defaults;
  for (const ArchKey& k : archKeys()) {
    if (arch.contains(k.name)) continue;
    if (!k.special.empty())
      arch.insert(k.name, k.special);
    else
      arch.insert(k.name, int64_t(k.get(defaults)));
  }
  std::ostringstream os;
  os << "# resolved ercube scene (defaults + " << scene.source << " + overrides)\n" << resolved << "\n";
  return os.str();
}

}  // namespace ercube
