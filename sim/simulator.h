// sim/simulator.h: Simulator, which owns the clock, the schedule (evaluate and update phases,
// sleeping modules, skipped stretches, thread partitions) and the statistics registry; and the
// inline members of Module that need it. sim/kernel.h has the overview.
#pragma once

#include <cstdint>
#include <deque>
#include <exception>
#include <functional>
#include <memory>
#include <random>
#include <string>
#include <string_view>
#include <unordered_map>
#include <vector>

#include "sim/module.h"
#include "sim/stats.h"

namespace sim {

// Simulator: owns the clock, the schedule and the statistics registry.
class Simulator {
 public:
  Simulator();
  ~Simulator();
  Simulator(const Simulator&) = delete;
  Simulator& operator=(const Simulator&) = delete;

  // Construct a module owned by the simulator: add<M>(parentOrSim, args...) calls
  // M(parentOrSim, args...). Modules may also be owned by the caller; they must outlive runs.
  template <class M, class... A>
  M& add(A&&... args) {
    auto p = std::make_unique<M>(std::forward<A>(args)...);
    M& r = *p;
    owned_.push_back(std::move(p));
    return r;
  }

  // Run `cycles` cycles (executed or skipped). Checks connections first (ModelError).
  void run(Cycle cycles);
  // Run until done() is true (checked after every executed cycle and every skipped stretch) or
  // maxCycles have passed. Returns the number of cycles run.
  Cycle runUntil(const std::function<bool()>& done, Cycle maxCycles = kNever);
  // Check that every port and channel is connected; run() calls it when something was added.
  void elaborate();

  Cycle now() const { return now_; }

  // Shuffle the evaluation order every cycle with this seed (for order-independence tests).
  void setEvaluationOrderSeed(std::uint64_t seed);

  // Threads: evaluate the modules in `count` partitions, one thread each, in lock step (every
  // cycle: evaluate phase, barrier, update phase, barrier). `partitionOf` gives a module's
  // partition, 0 .. count-1. Channels may join partitions; registers may not (a register watched
  // from another partition is a ModelError). Results, statistics and the evaluation count are
  // identical for every count: each partition keeps its own active list, wake heap, dirty list
  // and sleepers, a channel between partitions lets its writer see the occupancy as of the
  // start of the cycle (which is what it sees in one thread too), and the wake-ups it sends
  // across are delivered at the barrier. count = 1 is the single-threaded kernel.
  // docs/sim-kernel.md, "Threads".
  void setPartitions(unsigned count, std::function<unsigned(const Module&)> partitionOf);
  unsigned partitions() const { return unsigned(parts_.size()); }
  // Off: every module is evaluated every cycle, sleep() is ignored and no stretch is skipped.
  // Statistics of a correct model are identical either way.
  void setSkipping(bool on) { skipping_ = on; }
  bool skipping() const { return skipping_; }

  // Waveforms: write the traced values for cycles [begin, end) to a VCD file (1 cycle = 1 ns).
  void traceVcd(const std::string& path, Cycle begin, Cycle end);
  // Trace a value under a hierarchical name; width in bits (1..64).
  void trace(const std::string& path, unsigned width, std::function<std::uint64_t()> value);
  template <class T>
  void trace(const Register<T>& r, unsigned width = 0);
  template <class T>
  void trace(const Channel<T>& c, unsigned width = 32);  // occupancy
  void closeVcd();                                       // flush and close now (also done by the destructor)

  // Live registry for user histograms (Module::histogram() lands here; Module::counter() keeps its
  // counters in the simulator and stats() adds them).
  Stats& registry() { return registry_; }
  // Snapshot: registry + per-module busy/idle/stall.<cause>, per-channel words/transfers/
  // max_occupancy, kernel.cycles/evaluations/skipped_cycles/wall_seconds/cycles_per_second.
  Stats stats() const;

  double wallSeconds() const { return wall_; }
  std::uint64_t evaluations() const {
    std::uint64_t n = evaluations_;
    for (const Partition& p : parts_) n += p.evaluations;
    return n;
  }
  std::uint64_t skippedCycles() const { return skipped_; }
  const std::vector<Module*>& modules() const { return modules_; }
  // Every channel, in construction order (read-only: for structural checks of a model).
  const std::vector<detail::ChannelBase*>& channels() const { return channels_; }
  // Every lane (sim/kind.h), in construction order.
  const std::vector<detail::LaneBase*>& lanes() const { return lanes_; }
  Module* find(std::string_view path) const;

  // The module whose evaluate() is running on this thread (nullptr outside the evaluate phase).
  Module* current() const { return current_; }

 private:
  friend class Module;
  friend class detail::PortBase;
  friend class detail::ChannelBase;
  template <class T>
  friend class Register;
  template <class T>
  friend class Channel;
  friend class KindBase;
  friend class detail::LaneBase;

  struct Wake {
    Cycle cycle;
    Module* m;
  };
  // What one thread owns: its modules' schedule and the updates of their cycle.
  struct Partition {
    std::vector<Module*> active;    // awake modules that evaluate
    std::vector<Module*> sleepers;  // asked to sleep this cycle
    std::vector<detail::Updatable*> dirty;
    std::vector<Wake> heap;        // min-heap on cycle; stale entries skipped
    std::vector<Wake> remote;      // wake-ups for other partitions' modules (delivered at the barrier)
    std::vector<Module*> scratch;  // keepInOrder's merge buffer
    std::uint64_t evaluations = 0;
    std::mt19937_64 rng;       // evaluation-order shuffling
    std::exception_ptr error;  // what stopped this partition's thread
  };

  static bool laterWake(const Wake& a, const Wake& b) { return a.cycle > b.cycle; }  // min-heap order
  void gatherSchedule(std::vector<Module*>& active, std::vector<Wake>& heap);
  void runTo(Cycle end, const std::function<bool()>* done);
  void runParallel(Cycle end, const std::function<bool()>* done);
  // runParallel's steps. A partition's phase keeps any exception in its `error` (the threads meet
  // at the barrier either way); the serial steps run on the master between barriers.
  void evaluatePhase(Partition& p);
  void updatePhase(Partition& p);
  bool anyPartitionFailed() const;
  bool anythingDue();  // drops stale wake-ups, so a stretch is skipped exactly as on one thread
  // From the state after a cycle (executed) or at the start to the next cycle that executes;
  // true when the run stops there (end reached, done, or an error kept in partition 0).
  bool advanceParallel(Cycle end, const std::function<bool()>* done, bool executed,
                       const std::vector<detail::ChannelBase*>& cross);
  void rethrowPartitionError();
  void applyPartitions();
  void schedule(Module* m, Cycle c) {
    if (c < m->wake_) {
      m->wake_ = c;
      pushWake(c, m);
    }
  }
  // A wake-up of a module in another partition, sent from partition `from`: delivered at the
  // barrier if the module is asleep then (an awake module going to sleep in this cycle has
  // already seen the event among its wake sources, so the wake-up would not change it).
  void deferWake(int from, Module* m, Cycle c) { parts_[std::size_t(from)].remote.push_back({c, m}); }
  void pushWake(Cycle c, Module* m);
  void wakeDue(Partition& p);  // moves the modules due this cycle into the active list
  // Sorts active[sorted, end) and merges it into the sorted front (through `scratch`, kept to
  // avoid an allocation every cycle that wakes a module).
  static void keepInOrder(std::vector<Module*>& active, std::size_t sorted, std::vector<Module*>& scratch);
  void evaluateActive(Partition& p);
  void processSleepers(Partition& p);
  void vcdCover(Cycle from, Cycle to);
  void closeVcdAt(Cycle t);
  void wakeUp(Module* m);

  Cycle now_ = 0;
  static inline thread_local Module* current_ = nullptr;
  bool elaborated_ = false;
  bool skipping_ = true;
  bool shuffle_ = false;
  std::uint64_t shuffleSeed_ = 0;
  std::vector<Module*> modules_;  // all, in construction order
  std::unordered_map<std::string, Module*> byPath_;
  std::vector<Partition> parts_{1};
  std::function<unsigned(const Module&)> partitionOf_;
  bool partitioned_ = true;  // modules are in the partitions partitionOf_ gives
  std::vector<detail::PortBase*> ports_;
  std::vector<detail::ChannelBase*> channels_;
  std::vector<detail::LaneBase*> lanes_;
  std::vector<std::unique_ptr<Module>> owned_;
  Stats registry_;
  // Module counters, in the order they were made: a module's counters (and its PE's) share a
  // few cache lines, where the registry's map gave each a node of its own, a line of its own to
  // miss on every increment (docs/performance.md). stats() copies them out by name.
  std::deque<Counter> counterStore_;
  std::deque<detail::PortInfo> portInfo_;
  std::unordered_map<std::string, Counter*> counterIndex_;
  double wall_ = 0;
  std::uint64_t evaluations_ = 0, skipped_ = 0;
  struct Tracing;
  std::unique_ptr<Tracing> vcd_;
};

// ---------------------------------------------------------------------------------------------
// Module's inline members that need the whole Simulator.

inline Cycle Module::now() const { return sim_->now_; }

inline void Module::busy() {
  const Cycle n = sim_->now_;
  if (markCycle_ == n) {
    if (markKind_ >= 0) {
      --stalls_[std::size_t(markKind_)];
      ++busy_;
      markKind_ = -1;
    }
    return;
  }
  markCycle_ = n;
  markKind_ = -1;
  ++busy_;
}

inline void Module::stall(int causeId) {
  const Cycle n = sim_->now_;
  if (markCycle_ == n) return;
  markCycle_ = n;
  markKind_ = causeId;
  ++stalls_[std::size_t(causeId)];
}

inline void Module::stall(std::string_view cause) { stall(stallCause(cause)); }

inline void Module::sleep() {
  if (!sleepRequested_) {
    sleepRequested_ = true;
    sim_->parts_[std::size_t(partition_)].sleepers.push_back(this);
  }
}

inline void Module::sleepStalled(int causeId) {
  stall(causeId);  // this cycle too (unless it was busy)
  reqCause_ = causeId;
  sleep();
}

inline void Module::sleepUntil(Cycle c) {
  if (c < sleepLimit_) sleepLimit_ = c;
  sleep();
}

}  // namespace sim
