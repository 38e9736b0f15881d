// sim/channel.h: Channel<T>, a point-to-point link of fixed latency, width and capacity with
// back-pressure; Fifo<T>, a channel of latency 1 (sc_fifo's counterpart); and the ports In<T>
// and Out<T> that modules read and write them through. sim/kernel.h has the overview.
#pragma once

#include <cassert>
#include <cstddef>
#include <cstdint>
#include <memory>
#include <string>

#include "sim/simulator.h"

namespace sim {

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
  ChannelBase(Simulator& sim, std::string path, unsigned latency, unsigned width, std::size_t capacity);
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
    return *reinterpret_cast<const Cycle*>(static_cast<const char*>(ring_) +
                                           std::size_t((i - base_) & mask_) * slotBytes_);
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

template <class T>
class In;
template <class T>
class Out;

// Channel<T>: point-to-point, latency L >= 1 cycles, width W words per cycle on each side,
// capacity C words (default (L+1)*W: full throughput when the reader pops every cycle).
// A word pushed in cycle t can be popped from cycle t+L on. At most W pushes and W pops per
// cycle. A pop in cycle t frees its slot for the writer from cycle t+1 on. canPush() is false
// when W words were pushed this cycle or the channel is full (back-pressure).
template <class T>
class Channel : public detail::ChannelBase {
 public:
  Channel(Simulator& sim, std::string path, unsigned latency = 1, unsigned width = 1, std::size_t capacity = 0)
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
  Channel(Module& parent, const std::string& name, unsigned latency = 1, unsigned width = 1, std::size_t capacity = 0)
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
    if (cross_)
      sim_->deferWake(writer_->partition_, reader_, now + latency_);
    else if (reader_->asleep_)
      sim_->schedule(reader_, now + latency_);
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
    return (popStamp_ == now && std::uint32_t(head_) != popBase_ && std::uint32_t(tail_) - popBase_ >= cap_) ? now + 1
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

template <class T>
void Simulator::trace(const Channel<T>& c, unsigned width) {
  const Channel<T>* p = &c;
  trace(c.path() + ".occupancy", width, [p] { return std::uint64_t(p->occupancy()); });
}

}  // namespace sim
