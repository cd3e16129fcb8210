// The extension lwrctl._lwrctl: one shared object, four submodules (python/lwrctl/ wraps
// them as lwrctl.model, lwrctl.controller, lwrctl.sim, lwrctl.can).
#include "common.hpp"

PYBIND11_MODULE(_lwrctl, m) {
  m.doc() = "lwrctl C++ core (Karami et al. 2019 controller-observer), see the lwrctl package";
  auto model = m.def_submodule("model", "LWR4 rigid-body model (model/, docs/model.md)");
  auto controller =
      m.def_submodule("controller", "Controller-observer stacks Case I-III (firmware/)");
  auto sim = m.def_submodule("sim", "Bullet simulation runner (sim_host/)");
  auto can = m.def_submodule("can", "candump logs decoded by the hal (hal/)");
  lwrctl::python::bind_model(model);
  lwrctl::python::bind_controller(controller);
  lwrctl::python::bind_sim(sim);
  lwrctl::python::bind_can(can);
}
