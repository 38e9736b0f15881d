#pragma once
// The golden model's thread team: a few workers kept for a whole render, and rows of a slice
// handed to them in contiguous blocks. Small, and header-only, so the golden library
// (ercube_golden) needs nothing but the standard library to run on several cores.
#include <algorithm>
#include <condition_variable>
#include <cstdint>
#include <functional>
#include <mutex>
#include <thread>
#include <vector>

namespace ercube {

// A team of worker threads kept for a whole render (the golden model's slices). Each parallel step hands worker k one
// contiguous block of rows and waits for all of them. Starting threads per step instead (twice a
// slice) cost more than the second core gave back: every start maps a stack and every exit
// unmaps it, with a TLB shoot-down across the cores, 2 N times a frame.
class RowTeam {
 public:
  explicit RowTeam(int threads) : size_(std::max(1, threads)) {
    for (int k = 1; k < size_; ++k) workers_.emplace_back([this, k] { work(k); });
  }
  ~RowTeam() {
    {
      std::lock_guard lock(mu_);
      stop_ = true;
      ++generation_;
    }
    wake_.notify_all();
    for (auto& t : workers_) t.join();
  }
  RowTeam(const RowTeam&) = delete;
  RowTeam& operator=(const RowTeam&) = delete;

  int size() const { return size_; }

  // Runs job(k) for k = 0 .. t-1 (t <= size()), k = 0 on the calling thread, and returns when all
  // have finished.
  void run(int t, const std::function<void(int)>& job) {
    if (t <= 1) {
      job(0);
      return;
    }
    {
      std::lock_guard lock(mu_);
      job_ = &job;
      active_ = t;
      pending_ = t - 1;
      ++generation_;
    }
    wake_.notify_all();
    job(0);
    std::unique_lock lock(mu_);
    done_.wait(lock, [&] { return pending_ == 0; });
  }

 private:
  void work(int k) {
    uint64_t seen = 0;
    for (;;) {
      const std::function<void(int)>* job = nullptr;
      {
        std::unique_lock lock(mu_);
        wake_.wait(lock, [&] { return generation_ != seen; });
        seen = generation_;
        if (stop_) return;
        if (k >= active_) continue;  // not needed for this step
        job = job_;
      }
      (*job)(k);
      std::lock_guard lock(mu_);
      if (--pending_ == 0) done_.notify_one();
    }
  }

  const int size_;
  std::vector<std::thread> workers_;
  std::mutex mu_;
  std::condition_variable wake_, done_;
  const std::function<void(int)>* job_ = nullptr;
  uint64_t generation_ = 0;
  int active_ = 0, pending_ = 0;
  bool stop_ = false;
};

// Runs fn(row, count) for rows lo..hi on up to team.size() threads, each with its own sample
// counter and a contiguous block of rows. `work` (items in all rows) decides how many threads
// are worth waking: one per kMinWorkPerThread items, so small slices stay on one thread. The
// blocks depend only on the row range and the thread count, and each row is computed the same
// way on any thread, so the output does not depend on the thread count.
constexpr int64_t kMinWorkPerThread = 32768;

template <class Count = int64_t, class F>
Count parallelRows(RowTeam& team, int lo, int hi, int64_t work, F&& fn) {
  const int rows = hi - lo + 1;
  if (rows <= 0) return Count{};
  const int t = int(std::max<int64_t>(1, std::min<int64_t>({team.size(), rows / 4, work / kMinWorkPerThread})));
  if (t == 1) {
    Count count{};
    for (int n = lo; n <= hi; ++n) fn(n, count);
    return count;
  }
  // Each thread counts locally: per-sample writes to a shared cache line (neighbouring counters,
  // interleaved rows) would cost more than the thread gains.
  std::vector<Count> counts(size_t(t), Count{});
  team.run(t, [&](int k) {
    Count count{};
    const int begin = lo + int(int64_t(rows) * k / t), end = lo + int(int64_t(rows) * (k + 1) / t);
    for (int n = begin; n < end; ++n) fn(n, count);
    counts[size_t(k)] = count;
  });
  Count total{};
  for (const Count& c : counts) total += c;
  return total;
}

}  // namespace ercube
