#pragma once
// Conversions between numpy arrays and the fixed-size Eigen types (issue 21). Values
// are copied in and out; a wrong dtype or shape raises ValueError naming the argument.
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <Eigen/Core>
#include <cstddef>
#include <string>
#include <vector>

namespace lwrctl::python {

namespace py = pybind11;

// Shape as text, e.g. "(7,)" or "(3, 4)".
inline std::string shape_text(const py::array& a) {
  std::string s = "(";
  for (py::ssize_t i = 0; i < a.ndim(); ++i) {
    if (i > 0) s += ", ";
    s += std::to_string(a.shape(i));
  }
  if (a.ndim() == 1) s += ",";
  return s + ")";
}

inline std::string expected_text(const std::vector<py::ssize_t>& shape) {
  std::string s = "(";
  for (std::size_t i = 0; i < shape.size(); ++i) {
    if (i > 0) s += ", ";
    s += shape[i] < 0 ? std::string("N") : std::to_string(shape[i]);
  }
  if (shape.size() == 1) s += ",";
  return s + ")";
}

// A float64 array of the given shape (-1 = any length) from `obj` (numpy array, list, ...),
// C-contiguous. Integers, booleans, complex and object arrays are refused (no silent cast).
inline py::array_t<double, py::array::c_style> as_float64(py::handle obj, const char* name,
                                                          const std::vector<py::ssize_t>& shape) {
  py::array a = py::array::ensure(obj);
  if (!a) throw py::value_error(std::string(name) + ": not convertible to a numpy array");
  if (!a.dtype().is(py::dtype::of<double>()))
    throw py::value_error(std::string(name) + ": expected dtype float64, got " +
                          std::string(py::str(a.dtype())));
  bool ok = a.ndim() == static_cast<py::ssize_t>(shape.size());
  for (std::size_t i = 0; ok && i < shape.size(); ++i)
    ok = shape[i] < 0 || a.shape(static_cast<py::ssize_t>(i)) == shape[i];
  if (!ok)
    throw py::value_error(std::string(name) + ": expected shape " + expected_text(shape) +
                          ", got " + shape_text(a));
  // Already C-contiguous float64: no copy, ensure() cannot fail.
  using CArray = py::array_t<double, py::array::c_style>;
  if (a.flags() & py::array::c_style) {
    CArray c = CArray::ensure(a);
    if (c) return c;
  }
  // Else a copy, made by numpy.ascontiguousarray rather than CArray::ensure(), which
  // returns a null array on failure and clears numpy's error (a huge broadcast view, e.g.
  // np.broadcast_to(q, (10**12, 7)), cannot be copied: MemoryError, not a null pointer).
  try {
    py::object copy = py::module_::import("numpy").attr("ascontiguousarray")(a);
    CArray c = CArray::ensure(copy);
    if (c) return c;
  } catch (py::error_already_set& e) {
    const bool memory = e.matches(PyExc_MemoryError);
    const std::string what = std::string(name) + ": cannot make a C-contiguous float64 copy of " +
                             "the " + shape_text(a) + " array" + (memory ? " (out of memory)" : "");
    py::raise_from(e, memory ? PyExc_MemoryError : PyExc_ValueError, what.c_str());
    throw py::error_already_set();
  }
  throw py::value_error(std::string(name) + ": cannot make a C-contiguous float64 copy of the " +
                        shape_text(a) + " array");
}

// Fixed-size Eigen matrix (R x C; a vector when C == 1) from a numpy array of shape (R,)
// or (R, C), row-major in numpy.
template <int R, int C>
Eigen::Matrix<double, R, C> to_eigen(py::handle obj, const char* name) {
  const auto a = C == 1 ? as_float64(obj, name, {R}) : as_float64(obj, name, {R, C});
  Eigen::Matrix<double, R, C> m;
  const double* d = a.data();
  for (int i = 0; i < R; ++i)
    for (int j = 0; j < C; ++j) m(i, j) = d[i * C + j];
  return m;
}

template <int R, int C>
py::array_t<double> to_numpy(const Eigen::Matrix<double, R, C>& m) {
  py::array_t<double> a = C == 1 ? py::array_t<double>(std::vector<py::ssize_t>{R})
                                 : py::array_t<double>(std::vector<py::ssize_t>{R, C});
  double* d = a.mutable_data();
  for (int i = 0; i < R; ++i)
    for (int j = 0; j < C; ++j) d[i * C + j] = m(i, j);
  return a;
}

// Writes m into row-major storage at d (R*C doubles).
template <int R, int C>
void store(const Eigen::Matrix<double, R, C>& m, double* d) {
  for (int i = 0; i < R; ++i)
    for (int j = 0; j < C; ++j) d[i * C + j] = m(i, j);
}
template <int R, int C>
void load(const double* d, Eigen::Matrix<double, R, C>& m) {
  for (int i = 0; i < R; ++i)
    for (int j = 0; j < C; ++j) m(i, j) = d[i * C + j];
}

// The submodules' definitions (model.cpp, controller.cpp, sim.cpp, can.cpp).
void bind_model(py::module_& m);
void bind_controller(py::module_& m);
void bind_sim(py::module_& m);
void bind_can(py::module_& m);

}  // namespace lwrctl::python
