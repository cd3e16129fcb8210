#pragma once
// Running the lwrctl-sim executable from a test (LWRCTL_SIM_EXE) and writing scenario
// files into a per-test temporary folder.
#include <gtest/gtest.h>
#include <sys/wait.h>

#include <array>
#include <cmath>
#include <nlohmann/json.hpp>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

namespace lwrctl::sim::test {

struct CliResult {
  bool exited = false;  // false: killed by a signal (a crash)
  int code = -1;
  std::string output;  // stdout and stderr
};

// Runs `lwrctl-sim ARGS` (in folder cwd if given) and collects its output.
inline CliResult run_cli(const std::string& args, const std::filesystem::path& cwd = {}) {
  CliResult r;
  const std::string cd = cwd.empty() ? std::string() : "cd '" + cwd.string() + "' && ";
  const std::string cmd = cd + std::string(LWRCTL_SIM_EXE) + " " + args + " 2>&1";
  FILE* p = popen(cmd.c_str(), "r");
  if (!p) return r;
  std::array<char, 4096> buf{};
  std::size_t n = 0;
  while ((n = std::fread(buf.data(), 1, buf.size(), p)) > 0) r.output.append(buf.data(), n);
  const int st = pclose(p);
  r.exited = WIFEXITED(st);
  r.code = r.exited ? WEXITSTATUS(st) : -1;
  return r;
}

// Every number of a JSON value is finite (nlohmann writes NaN and inf as null, so this
// looks at an in-memory summary).
inline bool all_finite(const nlohmann::json& j) {
  if (j.is_number_float()) return std::isfinite(j.get<double>());
  if (j.is_structured())
    for (const nlohmann::json& x : j)
      if (!all_finite(x)) return false;
  return true;
}

// A fresh folder per test under the temporary directory.
inline std::filesystem::path test_dir(const std::string& name) {
  const auto d = std::filesystem::temp_directory_path() / ("lwrctl_sim_" + name);
  std::filesystem::remove_all(d);
  std::filesystem::create_directories(d);
  return d;
}

inline std::filesystem::path write_file(const std::filesystem::path& p, const std::string& text) {
  std::ofstream(p) << text;
  return p;
}

inline std::string read_file(const std::filesystem::path& p) {
  std::ifstream in(p);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

inline std::string replace(std::string s, const std::string& from, const std::string& to) {
  const auto at = s.find(from);
  EXPECT_NE(at, std::string::npos) << "'" << from << "' not in the scenario text";
  if (at != std::string::npos) s.replace(at, from.size(), to);
  return s;
}

}  // namespace lwrctl::sim::test
