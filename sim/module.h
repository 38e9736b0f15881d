// sim/module.h: Module, a named node of the hierarchy with a per-cycle evaluate step, and
// StallCause, a stall cause interned once; with them the kernel's Cycle and ModelError. The
// inline members of Module that need the whole Simulator are at the end of sim/simulator.h,
// which this header includes last. sim/kernel.h has the overview and an example.
#pragma once

#include <cstddef>
#include <cstdint>
#include <limits>
#include <memory>
#include <stdexcept>
#include <string>
#include <string_view>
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
template <class T>
class Register;
template <class T>
class Channel;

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
class LaneBase;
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
  std::uint64_t idleCycles() const;  // simulated cycles - busy - stall
  const std::vector<std::string>& stallCauses() const { return cold_->causes; }

 protected:
  // What stats() reports for it: busy, idle, stall and stall.<cause> under its path (a kind
  // reports its instances' instead), and how many modules it counts as in kernel.modules.
  virtual void reportStats(Stats& s) const;
  virtual std::size_t instanceCount() const { return 1; }

 private:
  friend class Simulator;
  friend class KindBase;
  friend class detail::LaneBase;
  friend class detail::PortBase;
  friend class detail::ChannelBase;
  template <class T>
  friend class Register;
  template <class T>
  friend class Channel;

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
  bool evaluates_ = true;  // false for hierarchy-only nodes (detected on first evaluate)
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
  // M: the module, or a kind (sim/kind.h), whose own stallCause() interns for all its instances.
  template <class M>
  int id(M& m) {
    if (id_ < 0) id_ = m.stallCause(name_);
    return id_;
  }

 private:
  std::string_view name_;
  int id_ = -1;
};

}  // namespace sim

#include "sim/simulator.h"  // Module's inline members
