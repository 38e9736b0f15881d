#pragma once
// A PE's on-chip memories and what they report: the statistics every memory keeps (capacity,
// reads, writes, peak entries and bytes), their ports per cycle, the baseplane FIFO, and the
// memories that hold rays, addressed from the ray's coordinates: the direct-mapped compositing
// buffer and the set-associative accumulators (docs/architecture.md, "Storage"). Keys pack the
// entry's coordinates; they are the tags.
#include <algorithm>
#include <array>
#include <cassert>
#include <cstdint>
#include <functional>
#include <string>
#include <type_traits>
#include <utility>
#include <vector>

#include "rtl_model/numerics.h"

#include "sim/kernel.h"

namespace ercube::rtl {

constexpr uint64_t rayKey(int level, int m, int n) {
  return (uint64_t(uint32_t(level)) << 48) | (uint64_t(uint32_t(m + (1 << 23)) & 0xFFFFFF) << 24) |
         (uint32_t(n + (1 << 23)) & 0xFFFFFF);
}
constexpr int rayKeyLevel(uint64_t key) { return int(key >> 48); }
constexpr int rayKeyM(uint64_t key) { return int((key >> 24) & 0xFFFFFF) - (1 << 23); }
constexpr int rayKeyN(uint64_t key) { return int(key & 0xFFFFFF) - (1 << 23); }

// A storage element's fill, for waveforms: `<path>.fill` in entries (--vcd).
struct FillProbe {
  std::string path;
  std::function<uint64_t()> fill;
};

// A memory that a frame would overflow: the model stops at the write (never a silent drop),
// and the host reports the memory, the PE and the capacity (exit 65, docs/architecture.md).
class CapacityError : public sim::ModelError {
 public:
  CapacityError(const std::string& memory, uint64_t capacity)
      : sim::ModelError(memory + ": needs more than its " + std::to_string(capacity) + " entries"), memory_(memory),
        capacity_(capacity) {}
  const std::string& memory() const { return memory_; }
  uint64_t capacity() const { return capacity_; }

 private:
  std::string memory_;
  uint64_t capacity_;
};

// The statistics every on-chip buffer reports under its name: its capacity, reads, writes, and
// the peak number of live entries (and bytes, from the entry size), for the storage figures of
// the report.
class BufferStats {
 public:
  BufferStats(sim::Module& owner, const std::string& name, unsigned entryBytes, uint64_t capacity)
      : reads_(owner.counter(name + ".reads")), writes_(owner.counter(name + ".writes")),
        peak_(owner.counter(name + ".peak_entries")), peakBytes_(owner.counter(name + ".peak_bytes")),
        entryBytes_(entryBytes) {
    owner.counter(name + ".capacity_entries").set(capacity);
    owner.counter(name + ".capacity_bytes").set(capacity * entryBytes);
  }
  void read(uint64_t n = 1) { reads_.add(n); }
  void write() { writes_.add(); }
  void occupancy(uint64_t live) {
    if (live <= peak_.value()) return;
    peak_.set(live);
    peakBytes_.set(live * entryBytes_);
  }

 private:
  sim::Counter& reads_;
  sim::Counter& writes_;
  sim::Counter& peak_;
  sim::Counter& peakBytes_;
  unsigned entryBytes_;
};

// The read and write ports of a memory: how many accesses of each kind one cycle allows. A stage
// asks before each access and stops its work for the cycle when the port is used up, so a burst
// of arrivals or a level's retirements take as many cycles as the ports need.
class Ports {
 public:
  Ports(unsigned reads, unsigned writes) : reads_(reads), writes_(writes) {}
  bool canRead(sim::Cycle now) {
    roll(now);
    return readsUsed_ < reads_;
  }
  bool canWrite(sim::Cycle now) {
    roll(now);
    return writesUsed_ < writes_;
  }
  void read(sim::Cycle now) {
    roll(now);
    ++readsUsed_;
  }
  void write(sim::Cycle now) {
    roll(now);
    ++writesUsed_;
  }
  unsigned reads() const { return reads_; }
  unsigned writes() const { return writes_; }

 private:
  void roll(sim::Cycle now) {
    if (now == stamp_) return;
    stamp_ = now;
    readsUsed_ = writesUsed_ = 0;
  }
  unsigned reads_, writes_;
  unsigned readsUsed_ = 0, writesUsed_ = 0;
  sim::Cycle stamp_ = sim::kNever;
};

// An open-addressing hash table (linear probing, backward-shift deletion): the model's buffers
// insert and erase an entry per sample, which node-based maps make slow. Key and value share one
// slot, and an empty slot holds kEmptyKey, so a lookup touches one cache line, not three.
//
// Where a key lives is decided by its home, a number the caller gives with the key (by default
// the key itself; HomeOf recomputes it from a stored key and value when entries move). Keys with
// consecutive homes share runs of consecutive slots, so a stage that visits its keys in home
// order touches the same cache lines again instead of a new random line per access, which on a
// large frame is a miss to DRAM (docs/performance.md). A HomeOf that declares kOrderedHomes
// promises dense homes (about one live key per home, visited in home order): the table then
// lays the homes out in order, two slots apart, so that a stage sweeping its keys sweeps the
// table as one stream, and prefetch() can fetch the lines it comes to next.
struct KeyIsHome {
  template <class V>
  uint64_t operator()(uint64_t key, const V&) const {
    return key;
  }
};

template <class V, class HomeOf = KeyIsHome>
class FlatMap {
 public:
  // No buffer key is all ones: rayKey leaves its top bits zero for any level the model can have.
  static constexpr uint64_t kEmptyKey = ~uint64_t{0};

  explicit FlatMap(HomeOf homeOf = {}) : homeOf_(std::move(homeOf)) { rehash(16); }
  size_t size() const { return size_; }
  // Without a home: only where the key is its own home.
  V* find(uint64_t key) {
    static_assert(std::is_same_v<HomeOf, KeyIsHome>, "FlatMap::find: give the key's home");
    return find(key, key);
  }
  V* find(uint64_t key, uint64_t home) {
    for (size_t i = slot(home);; i = (i + 1) & mask_) {
      Slot& s = slots_[i];
      if (s.key == key) return &s.value;
      if (s.key == kEmptyKey) return nullptr;
    }
  }
  // Inserts or overwrites.
  void put(uint64_t key, const V& value) { put(key, homeOf_(key, value), value); }
  void put(uint64_t key, uint64_t home, const V& value) {
    assert(key != kEmptyKey);
    const V v = value;  // `value` may live in this table, which a rehash moves
    if ((size_ + 1) * 4 > slots_.size() * 3) rehash(slots_.size() * 2);
    size_t i = slot(home);
    for (; slots_[i].key != kEmptyKey; i = (i + 1) & mask_)
      if (slots_[i].key == key) {
        slots_[i].value = v;
        return;
      }
    slots_[i].key = key;
    slots_[i].value = v;
    ++size_;
  }
  // The key's value, inserted (value-initialised, `fresh` set) when absent: one probe where
  // find() and put() took two.
  V* findOrInsert(uint64_t key, uint64_t home, bool& fresh) {
    assert(key != kEmptyKey);
    if ((size_ + 1) * 4 > slots_.size() * 3) rehash(slots_.size() * 2);
    size_t i = slot(home);
    for (; slots_[i].key != kEmptyKey; i = (i + 1) & mask_)
      if (slots_[i].key == key) {
        fresh = false;
        return &slots_[i].value;
      }
    slots_[i].key = key;
    slots_[i].value = V{};
    ++size_;
    fresh = true;
    return &slots_[i].value;
  }
  bool erase(uint64_t key) {
    static_assert(std::is_same_v<HomeOf, KeyIsHome>, "FlatMap::erase: give the key's home");
    return erase(key, key);
  }
  bool erase(uint64_t key, uint64_t home) {
    return takeIf(
        key, home, [](const V&) { return true; }, nullptr);
  }
  // If the key is present and select(value) holds: copies the value to `out` (unless null) and
  // erases it, in one probe. False when absent or not selected.
  template <class Select>
  bool takeIf(uint64_t key, uint64_t home, Select select, V* out) {
    size_t i = slot(home);
    for (;; i = (i + 1) & mask_) {
      if (slots_[i].key == kEmptyKey) return false;
      if (slots_[i].key == key) break;
    }
    if (!select(slots_[i].value)) return false;
    if (out) *out = slots_[i].value;
    // Backward-shift the entries that follow so that no probe sequence is broken.
    for (size_t j = (i + 1) & mask_; slots_[j].key != kEmptyKey; j = (j + 1) & mask_) {
      const size_t at = slot(homeOf_(slots_[j].key, slots_[j].value));
      if (((j - at) & mask_) >= ((j - i) & mask_)) {
        slots_[i] = slots_[j];
        i = j;
      }
    }
    slots_[i].key = kEmptyKey;
    --size_;
    return true;
  }
  template <class Fn>
  void forEach(Fn fn) const {
    for (const Slot& s : slots_)
      if (s.key != kEmptyKey) fn(s.key, s.value);
  }
  // Asks the cache for the line a key of this home would be looked up in (a hint: no effect on
  // the contents), into the second level, which the other PEs' work in between leaves it in.
  void prefetch(uint64_t home) const { __builtin_prefetch(&slots_[slot(home)], 1, 2); }

 private:
  struct Slot {
    uint64_t key = kEmptyKey;
    V value{};
  };
  static constexpr bool kOrderedHomes = requires { requires HomeOf::kOrderedHomes; };
  // Ordered homes: in order, two slots apart (at most 3/4 of the slots are used, so the runs of
  // probing stay short even where a home holds two keys). Otherwise runs of kRun consecutive
  // homes share a run of consecutive slots, and the runs are scattered by a Fibonacci hash.
  static constexpr unsigned kRunBits = 3;
  size_t slot(uint64_t home) const {
    if constexpr (kOrderedHomes) return size_t(home * 2) & mask_;
    const uint64_t run = ((home >> kRunBits) * 0x9E3779B97F4A7C15ull) >> 20;
    return size_t((run << kRunBits) | (home & ((1u << kRunBits) - 1))) & mask_;
  }
  void rehash(size_t capacity) {
    std::vector<Slot> old(capacity);
    old.swap(slots_);
    mask_ = capacity - 1;
    size_ = 0;
    for (const Slot& s : old)
      if (s.key != kEmptyKey) put(s.key, homeOf_(s.key, s.value), s.value);
  }
  HomeOf homeOf_;
  std::vector<Slot> slots_;
  size_t mask_ = 0, size_ = 0;
};

// A memory written in arrival order and read out whole by the host (the baseplane buffer): its
// address is its write pointer, and each entry carries its ray's coordinates.
template <class V>
class FifoMemory {
 public:
  FifoMemory(sim::Module& owner, const std::string& name, unsigned entryBytes, uint64_t capacity)
      : path_(owner.path() + "." + name), capacity_(capacity), stats_(owner, name, entryBytes, capacity) {}
  uint64_t capacity() const { return capacity_; }
  size_t size() const { return entries_.size(); }
  FillProbe probe() const {
    return {path_, [this] { return uint64_t(entries_.size()); }};
  }
  void push(const V& v) {
    if (entries_.size() >= capacity_) throw CapacityError(path_, capacity_);
    entries_.push_back(v);
    stats_.write();
    stats_.occupancy(entries_.size());
  }
  // The host interface's read-out, in address order.
  template <class Fn>
  void readOut(Fn fn) {
    for (const V& v : entries_) {
      stats_.read();
      fn(v);
    }
  }

 private:
  std::string path_;
  uint64_t capacity_;
  std::vector<V> entries_;  // reserved lazily: the capacity is a bound, not an allocation
  BufferStats stats_;
};

// A memory addressed directly by an index the stage computes from the entry's coordinates
// (Control::compositeAddress), each entry with a small tag, the level it belongs to, that tells
// an entry of this level from a free one or from another level's. Two live entries never share
// an address (the address generator is one to one within a level, and one level is resident at
// a time), so a write to an address that holds another level's entry is a fault of the model and
// reported as one.
//
// The simulator keeps only the live entries, in a hash table keyed by address: a dense array of
// every address on every PE would take P times a level's rays of host memory and miss the cache
// on every access (measured 8-10 % slower on the 128^3 frame on 64 PEs, with 60 MB more
// resident). What the model computes is the same: the address, the capacity, the tag check.
// Given the levels' lattice shapes (Layout), the table places an entry by where its ray is in
// the order the stage visits this PE's rays, not by its address (column order): the stage walks
// a level's rays along rows, and of each row it holds about one ray in every `group` (P: the
// skew gives each PE every P-th column), so the home is the ray's row and its column / group.
// Consecutive samples then find their entries in consecutive lines of the table, one stream the
// cache can prefetch, instead of a random line each, which was the array's largest single cost
// on large frames (docs/performance.md).
template <class V>
class DirectMappedMemory {
 public:
  // Per tag: a lattice of `columns` x `rows` rays whose address is column x rows + row, of which
  // this memory holds about one in `group` consecutive columns of a row.
  struct Lattice {
    uint64_t columns = 1, rows = 1, group = 1;
  };
  DirectMappedMemory(sim::Module& owner, const std::string& name, unsigned entryBytes, uint64_t capacity,
                     std::vector<Lattice> layout = {})
      : path_(owner.path() + "." + name), capacity_(capacity), live_(Placement{this}),
        stats_(owner, name, entryBytes, capacity) {
    for (const Lattice& l : layout) {
      const uint64_t group = std::max<uint64_t>(l.group, 1);
      layout_.push_back({(l.columns + group - 1) / group, num::Divisor(int64_t(std::max<uint64_t>(l.rows, 1))),
                         num::Divisor(int64_t(group))});
    }
  }
  DirectMappedMemory(const DirectMappedMemory&) = delete;
  DirectMappedMemory& operator=(const DirectMappedMemory&) = delete;

  uint64_t capacity() const { return capacity_; }
  size_t size() const { return live_.size(); }
  FillProbe probe() const {
    return {path_, [this] { return uint64_t(live_.size()); }};
  }

  // Writes the entry at `address`, new or not.
  void put(uint64_t address, uint8_t tag, const V& v) {
    if (address >= capacity_) throw CapacityError(path_ + " (address " + std::to_string(address) + ")", capacity_);
    const uint64_t home = homeOf(address, tag);
    live_.prefetch(home + kPrefetchHomes);
    // With another level's entries live, one of them could sit at this address under its own
    // placement: look for it there before a new entry goes in (rare: the ends of levels).
    if (othersLive(tag) && !live_.find(address, home)) checkNoOtherLevelAt(address, tag);
    bool fresh = false;
    Entry* e = live_.findOrInsert(address, home, fresh);
    if (fresh) {
      *e = Entry{tag, packHome(home), v};
      ++count(tag);
      stats_.occupancy(live_.size());
    } else {
      if (e->tag != tag) tagMismatch(address, e->tag, tag);
      e->value = v;
    }
    stats_.write();
  }
  // Reads and frees the entry at `address` if it holds `tag`.
  bool take(uint64_t address, uint8_t tag, V& out) {
    const uint64_t home = homeOf(address, tag);
    live_.prefetch(home + kPrefetchHomes);
    Entry taken;
    if (!live_.takeIf(
            address, home, [tag](const Entry& e) { return e.tag == tag; }, &taken))
      return false;
    stats_.read();
    out = taken.value;
    --count(tag);
    return true;
  }
  // The addresses holding `tag`, in address order: what a walk over the tags visits.
  void addressesOf(uint8_t tag, std::vector<uint64_t>& out) const {
    const size_t first = out.size();
    live_.forEach([&](uint64_t address, const Entry& e) {
      if (e.tag == tag) out.push_back(address);
    });
    std::sort(out.begin() + std::ptrdiff_t(first), out.end());
  }

 private:
  // The home rides in the bytes the tag leaves before the value (the entry stays 24 bytes):
  // moving entries on an erase asks every entry behind it for its home, and recomputing it took
  // two divisions each.
  struct Entry {
    uint8_t tag = 0;
    std::array<uint8_t, 3> home{};  // homeOf(address, tag) when below 2^24
    V value{};
  };
  static constexpr uint64_t kPackedHomes = uint64_t{1} << 24;
  static std::array<uint8_t, 3> packHome(uint64_t home) {
    if (home >= kPackedHomes - 1) home = kPackedHomes - 1;  // all ones: too large, recomputed
    return {uint8_t(home), uint8_t(home >> 8), uint8_t(home >> 16)};
  }
  uint64_t homeOf(uint64_t address, const Entry& e) const {
    const uint64_t h = uint64_t(e.home[0]) | uint64_t(e.home[1]) << 8 | uint64_t(e.home[2]) << 16;
    return h < kPackedHomes - 1 ? h : homeOf(address, e.tag);
  }
  struct Shape {
    uint64_t groups;  // per row: columns / group, rounded up
    num::Divisor byRows, byGroup;
  };
  struct Placement {
    static constexpr bool kOrderedHomes = true;
    const DirectMappedMemory* mem;
    uint64_t operator()(uint64_t address, const Entry& e) const { return mem->homeOf(address, e); }
  };
  // How far ahead of an access the table asks for the line of the access to come: a few homes,
  // so that the line is in the cache when the stage gets there.
  static constexpr uint64_t kPrefetchHomes = 4;
  // The ray's row, then its column / group, in its level's lattice; without a layout, the
  // address.
  uint64_t homeOf(uint64_t address, uint8_t tag) const {
    if (tag >= layout_.size()) return address;
    const Shape& s = layout_[tag];
    const uint64_t column = uint64_t(s.byRows.divide(int64_t(address)));
    const uint64_t row = address - column * uint64_t(s.byRows.value());
    return row * s.groups + uint64_t(s.byGroup.divide(int64_t(column)));
  }
  uint64_t& count(uint8_t tag) {
    if (tag >= counts_.size()) counts_.resize(size_t(tag) + 1, 0);
    return counts_[tag];
  }
  bool othersLive(uint8_t tag) const {
    const uint64_t mine = tag < counts_.size() ? counts_[tag] : 0;
    return live_.size() > mine;
  }
  // With entries of other levels live, an entry of one of them could sit at this address under
  // its own placement: look for it there.
  void checkNoOtherLevelAt(uint64_t address, uint8_t tag) {
    for (size_t other = 0; other < counts_.size(); ++other) {
      if (other == tag || counts_[other] == 0) continue;
      const Entry* e = live_.find(address, homeOf(address, uint8_t(other)));
      if (e && e->tag != tag) tagMismatch(address, e->tag, tag);
    }
  }
  [[noreturn]] void tagMismatch(uint64_t address, uint8_t held, uint8_t tag) const {
    throw sim::ModelError(path_ + ": address " + std::to_string(address) + " holds a level " + std::to_string(held) +
                          " entry when level " + std::to_string(tag) + " writes it");
  }
  std::string path_;
  uint64_t capacity_;
  std::vector<Shape> layout_;     // per tag
  std::vector<uint64_t> counts_;  // live entries per tag
  FlatMap<Entry, Placement> live_;
  BufferStats stats_;
};

// A set-associative memory: the stage computes the set from the entry's coordinates
// (Control::accumulatorSet), and a tag compare over the set's ways finds the entry. The tag is
// the entry's key (phase and ray coordinates; a chip stores only the bits the set index does not
// imply). `ways` = capacity / sets. The host sized the memory for the frame before the run, so a
// full set is a fault of the model, reported as one (CapacityError names the set).
template <class V>
class SetAssociativeMemory {
 public:
  static constexpr uint64_t kInvalid = ~uint64_t{0};  // no key is all ones (rayKey)

  SetAssociativeMemory(sim::Module& owner, const std::string& name, unsigned entryBytes, uint64_t capacity,
                       uint64_t sets)
      : path_(owner.path() + "." + name), capacity_(capacity), sets_(std::max<uint64_t>(sets, 1)),
        ways_(std::max<uint64_t>(capacity / sets_, 1)), stats_(owner, name, entryBytes, capacity) {}

  uint64_t capacity() const { return capacity_; }
  uint64_t sets() const { return sets_; }
  uint64_t ways() const { return ways_; }
  size_t size() const { return live_; }
  FillProbe probe() const {
    return {path_, [this] { return uint64_t(live_); }};
  }

  // Reads an entry; nullptr when absent (a miss costs no read).
  V* find(uint64_t set, uint64_t key) {
    Entry* e = lookup(set, key);
    if (!e) return nullptr;
    stats_.read();
    return &e->value;
  }
  // Writes an entry, new or not.
  void put(uint64_t set, uint64_t key, const V& v) {
    Entry* e = lookup(set, key);
    if (!e) {
      e = freeWay(set);
      e->key = key;
      ++live_;
      stats_.occupancy(live_);
    }
    e->value = v;
    stats_.write();
  }
  // Reads and frees an entry.
  bool take(uint64_t set, uint64_t key, V& out) {
    Entry* e = lookup(set, key);
    if (!e) return false;
    stats_.read();
    out = e->value;
    e->key = kInvalid;
    --live_;
    return true;
  }
  // The keys of the valid entries that satisfy `select`, in address order (set, then way).
  template <class Select>
  void validKeys(Select select, std::vector<uint64_t>& out) const {
    for (const Entry& e : entries_)
      if (e.key != kInvalid && select(e.key)) out.push_back(e.key);
  }

 private:
  struct Entry {
    uint64_t key = kInvalid;
    V value{};
  };
  Entry* lookup(uint64_t set, uint64_t key) {
    if (entries_.empty()) return nullptr;
    Entry* s = &entries_[index(set)];
    for (uint64_t w = 0; w < ways_; ++w)
      if (s[w].key == key) return &s[w];
    return nullptr;
  }
  Entry* freeWay(uint64_t set) {
    if (entries_.empty()) entries_.resize(size_t(sets_ * ways_));  // on first use: idle PEs allocate nothing
    Entry* s = &entries_[index(set)];
    for (uint64_t w = 0; w < ways_; ++w)
      if (s[w].key == kInvalid) return &s[w];
    throw CapacityError(path_ + " (set " + std::to_string(set) + ")", capacity_);
  }
  size_t index(uint64_t set) const {
    assert(set < sets_);
    return size_t(set * ways_);
  }

  std::string path_;
  uint64_t capacity_, sets_, ways_;
  std::vector<Entry> entries_;
  size_t live_ = 0;
  BufferStats stats_;
};

}  // namespace ercube::rtl
