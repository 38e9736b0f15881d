#pragma once
// An addressed on-chip buffer (compositing buffer, row and slice buffers): entries written and
// read by key, with read/write counts and the peak number of live entries, from which the report
// derives bytes per PE. The key packs the entry's address fields.
#include <cstdint>
#include <unordered_map>

#include "sim/kernel.h"

namespace ercube::rtl {

constexpr uint64_t voxelKey(int t, int u, int v) {
  return (uint64_t(uint32_t(t)) << 40) | (uint64_t(uint32_t(u) & 0xFFFFF) << 20) | (uint32_t(v) & 0xFFFFF);
}
constexpr uint64_t rayKey(int level, int m, int n) {
  return (uint64_t(uint32_t(level)) << 48) | (uint64_t(uint32_t(m + (1 << 23)) & 0xFFFFFF) << 24) |
         (uint32_t(n + (1 << 23)) & 0xFFFFFF);
}

template <class V>
class KeyedStore {
 public:
  KeyedStore(sim::Module& owner, const std::string& name, unsigned entryBytes)
      : reads_(owner.counter(name + ".reads")), writes_(owner.counter(name + ".writes")),
        peak_(owner.counter(name + ".peak_entries")), peakBytes_(owner.counter(name + ".peak_bytes")),
        entryBytes_(entryBytes) {}

  void put(uint64_t key, const V& v) {
    map_.insert_or_assign(key, v);
    writes_.add();
    if (map_.size() > peak_.value()) {
      peak_.set(map_.size());
      peakBytes_.set(map_.size() * entryBytes_);
    }
  }
  // Reads an entry; nullptr when absent (a miss costs no read).
  const V* find(uint64_t key) {
    auto it = map_.find(key);
    if (it == map_.end()) return nullptr;
    reads_.add();
    return &it->second;
  }
  V* findMutable(uint64_t key) {
    auto it = map_.find(key);
    if (it == map_.end()) return nullptr;
    reads_.add();
    return &it->second;
  }
  bool contains(uint64_t key) const { return map_.count(key) != 0; }
  // Reads and frees an entry.
  bool take(uint64_t key, V& out) {
    auto it = map_.find(key);
    if (it == map_.end()) return false;
    reads_.add();
    out = it->second;
    map_.erase(it);
    return true;
  }
  template <class Pred>
  void eraseIf(Pred pred) {
    for (auto it = map_.begin(); it != map_.end();) it = pred(it->first, it->second) ? map_.erase(it) : std::next(it);
  }
  template <class Fn>
  void forEach(Fn fn) const { for (const auto& [k, v] : map_) fn(k, v); }
  size_t size() const { return map_.size(); }
  uint64_t peakBytes() const { return peak_.value() * entryBytes_; }
  V* rawFind(uint64_t key) {  // fault injection and host readout: no access counted
    auto it = map_.find(key);
    return it == map_.end() ? nullptr : &it->second;
  }

 private:
  std::unordered_map<uint64_t, V> map_;
  sim::Counter& reads_;
  sim::Counter& writes_;
  sim::Counter& peak_;
  sim::Counter& peakBytes_;
  unsigned entryBytes_;
};

}  // namespace ercube::rtl
