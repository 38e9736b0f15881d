#include "rtl_model/control.h"

#include <algorithm>

namespace ercube::rtl {

int Control::nextSample(int level, int index, int m, int n) const {
  const auto& slices = p_.levels[level].slices;
  for (int j = index + 1; j < int(slices.size()); ++j)
    if (slices[j].contains(m, n)) return j;
  return -1;
}

bool Control::firstSample(int level, int index, int m, int n) const {
  const auto& slices = p_.levels[level].slices;
  for (int j = index - 1; j >= 0; --j)
    if (slices[j].contains(m, n)) return false;
  return true;
}

int Control::holdingPe(int level, int m, int n) const {
  const auto& slices = p_.levels[level].slices;
  if (slices.empty()) return floorMod(int64_t(m) + n, pes_);
  // The level's frontmost slice.
  const SliceRegs* front = &slices.front();
  for (const auto& s : slices)
    if (s.slice < front->slice) front = &s;
  return samplePe(*front, m, n);
}

int Control::anchorPe(int level, int m, int n) const {
  const int first = nextSample(level, -1, m, n);
  return first >= 0 ? samplePe(p_.levels[level].slices[first], m, n) : holdingPe(level, m, n);
}

int Control::phaseCount() const {
  const int L = p_.levelCount();
  return p_.backToFront() ? L - 1 : 2 * (L - 1);
}

Control::Phase Control::phase(int p) const {
  const int L = p_.levelCount();
  if (p_.backToFront()) return {L - 1 - p, L - 2 - p, false};
  if (p < L - 1) return {p, p + 1, true};
  const int q = p - (L - 1);
  return {L - 1 - q, L - 2 - q, false};
}

int Control::phaseAfterLevel(int level) const {
  const int L = p_.levelCount();
  if (L == 1) return -1;
  if (p_.backToFront()) return level == 0 ? -1 : L - 1 - level;
  return level;  // split phase `level`, or for the last level the first merge-down phase L-1
}

}  // namespace ercube::rtl
