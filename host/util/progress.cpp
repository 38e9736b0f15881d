#include "host/util/progress.h"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>

namespace ercube {

std::string progressBar(double fraction, int width) {
  const int fill = std::clamp(int(std::floor(fraction * width)), 0, width);
  std::string bar = "[";
  bar.append(size_t(fill), '#').append(size_t(width - fill), '.') += "]";
  return bar;
}

std::string durationText(double s) {
  if (!std::isfinite(s) || s < 0) return "?";
  const long t = std::lround(s);
  if (t >= 3600) return fmt::format("{}h{:02}m", t / 3600, (t / 60) % 60);
  if (t >= 60) return fmt::format("{}m{:02}s", t / 60, t % 60);
  return fmt::format("{}s", t);
}

double timeLeft(double elapsed, double fraction) {
  if (!(fraction > 0)) return -1;
  return elapsed * std::max(0.0, 1 - fraction) / fraction;
}

}  // namespace ercube
