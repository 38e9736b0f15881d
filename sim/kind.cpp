// sim/kind.cpp: the out-of-line members of KindBase and LaneBase (sim/kind.h).
#include "sim/kind.h"

#include <algorithm>
#include <cstdint>

namespace sim {

// ------------------------------------------------------------------------------------ Lanes --

namespace detail {

LaneBase::LaneBase(Simulator& sim, std::vector<std::string> paths, unsigned latency, unsigned width,
                   std::size_t capacity)
    : sim_(&sim), width_(std::uint16_t(width)), latency_(latency), paths_(std::move(paths)) {
  const std::string name = paths_.empty() ? std::string("(empty)") : paths_.front();
  if (paths_.empty()) throw ModelError("lane with no channels");
  if (latency < 1) throw ModelError("lane '" + name + "': latency must be >= 1 cycle");
  if (width < 1 || width > 0xFFFF) throw ModelError("lane '" + name + "': width must be 1..65535 words per cycle");
  const std::size_t cap = capacity ? capacity : std::size_t(latency + 1) * width;
  if (cap >= (std::size_t(1) << 31)) throw ModelError("lane '" + name + "': capacity too large");
  cap_ = std::uint32_t(cap);
  std::size_t slots = 1;
  while (slots < cap) slots <<= 1, ++shift_;
  mask_ = std::uint32_t(slots - 1);
  const std::size_t n = paths_.size();
  hotStore_.resize(n + 1);  // one more: the first 64-byte boundary in it starts hot_
  hot_ = reinterpret_cast<Hot*>((reinterpret_cast<std::uintptr_t>(hotStore_.data()) + 63) & ~std::uintptr_t(63));
  arrivalStore_.assign(n << shift_, kNever);
  arrival_ = arrivalStore_.data();
  counts_.resize(n);
  writer_.resize(n);
  reader_.resize(n);
  sim.lanes_.push_back(this);
  sim.elaborated_ = false;
}

void LaneBase::connect(std::size_t k, LaneEnd writer, LaneEnd reader) {
  if (k >= size())
    throw ModelError("lane '" + paths_.front() + "': connect(" + std::to_string(k) + ") of " + std::to_string(size()) +
                     " channels");
  if (writer_[k].module || reader_[k].module) throw ModelError("lane channel '" + paths_[k] + "' connected twice");
  if (writer.module->sim_ != sim_ || reader.module->sim_ != sim_)
    throw ModelError("lane channel '" + paths_[k] + "' connects modules of another simulator");
  for (const LaneEnd* end : {&writer, &reader})
    if (end->kind && end->instance >= end->kind->size())
      throw ModelError("lane channel '" + paths_[k] + "': instance " + std::to_string(end->instance) + " of kind '" +
                       end->kind->path() + "', which has " + std::to_string(end->kind->size()));
  writer_[k] = writer;
  reader_[k] = reader;
  hot_[k].writerAsleep = writer.kind ? writer.kind->asleepFlag(writer.instance) : &writer.module->asleep_;
  hot_[k].readerAsleep = reader.kind ? reader.kind->asleepFlag(reader.instance) : &reader.module->asleep_;
  auto attach = [&](const LaneEnd& end, bool input) {
    if (end.kind)
      end.kind->addSource(end.instance, *this, k, input);
    else
      end.module->wakeSources_.push_back(&sources_.emplace_back(*this, k, input));
  };
  attach(writer, false);
  attach(reader, true);
  sim_->elaborated_ = false;
}

void LaneBase::checkWiring() const {
  for (std::size_t k = 0; k < size(); ++k) {
    if (!writer_[k].module) throw ModelError("lane channel '" + paths_[k] + "' is never connected");
    if (writer_[k].module->partition_ != reader_[k].module->partition_)
      throw ModelError("lane channel '" + paths_[k] + "' joins partitions ('" + writer_[k].module->path() + "' and '" +
                       reader_[k].module->path() + "'): a lane's ends must be in one partition");
  }
}

Cycle LaneBase::nextArrivalAfter(std::size_t k, Cycle now) const {
  for (std::uint32_t i = hot_[k].head; i != hot_[k].tail; ++i) {
    const Cycle a = arrival_[slot(k, i)];
    if (a > now) return a;
  }
  return kNever;
}

std::size_t LaneBase::beginPreload(std::size_t k) {
  if (sim_->current_) throw ModelError("lane channel '" + paths_[k] + "': preload() during evaluate");
  Hot& h = hot_[k];
  if (h.tail - h.head + 1 > cap_) throw ModelError("lane channel '" + paths_[k] + "': preload beyond capacity");
  const std::size_t s = slot(k, h.tail);
  arrival_[s] = sim_->now_;
  if (h.head == h.tail) h.headArrival = sim_->now_;
  ++h.tail;
  return s;
}

void LaneBase::failPush(std::size_t k) const {
  const Cycle now = sim_->now_;
  std::string why = (hot_[k].pushStamp == now && hot_[k].tail - hot_[k].pushBase >= width_)
                        ? "more than width=" + std::to_string(width_) + " words in one cycle"
                        : "channel full (capacity " + std::to_string(cap_) + ")";
  const LaneEnd& w = writer_[k];
  const std::string who = w.kind ? w.kind->instancePath(w.instance) : w.module ? w.module->path() : "?";
  throw ModelError("'" + who + "' pushed to lane channel '" + paths_[k] + "' in cycle " + std::to_string(now) +
                   " without canPush(): " + why);
}

void LaneBase::failPop(std::size_t k) const {
  const Cycle now = sim_->now_;
  std::string why = (hot_[k].popStamp == now && hot_[k].head - hot_[k].popBase >= width_)
                        ? "more than width=" + std::to_string(width_) + " words in one cycle"
                        : "nothing visible (empty)";
  const LaneEnd& r = reader_[k];
  const std::string who = r.kind ? r.kind->instancePath(r.instance) : r.module ? r.module->path() : "?";
  throw ModelError("'" + who + "' popped lane channel '" + paths_[k] + "' in cycle " + std::to_string(now) +
                   " without canPop(): " + why);
}

void LaneBase::reportStats(Stats& s) const {
  for (std::size_t k = 0; k < size(); ++k) {
    s.counter(paths_[k] + ".words").set(words(k));
    s.counter(paths_[k] + ".transfers").set(transfers(k));
    s.counter(paths_[k] + ".max_occupancy").set(maxOccupancy(k));
  }
}

}  // namespace detail

// ------------------------------------------------------------------------------------ Kinds --

KindBase::KindBase(Module& parent, std::string name, std::vector<std::string> instancePaths)
    : Module(parent, std::move(name)), paths_(std::move(instancePaths)) {
  if (paths_.empty()) throw ModelError("kind '" + path() + "' with no instances");
  const std::size_t n = paths_.size();
  asleep_ = std::make_unique<bool[]>(n);
  sleepRequested_.assign(n, 0);
  wake_.assign(n, kNever);
  marks_.resize(n);
  count_ = Index(n);
  sleepLimit_.assign(n, kNever);
  sleepSince_.assign(n, 0);
  sleepCause_.assign(n, -1);
  reqCause_.assign(n, -1);
  used_.assign(n, 0);
  sources_.resize(n);
  awake_ = n;
  wakeSources_.push_back(this);
}

int KindBase::stallCause(std::string_view cause) {
  for (std::size_t c = 0; c < causes_.size(); ++c)
    if (causes_[c] == cause) return int(c);
  if (causes_.size() == 32) throw ModelError("kind '" + path() + "': more than 32 stall causes");
  causes_.emplace_back(cause);
  stalls_.emplace_back(size(), 0);
  return int(causes_.size() - 1);
}

Counter& KindBase::counter(Index i, const std::string& name) {
  auto [it, fresh] = sim_->counterIndex_.try_emplace(paths_[i] + "." + name, nullptr);
  if (fresh) it->second = &sim_->counterStore_.emplace_back();
  return *it->second;
}

Histogram& KindBase::histogram(Index i, const std::string& name, double lo, double hi, std::size_t bins) {
  return sim_->registry_.histogram(paths_[i] + "." + name, lo, hi, bins);
}

int KindBase::stallCauseForAll(std::string_view cause) {
  const int c = stallCause(cause);
  for (std::uint32_t& u : used_) u |= 1u << c;
  return c;
}

std::uint64_t KindBase::stallCycles(Index i) const {
  std::uint64_t n = 0;
  for (const auto& s : stalls_) n += s[i];
  if (asleep_[i] && sleepCause_[i] >= 0) n += now() - sleepSince_[i];  // the stretch so far
  return n;
}

std::uint64_t KindBase::stallCycles(Index i, std::string_view cause) const {
  for (std::size_t c = 0; c < causes_.size(); ++c)
    if (causes_[c] == cause) {
      std::uint64_t n = stalls_[c][i];
      if (asleep_[i] && sleepCause_[i] == int(c)) n += now() - sleepSince_[i];
      return n;
    }
  return 0;
}

void KindBase::wakeUp(Index i, Cycle now) {
  if (sleepCause_[i] >= 0) stalls_[std::size_t(sleepCause_[i])][i] += now - sleepSince_[i];
  sleepCause_[i] = -1;
  asleep_[i] = false;
  wake_[i] = kNever;
  ++awake_;
}

// Simulator::processSleepers for one instance.
void KindBase::finishSleep(Index i, Cycle now) {
  sleepRequested_[i] = 0;
  const Cycle limit = sleepLimit_[i];
  sleepLimit_[i] = kNever;
  const int cause = reqCause_[i];
  reqCause_[i] = -1;
  if (!sim_->skipping()) return;  // forced cycle-by-cycle: sleep is ignored
  sleepSince_[i] = now + 1;
  sleepCause_[i] = cause;
  Cycle w = limit <= now ? now + 1 : limit;
  for (const Source& s : sources_[i])
    w = std::min(w, s.input ? s.lane->nextArrivalAfter(s.k, now) : s.lane->nextSpaceAfter(s.k, now));
  asleep_[i] = true;
  wake_[i] = w;
  --awake_;
}

void KindBase::countEvaluations(std::uint64_t evaluated) {
  // The schedule counted the kind once; it stands for `evaluated` modules.
  sim_->parts_[std::size_t(partition_)].evaluations += evaluated - 1;
}

Cycle KindBase::nextEventAfter(Cycle now) const {
  Cycle w = kNever;
  for (std::size_t i = 0; i < size(); ++i)
    if (asleep_[i] && wake_[i] > now) w = std::min(w, wake_[i]);
  return w;
}

void KindBase::reportStats(Stats& s) const {
  for (Index i = 0; i < Index(size()); ++i) {
    const std::string& p = paths_[i];
    s.counter(p + ".busy").set(busyCycles(i));
    s.counter(p + ".idle").set(idleCycles(i));
    s.counter(p + ".stall").set(stallCycles(i));
    for (std::size_t c = 0; c < causes_.size(); ++c)
      if (used_[i] >> c & 1) s.counter(p + ".stall." + causes_[c]).set(stallCycles(i, causes_[c]));
  }
}

}  // namespace sim
