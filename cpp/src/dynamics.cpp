#include "projctl/dynamics.hpp"

#include <Eigen/LU>
#include <cmath>
#include <limits>
#include <pinocchio/algorithm/joint-configuration.hpp>

#include "projctl/linalg.hpp"

namespace projctl {

void constrained_qdd(const Mat& M, const Vec& h, const Vec& tau, const MatRef& A, const VecRef& Adot, const VecRef& phi,
                     const Vec& qdot, double alpha, double beta, double rtol, DynamicsWork& w, Vec& qdd) {
  const Eigen::Index N = qdot.size(), r = A.rows();
  if (cholesky(M, 1e-14, w.LM)) {
    w.W.resize(N, r + 1);  // M^-1 [A^T, tau - h]
    w.W.leftCols(r) = A.transpose();
    w.W.col(r) = tau - h;
    cholesky_solve_in_place(w.LM, w.W);
    if (r == 0) {
      qdd = w.W.col(0);
      return;
    }
    w.S.noalias() = A * w.W.leftCols(r);
    w.rhs = -Adot - beta * beta * phi;
    w.tmp = 2.0 * alpha * qdot + w.W.col(r);
    w.rhs.noalias() -= A * w.tmp;
    if (cholesky(w.S, 1e-10, w.LS)) {
      cholesky_solve_in_place(w.LS, w.rhs);
      qdd = w.W.col(r);
      qdd.noalias() += w.W.leftCols(r) * w.rhs;
      return;
    }
  }
  qdd = constrained_qdd_projected(M, h, tau, A, Adot, phi, qdot, alpha, beta, rtol);
}

Vec constrained_qdd(const Mat& M, const Vec& h, const Vec& tau, const Mat& A, const Vec& Adot, const Vec& phi,
                    const Vec& qdot, double alpha, double beta, double rtol) {
  DynamicsWork work;
  Vec qdd;
  constrained_qdd(M, h, tau, A, Adot, phi, qdot, alpha, beta, rtol, work, qdd);
  return qdd;
}

Vec constrained_qdd_projected(const Mat& M, const Vec& h, const Vec& tau, const MatRef& A, const VecRef& Adot,
                              const VecRef& phi, const Vec& qdot, double alpha, double beta, double rtol) {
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

void evaluate_qdd(Evaluator& ev, const Vec& q, const Vec& qdot, const Vec& tau, double alpha, double beta,
                  double rtol, DynamicsWork& w, Vec& qdd, Vec* values) {
  const PlanSizes& s = ev.sizes();
  if (values) {  // every frame and map: the closures' rows come first
    ev.pass(q, qdot, s.frames, Mode::Dynamics);
    ev.frame_maps(s.maps, s.rows, qdot, 2, w.phi, w.A, w.drift);
    *values = w.phi;
  } else {
    ev.pass(q, qdot, s.closure_frames, Mode::Dynamics);
    ev.frame_maps(s.closure_maps, s.r, qdot, 2, w.phi, w.A, w.drift);
  }
  constrained_qdd(ev.mass_matrix(), ev.nle(), tau, w.A.topRows(s.r), w.drift.head(s.r), w.phi.head(s.r), qdot, alpha,
                  beta, rtol, w, qdd);
}

Vec evaluate_qdd(Evaluator& ev, const Vec& q, const Vec& qdot, const Vec& tau, double alpha, double beta,
                 double rtol) {
  DynamicsWork work;
  Vec qdd;
  evaluate_qdd(ev, q, qdot, tau, alpha, beta, rtol, work, qdd);
  return qdd;
}

Plant::Plant(std::shared_ptr<Evaluator> ev, std::vector<int> active, double alpha, double beta, double rtol,
             double h, int substeps)
    : ev_(std::move(ev)), active_(std::move(active)), alpha_(alpha), beta_(beta), rtol_(rtol), h_(h),
      substeps_(substeps) {}

void Plant::set_friction(const Vec& viscous, const Vec& coulomb, double coulomb_velocity) {
  viscous_ = viscous;
  coulomb_ = coulomb;
  coulomb_velocity_ = coulomb_velocity;
}

const Vec& Plant::stage_torque(const Vec& v) {
  if (viscous_.size() == 0 && coulomb_.size() == 0) return tau_;
  stage_tau_ = tau_;
  if (viscous_.size()) stage_tau_.array() -= viscous_.array() * v.array();
  if (coulomb_.size()) stage_tau_.array() -= coulomb_.array() * (v.array() / coulomb_velocity_).tanh();
  return stage_tau_;
}

bool Plant::period(Vec& q, Vec& v, const Vec& tau_a, Vec* start_values) {
  if (!tau_a.allFinite()) return false;
  tau_.setZero(ev_->nv());
  for (size_t i = 0; i < active_.size(); ++i) tau_(active_[i]) = tau_a(static_cast<Eigen::Index>(i));
  const auto& model = ev_->model();
  const double h = h_;
  Evaluator& ev = *ev_;
  q2_.resize(q.size());  // (pinocchio::integrate writes into sized outputs)
  q3_.resize(q.size());
  q4_.resize(q.size());
  for (int s = 0; s < substeps_; ++s) {
    // Configurations move by pinocchio::integrate (plain addition for revolute and prismatic joints).
    evaluate_qdd(ev, q, v, stage_torque(v), alpha_, beta_, rtol_, work_, a1_, s == 0 ? start_values : nullptr);
    dq_ = 0.5 * h * v;
    pinocchio::integrate(model, q, dq_, q2_);
    v2_ = v + 0.5 * h * a1_;
    evaluate_qdd(ev, q2_, v2_, stage_torque(v2_), alpha_, beta_, rtol_, work_, a2_);
    dq_ = 0.5 * h * v2_;
    pinocchio::integrate(model, q, dq_, q3_);
    v3_ = v + 0.5 * h * a2_;
    evaluate_qdd(ev, q3_, v3_, stage_torque(v3_), alpha_, beta_, rtol_, work_, a3_);
    dq_ = h * v3_;
    pinocchio::integrate(model, q, dq_, q4_);
    v4_ = v + h * a3_;
    evaluate_qdd(ev, q4_, v4_, stage_torque(v4_), alpha_, beta_, rtol_, work_, a4_);
    dq_ = h / 6.0 * (v + 2.0 * v2_ + 2.0 * v3_ + v4_);
    pinocchio::integrate(model, q, dq_, q2_);
    q = q2_;
    v += h / 6.0 * (a1_ + 2.0 * a2_ + 2.0 * a3_ + a4_);
  }
  return true;
}

}  // namespace projctl
