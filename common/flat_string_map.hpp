#pragma once
// A hash map from strings the caller keeps alive (views) to small values, in
// one flat array probed linearly. The net reader's and the lane graph's id
// lookups use it: std::unordered_map's node per key, chained buckets and
// byte-wise hash were a tenth of converting a city net (tests/bench/BENCHMARKS.md).

#include <cstdint>
#include <cstring>
#include <string_view>
#include <utility>
#include <vector>

namespace intentloop {

template <class Value>
class FlatStringMap {
 public:
  /// Room for `count` keys without growing.
  void reserve(std::size_t count) {
    std::size_t capacity = 16;
    while (capacity < 2 * count) capacity *= 2;
    if (capacity > slots_.size()) rehash(capacity);
  }

  /// Maps `key` to `value` unless it is mapped already. The key's characters
  /// must outlive the map. Returns the mapped value and whether it was added.
  std::pair<Value*, bool> try_emplace(std::string_view key, Value value) {
    if (2 * (size_ + 1) > slots_.size()) rehash(slots_.empty() ? 16 : 2 * slots_.size());
    const std::uint64_t hash = hash_of(key);
    Slot* slot = &slots_[probe(key, hash)];
    if (slot->hash != 0) return {&slot->value, false};
    *slot = Slot{hash, key.data(), key.size(), std::move(value)};
    ++size_;
    return {&slot->value, true};
  }

  /// The value mapped to `key`, or nullptr.
  const Value* find(std::string_view key) const {
    if (slots_.empty()) return nullptr;
    const Slot* slot = &slots_[probe(key, hash_of(key))];
    return slot->hash != 0 ? &slot->value : nullptr;
  }

  std::size_t size() const { return size_; }

 private:
  struct Slot {
    std::uint64_t hash = 0;  // 0: empty (hash_of never returns 0)
    const char* data = nullptr;
    std::size_t size = 0;
    Value value{};
  };

  // Eight bytes a step, mixed by multiplication (as FxHash does); ids are
  // short, so the tail loop is most of it.
  static std::uint64_t hash_of(std::string_view key) {
    constexpr std::uint64_t kMul = 0x9E3779B97F4A7C15ull;
    std::uint64_t h = key.size() * kMul;
    std::size_t i = 0;
    for (; i + 8 <= key.size(); i += 8) {
      std::uint64_t word;
      std::memcpy(&word, key.data() + i, 8);
      h = (((h << 5) | (h >> 59)) ^ word) * kMul;
    }
    std::uint64_t tail = 0;
    for (std::size_t k = 0; i < key.size(); ++i, k += 8) tail |= std::uint64_t{static_cast<unsigned char>(key[i])} << k;
    h = (((h << 5) | (h >> 59)) ^ tail) * kMul;
    h ^= h >> 32;
    return h | 1;
  }

  // The index of the slot holding `key`, or of the empty one where it would go.
  std::size_t probe(std::string_view key, std::uint64_t hash) const {
    const std::size_t mask = slots_.size() - 1;
    for (std::size_t i = (hash >> 1) & mask;; i = (i + 1) & mask) {  // bit 0 is always set
      const Slot& slot = slots_[i];
      if (slot.hash == 0) return i;
      if (slot.hash == hash && slot.size == key.size() && (key.empty() || std::memcmp(slot.data, key.data(), key.size()) == 0)) {
        return i;
      }
    }
  }

  void rehash(std::size_t capacity) {
    std::vector<Slot> old = std::move(slots_);
    slots_.assign(capacity, Slot{});
    for (Slot& slot : old) {
      if (slot.hash != 0) slots_[probe({slot.data, slot.size}, slot.hash)] = std::move(slot);
    }
  }

  std::vector<Slot> slots_;
  std::size_t size_ = 0;
};

}  // namespace intentloop
