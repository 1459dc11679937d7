// Internal to the index library: region ids by active set, for the lookups
// a load makes (the neighbour search, the walk's boundary facets).
//
// A set's key is the XOR of one fixed random word per constraint row
// (Zobrist hashing), so the key of a set one move away (a row added or
// dropped, or one swapped for another) is two XORs of the set's own key:
// the neighbour search makes about 75 such lookups a region, and keyed by
// the set itself (a 512-bit set hashed whole) they were a tenth of a load's
// CPU. A key only names candidates; the caller's test of the set itself
// decides, so a collision of keys costs a comparison, never an answer.
#pragma once

#include <bit>
#include <cstdint>
#include <span>
#include <vector>

#include "flatmpc/index/move_rule.hpp"
#include "splitmix64.hpp"

namespace flatmpc::index::internal {

class ActiveSetTable {
 public:
  // rows: the constraint rows a set may hold; capacity: the sets to come.
  ActiveSetTable(int rows, std::size_t capacity)
      : words_(static_cast<std::size_t>(rows)),
        slots_(std::bit_ceil(2 * capacity + 2), Slot{0, -1}),
        mask_(slots_.size() - 1) {
    SplitMix64 random(0x9e3779b97f4a7c15ull);  // fixed: loads are reproducible
    for (std::uint64_t& w : words_) w = random.next();
  }

  // The key of a set of rows, each in [0, rows).
  std::uint64_t key(std::span<const int> set) const {
    std::uint64_t k = 0;
    for (int j : set) k ^= words_[static_cast<std::size_t>(j)];
    return k;
  }
  // The key of a set with row j added or dropped.
  std::uint64_t flip(std::uint64_t key, int j) const {
    return key ^ words_[static_cast<std::size_t>(j)];
  }

  // Adds id under key, unless an entry under that key already passes
  // same(entry's id): then that id is returned and nothing is added.
  template <class Same>
  int insert(std::uint64_t key, int id, Same&& same) {
    std::size_t at = key & mask_;
    for (; slots_[at].id >= 0; at = (at + 1) & mask_) {
      if (slots_[at].key == key && same(slots_[at].id)) return slots_[at].id;
    }
    slots_[at] = {key, id};
    return -1;
  }
  // The first id under key that passes is(id), or -1.
  template <class Is>
  int find(std::uint64_t key, Is&& is) const {
    for (std::size_t at = key & mask_; slots_[at].id >= 0; at = (at + 1) & mask_) {
      if (slots_[at].key == key && is(slots_[at].id)) return slots_[at].id;
    }
    return -1;
  }

 private:
  struct Slot {
    std::uint64_t key;
    int id;  // -1: empty
  };
  std::vector<std::uint64_t> words_;
  std::vector<Slot> slots_;  // open addressing, at most half full
  std::size_t mask_;
};

// Whether the sorted set equals the sorted base with row j toggled (added
// when absent, dropped when present) and row drop (>= 0, in base) dropped.
inline bool is_moved_set(std::span<const int> set, std::span<const int> base, int j,
                         int drop = -1) {
  std::size_t k = 0;
  return visit_moved_set(base, j, drop, [&](int v) { return k < set.size() && set[k++] == v; }) &&
         k == set.size();
}

}  // namespace flatmpc::index::internal
