// The zero-heap proof of test_safety.cpp could fail: the counter of lwrctl_test_alloc
// sees a plain std::malloc, each of the other C allocation functions, glibc's internal
// allocations, every operator new and Eigen's dynamic allocations (std::malloc inside
// Eigen, invisible to operator new). Compiled like test_safety.cpp (EIGEN_RUNTIME_NO_MALLOC,
// assertions on), in the same executable.
#include <gtest/gtest.h>
#include <malloc.h>

#include <Eigen/Core>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <memory>
#include <new>
#include <vector>

#include "alloc_counter.hpp"

namespace lwrctl::test {
namespace {

// Stores the compiler cannot drop: allocations whose result ends here really happen.
void* volatile g_sink = nullptr;
volatile double g_value = 0.0;

TEST(AllocationCounter, SeesPlainMalloc) {
  std::printf("counter: %s\n", allocation_counter_mechanism());
  AllocationScope scope;
  g_sink = std::malloc(64);
  EXPECT_EQ(scope.allocations(), 1u);
  std::free(g_sink);
  EXPECT_EQ(scope.deallocations(), 1u);
}

TEST(AllocationCounter, SeesEveryCAllocationFunction) {
  struct Call {
    const char* what;
    void* (*allocate)();
  };
  const Call calls[] = {
      {"malloc", [] { return std::malloc(24); }},
      {"calloc", [] { return std::calloc(3, 8); }},
      {"realloc(nullptr, n)", [] { return std::realloc(nullptr, 40); }},
      {"aligned_alloc", [] { return std::aligned_alloc(64, 128); }},
      {"memalign", [] { return memalign(64, 100); }},
      {"posix_memalign",
       []() -> void* {
         void* p = nullptr;
         return posix_memalign(&p, 64, 100) == 0 ? p : nullptr;
       }},
      {"strdup (inside glibc)", []() -> void* { return strdup("lwrctl"); }},
  };
  for (const Call& c : calls) {
    AllocationScope scope;
    g_sink = c.allocate();
    ASSERT_NE(g_sink, nullptr) << c.what;
    EXPECT_EQ(scope.allocations(), 1u) << c.what;
    std::free(g_sink);
    EXPECT_EQ(scope.deallocations(), 1u) << c.what;
  }
  // Growing a block is an allocation too.
  void* p = std::malloc(16);
  AllocationScope scope;
  g_sink = std::realloc(p, 1 << 16);
  EXPECT_EQ(scope.allocations(), 1u);
  std::free(g_sink);
}

TEST(AllocationCounter, SeesEveryOperatorNew) {
  {
    AllocationScope scope;
    auto* p = new double(1.0);
    g_sink = p;
    delete p;
    EXPECT_EQ(scope.allocations(), 1u);
    EXPECT_EQ(scope.deallocations(), 1u);
  }
  {
    AllocationScope scope;
    auto* p = new double[7];
    g_sink = p;
    delete[] p;
    EXPECT_EQ(scope.allocations(), 1u);
  }
  {
    struct alignas(128) Aligned {
      double x[4];
    };
    AllocationScope scope;
    auto* p = new Aligned{};
    g_sink = p;
    delete p;
    EXPECT_EQ(scope.allocations(), 1u);
  }
  {
    AllocationScope scope;
    auto* p = new (std::nothrow) int[3];
    g_sink = p;
    delete[] p;
    EXPECT_EQ(scope.allocations(), 1u);
  }
  {
    AllocationScope scope;
    std::vector<double> v(100, 1.0);
    g_sink = v.data();
    EXPECT_EQ(scope.allocations(), 1u);
  }
}

// Eigen allocates dynamic objects with std::malloc (Eigen::internal::aligned_malloc), not
// operator new: a counter of operator new alone would miss this.
TEST(AllocationCounter, SeesEigenDynamicAllocation) {
  volatile Eigen::Index n = 100;
  {
    AllocationScope scope;
    Eigen::VectorXd v = Eigen::VectorXd::Constant(n, 1.0);
    g_sink = v.data();
    g_value = v.sum();
    EXPECT_EQ(scope.allocations(), 1u);
  }
  {
    AllocationScope scope;
    const Eigen::MatrixXd A = Eigen::MatrixXd::Identity(n, n);
    const Eigen::MatrixXd B = A * A;  // A, B and the product's temporary
    g_value = B.trace();
    EXPECT_GE(scope.allocations(), 2u);
  }
  // The internal allocator itself, the one EIGEN_RUNTIME_NO_MALLOC guards.
  {
    AllocationScope scope;
    void* p = Eigen::internal::aligned_malloc(256);
    g_sink = p;
    Eigen::internal::aligned_free(p);
    EXPECT_EQ(scope.allocations(), 1u);
    EXPECT_EQ(scope.deallocations(), 1u);
  }
}

}  // namespace
}  // namespace lwrctl::test
