// The laws' own files share this header: the registry's entries and the task-space feedback
// the tracking laws have in common. Not installed: a law is reached through projctl/law.hpp's
// registry (law_named, laws).
#pragma once

#include "projctl/law.hpp"

namespace projctl::law_files {

extern const Law kPaper;       // paper.cpp: eq. (18) as printed
extern const Law kConsistent;  // consistent.cpp: the constraint-consistent form
extern const Law kSetpoint;    // setpoint.cpp: the set-point regulator (23)

/// The task-space feedback w = K_D (xd_dot - x_dot) + K_P (x_d - x) (so a* = xdd_d + w),
/// into ws.w, with x_dot = Lambda q_dot from ws.xdot.
inline void task_feedback(const LawInputs& in, const LawParams& p, LawWorkspace& ws) {
  ws.ek = in.vd - ws.xdot;
  ws.w.noalias() = p.Kd * ws.ek;
  ws.ek = in.xd - in.x;
  ws.w.noalias() += p.Kp * ws.ek;
}

}  // namespace projctl::law_files
