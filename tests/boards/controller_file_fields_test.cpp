// The controller file has a key for every field of the firmware's Config that has a file
// form (firmware/config_fields.hpp), by its C++ name: each one, changed from the default,
// either reaches that field or is refused by configure() with that key named. The fields
// without a key are named here, so that a new field cannot go unreadable silently.
#include <gtest/gtest.h>

#include <cstring>
#include <set>
#include <string>

#include "controller_file.hpp"
#include "lwrctl/firmware/paper_cases.hpp"

namespace board = lwrctl::board;
namespace cfd = lwrctl::board::controller_file_detail;
namespace fw = lwrctl::firmware;
using nlohmann::json;

namespace {

// A value different from v (where the type has one) and its file form.
template <class T>
std::pair<T, json> changed(const T& v) {
  if constexpr (std::is_same_v<T, bool>) {
    return {!v, json(!v)};
  } else if constexpr (std::is_same_v<T, double>) {
    const double w = v * 1.1 + 0.01;
    return {w, json(w)};
  } else if constexpr (std::is_same_v<T, int>) {
    return {v + 1, json(v + 1)};
  } else if constexpr (std::is_same_v<T, fw::Vec7>) {
    const fw::Vec7 w = (v.array() * 1.1 + 0.01).matrix();
    json a = json::array();
    for (int i = 0; i < 7; ++i) a.push_back(w[i]);
    return {w, a};
  } else if constexpr (std::is_enum_v<T>) {
    const auto& names = cfd::EnumNames<T>::kNames;
    const std::size_t i = (static_cast<std::size_t>(v) + 1) % names.size();
    return {static_cast<T>(i), json(names[i])};
  } else {  // basis.ott_columns: the same columns written out (another set is another basis)
    json a = json::array();
    for (auto x : v) a.push_back(static_cast<int>(x));
    return {v, a};
  }
}

template <class Stack>
void every_field_has_its_key(std::size_t& reached, std::size_t& refused) {
  using Cfg = fw::Config<Stack>;
  const Cfg def = fw::default_config<Stack>();
  Cfg walk = def;
  std::set<std::string> without_key;
  fw::visit_config_fields(
      walk, def, [&](const char* section, int task, const char* key, auto& field, const auto&) {
        using T = std::decay_t<decltype(field)>;
        if (task >= 0) return;  // tasks[]: their own keys (BoardConfig.ExampleControllerFileLoads)
        const std::string name = *section ? std::string(section) + "." + key : std::string(key);
        if constexpr (!cfd::kReadable<T>) {
          without_key.insert(name);
        } else {
          if (!*section && std::strcmp(key, "contact_force") != 0) {
            without_key.insert(name);
            return;
          }
          const auto [value, form] = changed(field);
          json j = {{"stack", "case1"}};
          if (*section) {
            j[section] = {{key, form}};
          } else {
            j[key] = form;
          }
          try {
            const board::ControllerFile<Stack> f = board::load_controller_file<Stack>("f.json", j);
            Cfg c = f.base();
            for (const auto& t : f.targets) t.second(c);
            // The read value is in its field, and nothing else moved.
            Cfg expect = def;
            Cfg* e = &expect;
            fw::visit_config_fields(
                *e, def, [&](const char* s, int t, const char* k, auto& g, const auto&) {
                  if constexpr (std::is_same_v<std::decay_t<decltype(g)>, T>)
                    if (t < 0 && std::strcmp(s, section) == 0 && std::strcmp(k, key) == 0)
                      g = value;
                });
            bool same = true;
            fw::visit_config_fields(
                c, expect, [&](const char*, int, const char*, auto& got, const auto& want) {
                  using G = std::decay_t<decltype(got)>;
                  if constexpr (requires { got.array(); }) {
                    same = same && (got.array() == want.array()).all();
                  } else if constexpr (cfd::kReadable<G>) {
                    same = same && got == want;
                  } else {  // no operator== (collision.shapes): the bytes of a copy
                    same = same && std::memcmp(&got, &want, sizeof(G)) == 0;
                  }
                });
            EXPECT_TRUE(same) << name << ": the file's value did not reach exactly its field";
            ++reached;
          } catch (const board::ConfigError& err) {
            const std::string what = err.what();
            EXPECT_NE(what.find("'" + name + "'"), std::string::npos) << what;
            EXPECT_NE(what.find("configure()"), std::string::npos) << what;
            ++refused;
          }
        }
      });
  // No file form: the arm's contact geometry (from the model) and the dt key's field.
  EXPECT_EQ(without_key, (std::set<std::string>{"collision.shapes", "nominal_dt"}));
}

}  // namespace

TEST(BoardConfig, EveryConfigFieldHasItsKey) {
  std::size_t reached = 0, refused = 0;
  every_field_has_its_key<fw::CaseI>(reached, refused);
  every_field_has_its_key<fw::CaseII>(reached, refused);
  every_field_has_its_key<fw::CaseIII>(reached, refused);
  // Most changes are in range: the test is not only about refusals.
  EXPECT_GT(reached, 3 * refused);
  std::printf("fields read: %zu reached their field, %zu refused by configure()\n", reached,
              refused);
}

// The estimator (issue 18) from the file.
TEST(BoardConfig, SensingEstimatorKeys) {
  const json j = {
      {"stack", "case2"},
      {"sensing",
       {{"estimator", true}, {"estimator_process_scale", 0.3}, {"estimator_position", false}}}};
  const auto f = board::load_controller_file<fw::CaseII>("f.json", j);
  const auto c = f.base();
  EXPECT_TRUE(c.sensing.estimator);
  EXPECT_EQ(c.sensing.estimator_process_scale, 0.3);
  EXPECT_FALSE(c.sensing.estimator_position);
  const json bad = {{"stack", "case2"}, {"sensing", {{"estimator_process_scale", 1000.0}}}};
  try {
    (void)board::load_controller_file<fw::CaseII>("f.json", bad);
    ADD_FAILURE() << "a process scale of 1000 was accepted";
  } catch (const board::ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("'sensing.estimator_process_scale'"), std::string::npos)
        << e.what();
  }
}
