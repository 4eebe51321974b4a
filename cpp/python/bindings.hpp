// The binding files of projctl._core, one per concept; module.cpp calls each.
#pragma once

#include <nanobind/eigen/dense.h>
#include <nanobind/nanobind.h>

#include "projctl/controller.hpp"

void bind_allocation(nanobind::module_& m);

/// The Drives of a motor friction handed over from Python (no encoder offsets: Python removes
/// them from the readings itself).
inline projctl::Drives friction_drives(const projctl::Vec& viscous, const projctl::Vec& coulomb, double velocity) {
  projctl::Drives d;
  d.viscous = viscous;
  d.coulomb = coulomb;
  d.velocity = velocity;
  return d;
}
