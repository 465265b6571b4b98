// What the kernels share: a parallel loop, buffers that start uninitialised, and a stable radix
// sort. Everything here gives the same result on any thread count.
#pragma once

#include <sys/mman.h>

#include <algorithm>
#include <array>
#include <atomic>
#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <memory>
#include <new>
#include <thread>
#include <type_traits>
#include <utility>
#include <vector>

namespace dynbench::kernels {

// Runs body(begin, end) over [0, n) in pieces on `threads` threads; pieces are handed out in
// order, and each index is processed by exactly one call.
template <class Body>
void parallel_for(std::size_t n, unsigned threads, Body body) {
  const std::size_t piece = std::size_t{1} << 16;
  if (threads <= 1 || n <= piece) {
    body(std::size_t{0}, n);
    return;
  }
  std::atomic<std::size_t> next{0};
  auto work = [&] {
    for (std::size_t begin = next.fetch_add(piece); begin < n; begin = next.fetch_add(piece)) {
      body(begin, std::min(n, begin + piece));
    }
  };
  std::vector<std::thread> pool;
  for (unsigned t = 1; t < threads; ++t) pool.emplace_back(work);
  work();
  for (auto& thread : pool) thread.join();
}

// A vector whose elements start uninitialised: the sorts write every element before reading it,
// and zeroing hundreds of megabytes first would cost as much as a sort pass. Large buffers are
// asked for in transparent huge pages: faulting in a gigabyte 4 KiB at a time costs more system
// time than the sorts themselves.
template <class T>
struct DefaultInitAllocator : std::allocator<T> {
  template <class U>
  struct rebind {
    using other = DefaultInitAllocator<U>;
  };
  DefaultInitAllocator() = default;
  template <class U>
  DefaultInitAllocator(const DefaultInitAllocator<U>&) noexcept {}

  static constexpr std::size_t kHugePage = std::size_t{2} << 20;

  T* allocate(std::size_t n) {
    const std::size_t bytes = n * sizeof(T);
    if (bytes < 4 * kHugePage) return std::allocator<T>::allocate(n);
    const std::size_t rounded = (bytes + kHugePage - 1) / kHugePage * kHugePage;
    void* memory = std::aligned_alloc(kHugePage, rounded);
    if (memory == nullptr) throw std::bad_alloc();
#ifdef MADV_HUGEPAGE
    madvise(memory, rounded, MADV_HUGEPAGE);  // advice only: without it the pages are just small
#endif
    return static_cast<T*>(memory);
  }
  void deallocate(T* p, std::size_t n) noexcept {
    if (n * sizeof(T) < 4 * kHugePage) {
      std::allocator<T>::deallocate(p, n);
    } else {
      std::free(p);
    }
  }
  template <class U>
  void construct(U* p) noexcept(std::is_nothrow_default_constructible_v<U>) {
    ::new (static_cast<void*>(p)) U;
  }
  template <class U, class... Args>
  void construct(U* p, Args&&... args) {
    ::new (static_cast<void*>(p)) U(std::forward<Args>(args)...);
  }
};
template <class T>
using Buffer = std::vector<T, DefaultInitAllocator<T>>;

// Stable LSD radix sort of records (each with a `key` member) by the low `bits` bits of the key,
// 11 bits a pass, on `threads` threads:
// each thread counts and scatters its own contiguous part of the input, parts in order, so the
// result is the same on any thread count.
template <class Record>
void radix_sort(Buffer<Record>& records, Buffer<Record>& scratch, int bits, unsigned threads) {
  const std::size_t n = records.size();
  scratch.resize(n);
  constexpr int kDigitBits = 11;
  constexpr std::size_t kBuckets = std::size_t{1} << kDigitBits;
  const unsigned parts = static_cast<unsigned>(std::max<std::size_t>(1, std::min<std::size_t>(threads, n >> 16)));
  std::vector<std::array<std::size_t, kBuckets>> offsets(parts);
  auto part_range = [&](unsigned part) {
    return std::make_pair(n * part / parts, n * (part + 1) / parts);
  };
  auto on_parts = [&](auto body) {
    std::vector<std::thread> pool;
    for (unsigned part = 1; part < parts; ++part) pool.emplace_back(body, part);
    body(0u);
    for (auto& thread : pool) thread.join();
  };
  for (int shift = 0; shift < bits; shift += kDigitBits) {
    on_parts([&](unsigned part) {
      auto& counts = offsets[part];
      counts.fill(0);
      const auto [begin, end] = part_range(part);
      for (std::size_t i = begin; i < end; ++i) ++counts[(records[i].key >> shift) & (kBuckets - 1)];
    });
    std::size_t total = 0;
    for (std::size_t bucket = 0; bucket < kBuckets; ++bucket) {
      for (unsigned part = 0; part < parts; ++part) {
        const std::size_t count = offsets[part][bucket];
        offsets[part][bucket] = total;
        total += count;
      }
    }
    on_parts([&](unsigned part) {
      auto& next = offsets[part];
      const auto [begin, end] = part_range(part);
      for (std::size_t i = begin; i < end; ++i) scratch[next[(records[i].key >> shift) & (kBuckets - 1)]++] = records[i];
    });
    records.swap(scratch);
  }
}

template <class Record>
void radix_sort(Buffer<Record>& records, int bits, unsigned threads) {
  Buffer<Record> scratch;
  radix_sort(records, scratch, bits, threads);
}

// floor(t) as an integer, for finite |t| < 2^62: std::floor is a library call on x86-64 without
// SSE4.1, and the kernels take several per point.
inline std::int64_t floor_to_int(double t) {
  const auto truncated = static_cast<std::int64_t>(t);
  return truncated - (t < static_cast<double>(truncated));
}

// The first position at or after `from` in the ascending keys[0, n) whose key is not below `target`:
// a galloping search, so a cursor that walks forward pays for the distance it moves, logarithmically.
template <class Key, class Target>
std::size_t advance_to(const Key* keys, std::size_t n, std::size_t from, Target target) {
  if (from >= n || !(keys[from] < target)) return from;
  std::size_t step = 1;
  std::size_t below = from;  // keys[below] < target
  while (below + step < n && keys[below + step] < target) {
    below += step;
    step *= 2;
  }
  const std::size_t limit = std::min(n, below + step + 1);
  return std::lower_bound(keys + below + 1, keys + limit, target) - keys;
}

}  // namespace dynbench::kernels
