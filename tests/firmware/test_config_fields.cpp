// firmware/config_fields.hpp lists every leaf field of a Config: checked against the
// number of members of each struct (an aggregate's member count, found by trying brace
// initializers), so that a field added to a struct and not to the list fails here.
#include <gtest/gtest.h>

#include <cstring>
#include <map>
#include <string>

#include "lwrctl/firmware/config_fields.hpp"
#include "lwrctl/firmware/controller.hpp"
#include "lwrctl/firmware/paper_cases.hpp"

namespace fw = lwrctl::firmware;

namespace {

// Converts to any member type (only in unevaluated brace initializers).
struct AnyMember {
  template <class T>
  operator T() const;  // NOLINT(google-explicit-constructor): the point of it
};

// The number of members of aggregate T: the most AnyMember initializers T{...} accepts.
template <class T, class... A>
constexpr std::size_t member_count() {
  if constexpr (requires { T{A{}..., AnyMember{}}; }) {
    return member_count<T, A..., AnyMember>();
  } else {
    return sizeof...(A);
  }
}

template <class Stack>
std::map<std::string, std::size_t> leaves_per_part() {
  std::map<std::string, std::size_t> n;
  fw::Config<Stack> c = fw::default_config<Stack>();
  fw::visit_config_fields(c, c,
                          [&](const char* section, int task, const char* key, auto&, const auto&) {
                            if (task == 0) {
                              ++n[std::strncmp(key, "gains.", 6) == 0 ? "gains" : "target"];
                            } else if (task < 0) {
                              ++n[section];
                            }
                          });
  return n;
}

template <class Stack>
void expect_every_member_listed() {
  const auto n = leaves_per_part<Stack>();
  EXPECT_EQ(n.at("gains"), member_count<fw::TaskGains>());
  EXPECT_EQ(n.at("target"), member_count<fw::TaskTarget>());
  EXPECT_EQ(n.at("null_space"), member_count<fw::NullSpaceConfig>());
  EXPECT_EQ(n.at("observer"), member_count<fw::ObserverConfig>());
  EXPECT_EQ(n.at("basis"), member_count<fw::BasisConfig<Stack::kMainLevels>>());
  EXPECT_EQ(n.at("dls"), member_count<fw::DlsConfig>());
  EXPECT_EQ(n.at("fallback"), member_count<fw::FallbackConfig>());
  EXPECT_EQ(n.at("safety"), member_count<fw::SafetyConfig>());
  EXPECT_EQ(n.at("collision"), member_count<fw::CollisionConfig>());
  EXPECT_EQ(n.at("sensing"), member_count<fw::SensorModel>());
  EXPECT_EQ(n.at("loop"), member_count<fw::LoopDesign>());
  // Config itself: the ten parts above (tasks, null_space, ..., loop) and the top-level
  // fields.
  EXPECT_EQ(n.at("") + 10, member_count<fw::Config<Stack>>());
}

}  // namespace

TEST(ConfigFields, EveryMemberOfEveryPartIsListed) {
  // The counter itself counts (a struct whose count is known).
  struct Three {
    int a;
    double b = 1;
    fw::Vec7 c = fw::Vec7::Zero();
  };
  static_assert(member_count<Three>() == 3);
  static_assert(member_count<fw::DlsConfig>() == 2);
  expect_every_member_listed<fw::CaseI>();
  expect_every_member_listed<fw::CaseII>();
  expect_every_member_listed<fw::CaseIII>();
}

// Each path names its own field: a change through the visitor lands in that field only.
TEST(ConfigFields, NamesAreDistinctAndReachTheirField) {
  fw::Config<fw::CaseI> c = fw::default_config<fw::CaseI>();
  std::map<std::string, int> seen;
  fw::visit_config_fields(c, c,
                          [&](const char* section, int task, const char* key, auto&, const auto&) {
                            ++seen[std::string(section) + "/" + std::to_string(task) + "/" + key];
                          });
  for (const auto& [name, count] : seen) EXPECT_EQ(count, 1) << name;
  fw::Config<fw::CaseI> d = c;
  fw::visit_config_fields(
      d, c, [&](const char* section, int, const char* key, auto& field, const auto& original) {
        using T = std::decay_t<decltype(field)>;
        if constexpr (std::is_same_v<T, double>) {
          if (std::strcmp(section, "sensing") == 0 && std::strcmp(key, "bias_time") == 0)
            field = original + 1.0;
        }
      });
  EXPECT_EQ(d.sensing.bias_time, c.sensing.bias_time + 1.0);
  EXPECT_EQ(d.sensing.force_bias_limit, c.sensing.force_bias_limit);
  EXPECT_EQ(d.safety.brake_time, c.safety.brake_time);
}
