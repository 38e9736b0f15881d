// Warnings where the classification LUT loses precision (faint fog that vanishes).
#include <gtest/gtest.h>

#include "host/frame/tables.h"

namespace ercube {
namespace {

std::vector<TransferPoint> constantOpacity(double alpha) {
  return {{0.0, glm::dvec4(1, 1, 1, alpha)}, {1.0, glm::dvec4(1, 1, 1, alpha)}};
}

// For every opacity and width: the fraction of lost opacities is what the LUT holds, the warning
// appears exactly when the LUT has a zero opacity among the visible entries, and
// alpha_bits_needed is the first width whose LUT has none.
TEST(LutLoss, AgreesWithTheLutItDescribes) {
  for (double alpha : {0.0005, 0.0015, 0.004, 0.02, 0.3}) {
    const auto tf = constantOpacity(alpha);
    int firstKeeping = 17;
    for (int bits = 16; bits >= 1; --bits) {
      SCOPED_TRACE(testing::Message() << "alpha " << alpha << ", alpha_bits " << bits);
      num::Datapath dp;
      dp.alpha_bits = bits;
      const ClassificationLut lut = buildClassificationLut(tf, dp);
      int64_t zero = 0;
      for (const auto& e : lut.rgba) zero += e[3] == 0;
      if (zero == 0) firstKeeping = bits;
      const LutLoss loss = classificationLoss(tf, dp);
      EXPECT_EQ(loss.visible_entries, int64_t(lut.rgba.size()));
      EXPECT_DOUBLE_EQ(loss.lost_opacity_fraction, double(zero) / double(lut.rgba.size()));
      EXPECT_EQ(lutWarnings(loss, dp, "s.toml").empty(), zero == 0);
    }
    num::Datapath dp;
    EXPECT_EQ(classificationLoss(tf, dp).alpha_bits_needed, firstKeeping) << alpha;
  }
}

TEST(LutLoss, FaintFogWarnsWithTheKeyAndTheWidthThatKeepsIt) {
  num::Datapath dp;
  dp.alpha_bits = 8;  // the default before docs/numerics.md's hard-case sweep
  const LutLoss loss = classificationLoss(constantOpacity(0.0015), dp);
  EXPECT_DOUBLE_EQ(loss.lost_opacity_fraction, 1.0);
  EXPECT_EQ(loss.alpha_bits_needed, 9);  // 0.0015 x 511 = 0.77 rounds to 1
  const auto w = lutWarnings(loss, dp, "fog.toml");
  ASSERT_EQ(w.size(), 1u);
  EXPECT_EQ(w[0],
            "fog.toml: datapath.alpha_bits = 8 rounds the opacity of 100.0 % of the visible density entries to zero: "
            "those samples vanish; datapath.alpha_bits = 9 keeps them");
  EXPECT_EQ(w[0].find('\n'), std::string::npos);
}

TEST(LutLoss, OrdinaryTransferFunctionsLoseNothing) {
  num::Datapath dp;
  const LutLoss loss = classificationLoss(
      {{0.0, glm::dvec4(0, 0, 0, 0)}, {0.3, glm::dvec4(1, 0.5, 0.2, 0.2)}, {1.0, glm::dvec4(1, 1, 1, 0.9)}}, dp);
  EXPECT_GT(loss.visible_entries, 0);
  EXPECT_DOUBLE_EQ(loss.lost_opacity_fraction, 0.0);  // the smallest, 0.2 / 255 / 0.3 x 255 = 0.67, rounds to 1
  EXPECT_DOUBLE_EQ(loss.lost_colour_fraction, 0.0);
  EXPECT_DOUBLE_EQ(loss.saturated_fraction, 0.0);
  EXPECT_TRUE(lutWarnings(loss, dp, "s.toml").empty());
}

}  // namespace
}  // namespace ercube
