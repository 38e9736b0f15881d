// Pre-integrated classification (render.classification = "preintegrated", docs/numerics.md): the
// segment table against a brute-force integral, its diagonal against post-classification, the
// order of front and back, the thin-shell hard case it exists for (against the reference), the
// array bit-exact on every method, and a fault in a ray's carried index caught by the check.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <string>
#include <vector>

#include "host/util/error.h"
#include "host/golden/golden.h"
#include "host/driver/run.h"
#include "host/scene/scene.h"
#include "host/frame/tables.h"
#include "rtl_model/storage.h"

namespace ercube {
namespace {

namespace fs = std::filesystem;

// Knots chosen so that no entry of the 8-bit tables lands on a rounding tie (an x.5 code).
const std::vector<TransferPoint> kRamps = {{0.0, {0, 0, 0, 0}},
                                           {0.2037, {1, 0, 0, 0.0537}},
                                           {0.5011, {0, 1, 0, 0.6137}},
                                           {0.7019, {0, 0, 1, 1.0}},
                                           {1.0, {1, 1, 1, 0.3137}}};

// The segment integral by a plain Riemann sum of a million steps straight from the transfer
// function: what SegmentIntegrator must agree with.
glm::dvec4 bruteForce(const std::vector<TransferPoint>& tf, double front, double back, double length) {
  const int steps = 1000000;
  const double dx = length / steps;
  glm::dvec3 colour(0);
  double transparency = 1;
  for (int i = 0; i < steps; ++i) {
    const double d = front + (back - front) * (i + 0.5) / steps;
    const glm::dvec4 c = evalTransfer(tf, d);
    const double a = 1 - std::exp(std::log1p(-std::min(c.a, 1 - 1e-9)) * dx);
    colour += transparency * a * glm::dvec3(c);
    transparency *= 1 - a;
  }
  return {colour, 1 - transparency};
}

TEST(Preintegrated, SegmentsAgreeWithABruteForceIntegral) {
  const SegmentIntegrator integrator(kRamps);
  for (auto [f, b, len] :
       {std::tuple{0.1, 0.9, 1.0}, {0.9, 0.1, 1.0}, {0.3, 0.35, 0.25}, {0.65, 0.75, 2.0}, {0.0, 1.0, 1.0}}) {
    SCOPED_TRACE(fmt::format("{} -> {} over {}", f, b, len));
    const glm::dvec4 got = integrator.integrate(f, b, len), want = bruteForce(kRamps, f, b, len);
    for (int k = 0; k < 4; ++k) EXPECT_NEAR(got[k], want[k], 2e-3) << "channel " << k;
  }
}

TEST(Preintegrated, ADensityOnItsOwnIsItsPostClassification) {
  num::Datapath dp;
  dp.preint_bits = 8;
  const PreintegratedLut pre = buildPreintegratedLut(kRamps, dp);
  const ClassificationLut post = buildClassificationLut(kRamps, dp);
  ASSERT_EQ(pre.size, 256);
  for (int d = 0; d < 256; ++d) {
    const glm::dvec4 tf = evalTransfer(kRamps, d / 255.0);
    const glm::dvec4 e = pre.exact[size_t(d) * 256 + size_t(d)];
    EXPECT_NEAR(e.a, std::min(tf.a, 1 - 1e-9), 1e-12) << d;
    for (int k = 0; k < 3; ++k) EXPECT_NEAR(e[k], tf[k] * e.a, 1e-12) << d;
    EXPECT_EQ(pre.rgba[size_t(d) * 256 + size_t(d)], post.rgba[size_t(d)]) << d;  // colour and opacity
  }
}

TEST(Preintegrated, TheFrontOfASegmentHidesItsBack) {
  // Red and nearly opaque below 0.5, blue and nearly opaque above: a segment shows the colour of
  // its front end, and the table is not symmetric.
  const std::vector<TransferPoint> tf = {
      {0.0, {1, 0, 0, 0.99}}, {0.49, {1, 0, 0, 0.99}}, {0.51, {0, 0, 1, 0.99}}, {1.0, {0, 0, 1, 0.99}}};
  num::Datapath dp;
  dp.preint_bits = 6;
  const PreintegratedLut lut = buildPreintegratedLut(tf, dp);
  const glm::dvec4 redFront = lut.exact[size_t(5) * 64 + 58], blueFront = lut.exact[size_t(58) * 64 + 5];
  EXPECT_GT(redFront.r, 0.8);
  EXPECT_LT(redFront.b, 0.2);
  EXPECT_GT(blueFront.b, 0.8);
  EXPECT_LT(blueFront.r, 0.2);
  EXPECT_NEAR(redFront.a, blueFront.a, 1e-9);  // opacity does not depend on the order
}

// The thin shell of docs/numerics.md ("Hard cases"): 64^3, a 64 x 64 image, under a second.
Scene thinShell(const std::string& classification) {
  return loadScene(fs::path(ERCUBE_SOURCE_DIR) / "traces/scenes/hard/thin-shell.toml",
                   {"render.classification=\"" + classification + "\"", "render.threads=2"});
}

TEST(Preintegrated, TheThinShellIsDrawnWhereSamplesMissIt) {
  const auto post = renderScene(thinShell("post"), true);
  const auto pre = renderScene(thinShell("preintegrated"), true);
  const double postRmse = post->report["error"]["rmse"].get<double>(),
               preRmse = pre->report["error"]["rmse"].get<double>();
  RecordProperty("rmse_post", std::to_string(postRmse));
  RecordProperty("rmse_preintegrated", std::to_string(preRmse));
  EXPECT_EQ(pre->golden.counts.samples, post->golden.counts.samples);  // the same samples
  EXPECT_GT(postRmse, 20.0);  // the case is hard: post-classification misses the shell
  EXPECT_LT(preRmse, 2.5);    // the target on this scene
}

TEST(Preintegrated, TheReferenceConvergesOnTheThinShell) {
  // Segments converge as the step shrinks; point samples at the default step do not.
  auto withStep = [](const char* integration, double step) {
    return renderScene(
        loadScene(fs::path(ERCUBE_SOURCE_DIR) / "traces/scenes/hard/thin-shell.toml",
                  {std::string("reference.integration=\"") + integration + "\"", fmt::format("reference.step={}", step),
                   "reference.supersample=1", "render.threads=2"}),
        true);
  };
  auto grey = [](const ReferenceImage& r) {
    std::vector<float> v(size_t(r.image.spec().width) * r.image.spec().height * 3);
    r.image.get_pixels(r.image.roi(), OIIO::TypeDesc::FLOAT, v.data());
    return v;
  };
  auto rmse = [](const std::vector<float>& a, const std::vector<float>& b) {
    double s = 0;
    for (size_t i = 0; i < a.size(); ++i) s += (a[i] - b[i]) * (a[i] - b[i]);
    return 255 * std::sqrt(s / double(a.size()));
  };
  const auto fine = grey(*withStep("segments", 0.05)->reference);
  const double segments = rmse(grey(*withStep("segments", 0.25)->reference), fine);
  const double points = rmse(grey(*withStep("points", 0.25)->reference), fine);
  RecordProperty("segments_step_0.25", std::to_string(segments));
  RecordProperty("points_step_0.25", std::to_string(points));
  EXPECT_LT(segments, 0.5);
  EXPECT_GT(points, 5 * segments);
}

std::vector<std::string> smallPreintegrated(const std::string& method) {
  std::vector<std::string> o = {"volume.generator=\"neuron\"",
                                "volume.size=[20,18,22]",
                                "camera.eye=[9.5,8.5,-5]",
                                "camera.look_at=[9.5,8.5,11]",
                                "camera.fov_deg=100",
                                "camera.image=[24,24]",
                                "render.threads=1",
                                "render.classification=\"preintegrated\"",
                                "datapath.preint_bits=6",
                                "arch.pes=5"};
  if (method == "er-f2b-et") {
    o.push_back("render.method=\"er-f2b\"");
    o.push_back("render.early_termination=0.8");
  } else {
    o.push_back("render.method=\"" + method + "\"");
  }
  return o;
}

TEST(Preintegrated, TheArrayIsBitExactOnEveryMethod) {
  for (const std::string method : {"under", "over", "er", "er-f2b", "er-f2b-et"}) {
    SCOPED_TRACE(method);
    const auto s = simulateScene(loadScene("", smallPreintegrated(method)), SimOptions{});
    EXPECT_TRUE(s->bit_exact) << s->first_difference;
    // Every sample's segment is looked up once, where it is composited.
    uint64_t reads = 0, composited = 0;
    for (const auto& [name, c] : s->run.stats.counters()) {
      if (name.ends_with(".preint_lut_reads")) reads += c.value();
      if (name.ends_with(".composite.samples")) composited += c.value();
    }
    EXPECT_GT(reads, 0u);
    if (method != "er-f2b-et")
      EXPECT_EQ(reads, composited);
    else
      EXPECT_LE(reads, composited);  // a terminated ray looks nothing up
  }
}

TEST(Preintegrated, AFlippedIndexIsCaught) {
  // The carried index decides the next segment's entry: a flipped bit must change the frame.
  const Scene scene = loadScene("", smallPreintegrated("er"));
  bool detected = false;
  for (int skip = 0; skip < 8 && !detected; ++skip) {
    SimOptions o;
    o.fault = rtl::FaultSpec{rtl::FaultSpec::Where::LinkIndex, 0, -1};
    o.fault->skip = skip;
    detected = simulateScene(scene, o)->fault_outcome == "detected";
  }
  EXPECT_TRUE(detected);
  // Post-classification has no index: the site is refused, naming the key that would give one.
  SimOptions o;
  o.fault = rtl::FaultSpec{rtl::FaultSpec::Where::LinkIndex, 0, -1};
  try {
    simulateScene(loadScene("", {"volume.size=[8,8,8]", "camera.eye=[4,4,-8]", "camera.look_at=[4,4,4]"}), o);
    FAIL() << "no error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("render.classification"), std::string::npos) << e.what();
  }
}

TEST(Preintegrated, StorageAndLinksCountTheIndex) {
  num::Datapath dp;
  EXPECT_EQ(rtl::compositeEntryBytes(dp), 8u);
  EXPECT_EQ(rtl::accumulatorEntryBytes(dp), 10u);
  dp.preint_bits = 8;
  EXPECT_EQ(rtl::compositeEntryBytes(dp), 9u);
  EXPECT_EQ(rtl::accumulatorEntryBytes(dp), 12u);
  const auto post = simulateScene(loadScene("", {"volume.size=[16,16,16]", "camera.eye=[8,8,-8]",
                                                 "camera.look_at=[8,8,8]", "camera.image=[16,16]", "arch.pes=4"}),
                                  SimOptions{});
  const auto pre =
      simulateScene(loadScene("", {"volume.size=[16,16,16]", "camera.eye=[8,8,-8]", "camera.look_at=[8,8,8]",
                                   "camera.image=[16,16]", "arch.pes=4", "render.classification=\"preintegrated\""}),
                    SimOptions{});
  ASSERT_TRUE(pre->bit_exact) << pre->first_difference;
  // The 256 x 256 table replaces the 256-entry one: four 16-bit words an entry, loaded by the host.
  EXPECT_EQ(pre->run.host_words_load - post->run.host_words_load, 4u * (65536 - 256));
  EXPECT_EQ(
      pre->report["storage_per_pe"]["luts"].get<uint64_t>() - post->report["storage_per_pe"]["luts"].get<uint64_t>(),
      8u * (65536 - 256));
  // Ray states and contributions carry the index: more link bits for the same traffic.
  auto bits = [](const SimOutcome& s) {
    return s.report["link_bits"]["left"].get<uint64_t>() + s.report["link_bits"]["right"].get<uint64_t>();
  };
  EXPECT_GT(bits(*pre), bits(*post));
}

TEST(Preintegrated, BadKeysAreRefused) {
  EXPECT_THROW(loadScene("", {"render.classification=\"pre\""}), Error);
  EXPECT_THROW(loadScene("", {"render.classification=\"preintegrated\"", "render.method=\"novins\""}), Error);
  EXPECT_THROW(loadScene("", {"datapath.preint_bits=11"}), Error);
  EXPECT_THROW(loadScene("", {"reference.integration=\"adaptive\""}), Error);
  try {
    loadScene("", {"render.classification=\"pre\""});
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("render.classification"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace ercube

namespace ercube {
namespace {

// The double-precision model runs the same pre-integrated method with the exact table: the fixed
// point stays close to it (the rounding of the table, the index and the ray's carried index).
TEST(Preintegrated, TheFixedPointFollowsTheDoublePrecisionModel) {
  for (const std::string method : {"er", "er-f2b", "over"}) {
    SCOPED_TRACE(method);
    const Scene scene = loadScene(fs::path(ERCUBE_SOURCE_DIR) / "traces/scenes/regress/ramp-preint-er-shell-p8.toml",
                                  {"render.method=\"" + method + "\""});
    const auto r = renderScene(scene, false);
    const DoubleResult exact = renderDouble(r->frame, 1);
    const auto& fixed = r->golden.baseplane;
    ASSERT_EQ(exact.baseplane.rays.size(), fixed.rays.size());
    const double B = double(num::unormMax(r->golden.bits));
    double worst = 0, sum = 0, visible = 0;
    for (size_t i = 0; i < fixed.rays.size(); ++i)
      for (int k = 0; k < 4; ++k) {
        const double d = std::abs(fixed.rays[i][size_t(k)] / B - exact.baseplane.rays[i][k]);
        worst = std::max(worst, d);
        sum += d;
        visible += exact.baseplane.rays[i][k] > 0.01;
      }
    RecordProperty("max_abs_" + method, std::to_string(worst));
    EXPECT_GT(visible, 100);  // the shell is there
    EXPECT_LT(worst, 0.06);
    EXPECT_LT(sum / double(4 * fixed.rays.size()), 0.005);
  }
}

}  // namespace
}  // namespace ercube
