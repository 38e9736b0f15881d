// sim/queue.h: a bounded queue inside one module (an outbox, a relay queue, a FIFO that a stage
// keeps for itself), in the spirit of Sparta's Queue.
//
// A Channel connects two modules and commits at the clock edge; a Queue belongs to one module,
// which both pushes and pops it in its own evaluate(), so it needs no two-phase update. What it
// adds to a std::deque is a bound and the figures a hardware architect sizes it by:
//
//   <owner>.<name>.capacity_entries   declared depth (and .capacity_bytes)
//   <owner>.<name>.peak_entries       most entries held at once
//   <owner>.<name>.peak_bytes         peak_entries x the entry's size in the hardware
//   <owner>.<name>.full_cycles        cycles that ended with the queue full
//   <owner>.<name>.writes / .reads    entries pushed and popped
//
// Pushing into a full queue is a ModelError naming the queue: a producer checks full() first
// and stalls on the queue's stall cause, stall.full.<name>.
#pragma once

#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

#include "sim/channel.h"
#include "sim/module.h"

namespace sim {

template <class T>
class Queue {
 public:
  // `entryBytes`: the size of one entry in the hardware (for peak_bytes), not sizeof(T).
  Queue(Module& owner, const std::string& name, std::size_t capacity, unsigned entryBytes)
      : owner_(owner), name_(name), ring_(capacity ? capacity : 1), capacity_(capacity), entryBytes_(entryBytes),
        capacityCounter_(owner.counter(name + ".capacity_entries")), peak_(owner.counter(name + ".peak_entries")),
        peakBytes_(owner.counter(name + ".peak_bytes")), fullCycles_(owner.counter(name + ".full_cycles")),
        writes_(owner.counter(name + ".writes")), reads_(owner.counter(name + ".reads")),
        fullCause_(owner.stallCause("full." + name)) {
    if (capacity == 0) throw ModelError(owner.path() + "." + name + ": a queue needs a capacity of at least 1");
    capacityCounter_.set(capacity);
    owner.counter(name + ".capacity_bytes").set(uint64_t(capacity) * entryBytes);
  }
  Queue(const Queue&) = delete;
  Queue& operator=(const Queue&) = delete;

  std::size_t size() const { return size_; }
  std::size_t capacity() const { return capacity_; }
  bool empty() const { return size_ == 0; }
  bool full() const { return size_ == capacity_; }
  std::size_t space() const { return capacity_ - size_; }
  const std::string& name() const { return name_; }
  std::string path() const { return owner_.path() + "." + name_; }
  // The stall cause "full.<name>", interned in the owner: owner.stall(q.fullCause()).
  int fullCause() const { return fullCause_; }

  const T& front() const { return ring_[head_]; }
  T& front() { return ring_[head_]; }

  void push(const T& v) {
    if (size_ == capacity_)
      throw ModelError(owner_.path() + "." + name_ + ": push into a full queue (" + std::to_string(capacity_) +
                       " entries); the producer must check full() and stall");
    std::size_t tail = head_ + size_;  // (head + size) mod capacity, without a division
    if (tail >= capacity_) tail -= capacity_;
    ring_[tail] = v;
    prefetchAhead(tail);
    ++size_;
    writes_.add();
    if (size_ > peak_.value()) {
      peak_.set(size_);
      peakBytes_.set(uint64_t(size_) * entryBytes_);
    }
    if (size_ == capacity_) fullSince_ = owner_.now();
  }
  T pop() {
    if (size_ == 0) throw ModelError(owner_.path() + "." + name_ + ": pop from an empty queue");
    if (size_ == capacity_) closeFull(owner_.now());
    T v = std::move(ring_[head_]);
    prefetchAhead(head_);
    if (++head_ == capacity_) head_ = 0;
    // Empty again: start over at entry 0, so that a queue that rarely holds more than an entry
    // or two keeps to the same cache lines (as the kernel's channels do).
    if (--size_ == 0) head_ = 0;
    reads_.add();
    return v;
  }

  // Cycles that ended with the queue full, up to (not including) `now`; the statistics add the
  // stretch still open at the end of a run through settle().
  std::uint64_t fullCycles() const { return fullCycles_.value(); }
  void settle(Cycle now) {
    if (size_ == capacity_) {
      closeFull(now);
      fullSince_ = now;
    }
  }

 private:
  // A deep queue (a slice's voxels waiting for their neighbours) is walked like a stream, one
  // of many the array's PEs walk in turn: ask for the line kPrefetchBytes past an entry as it
  // is touched (a hint; past the end of the ring it is harmless, nothing is read).
  static constexpr std::uintptr_t kPrefetchBytes = 256;
  void prefetchAhead(std::size_t i) const {
    __builtin_prefetch(reinterpret_cast<const void*>(reinterpret_cast<std::uintptr_t>(&ring_[i]) + kPrefetchBytes), 1,
                       2);
  }

  // The queue was full at the end of every cycle from fullSince_ to now - 1 (a pop in cycle
  // `now` frees the entry before the cycle ends).
  void closeFull(Cycle now) {
    if (now > fullSince_) fullCycles_.add(now - fullSince_);
    fullSince_ = now;
  }

  Module& owner_;
  std::string name_;
  std::vector<T> ring_;
  std::size_t head_ = 0, size_ = 0, capacity_;
  unsigned entryBytes_;
  Counter& capacityCounter_;
  Counter& peak_;
  Counter& peakBytes_;
  Counter& fullCycles_;
  Counter& writes_;
  Counter& reads_;
  int fullCause_;
  Cycle fullSince_ = 0;
};

// An outbox's flush: moves the queue's entries onto the channel, oldest first, while it takes
// them (its width and capacity this cycle). True if any moved. Always inlined: a stage flushes
// every cycle, and called out of line the flush cost the array 3 % more instructions
// (callgrind, Array::run of host/scripts/profile_array.sh's 48³ frame: 1,370 M against 1,325 M).
template <class T>
[[gnu::always_inline]] inline bool flush(Queue<T>& queue, Out<T>& out) {
  bool moved = false;
  for (; !queue.empty() && out.canPush(); moved = true) out.push(queue.pop());
  return moved;
}

}  // namespace sim
