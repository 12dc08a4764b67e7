// Counts heap allocations while g_counting is set, to show that a per-step path does not
// allocate: every heap allocation goes through malloc (operator new and Eigen's aligned_malloc
// both call it), so interposing it counts them all. Include it in one file per test program:
// it defines malloc.
#pragma once

#include <atomic>
#include <cstddef>

namespace {
std::atomic<bool> g_counting{false};
std::atomic<long> g_allocations{0};
// Counts this thread's allocations only: a middleware's own threads allocate at any time.
thread_local bool t_counting = false;
}  // namespace
extern "C" void* __libc_malloc(std::size_t size);
extern "C" void* malloc(std::size_t size) {
  if (t_counting || g_counting.load(std::memory_order_relaxed)) g_allocations.fetch_add(1, std::memory_order_relaxed);
  return __libc_malloc(size);
}
