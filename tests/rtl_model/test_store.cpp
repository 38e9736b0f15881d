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

}  // namespace
}  // namespace ercube::rtl
