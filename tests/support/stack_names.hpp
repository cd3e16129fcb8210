#pragma once
// Names of the typed test suites' cases: the third argument of TYPED_TEST_SUITE,
//
//   TYPED_TEST_SUITE(Safety, lwrctl::test::PaperCases, lwrctl::test::StackNames);
//
// so the tests read Safety/CaseIII.StepIsHeapFree instead of Safety/2 with the whole
// TaskStack<...> template as the type parameter (and ctest -R CaseIII selects a case;
// test_main.cpp keeps the type out of the listing ctest reads).
#include <gtest/gtest.h>

#include <string>
#include <type_traits>

#include "lwrctl/firmware/paper_cases.hpp"

namespace lwrctl::test {

// The three paper cases (section 5), the type list of the typed suites.
using PaperCases = ::testing::Types<firmware::CaseI, firmware::CaseII, firmware::CaseIII>;

struct StackNames {
  template <class T>
  static std::string GetName(int index) {
    if constexpr (std::is_same_v<T, firmware::CaseI>) {
      return "CaseI";
    } else if constexpr (std::is_same_v<T, firmware::CaseII>) {
      return "CaseII";
    } else if constexpr (std::is_same_v<T, firmware::CaseIII>) {
      return "CaseIII";
    } else {
      return "Stack" + std::to_string(index);  // another stack: by its position in the list
    }
  }
};

}  // namespace lwrctl::test
