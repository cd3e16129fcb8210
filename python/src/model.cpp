// lwrctl.model: the generated LWR4 model (model/) on single states and (N, 7) batches.
// Every number is computed by the model's own functions (model/include/lwrctl/model/lwr4.hpp).
#include <array>
#include <cstring>
#include <optional>
#include <string>

#include "common.hpp"
#include "lwrctl/model/lwr4.hpp"
#include "lwrctl/model_file/params_file.hpp"

namespace lwrctl::python {

// Limits, tool tip and gravity of a parameter file (the rest is compiled into model/gen/).
model::Params params_from_file(const std::string& path) {
  const model_file::ParamsFile f = model_file::read_params_file(path);
  model::Params p = model::nominal_params();
  for (std::size_t i = 0; i < model::kNumJoints; ++i) {
    const auto k = static_cast<Eigen::Index>(i);
    p.q_max(k) = f.limits.q_max[i];
    p.q_min(k) = -f.limits.q_max[i];
    p.qd_max(k) = f.limits.qd_max[i];
    p.tau_max(k) = f.limits.tau_max[i];
  }
  for (std::size_t i = 0; i < 3; ++i) {
    p.tool_tip_in_flange(static_cast<Eigen::Index>(i)) = f.tool_tip_in_flange[i];
    p.gravity(static_cast<Eigen::Index>(i)) = f.gravity[i];
  }
  return p;
}

namespace {

using model::Frame;
using model::Mat3;
using model::Mat67;
using model::Mat7;
using model::Vec3;
using model::Vec6;
using model::Vec7;

template <std::size_t N>
Eigen::Matrix<double, static_cast<int>(N), 1> from_array(const std::array<double, N>& a) {
  Eigen::Matrix<double, static_cast<int>(N), 1> v;
  for (std::size_t i = 0; i < N; ++i) v(static_cast<Eigen::Index>(i)) = a[i];
  return v;
}

// The model's parameters; every call works in a workspace of its own (so one Model can be
// used from several threads, the batches run without the GIL).
struct Model {
  model::Params params = model::nominal_params();
  std::string source = "nominal (model/gen/, compiled from model/lwr4.json)";
};

Model model_from_file(const std::string& path) {
  Model m;
  m.params = params_from_file(path);
  m.source = path;
  return m;
}

py::dict params_file_dict(const std::string& path) {
  const model_file::ParamsFile f = model_file::read_params_file(
      path.empty() ? model_file::default_params_path().string() : path);
  py::dict d;
  d["name"] = f.name;
  py::list dh, links;
  for (const auto& r : f.dh) {
    py::dict row;
    row["a"] = r.a;
    row["alpha"] = r.alpha;
    row["d"] = r.d;
    row["theta_offset"] = r.theta_offset;
    dh.append(row);
  }
  for (const auto& l : f.links) {
    py::dict link;
    link["name"] = l.name;
    link["mass"] = l.mass;
    link["com"] = to_numpy(from_array(l.com));
    Mat3 I;
    I << l.inertia_about_com.xx, l.inertia_about_com.xy, l.inertia_about_com.xz,
        l.inertia_about_com.xy, l.inertia_about_com.yy, l.inertia_about_com.yz,
        l.inertia_about_com.xz, l.inertia_about_com.yz, l.inertia_about_com.zz;
    link["inertia_about_com"] = to_numpy(I);
    links.append(link);
  }
  d["dh"] = dh;
  d["links"] = links;
  d["tool_tip_in_flange"] = to_numpy(from_array(f.tool_tip_in_flange));
  d["gravity"] = to_numpy(from_array(f.gravity));
  d["q_max"] = to_numpy(from_array(f.limits.q_max));
  d["qd_max"] = to_numpy(from_array(f.limits.qd_max));
  d["tau_max"] = to_numpy(from_array(f.limits.tau_max));
  return d;
}

// Rows of an (N, 7) batch or a single (7,) state: returns N and whether it is a batch.
struct States {
  py::array_t<double, py::array::c_style> a;
  py::ssize_t n = 1;
  bool batch = false;
};
States states(py::handle obj, const char* name) {
  py::array probe = py::array::ensure(obj);
  States s;
  if (probe && probe.ndim() == 2) {
    s.a = as_float64(obj, name, {-1, 7});
    s.n = s.a.shape(0);
    s.batch = true;
  } else {
    s.a = as_float64(obj, name, {7});
  }
  return s;
}
void same_rows(const States& a, const States& b, const char* name) {
  if (a.batch != b.batch || a.n != b.n)
    throw py::value_error(std::string(name) + ": expected the same shape as q");
}

// Output array: `shape` per state, with a leading N for a batch.
py::array_t<double> out_array(const States& s, std::vector<py::ssize_t> shape) {
  if (s.batch) shape.insert(shape.begin(), s.n);
  return py::array_t<double>(shape);
}

// A Frame, or its index as any Python or numpy integer (operator.index). A bool is refused
// (True would be LINK2), and an index outside 0..7 is a ValueError, also one beyond a C long.
Frame frame_arg(py::handle obj) {
  if (py::isinstance<Frame>(obj)) return obj.cast<Frame>();
  const std::string expected = "frame: expected a Frame or an int 0..7 (Frame.LINK1..LINK7, TOOL)";
  const auto got_type = [&] {
    return expected + ", got " + std::string(py::str(py::type::handle_of(obj).attr("__name__")));
  };
  const bool is_bool =
      PyBool_Check(obj.ptr()) || py::isinstance(obj, py::module_::import("numpy").attr("bool_"));
  if (is_bool || !PyIndex_Check(obj.ptr())) throw py::value_error(got_type());
  PyObject* index = PyNumber_Index(obj.ptr());
  if (!index) {
    PyErr_Clear();
    throw py::value_error(got_type());
  }
  const py::int_ i = py::reinterpret_steal<py::int_>(index);
  int overflow = 0;
  const long long f = PyLong_AsLongLongAndOverflow(i.ptr(), &overflow);
  if (f == -1 && PyErr_Occurred()) throw py::error_already_set();
  if (overflow != 0 || f < 0 || f >= static_cast<long long>(model::kNumFrames))
    throw py::value_error(expected + ", got " + std::string(py::repr(i)));
  return static_cast<Frame>(f);
}

// Homogeneous 4x4 transforms of every frame (link 1..7, tool tip), after update_kinematics.
void store_frames(const model::Workspace& ws, double* d) {
  for (std::size_t k = 0; k < model::kNumFrames; ++k) {
    double* T = d + 16 * k;
    const auto& pose = ws.frame[k];
    for (int i = 0; i < 3; ++i) {
      for (int j = 0; j < 3; ++j) T[4 * i + j] = pose.R(i, j);
      T[4 * i + 3] = pose.p(i);
    }
    T[12] = 0.0;
    T[13] = 0.0;
    T[14] = 0.0;
    T[15] = 1.0;
  }
}

}  // namespace

void bind_model(py::module_& m) {
  py::enum_<Frame>(m, "Frame", "Frames of the model: standard-DH link frames 1..7 and the tool tip")
      .value("LINK1", Frame::kLink1)
      .value("LINK2", Frame::kLink2)
      .value("LINK3", Frame::kLink3)
      .value("LINK4", Frame::kLink4)
      .value("LINK5", Frame::kLink5)
      .value("LINK6", Frame::kLink6)
      .value("LINK7", Frame::kLink7)
      .value("TOOL", Frame::kTool);
  m.attr("FLANGE") = py::cast(Frame::kFlange);
  m.attr("WRIST") = py::cast(Frame::kWrist);
  m.attr("NUM_JOINTS") = model::kNumJoints;
  m.attr("NUM_FRAMES") = model::kNumFrames;

  m.def(
      "read_params_file", &params_file_dict, py::arg("path") = std::string(),
      "The parameter file (default model/lwr4.json of the source tree) as read by the C++ reader "
      "(model/file): DH rows, links (mass, com and inertia about the com in DH frame i), tool tip, "
      "gravity, limits in SI.");
  m.def("default_params_path", [] { return model_file::default_params_path().string(); });

  py::class_<Model>(m, "Model", R"doc(The analytic LWR4 model of model/ (docs/model.md).

Model() uses the generated nominal parameters; Model(path) takes the limits, the tool tip and
gravity from a parameter file in the format of model/lwr4.json. The kinematic and inertial
numbers are compiled into model/gen/ (regenerate with model/generator/generate.py to change
them). Methods take one state q of shape (7,) or a batch of shape (N, 7) (float64) and
return arrays with a leading N for a batch. Equations of motion (paper eq. 1):
M(q) qdd + C(q, qd) qd + g(q) = tau - tau_ext - J_f^T f_f, with dM/dt = C + C^T.
Batches run without the GIL; every call has its own workspace, so threads may share a Model.)doc")
      .def(py::init<>())
      .def(py::init(&model_from_file), py::arg("params_file"))
      .def_property_readonly("source", [](const Model& s) { return s.source; })
      .def_property_readonly("q_min", [](const Model& s) { return to_numpy(s.params.q_min); })
      .def_property_readonly("q_max", [](const Model& s) { return to_numpy(s.params.q_max); })
      .def_property_readonly("qd_max", [](const Model& s) { return to_numpy(s.params.qd_max); })
      .def_property_readonly("tau_max", [](const Model& s) { return to_numpy(s.params.tau_max); })
      .def_property_readonly("tool_tip_in_flange",
                             [](const Model& s) { return to_numpy(s.params.tool_tip_in_flange); })
      .def_property_readonly("gravity_vector",
                             [](const Model& s) { return to_numpy(s.params.gravity); })
      .def(
          "fk",
          [](Model& s, py::handle q_obj) {
            const States q = states(q_obj, "q");
            auto out = out_array(q, {static_cast<py::ssize_t>(model::kNumFrames), 4, 4});
            const double* qd = q.a.data();
            double* o = out.mutable_data();
            {
              py::gil_scoped_release release;
              model::Workspace ws{};
              Vec7 qi;
              for (py::ssize_t n = 0; n < q.n; ++n) {
                load(qd + 7 * n, qi);
                model::update_kinematics(s.params, ws, qi);
                store_frames(ws, o + 16 * static_cast<py::ssize_t>(model::kNumFrames) * n);
              }
            }
            return out;
          },
          py::arg("q"),
          "Homogeneous transforms (8, 4, 4) of link frames 1..7 and the tool tip in the base frame "
          "(standard DH, T_i = Rz(q_i) Tz(d_i) Tx(a_i) Rx(alpha_i)).")
      .def(
          "point_position",
          [](Model& s, py::handle q_obj, py::handle frame, py::handle offset_obj) {
            const States q = states(q_obj, "q");
            const Frame f = frame_arg(frame);
            const Vec3 offset =
                offset_obj.is_none() ? Vec3::Zero() : to_eigen<3, 1>(offset_obj, "offset");
            auto out = out_array(q, {3});
            const double* qd = q.a.data();
            double* o = out.mutable_data();
            {
              py::gil_scoped_release release;
              model::Workspace ws{};
              Vec7 qi;
              for (py::ssize_t n = 0; n < q.n; ++n) {
                load(qd + 7 * n, qi);
                model::update_kinematics(s.params, ws, qi);
                store(model::point_position(ws, f, offset), o + 3 * n);
              }
            }
            return out;
          },
          py::arg("q"), py::arg("frame"), py::arg("offset") = py::none(),
          "Base-frame position of the point `offset` (coordinates in `frame`) attached to `frame`.")
      .def(
          "jacobian",
          [](Model& s, py::handle q_obj, py::handle frame, py::handle offset_obj) {
            const States q = states(q_obj, "q");
            const Frame f = frame_arg(frame);
            const Vec3 offset =
                offset_obj.is_none() ? Vec3::Zero() : to_eigen<3, 1>(offset_obj, "offset");
            auto out = out_array(q, {6, 7});
            const double* qd = q.a.data();
            double* o = out.mutable_data();
            {
              py::gil_scoped_release release;
              model::Workspace ws{};
              Vec7 qi;
              Mat67 J;
              for (py::ssize_t n = 0; n < q.n; ++n) {
                load(qd + 7 * n, qi);
                model::update_kinematics(s.params, ws, qi);
                model::point_jacobian(ws, f, offset, J);
                store(J, o + 42 * n);
              }
            }
            return out;
          },
          py::arg("q"), py::arg("frame"), py::arg("offset") = py::none(),
          "Geometric point Jacobian (6, 7), base frame, rows 0-2 linear, 3-5 angular (paper eq. "
          "2).")
      .def(
          "jacobian_dot",
          [](Model& s, py::handle q_obj, py::handle qd_obj, py::handle frame,
             py::handle offset_obj) {
            const States q = states(q_obj, "q");
            const States qd = states(qd_obj, "qd");
            same_rows(q, qd, "qd");
            const Frame f = frame_arg(frame);
            const Vec3 offset =
                offset_obj.is_none() ? Vec3::Zero() : to_eigen<3, 1>(offset_obj, "offset");
            auto out = out_array(q, {6, 7});
            double* o = out.mutable_data();
            {
              py::gil_scoped_release release;
              model::Workspace ws{};
              Vec7 qi, qdi;
              Mat67 Jd;
              for (py::ssize_t n = 0; n < q.n; ++n) {
                load(q.a.data() + 7 * n, qi);
                load(qd.a.data() + 7 * n, qdi);
                model::update_dynamics(s.params, ws, qi, qdi);
                model::point_jacobian_dot(ws, f, offset, Jd);
                store(Jd, o + 42 * n);
              }
            }
            return out;
          },
          py::arg("q"), py::arg("qd"), py::arg("frame"), py::arg("offset") = py::none(),
          "Time derivative (6, 7) of the point Jacobian along qd.")
      .def(
          "jacobian_dot_qd",
          [](Model& s, py::handle q_obj, py::handle qd_obj, py::handle frame,
             py::handle offset_obj) {
            const States q = states(q_obj, "q");
            const States qd = states(qd_obj, "qd");
            same_rows(q, qd, "qd");
            const Frame f = frame_arg(frame);
            const Vec3 offset =
                offset_obj.is_none() ? Vec3::Zero() : to_eigen<3, 1>(offset_obj, "offset");
            auto out = out_array(q, {6});
            double* o = out.mutable_data();
            {
              py::gil_scoped_release release;
              model::Workspace ws{};
              Vec7 qi, qdi;
              Vec6 b;
              for (py::ssize_t n = 0; n < q.n; ++n) {
                load(q.a.data() + 7 * n, qi);
                load(qd.a.data() + 7 * n, qdi);
                model::update_dynamics(s.params, ws, qi, qdi);
                model::point_jacobian_dot_qd(ws, f, offset, b);
                store(b, o + 6 * n);
              }
            }
            return out;
          },
          py::arg("q"), py::arg("qd"), py::arg("frame"), py::arg("offset") = py::none(),
          "Bias acceleration Jdot qd (6,) of the point (the term of eq. 4 at zero qdd).")
      .def(
          "dynamics",
          [](Model& s, py::handle q_obj, py::handle qd_obj) {
            const States q = states(q_obj, "q");
            const States qd = states(qd_obj, "qd");
            same_rows(q, qd, "qd");
            auto M = out_array(q, {7, 7});
            auto C = out_array(q, {7, 7});
            auto g = out_array(q, {7});
            double *Mo = M.mutable_data(), *Co = C.mutable_data(), *go = g.mutable_data();
            {
              py::gil_scoped_release release;
              model::Workspace ws{};
              Vec7 qi, qdi;
              for (py::ssize_t n = 0; n < q.n; ++n) {
                load(q.a.data() + 7 * n, qi);
                load(qd.a.data() + 7 * n, qdi);
                model::update_dynamics(s.params, ws, qi, qdi);
                store(ws.M, Mo + 49 * n);
                store(ws.C, Co + 49 * n);
                store(ws.g, go + 7 * n);
              }
            }
            return py::make_tuple(M, C, g);
          },
          py::arg("q"), py::arg("qd"),
          "(M, C, g) of eq. 1: inertia M(q) (7, 7), Christoffel Coriolis matrix C(q, qd) (7, 7) "
          "with dM/dt = C + C^T, gravity torque g(q) (7,).")
      .def(
          "inverse_dynamics",
          [](Model& s, py::handle q_obj, py::handle qd_obj, py::handle qdd_obj) {
            const States q = states(q_obj, "q");
            const States qd = states(qd_obj, "qd");
            const States qdd = states(qdd_obj, "qdd");
            same_rows(q, qd, "qd");
            same_rows(q, qdd, "qdd");
            auto tau = out_array(q, {7});
            double* o = tau.mutable_data();
            {
              py::gil_scoped_release release;
              model::Workspace ws{};
              Vec7 qi, qdi, qddi, t;
              for (py::ssize_t n = 0; n < q.n; ++n) {
                load(q.a.data() + 7 * n, qi);
                load(qd.a.data() + 7 * n, qdi);
                load(qdd.a.data() + 7 * n, qddi);
                model::inverse_dynamics(s.params, ws, qi, qdi, qddi, t);
                store(t, o + 7 * n);
              }
            }
            return tau;
          },
          py::arg("q"), py::arg("qd"), py::arg("qdd"),
          "Recursive Newton-Euler: tau = M(q) qdd + C(q, qd) qd + g(q) (eq. 1 without external "
          "forces).");
}

}  // namespace lwrctl::python
