#include "projctl/dynamics.hpp"

#include <Eigen/LU>
#include <cmath>
#include <limits>
#include <pinocchio/algorithm/joint-configuration.hpp>

#include "projctl/linalg.hpp"

namespace projctl {

Vec constrained_qdd(const Mat& M, const Vec& h, const Vec& tau, const Mat& A, const Vec& Adot, const Vec& phi,
                    const Vec& qdot, double alpha, double beta, double rtol) {
  const Eigen::Index N = qdot.size(), r = A.rows();
  Mat LM;
  if (cholesky(M, 1e-14, LM)) {
    Mat W(N, r + 1);  // M^-1 [A^T, tau - h]
    W.leftCols(r) = A.transpose();
    W.col(r) = tau - h;
    W = cholesky_solve(LM, W);
    if (r == 0) return W.col(0);
    const Mat S = A * W.leftCols(r);
    const Vec rhs = -Adot - beta * beta * phi - A * (2.0 * alpha * qdot + W.col(r));
    Mat LS;
    if (cholesky(S, 1e-10, LS)) return W.col(r) + W.leftCols(r) * cholesky_solve(LS, rhs);
  }
  return constrained_qdd_projected(M, h, tau, A, Adot, phi, qdot, alpha, beta, rtol);
}

Vec constrained_qdd_projected(const Mat& M, const Vec& h, const Vec& tau, const Mat& A, const Vec& Adot,
                              const Vec& phi, const Vec& qdot, double alpha, double beta, double rtol) {
  const Eigen::Index N = qdot.size();
  const NullSpace ns = null_space(A, N, rtol);
  const Mat P = ns.Z * ns.Z.transpose();
  const Mat PM = P * M;
  const Mat Mc = M + PM - PM.transpose();
  Vec rhs = P * (tau - h);
  if (ns.rank > 0) {
    const Vec b = -Adot - 2.0 * alpha * (A * qdot) - beta * beta * phi;
    rhs += M * (ns.Apinv * b);
  }
  if (!rhs.allFinite() || !Mc.allFinite()) return Vec::Constant(N, std::numeric_limits<double>::quiet_NaN());
  return Mc.partialPivLu().solve(rhs);
}

Vec evaluate_qdd(Evaluator& ev, const Vec& q, const Vec& qdot, const Vec& tau, double alpha, double beta,
                 double rtol) {
  const PlanSizes& s = ev.sizes();
  ev.pass(q, qdot, s.closure_frames, Mode::All);
  Vec phi, drift;
  Mat A;
  ev.frame_maps(s.closure_maps, s.r, qdot, 2, phi, A, drift);
  return constrained_qdd(ev.mass_matrix(), ev.nle(), tau, A, drift, phi, qdot, alpha, beta, rtol);
}

Plant::Plant(std::shared_ptr<Evaluator> ev, std::vector<int> active, double alpha, double beta, double rtol,
             double h, int substeps)
    : ev_(std::move(ev)), active_(std::move(active)), alpha_(alpha), beta_(beta), rtol_(rtol), h_(h),
      substeps_(substeps) {}

bool Plant::period(Vec& q, Vec& v, const Vec& tau_a) {
  if (!tau_a.allFinite()) return false;
  Vec tau = Vec::Zero(ev_->nv());
  for (size_t i = 0; i < active_.size(); ++i) tau(active_[i]) = tau_a(static_cast<Eigen::Index>(i));
  const auto& model = ev_->model();
  const double h = h_;
  Vec q2(q.size()), q3(q.size()), q4(q.size());
  for (int s = 0; s < substeps_; ++s) {
    // Configurations move by pinocchio::integrate (plain addition for revolute and prismatic joints).
    const Vec a1 = evaluate_qdd(*ev_, q, v, tau, alpha_, beta_, rtol_);
    pinocchio::integrate(model, q, 0.5 * h * v, q2);
    const Vec v2 = v + 0.5 * h * a1;
    const Vec a2 = evaluate_qdd(*ev_, q2, v2, tau, alpha_, beta_, rtol_);
    pinocchio::integrate(model, q, 0.5 * h * v2, q3);
    const Vec v3 = v + 0.5 * h * a2;
    const Vec a3 = evaluate_qdd(*ev_, q3, v3, tau, alpha_, beta_, rtol_);
    pinocchio::integrate(model, q, h * v3, q4);
    const Vec v4 = v + h * a3;
    const Vec a4 = evaluate_qdd(*ev_, q4, v4, tau, alpha_, beta_, rtol_);
    const Vec dq = h / 6.0 * (v + 2.0 * v2 + 2.0 * v3 + v4);
    pinocchio::integrate(model, q, dq, q2);
    q = q2;
    v += h / 6.0 * (a1 + 2.0 * a2 + 2.0 * a3 + a4);
  }
  return true;
}

}  // namespace projctl
