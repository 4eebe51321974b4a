// Eq. (18) as printed: the task's acceleration is inverted through Lambda alone,
//   qdd = Lambda^+ (xdd_d - Lambdadot q_dot + K_D e_dot + K_P e),   tau = h + M qdd,
// and the projection onto the constraint tangent space follows in control_step. The printed
// bracket omits A^+ Adot q_dot (docs/theory.md, "The law as printed").
#include "laws/laws.hpp"

namespace projctl::law_files {

namespace {

void paper_torque(const LawInputs& in, const LawParams& p, LawWorkspace& ws, Vec& qdd, Vec& tau) {
  task_feedback(in, p, ws);
  ws.w += in.ad - in.Ldot;
  thin_svd(in.L, p.rtol, nullptr, ws.svd_l, ws.ls);
  ws.u.noalias() = ws.ls.U.transpose() * ws.w;
  ws.u.array() /= ws.ls.s.array();
  qdd.noalias() = ws.ls.V * ws.u;
  tau = in.h;
  tau.noalias() += in.M * qdd;
}

}  // namespace

const Law kPaper{"paper", false, false, paper_torque};

}  // namespace projctl::law_files
