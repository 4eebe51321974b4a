// The constraint-consistent form of eq. (18): the task acceleration is reached within the
// constraint manifold's accelerations qdd = Z u - A^+ Adot q_dot,
//   qdd* = Z (Lambda Z)^+ w - A^+ Adot q_dot,
//   w = xdd_d + K_D (xd_dot - x_dot) + K_P (x_d - x) - Lambdadot q_dot + Lambda A^+ Adot q_dot,
// tau = h + M qdd*, with (Lambda Z)^+ damped as s / (s^2 + damping^2) where damping > 0.
#include "laws/laws.hpp"

namespace projctl::law_files {

namespace {

void consistent_torque(const LawInputs& in, const LawParams& p, LawWorkspace& ws, Vec& qdd, Vec& tau) {
  const NullSpace& ns = in.ns;
  pinv_times(ws.nsw, ns, in.Adot, ws.drift);
  ws.drift_done = true;
  task_feedback(in, p, ws);
  ws.w += in.ad - in.Ldot;
  const std::vector<int>& tc = p.task_columns;
  const auto k = ws.w.size();
  if (static_cast<Eigen::Index>(tc.size()) == k && k > 0)  // Lambda's rows are unit rows c_i
    for (Eigen::Index i = 0; i < k; ++i) ws.w(i) += ws.drift(static_cast<Eigen::Index>(tc[static_cast<size_t>(i)]));
  else
    ws.w.noalias() += in.L * ws.drift;
  if (in.task_lu) {  // Lambda Z square and certified invertible: its LU
    ws.zu = ws.w;
    ws.lz_lu.solve_in_place(ws.zu);
  } else {
    const ThinSvd& lz = ws.lzs;
    ws.u.noalias() = lz.U.transpose() * ws.w;
    for (Eigen::Index i = 0; i < ws.u.size(); ++i) {
      const double s = lz.s(i);
      ws.u(i) *= p.damping > 0.0 ? s / (s * s + p.damping * p.damping) : 1.0 / s;
    }
    ws.zu.noalias() = lz.V * ws.u;
  }
  qdd.noalias() = ns.Z * ws.zu;
  qdd -= ws.drift;
  tau = in.h;
  tau.noalias() += in.M * qdd;
}

}  // namespace

const Law kConsistent{"consistent", false, true, consistent_torque};

}  // namespace projctl::law_files
