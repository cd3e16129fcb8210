#pragma once
// Counts every heap allocation of this process, whatever asks for it: link
// lwrctl_test_alloc into a test executable, then
//
//   lwrctl::test::AllocationScope scope;   // starts counting
//   ... code under test ...
//   EXPECT_EQ(scope.allocations(), 0u);
//
// Counted entry points (all threads, every translation unit and library of the process,
// also code compiled without any test macro, e.g. the shipped lwrctl_firmware):
//  - glibc (the default): this library defines malloc, calloc, realloc, reallocarray,
//    free, aligned_alloc, posix_memalign, memalign, valloc and pvalloc (forwarding to
//    glibc's __libc_malloc, __libc_calloc, __libc_realloc, __libc_free, __libc_memalign,
//    __libc_valloc, __libc_pvalloc) and every form of the global operator new/delete
//    (forwarding to the same, counted once). glibc's own internal allocations (strdup,
//    ...) go through the interposed malloc too.
//  - AddressSanitizer (host-asan preset): the sanitizer owns malloc and operator new;
//    the counter is a pair of __sanitizer_install_malloc_and_free_hooks hooks, which see
//    every allocation of the sanitizer's allocator.
// Eigen's heap goes through std::malloc / std::aligned_alloc, so it is counted wherever
// it is compiled. EIGEN_RUNTIME_NO_MALLOC (Eigen's own assertion) sees only Eigen's
// allocator, and only in the translation units compiled with it; the counter sees all
// of the above. tests/firmware/test_alloc_counter.cpp proves that it does.
#include <cstddef>

namespace lwrctl::test {

// Allocating calls (malloc, calloc, realloc, ..., operator new in all forms) since
// process start.
std::size_t allocation_count() noexcept;
// Releases of a non-null pointer (free, operator delete) since process start.
std::size_t deallocation_count() noexcept;
// Which mechanism counts: "glibc malloc interposition" or "sanitizer malloc hooks".
const char* allocation_counter_mechanism() noexcept;

class AllocationScope {
 public:
  AllocationScope() noexcept : start_(allocation_count()), start_free_(deallocation_count()) {}
  [[nodiscard]] std::size_t allocations() const noexcept { return allocation_count() - start_; }
  [[nodiscard]] std::size_t deallocations() const noexcept {
    return deallocation_count() - start_free_;
  }

 private:
  std::size_t start_;
  std::size_t start_free_;
};

}  // namespace lwrctl::test
