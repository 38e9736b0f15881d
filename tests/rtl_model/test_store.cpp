// The array's memories: the direct-mapped and the set-associative memory (against an array and
// a map), the hash table that holds the direct-mapped memory's live entries, the FIFO and the ports.
#include <gtest/gtest.h>

#include <algorithm>
#include <functional>
#include <map>
#include <optional>
#include <random>

#include "rtl_model/store.h"

namespace ercube::rtl {
namespace {

// The direct-mapped memory against an array of optional values: random puts, takes and walks
// over the addresses of two levels (tags), the values packed and unpacked unchanged; with the
// table placing entries by address, and by row in each level's lattice (as Composite's buffer).
// `addressOf` spreads the 40 slots of the reference over the memory's addresses (default: the
// first 40).
void checkAgainstAnArray(
    std::vector<DirectMappedMemory<std::array<int64_t, 4>>::Lattice> layout,
    std::function<uint64_t(uint64_t)> addressOf = [](uint64_t i) { return i; }) {
  sim::Simulator s;
  sim::Module m(s, "pe");
  using Value = std::array<int64_t, 4>;
  const uint64_t addresses = 40;
  uint64_t capacity = 0;
  for (uint64_t i = 0; i < addresses; ++i) capacity = std::max(capacity, addressOf(i) + 1);
  DirectMappedMemory<Value> mem(m, "buffer", 8, capacity, layout);
  std::vector<std::optional<std::pair<uint8_t, Value>>> ref(addresses);
  std::mt19937_64 rng(7);
  for (int step = 0; step < 100000; ++step) {
    const uint64_t i = rng() % addresses, a = addressOf(i);
    const uint8_t tag = uint8_t(rng() % 2);
    const Value v{int64_t(rng() % (1 << 24)), step % 7, 0, (1 << 24) - 1};
    if (rng() % 2) {
      if (ref[i] && ref[i]->first != tag) continue;  // another level's entry: see the next test
      mem.put(a, tag, v);
      ref[i] = std::make_pair(tag, v);
    } else {
      Value out{-1, -1, -1, -1};
      const bool held = ref[i] && ref[i]->first == tag;
      ASSERT_EQ(mem.take(a, tag, out), held) << "address " << a << " at step " << step;
      if (held) {
        EXPECT_EQ(out, ref[i]->second);
        ref[i].reset();
      }
    }
    ASSERT_EQ(mem.size(), size_t(std::count_if(ref.begin(), ref.end(), [](const auto& e) { return e.has_value(); })));
  }
  for (uint8_t tag : {uint8_t(0), uint8_t(1)}) {
    std::vector<uint64_t> walked, expected;
    mem.addressesOf(tag, walked);
    for (uint64_t i = 0; i < addresses; ++i)
      if (ref[i] && ref[i]->first == tag) expected.push_back(addressOf(i));
    std::sort(expected.begin(), expected.end());
    EXPECT_EQ(walked, expected);
  }
}

TEST(DirectMappedMemory, MatchesAnArrayOfTaggedValues) { checkAgainstAnArray({}); }
TEST(DirectMappedMemory, MatchesAnArrayOfTaggedValuesPlacedByRow) { checkAgainstAnArray({{5, 8}, {4, 10}}); }
// As Composite's buffer places them: by row and column / P (here 3 and 2), several rays to a home.
TEST(DirectMappedMemory, MatchesAnArrayOfTaggedValuesPlacedByRowAndColumnGroup) {
  checkAgainstAnArray({{5, 8, 3}, {4, 10, 2}});
}
// Homes of 2^24 and beyond do not fit the entry's packed home and are recomputed on every move:
// a lattice of 2^13 x 2^13 rays, half the addresses at its far end.
TEST(DirectMappedMemory, MatchesAnArrayWithHomesBeyondThePackedWidth) {
  const uint64_t side = uint64_t{1} << 13;
  checkAgainstAnArray({{side, side}, {side, side}},
                      [side](uint64_t i) { return i < 20 ? i * side : (side - 1 - (i - 20)) * side + side - 1; });
}

// Placed by row, a write over another level's live entry at the same address is still caught,
// though the two levels place that address in different slots.
TEST(DirectMappedMemory, AnotherLevelsEntryIsAnErrorWhenPlacedByRow) {
  sim::Simulator s;
  sim::Module m(s, "pe");
  using Value = std::array<int64_t, 4>;
  DirectMappedMemory<Value> mem(m, "buffer", 8, 40, {{5, 8}, {4, 10}});
  mem.put(9, 0, {1, 2, 3, 4});
  mem.put(10, 1, {1, 2, 3, 4});  // another address: fine
  EXPECT_THROW(mem.put(9, 1, {5, 6, 7, 8}), sim::ModelError);
  Value out{};
  EXPECT_TRUE(mem.take(9, 0, out));
  mem.put(9, 1, {5, 6, 7, 8});  // free again
  EXPECT_TRUE(mem.take(9, 1, out));
  EXPECT_EQ(out, (Value{5, 6, 7, 8}));
}

// The memory never grows and never mixes levels: an address past its entries is an error naming
// the memory, and a write over another level's live entry is a fault of the model.
TEST(DirectMappedMemory, AnAddressPastItsEntriesOrAnotherLevelsEntryIsAnError) {
  sim::Simulator s;
  sim::Module m(s, "pe");
  using Value = std::array<int64_t, 4>;
  DirectMappedMemory<Value> mem(m, "buffer", 8, 4);
  mem.put(1, 0, {1, 2, 3, 4});
  mem.put(1, 0, {5, 6, 7, 8});  // overwrite: still one entry
  try {
    mem.put(4, 0, {0, 0, 0, 0});
    FAIL() << "no error";
  } catch (const CapacityError& e) {
    EXPECT_EQ(e.memory(), "pe.buffer (address 4)");
    EXPECT_EQ(e.capacity(), 4u);
  }
  EXPECT_THROW(mem.put(1, 3, {0, 0, 0, 0}), sim::ModelError);
  Value v{};
  EXPECT_FALSE(mem.take(1, 3, v));  // a different tag is a miss
  EXPECT_TRUE(mem.take(1, 0, v));
  EXPECT_EQ(v, (Value{5, 6, 7, 8}));
  mem.put(1, 3, {0, 0, 0, 0});  // free again
  const sim::Stats st = s.stats();
  EXPECT_EQ(st.get("pe.buffer.capacity_entries"), 4u);
  EXPECT_EQ(st.get("pe.buffer.peak_entries"), 1u);
  EXPECT_EQ(st.get("pe.buffer.capacity_bytes"), 32u);
}

// A lookup agrees with the reference map: found exactly when the map has the key, with its value.
void expectLookup(const int64_t* found, const std::map<uint64_t, int64_t>& ref, uint64_t key, int step) {
  const auto it = ref.find(key);
  ASSERT_EQ(found != nullptr, it != ref.end()) << "key " << key << " at step " << step;
  if (found) {
    ASSERT_EQ(*found, it->second);
  }
}

// The table holds exactly the reference map's keys and values.
template <class Flat>
void expectHoldsExactly(const Flat& flat, const std::map<uint64_t, int64_t>& ref) {
  size_t visited = 0;
  flat.forEach([&](uint64_t k, int64_t v) {
    ++visited;
    EXPECT_EQ(ref.at(k), v);
  });
  EXPECT_EQ(visited, ref.size());
}

TEST(FlatMap, MatchesStdMapUnderRandomInsertEraseAndOverwrite) {
  FlatMap<int64_t> flat;
  std::map<uint64_t, int64_t> ref;
  std::mt19937_64 rng(7);
  for (int step = 0; step < 200000; ++step) {
    const uint64_t key = rng() % 3000;  // many collisions and re-inserts
    switch (rng() % 3) {
      case 0:
        flat.put(key, int64_t(step));
        ref[key] = step;
        break;
      case 1:
        EXPECT_EQ(flat.erase(key), ref.erase(key) == 1);
        break;
      default:
        expectLookup(flat.find(key), ref, key, step);
    }
    ASSERT_EQ(flat.size(), ref.size());
  }
  expectHoldsExactly(flat, ref);
}

// Ordered homes (the compositing buffer's placement: dense, several keys to a home, laid out in
// order two slots apart and wrapping round a table smaller than the homes' range), through the
// one-probe calls the buffer uses: findOrInsert and takeIf, against a map.
struct KeyThirds {
  static constexpr bool kOrderedHomes = true;
  uint64_t operator()(uint64_t key, const int64_t&) const { return key / 3; }
};

TEST(FlatMap, OrderedHomesMatchStdMapUnderFindOrInsertAndTakeIf) {
  FlatMap<int64_t, KeyThirds> flat;
  std::map<uint64_t, int64_t> ref;
  std::mt19937_64 rng(11);
  for (int step = 0; step < 200000; ++step) {
    const uint64_t key = rng() % 5000;
    const uint64_t home = key / 3;
    switch (rng() % 3) {
      case 0: {
        bool fresh = false;
        int64_t* v = flat.findOrInsert(key, home, fresh);
        ASSERT_EQ(fresh, ref.count(key) == 0) << "key " << key << " at step " << step;
        if (!fresh) {
          ASSERT_EQ(*v, ref[key]);
        }
        *v = step;
        ref[key] = step;
        break;
      }
      case 1: {  // taken only when odd, as the buffer takes only an entry of its level
        int64_t out = -1;
        auto it = ref.find(key);
        const bool expect = it != ref.end() && (it->second & 1);
        ASSERT_EQ(flat.takeIf(
                      key, home, [](const int64_t& v) { return (v & 1) != 0; }, &out),
                  expect);
        if (expect) {
          EXPECT_EQ(out, it->second);
          ref.erase(it);
        }
        break;
      }
      default:
        expectLookup(flat.find(key, home), ref, key, step);
    }
    ASSERT_EQ(flat.size(), ref.size());
  }
  expectHoldsExactly(flat, ref);
}

TEST(FlatMap, PutOfAValueStoredInTheTableSurvivesARehash) {
  FlatMap<int64_t> flat;
  flat.put(1, 42);
  for (uint64_t k = 2; k < 12; ++k) flat.put(k, 0);
  flat.put(100, *flat.find(1));  // the argument refers into the table; the 13th entry rehashes
  EXPECT_EQ(*flat.find(100), 42);
}

// A set-associative memory against a map of its keys: random puts, takes and finds over a few
// sets, never more live keys in a set than its ways (which is what the host's sizing ensures).
TEST(SetAssociativeMemory, MatchesAMapOfItsKeysWithinEachSetsWays) {
  sim::Simulator s;
  sim::Module m(s, "pe");
  const uint64_t sets = 8, ways = 3;
  SetAssociativeMemory<int64_t> mem(m, "acc", 10, sets * ways, sets);
  ASSERT_EQ(mem.ways(), ways);
  std::map<uint64_t, int64_t> ref;
  std::vector<int> live(sets, 0);
  std::mt19937_64 rng(7);
  for (int step = 0; step < 100000; ++step) {
    const uint64_t key = rng() % 64, set = key % sets;
    const bool present = ref.count(key) != 0;
    switch (rng() % 3) {
      case 0:
        if (!present && live[set] == int(ways)) break;
        mem.put(set, key, step);
        live[set] += !present;
        ref[key] = step;
        break;
      case 1: {
        int64_t v = -1;
        ASSERT_EQ(mem.take(set, key, v), present);
        if (present) {
          EXPECT_EQ(v, ref[key]);
          ref.erase(key);
          --live[set];
        }
        break;
      }
      default: {
        const int64_t* v = mem.find(set, key);
        ASSERT_EQ(v != nullptr, present) << "key " << key << " at step " << step;
        if (v) {
          ASSERT_EQ(*v, ref[key]);
        }
      }
    }
    ASSERT_EQ(mem.size(), ref.size());
  }
  std::vector<uint64_t> keys;
  mem.validKeys([](uint64_t) { return true; }, keys);
  std::sort(keys.begin(), keys.end());
  std::vector<uint64_t> expected;
  for (const auto& [k, v] : ref) expected.push_back(k);
  EXPECT_EQ(keys, expected);
}

// A memory never grows: a new key in a set whose ways are all taken is an error naming the
// memory and the set; an overwrite is not, and a take makes room again.
TEST(SetAssociativeMemory, ANewKeyInAFullSetIsAnErrorNamingTheMemoryAndTheSet) {
  sim::Simulator s;
  sim::Module m(s, "pe");
  SetAssociativeMemory<int64_t> mem(m, "buffer", 8, 4, 2);  // two sets of two ways
  mem.put(1, 10, 10);
  mem.put(1, 11, 20);
  mem.put(1, 11, 21);  // overwrite: still two entries
  mem.put(0, 12, 30);  // the other set has room
  try {
    mem.put(1, 13, 30);
    FAIL() << "no error";
  } catch (const CapacityError& e) {
    EXPECT_EQ(e.memory(), "pe.buffer (set 1)");
    EXPECT_EQ(e.capacity(), 4u);
  }
  int64_t v = 0;
  EXPECT_TRUE(mem.take(1, 10, v));
  EXPECT_EQ(v, 10);
  mem.put(1, 13, 30);  // room again
  const sim::Stats st = s.stats();
  EXPECT_EQ(st.get("pe.buffer.capacity_entries"), 4u);
  EXPECT_EQ(st.get("pe.buffer.peak_entries"), 3u);
  EXPECT_EQ(st.get("pe.buffer.capacity_bytes"), 32u);
}

TEST(FifoMemory, KeepsArrivalOrderAndItsCapacity) {
  sim::Simulator s;
  sim::Module m(s, "pe");
  FifoMemory<int> fifo(m, "baseplane", 11, 3);
  for (int i = 0; i < 3; ++i) fifo.push(i);
  EXPECT_THROW(fifo.push(3), CapacityError);
  std::vector<int> out;
  fifo.readOut([&](int v) { out.push_back(v); });
  EXPECT_EQ(out, (std::vector<int>{0, 1, 2}));
  EXPECT_EQ(s.stats().get("pe.baseplane.reads"), 3u);
  EXPECT_EQ(s.stats().get("pe.baseplane.peak_bytes"), 33u);
}

// Ports count accesses per cycle and refill on the next cycle.
TEST(Ports, AllowTheirWidthEachCycle) {
  Ports p(1, 2);
  EXPECT_TRUE(p.canRead(5));
  p.read(5);
  EXPECT_FALSE(p.canRead(5));
  EXPECT_TRUE(p.canWrite(5));
  p.write(5);
  p.write(5);
  EXPECT_FALSE(p.canWrite(5));
  EXPECT_TRUE(p.canRead(6));
  EXPECT_TRUE(p.canWrite(6));
}

}  // namespace
}  // namespace ercube::rtl
