// The open-addressing table behind the array's addressed buffers, against std::map.
#include <gtest/gtest.h>

#include <map>
#include <random>

#include "rtl_model/store.h"

namespace ercube::rtl {
namespace {

TEST(FlatMap, MatchesStdMapUnderRandomInsertEraseAndOverwrite) {
  FlatMap<int64_t> flat;
  std::map<uint64_t, int64_t> ref;
  std::mt19937_64 rng(7);
  for (int step = 0; step < 200000; ++step) {
    const uint64_t key = rng() % 3000;  // many collisions and re-inserts
    switch (rng() % 3) {
      case 0: flat.put(key, int64_t(step)); ref[key] = step; break;
      case 1: EXPECT_EQ(flat.erase(key), ref.erase(key) == 1); break;
      default: {
        const int64_t* v = flat.find(key);
        auto it = ref.find(key);
        ASSERT_EQ(v != nullptr, it != ref.end()) << "key " << key << " at step " << step;
        if (v) ASSERT_EQ(*v, it->second);
      }
    }
    ASSERT_EQ(flat.size(), ref.size());
  }
  size_t visited = 0;
  flat.forEach([&](uint64_t k, int64_t v) { ++visited; EXPECT_EQ(ref.at(k), v); });
  EXPECT_EQ(visited, ref.size());
}

TEST(FlatMap, PutOfAValueStoredInTheTableSurvivesARehash) {
  FlatMap<int64_t> flat;
  flat.put(1, 42);
  for (uint64_t k = 2; k < 12; ++k) flat.put(k, 0);
  flat.put(100, *flat.find(1));  // the argument refers into the table; the 13th entry rehashes
  EXPECT_EQ(*flat.find(100), 42);
}

// A memory never grows: a new entry beyond its capacity is an error naming it, an overwrite is not.
TEST(KeyedStore, ANewEntryBeyondTheCapacityIsAnErrorNamingTheMemory) {
  sim::Simulator s;
  sim::Module m(s, "pe");
  KeyedStore<int64_t> store(m, "buffer", 8, 2);
  store.put(1, 10);
  store.put(2, 20);
  store.put(2, 21);  // overwrite: still two entries
  try {
    store.put(3, 30);
    FAIL() << "no error";
  } catch (const CapacityError& e) {
    EXPECT_EQ(e.memory(), "pe.buffer");
    EXPECT_EQ(e.capacity(), 2u);
  }
  int64_t v = 0;
  EXPECT_TRUE(store.take(1, v));
  store.put(3, 30);  // room again
  const sim::Stats st = s.stats();
  EXPECT_EQ(st.get("pe.buffer.capacity_entries"), 2u);
  EXPECT_EQ(st.get("pe.buffer.peak_entries"), 2u);
  EXPECT_EQ(st.get("pe.buffer.capacity_bytes"), 16u);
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
