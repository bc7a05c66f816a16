#pragma once
// Linking counting_allocator.cpp into a test binary counts every heap allocation made by the
// calling thread: malloc, calloc and realloc are interposed (glibc's __libc_* do the work), so
// operator new, Eigen's aligned_malloc and third-party code are all counted. Under ASan, which
// owns malloc, only operator new is counted. A separate translation unit, so GCC does not see the
// malloc/free behind new/delete and warn about a mismatch.
namespace facet::test {
// Allocations made so far by the calling thread.
long allocation_count();
}  // namespace facet::test
