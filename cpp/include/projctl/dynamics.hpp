// The constrained forward dynamics of the closed chain and the internal RK4 plant.
#pragma once

#include <memory>
#include <vector>

#include "projctl/evaluator.hpp"

namespace projctl {

/// q_dd of M q_dd + h = tau + A^T lambda with A q_dd = b, b = -Adot q_dot - 2 alpha A q_dot
/// - beta^2 phi (Baumgarte, alpha and beta [1/s]). Where A has full row rank, by the
/// multipliers (Cholesky factorizations of M and of A M^-1 A^T); otherwise by the projection
/// form of Aghili (2005), valid for any rank: M_c q_dd = P (tau - h) + M A^+ b,
/// M_c = M + P M - (P M)^T. A non-finite state gives NaN (the loops report divergence).
Vec constrained_qdd(const Mat& M, const Vec& h, const Vec& tau, const Mat& A, const Vec& Adot, const Vec& phi,
                    const Vec& qdot, double alpha, double beta, double rtol);
/// Buffers of constrained_qdd, kept by a plant so that its periods allocate nothing once warm.
struct DynamicsWork {
  Mat LM, W, S, LS, A;
  Vec phi, drift, rhs, qdd, tmp;
};
/// The same, into `qdd`, with the buffers of `work`.
void constrained_qdd(const Mat& M, const Vec& h, const Vec& tau, const MatRef& A, const VecRef& Adot, const VecRef& phi,
                     const Vec& qdot, double alpha, double beta, double rtol, DynamicsWork& work, Vec& qdd);
/// The projection form alone (any rank of A).
Vec constrained_qdd_projected(const Mat& M, const Vec& h, const Vec& tau, const MatRef& A, const VecRef& Adot,
                              const VecRef& phi, const Vec& qdot, double alpha, double beta, double rtol);

/// q_dd of the constrained dynamics at (q, q_dot) under tau (N), from one Pinocchio pass.
Vec evaluate_qdd(Evaluator& ev, const Vec& q, const Vec& qdot, const Vec& tau, double alpha, double beta,
                 double rtol);
/// The same, into `qdd`, with the buffers of `work`; with `values`, the pass also reads the
/// task frames and `values` receives every frame map's value at q.
void evaluate_qdd(Evaluator& ev, const Vec& q, const Vec& qdot, const Vec& tau, double alpha, double beta,
                  double rtol, DynamicsWork& work, Vec& qdd, Vec* values = nullptr);

/// The internal plant: the constrained tree integrated by classical RK4 (`substeps` steps
/// of h [s] per control period), the motor torques held on the active joints.
class Plant {
 public:
  Plant(std::shared_ptr<Evaluator> ev, std::vector<int> active, double alpha, double beta, double rtol, double h,
        int substeps);
  /// One control period from (q, v) under the held tau_a (n); q, v are advanced in place.
  /// Returns false (q, v untouched) when tau_a is not finite. With `start_values`, it receives
  /// every frame map's value at the starting q, read by the first stage's pass (what a loop
  /// logs for this step, without a pass of its own).
  bool period(Vec& q, Vec& v, const Vec& tau_a, Vec* start_values = nullptr);
  /// The values of every frame map at q (placements only): what a loop logs next.
  Vec values(const Vec& q) { return ev_->values(q); }
  /// Joint friction of the plant (N each, or empty for none): a generalized force
  /// -viscous .* v - coulomb .* tanh(v / coulomb_velocity) [N m] added at every RK4 stage
  /// (a smooth Coulomb law: its slope at rest is coulomb / coulomb_velocity).
  void set_friction(const Vec& viscous, const Vec& coulomb, double coulomb_velocity);
  const std::vector<int>& active() const { return active_; }
  Evaluator& evaluator() { return *ev_; }

 private:
  std::shared_ptr<Evaluator> ev_;
  std::vector<int> active_;
  double alpha_, beta_, rtol_, h_;
  int substeps_;
  DynamicsWork work_;
  Vec tau_, a1_, a2_, a3_, a4_, v2_, v3_, v4_, q2_, q3_, q4_, dq_;
  Vec viscous_, coulomb_, stage_tau_;
  double coulomb_velocity_ = 1e-3;
  /// The held torque plus the friction at velocity v (the held torque itself without friction).
  const Vec& stage_torque(const Vec& v);
};

}  // namespace projctl
