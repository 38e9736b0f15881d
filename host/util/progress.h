#pragma once
// The progress line that long runs (ercube sim, ercube sweep) draw on a terminal: a bar, how far
// the run is, and the time left at the rate so far. Off a terminal they print none of it.
#include <string>

namespace ercube {

// "[#########.....................]" for a fraction done in [0, 1].
std::string progressBar(double fraction, int width = 30);

// A duration for people: "42s", "3m05s", "1h12m"; "?" when it is not known yet.
std::string durationText(double seconds);

// The time left after `elapsed` seconds with `fraction` of the work done, or -1 (unknown) before
// any work is done.
double timeLeft(double elapsed, double fraction);

}  // namespace ercube
