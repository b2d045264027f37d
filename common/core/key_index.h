// A map from 64-bit keys to 32-bit indices for counting distinct values over
// millions of pixels: open addressing (linear probing, Fibonacci hashing,
// grown at half load).  It stays in cache for the tens of thousands of
// distinct keys of a real image, where std::unordered_map allocates a node
// per key (measured: building a fitted field's queries over a 1600 × 1200
// frame took 0.52 s with it) and a direct table of every key misses the
// cache (3–5× slower per pixel for packed 8-bit RGB).
#pragma once

#include <cstddef>
#include <cstdint>
#include <vector>

#include "common/core/errors.h"

namespace filmcolor {

class KeyIndexTable {
 public:
  static constexpr std::uint64_t kEmpty = ~std::uint64_t{0};  // the one key it cannot hold
  static constexpr std::uint32_t kUnset = ~std::uint32_t{0};  // a new key's value
  KeyIndexTable() { Resize(12); }
  // The value of `key`, kUnset when it was not there (the caller sets it).
  std::uint32_t& FindOrInsert(std::uint64_t key) {
    FILMCOLOR_CHECK(key != kEmpty);
    for (;;) {
      std::size_t slot = Hash(key);
      while (keys_[slot] != kEmpty && keys_[slot] != key) slot = (slot + 1) & mask_;
      if (keys_[slot] == key) return values_[slot];
      if (2 * (size_ + 1) > keys_.size()) {  // keep the load below one half
        Resize(bits_ + 1);
        continue;
      }
      keys_[slot] = key;
      ++size_;
      return values_[slot];
    }
  }
  std::size_t size() const { return size_; }

 private:
  std::size_t Hash(std::uint64_t key) const {
    return static_cast<std::size_t>((key * 0x9E3779B97F4A7C15ull) >> (64 - bits_));
  }
  void Resize(int bits) {
    std::vector<std::uint64_t> old_keys = std::move(keys_);
    std::vector<std::uint32_t> old_values = std::move(values_);
    bits_ = bits;
    keys_.assign(std::size_t{1} << bits, kEmpty);
    values_.assign(std::size_t{1} << bits, kUnset);
    mask_ = keys_.size() - 1;
    for (std::size_t i = 0; i < old_keys.size(); ++i) {
      if (old_keys[i] == kEmpty) continue;
      std::size_t slot = Hash(old_keys[i]);
      while (keys_[slot] != kEmpty) slot = (slot + 1) & mask_;
      keys_[slot] = old_keys[i];
      values_[slot] = old_values[i];
    }
  }
  int bits_ = 0;
  std::size_t mask_ = 0, size_ = 0;
  std::vector<std::uint64_t> keys_;
  std::vector<std::uint32_t> values_;
};

}  // namespace filmcolor
