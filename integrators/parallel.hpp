#pragma once
/// @file parallel.hpp
/// Element loops of the coupled schemes across threads (internal). OpenMP
/// when the compiler provides it (CMake finds it; Debian's g++ ships
/// libgomp), serial otherwise. Each iteration writes only its own element's
/// slots and the caller sums them afterwards in element order, so results
/// are bitwise the same for every thread count.

#include <algorithm>

namespace liebeam::detail {

/// Below this many elements per thread the fork/join costs more than it saves.
inline constexpr int kElementsPerThread = 64;

/// Threads to use for `elements` elements when `requested` are allowed.
inline int element_threads(int requested, int elements) {
#ifdef _OPENMP
  return std::max(1, std::min(requested, elements / kElementsPerThread));
#else
  (void)requested;
  (void)elements;
  return 1;
#endif
}

/// f(i) for i = 0 … n−1 on `threads` threads (f must not throw).
template <typename F>
void parallel_for(int threads, int n, F&& f) {
#ifdef _OPENMP
  if (threads > 1) {
#pragma omp parallel for num_threads(threads) schedule(static)
    for (int i = 0; i < n; ++i) f(i);
    return;
  }
#else
  (void)threads;
#endif
  for (int i = 0; i < n; ++i) f(i);
}

}  // namespace liebeam::detail
