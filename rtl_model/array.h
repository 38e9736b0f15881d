#pragma once
// The PE array and its host interface. The host loads each PE's voxel memory (the skewed volume),
// the LUTs and the register file (Program), runs the clock until every PE reports its part of
// the baseplane finished, and reads the baseplane out. PEs are connected in a ring by channels
// to their left and right neighbours only.
#include <cstdint>
#include <algorithm>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "rtl_model/control.h"
#include "rtl_model/messages.h"
#include "rtl_model/params.h"
#include "rtl_model/pe.h"
#include "rtl_model/sample_stages.h"
#include "rtl_model/program.h"
#include "sim/kernel.h"

namespace ercube::rtl {

// A deliberate single-bit error, to show that the bit-exact check can fail, and to measure what
// the check catches (ercube faults).
struct FaultSpec {
  // The bit-flip sites (faultSites() lists them with their names and fields): the two general
  // ones, `link` (a front-level ray state on a link, chosen so that it reaches the frame) and
  // `buffer` (a baseplane word as it is written), and one per kind of traffic and storage.
  // DropRay, DuplicateRay: lose a baseplane ray, or write it twice (the readout check must catch
  // both; they are not bit flips, so not in --inject-fault). DropMessage: lose one ray-state
  // message on a link, MisrouteMessage: send one to the PE after its destination (the array
  // must stop within bounded cycles, as a deadlock or a protocol error naming the stage).
  enum class Where {
    Link,
    Buffer,
    LinkVoxel,
    LinkRecord,
    LinkRay,
    LinkIndex,
    LinkContribution,
    LinkToken,
    Queue,
    MemoryRecords,
    MemoryComposite,
    MemoryAccumulators,
    MemoryReadout,
    Register,
    DropRay,
    DuplicateRay,
    DropMessage,
    MisrouteMessage
  } where = Where::Link;
  sim::Cycle cycle = 0;         // first cycle at which it may strike
  int pe = -1;                  // -1: any PE
  bool zero_rays_only = false;  // DropRay, DuplicateRay: strike a ray whose value is zero
  int bit = -1;                 // the bit flipped in the site's field; -1: the field's top bit
  int skip = 0;                 // strike the (skip + 1)-th eligible word, not the first
  bool choose = false;          // the bare general site: the host retries until a word reaches the frame
  int phase = -1;               // Link chosen front to back: contributions of this merge phase (-1: rear ray states)
};

// A bit-flip site: its name on the command line and in reports, the field it flips, and that
// field's width for a frame's datapath (a BIT at or above it is refused).
struct FaultSite {
  FaultSpec::Where where;
  const char* name;
  const char* field;
};
const std::vector<FaultSite>& faultSites();
const FaultSite* faultSiteNamed(const std::string& name);
const char* faultSiteName(FaultSpec::Where where);
int faultFieldBits(FaultSpec::Where where, const num::Datapath& dp);

struct Waveform {
  std::string file;                  // empty: no VCD
  std::vector<std::string> signals;  // substrings of signal names; empty: every stage's valid/stall
  sim::Cycle begin = 0, end = 10000;
};

struct ArrayResult {
  int width = 0, height = 0;              // baseplane rays (front level range)
  std::vector<RayValue> baseplane;        // row-major from ray (m_lo, n_lo)
  std::vector<int16_t> baseplane_pe;      // the PE each ray was read from (-1: none)
  std::vector<uint16_t> baseplane_reads;  // how often each ray was read out (exactly once when right)
  struct StrayRay {
    int m = 0, n = 0, pe = 0;
  };
  std::vector<StrayRay> stray_rays;                      // read out, but not rays of the front level
  sim::Cycle cycles = 0;                                 // the frame: load + render + readout (they do not overlap)
  sim::Cycle cycles_load = 0;                            // volume, tables and registers over the host interface
  sim::Cycle cycles_render = 0;                          // the PEs, from the first fetch to the last baseplane write
  sim::Cycle cycles_readout = 0;                         // the baseplane over the host interface
  uint64_t host_words_load = 0, host_words_readout = 0;  // 16-bit words moved each way
  MemoryEntries entries;                                 // the capacities the memories had ("auto" resolved)
  MessageFormat message_format;                          // link message sizes of the frame
  double sim_seconds = 0;
  unsigned threads = 1;                  // threads the array was simulated on
  std::string fault;                     // what was flipped, if anything
  sim::Cycle fault_cycle = sim::kNever;  // when it struck (render cycles), kNever: it did not
  std::string hang;                      // with a fault: why the array stopped early (else empty)
  int fault_pe = -1, fault_bit = -1;     // where
  sim::Stats stats;                      // every counter of the run
  std::vector<sim::Cycle> level_end;     // per level: cycle at which the last PE finished it
};

class Array {
 public:
  // memory[k] is PE k's memory image (skew.h). The array is simulated on `threads` threads: the
  // ring split into that many contiguous groups of PEs (at most one group per PE), run in lock
  // step (sim::Simulator::setPartitions). The cycles, the frame and every counter are the same
  // for every count. A run with a fault injected runs on one thread: the fault's trigger is
  // shared by every PE. (The groups are built with the array: each has its own Classify and
  // Shade kinds, sample_stages.h.)
  Array(const Program& program, const ArchParams& arch, std::vector<std::vector<uint16_t>> memory,
        unsigned threads = 1);
  ~Array();

  // `progress` (optional) is called every few thousand cycles with the current cycle and the
  // samples composited so far on all PEs (the plan's samples are the total).
  using Progress = std::function<void(sim::Cycle, uint64_t)>;
  ArrayResult run(const Waveform& waveform = {}, std::optional<FaultSpec> fault = std::nullopt,
                  sim::Cycle maxCycles = sim::kNever, Progress progress = {});

  unsigned threadsUsed() const { return threadsUsed_; }

  int pes() const { return int(pes_.size()); }
  const ArchParams& arch() const { return arch_; }  // with the memories' entries resolved
  sim::Simulator& simulator() { return sim_; }

 private:
  uint64_t hostLoadWords() const;
  // Fault injection: hooks on the stages and links that strike one word (FaultSpec).
  struct FaultHook;
  void installFault(const FaultSpec& fault, ArrayResult& result);
  void installLinkFault(ProcessingElement& pe, const std::shared_ptr<FaultHook>& hook,
                        const std::shared_ptr<const std::vector<std::vector<char>>>& reaches);
  void installReadoutFault(ProcessingElement& pe, const std::shared_ptr<FaultHook>& hook);
  std::vector<std::vector<char>> raysReachingTheFrame() const;
  // The steps of run().
  void traceWaveforms(const Waveform& wave);
  void partitionThreads(bool faulted);
  sim::Cycle render(sim::Cycle maxCycles, const Progress& progress, size_t& firstUnfinished);
  std::string unfinishedReport(size_t firstUnfinished, sim::Cycle cycles) const;
  void readOut(ArrayResult& result);

  const Program& program_;
  ArchParams arch_;
  Control control_;
  sim::Simulator sim_;
  std::unique_ptr<sim::Module> top_;
  std::vector<std::unique_ptr<ProcessingElement>> pes_;
  std::vector<std::unique_ptr<sim::Channel<Message>>> ring_;
  std::vector<std::unique_ptr<sim::Channel<int>>> progress_;  // the links' slice-progress sidebands
  std::vector<std::unique_ptr<SampleStages>> groups_;         // one a thread group
  unsigned threadsUsed_ = 1;
  // The thread group of PE k; of a group's kinds, that group.
  unsigned groupOfPe(int k) const { return unsigned(k) * unsigned(groups_.size()) / unsigned(pes_.size()); }
  SampleStages& groupOfPeStages(int k) { return *groups_[groupOfPe(k)]; }
};

// Host-side helper: the skewed memory images of a volume stored x fastest, then y, then z.
std::vector<std::vector<uint16_t>> skewVolume(const std::vector<uint16_t>& voxels, int sx, int sy, int sz, int pes);

}  // namespace ercube::rtl
