// The binding files of projctl._core, one per concept; module.cpp calls each.
#pragma once

#include <nanobind/eigen/dense.h>
#include <nanobind/nanobind.h>

#include "projctl/controller.hpp"

#include <memory>

void bind_allocation(nanobind::module_& m);
void bind_controller(nanobind::module_& m);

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
