// The load's table of regions by active set (index/active_set_table.hpp),
// held to a std::map of the sets themselves: every set one move away (a row
// toggled, or a row added and another dropped) is found by its key exactly
// when the map holds it, and is_moved_set agrees with the set built
// explicitly.
#include <gtest/gtest.h>

#include <algorithm>
#include <map>
#include <random>
#include <vector>

#include "active_set_table.hpp"
#include "flatmpc/index/move_rule.hpp"

namespace flatmpc::index::internal {
namespace {

std::vector<int> moved(std::vector<int> base, int j, int drop) {
  const auto at = std::find(base.begin(), base.end(), j);
  if (at != base.end()) {
    base.erase(at);
  } else {
    base.insert(std::upper_bound(base.begin(), base.end(), j), j);
  }
  if (drop >= 0) base.erase(std::find(base.begin(), base.end(), drop));
  return base;
}

std::vector<int> random_set(std::mt19937& rng, int rows, int size) {
  std::vector<int> all(rows);
  for (int j = 0; j < rows; ++j) all[j] = j;
  std::shuffle(all.begin(), all.end(), rng);
  std::vector<int> set(all.begin(), all.begin() + size);
  std::sort(set.begin(), set.end());
  return set;
}

TEST(ActiveSetTable, FindsTheSetsOneMoveAwayExactlyWhenTheyExist) {
  constexpr int kRows = 24;  // small, so that many moved sets exist
  std::mt19937 rng(7);
  std::map<std::vector<int>, int> reference;
  std::vector<std::vector<int>> sets;
  while (sets.size() < 3000) {
    std::vector<int> s = random_set(rng, kRows, static_cast<int>(rng() % 5));
    if (reference.emplace(s, static_cast<int>(sets.size())).second) sets.push_back(s);
  }
  ActiveSetTable table(kRows, sets.size());
  std::vector<std::uint64_t> keys;
  for (int id = 0; id < static_cast<int>(sets.size()); ++id) {
    keys.push_back(table.key(sets[id]));
    EXPECT_EQ(table.insert(keys[id], id, [&](int other) { return sets[other] == sets[id]; }), -1);
  }
  // A second insert of a set already there names the first.
  EXPECT_EQ(table.insert(keys[5], 99999, [&](int other) { return sets[other] == sets[5]; }), 5);

  int found = 0, checked = 0;
  for (int id = 0; id < static_cast<int>(sets.size()); ++id) {
    const std::vector<int>& base = sets[id];
    for (int j = 0; j < kRows; ++j) {
      const bool added = !std::binary_search(base.begin(), base.end(), j);
      std::vector<int> drops{-1};
      if (added) drops.insert(drops.end(), base.begin(), base.end());
      // The move rule names exactly these, in this order.
      std::vector<int> named;
      flatmpc::index::for_each_moved_set(base, j, [&](int drop) {
        named.push_back(drop);
        return false;
      });
      ASSERT_EQ(named, drops);
      for (int drop : drops) {
        const std::vector<int> want = moved(base, j, drop);
        ASSERT_EQ(flatmpc::index::moved_set(base, j, drop), want);
        std::uint64_t key = table.flip(keys[id], j);
        if (drop >= 0) key = table.flip(key, drop);
        ASSERT_EQ(key, table.key(want));
        const int got =
            table.find(key, [&](int other) { return is_moved_set(sets[other], base, j, drop); });
        const auto ref = reference.find(want);
        ASSERT_EQ(got, ref == reference.end() ? -1 : ref->second) << "set " << id << " row " << j;
        found += got >= 0;
        ++checked;
        // is_moved_set against the set built explicitly, on a hit and on
        // the base itself (never moved).
        for (int other : {got, id}) {
          if (other < 0) continue;
          EXPECT_EQ(is_moved_set(sets[other], base, j, drop), sets[other] == want);
        }
      }
    }
  }
  EXPECT_GT(found, 1000);  // the sample has many neighbours, not only misses
  EXPECT_GT(checked, found);
  // A key whose candidates all fail the test names nothing.
  EXPECT_EQ(table.find(keys[0], [](int) { return false; }), -1);
}

TEST(ActiveSetTable, MovedSetEdgeCases) {
  const std::vector<int> base{2, 5, 9};
  EXPECT_TRUE(is_moved_set(std::vector<int>{0, 2, 5, 9}, base, 0));    // added first
  EXPECT_TRUE(is_moved_set(std::vector<int>{2, 5, 9, 11}, base, 11));  // added last
  EXPECT_TRUE(is_moved_set(std::vector<int>{2, 9}, base, 5));          // dropped
  EXPECT_TRUE(is_moved_set(std::vector<int>{2, 7, 9}, base, 7, 5));    // swapped
  EXPECT_FALSE(is_moved_set(std::vector<int>{2, 5, 7, 9}, base, 7, 5));
  EXPECT_FALSE(is_moved_set(std::vector<int>{2, 5, 9}, base, 7));
  EXPECT_FALSE(is_moved_set(std::vector<int>{2, 5, 7, 9, 10}, base, 7));
  EXPECT_TRUE(is_moved_set(std::vector<int>{4}, std::vector<int>{}, 4));
  EXPECT_TRUE(is_moved_set(std::vector<int>{}, std::vector<int>{4}, 4));
}

}  // namespace
}  // namespace flatmpc::index::internal
