// sim/kind.h: Kind<Derived>, the instances of one module type evaluated in one typed loop a
// cycle, and Lane<T>, a bank of channels of one latency, width and capacity laid out side by
// side, with its ends LaneIn<T> and LaneOut<T>. sim/kernel.h has the overview; docs/sim-kernel.md,
// "Kinds and lanes", the rules.
//
// A model of P identical elements built from modules has P objects a stage and a channel object
// for every pair of stages: every cycle visits each one's lines through a virtual call. A kind
// keeps the P instances' state in arrays and evaluates them in one non-virtual loop; a lane keeps
// its P channels' state in one array, a cache line a channel, and their words in another, so
// that the loop walks them in order without a port or a channel object between. The rules are
// the module's and the channel's, exactly:
//   - an instance is evaluated in exactly the cycles a module would be: it sleeps with sleep(i)
//     and wakes when a word becomes visible on a lane it reads, space frees on a lane it writes
//     (after a full cycle), or at sleepUntil(i, c);
//   - its busy, stall and idle cycles are a module's, reported under the instance's path;
//   - a lane's channel k behaves as a Channel<T> (a word pushed in cycle t is visible from t+L,
//     at most W pushes and W pops a cycle, a pop frees its slot for the writer from the next
//     cycle) and reports words, transfers and max_occupancy under its own path.
// Statistics, evaluation counts and skipped stretches are therefore those of the same model built
// from modules and channels (tests/sim/test_kind.cpp builds both and compares them key by key).
//
//   struct Node : sim::Kind<Node> {          // a ring: instance i passes a word to i + 1
//     sim::Lane<int> next;                   // next's channel i runs from instance i to i + 1
//     sim::StallCause full_{"out_full"};
//     Node(sim::Module& parent, std::vector<std::string> paths, std::vector<std::string> links);
//     void step(Index i, sim::Cycle now) {   // called by Kind<Node>::evaluate for each instance due
//       const Index from = i ? i - 1 : Index(size() - 1);
//       const int* v = next.front(from, now);
//       if (!v) return sleep(i);             // woken by the next word on next[from]
//       if (!next.canPush(i, now)) return sleepStalled(i, full_.id(*this));
//       const int w = *v + 1;
//       next.drop(from, now);
//       next.push(i, w, now);
//       busy(i);
//     }
//   };
//   // wiring: next.connect(i, {node, i}, {node, (i + 1) % P}) for every i
//
// Limits (each a ModelError where it can be detected): a lane's two ends are in one partition;
// an instance's wake sources are its lanes and sleepUntil (a register cannot wake an instance).
#pragma once

#include <cassert>
#include <cstddef>
#include <cstdint>
#include <deque>
#include <memory>
#include <string>
#include <string_view>
#include <vector>

#include "sim/simulator.h"

namespace sim {

class KindBase;

namespace detail {

// One end of a lane's channel: an instance of a kind, or a plain module.
struct LaneEnd {
  LaneEnd() = default;
  LaneEnd(Module& m) : module(&m) {}  // NOLINT(google-explicit-constructor): either end reads as a name
  LaneEnd(KindBase& k, std::uint32_t i);
  Module* module = nullptr;  // the module, or the kind
  KindBase* kind = nullptr;
  std::uint32_t instance = 0;
};

// Lane<T> without the words: every channel's state, one cache line a channel, in one array.
class LaneBase {
 public:
  LaneBase(Simulator& sim, std::vector<std::string> paths, unsigned latency, unsigned width, std::size_t capacity);
  LaneBase(const LaneBase&) = delete;
  LaneBase& operator=(const LaneBase&) = delete;

  // Channel k runs from `writer` to `reader`; every channel is connected once before a run.
  void connect(std::size_t k, LaneEnd writer, LaneEnd reader);

  std::size_t size() const { return paths_.size(); }
  const std::string& path(std::size_t k) const { return paths_[k]; }
  unsigned latency() const { return latency_; }
  unsigned width() const { return width_; }
  std::size_t capacity() const { return cap_; }
  std::uint64_t words(std::size_t k) const { return counts_[k].words; }
  std::uint64_t transfers(std::size_t k) const { return counts_[k].transfers; }
  std::size_t maxOccupancy(std::size_t k) const { return hot_[k].maxOcc; }
  std::size_t occupancy(std::size_t k) const { return hot_[k].tail - hot_[k].head; }
  // Channel k's ends, for structural checks of a model.
  const LaneEnd& writerEnd(std::size_t k) const { return writer_[k]; }
  const LaneEnd& readerEnd(std::size_t k) const { return reader_[k]; }

  // As a Channel: a word is visible to the reader, within the per-cycle width. Every call that
  // takes `now` must be given the simulator's now() (a kind's step has it in a register; the
  // overloads without it read it from the simulator).
  bool canPop(std::size_t k, Cycle now) const {
    assert(now == sim_->now_);
    const Hot& h = hot_[k];
    if (h.headArrival > now) return false;  // also when empty (kNever)
    return h.popStamp != now || h.head - h.popBase < width_;
  }
  bool canPush(std::size_t k, Cycle now) const {
    assert(now == sim_->now_);
    const Hot& h = hot_[k];
    if (writerOccupancy(h, now) >= cap_) return false;
    return h.pushStamp != now || h.tail - h.pushBase < width_;
  }
  // A word is visible, whatever this cycle's pops (In<T>::anyVisible).
  bool anyVisible(std::size_t k) const { return hot_[k].headArrival <= sim_->now(); }
  bool canPop(std::size_t k) const { return canPop(k, sim_->now()); }
  bool canPush(std::size_t k) const { return canPush(k, sim_->now()); }
  // For a sleeping end: the first cycle after `now` in which its view of channel k changes.
  Cycle nextArrivalAfter(std::size_t k, Cycle now) const;
  Cycle nextSpaceAfter(std::size_t k, Cycle now) const {
    const Hot& h = hot_[k];
    return (h.popStamp == now && h.head != h.popBase && h.tail - h.popBase >= cap_) ? now + 1 : kNever;
  }

 protected:
  friend class sim::Simulator;  // statistics and the wiring checks
  ~LaneBase() = default;

  // What Channel<T> keeps on its first line, for one channel (the same rules: sim/channel.h),
  // with word numbers modulo 2^32 (differences stay exact while fewer than 2^31 are in flight)
  // and, instead of the ends' objects, where their asleep flags are: a push tests one byte.
  struct alignas(64) Hot {
    Cycle headArrival = kNever;
    Cycle pushStamp = kNever, popStamp = kNever;
    std::uint32_t head = 0, tail = 0;
    std::uint32_t pushBase = 0, popBase = 0, maxOcc = 0;
    const bool* writerAsleep = nullptr;
    const bool* readerAsleep = nullptr;
  };
  struct Counts {
    std::uint64_t words = 0, transfers = 0;
  };

  // Word i of channel k. (Channel<T> restarts an emptied ring at slot 0, so that a channel of
  // large words that rarely holds more than one keeps touching one line; a lane's slots are a
  // few small words side by side, and the restart cost more instructions than it saved lines.)
  std::size_t slot(std::size_t k, std::uint32_t i) const { return (k << shift_) | (i & mask_); }
  static std::uint32_t writerOccupancy(const Hot& h, Cycle now) {
    return h.tail - (h.popStamp == now ? h.popBase : h.head);
  }
  // The bookkeeping of a push into slot(k, tail) and of a pop of slot(k, head); Lane<T> moves the word.
  std::size_t beginPush(std::size_t k, Cycle now);
  std::size_t beginPop(std::size_t k, Cycle now) const {
    if (!canPop(k, now)) failPop(k);
    return slot(k, hot_[k].head);
  }
  void finishPop(std::size_t k, Cycle now);
  std::size_t beginPreload(std::size_t k);
  [[noreturn]] void failPush(std::size_t k) const;
  [[noreturn]] void failPop(std::size_t k) const;
  void wake(const LaneEnd& end, Cycle c) const;  // the end is asleep: its wake-up, no later than c
  void checkWiring() const;                      // every channel connected, both ends in one partition
  void reportStats(Stats& s) const;

  Simulator* sim_;
  Hot* hot_;        // hotStore_, aligned
  Cycle* arrival_;  // [k << shift_ | slot]
  std::uint32_t cap_, mask_ = 0, shift_ = 0;
  std::uint16_t width_;
  unsigned latency_;
  std::vector<Counts> counts_;
  std::vector<LaneEnd> writer_, reader_;
  // Cold.
  std::vector<Hot> hotStore_;
  std::vector<Cycle> arrivalStore_;
  std::vector<std::string> paths_;
  // A plain module's wake source for one channel (a kind's instances keep theirs in the kind,
  // without a virtual call).
  struct ModuleSource final : WakeSource {
    ModuleSource(const LaneBase& l, std::size_t c, bool in) : lane(&l), k(c), input(in) {}
    Cycle nextEventAfter(Cycle now) const override {
      return input ? lane->nextArrivalAfter(k, now) : lane->nextSpaceAfter(k, now);
    }
    const LaneBase* lane;
    std::size_t k;
    bool input;
  };
  std::deque<ModuleSource> sources_;
};

}  // namespace detail

// Lane<T>: `paths.size()` channels of latency L >= 1, width W words a cycle each side and
// capacity C words (default (L+1)*W), each behaving as a Channel<T> (sim/channel.h).
template <class T>
class Lane : public detail::LaneBase {
 public:
  Lane(Simulator& sim, std::vector<std::string> paths, unsigned latency = 1, unsigned width = 1,
       std::size_t capacity = 0)
      : LaneBase(sim, std::move(paths), latency, width, capacity), values_(arrivalStore_.size()) {}

  void push(std::size_t k, const T& v, Cycle now) { values_[beginPush(k, now)] = v; }
  // push() of a word built in place: the slot it occupies, to be filled in this cycle (no reader
  // sees it before now + L). A stage that passes a transformed copy on saves the copy.
  T& pushSlot(std::size_t k, Cycle now) { return values_[beginPush(k, now)]; }
  // The word pop(k) would return, or nullptr where canPop(k) is false; take it with drop(k).
  const T* front(std::size_t k, Cycle now) const { return canPop(k, now) ? &values_[slot(k, hot_[k].head)] : nullptr; }
  void drop(std::size_t k, Cycle now) {
    assert(canPop(k, now));
    finishPop(k, now);
  }
  T pop(std::size_t k, Cycle now) {
    T v = std::move(values_[beginPop(k, now)]);
    finishPop(k, now);
    return v;
  }
  const T& peek(std::size_t k) const {
    if (!canPop(k)) failPop(k);
    return values_[slot(k, hot_[k].head)];
  }
  void push(std::size_t k, const T& v) { push(k, v, sim_->now()); }
  const T* front(std::size_t k) const { return front(k, sim_->now()); }
  void drop(std::size_t k) { drop(k, sim_->now()); }
  T pop(std::size_t k) { return pop(k, sim_->now()); }
  // Put a word in before the run (or between runs); it is visible to the reader immediately.
  void preload(std::size_t k, const T& v) { values_[beginPreload(k)] = v; }

 private:
  std::vector<T> values_;
};

// A plain module's view of one of a lane's channels, used as an In<T> and an Out<T> are.
template <class T>
class LaneIn {
 public:
  LaneIn() = default;
  LaneIn(Lane<T>& lane, std::size_t k) : lane_(&lane), k_(k) {}
  bool canPop() const { return lane_->canPop(k_); }
  const T* front() const { return lane_->front(k_); }
  const T& peek() const { return lane_->peek(k_); }
  bool anyVisible() const { return lane_->anyVisible(k_); }
  void drop() { lane_->drop(k_); }
  T pop() { return lane_->pop(k_); }

 private:
  Lane<T>* lane_ = nullptr;
  std::size_t k_ = 0;
};

template <class T>
class LaneOut {
 public:
  LaneOut() = default;
  LaneOut(Lane<T>& lane, std::size_t k) : lane_(&lane), k_(k) {}
  bool canPush() const { return lane_->canPush(k_); }
  void push(const T& v) { lane_->push(k_, v); }

 private:
  Lane<T>* lane_ = nullptr;
  std::size_t k_ = 0;
};

// KindBase: the instances' schedule and statistics, in arrays indexed by instance. To the
// simulator a kind is one module, awake while any instance is; it reports no cycles of its own.
class KindBase : public Module, private detail::WakeSource {
 public:
  using Index = std::uint32_t;
  // One instance per path (its statistics' prefix, as a module's path).
  KindBase(Module& parent, std::string name, std::vector<std::string> instancePaths);

  std::size_t size() const { return count_; }
  const std::string& instancePath(Index i) const { return paths_[i]; }

  // An instance's Module::busy(), stall(), sleep() and the rest, with the same rules.
  void busy(Index i) {
    Mark& m = marks_[i];
    if (m.cycle == cycle_) {
      if (m.kind >= 0) {
        --stalls_[std::size_t(m.kind)][i];
        ++m.busy;
        m.kind = -1;
      }
      return;
    }
    m.cycle = cycle_;
    m.kind = -1;
    ++m.busy;
  }
  void stall(Index i, int cause) {
    used_[i] |= 1u << cause;
    Mark& m = marks_[i];
    if (m.cycle == cycle_) return;
    m.cycle = cycle_;
    m.kind = cause;
    ++stalls_[std::size_t(cause)][i];
  }
  // A cause interned once for all instances (StallCause::id calls it); an instance reports it
  // from its first stall on it, as a module reports a cause from its first StallCause::id.
  int stallCause(std::string_view cause);
  // The same, reported by every instance from now on, as a module's stallCause() in its constructor.
  int stallCauseForAll(std::string_view cause);
  void sleep(Index i) { sleepRequested_[i] = 1; }
  void sleepStalled(Index i, int cause) {
    stall(i, cause);
    reqCause_[i] = cause;
    sleep(i);
  }
  void sleepUntil(Index i, Cycle c) {
    if (c < sleepLimit_[i]) sleepLimit_[i] = c;
    sleep(i);
  }
  bool asleep(Index i) const { return asleep_[i]; }

  // Statistics under an instance's path ("<instance path>.<name>"), as Module::counter().
  Counter& counter(Index i, const std::string& name);
  Histogram& histogram(Index i, const std::string& name, double lo, double hi, std::size_t bins);

  std::uint64_t busyCycles(Index i) const { return marks_[i].busy; }
  std::uint64_t stallCycles(Index i) const;
  std::uint64_t stallCycles(Index i, std::string_view cause) const;
  std::uint64_t idleCycles(Index i) const { return now() - marks_[i].busy - stallCycles(i); }

 protected:
  // Runs step(i) for every instance due in this cycle, in index order, and puts the instances
  // that asked to sleep to sleep right after their step (equivalent to the end of the cycle: a
  // lane's event later in the cycle wakes them as it would wake a sleeping module).
  template <class Step>
  void evaluateInstances(Cycle now, Step&& step) {
    const Index n = count_;
    cycle_ = now;
    std::uint64_t evaluated = 0;
    for (Index i = 0; i < n; ++i) {
      if (asleep_[i]) {
        if (wake_[i] > now) continue;
        wakeUp(i, now);
      }
      step(i);
      ++evaluated;
      if (sleepRequested_[i]) finishSleep(i, now);
    }
    countEvaluations(evaluated);
    if (awake_ == 0) Module::sleep();
  }

 private:
  friend class detail::LaneBase;
  struct Source {
    const detail::LaneBase* lane;
    std::size_t k;
    bool input;
  };
  void addSource(Index i, const detail::LaneBase& lane, std::size_t k, bool input) {
    sources_[i].push_back({&lane, k, input});
  }
  // A lane's event for instance i in cycle c: lowers a sleeping instance's wake-up.
  void wakeInstance(Index i, Cycle c);
  const bool* asleepFlag(Index i) const { return &asleep_[i]; }
  void wakeUp(Index i, Cycle now);
  void finishSleep(Index i, Cycle now);
  void countEvaluations(std::uint64_t evaluated);
  Cycle nextEventAfter(Cycle now) const override;  // the kind's own wake source: its first instance due
  void reportStats(Stats& s) const override;
  std::size_t instanceCount() const override { return paths_.size(); }

  // Hot, one entry an instance.
  std::unique_ptr<bool[]> asleep_;  // not a vector: the lanes keep pointers to the flags
  std::vector<std::uint8_t> sleepRequested_;
  // The cycle a busy() or stall() classified last, and how (-1 busy, >= 0 a stall cause), as
  // Module's markCycle_ and markKind_; with the busy cycles, on one line for the three.
  struct Mark {
    Cycle cycle = kNever;
    std::uint64_t busy = 0;
    int kind = 0;
  };
  Index count_;
  Cycle cycle_ = kNever;  // the cycle being evaluated
  std::vector<Mark> marks_;
  std::vector<Cycle> wake_, sleepLimit_, sleepSince_;
  std::vector<int> sleepCause_, reqCause_;
  std::vector<std::vector<std::uint64_t>> stalls_;  // [cause][instance]
  std::vector<std::uint32_t> used_;                 // the causes an instance has stalled on, a bit each
  std::size_t awake_;
  // Cold.
  std::vector<std::string> paths_, causes_;
  std::vector<std::vector<Source>> sources_;
};

// Kind<Derived>: Derived has `void step(Index i, Cycle now)` and calls evaluateInstances from its
// evaluate(), so that every instance's step is a direct call the compiler can inline.
template <class Derived>
class Kind : public KindBase {
 public:
  using KindBase::KindBase;
  void evaluate(Cycle now) override {
    Derived& self = static_cast<Derived&>(*this);
    evaluateInstances(now, [&](Index i) { self.step(i, now); });
  }
};

// ------------------------------------------------------------- inline: every word passes here

inline void KindBase::wakeInstance(Index i, Cycle c) {
  if (!asleep_[i] || c >= wake_[i]) return;
  wake_[i] = c;
  if (Module::asleep_) sim_->schedule(this, c);
}

namespace detail {

inline LaneEnd::LaneEnd(KindBase& k, std::uint32_t i) : module(&k), kind(&k), instance(i) {}

inline void LaneBase::wake(const LaneEnd& end, Cycle c) const {
  if (end.kind)
    end.kind->wakeInstance(end.instance, c);
  else
    sim_->schedule(end.module, c);
}

inline std::size_t LaneBase::beginPush(std::size_t k, Cycle now) {
  assert(now == sim_->now_);
  Hot& h = hot_[k];
  const std::uint32_t occ = writerOccupancy(h, now);
  if (occ >= cap_) failPush(k);
  if (h.pushStamp != now) {
    h.pushStamp = now;
    h.pushBase = h.tail;
    ++counts_[k].transfers;
  } else if (h.tail - h.pushBase >= width_) {
    failPush(k);
  }
  ++counts_[k].words;
  const std::size_t s = slot(k, h.tail);
  const Cycle arrival = now + latency_;
  arrival_[s] = arrival;
  if (h.head == h.tail) h.headArrival = arrival;
  ++h.tail;
  if (occ + 1 > h.maxOcc) h.maxOcc = occ + 1;  // as the writer sees it: order-independent
  if (*h.readerAsleep) wake(reader_[k], arrival);
  return s;
}

inline void LaneBase::finishPop(std::size_t k, Cycle now) {
  assert(now == sim_->now_);
  Hot& h = hot_[k];
  if (h.popStamp != now) {
    h.popStamp = now;
    h.popBase = h.head;
  }
  // A sleeping writer only cares if this pop ends "full": canPush() turns true next cycle.
  if (h.tail - h.popBase == cap_ && *h.writerAsleep) wake(writer_[k], now + 1);
  ++h.head;  // (a freed slot's arrival is never read: no clearing it)
  h.headArrival = h.head == h.tail ? kNever : arrival_[slot(k, h.head)];
}

}  // namespace detail

}  // namespace sim
