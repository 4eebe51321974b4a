// The binding files of projctl._core, one per concept; module.cpp calls each.
#pragma once

#include <nanobind/eigen/dense.h>
#include <nanobind/nanobind.h>

void bind_allocation(nanobind::module_& m);
