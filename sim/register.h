// sim/register.h: Register<T> (alias Signal<T>), a value with one writer that changes at the
// clock edge, as SystemC's sc_signal does. sim/kernel.h has the overview.
#pragma once

#include <concepts>
#include <cstdint>
#include <string>
#include <type_traits>
#include <vector>

#include "sim/simulator.h"

namespace sim {

// Register<T> (alias Signal<T>): read() returns the value committed at the end of the previous
// cycle; write() stages a value that becomes visible next cycle (the last write of a cycle wins).
// One writer: the first module that writes it; a write from any other module is a ModelError.
template <class T>
class Register final : public detail::Updatable, public detail::WakeSource {
 public:
  Register(Module& owner, std::string name, T init = T{})
      : sim_(owner.sim_), owner_(&owner), path_(owner.path() + "." + std::move(name)), cur_(init), next_(init) {}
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
    if (sim_->current_)
      throw ModelError("register '" + path_ + "': reset() called during evaluate of '" + sim_->current_->path() + "'");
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
    if (!w) throw ModelError("register '" + path_ + "' written outside the evaluate phase (use reset())");
    if (!writer_) {
      writer_ = w;
      return;
    }
    throw ModelError("register '" + path_ + "' has two writers: '" + writer_->path() + "' and '" + w->path() + "'");
  }

  Simulator* sim_;
  Module* owner_;
  Module* writer_ = nullptr;
  std::string path_;
  Cycle stamp_ = kNever;  // cycle of the last write
  T cur_, next_;
  std::vector<Module*> watchers_;
};
template <class T>
using Signal = Register<T>;

template <class T>
void Simulator::trace(const Register<T>& r, unsigned width) {
  if constexpr (std::is_integral_v<T> || std::is_enum_v<T>) {
    if (width == 0) width = std::is_same_v<T, bool> ? 1 : unsigned(sizeof(T) * 8);
    const Register<T>* p = &r;
    trace(r.path(), width, [p] { return static_cast<std::uint64_t>(p->read()); });
  } else {
    static_assert(std::is_integral_v<T>,
                  "trace(Register<T>) needs an integral or enum T; use "
                  "trace(path, width, function) for other types");
  }
}

}  // namespace sim
