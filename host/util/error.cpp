#include "host/util/error.h"

#include <algorithm>

namespace ercube {
namespace {

// Optimal-string-alignment distance: insertions, deletions, substitutions and swaps of
// neighbouring characters each cost one ("fvo_deg" is one edit from "fov_deg").
size_t editDistance(const std::string& a, const std::string& b) {
  std::vector<std::vector<size_t>> d(a.size() + 1, std::vector<size_t>(b.size() + 1));
  for (size_t i = 0; i <= a.size(); ++i) d[i][0] = i;
  for (size_t j = 0; j <= b.size(); ++j) d[0][j] = j;
  for (size_t i = 1; i <= a.size(); ++i)
    for (size_t j = 1; j <= b.size(); ++j) {
      d[i][j] = std::min({d[i - 1][j] + 1, d[i][j - 1] + 1, d[i - 1][j - 1] + (a[i - 1] == b[j - 1] ? 0 : 1)});
      if (i > 1 && j > 1 && a[i - 1] == b[j - 2] && a[i - 2] == b[j - 1])
        d[i][j] = std::min(d[i][j], d[i - 2][j - 2] + 1);
    }
  return d[a.size()][b.size()];
}

}  // namespace

std::string didYouMean(const std::string& key, const std::vector<std::string>& known, const std::string& prefix) {
  const size_t limit = std::max<size_t>(1, key.size() / 3);
  const std::string* best = nullptr;
  size_t bestDistance = limit + 1;
  for (const auto& k : known) {
    const size_t dist = editDistance(key, k);
    if (dist < bestDistance) {
      bestDistance = dist;
      best = &k;
    }
  }
  return best ? "; did you mean " + prefix + *best + "?" : "";
}

}  // namespace ercube
