#pragma once
// Slice progress between neighbouring PEs. A PE's neighbour buffer (Gradient) and record buffer
// (Interp) hold a few slices of its two neighbours' words, and nothing else bounds how far ahead
// a neighbour runs: a PE with nothing to do in a stretch of slices (a small slice on many PEs,
// or a stretch that space leaping empties) would run ahead and overwrite slices the slower PE
// still reads. So each of these stages sends its slice register to both neighbours on a
// sideband of the link (a slice number a word, link_latency cycles), and the stage that feeds
// the neighbour's buffer waits while it would run too far ahead of it (Control::neighbourLead).
// A value that cannot be sent at once is sent later; the receiver only ever sees an older slice
// than the true one, which keeps it behind, never ahead.
#include <algorithm>
#include <string>

#include "sim/kernel.h"

namespace ercube::rtl {

// The sending side: the stage's slice, to the left and the right neighbour.
class ProgressOut {
 public:
  ProgressOut(sim::Module& owner, const std::string& stem)
      : left{owner, stem + "_left"}, right{owner, stem + "_right"} {}
  sim::Out<int> left, right;

  // Sends `slice` to each neighbour that has not had it yet. Returns true while one is owed
  // (its sideband full): the Out port wakes the owner when the neighbour takes a word.
  bool publish(int slice) {
    bool owed = false;
    for (int d = 0; d < 2; ++d) {
      sim::Out<int>& out = d == 0 ? left : right;
      if (slice <= sent_[d]) continue;
      if (!out.canPush()) {
        owed = true;
        continue;
      }
      out.push(slice);
      sent_[d] = slice;
    }
    return owed;
  }

 private:
  int sent_[2] = {0, 0};
};

// The receiving side: the latest slice each neighbour sent (both start at slice 0).
class ProgressIn {
 public:
  ProgressIn(sim::Module& owner, const std::string& stem)
      : left{owner, stem + "_left"}, right{owner, stem + "_right"} {}
  sim::In<int> left, right;

  // Takes what has arrived (called at the start of every evaluation, so that the sideband never
  // backs up) and returns the slower neighbour's slice.
  int slowest() {
    take(left, seen_[0]);
    take(right, seen_[1]);
    return std::min(seen_[0], seen_[1]);
  }

 private:
  static void take(sim::In<int>& in, int& seen) {
    while (in.canPop()) seen = in.pop();
  }
  int seen_[2] = {0, 0};
};

}  // namespace ercube::rtl
