#include "rtl_model/array.h"

#include <algorithm>
#include <chrono>
#include <sstream>
#include <stdexcept>

#include "rtl_model/skew.h"
#include "rtl_model/storage.h"

namespace ercube::rtl {

std::vector<std::vector<uint16_t>> skewVolume(const std::vector<uint16_t>& voxels, int sx, int sy, int sz, int pes) {
  std::vector<std::vector<uint16_t>> mem(pes, std::vector<uint16_t>(size_t(skewedModuleWords(sx, sy, sz, pes)), 0));
  size_t i = 0;
  for (int z = 0; z < sz; ++z)
    for (int y = 0; y < sy; ++y)
      for (int x = 0; x < sx; ++x, ++i) mem[skewedModule(x, y, z, pes)][size_t(skewedAddress(x, y, z, sx, sy, pes))] = voxels[i];
  return mem;
}

Array::Array(const Program& program, const ArchParams& arch, std::vector<std::vector<uint16_t>> memory)
    : program_(program), arch_(arch), control_(program, arch.pes) {
  if (arch.pes < 1 || arch.pes > 1024) throw std::invalid_argument("arch.pes: expected 1 .. 1024");
  // "auto" (0) entries are sized here unless the host resolved them already (checkStorage).
  const MemoryEntries& e = arch.entries;
  if (!e.voxel_fifo || !e.composite_buffer || !e.accumulators || !e.readout)
    arch_.entries = resolveEntries(arch.entries, storageNeeds(control_, arch.slice_lead));
  top_ = std::make_unique<sim::Module>(sim_, "array");
  for (int k = 0; k < arch.pes; ++k) {
    pes_.push_back(std::make_unique<ProcessingElement>(*top_, k, control_, arch_));
    pes_.back()->memory.words = std::move(memory[size_t(k)]);
  }
  // The ring: pe[k].right_out -> pe[k+1].left_in and pe[k+1].left_out -> pe[k].right_in.
  for (int k = 0; k < arch.pes; ++k) {
    ProcessingElement& a = *pes_[size_t(k)];
    ProcessingElement& b = *pes_[size_t(control_.right(k))];
    auto r = std::make_unique<sim::Channel<Message>>(sim_, a.path() + ".link_right", arch.link_latency, arch.link_width);
    r->connect(a.link.right_out, b.link.left_in);
    auto l = std::make_unique<sim::Channel<Message>>(sim_, b.path() + ".link_left", arch.link_latency, arch.link_width);
    l->connect(b.link.left_out, a.link.right_in);
    ring_.push_back(std::move(r));
    ring_.push_back(std::move(l));
  }
}

Array::~Array() = default;

// 16-bit words: voxels one each; LUT entries their fields; registers as the host writes them
// (a level's ray window 4 words, a slice's index and window 5 and its Q47.16 origin and step 4
// each, the datapath widths and flags 8).
uint64_t Array::hostLoadWords() const {
  uint64_t words = 0;
  for (const auto& pe : pes_) words += pe->memory.words.size();
  words += 4 * uint64_t(program_.classification.size()) + 2 * uint64_t(program_.shading.size());
  words += 8;
  for (const LevelRegs& l : program_.levels) words += 4 + 17 * uint64_t(l.slices.size());
  return words;
}

ArrayResult Array::run(const Waveform& wave, std::optional<FaultSpec> fault, sim::Cycle maxCycles,
                       Progress progress) {
  ArrayResult result;
  // Fault injection: one bit of one word, on a link or in the baseplane buffer.
  bool injected = false;
  int eligibleSeen = 0;
  const int topBit = fault && fault->bit >= 0 ? fault->bit : program_.datapath.buffer_bits - 1;
  const int targetLevel = program_.backToFront() ? 0 : program_.levelCount() - 1;
  if (fault) {
    for (auto& pe : pes_) {
      if (fault->pe >= 0 && fault->pe != pe->index) continue;
      if (fault->where == FaultSpec::Where::Link || fault->where == FaultSpec::Where::DropMessage) {
        pe->link.on_send = [&, f = *fault](Message& m, int pe, sim::Cycle now) {
          if (injected || now < f.cycle || m.kind != MsgKind::RayState || m.level != targetLevel) return true;
          if (eligibleSeen++ < f.skip) return true;
          if (f.where == FaultSpec::Where::DropMessage) {
            injected = true;
            result.fault_cycle = now;
            result.fault_pe = pe;
            std::ostringstream os;
            os << "link: ray (" << m.a << ", " << m.b << ") of level " << m.level << " sent by pe[" << pe << "] to pe["
               << m.dst << "] lost at cycle " << now;
            result.fault = os.str();
            return false;
          }
          m.value[0] ^= int64_t{1} << topBit;
          injected = true;
          result.fault_cycle = now;
          result.fault_pe = pe;
          result.fault_bit = topBit;
          std::ostringstream os;
          os << "link: bit " << topBit << " of the red channel of ray (" << m.a << ", " << m.b << ") of level "
             << m.level << " sent by pe[" << pe << "] to pe[" << m.dst << "] at cycle " << now;
          result.fault = os.str();
          return true;
        };
      } else {
        pe->readout.on_write = [&, f = *fault, idx = pe->index](FinalWord& w, sim::Cycle now) {
          if (injected || now < f.cycle) return 1;
          if (f.zero_rays_only && (w.value[0] | w.value[1] | w.value[2] | w.value[3]) != 0) return 1;
          injected = true;
          result.fault_cycle = now;
          result.fault_pe = idx;
          result.fault_bit = f.where == FaultSpec::Where::Buffer ? topBit : -1;
          std::ostringstream os;
          if (f.where == FaultSpec::Where::DropRay || f.where == FaultSpec::Where::DuplicateRay) {
            const bool drop = f.where == FaultSpec::Where::DropRay;
            os << "readout: baseplane ray (" << w.m << ", " << w.n << ") in pe[" << idx << "] " << (drop ? "dropped" : "written twice")
               << " at cycle " << now;
            result.fault = os.str();
            return drop ? 0 : 2;
          }
          w.value[0] ^= int64_t{1} << topBit;
          os << "buffer: bit " << topBit << " of the red channel of baseplane ray (" << w.m << ", " << w.n
             << ") in pe[" << idx << "] at cycle " << now;
          result.fault = os.str();
          return 1;
        };
      }
    }
  }
  if (!wave.file.empty()) {
    sim_.traceVcd(wave.file, wave.begin, wave.end);
    for (auto& pe : pes_)
      for (sim::Module* m : pe->stages()) {
        auto wanted = [&](const std::string& name) {
          if (wave.signals.empty()) return true;
          return std::any_of(wave.signals.begin(), wave.signals.end(), [&](const std::string& s) { return name.find(s) != std::string::npos; });
        };
        // valid: the stage did work this cycle; stall: it was stalled (any cause).
        auto lastBusy = std::make_shared<uint64_t>(0);
        auto lastStall = std::make_shared<uint64_t>(0);
        if (wanted(m->path() + ".valid"))
          sim_.trace(m->path() + ".valid", 1, [m, lastBusy] {
            const uint64_t b = m->busyCycles(), v = b != *lastBusy;
            *lastBusy = b;
            return v;
          });
        if (wanted(m->path() + ".stall"))
          sim_.trace(m->path() + ".stall", 1, [m, lastStall] {
            const uint64_t s = m->stallCycles(), v = s != *lastStall;
            *lastStall = s;
            return v;
          });
      }
  }
  // Host interface, in: every PE's memory image, then the LUTs and the register file, which one
  // bus write delivers to every PE (docs/architecture.md, "Host interface").
  result.host_words_load = hostLoadWords();
  result.cycles_load = (result.host_words_load + arch_.host_words_per_cycle - 1) / arch_.host_words_per_cycle;
  if (!wave.file.empty())
    for (auto& pe : pes_)
      for (FillProbe& probe : pe->fillProbes()) {
        const std::string name = probe.path + ".fill";
        const bool wanted = wave.signals.empty() || std::any_of(wave.signals.begin(), wave.signals.end(), [&](const std::string& s) {
          return name.find(s) != std::string::npos;
        });
        if (wanted) sim_.trace(name, 32, probe.fill);
      }
  const auto t0 = std::chrono::steady_clock::now();
  size_t firstUnfinished = 0;
  sim::Cycle nextProgress = 0;
  result.cycles_render = sim_.runUntil([&] {
    if (progress && sim_.now() >= nextProgress) {
      nextProgress = sim_.now() + 4096;
      uint64_t composited = 0;
      for (const auto& pe : pes_) composited += pe->composite.samplesComposited();
      progress(sim_.now(), composited);
    }
    while (firstUnfinished < pes_.size() && pes_[firstUnfinished]->readout.finished()) ++firstUnfinished;
    return firstUnfinished == pes_.size();
  }, maxCycles);
  result.sim_seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  sim_.closeVcd();
  if (firstUnfinished != pes_.size()) {
    std::ostringstream os;
    const auto& pe = *pes_[firstUnfinished];
    // Every stage asleep is a deadlock, whether or not the kernel then skipped to the limit.
    bool allAsleep = true;
    for (auto& p : pes_)
      for (sim::Module* m : p->stages()) allAsleep = allAsleep && m->asleep();
    if (allAsleep) os << "array deadlocked (every module waits, nothing is in flight)";
    else os << "array ran " << result.cycles_render << " cycles";
    os << " before pe[" << firstUnfinished << "] finished ("
       << pe.fetch.state() << "; " << pe.gradient.state() << "; " << pe.interp.state() << "; " << pe.composite.state()
       << "; " << pe.merge.state() << ")";
    // With a fault injected, a stuck array is an outcome of the experiment (a hang), not an
    // internal error: the result says what happened and the fault that did it.
    if (!fault) throw std::runtime_error(os.str());
    result.hang = os.str();
    result.stats = sim_.stats();
    return result;
  }
  for (auto& pe : pes_) pe->settle(sim_.now());
  // Host interface, out: read the baseplane out of every PE, a ray's four channels each.
  const uint64_t wordsPerRay = 4 * uint64_t((program_.datapath.buffer_bits + 15) / 16);
  const LevelRegs& front = program_.levels.front();
  result.width = std::max(0, front.m_hi - front.m_lo + 1);
  result.height = std::max(0, front.n_hi - front.n_lo + 1);
  result.baseplane.assign(size_t(result.width) * result.height, RayValue{0, 0, 0, 0});
  result.baseplane_pe.assign(result.baseplane.size(), -1);
  result.baseplane_reads.assign(result.baseplane.size(), 0);
  for (auto& pe : pes_)
    pe->readout.buffer().readOut([&](const FinalWord& w) {
      const int m = w.m, n = w.n;
      const RayValue& v = w.value;
      result.host_words_readout += wordsPerRay;
      if (m < front.m_lo || m > front.m_hi || n < front.n_lo || n > front.n_hi) {
        result.stray_rays.push_back({m, n, pe->index});
        return;
      }
      const size_t i = size_t(n - front.n_lo) * result.width + (m - front.m_lo);
      result.baseplane[i] = v;
      result.baseplane_pe[i] = int16_t(pe->index);
      ++result.baseplane_reads[i];
    });
  result.cycles_readout = (result.host_words_readout + arch_.host_words_per_cycle - 1) / arch_.host_words_per_cycle;
  result.cycles = result.cycles_load + result.cycles_render + result.cycles_readout;
  result.entries = arch_.entries;
  result.message_format = messageFormat(program_, arch_.pes);
  result.level_end.assign(size_t(program_.levelCount()), 0);
  for (auto& pe : pes_)
    for (size_t i = 0; i < result.level_end.size(); ++i)
      result.level_end[i] = std::max(result.level_end[i], pe->composite.levelEndCycles()[i]);
  result.stats = sim_.stats();
  return result;
}

}  // namespace ercube::rtl
