#pragma once
// Counts every call of the global operator new in this process. Link
// lwrctl_test_alloc into a test executable to replace operator new/delete, then:
//
//   lwrctl::test::AllocationScope scope;   // starts counting
//   ... code under test ...
//   EXPECT_EQ(scope.allocations(), 0u);
//
// Together with EIGEN_RUNTIME_NO_MALLOC (Eigen's own assertion on its allocator)
// this proves that a call performs no heap allocation.
#include <cstddef>

namespace lwrctl::test {

// Total number of operator new calls (all forms) since process start.
std::size_t allocation_count() noexcept;

class AllocationScope {
 public:
  AllocationScope() noexcept : start_(allocation_count()) {}
  [[nodiscard]] std::size_t allocations() const noexcept { return allocation_count() - start_; }

 private:
  std::size_t start_;
};

}  // namespace lwrctl::test
