// sim/kernel.h: the ercube cycle-based simulation kernel.
//
// A clocked world of modules. Each cycle the simulator calls evaluate() on every awake module
// (evaluate phase), then commits what was written (update phase). Everything a module writes in
// cycle t (Register::write, Out::push, In::pop freeing space) becomes visible to other modules in
// cycle t+1 or later, so results never depend on the order modules are evaluated in.
// docs/sim-kernel.md has the full semantics.
//
// Usage:
//
//   struct Stage : sim::Module {
//     sim::In<int> in{*this, "in"};
//     sim::Out<int> out{*this, "out"};
//     sim::Register<int> count{*this, "count", 0};
//     using Module::Module;
//     void evaluate(sim::Cycle) override {
//       if (!in.canPop()) return sleep();          // idle; woken when a word arrives
//       if (!out.canPush()) return stall("out_full"); // back-pressure (could also sleep())
//       out.push(in.pop() + 1); count.write(count.read() + 1); busy();
//     }
//   };
//   sim::Simulator s;
//   sim::Module top(s, "top");                     // plain hierarchy node (never evaluated)
//   auto& a = s.add<Stage>(top, "a"); auto& b = s.add<Stage>(top, "b");   // "top.a", "top.b"
//   sim::Channel<int> ab(s, "top.ab", /*latency*/ 3, /*width*/ 1), ba(s, "top.ba", 1, 1);
//   ab.connect(a.out, b.in); ba.connect(b.out, a.in); ab.preload(0);
//   s.traceVcd("ring.vcd", 0, 100); s.trace(a.count);  // optional waveform
//   s.run(1000);                                   // or s.runUntil([&]{ ... })
//   s.stats().writeJson("stats.json");             // top.a.busy, top.ab.words, kernel.cycles...
#pragma once

#include <atomic>
#include <cassert>
#include <cstddef>
#include <cstdint>
#include <deque>
#include <exception>
#include <functional>
#include <limits>
#include <memory>
#include <random>
#include <stdexcept>
#include <string>
#include <string_view>
#include <type_traits>
#include <unordered_map>
#include <vector>

#include "sim/stats.h"

namespace sim {

using Cycle = std::uint64_t;
inline constexpr Cycle kNever = std::numeric_limits<Cycle>::max();

// Misuse of the kernel by a model: the message is one line and names the modules / channels.
class ModelError : public std::runtime_error {
public:
  using std::runtime_error::runtime_error;
};

// "pe" , 3 -> "pe[3]"
std::string indexed(std::string_view base, std::size_t index);

class Simulator;
class Module;
class VcdWriter;
template <class T> class Register;
template <class T> class Channel;

namespace detail {
// Committed in the update phase of a cycle in which it was written.
class Updatable {
public:
  virtual void commit() = 0;

protected:
  ~Updatable() = default;
};
// Something that can wake a sleeping module: reports the first cycle after `now` in which its
// state, as seen by the module, changes (kNever if no such change is pending).
class WakeSource {
public:
  virtual Cycle nextEventAfter(Cycle now) const = 0;

protected:
  ~WakeSource() = default;
};
class PortBase;
class ChannelBase;
// What of a port only wiring and error messages need, kept by the simulator, out of the ports'
// cache lines.
struct PortInfo {
  Module* owner;
  std::string path;
  bool input;
};
}  // namespace detail

// ---------------------------------------------------------------------------------------------
// Module: a named node of the hierarchy with a per-cycle evaluate step.
class Module {
public:
  Module(Simulator& sim, std::string name);  // top-level
  Module(Module& parent, std::string name);  // child: path is parent.path() + "." + name
  virtual ~Module() = default;
  Module(const Module&) = delete;
  Module& operator=(const Module&) = delete;

  // Called once per cycle while awake. Modules that do not override it are pure hierarchy nodes
  // and are never evaluated.
  virtual void evaluate(Cycle now);

  const std::string& name() const { return cold_->name; }
  const std::string& path() const { return cold_->path; }
  Module* parent() const { return cold_->parent; }
  const std::vector<Module*>& children() const { return cold_->children; }
  Simulator& simulator() const { return *sim_; }
  Cycle now() const;

  // Classify the current cycle. Precedence busy > stall > idle; the first stall cause of a cycle
  // wins. A cycle in which neither is called (or in which the module sleeps) is idle.
  void busy();
  void stall(std::string_view cause);
  void stall(int causeId);
  int stallCause(std::string_view cause);  // intern a cause name once, then stall(id) is cheap

  // Stop being evaluated after this cycle until woken by: a word becoming visible on one of our
  // In ports, space being freed on one of our Out ports, a change of a watched register, or the
  // wake-up cycle. Contract: only sleep when evaluate() would do nothing until one of those.
  // The cycles spent asleep count as idle, or, with a cause, as stalled on that cause (e.g. a
  // module waiting for space in a full FIFO: sleep("out_full")). sleep(cause) also classes the
  // current cycle as stall(cause) unless busy() was called.
  void sleep();
  void sleep(std::string_view cause) { sleepStalled(stallCause(cause)); }
  void sleepStalled(int causeId);
  void sleepUntil(Cycle wakeCycle);  // sleep, waking at wakeCycle at the latest
  void sleepFor(Cycle cycles) { sleepUntil(now() + cycles); }
  bool asleep() const { return asleep_; }

  // Statistics under this module's path ("<path>.<name>").
  Counter& counter(const std::string& name);
  Histogram& histogram(const std::string& name, double lo, double hi, std::size_t bins);

  std::uint64_t busyCycles() const { return busy_; }
  std::uint64_t stallCycles() const;  // all causes
  std::uint64_t stallCycles(std::string_view cause) const;
  std::uint64_t idleCycles() const;   // simulated cycles - busy - stall
  const std::vector<std::string>& stallCauses() const { return cold_->causes; }

private:
  friend class Simulator;
  friend class detail::PortBase;
  friend class detail::ChannelBase;
  template <class T> friend class Register;
  template <class T> friend class Channel;

  // Hot state first (what busy()/stall()/sleep() and the channels' wake-up checks touch: the
  // first cache line after the vtable pointer); names and hierarchy live out of line, so that a
  // derived module's own fields and ports start right after the schedule's state instead of
  // behind 150 bytes that no cycle reads (docs/performance.md).
  Simulator* sim_;
  Cycle markCycle_ = kNever;   // cycle classified last, and how: -1 busy, >=0 stall cause
  int markKind_ = 0;           // (not next to busy_: GCC would pair the stores in SSE)
  int partition_ = 0;          // the thread group it is evaluated in (Simulator::setPartitions)
  std::uint32_t ordinal_ = 0;  // construction order: the order of the active list
  bool asleep_ = false;
  bool sleepRequested_ = false;
  bool evaluates_ = true;    // false for hierarchy-only nodes (detected on first evaluate)
  std::uint64_t busy_ = 0;
  Cycle wake_ = kNever;        // scheduled wake-up while asleep
  Cycle sleepLimit_ = kNever;  // requested latest wake-up
  int sleepCause_ = -1;        // stall cause of the asleep cycles (-1: idle)
  int reqCause_ = -1;          // requested this cycle
  Cycle sleepSince_ = 0;       // first cycle asleep
  std::vector<std::uint64_t> stalls_;
  std::vector<const detail::WakeSource*> wakeSources_;
  struct Cold {
    Module* parent = nullptr;
    std::string name, path;
    std::vector<Module*> children;
    std::vector<std::string> causes;
  };
  std::unique_ptr<Cold> cold_;
};

// A stall cause a module names in its hot path: interned on first use (so that a module that
// never stalls on it reports no such counter, exactly as stall(name) would), then used by id,
// without the name lookup stall(name) and sleep(name) do each time. A member of the module that
// uses it (the id is that module's), named by a string literal (it keeps a view of the name).
class StallCause {
public:
  constexpr explicit StallCause(std::string_view name) : name_(name) {}
  int id(Module& m) {
    if (id_ < 0) id_ = m.stallCause(name_);
    return id_;
  }

private:
  std::string_view name_;
  int id_ = -1;
};

// ---------------------------------------------------------------------------------------------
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
  template <class T> void trace(const Register<T>& r, unsigned width = 0);
  template <class T> void trace(const Channel<T>& c, unsigned width = 32);  // occupancy
  void closeVcd();  // flush and close now (also done by the destructor)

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
  Module* find(std::string_view path) const;

  // The module whose evaluate() is running on this thread (nullptr outside the evaluate phase).
  Module* current() const { return current_; }

private:
  friend class Module;
  friend class detail::PortBase;
  friend class detail::ChannelBase;
  template <class T> friend class Register;
  template <class T> friend class Channel;

  struct Wake {
    Cycle cycle;
    Module* m;
  };
  // What one thread owns: its modules' schedule and the updates of their cycle.
  struct Partition {
    std::vector<Module*> active;         // awake modules that evaluate
    std::vector<Module*> sleepers;       // asked to sleep this cycle
    std::vector<detail::Updatable*> dirty;
    std::vector<Wake> heap;              // min-heap on cycle; stale entries skipped
    std::vector<Wake> remote;            // wake-ups for other partitions' modules (delivered at the barrier)
    std::vector<Module*> scratch;        // keepInOrder's merge buffer
    std::uint64_t evaluations = 0;
    std::mt19937_64 rng;                 // evaluation-order shuffling
    std::exception_ptr error;            // what stopped this partition's thread
  };

  static bool laterWake(const Wake& a, const Wake& b) { return a.cycle > b.cycle; }  // min-heap order
  void gatherSchedule(std::vector<Module*>& active, std::vector<Wake>& heap);
  void runTo(Cycle end, const std::function<bool()>* done);
  void runParallel(Cycle end, const std::function<bool()>* done);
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
  void wakeDue(Partition& p);          // moves the modules due this cycle into the active list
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
  std::vector<Module*> modules_;       // all, in construction order
  std::unordered_map<std::string, Module*> byPath_;
  std::vector<Partition> parts_{1};
  std::function<unsigned(const Module&)> partitionOf_;
  bool partitioned_ = true;            // modules are in the partitions partitionOf_ gives
  std::vector<detail::PortBase*> ports_;
  std::vector<detail::ChannelBase*> channels_;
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
// Register<T> (alias Signal<T>): read() returns the value committed at the end of the previous
// cycle; write() stages a value that becomes visible next cycle (the last write of a cycle wins).
// One writer: the first module that writes it; a write from any other module is a ModelError.
template <class T>
class Register final : public detail::Updatable, public detail::WakeSource {
public:
  Register(Module& owner, std::string name, T init = T{})
      : sim_(owner.sim_), owner_(&owner), path_(owner.path() + "." + std::move(name)),
        cur_(init), next_(init) {}
  Register(const Register&) = delete;
  Register& operator=(const Register&) = delete;

  const T& read() const { return cur_; }
  const T& operator*() const { return cur_; }

  void write(const T& v) {
    Simulator& s = *sim_;
    Module* w = s.current_;
    if (w != writer_ || !w) writerMismatch(w);
    if (stamp_ != s.now_) {
      stamp_ = s.now_;
      s.parts_[std::size_t(w->partition_)].dirty.push_back(this);
    }
    next_ = v;
  }
  // Set the value immediately, outside the evaluate phase (initialisation, testbenches).
  void reset(const T& v) {
    if (sim_->current_) throw ModelError("register '" + path_ + "': reset() called during evaluate of '" + sim_->current_->path() + "'");
    cur_ = next_ = v;
  }
  // Wake `m` (if asleep) in the cycle after a write that changes the value.
  void watch(Module& m) {
    watchers_.push_back(&m);
    m.wakeSources_.push_back(this);
  }

  const std::string& path() const { return path_; }
  Module& owner() const { return *owner_; }
  Module* writer() const { return writer_; }

  void commit() override {
    if (!watchers_.empty()) {
      bool changed = true;
      if constexpr (std::equality_comparable<T>) changed = !(cur_ == next_);
      if (changed) {
        for (Module* m : watchers_) {
          if (m->partition_ != writer_->partition_) watchedAcross(*m);
          if (m->asleep_) sim_->schedule(m, sim_->now_ + 1);
        }
      } else {
        stamp_ = kNever;  // no change: not an event for nextEventAfter
      }
    }
    cur_ = next_;
  }
  // Called after commit: a changing write in cycle `now` is an event at now+1.
  Cycle nextEventAfter(Cycle now) const override { return stamp_ == now ? now + 1 : kNever; }

private:
  [[noreturn]] void watchedAcross(const Module& m) const {
    throw ModelError("register '" + path_ + "' (written by '" + writer_->path() + "') is watched by '" + m.path() +
                     "' in another partition: registers may not join partitions");
  }
  void writerMismatch(Module* w) {
    if (!w)
      throw ModelError("register '" + path_ + "' written outside the evaluate phase (use reset())");
    if (!writer_) {
      writer_ = w;
      return;
    }
    throw ModelError("register '" + path_ + "' has two writers: '" + writer_->path() + "' and '" +
                     w->path() + "'");
  }

  Simulator* sim_;
  Module* owner_;
  Module* writer_ = nullptr;
  std::string path_;
  Cycle stamp_ = kNever;  // cycle of the last write
  T cur_, next_;
  std::vector<Module*> watchers_;
};
template <class T> using Signal = Register<T>;

// ---------------------------------------------------------------------------------------------
namespace detail {

class PortBase : public WakeSource {
public:
  PortBase(Module& owner, std::string name, bool isInput);
  PortBase(const PortBase&) = delete;
  PortBase& operator=(const PortBase&) = delete;
  Module& owner() const { return *info_->owner; }
  const std::string& path() const { return info_->path; }
  bool isInput() const { return info_->input; }
  ChannelBase* channel() const { return channel_; }

protected:
  friend class ChannelBase;
  // 24 bytes: a module's ports (a PE's link has twelve) share cache lines.
  ChannelBase* channel_ = nullptr;  // hot: first after the vtable
  const PortInfo* info_;
};

// Not polymorphic: a channel is owned (and destroyed) as its Channel<T> (whose destructor is
// virtual), and a vtable pointer here would push the reader's fields off the first cache line.
class alignas(64) ChannelBase {
public:
  ChannelBase(Simulator& sim, std::string path, unsigned latency, unsigned width,
              std::size_t capacity);
  ChannelBase(const ChannelBase&) = delete;
  ChannelBase& operator=(const ChannelBase&) = delete;

  const std::string& path() const { return path_; }
  unsigned latency() const { return latency_; }
  unsigned width() const { return width_; }
  std::size_t capacity() const { return capacity_; }
  PortBase* writerPort() const { return from_; }
  PortBase* readerPort() const { return to_; }
  std::uint64_t words() const { return tail_ - preloaded_; }  // words pushed
  std::uint64_t transfers() const { return transfers_; }      // cycles with at least one push
  std::size_t maxOccupancy() const { return maxOcc_; }
  std::size_t occupancy() const { return std::size_t(tail_ - head_); }  // in flight + waiting

protected:
  friend class sim::Simulator;  // partitions: marks the channels between them, takes the snapshots
  ~ChannelBase() = default;
  void bind(PortBase& from, PortBase& to);
  [[noreturn]] void failPush() const;
  [[noreturn]] void failPop() const;
  // The arrival cycle stored in the slot of word i (Channel<T> lays its slots out with the
  // arrival first, slotBytes_ apart).
  Cycle slotArrival(std::uint64_t i) const {
    return *reinterpret_cast<const Cycle*>(static_cast<const char*>(ring_) + std::size_t((i - base_) & mask_) * slotBytes_);
  }
  // The head word's arrival, kept in headArrival_ (within one partition).
  void refreshHeadArrival() { headArrival_ = head_ != tail_ ? slotArrival(head_) : kNever; }

  // Words are numbered by two monotonic counters: tail_ (words ever put in, preloads included)
  // and head_ (words ever popped). Per-cycle push/pop counts are lazily reset: pushBase_ /
  // popBase_ are the (low 32 bits of) tail_ / head_ at the first push / pop of cycle pushStamp_
  // / popStamp_. The writer sees the occupancy as of the start of the cycle plus its own
  // pushes: tail_ - (popStamp_ == now ? popBase_ : head_).
  //
  // The first cache line holds everything canPop() and canPush() read, so that polling
  // a channel (most stages look at several inputs a cycle, most of them empty) touches one line
  // of it and not its ring: headArrival_ is the arrival of the oldest word (kNever when empty),
  // kept up to date by push and pop. Between partitions it is not used (writer and reader are
  // on different threads), and the reader tests the head slot's arrival instead.
  Simulator* sim_;
  Cycle headArrival_ = kNever;
  std::uint64_t tail_ = 0, head_ = 0;
  Cycle pushStamp_ = kNever, popStamp_ = kNever;
  std::uint32_t pushBase_ = 0, popBase_ = 0;
  std::uint32_t cap_;
  std::uint16_t width_;
  bool cross_ = false;
  // Then what push() and pop() add. Word i lives in ring slot (i - base_) & mask_;
  // whenever a pop empties the channel, base_ moves to the head, so the next word starts at
  // slot 0 again. A channel that rarely holds more than a word or two then keeps touching the
  // same one or two slots (cache lines), not all of its capacity in turn: with ten stages on
  // each of P PEs, those laps evicted each other's lines from L1 every cycle
  // (docs/performance.md). Not between partitions (the writer's thread would race with the
  // move).
  void* ring_ = nullptr;  // Slot<T>[mask_ + 1], set by Channel<T>
  std::uint64_t base_ = 0;
  std::uint32_t mask_ = 0, slotBytes_ = 0;
  unsigned latency_;
  std::uint32_t maxOcc_ = 0;
  Module* writer_ = nullptr;
  Module* reader_ = nullptr;
  std::uint64_t transfers_ = 0;
  // Between partitions (writer and reader on different threads): the writer counts the words
  // against the head as of the start of the cycle, and the reader scans up to the tail as of the
  // start of the cycle (words pushed in this cycle are not visible yet anyway). The kernel takes
  // both snapshots at the barrier before each cycle.
  std::uint64_t headSnap_ = 0, tailSnap_ = 0;
  // Cold: names and wiring.
  std::uint64_t preloaded_ = 0;
  std::size_t capacity_;
  PortBase* from_ = nullptr;
  PortBase* to_ = nullptr;
  std::string path_;
};

}  // namespace detail

template <class T> class In;
template <class T> class Out;

// Channel<T>: point-to-point, latency L >= 1 cycles, width W words per cycle on each side,
// capacity C words (default (L+1)*W: full throughput when the reader pops every cycle).
// A word pushed in cycle t can be popped from cycle t+L on. At most W pushes and W pops per
// cycle. A pop in cycle t frees its slot for the writer from cycle t+1 on. canPush() is false
// when W words were pushed this cycle or the channel is full (back-pressure).
template <class T>
class Channel : public detail::ChannelBase {
public:
  Channel(Simulator& sim, std::string path, unsigned latency = 1, unsigned width = 1,
          std::size_t capacity = 0)
      : ChannelBase(sim, std::move(path), latency, width, capacity) {
    std::size_t n = 1;
    while (n < capacity_) n <<= 1;
    if (n > kInline) {
      heap_ = std::make_unique<Slot[]>(n);
      ring_ = heap_.get();
    } else {
      ring_ = inline_;
    }
    mask_ = std::uint32_t(n - 1);
    slotBytes_ = std::uint32_t(sizeof(Slot));
  }
  Channel(Module& parent, const std::string& name, unsigned latency = 1, unsigned width = 1,
          std::size_t capacity = 0)
      : Channel(parent.simulator(), parent.path() + "." + name, latency, width, capacity) {}
  // Virtual here, not in ChannelBase: a Fifo may be owned through a Channel pointer, and this
  // vtable pointer sits before the (64-byte aligned) ChannelBase, off its hot first line.
  virtual ~Channel() = default;

  void connect(Out<T>& from, In<T>& to);

  // Put a word in before the run (or between runs); it is visible to the reader immediately.
  void preload(const T& v) {
    if (sim_->current_) throw ModelError("channel '" + path_ + "': preload() during evaluate");
    if (tail_ - head_ + 1 > cap_) throw ModelError("channel '" + path_ + "': preload beyond capacity");
    Slot& s = slot(tail_);
    s.arrival = sim_->now_;
    s.value = v;
    if (head_ == tail_) headArrival_ = s.arrival;
    ++tail_;
    ++preloaded_;
  }

private:
  friend class In<T>;
  friend class Out<T>;
  struct Slot {
    Cycle arrival = kNever;  // kNever while the slot is free (first: ChannelBase::slotArrival)
    T value;
  };
  Slot& slot(std::uint64_t i) const { return static_cast<Slot*>(ring_)[(i - base_) & mask_]; }
  // Words in the channel as the writer sees them in cycle `now` (this cycle's pops not freed).
  std::uint32_t writerOccupancy(Cycle now) const {
    if (cross_) return std::uint32_t(tail_ - headSnap_);
    return std::uint32_t(tail_) - (popStamp_ == now ? popBase_ : std::uint32_t(head_));
  }
  // A slot's arrival is the one word both sides touch in a cycle (an empty channel's head slot,
  // which the writer may fill while the reader tests it): a relaxed atomic, a plain move on x86.
  // (The builtins, not std::atomic_ref<const Cycle>: GCC 12 compiles that one's load through a
  // temporary on the stack, a few instructions on every canPop.)
  static Cycle arrivalOf(const Slot& s) { return __atomic_load_n(&s.arrival, __ATOMIC_RELAXED); }
  static void setArrival(Slot& s, Cycle c) { __atomic_store_n(&s.arrival, c, __ATOMIC_RELAXED); }

  // Writer side.
  bool canPush() const {
    const Cycle now = sim_->now_;
    if (writerOccupancy(now) >= cap_) return false;
    return pushStamp_ != now || std::uint32_t(tail_) - pushBase_ < width_;
  }
  void push(const T& v) {
    const Cycle now = sim_->now_;
    const std::uint32_t occ = writerOccupancy(now);
    if (occ >= cap_) failPush();
    if (pushStamp_ != now) {
      pushStamp_ = now;
      pushBase_ = std::uint32_t(tail_);
      ++transfers_;
    } else if (std::uint32_t(tail_) - pushBase_ >= width_) {
      failPush();
    }
    Slot& s = slot(tail_);
    s.value = v;
    setArrival(s, now + latency_);
    if (!cross_ && head_ == tail_) headArrival_ = now + latency_;
    ++tail_;
    // Occupancy as the writer sees it (pops of this cycle still count): order-independent.
    if (occ + 1 > maxOcc_) maxOcc_ = occ + 1;
    // Across partitions the reader's asleep_ flag is its thread's (it may be waking up right
    // now): the wake-up goes to the barrier, which delivers it if the reader is asleep then.
    if (cross_) sim_->deferWake(writer_->partition_, reader_, now + latency_);
    else if (reader_->asleep_) sim_->schedule(reader_, now + latency_);
  }
  // Reader side.
  bool canPop() const {
    const Cycle now = sim_->now_;
    if ((cross_ ? arrivalOf(slot(head_)) : headArrival_) > now) return false;  // also when empty (kNever)
    return popStamp_ != now || std::uint32_t(head_) - popBase_ < width_;
  }
  const T& peek() const {
    if (!canPop()) failPop();
    return slot(head_).value;
  }
  const T* front() const { return canPop() ? &slot(head_).value : nullptr; }
  T pop() {
    if (!canPop()) failPop();
    T v = std::move(slot(head_).value);
    drop();
    return v;
  }
  // pop() without its test, for the word front() has just returned (checked in debug builds).
  void drop() {
    assert(canPop());
    const Cycle now = sim_->now_;
    if (popStamp_ != now) {
      popStamp_ = now;
      popBase_ = std::uint32_t(head_);
    }
    // A sleeping writer only cares if this pop ends "full": canPush() turns true next cycle.
    // (Cheap test first: the channel is rarely full. Across partitions the writer's state is
    // its thread's: the test is on the tail as of the start of the cycle, and the barrier
    // delivers the wake-up if the writer is asleep then.)
    if (cross_) {
      if (std::uint32_t(tailSnap_) - popBase_ == cap_) sim_->deferWake(reader_->partition_, writer_, now + 1);
    } else if (std::uint32_t(tail_) - popBase_ == cap_ && writer_->asleep_) {
      sim_->schedule(writer_, now + 1);
    }
    slot(head_).arrival = kNever;
    ++head_;
    if (!cross_) {
      if (head_ == tail_) {
        base_ = head_;
        headArrival_ = kNever;
      } else {
        headArrival_ = slot(head_).arrival;
      }
    }
  }
  // Words the reader can see now (ignoring the per-cycle width limit).
  std::size_t visible() const {
    const Cycle now = sim_->now_;
    const std::uint64_t end = cross_ ? tailSnap_ : tail_;
    std::uint64_t i = head_;
    while (i != end && slot(i).arrival <= now) ++i;
    return std::size_t(i - head_);
  }
  // visible() > 0 in one test: arrivals are in push order (one latency), so the head tells.
  bool anyVisible() const {
    if (!cross_) return headArrival_ <= sim_->now_;
    return head_ != tailSnap_ && arrivalOf(slot(head_)) <= sim_->now_;
  }
  Cycle nextArrivalAfter(Cycle now) const {
    for (std::uint64_t i = head_; i != tail_; ++i) {
      Cycle a = slot(i).arrival;
      if (a > now) return a;
    }
    return kNever;
  }
  // For a writer going to sleep at the end of cycle `now`: canPush() turns from false to true
  // in now+1 if the channel is full (counting this cycle's pops) and something was popped.
  Cycle nextSpaceAfter(Cycle now) const {
    return (popStamp_ == now && std::uint32_t(head_) != popBase_ &&
            std::uint32_t(tail_) - popBase_ >= cap_)
               ? now + 1
               : kNever;
  }

  static constexpr std::size_t kInline = sizeof(Slot) <= 32 ? 4 : 1;
  Slot inline_[kInline];  // small rings live inside the channel
  std::unique_ptr<Slot[]> heap_;
};

// Fifo<T>: a bounded FIFO of `depth` words: a channel of latency 1 (a word pushed in cycle t can
// be popped from t+1 on), `width` pushes and pops per cycle (default 1) and capacity `depth`.
// A full FIFO stalls its writer (canPush() false), an empty one its reader (canPop() false).
template <class T>
class Fifo : public Channel<T> {
public:
  Fifo(Simulator& sim, std::string path, std::size_t depth, unsigned width = 1)
      : Channel<T>(sim, std::move(path), 1, width, depth) {}
  Fifo(Module& parent, const std::string& name, std::size_t depth, unsigned width = 1)
      : Channel<T>(parent, name, 1, width, depth) {}
  std::size_t depth() const { return this->capacity(); }
};

// In<T>: the reading end of a Channel/Fifo, owned by a module. Popping when canPop() is false is
// a ModelError naming the module and the channel.
template <class T>
class In final : public detail::PortBase {
public:
  In(Module& owner, std::string name) : PortBase(owner, std::move(name), true) {}
  bool canPop() const { return ch()->canPop(); }
  const T& peek() const { return ch()->peek(); }
  T pop() { return ch()->pop(); }
  // The word pop() would return, or nullptr where canPop() is false: one test where canPop(),
  // peek() and pop() make three. Take it with drop() in the same cycle.
  const T* front() const { return ch()->front(); }
  void drop() { ch()->drop(); }
  std::size_t visible() const { return ch()->visible(); }
  bool anyVisible() const { return ch()->anyVisible(); }
  Cycle nextEventAfter(Cycle now) const override { return ch()->nextArrivalAfter(now); }

private:
  Channel<T>* ch() const { return static_cast<Channel<T>*>(channel_); }
};

// Out<T>: the writing end. Pushing when canPush() is false is a ModelError.
template <class T>
class Out final : public detail::PortBase {
public:
  Out(Module& owner, std::string name) : PortBase(owner, std::move(name), false) {}
  bool canPush() const { return ch()->canPush(); }
  void push(const T& v) { ch()->push(v); }
  Cycle nextEventAfter(Cycle now) const override { return ch()->nextSpaceAfter(now); }

private:
  Channel<T>* ch() const { return static_cast<Channel<T>*>(channel_); }
};

template <class T>
void Channel<T>::connect(Out<T>& from, In<T>& to) {
  bind(from, to);
}

// ---------------------------------------------------------------------------------------------
// Inline members that need the full Simulator.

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

template <class T>
void Simulator::trace(const Register<T>& r, unsigned width) {
  if constexpr (std::is_integral_v<T> || std::is_enum_v<T>) {
    if (width == 0) width = std::is_same_v<T, bool> ? 1 : unsigned(sizeof(T) * 8);
    const Register<T>* p = &r;
    trace(r.path(), width, [p] { return static_cast<std::uint64_t>(p->read()); });
  } else {
    static_assert(std::is_integral_v<T>, "trace(Register<T>) needs an integral or enum T; use "
                                         "trace(path, width, function) for other types");
  }
}

template <class T>
void Simulator::trace(const Channel<T>& c, unsigned width) {
  const Channel<T>* p = &c;
  trace(c.path() + ".occupancy", width, [p] { return std::uint64_t(p->occupancy()); });
}

}  // namespace sim
