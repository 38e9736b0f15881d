#pragma once
// Ctrl-C (SIGINT). Outputs exist on disk only while they are being written (host/output/image.h,
// OutputFiles; sweep point files), so the handler ends the process at once, with
// kExitInterrupted, whenever nothing is being written: the long loops (volume generation, the
// golden model, the array, the reference) need no checks and leave nothing behind. While a
// WritingOutputs guard is alive the handler only raises a flag; the writer checks it between
// files and throws Error("interrupted", kExitInterrupted), its temporaries are removed, and the
// process ends when the last guard goes.
#include <filesystem>

namespace ercube {

void installInterruptHandler();       // main() only; tests leave SIGINT alone
bool interrupted();                   // SIGINT has arrived
void throwIfInterrupted();            // throws Error("interrupted", kExitInterrupted) once it has
[[noreturn]] void exitInterrupted();  // "ercube: interrupted" on stderr, then _Exit(kExitInterrupted)

// While at least one guard is alive, SIGINT does not end the process; when the last one goes
// and SIGINT came meanwhile, it does.
class WritingOutputs {
 public:
  WritingOutputs();
  ~WritingOutputs();
  WritingOutputs(const WritingOutputs&) = delete;
  WritingOutputs& operator=(const WritingOutputs&) = delete;
};

// A file the run writes in place as it goes (the --vcd waveform): SIGINT removes it. One at a time;
// an empty path clears it.
void removeOnInterrupt(const std::filesystem::path& file);

}  // namespace ercube
