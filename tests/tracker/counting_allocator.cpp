#include "counting_allocator.h"

#include <cstddef>
#include <cstdlib>
#include <new>

namespace {
// Static TLS of a trivial type: reading it never allocates (no recursion into malloc).
thread_local long t_allocations = 0;
}  // namespace

long facet::test::allocation_count() { return t_allocations; }

#if defined(__SANITIZE_ADDRESS__)
void* operator new(std::size_t n) {
  ++t_allocations;
  if (void* p = std::malloc(n ? n : 1)) return p;
  throw std::bad_alloc();
}
void* operator new[](std::size_t n) { return operator new(n); }
void operator delete(void* p) noexcept { std::free(p); }
void operator delete[](void* p) noexcept { std::free(p); }
void operator delete(void* p, std::size_t) noexcept { std::free(p); }
void operator delete[](void* p, std::size_t) noexcept { std::free(p); }
#else
extern "C" {
void* __libc_malloc(std::size_t);
void* __libc_calloc(std::size_t, std::size_t);
void* __libc_realloc(void*, std::size_t);

void* malloc(std::size_t n) noexcept {
  ++t_allocations;
  return __libc_malloc(n);
}
void* calloc(std::size_t n, std::size_t size) noexcept {
  ++t_allocations;
  return __libc_calloc(n, size);
}
void* realloc(void* p, std::size_t n) noexcept {
  ++t_allocations;
  return __libc_realloc(p, n);
}
}
#endif
