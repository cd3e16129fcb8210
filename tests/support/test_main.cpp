// main() of the test executables with typed suites (target lwrctl_test_main, in place of
// GTest::gtest_main). Runs the tests as gtest_main does; only --gtest_list_tests, the
// listing gtest_discover_tests reads to name the ctest tests, leaves out the
// "# TypeParam = <type>" comment of typed suites. With it, CMake would name every test
// Suite.Test<type> with the type spelled out (TaskStack<Level<...>, ...>, ~250
// characters) and ignore the names of stack_names.hpp; without it the ctest names are
// GoogleTest's own: Safety/CaseIII.StepIsHeapFree. With a test filter or an output
// file GoogleTest lists itself: newer CMake versions list through --gtest_output=json,
// where gtest_discover_tests(... NO_PRETTY_TYPES) names Safety.StepIsHeapFree<CaseIII>.
#include <gtest/gtest.h>

#include <cstdio>
#include <string>

namespace {

// GoogleTest's rendering of a parameter in the listing: one line, at most 250 characters.
void print_on_one_line(const char* s) {
  constexpr int kMaxLength = 250;
  for (int n = 0; *s != '\0'; ++s) {
    if (n >= kMaxLength) {
      std::printf("...");
      break;
    }
    if (*s == '\n') {
      std::printf("\\n");
      n += 2;
    } else {
      std::printf("%c", *s);
      ++n;
    }
  }
}

// The --gtest_list_tests format, without the type parameters.
void list_tests() {
  const ::testing::UnitTest& unit = *::testing::UnitTest::GetInstance();
  for (int i = 0; i < unit.total_test_suite_count(); ++i) {
    const ::testing::TestSuite& suite = *unit.GetTestSuite(i);
    std::printf("%s.\n", suite.name());
    for (int j = 0; j < suite.total_test_count(); ++j) {
      const ::testing::TestInfo& test = *suite.GetTestInfo(j);
      std::printf("  %s", test.name());
      if (test.value_param() != nullptr) {
        std::printf("  # GetParam() = ");
        print_on_one_line(test.value_param());
      }
      std::printf("\n");
    }
  }
  std::fflush(stdout);
}

}  // namespace

int main(int argc, char** argv) {
  ::testing::InitGoogleTest(&argc, argv);
  if (GTEST_FLAG_GET(list_tests) && GTEST_FLAG_GET(filter) == "*" &&
      GTEST_FLAG_GET(output).empty()) {
    list_tests();
    return 0;
  }
  return RUN_ALL_TESTS();
}
