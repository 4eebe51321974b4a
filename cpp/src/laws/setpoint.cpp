// The set-point regulator, eq. (23) (and (27) with the estimate):
//   tau = g - Lambda^T (K_D x_dot + K_P (x - x_d)),   qdd = 0 (no acceleration is commanded).
#include "laws/laws.hpp"

namespace projctl::law_files {

namespace {

void setpoint_torque(const LawInputs& in, const LawParams& p, LawWorkspace& ws, Vec& qdd, Vec& tau) {
  qdd.setZero(in.qdot.size());
  ws.ek = in.x - in.xd;
  ws.sp.noalias() = p.Kp * ws.ek;
  ws.sp.noalias() += p.Kd * ws.xdot;
  tau = in.g;
  tau.noalias() -= in.L.transpose() * ws.sp;
}

}  // namespace

const Law kSetpoint{"setpoint", true, false, setpoint_torque};

}  // namespace projctl::law_files
