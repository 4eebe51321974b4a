// The binding files of projctl._core, one per concept; module.cpp calls each.
#pragma once

#include <nanobind/eigen/dense.h>
#include <nanobind/nanobind.h>
#include <nanobind/ndarray.h>

#include <algorithm>
#include <memory>

#include "projctl/controller.hpp"

/// A float64 vector argument read in place (nanobind converts other float arrays first).
using In1 = nanobind::ndarray<const double, nanobind::ndim<1>, nanobind::c_contig, nanobind::device::cpu>;
/// A new numpy vector, and a read-only numpy view.
using Array1 = nanobind::ndarray<nanobind::numpy, double, nanobind::ndim<1>>;
using View1 = nanobind::ndarray<nanobind::numpy, const double, nanobind::ndim<1>>;

/// The vector an In1 argument holds, in place.
inline Eigen::Map<const projctl::Vec> map(const In1& a) {
  return Eigen::Map<const projctl::Vec>(a.data(), static_cast<Eigen::Index>(a.shape(0)));
}

/// A read-only numpy view on v, kept alive by `owner` (the Python object that holds v).
inline View1 view(const projctl::Vec& v, nanobind::handle owner) {
  return View1(v.data(), {static_cast<size_t>(v.size())}, owner);
}

/// A new numpy vector of `size` entries, owned by its capsule; `*data` its buffer to fill
/// (made here: nanobind's own copy of an Eigen vector goes through numpy).
inline Array1 new_array(size_t size, double** data) {
  double* buffer = new double[size > 0 ? size : 1];
  nanobind::capsule owner(buffer, [](void* p) noexcept { delete[] static_cast<double*>(p); });
  *data = buffer;
  return Array1(buffer, {size}, owner);
}

/// A new numpy vector holding a copy of v.
inline Array1 owned(const projctl::Vec& v) {
  double* data;
  Array1 out = new_array(static_cast<size_t>(v.size()), &data);
  std::copy(v.data(), v.data() + v.size(), data);
  return out;
}

void bind_allocation(nanobind::module_& m);
void bind_controller(nanobind::module_& m);
void bind_contact(nanobind::module_& m);

/// The Python-side controller: the compiled step, and the stateful controller around it that
/// holds the estimator's state, the clock and the target (shared with the compiled loop).
struct PyController {
  std::shared_ptr<projctl::Controller> ctrl;
  std::unique_ptr<projctl::RealtimeController> rt;
};

/// The Drives of a motor friction (no encoder offsets).
inline projctl::Drives friction_drives(const projctl::Vec& viscous, const projctl::Vec& coulomb, double velocity) {
  projctl::Drives d;
  d.viscous = viscous;
  d.coulomb = coulomb;
  d.velocity = velocity;
  return d;
}
