// Work split over plain threads that block (join) rather than spin: on a machine shared with
// other processes, OpenMP's spinning barriers cost more CPU time than the second thread saves.
#pragma once

#include <algorithm>
#include <atomic>
#include <cstddef>
#include <thread>
#include <vector>

namespace dynbench::dufomap {

// Calls work(thread, begin, end) on chunks of [0, count) of `chunk` items, handed out in order
// to `threads` threads (the calling thread is thread 0). Which thread gets which chunk depends on
// timing, so `work` must build something that does not depend on it (here: unions of sets).
template <class Work>
void parallel_chunks(int threads, std::size_t count, std::size_t chunk, Work&& work) {
  chunk = std::max<std::size_t>(chunk, 1);
  const std::size_t chunks = (count + chunk - 1) / chunk;
  const int used = static_cast<int>(std::min<std::size_t>(static_cast<std::size_t>(std::max(threads, 1)), chunks));
  std::atomic<std::size_t> next{0};
  const auto run = [&](int thread) {
    for (std::size_t c = next.fetch_add(1); c < chunks; c = next.fetch_add(1)) {
      work(thread, c * chunk, std::min(count, (c + 1) * chunk));
    }
  };
  if (used <= 1) {
    run(0);
    return;
  }
  std::vector<std::thread> helpers;
  helpers.reserve(static_cast<std::size_t>(used - 1));
  for (int t = 1; t < used; ++t) helpers.emplace_back(run, t);
  run(0);
  for (std::thread& h : helpers) h.join();
}

}  // namespace dynbench::dufomap
