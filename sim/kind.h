// sim/kind.h: Kind<Derived>, the instances of one module type evaluated in one typed loop a
// cycle, and Lane<T>, a bank of channels of one latency, width and capacity laid out side by
// side, with its ends LaneIn<T> and LaneOut<T>. sim/kernel.h has the overview; docs/sim-kernel.md,
// "Kinds and lanes", the rules.
//
// A model of P identical elements built from modules has P objects a stage and a channel object
// for every pair of stages: every cycle visits each one's lines through a virtual call. A kind
// keeps the P instances' state in arrays and evaluates them in one non-virtual loop; a lane keeps
// its P channels' counters in arrays, so that the loop walks them in order, a cache line for
// eight instances' counter instead of a line or two for each. The rules are the module's and the
// channel's, exactly:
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
//   struct Node : sim::Kind<Node> {
//     sim::Lane<int> next;  // next[i] runs from instance i to instance i+1
//     Node(sim::Module& parent, std::vector<std::string> paths, std::vector<std::string> links);
//     void step(Index i, sim::Cycle) {
//       const int* v = next.front(left(i));
//       if (!v) return sleep(i);
//       if (!next.canPush(i)) return sleepStalled(i, full_.id(*this));
//       int w = *v + 1; next.drop(left(i)); next.push(i, w); busy(i);
//     }
//     void evaluate(sim::Cycle now) override { evaluateInstances(now); }
//   };
//
// Limits (each a ModelError where it can be detected): a lane's two ends are in one partition;
// an instance's wake sources are its lanes and sleepUntil (a register cannot wake an instance).
#pragma once

#include <cassert>
#include <cstddef>
#include <cstdint>
#include <deque>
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

// Lane<T> without the words: every channel's counters, in arrays indexed by channel.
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
  std::uint64_t words(std::size_t k) const { return tail_[k] - preloaded_[k]; }
  std::uint64_t transfers(std::size_t k) const { return transfers_[k]; }
  std::size_t maxOccupancy(std::size_t k) const { return maxOcc_[k]; }
  std::size_t occupancy(std::size_t k) const { return std::size_t(tail_[k] - head_[k]); }

  // As a Channel: a word is visible to the reader, within the per-cycle width.
  bool canPop(std::size_t k) const {
    const Cycle now = sim_->now_;
    if (headArrival_[k] > now) return false;  // also when empty (kNever)
    return popStamp_[k] != now || std::uint32_t(head_[k]) - popBase_[k] < width_;
  }
  bool canPush(std::size_t k) const {
    const Cycle now = sim_->now_;
    if (writerOccupancy(k, now) >= cap_) return false;
    return pushStamp_[k] != now || std::uint32_t(tail_[k]) - pushBase_[k] < width_;
  }
  // For a sleeping end: the first cycle after `now` in which its view of channel k changes.
  Cycle nextArrivalAfter(std::size_t k, Cycle now) const;
  Cycle nextSpaceAfter(std::size_t k, Cycle now) const {
    return (popStamp_[k] == now && std::uint32_t(head_[k]) != popBase_[k] &&
            std::uint32_t(tail_[k]) - popBase_[k] >= cap_)
               ? now + 1
               : kNever;
  }

 protected:
  friend class sim::Simulator;  // statistics and the wiring checks
  ~LaneBase() = default;

  std::size_t slot(std::size_t k, std::uint64_t i) const {
    return (k << shift_) | std::size_t((i - base_[k]) & mask_);
  }
  std::uint32_t writerOccupancy(std::size_t k, Cycle now) const {
    return std::uint32_t(tail_[k]) - (popStamp_[k] == now ? popBase_[k] : std::uint32_t(head_[k]));
  }
  // The bookkeeping of a push into slot(k, tail) and of a pop of slot(k, head); Lane<T> moves the word.
  std::size_t beginPush(std::size_t k);
  std::size_t beginPop(std::size_t k) const {
    if (!canPop(k)) failPop(k);
    return slot(k, head_[k]);
  }
  void finishPop(std::size_t k);
  std::size_t beginPreload(std::size_t k);
  [[noreturn]] void failPush(std::size_t k) const;
  [[noreturn]] void failPop(std::size_t k) const;
  void wake(const LaneEnd& end, Cycle c) const;
  void checkWiring() const;  // every channel connected, both ends in one partition
  void reportStats(Stats& s) const;

  Simulator* sim_;
  // Hot, one entry a channel (see Channel<T> for the meaning of each: the same fields, laid out
  // by channel instead of by object).
  std::vector<Cycle> headArrival_;
  std::vector<std::uint64_t> head_, tail_, base_;
  std::vector<Cycle> pushStamp_, popStamp_;
  std::vector<std::uint32_t> pushBase_, popBase_, maxOcc_;
  std::vector<std::uint64_t> transfers_, preloaded_;
  std::vector<Cycle> arrival_;  // [k << shift_ | slot]
  std::vector<LaneEnd> writer_, reader_;
  std::uint32_t cap_, mask_ = 0, shift_ = 0;
  std::uint16_t width_;
  unsigned latency_;
  // Cold.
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
      : LaneBase(sim, std::move(paths), latency, width, capacity), values_(arrival_.size()) {}

  void push(std::size_t k, const T& v) { values_[beginPush(k)] = v; }
  // The word pop(k) would return, or nullptr where canPop(k) is false; take it with drop(k).
  const T* front(std::size_t k) const { return canPop(k) ? &values_[slot(k, head_[k])] : nullptr; }
  void drop(std::size_t k) {
    assert(canPop(k));
    finishPop(k);
  }
  T pop(std::size_t k) {
    T v = std::move(values_[beginPop(k)]);
    finishPop(k);
    return v;
  }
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

  std::size_t size() const { return paths_.size(); }
  const std::string& instancePath(Index i) const { return paths_[i]; }

  // An instance's Module::busy(), stall(), sleep() and the rest, with the same rules.
  void busy(Index i) {
    const Cycle n = now();
    if (markCycle_[i] == n) {
      if (markKind_[i] >= 0) {
        --stalls_[std::size_t(markKind_[i])][i];
        ++busy_[i];
        markKind_[i] = -1;
      }
      return;
    }
    markCycle_[i] = n;
    markKind_[i] = -1;
    ++busy_[i];
  }
  void stall(Index i, int cause) {
    used_[i] |= 1u << cause;
    const Cycle n = now();
    if (markCycle_[i] == n) return;
    markCycle_[i] = n;
    markKind_[i] = cause;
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
  bool asleep(Index i) const { return asleep_[i] != 0; }

  // Statistics under an instance's path ("<instance path>.<name>"), as Module::counter().
  Counter& counter(Index i, const std::string& name);
  Histogram& histogram(Index i, const std::string& name, double lo, double hi, std::size_t bins);

  std::uint64_t busyCycles(Index i) const { return busy_[i]; }
  std::uint64_t stallCycles(Index i) const;
  std::uint64_t stallCycles(Index i, std::string_view cause) const;
  std::uint64_t idleCycles(Index i) const { return now() - busy_[i] - stallCycles(i); }

 protected:
  // Runs step(i) for every instance due in this cycle, in index order, and puts the instances
  // that asked to sleep to sleep right after their step (equivalent to the end of the cycle: a
  // lane's event later in the cycle wakes them as it would wake a sleeping module).
  template <class Step>
  void evaluateInstances(Cycle now, Step&& step) {
    const Index n = Index(paths_.size());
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
  void addSource(Index i, const detail::LaneBase& lane, std::size_t k, bool input) { sources_[i].push_back({&lane, k, input}); }
  // A lane's event for instance i in cycle c: lowers a sleeping instance's wake-up.
  void wakeInstance(Index i, Cycle c);
  void wakeUp(Index i, Cycle now);
  void finishSleep(Index i, Cycle now);
  void countEvaluations(std::uint64_t evaluated);
  Cycle nextEventAfter(Cycle now) const override;  // the kind's own wake source: its first instance due
  void reportStats(Stats& s) const override;
  std::size_t instanceCount() const override { return paths_.size(); }

  // Hot, one entry an instance.
  std::vector<std::uint8_t> asleep_, sleepRequested_;
  std::vector<Cycle> wake_, markCycle_, sleepLimit_, sleepSince_;
  std::vector<int> markKind_, sleepCause_, reqCause_;
  std::vector<std::uint64_t> busy_;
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

namespace detail {
inline LaneEnd::LaneEnd(KindBase& k, std::uint32_t i) : module(&k), kind(&k), instance(i) {}
}  // namespace detail

}  // namespace sim
