// The one tolerance rule of projctl (see projctl/core/tolerance.py, which states it for
// the Python layers; tests/test_core.py checks that the two agree on every edge case).
#pragma once

#include <algorithm>
#include <cmath>
#include <limits>

namespace projctl {

/// The default relative rank tolerance.
constexpr double kDefaultRtol = 1e-9;
/// The relative tangential error [N m] below which an allocation is exact.
constexpr double kExactRtol = 1e-9;

/// rtol * max(1, s_max): a singular value at or below it counts as zero.
inline double threshold(double s_max, double rtol) { return rtol * std::max(1.0, s_max); }

/// Whether a tangential error [N m] counts as zero next to the demand ||P tau_par|| [N m]
/// (never for a non-finite error or demand).
inline bool is_exact(double error, double demand) {
  return error <= kExactRtol * std::max(1.0, demand) && demand < std::numeric_limits<double>::infinity();
}

/// Whether a step has left the law's domain (status "near-singular"): a margin (Assumption 1
/// sigma_min(A_p), actuation sigma_min(Z_a), task sigma_min(Lambda Z)) below `margin`, or
/// the actuation and task margins together: the motor torque amplifies the task command by
/// up to ||M|| / (sigma_min(Z_a) sigma_min(Lambda Z)) (tau_a = (Z_a^T)^+ Z^T M Z (Lambda Z)^+ w
/// + ...), so their product below `margin` is a torque grown out of proportion even where
/// each alone is above it.
inline bool near_singular(double assumption1, double actuation, double task, double margin) {
  return assumption1 < margin || actuation < margin || task < margin || actuation * task < margin;
}

}  // namespace projctl
