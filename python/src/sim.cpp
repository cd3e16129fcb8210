// lwrctl.sim: the Bullet simulation runner of sim_host (public headers
// sim_host/include/lwrctl/sim/*.hpp as they are). Runs release the GIL; results come back
// as the runner's own JSON text (python/lwrctl/sim.py turns it and the CSV into numpy).
#include <optional>
#include <string>
#include <vector>

#include "common.hpp"
#include "lwrctl/sim/collision_study.hpp"
#include "lwrctl/sim/runner.hpp"
#include "lwrctl/sim/scenario.hpp"

namespace lwrctl::python {

void bind_sim(py::module_& m) {
  // Leaked references (never released after the interpreter has finalized).
  static PyObject* const scenario_error =
      py::exception<sim::ScenarioError>(m, "ScenarioError", PyExc_ValueError).release().ptr();
  static PyObject* const output_error =
      py::exception<sim::OutputError>(m, "OutputError", PyExc_OSError).release().ptr();
  py::register_exception_translator([](std::exception_ptr p) {
    try {
      if (p) std::rethrow_exception(p);
    } catch (const sim::ScenarioError& e) {
      PyErr_SetString(scenario_error, e.what());
    } catch (const sim::OutputError& e) {
      PyErr_SetString(output_error, e.what());
    }
  });

  m.def(
      "scenario_path", [](const std::string& name) { return sim::scenario_path(name).string(); },
      py::arg("name_or_path"),
      "\"case1\" -> <source>/sim_host/scenarios/case1.json; a path is used as is.");

  m.def(
      "run_scenario",
      [](const std::string& file, bool observer, std::optional<double> duration,
         const std::string& out_dir, const std::string& transport,
         std::optional<std::string> torque_object, std::optional<std::string> bus_layout,
         std::optional<double> drive_fault_at, std::optional<double> feedback_loss_at,
         std::optional<long long> feedback_loss_cycles, long long max_steps) {
        // The command line's bound of --max-steps (cli.cpp).
        constexpr long long kMaxSteps = 1'000'000'000'000;
        if (max_steps < 1 || max_steps > kMaxSteps)
          throw py::value_error("max_steps: expected a whole number from 1 to " +
                                std::to_string(kMaxSteps) + ", got " + std::to_string(max_steps));
        std::string summary;
        {
          py::gil_scoped_release release;
          const sim::Scenario sc = sim::load_scenario(sim::scenario_path(file));
          sim::RunOptions ro;
          ro.observer = observer;
          ro.out_dir = out_dir;
          ro.plots = false;
          ro.progress = false;
          ro.limits.max_steps = max_steps;
          // The checks of `lwrctl-sim run`, naming the Python arguments.
          sim::RunRequest req;
          req.transport = transport;
          req.torque_object = torque_object;
          req.bus_layout = bus_layout;
          req.duration = duration;
          req.drive_fault_at = drive_fault_at;
          req.feedback_loss_at = feedback_loss_at;
          req.feedback_loss_cycles = feedback_loss_cycles;
          sim::apply_run_request(req, sc.duration, sim::OptionNames::python(), ro);
          summary = sim::run_scenario(sc, ro).dump();
        }
        return summary;
      },
      py::arg("file"), py::arg("observer") = true, py::arg("duration") = py::none(),
      py::arg("out_dir") = "", py::arg("transport") = "direct",
      py::arg("torque_object") = py::none(), py::arg("bus_layout") = py::none(),
      py::arg("drive_fault_at") = py::none(), py::arg("feedback_loss_at") = py::none(),
      py::arg("feedback_loss_cycles") = py::none(),
      py::arg("max_steps") = sim::RunLimits{}.max_steps,
      "sim::run_scenario after the command line's checks (sim::apply_run_request): the summary "
      "as JSON text; with out_dir also timeseries.csv and summary.json there.");

  m.def(
      "run_demo",
      [](const std::string& out_dir, const std::vector<std::string>& cases,
         std::optional<double> duration, const std::vector<std::string>& transports) {
        sim::DemoResult r;
        {
          py::gil_scoped_release release;
          sim::DemoOptions d;
          d.out_dir = out_dir;
          d.cases = cases;
          d.plots = false;
          d.duration = duration;
          d.transports = transports;
          d.names = sim::OptionNames::python();
          r = sim::run_demo(d);
        }
        std::vector<std::string> runs;
        for (const auto& j : r.runs) runs.push_back(j.dump());
        return py::make_tuple(r.table, runs);
      },
      py::arg("out_dir"), py::arg("cases"), py::arg("duration") = py::none(),
      py::arg("transports") = std::vector<std::string>{"direct"},
      "sim::run_demo: (markdown table, summaries as JSON texts).");

  m.def(
      "run_collision_study",
      [](int count, int pushes, std::uint64_t seed, double window, bool false_alarms,
         double case_duration, const std::string& out_dir) {
        sim::StudyResult r;
        {
          py::gil_scoped_release release;
          sim::StudyOptions o;
          o.python_names = true;  // messages name the arguments, not the CLI's flags
          o.count = count;
          o.pushes = pushes;
          o.seed = seed;
          o.window = window;
          o.false_alarms = false_alarms;
          o.case_duration = case_duration;
          o.out_dir = out_dir;
          o.progress = false;
          r = sim::run_collision_study(o);
        }
        return py::make_tuple(r.table, r.json.dump());
      },
      py::arg("count") = 200, py::arg("pushes") = 60, py::arg("seed") = 1, py::arg("window") = 0.8,
      py::arg("false_alarms") = true, py::arg("case_duration") = 15.0, py::arg("out_dir") = "",
      "sim::run_collision_study: (markdown table, study JSON text).");
}

}  // namespace lwrctl::python
