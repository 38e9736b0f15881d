#include "sim/kernel.h"

#include <algorithm>
#include <chrono>
#include <iterator>
#include <thread>
#if defined(__x86_64__) || defined(__i386__)
#include <immintrin.h>
#endif

#include "sim/kind.h"
#include "sim/vcd.h"

namespace sim {

std::string indexed(std::string_view base, std::size_t index) {
  std::string s(base);
  s += '[';
  s += std::to_string(index);
  s += ']';
  return s;
}

// ----------------------------------------------------------------------------------- Module --

Module::Module(Simulator& sim, std::string name) : sim_(&sim), cold_(std::make_unique<Cold>()) {
  cold_->name = std::move(name);
  cold_->path = cold_->name;
  const std::string& full = cold_->path;
  if (cold_->name.empty()) throw ModelError("module with an empty name");
  if (sim.find(full)) throw ModelError("two modules named '" + full + "'");
  ordinal_ = std::uint32_t(sim.modules_.size());
  sim.modules_.push_back(this);
  sim.byPath_[full] = this;
  sim.parts_[0].active.push_back(this);
  sim.partitioned_ = false;
  sim.elaborated_ = false;
}

Module::Module(Module& parent, std::string name) : sim_(parent.sim_), cold_(std::make_unique<Cold>()) {
  cold_->parent = &parent;
  cold_->name = std::move(name);
  cold_->path = parent.path() + "." + cold_->name;
  const std::string& full = cold_->path;
  if (cold_->name.empty()) throw ModelError("module with an empty name under '" + parent.path() + "'");
  if (sim_->find(full)) throw ModelError("two modules named '" + full + "'");
  parent.cold_->children.push_back(this);
  ordinal_ = std::uint32_t(sim_->modules_.size());
  sim_->modules_.push_back(this);
  sim_->byPath_[full] = this;
  sim_->parts_[0].active.push_back(this);
  sim_->partitioned_ = false;
  sim_->elaborated_ = false;
}

void Module::evaluate(Cycle) {
  // Not overridden: a pure hierarchy node. Sleep for good (no wake sources).
  evaluates_ = false;
  sleep();
}

int Module::stallCause(std::string_view cause) {
  std::vector<std::string>& causes = cold_->causes;
  for (std::size_t i = 0; i < causes.size(); ++i)
    if (causes[i] == cause) return int(i);
  causes.emplace_back(cause);
  stalls_.push_back(0);
  return int(causes.size() - 1);
}

std::uint64_t Module::stallCycles() const {
  std::uint64_t n = 0;
  for (auto s : stalls_) n += s;
  if (asleep_ && sleepCause_ >= 0) n += sim_->now_ - sleepSince_;  // the stretch so far
  return n;
}

std::uint64_t Module::stallCycles(std::string_view cause) const {
  const std::vector<std::string>& causes = cold_->causes;
  for (std::size_t i = 0; i < causes.size(); ++i)
    if (causes[i] == cause) {
      std::uint64_t n = stalls_[i];
      if (asleep_ && sleepCause_ == int(i)) n += sim_->now_ - sleepSince_;
      return n;
    }
  return 0;
}

std::uint64_t Module::idleCycles() const { return sim_->now_ - busy_ - stallCycles(); }

void Module::reportStats(Stats& s) const {
  const std::string& p = path();
  s.counter(p + ".busy").set(busyCycles());
  s.counter(p + ".idle").set(idleCycles());
  s.counter(p + ".stall").set(stallCycles());
  for (const std::string& cause : stallCauses()) s.counter(p + ".stall." + cause).set(stallCycles(cause));
}

Counter& Module::counter(const std::string& name) {
  std::string path = this->path() + "." + name;
  auto [it, fresh] = sim_->counterIndex_.try_emplace(std::move(path), nullptr);
  if (fresh) it->second = &sim_->counterStore_.emplace_back();
  return *it->second;
}

Histogram& Module::histogram(const std::string& name, double lo, double hi, std::size_t bins) {
  return sim_->registry_.histogram(path() + "." + name, lo, hi, bins);
}

// ------------------------------------------------------------------------- Ports, Channels --

namespace detail {

PortBase::PortBase(Module& owner, std::string name, bool isInput)
    : info_(&owner.sim_->portInfo_.emplace_back(PortInfo{&owner, owner.path() + "." + std::move(name), isInput})) {
  owner.wakeSources_.push_back(this);
  owner.sim_->ports_.push_back(this);
  owner.sim_->elaborated_ = false;
}

ChannelBase::ChannelBase(Simulator& sim, std::string path, unsigned latency, unsigned width, std::size_t capacity)
    : sim_(&sim), cap_(std::uint32_t(capacity ? capacity : std::size_t(latency + 1) * width)),
      width_(std::uint16_t(width)), latency_(latency),
      capacity_(capacity ? capacity : std::size_t(latency + 1) * width), path_(std::move(path)) {
  if (capacity_ >= (std::size_t(1) << 31)) throw ModelError("channel '" + path_ + "': capacity too large");
  if (width > 0xFFFF) throw ModelError("channel '" + path_ + "': width must be at most 65535 words per cycle");
  if (latency < 1) throw ModelError("channel '" + path_ + "': latency must be >= 1 cycle");
  if (width < 1) throw ModelError("channel '" + path_ + "': width must be >= 1 word per cycle");
  sim.channels_.push_back(this);
  sim.elaborated_ = false;
}

void ChannelBase::bind(PortBase& from, PortBase& to) {
  if (from_ || to_)
    throw ModelError("channel '" + path_ + "' connected twice: already '" + from_->path() + "' -> '" + to_->path() +
                     "', again '" + from.path() + "' -> '" + to.path() + "'");
  if (from.channel_)
    throw ModelError("port '" + from.path() + "' of module '" + from.owner().path() + "' connected twice: to '" +
                     from.channel_->path() + "' and '" + path_ + "'");
  if (to.channel_)
    throw ModelError("port '" + to.path() + "' of module '" + to.owner().path() + "' connected twice: to '" +
                     to.channel_->path() + "' and '" + path_ + "'");
  if (from.owner().sim_ != sim_ || to.owner().sim_ != sim_)
    throw ModelError("channel '" + path_ + "' connects modules of another simulator");
  from_ = &from;
  to_ = &to;
  from.channel_ = this;
  to.channel_ = this;
  writer_ = &from.owner();
  reader_ = &to.owner();
}

void ChannelBase::failPush() const {
  const Cycle now = sim_->now_;
  std::string why = (pushStamp_ == now && std::uint32_t(tail_) - pushBase_ >= width_)
                        ? "more than width=" + std::to_string(width_) + " words in one cycle"
                        : "channel full (capacity " + std::to_string(capacity_) + ")";
  throw ModelError("module '" + writer_->path() + "' pushed to channel '" + path_ + "' in cycle " +
                   std::to_string(now) + " without canPush(): " + why);
}

void ChannelBase::failPop() const {
  const Cycle now = sim_->now_;
  std::string why = (popStamp_ == now && std::uint32_t(head_) - popBase_ >= width_)
                        ? "more than width=" + std::to_string(width_) + " words in one cycle"
                        : "nothing visible (empty)";
  throw ModelError("module '" + reader_->path() + "' popped channel '" + path_ + "' in cycle " + std::to_string(now) +
                   " without canPop(): " + why);
}

}  // namespace detail

// -------------------------------------------------------------------------------- Simulator --

Simulator::Simulator() = default;

Simulator::~Simulator() { closeVcd(); }

Module* Simulator::find(std::string_view path) const {
  auto it = byPath_.find(std::string(path));
  return it == byPath_.end() ? nullptr : it->second;
}

void Simulator::setEvaluationOrderSeed(std::uint64_t seed) {
  shuffle_ = true;
  shuffleSeed_ = seed;
  for (std::size_t i = 0; i < parts_.size(); ++i) parts_[i].rng.seed(seed + i);
}

void Simulator::setPartitions(unsigned count, std::function<unsigned(const Module&)> partitionOf) {
  if (current_) throw ModelError("setPartitions() called during evaluate of '" + current_->path() + "'");
  if (count < 1) throw ModelError("setPartitions(): at least one partition");
  if (count > 1 && !partitionOf) throw ModelError("setPartitions(): no partition function");
  // Gather every module's schedule, then deal it out again.
  std::vector<Module*> active;
  std::vector<Wake> heap;
  gatherSchedule(active, heap);
  for (const Partition& p : parts_) evaluations_ += p.evaluations;
  parts_.clear();
  parts_.resize(count);
  for (std::size_t i = 0; i < parts_.size(); ++i) parts_[i].rng.seed(shuffleSeed_ + i);
  partitionOf_ = count > 1 ? std::move(partitionOf) : nullptr;
  parts_[0].active = std::move(active);
  parts_[0].heap = std::move(heap);
  partitioned_ = false;
}

// Every partition's active modules and pending wake-ups, taken out of the partitions.
void Simulator::gatherSchedule(std::vector<Module*>& active, std::vector<Wake>& heap) {
  for (Partition& p : parts_) {
    active.insert(active.end(), p.active.begin(), p.active.end());
    heap.insert(heap.end(), p.heap.begin(), p.heap.end());
    p.active.clear();
    p.heap.clear();
  }
}

void Simulator::applyPartitions() {
  const std::size_t count = parts_.size();
  for (Module* m : modules_) {
    const unsigned p = partitionOf_ ? partitionOf_(*m) : 0;
    if (p >= count)
      throw ModelError("module '" + m->path() + "' put in partition " + std::to_string(p) + " of " +
                       std::to_string(count));
    m->partition_ = int(p);
  }
  std::vector<Module*> active;
  std::vector<Wake> heap;
  gatherSchedule(active, heap);
  for (Module* m : active) parts_[std::size_t(m->partition_)].active.push_back(m);
  for (Partition& p : parts_) keepInOrder(p.active, 0, p.scratch);
  for (const Wake& w : heap) {
    std::vector<Wake>& h = parts_[std::size_t(w.m->partition_)].heap;
    h.push_back(w);
    std::push_heap(h.begin(), h.end(), laterWake);
  }
  for (detail::ChannelBase* c : channels_) {
    c->cross_ = c->writer_->partition_ != c->reader_->partition_;
    c->headSnap_ = c->head_;
    c->tailSnap_ = c->tail_;
    if (!c->cross_) c->refreshHeadArrival();  // not kept while the channel joined partitions
  }
  for (const detail::LaneBase* l : lanes_) l->checkWiring();
  partitioned_ = true;
}

void Simulator::elaborate() {
  for (auto* p : ports_)
    if (!p->channel())
      throw ModelError("port '" + p->path() + "' of module '" + p->owner().path() + "' is not connected");
  for (auto* c : channels_)
    if (!c->writerPort()) throw ModelError("channel '" + c->path() + "' is never connected");
  for (const detail::LaneBase* l : lanes_) l->checkWiring();
  elaborated_ = true;
}

void Simulator::pushWake(Cycle c, Module* m) {
  std::vector<Wake>& heap = parts_[std::size_t(m->partition_)].heap;
  heap.push_back({c, m});
  std::push_heap(heap.begin(), heap.end(), laterWake);
}

void Simulator::wakeUp(Module* m) {
  if (m->sleepCause_ >= 0) m->stalls_[std::size_t(m->sleepCause_)] += now_ - m->sleepSince_;
  m->sleepCause_ = -1;
  m->asleep_ = false;
  m->wake_ = kNever;
  parts_[std::size_t(m->partition_)].active.push_back(m);
}

void Simulator::wakeDue(Partition& p) {
  const std::size_t awake = p.active.size();
  while (!p.heap.empty() && p.heap.front().cycle <= now_) {
    Wake w = p.heap.front();
    std::pop_heap(p.heap.begin(), p.heap.end(), laterWake);
    p.heap.pop_back();
    if (w.m->asleep_ && w.m->wake_ == w.cycle) wakeUp(w.m);
  }
  if (p.active.size() > awake && !shuffle_) keepInOrder(p.active, awake, p.scratch);
}

// The active list stays in construction order, which in a model built part by part (a PE's
// stages one after the other) evaluates each part's modules together: their state, channels
// and queues are then still in the cache from the module before, instead of being visited in
// the order they happened to wake up (docs/performance.md). The order changes no result of a
// model whose modules share nothing but channels and registers; what does follow it (a test
// hook shared by several modules, such as the array's fault injection on any PE) now sees
// them in construction order every cycle.
void Simulator::keepInOrder(std::vector<Module*>& active, std::size_t sorted, std::vector<Module*>& scratch) {
  auto byOrdinal = [](const Module* a, const Module* b) { return a->ordinal_ < b->ordinal_; };
  const auto middle = active.begin() + std::ptrdiff_t(sorted);
  std::sort(middle, active.end(), byOrdinal);
  scratch.clear();
  std::merge(active.begin(), middle, middle, active.end(), std::back_inserter(scratch), byOrdinal);
  active.swap(scratch);
}

void Simulator::evaluateActive(Partition& p) {
  if (shuffle_) std::shuffle(p.active.begin(), p.active.end(), p.rng);
  // The active list does not change during the evaluate phase (sleep() and wake-ups are
  // applied after it), and evaluate() cannot move the clock: hoist both out of the loop.
  const Cycle now = now_;
  Module* const* it = p.active.data();
  Module* const* const last = it + p.active.size();
  for (; it != last; ++it) {
    Module* m = *it;
    current_ = m;
    m->evaluate(now);
  }
  current_ = nullptr;
  p.evaluations += std::uint64_t(last - p.active.data());
}

void Simulator::run(Cycle cycles) {
  Cycle end = (cycles > kNever - now_) ? kNever : now_ + cycles;
  runTo(end, nullptr);
}

Cycle Simulator::runUntil(const std::function<bool()>& done, Cycle maxCycles) {
  Cycle start = now_;
  Cycle end = (maxCycles > kNever - now_) ? kNever : now_ + maxCycles;
  if (!done()) runTo(end, &done);
  return now_ - start;
}

void Simulator::processSleepers(Partition& p) {
  bool removed = false;
  for (Module* m : p.sleepers) {
    m->sleepRequested_ = false;
    Cycle limit = m->sleepLimit_;
    m->sleepLimit_ = kNever;
    int cause = m->reqCause_;
    m->reqCause_ = -1;
    if (!skipping_) continue;  // forced cycle-by-cycle: sleep is ignored
    m->sleepSince_ = now_ + 1;
    m->sleepCause_ = cause;
    Cycle w = limit <= now_ ? now_ + 1 : limit;
    for (const detail::WakeSource* s : m->wakeSources_) w = std::min(w, s->nextEventAfter(now_));
    m->asleep_ = true;
    m->wake_ = kNever;
    removed = true;
    if (w != kNever) schedule(m, w);
  }
  p.sleepers.clear();
  if (removed)
    p.active.erase(std::remove_if(p.active.begin(), p.active.end(), [](Module* m) { return m->asleep_; }),
                   p.active.end());
}

void Simulator::runTo(Cycle end, const std::function<bool()>* done) {
  if (!elaborated_) elaborate();
  if (!partitioned_) applyPartitions();
  // current_ is per thread, not per simulator: leave it clear when a model error escapes.
  struct ClearCurrent {
    ~ClearCurrent() { current_ = nullptr; }
  } clearCurrent;
  auto t0 = std::chrono::steady_clock::now();
  if (!skipping_) {
    // Forced mode: everybody evaluates, including modules that were asleep.
    for (Module* m : modules_)
      if (m->asleep_) wakeUp(m);
    for (Partition& p : parts_) {
      p.heap.clear();
      keepInOrder(p.active, 0, p.scratch);
    }
  }
  if (parts_.size() > 1) {
    runParallel(end, done);
  } else {
    Partition& p = parts_[0];
    while (now_ < end) {
      wakeDue(p);
      if (p.active.empty()) {
        // Nothing can happen before the next wake-up: skip the stretch in one step.
        Cycle next = p.heap.empty() ? end : std::min(end, p.heap.front().cycle);
        if (vcd_) vcdCover(now_, next);
        skipped_ += next - now_;
        now_ = next;
        if (done && (*done)()) break;
        continue;
      }
      if (vcd_) vcdCover(now_, now_ + 1);
      evaluateActive(p);
      for (detail::Updatable* u : p.dirty) u->commit();
      p.dirty.clear();
      if (!p.sleepers.empty()) processSleepers(p);
      ++now_;
      if (done && (*done)()) break;
    }
  }
  current_ = nullptr;
  wall_ += std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

namespace {
// The lock step of the partitions' threads: partition 0 runs on the calling thread and is the
// master: it waits for the others to arrive, does the serial work between phases, and releases
// them. Waiting spins briefly and then yields, so that an oversubscribed machine still
// progresses.
class LockStep {
 public:
  explicit LockStep(unsigned workers) : workers_(workers) {}
  // A worker: arrive and wait for the master's release.
  void arriveAndWait() {
    const std::uint64_t g = generation_.load(std::memory_order_relaxed);
    arrived_.fetch_add(1, std::memory_order_acq_rel);
    for (unsigned spin = 0; generation_.load(std::memory_order_acquire) == g; ++spin) pause(spin);
  }
  // The master: wait until every worker has arrived, then (after the serial work) release.
  void waitForWorkers() {
    for (unsigned spin = 0; arrived_.load(std::memory_order_acquire) < workers_; ++spin) pause(spin);
    arrived_.store(0, std::memory_order_relaxed);
  }
  void release() { generation_.fetch_add(1, std::memory_order_release); }

 private:
  // Spins before yielding: a partition's phase of a cycle lasts microseconds, so a short spin
  // catches the other threads on a machine with a core each; beyond it, yielding lets a thread
  // that shares a core with us run (more threads than cores).
  static constexpr unsigned kSpins = 128;
  static void pause(unsigned spin) {
    if (spin < kSpins) {
#if defined(__x86_64__) || defined(__i386__)
      _mm_pause();
#endif
    } else {
      std::this_thread::yield();
    }
  }
  const unsigned workers_;
  alignas(64) std::atomic<unsigned> arrived_{0};
  alignas(64) std::atomic<std::uint64_t> generation_{0};
};
}  // namespace

// Every cycle, in every partition at once: wake the modules due, evaluate the active ones
// (barrier), commit the dirty registers and put the sleepers to sleep (barrier). Between the
// barriers the master delivers the wake-ups sent across partitions, advances the clock (over a
// stretch in which nothing is active anywhere, in one step, as runTo does), snapshots the
// channels between partitions and asks `done`. A partition's exception stops every thread at
// the next barrier; the lowest partition's is rethrown. The steps first, then runParallel.
void Simulator::evaluatePhase(Partition& p) {
  if (p.error) return;
  try {
    wakeDue(p);
    evaluateActive(p);
  } catch (...) {
    current_ = nullptr;
    p.error = std::current_exception();
  }
}

void Simulator::updatePhase(Partition& p) {
  if (p.error) return;
  try {
    for (detail::Updatable* u : p.dirty) u->commit();
    p.dirty.clear();
    if (!p.sleepers.empty()) processSleepers(p);
  } catch (...) {
    current_ = nullptr;
    p.error = std::current_exception();
  }
}

bool Simulator::anyPartitionFailed() const {
  for (const Partition& p : parts_)
    if (p.error) return true;
  return false;
}

bool Simulator::anythingDue() {
  bool due = false;
  for (Partition& p : parts_) {
    while (!p.heap.empty() && p.heap.front().cycle <= now_) {
      const Wake& w = p.heap.front();
      if (w.m->asleep_ && w.m->wake_ == w.cycle) break;
      std::pop_heap(p.heap.begin(), p.heap.end(), laterWake);
      p.heap.pop_back();
    }
    due = due || !p.active.empty() || (!p.heap.empty() && p.heap.front().cycle <= now_);
  }
  return due;
}

bool Simulator::advanceParallel(Cycle end, const std::function<bool()>* done, bool executed,
                                const std::vector<detail::ChannelBase*>& cross) {
  try {
    for (Partition& p : parts_) {
      for (const Wake& w : p.remote)
        if (w.m->asleep_) schedule(w.m, w.cycle);
      p.remote.clear();
    }
    if (executed) {
      ++now_;
      if (done && (*done)()) return true;
    }
    while (now_ < end && !anythingDue()) {
      Cycle next = end;
      for (const Partition& p : parts_)
        if (!p.heap.empty()) next = std::min(next, p.heap.front().cycle);
      if (vcd_) vcdCover(now_, next);
      skipped_ += next - now_;
      now_ = next;
      if (done && (*done)()) return true;
    }
    if (now_ >= end) return true;
    for (detail::ChannelBase* c : cross) {
      c->headSnap_ = c->head_;
      c->tailSnap_ = c->tail_;
    }
    if (vcd_) vcdCover(now_, now_ + 1);
    return false;
  } catch (...) {
    if (!parts_[0].error) parts_[0].error = std::current_exception();
    return true;
  }
}

void Simulator::rethrowPartitionError() {
  for (Partition& p : parts_)
    if (p.error) {
      std::exception_ptr e = p.error;
      for (Partition& q : parts_) q.error = nullptr;
      std::rethrow_exception(e);
    }
}

void Simulator::runParallel(Cycle end, const std::function<bool()>* done) {
  const unsigned count = unsigned(parts_.size());
  std::vector<detail::ChannelBase*> cross;
  for (detail::ChannelBase* c : channels_)
    if (c->cross_) cross.push_back(c);
  LockStep step(count - 1);
  bool stop = advanceParallel(end, done, false, cross);  // written by the master between barriers only
  std::vector<std::thread> workers;
  workers.reserve(count - 1);
  for (unsigned i = 1; i < count; ++i)
    workers.emplace_back([&, i] {
      Partition& p = parts_[i];
      for (;;) {
        step.arriveAndWait();  // released into a cycle, or told to stop
        if (stop) return;
        evaluatePhase(p);
        step.arriveAndWait();
        if (stop) return;
        updatePhase(p);
      }
    });
  step.waitForWorkers();
  for (;;) {
    step.release();  // into the cycle (or out, with stop set)
    if (stop) break;
    evaluatePhase(parts_[0]);
    step.waitForWorkers();
    stop = anyPartitionFailed();
    step.release();
    if (stop) break;
    updatePhase(parts_[0]);
    step.waitForWorkers();
    stop = anyPartitionFailed() || advanceParallel(end, done, true, cross);
  }
  for (std::thread& t : workers) t.join();
  current_ = nullptr;
  rethrowPartitionError();
}

// ---------------------------------------------------------------------------------------- VCD --

struct Simulator::Tracing {
  std::string path;
  Cycle begin = 0, end = 0;
  struct Var {
    std::string path;
    unsigned width;
    std::function<std::uint64_t()> value;
  };
  std::vector<Var> vars;
  std::vector<std::uint64_t> values;
  std::unique_ptr<VcdWriter> writer;  // opened at the first sample
  bool done = false;
};

void Simulator::traceVcd(const std::string& path, Cycle begin, Cycle end) {
  if (vcd_ && vcd_->writer) throw ModelError("traceVcd('" + path + "'): a VCD file is already being written");
  if (!vcd_) vcd_ = std::make_unique<Tracing>();
  vcd_->path = path;
  vcd_->begin = begin;
  vcd_->end = end;
}

void Simulator::trace(const std::string& path, unsigned width, std::function<std::uint64_t()> value) {
  if (!vcd_) vcd_ = std::make_unique<Tracing>();
  if (vcd_->writer) throw ModelError("trace('" + path + "') after the VCD window began");
  if (width < 1 || width > 64) throw ModelError("trace('" + path + "'): width must be 1..64 bits");
  vcd_->vars.push_back({path, width, std::move(value)});
}

void Simulator::vcdCover(Cycle from, Cycle to) {
  // Values are constant over [from, to): sample them at the first cycle of the window inside it.
  Tracing& t = *vcd_;
  if (t.done || t.path.empty()) return;
  Cycle a = std::max(from, t.begin);
  if (a < to && a < t.end) {
    if (!t.writer) {
      t.writer = std::make_unique<VcdWriter>(t.path);
      for (auto& v : t.vars) t.writer->addVar(v.path, v.width);
      t.values.resize(t.vars.size());
    }
    for (std::size_t i = 0; i < t.vars.size(); ++i) t.values[i] = t.vars[i].value();
    t.writer->sample(a, t.values);
  }
  if (to >= t.end) closeVcdAt(t.end);
}

void Simulator::closeVcd() {
  if (vcd_) closeVcdAt(std::min(now_, vcd_->end));
}

void Simulator::closeVcdAt(Cycle at) {
  if (!vcd_ || vcd_->done || vcd_->path.empty()) return;
  Tracing& t = *vcd_;
  if (t.writer) t.writer->finish(at);
  t.done = true;
}

// -------------------------------------------------------------------------------- Statistics --

Stats Simulator::stats() const {
  Stats s = registry_;
  for (const auto& [name, c] : counterIndex_) s.counter(name).set(c->value());
  std::uint64_t evaluating = 0;
  for (const Module* m : modules_) {
    if (!m->evaluates_) continue;
    m->reportStats(s);
    evaluating += m->instanceCount();
  }
  for (const detail::ChannelBase* c : channels_) {
    s.counter(c->path() + ".words").set(c->words());
    s.counter(c->path() + ".transfers").set(c->transfers());
    s.counter(c->path() + ".max_occupancy").set(c->maxOccupancy());
  }
  for (const detail::LaneBase* l : lanes_) l->reportStats(s);
  s.counter("kernel.cycles").set(now_);
  s.counter("kernel.modules").set(evaluating);
  s.counter("kernel.evaluations").set(evaluations());
  s.counter("kernel.skipped_cycles").set(skipped_);
  s.setValue("kernel.wall_seconds", wall_);
  s.setValue("kernel.cycles_per_second", wall_ > 0 ? double(now_) / wall_ : 0.0);
  s.setValue("kernel.module_cycles_per_second", wall_ > 0 ? double(now_) * double(evaluating) / wall_ : 0.0);
  s.setValue("kernel.evaluations_per_second", wall_ > 0 ? double(evaluations()) / wall_ : 0.0);
  return s;
}

}  // namespace sim
