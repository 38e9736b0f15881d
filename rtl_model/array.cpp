#include "rtl_model/array.h"

#include <algorithm>
#include <chrono>
#include <sstream>
#include <type_traits>
#include <unordered_map>
#include <stdexcept>

#include "rtl_model/skew.h"
#include "rtl_model/storage.h"

namespace ercube::rtl {

std::vector<std::vector<uint16_t>> skewVolume(const std::vector<uint16_t>& voxels, int sx, int sy, int sz, int pes) {
  std::vector<std::vector<uint16_t>> mem(pes, std::vector<uint16_t>(size_t(skewedModuleWords(sx, sy, sz, pes)), 0));
  size_t i = 0;
  for (int z = 0; z < sz; ++z)
    for (int y = 0; y < sy; ++y)
      for (int x = 0; x < sx; ++x, ++i)
        mem[skewedModule(x, y, z, pes)][size_t(skewedAddress(x, y, z, sx, sy, pes))] = voxels[i];
  return mem;
}

Array::Array(const Program& program, const ArchParams& arch, std::vector<std::vector<uint16_t>> memory,
             unsigned threads)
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
  // The thread groups' sample pipelines: contiguous PEs, group g holding PE k when
  // k * groups / P == g (partitionThreads puts them on the same thread).
  const unsigned groups = std::min(std::max(1u, threads), unsigned(arch.pes));
  for (unsigned g = 0; g < groups; ++g) {
    std::vector<ProcessingElement*> members;
    for (int k = 0; k < arch.pes; ++k)
      if (unsigned(k) * groups / unsigned(arch.pes) == g) members.push_back(pes_[size_t(k)].get());
    groups_.push_back(std::make_unique<SampleStages>(*top_, int(g), members, program_, arch_));
  }
  // The ring: pe[k].right_out -> pe[k+1].left_in and pe[k+1].left_out -> pe[k].right_in.
  for (int k = 0; k < arch.pes; ++k) {
    ProcessingElement& a = *pes_[size_t(k)];
    ProcessingElement& b = *pes_[size_t(control_.right(k))];
    auto r =
        std::make_unique<sim::Channel<Message>>(sim_, a.path() + ".link_right", arch.link_latency, arch.link_width);
    r->connect(a.link.right_out, b.link.left_in);
    auto l = std::make_unique<sim::Channel<Message>>(sim_, b.path() + ".link_left", arch.link_latency, arch.link_width);
    l->connect(b.link.left_out, a.link.right_in);
    ring_.push_back(std::move(r));
    ring_.push_back(std::move(l));
  }
  // The slice-progress sidebands of the links (progress.h): each PE's gradient slice to its
  // neighbours' fetch, and its interp slice to their gradient.
  for (int k = 0; k < arch.pes; ++k) {
    ProcessingElement& a = *pes_[size_t(k)];
    ProcessingElement& right = *pes_[size_t(control_.right(k))];
    ProcessingElement& left = *pes_[size_t(control_.left(k))];
    auto sideband = [&](const std::string& name, sim::Out<int>& from, sim::In<int>& to) {
      auto c = std::make_unique<sim::Channel<int>>(sim_, a.path() + "." + name, arch.link_latency, 1);
      c->connect(from, to);
      progress_.push_back(std::move(c));
    };
    sideband("gradient_progress_right", a.gradient.progress.right, right.fetch.neighbour_gradients.left);
    sideband("gradient_progress_left", a.gradient.progress.left, left.fetch.neighbour_gradients.right);
    sideband("interp_progress_right", a.interp.progress.right, right.gradient.neighbour_interps.left);
    sideband("interp_progress_left", a.interp.progress.left, left.gradient.neighbour_interps.right);
  }
}

Array::~Array() = default;

// 16-bit words: voxels one each; LUT entries their fields; registers as the host writes them
// (a level's ray window 4 words, a slice's index and window 5 and its Q47.16 origin and step 4
// each, the datapath widths and flags 8).
uint64_t Array::hostLoadWords() const {
  uint64_t words = 0;
  for (const auto& pe : pes_) words += pe->memory.words.size();
  words += 4 * uint64_t(program_.classification.size() + program_.preintegrated.size()) +
           2 * uint64_t(program_.shading.size());
  words += 8;
  for (const LevelRegs& l : program_.levels) words += 4 + 17 * uint64_t(l.slices.size());
  words += program_.leap.loadWords();  // space leaping's table, if any
  return words;
}

const std::vector<FaultSite>& faultSites() {
  using W = FaultSpec::Where;
  static const std::vector<FaultSite> sites = {
      {W::Link, "link",
       "the red channel of a link word that reaches the frame (a front-level ray state; front to back a merge-down "
       "contribution)"},
      {W::Buffer, "buffer", "the red channel of a baseplane word as it is written"},
      {W::LinkVoxel, "link.voxel", "the density of a voxel sent to a neighbour for its gradient"},
      {W::LinkRecord, "link.record", "the density of a record sent to a neighbour for its interpolation"},
      {W::LinkRay, "link.ray", "the red channel of a ray state of any level on a link"},
      {W::LinkIndex, "link.index",
       "the last sample's index in a ray state on a link (pre-integrated classification only)"},
      {W::LinkContribution, "link.contribution", "the red channel of a merge or split contribution on a link"},
      {W::LinkToken, "link.token", "the phase of a barrier token on a link"},
      {W::Queue, "queue", "the red channel of a ray state in Composite's outboxes (loop or link)"},
      {W::MemoryRecords, "memory.records", "the density of a record written into Interp's record buffer"},
      {W::MemoryComposite, "memory.composite", "the red channel of a ray written into the compositing buffer"},
      {W::MemoryAccumulators, "memory.accumulators", "the red channel of an accumulator as it is written"},
      {W::MemoryReadout, "memory.readout", "the red channel of a baseplane word in the readout buffer"},
      {W::Register, "register", "the red channel of a sample in Shade's output register"},
  };
  return sites;
}

const FaultSite* faultSiteNamed(const std::string& name) {
  for (const FaultSite& s : faultSites())
    if (name == s.name) return &s;
  return nullptr;
}

const char* faultSiteName(FaultSpec::Where where) {
  for (const FaultSite& s : faultSites())
    if (s.where == where) return s.name;
  switch (where) {
    case FaultSpec::Where::DropRay:
      return "readout.drop";
    case FaultSpec::Where::DuplicateRay:
      return "readout.duplicate";
    case FaultSpec::Where::DropMessage:
      return "link.drop";
    case FaultSpec::Where::MisrouteMessage:
      return "link.misroute";
    default:
      return "?";
  }
}

int faultFieldBits(FaultSpec::Where where, const num::Datapath& dp) {
  using W = FaultSpec::Where;
  switch (where) {
    case W::LinkVoxel:
    case W::LinkRecord:
    case W::MemoryRecords:
      return dp.voxel_bits;
    case W::LinkToken:
      return 8;  // the phase field of a token
    case W::LinkIndex:
      return std::min(dp.preint_bits, dp.voxel_bits);  // 0: the frame has no such field
    default:
      return dp.buffer_bits;
  }
}

// Hooks the fault's site on every PE. The fault strikes the (skip + 1)-th eligible word at or
// after its cycle on its PE (any PE when none is given: within a cycle the PEs are evaluated in
// order, so the lowest-numbered PE's word comes first), once, and flips one bit of the site's
// field; `result` says where and when, and what the word was.
// What every hook of one injected fault shares: whether a word is the one it strikes, and how
// it flips and describes it (into the run's result).
struct Array::FaultHook {
  FaultSpec spec;
  int bit;
  std::string site;
  ArrayResult& result;
  bool struck = false;
  int seen = 0;  // eligible words seen

  // True for the one word the fault strikes; records when and where.
  bool strikes(int pe, sim::Cycle now) {
    if (struck || now < spec.cycle || (spec.pe >= 0 && pe != spec.pe)) return false;
    if (seen++ < spec.skip) return false;
    struck = true;
    result.fault_cycle = now;
    result.fault_pe = pe;
    return true;
  }
  template <class Field>  // an int32 (ray words, records) or int64 (samples) field
  void flip(Field& field) {
    field = Field(field ^ (Field{1} << bit));
    result.fault_bit = bit;
  }
  void describe(const std::string& word, sim::Cycle now) {
    std::ostringstream os;
    os << site << ": bit " << bit << " of " << word << " at cycle " << now;
    result.fault = os.str();
  }
};

namespace {

// The link message kind a fault site strikes (the sites of one kind; W::Link is decided by the
// frame, Array::installLinkFault).
MsgKind linkSiteKind(FaultSpec::Where w) {
  using W = FaultSpec::Where;
  switch (w) {
    case W::LinkVoxel:
      return MsgKind::Density;
    case W::LinkRecord:
      return MsgKind::Record;
    case W::LinkContribution:
      return MsgKind::Contribution;
    case W::LinkToken:
      return MsgKind::Token;
    default:
      return MsgKind::RayState;  // LinkRay, LinkIndex, DropMessage, MisrouteMessage
  }
}

// The word of a link message a bit flip strikes, in words, and where it travels.
std::string linkWordName(const Message& m, FaultSpec::Where w, int at) {
  std::ostringstream word;
  if (m.kind == MsgKind::Density || m.kind == MsgKind::Record)
    word << "the density of voxel (" << m.a << ", " << m.b << ") of slice " << m.t;
  else if (m.kind == MsgKind::Token)
    word << "the phase (" << m.level << ") of pe[" << m.src << "]'s token";
  else if (w == FaultSpec::Where::LinkIndex)
    word << "the last index of ray (" << m.a << ", " << m.b << ") of level " << m.level;
  else
    word << "the red channel of " << (m.kind == MsgKind::RayState ? "ray (" : "the contribution to ray (") << m.a
         << ", " << m.b << ") of " << (m.kind == MsgKind::RayState ? "level " : "phase ") << m.level;
  if (m.kind == MsgKind::Token)
    word << " on pe[" << at << "]'s link";
  else
    word << " sent by pe[" << at << "] to pe[" << m.dst << "]";
  return word.str();
}

}  // namespace

// Which rays of each level merge, level by level, into a ray of the baseplane (a ray outside its
// parents' lattice hands nothing on): only their contributions can reach the frame. Indexed by
// level, then (n - n_lo) x columns + (m - m_lo).
std::vector<std::vector<char>> Array::raysReachingTheFrame() const {
  const auto& levels = program_.levels;
  std::vector<std::vector<char>> reaches;
  for (size_t k = 0; k < levels.size(); ++k) {
    const LevelRegs& l = levels[k];
    std::vector<char> r(size_t(std::max(0, l.m_hi - l.m_lo + 1)) * size_t(std::max(0, l.n_hi - l.n_lo + 1)), k == 0);
    if (k > 0) {
      const LevelRegs& down = levels[k - 1];
      for (int n = l.n_lo; n <= l.n_hi; ++n)
        for (int m = l.m_lo; m <= l.m_hi; ++m) {
          bool any = false;
          for (int pn = int(num::floorDiv(n - 1, 2)); pn <= int(num::floorDiv(n + 1, 2)); ++pn)
            for (int pm = int(num::floorDiv(m - 1, 2)); pm <= int(num::floorDiv(m + 1, 2)); ++pm)
              any =
                  any ||
                  (down.holds(pm, pn) &&
                   reaches[k - 1][size_t(pn - down.n_lo) * size_t(down.m_hi - down.m_lo + 1) + size_t(pm - down.m_lo)]);
          r[size_t(n - l.n_lo) * size_t(l.m_hi - l.m_lo + 1) + size_t(m - l.m_lo)] = any;
        }
    }
    reaches.push_back(std::move(r));
  }
  return reaches;
}

void Array::installFault(const FaultSpec& f, ArrayResult& result) {
  using W = FaultSpec::Where;
  const int bit = f.bit >= 0 ? f.bit : faultFieldBits(f.where, program_.datapath) - 1;
  auto hook = std::make_shared<FaultHook>(FaultHook{f, bit, faultSiteName(f.where), result});
  const bool frontToBack = !program_.backToFront() && program_.levelCount() > 1;
  const auto reaches = f.where == W::Link && frontToBack
                           ? std::make_shared<const std::vector<std::vector<char>>>(raysReachingTheFrame())
                           : nullptr;
  for (auto& pe : pes_) {
    const int idx = pe->index;
    switch (f.where) {
      case W::Link:
      case W::DropMessage:
      case W::MisrouteMessage:
      case W::LinkVoxel:
      case W::LinkRecord:
      case W::LinkRay:
      case W::LinkIndex:
      case W::LinkContribution:
      case W::LinkToken:
        installLinkFault(*pe, hook, reaches);
        break;
      case W::Queue:
        pe->composite.on_outbox = [=](Message& m, sim::Cycle now) {
          if (!hook->strikes(idx, now)) return;
          hook->flip(m.value[0]);
          hook->describe("the red channel of ray (" + std::to_string(m.a) + ", " + std::to_string(m.b) + ") of level " +
                             std::to_string(m.level) + " in pe[" + std::to_string(idx) + "]'s outbox to pe[" +
                             std::to_string(m.dst) + "]",
                         now);
        };
        break;
      case W::MemoryRecords:
        pe->interp.on_record_write = [=](VoxelRecord& r, sim::Cycle now) {
          if (!hook->strikes(idx, now)) return;
          int64_t d = r.density;
          hook->flip(d);
          r.density = int32_t(d);
          hook->describe("the density of the record of voxel (" + std::to_string(r.u) + ", " + std::to_string(r.v) +
                             ") of slice " + std::to_string(r.t) + " in pe[" + std::to_string(idx) +
                             "]'s record buffer",
                         now);
        };
        break;
      case W::MemoryComposite:
        pe->composite.on_buffer_write = [=](RayValue& v, int level, int m, int n, sim::Cycle now) {
          if (!hook->strikes(idx, now)) return;
          hook->flip(v[0]);
          hook->describe("the red channel of ray (" + std::to_string(m) + ", " + std::to_string(n) + ") of level " +
                             std::to_string(level) + " in pe[" + std::to_string(idx) + "]'s compositing buffer",
                         now);
        };
        break;
      case W::MemoryAccumulators:
        pe->merge.on_accumulate = [=](RayValue& v, int phase, int m, int n, sim::Cycle now) {
          if (!hook->strikes(idx, now)) return;
          hook->flip(v[0]);
          hook->describe("the red channel of the accumulator of ray (" + std::to_string(m) + ", " + std::to_string(n) +
                             ") of phase " + std::to_string(phase) + " in pe[" + std::to_string(idx) + "]",
                         now);
        };
        break;
      case W::Register:
        groupOfPeStages(idx).shade().on_output[size_t(idx - groupOfPeStages(idx).first())] = [=](SampleToken& s,
                                                                                                 sim::Cycle now) {
          if (!hook->strikes(idx, now)) return;
          hook->flip(s.colour[0]);
          hook->describe("the red channel of the sample of ray (" + std::to_string(s.m) + ", " + std::to_string(s.n) +
                             ") of level " + std::to_string(s.level) + " in pe[" + std::to_string(idx) +
                             "]'s Shade output register",
                         now);
        };
        break;
      case W::Buffer:
      case W::MemoryReadout:
      case W::DropRay:
      case W::DuplicateRay:
        installReadoutFault(*pe, hook);
        break;
    }
  }
}

// A fault on the links: a flipped bit, a lost or a misrouted message, of the kind its site names.
// The general `link` site strikes words that reach the frame: back to front, the front level's
// ray states (composited straight into the baseplane; the host retries when later opaque
// samples cover one); front to back the contributions of the merges down to the baseplane
// (compositing is over by then: nothing covers them), or the rear level's ray states (the host
// chooses, FaultSpec::phase), of rays that merge into a ray of the baseplane.
void Array::installLinkFault(ProcessingElement& pe, const std::shared_ptr<FaultHook>& hook,
                             const std::shared_ptr<const std::vector<std::vector<char>>>& reaches) {
  using W = FaultSpec::Where;
  const FaultSpec& f = hook->spec;
  const bool frontToBack = !program_.backToFront() && program_.levelCount() > 1;
  const int frontLevel = program_.backToFront() ? 0 : program_.levelCount() - 1;
  auto reachesFrame = [reaches, this](int level, int m, int n) {
    const LevelRegs& l = program_.levels[size_t(level)];
    return l.holds(m, n) &&
           (*reaches)[size_t(level)][size_t(n - l.n_lo) * size_t(l.m_hi - l.m_lo + 1) + size_t(m - l.m_lo)];
  };
  pe.link.on_send = [=, this](Message& m, int at, sim::Cycle now) {
    // Front to back: a contribution of merge phase f.phase, or with f.phase < 0 a rear-level
    // ray state, whose ray merges into the baseplane.
    const bool eligible =
        f.where == W::Link && frontToBack
            ? (f.phase >= 0 ? m.kind == MsgKind::Contribution && m.level == f.phase &&
                                  reachesFrame(control_.phase(m.level).to, m.a, m.b)
                            : m.kind == MsgKind::RayState && m.level == frontLevel && reachesFrame(m.level, m.a, m.b))
        : f.where == W::Link || f.where == W::DropMessage || f.where == W::MisrouteMessage
            ? m.kind == MsgKind::RayState && m.level == frontLevel
            : m.kind == linkSiteKind(f.where);
    if (!eligible || !hook->strikes(at, now)) return true;
    std::ostringstream os;
    if (f.where == W::MisrouteMessage) {
      const int to = (m.dst + 1) % int(pes_.size());
      os << "link: ray (" << m.a << ", " << m.b << ") of level " << m.level << " sent by pe[" << at << "] to pe[" << to
         << "] instead of pe[" << m.dst << "] at cycle " << now;
      m.dst = int16_t(to);
      hook->result.fault = os.str();
      return true;
    }
    if (f.where == W::DropMessage) {
      os << "link: ray (" << m.a << ", " << m.b << ") of level " << m.level << " sent by pe[" << at << "] to pe["
         << m.dst << "] lost at cycle " << now;
      hook->result.fault = os.str();
      return false;
    }
    const std::string word = linkWordName(m, f.where, at);
    if (m.kind == MsgKind::Token) {
      m.level ^= 1 << hook->bit;
      hook->result.fault_bit = hook->bit;
    } else if (f.where == W::LinkIndex) {
      hook->flip(m.value[num::kDensityChannel]);
    } else {
      hook->flip(m.value[0]);
    }
    hook->describe(word, now);
    return true;
  };
}

// A fault on a baseplane ray as the readout writes it: a flipped bit, or the ray dropped or
// written twice (the hook returns how many times to write it).
void Array::installReadoutFault(ProcessingElement& pe, const std::shared_ptr<FaultHook>& hook) {
  const int idx = pe.index;
  pe.readout.on_write = [=](FinalWord& w, sim::Cycle now) {
    const FaultSpec& f = hook->spec;
    if (f.zero_rays_only && !isZeroRay(w.value)) return 1;
    if (!hook->strikes(idx, now)) return 1;
    if (f.where == FaultSpec::Where::DropRay || f.where == FaultSpec::Where::DuplicateRay) {
      const bool drop = f.where == FaultSpec::Where::DropRay;
      std::ostringstream os;
      os << "readout: baseplane ray (" << w.m << ", " << w.n << ") in pe[" << idx << "] "
         << (drop ? "dropped" : "written twice") << " at cycle " << now;
      hook->result.fault = os.str();
      return drop ? 0 : 2;
    }
    hook->flip(w.value[0]);
    hook->describe("the red channel of baseplane ray (" + std::to_string(w.m) + ", " + std::to_string(w.n) +
                       ") in pe[" + std::to_string(idx) + "]",
                   now);
    return 1;
  };
}

ArrayResult Array::run(const Waveform& wave, std::optional<FaultSpec> fault, sim::Cycle maxCycles, Progress progress) {
  ArrayResult result;
  if (fault) installFault(*fault, result);
  if (!wave.file.empty()) traceWaveforms(wave);
  // Host interface, in: every PE's memory image, then the LUTs and the register file, which one
  // bus write delivers to every PE (docs/architecture.md, "Host interface").
  result.host_words_load = hostLoadWords();
  result.cycles_load = (result.host_words_load + arch_.host_words_per_cycle - 1) / arch_.host_words_per_cycle;
  partitionThreads(fault.has_value());
  result.threads = threadsUsed_;
  const auto t0 = std::chrono::steady_clock::now();
  size_t firstUnfinished = 0;
  std::string protocolError;  // with a fault: the model's own check that stopped the array
  try {
    result.cycles_render = render(maxCycles, progress, firstUnfinished);
  } catch (const sim::ModelError& e) {
    // A corrupted word can break the protocol (a token for a phase that does not exist, a
    // contribution after its barrier): with a fault injected that is an outcome, a hang that
    // names the stage and PE that caught it; without one it is the model's bug.
    if (!fault) throw;
    protocolError = e.what();
    result.cycles_render = sim_.now();
  }
  result.sim_seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  sim_.closeVcd();
  if (!protocolError.empty())
    result.hang = "protocol error at cycle " + std::to_string(result.cycles_render) + ": " + protocolError;
  if (result.hang.empty() && firstUnfinished != pes_.size()) {
    // With a fault injected, a stuck array is an outcome of the experiment (a hang), not an
    // internal error: the result says what happened and the fault that did it.
    result.hang = unfinishedReport(firstUnfinished, result.cycles_render);
    if (!fault) throw std::runtime_error(result.hang);
  }
  if (!result.hang.empty()) {
    result.stats = sim_.stats();
    return result;
  }
  for (auto& pe : pes_) pe->settle(sim_.now());
  readOut(result);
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

// Every stage's valid and stall, and every queue's, memory's and channel's fill, whose names
// contain one of the waveform's signals (all of them without any).
void Array::traceWaveforms(const Waveform& wave) {
  sim_.traceVcd(wave.file, wave.begin, wave.end);
  auto wanted = [&](const std::string& name) {
    return wave.signals.empty() || std::any_of(wave.signals.begin(), wave.signals.end(),
                                               [&](const std::string& s) { return name.find(s) != std::string::npos; });
  };
  // valid: the stage did work this cycle; stall: it was stalled (any cause). `cycles` gives the
  // stage's busy or stall cycles so far.
  auto traceChange = [&](const std::string& signal, std::function<uint64_t()> cycles) {
    if (!wanted(signal)) return;
    auto last = std::make_shared<uint64_t>(0);
    sim_.trace(signal, 1, [cycles = std::move(cycles), last] {
      const uint64_t c = cycles(), v = c != *last;
      *last = c;
      return v;
    });
  };
  for (auto& pe : pes_)
    for (sim::Module* m : pe->stages()) {
      traceChange(m->path() + ".valid", [m] { return m->busyCycles(); });
      traceChange(m->path() + ".stall", [m] { return m->stallCycles(); });
    }
  for (const auto& group : groups_)
    for (const SampleStages::Instance& st : group->instances()) {
      traceChange(st.path() + ".valid", [st] { return st.busyCycles(); });
      traceChange(st.path() + ".stall", [st] { return st.stallCycles(); });
    }
  std::vector<FillProbe> probes;
  for (auto& pe : pes_) {
    std::vector<FillProbe> own = pe->fillProbes();
    probes.insert(probes.end(), own.begin(), own.end());
  }
  for (const auto& group : groups_) group->fillProbes(probes);
  for (FillProbe& probe : probes)
    if (wanted(probe.path + ".fill")) sim_.trace(probe.path + ".fill", 32, probe.fill);
}

// Threads: contiguous groups of PEs, so that only the links at the groups' edges cross. A run
// with a fault runs on one: the fault's trigger is shared by every PE.
void Array::partitionThreads(bool faulted) {
  threadsUsed_ = faulted ? 1u : unsigned(groups_.size());
  const unsigned threads = threadsUsed_;
  std::unordered_map<const sim::Module*, unsigned> kinds;  // a group's kinds: its thread
  for (unsigned g = 0; g < groups_.size(); ++g)
    for (const sim::Module* m : {&groups_[g]->classifyModule(), &groups_[g]->shadeModule()})
      kinds[m] = threads == 1 ? 0 : g;
  sim_.setPartitions(threads, [this, threads, kinds = std::move(kinds)](const sim::Module& m) {
    if (auto it = kinds.find(&m); it != kinds.end()) return it->second;
    for (const sim::Module* p = &m; p; p = p->parent())
      if (const auto* pe = dynamic_cast<const ProcessingElement*>(p)) return threads == 1 ? 0u : groupOfPe(pe->index);
    return 0u;
  });
}

// The render: until every PE's readout has its last baseplane ray (or maxCycles); returns its
// cycles, and in firstUnfinished the first PE not finished (pes() when all are).
sim::Cycle Array::render(sim::Cycle maxCycles, const Progress& progress, size_t& firstUnfinished) {
  sim::Cycle nextProgress = 0;
  return sim_.runUntil(
      [&] {
        if (progress && sim_.now() >= nextProgress) {
          nextProgress = sim_.now() + 4096;
          uint64_t composited = 0;
          for (const auto& pe : pes_)  // early termination's passed-over samples count as done
            composited += pe->composite.samplesComposited() + pe->interp.samplesTerminated();
          progress(sim_.now(), composited);
        }
        while (firstUnfinished < pes_.size() && pes_[firstUnfinished]->readout.finished()) ++firstUnfinished;
        return firstUnfinished == pes_.size();
      },
      maxCycles);
}

// Why the render stopped before PE `first` finished: a deadlock, or the cycle limit; and where
// each of that PE's stages stands.
std::string Array::unfinishedReport(size_t first, sim::Cycle cycles) const {
  std::ostringstream os;
  const auto& pe = *pes_[first];
  // Every stage asleep is a deadlock, whether or not the kernel then skipped to the limit.
  bool allAsleep = true;
  for (auto& p : pes_)
    for (sim::Module* m : p->stages()) allAsleep = allAsleep && m->asleep();
  for (const auto& group : groups_)
    for (const SampleStages::Instance& st : group->instances()) allAsleep = allAsleep && st.asleep();
  if (allAsleep)
    os << "array deadlocked (every module waits, nothing is in flight)";
  else
    os << "array ran " << cycles << " cycles";
  os << " before pe[" << first << "] finished (" << pe.fetch.state() << "; " << pe.gradient.state() << "; "
     << pe.interp.state() << "; " << pe.composite.state() << "; " << pe.merge.state() << "; " << pe.link.state() << ")";
  return os.str();
}

// Host interface, out: the baseplane read out of every PE, a ray's four channels each.
void Array::readOut(ArrayResult& result) {
  const uint64_t wordsPerRay = 4 * uint64_t((program_.datapath.buffer_bits + 15) / 16);
  const LevelRegs& front = program_.levels.front();
  result.width = std::max(0, front.m_hi - front.m_lo + 1);
  result.height = std::max(0, front.n_hi - front.n_lo + 1);
  result.baseplane.assign(size_t(result.width) * result.height, RayValue{});
  result.baseplane_pe.assign(result.baseplane.size(), -1);
  result.baseplane_reads.assign(result.baseplane.size(), 0);
  for (auto& pe : pes_)
    pe->readout.buffer().readOut([&](const FinalWord& w) {
      const int m = w.m, n = w.n;
      result.host_words_readout += wordsPerRay;
      if (m < front.m_lo || m > front.m_hi || n < front.n_lo || n > front.n_hi) {
        result.stray_rays.push_back({m, n, pe->index});
        return;
      }
      const size_t i = size_t(n - front.n_lo) * result.width + (m - front.m_lo);
      result.baseplane[i] = w.value;
      result.baseplane_pe[i] = int16_t(pe->index);
      ++result.baseplane_reads[i];
    });
  result.cycles_readout = (result.host_words_readout + arch_.host_words_per_cycle - 1) / arch_.host_words_per_cycle;
}

}  // namespace ercube::rtl
