#include "host/util/interrupt.h"

#include <signal.h>
#include <unistd.h>

#include <atomic>
#include <cstdlib>
#include <cstring>

#include "host/util/error.h"

namespace ercube {
namespace {

std::atomic<bool> gInterrupted{false};
std::atomic<int> gWriting{0};
// The in-place file to remove, as a C string the handler can read (set before the run starts).
char gPartialFile[4096];
std::atomic<bool> gHavePartialFile{false};

[[noreturn]] void announceAndExit() {
  if (gHavePartialFile.load()) unlink(gPartialFile);
  static const char msg[] = "ercube: interrupted\n";
  (void)!write(STDERR_FILENO, msg, sizeof msg - 1);
  _exit(kExitInterrupted);
}

extern "C" void onSigint(int) {
  gInterrupted.store(true);
  if (gWriting.load() == 0) announceAndExit();  // nothing half-written exists
}

}  // namespace

void installInterruptHandler() {
  struct sigaction sa;
  std::memset(&sa, 0, sizeof sa);
  sa.sa_handler = onSigint;
  sigemptyset(&sa.sa_mask);
  sa.sa_flags = SA_RESTART;
  sigaction(SIGINT, &sa, nullptr);
}

bool interrupted() { return gInterrupted.load(); }

void throwIfInterrupted() {
  if (interrupted()) throw Error("interrupted", kExitInterrupted);
}

void exitInterrupted() { announceAndExit(); }

WritingOutputs::WritingOutputs() { ++gWriting; }
WritingOutputs::~WritingOutputs() {
  // The last writer out ends the process if SIGINT came meanwhile (its temporaries are gone by
  // now: OutputFiles removes them before its guard is destroyed).
  if (--gWriting == 0 && gInterrupted.load()) announceAndExit();
}

void removeOnInterrupt(const std::filesystem::path& file) {
  gHavePartialFile.store(false);
  const std::string s = file.string();
  if (s.empty() || s.size() >= sizeof gPartialFile) return;
  std::memcpy(gPartialFile, s.c_str(), s.size() + 1);
  gHavePartialFile.store(true);
}

}  // namespace ercube
