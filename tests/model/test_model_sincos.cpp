// The branch-free sincos of the facade against the C library.
#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "lwrctl/model/sincos.hpp"

namespace lwrctl::test {
namespace {

TEST(ModelSincos, MatchesLibmToTwoUlpOfOne) {
  std::mt19937_64 rng(4242);
  // 2^-51: two units in the last place of 1.0, the largest |sin|, |cos|.
  const double bound = std::ldexp(1.0, -51);
  for (double range : {1.0, 3.5, 100.0, 1e6}) {
    std::uniform_real_distribution<double> u(-range, range);
    double es = 0.0, ec = 0.0;
    for (int i = 0; i < 200000; ++i) {
      const double x = u(rng);
      const model::SinCos sc = model::sincos(x);
      es = std::max(es, std::fabs(sc.s - std::sin(x)));
      ec = std::max(ec, std::fabs(sc.c - std::cos(x)));
    }
    EXPECT_LE(es, bound) << "range " << range;
    EXPECT_LE(ec, bound) << "range " << range;
  }
}

TEST(ModelSincos, QuadrantBoundariesAndExactValues) {
  const double pi = 3.141592653589793;
  EXPECT_EQ(model::sincos(0.0).s, 0.0);
  EXPECT_EQ(model::sincos(0.0).c, 1.0);
  for (double x : {pi / 4, 3 * pi / 4, -pi / 4, -3 * pi / 4, pi / 2, -pi / 2, pi, -pi, 5 * pi / 4, 2.9670597283903604}) {
    const model::SinCos sc = model::sincos(x);
    EXPECT_NEAR(sc.s, std::sin(x), 2e-16) << x;
    EXPECT_NEAR(sc.c, std::cos(x), 2e-16) << x;
  }
}

}  // namespace
}  // namespace lwrctl::test
