#pragma once
// Differential testing at scale (docs/verification.md): random small scenes run through the array
// and the golden model, compared bit for bit. A case is kept as parameters relative to its volume
// (the eye's distance to a face, its position across the face as a fraction of the volume), so a
// failing case can be shrunk -- smaller volume, fewer PEs, default widths -- and stay a valid scene.
#include <array>
#include <cstdint>
#include <functional>
#include <optional>
#include <string>
#include <vector>

#include <glm/vec2.hpp>
#include <glm/vec3.hpp>

#include "rtl_model/array.h"

namespace ercube {

struct DiffCase {
  uint64_t seed = 0;  // the seed randomCase() drew it from
  // [volume]
  glm::ivec3 size{8, 8, 8};
  std::string generator = "checker";  // checker | neuron | impulse | sphere
  int cube = 2;                       // checker subcube edge
  unsigned neuron_seed = 1;
  // [camera]: the eye sits `ez` voxels outside the face of `axis` (the +side when `positive`),
  // at `across` (fractions of the volume's extent on the other two axes, in axis order), looking at
  // the centre moved by `look_jitter` (fractions of the extent).
  int axis = 2;
  bool positive = false;
  double ez = 4;
  glm::dvec2 across{0.5, 0.5};
  glm::dvec3 look_jitter{0, 0, 0};
  glm::dvec3 up{0, 1, 0};
  // er-image only: the eye inside the volume at `inside_at` (fractions of the extent), looking
  // along `inside_view`; axis, positive, ez, across and look_jitter are then unused.
  bool inside = false;
  glm::dvec3 inside_at{0.5, 0.5, 0.5};
  glm::dvec3 inside_view{0, 0, 1};
  double fov_deg = 90;
  glm::ivec2 image{16, 16};
  // [render]
  std::string method = "er";  // under | over | er | er-f2b | er-image | er-image-f2b
  double early_termination = 0;
  double base_rate = 1;
  // [transfer]: empty keeps the default
  std::vector<std::array<double, 5>> transfer;
  // [datapath]: 0 keeps the default
  int voxel_bits = 0, weight_bits = 0, color_bits = 0, alpha_bits = 0, buffer_bits = 0, normal_bits = 0;
  int preint_bits = 0;  // > 0: pre-integrated classification with this LUT index width
  int leap_block = 0;   // > 0: render.space_leaping, with blocks of this edge (voxels)
  // [light]: keeps the default unless set
  bool custom_light = false;
  glm::dvec3 light_direction{0.3, 0.5, -1};
  double ambient = 0.25, diffuse = 0.65, specular = 0.35, shininess = 24;
  // [arch]: 0 keeps the default
  int pes = 1;
  int link_width = 0, link_latency = 0, memory_latency = 0, fifo_depth = 0;
  int outbox_depth = 0, link_queue_depth = 0, link_word_bits = 0, buffer_ports = 0;
};

// Predicted samples (Eqs. 10-12 on the widest side) a random case may ask for: about a second of
// simulation at most.
inline constexpr double kCaseSampleBudget = 1.5e6;

// The case drawn from `seed`: the same on every machine (own integer and real draws over
// std::mt19937_64, whose sequence the standard fixes).
DiffCase randomCase(uint64_t seed);

// The case as -p overrides of the embedded default scene (render.threads = 1).
std::vector<std::string> caseOverrides(const DiffCase& c);

struct DiffVerdict {
  enum class Kind { Match, Mismatch, Failure, Invalid } kind = Kind::Match;
  std::string detail;  // first difference, the failure's message, or why the scene is invalid
  int64_t samples = 0;
  uint64_t cycles = 0;
  bool image_level = false;   // er-image whose front level ran at the image's density
  int64_t samples_leapt = 0;  // space leaping: samples the array did not take
  bool failed() const { return kind == Kind::Mismatch || kind == Kind::Failure; }
};

// Runs the case through the array and the golden model. Invalid: the scene was refused (an
// ercube::Error while loading); Failure: anything else thrown (a deadlock, an internal error).
// With simThreads > 1 the array also runs on that many threads, and a difference from the
// single-threaded run (cycles, counters or baseplane) is a mismatch.
DiffVerdict runCase(const DiffCase& c, const std::optional<rtl::FaultSpec>& fault = std::nullopt,
                    unsigned simThreads = 1);

// Greedy shrinking: tries simpler variants (fewer PEs, smaller volume and image, default
// transfer function, widths, light and arch keys) and keeps each one for which `stillFails`
// holds, until none helps or `maxTries` variants have been tried.
DiffCase shrinkCase(const DiffCase& failing, const std::function<bool(const DiffCase&)>& stillFails,
                    int maxTries = 300);

// A one-line description of a case ("seed 17: 12x30x7 neuron, er-f2b on 5 PEs, eye 0.41 voxel
// outside -y, fov 143").
std::string describeCase(const DiffCase& c);

}  // namespace ercube
