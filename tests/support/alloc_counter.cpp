// The process-wide allocation counter of alloc_counter.hpp: glibc malloc interposition,
// or AddressSanitizer's malloc/free hooks when the sanitizer owns the allocator.
#include "alloc_counter.hpp"

#include <atomic>
#include <cerrno>
#include <cstddef>
#include <cstdlib>
#include <new>

#if defined(__SANITIZE_ADDRESS__)
#define LWRCTL_ALLOC_COUNTER_ASAN 1
#elif defined(__has_feature)
#if __has_feature(address_sanitizer)
#define LWRCTL_ALLOC_COUNTER_ASAN 1
#endif
#endif

namespace {

constinit std::atomic<std::size_t> g_allocations{0};
constinit std::atomic<std::size_t> g_deallocations{0};

inline void count_allocation() noexcept { g_allocations.fetch_add(1, std::memory_order_relaxed); }
inline void count_release(const volatile void* p) noexcept {
  if (p != nullptr) g_deallocations.fetch_add(1, std::memory_order_relaxed);
}

}  // namespace

namespace lwrctl::test {
std::size_t allocation_count() noexcept { return g_allocations.load(std::memory_order_relaxed); }
std::size_t deallocation_count() noexcept {
  return g_deallocations.load(std::memory_order_relaxed);
}
}  // namespace lwrctl::test

#if defined(LWRCTL_ALLOC_COUNTER_ASAN)
// ---------------------------------------------------------------- AddressSanitizer
// The sanitizer intercepts malloc & co. and replaces operator new itself; interposing
// them here would bypass its checks. Its allocator calls these hooks for every
// allocation and release (malloc, calloc, realloc, memalign, new, ...).
#if __has_include(<sanitizer/allocator_interface.h>)
#include <sanitizer/allocator_interface.h>
#else  // GCC installs the runtime (libasan) but not this header
extern "C" int __sanitizer_install_malloc_and_free_hooks(void (*malloc_hook)(const volatile void*,
                                                                             std::size_t),
                                                         void (*free_hook)(const volatile void*));
#endif

namespace {
void on_malloc(const volatile void*, std::size_t) { count_allocation(); }
void on_free(const volatile void* p) { count_release(p); }
// Installed during static initialization, before any test runs.
const int g_hooks = __sanitizer_install_malloc_and_free_hooks(on_malloc, on_free);
}  // namespace

const char* lwrctl::test::allocation_counter_mechanism() noexcept {
  return g_hooks > 0 ? "sanitizer malloc hooks" : "sanitizer malloc hooks (NOT installed)";
}

#elif defined(__GLIBC__)
// ---------------------------------------------------------------- glibc interposition
// glibc supports replacing its allocator by symbol interposition (the definitions in the
// executable win over libc's, for libc's own callers too); the originals stay reachable
// as __libc_*. Every replacement counts once and forwards to glibc's allocator, so
// memory may be released by any of them.
#include <malloc.h>

extern "C" {
void* __libc_malloc(std::size_t size) noexcept;
void* __libc_calloc(std::size_t n, std::size_t size) noexcept;
void* __libc_realloc(void* p, std::size_t size) noexcept;
void __libc_free(void* p) noexcept;
void* __libc_memalign(std::size_t alignment, std::size_t size) noexcept;
void* __libc_valloc(std::size_t size) noexcept;
void* __libc_pvalloc(std::size_t size) noexcept;

void* malloc(std::size_t size) noexcept {
  count_allocation();
  return __libc_malloc(size);
}
void* calloc(std::size_t n, std::size_t size) noexcept {
  count_allocation();
  return __libc_calloc(n, size);
}
void* realloc(void* p, std::size_t size) noexcept {
  count_allocation();
  return __libc_realloc(p, size);
}
// glibc's own reallocarray calls its internal realloc, not the interposed one.
void* reallocarray(void* p, std::size_t n, std::size_t size) noexcept {
  std::size_t bytes = 0;
  if (__builtin_mul_overflow(n, size, &bytes)) {
    errno = ENOMEM;
    return nullptr;
  }
  return realloc(p, bytes);
}
void free(void* p) noexcept {
  count_release(p);
  __libc_free(p);
}
void* aligned_alloc(std::size_t alignment, std::size_t size) noexcept {
  count_allocation();
  return __libc_memalign(alignment, size);
}
void* memalign(std::size_t alignment, std::size_t size) noexcept {
  count_allocation();
  return __libc_memalign(alignment, size);
}
int posix_memalign(void** out, std::size_t alignment, std::size_t size) noexcept {
  if (alignment % sizeof(void*) != 0 || (alignment & (alignment - 1)) != 0 || alignment == 0)
    return EINVAL;
  count_allocation();
  void* p = __libc_memalign(alignment, size);
  if (p == nullptr) return ENOMEM;
  *out = p;
  return 0;
}
void* valloc(std::size_t size) noexcept {
  count_allocation();
  return __libc_valloc(size);
}
void* pvalloc(std::size_t size) noexcept {
  count_allocation();
  return __libc_pvalloc(size);
}
}  // extern "C"

namespace {
// operator new, counted here once (not again in malloc: it calls glibc directly).
void* counted_new(std::size_t size, std::size_t alignment) noexcept {
  count_allocation();
  if (size == 0) size = 1;
  return alignment > alignof(std::max_align_t) ? __libc_memalign(alignment, size)
                                               : __libc_malloc(size);
}
void* counted_new_or_throw(std::size_t size, std::size_t alignment) {
  void* p = counted_new(size, alignment);
  if (p == nullptr) throw std::bad_alloc();
  return p;
}
void counted_delete(void* p) noexcept {
  count_release(p);
  __libc_free(p);
}
constexpr std::size_t kDefault = alignof(std::max_align_t);
std::size_t al(std::align_val_t a) { return static_cast<std::size_t>(a); }
}  // namespace

void* operator new(std::size_t n) { return counted_new_or_throw(n, kDefault); }
void* operator new[](std::size_t n) { return counted_new_or_throw(n, kDefault); }
void* operator new(std::size_t n, std::align_val_t a) { return counted_new_or_throw(n, al(a)); }
void* operator new[](std::size_t n, std::align_val_t a) { return counted_new_or_throw(n, al(a)); }
void* operator new(std::size_t n, const std::nothrow_t&) noexcept {
  return counted_new(n, kDefault);
}
void* operator new[](std::size_t n, const std::nothrow_t&) noexcept {
  return counted_new(n, kDefault);
}
void* operator new(std::size_t n, std::align_val_t a, const std::nothrow_t&) noexcept {
  return counted_new(n, al(a));
}
void* operator new[](std::size_t n, std::align_val_t a, const std::nothrow_t&) noexcept {
  return counted_new(n, al(a));
}
void operator delete(void* p) noexcept { counted_delete(p); }
void operator delete[](void* p) noexcept { counted_delete(p); }
void operator delete(void* p, std::size_t) noexcept { counted_delete(p); }
void operator delete[](void* p, std::size_t) noexcept { counted_delete(p); }
void operator delete(void* p, std::align_val_t) noexcept { counted_delete(p); }
void operator delete[](void* p, std::align_val_t) noexcept { counted_delete(p); }
void operator delete(void* p, std::size_t, std::align_val_t) noexcept { counted_delete(p); }
void operator delete[](void* p, std::size_t, std::align_val_t) noexcept { counted_delete(p); }
void operator delete(void* p, const std::nothrow_t&) noexcept { counted_delete(p); }
void operator delete[](void* p, const std::nothrow_t&) noexcept { counted_delete(p); }
void operator delete(void* p, std::align_val_t, const std::nothrow_t&) noexcept {
  counted_delete(p);
}
void operator delete[](void* p, std::align_val_t, const std::nothrow_t&) noexcept {
  counted_delete(p);
}

const char* lwrctl::test::allocation_counter_mechanism() noexcept {
  return "glibc malloc interposition";
}

#else
#error "alloc_counter.cpp: needs glibc (malloc interposition) or AddressSanitizer (malloc hooks)"
#endif
