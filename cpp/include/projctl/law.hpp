// The control laws (eq. (18) as printed, the constraint-consistent form, the set-point
// regulator (23)), the minimum-norm allocation (15) and the passive-joint estimator's step
// (eq. (28)). See docs/theory.md for the equations; every rank decision is the rule of
// projctl/tolerance.hpp.
#pragma once

#include <array>
#include <limits>
#include <vector>

#include <string>

#include "projctl/linalg.hpp"

namespace projctl {

struct Law;
struct LawParams;
struct LawWorkspace;

/// The law of a name ("paper": eq. (18) as printed; "consistent": the constraint-consistent
/// form; "setpoint": eq. (23)/(27)); throws std::invalid_argument naming the choices. The
/// names are the interface (Python, the controller description).
const Law& law_named(const std::string& name);
/// Every law, in the registry's order.
const std::vector<const Law*>& laws();

/// A control law: gains Kp, Kd (k x k), the damping of the consistent law's inverse of
/// Lambda Z (0: exact), the rank tolerance, and the active / passive coordinates.
struct LawParams {
  const Law* law = &law_named("consistent");
  Mat Kp, Kd;
  double damping = 0.0;
  double rtol = 1e-9;
  std::vector<int> active, passive;
  /// Where every task row is a joint coordinate (x_i = q[c_i], a coordinate map), the c_i:
  /// Lambda's rows are then unit rows, and Lambda X is X's rows c_i (the products by Lambda
  /// gather rows, exactly). Empty for any other task; a Controller sets it from its plan.
  std::vector<int> task_columns;
  /// The coordinates that the legs share, a floating base's (px, py, pz, rz, ry, rx): the null
  /// space's route through them (null_space_only). Empty for none.
  std::vector<int> hub;
};

/// The estimator (28): K_w = W^T K W (r x r), whether the feedback applies, and the jump
/// monitor's threshold [rad] and forgetting time [s].
struct EstimatorParams {
  Mat Kw;
  bool dynamic = true;
  double jump_threshold = 0.5;
  double jump_time = 0.05;
};

/// The estimate q_hat (N), the feedforward q_p_dot of the previous sample (m), and the jump
/// monitor (its value [rad], and whether it crossed the threshold since the last reset).
struct EstimatorState {
  Vec qhat, feedforward;
  double monitor = 0.0;
  bool jumped = false;
};

enum TargetKind { kTargetExplicit = 0, kTargetSine = 1, kTargetTable = 2, kTargetPiecewise = 3 };

/// A desired task motion: explicit values (x_d = p0, xd_dot = p1, xdd_d = p2); a sinusoid
/// x_d = p0 + p1 sin(p2 t + p3) per component; a table whose row i is
/// [x_d, xd_dot, xdd_d] at t = t0 + i h [s] (nearest row); or piecewise polynomials: knots
/// p0 = (t_0 < ... < t_S) [s] and, for segment i, rows i (D+1) ... i (D+1) + D of `table`
/// the coefficients c_0 ... c_D (k columns) of x_d = sum_j c_j s^j, s = t - t_i; held at its
/// end values, at rest, before t_0 and after t_S.
struct Target {
  int kind = kTargetExplicit;
  Vec p0, p1, p2, p3;
  Mat table;
  double t0 = 0.0, h = 0.0;
};

/// x_d, xd_dot, xdd_d of a target at t; `row`: the control step of a sampled-data run (-1: from t).
void target_at(const Target& target, double t, long row, Vec& x_d, Vec& xd_dot, Vec& xdd_d);

/// The scalars of a step, in this order.
enum Scalar { kRank, kAssumption1, kActuation, kTask, kError, kDemand, kMonitor, kJumped, kScalars };

/// The law's output: tau_par (N), the minimum-norm motor torque tau_a (n, eq. (15)),
/// Z_a (n x d) and b = Z^T tau_par (d) of the reduced allocation problem, the scalars,
/// tau_perp = [tau_a; 0] - tau_par and the commanded acceleration qdd.
struct LawResult {
  Vec tau_par, tau_a, b, tau_perp, qdd;
  Mat Za;
  std::array<double, kScalars> sc{};
  /// Whether tau_a came from Z_a's factorization in the workspace (za_qr where n > d, za_lu
  /// where square), its full column rank certified by the actuation margin.
  bool za_factored = false;
};

/// What a controller keeps between steps: the warm starts of its SVDs (of Lambda Z, Z_a and
/// A_p) and the buffers of a step, so that a warm step allocates little.
struct LawWorkspace {
  Mat lz, za;  // warm starts
  NullSpaceWork nsw;
  NullSpace ns;
  SvdWork svd_lz, svd_za, svd_l;
  ThinSvd lzs, zas, ls;
  // Z_a's margin, and its factorization for tau_a where Z_a is certified of full column rank:
  // an LU where square, a QR where tall (more motors than degrees of freedom)
  ExtremesState za_ext;
  // Lambda Z's margin, and its LU for the consistent law where square and certified invertible
  ExtremesState lz_ext;
  SmallLU lz_lu;
  int lz_wait = 0;  // steps left on the SVD alone (see control_step)
  SmallLU za_lu;
  SmallQR za_qr;
  Mat LZ, Ap;
  Vec xdot, drift, w, ek, u, zu, tau, tb, res, sp;
  // whether `drift` holds this step's A^+ Adot q_dot (a law that needs it computes it; the
  // contacts' map takes it from here, see Controller::finish)
  bool drift_done = false;
  // A_p's margin: its independent blocks (the legs), kept between steps, with their matrices
  // and the margins' states (the blocks' factorizations are nsw's, which the null space's
  // routes take)
  ColumnBlocks ap_split, a_split;  // (a_split: A's blocks, for the null space's QR route)
  std::vector<Mat> ap_blocks;
  std::vector<ExtremesState> ap_ext;
  double ap_sigma_min = std::numeric_limits<double>::quiet_NaN();  // sigma_min(Ap) (NaN: none yet)
  // A_p through the hub (a floating base's coordinates among A_p's columns): its HubQR, and
  // A_p in that factorization's column order
  std::vector<int> ap_hub;
  HubQR ap_hubqr;
  Mat ap_perm;
  bool ap_by_hub = false;  // whether this step's margin factored A_p by ap_hubqr
  double ap_sigma_max = 0.0;  // a lower bound on sigma_max(A_p) (see singular_extremes)
  Vec ap_y, ap_x;  // passive_solve's buffers
};

/// What a law reads at one step: the dynamics M, h = C q_dot + g and g (N); the constraint
/// map A (r x N) and its drift Adot q_dot; the velocity q_dot; the task map Lambda (k x N), its
/// drift Lambdadot q_dot, the task value x and the target x_d, xd_dot, xdd_d; the null space Z
/// of A. Computed before the law, in its workspace: x_dot = Lambda q_dot (ws.xdot), Lambda Z
/// (ws.LZ), and Lambda Z's LU (ws.lz_lu, where `task_lu`: square and certified invertible)
/// or else its thin SVD (ws.lzs).
struct LawInputs {
  const MatRef& M;
  const VecRef& h;
  const VecRef& g;
  const MatRef& A;
  const VecRef& Adot;
  const VecRef& qdot;
  const MatRef& L;
  const VecRef& Ldot;
  const VecRef& x;
  const VecRef& xd;
  const VecRef& vd;
  const VecRef& ad;
  const NullSpace& ns;
  bool task_lu;
};

/// A control law: its name, what it needs of the evaluation, and its joint torque tau (N,
/// before the projection onto the tangent space) with the commanded acceleration qdd (N).
/// Each law is one file in cpp/src/laws/, listed in the registry (law.cpp).
struct Law {
  const char* name;
  /// whether the law reads g (a controller's evaluation then includes the gravity pass)
  bool reads_gravity;
  /// whether the undamped law applies (Lambda Z)^+ exactly (a square Lambda Z certified
  /// invertible may then be factored by LU in place of the SVD)
  bool inverts_task_map;
  void (*torque)(const LawInputs& in, const LawParams& params, LawWorkspace& ws, Vec& qdd, Vec& tau);
};

/// The buffers of the estimator's step. A_p's margin and factorizations come from a law's
/// passive stage (passive_stage): the caller's (`staged`: a Controller's, at the same A, which
/// the law then takes), or else the step's own (`own`, with the hub `hub`: coordinates of A, as
/// LawParams::hub).
struct EstimatorWork {
  Vec Aq, kwphi, u;
  SvdWork svd;
  ThinSvd aps;
  std::vector<int> hub;
  LawWorkspace* staged = nullptr;
  LawWorkspace own;
};

/// The tangential torque of a law and its minimum-norm allocation, from one factorization of
/// A (and SVDs of Lambda Z, of Z_a and of A_p, for the law and the three margins; warm-started
/// from `ws` where given).
LawResult control_step(const MatRef& M, const VecRef& h, const VecRef& g, const MatRef& A, const VecRef& Adot,
                       const VecRef& qdot, const MatRef& L, const VecRef& Ldot, const VecRef& x, const VecRef& xd,
                       const VecRef& vd, const VecRef& ad, const LawParams& law);
/// The same into `out`, warm-started from and buffered in `ws`.
void control_step(const MatRef& M, const VecRef& h, const VecRef& g, const MatRef& A, const VecRef& Adot,
                  const VecRef& qdot, const MatRef& L, const VecRef& Ldot, const VecRef& x, const VecRef& xd,
                  const VecRef& vd, const VecRef& ad, const LawParams& law, LawWorkspace& ws, LawResult& out,
                  bool staged = false);

/// The first stage of control_step, on its own: A_p = A[:, passive] (ws.Ap), the Assumption 1
/// margin sigma_min(A_p) (ws.ap_sigma_min; NaN without passive joints) and a bound on
/// sigma_max, with the factorizations the margin solves with: an LU where A_p is square, a QR
/// where it is tall, one per block where A_p has independent blocks (the legs), or a HubQR
/// through the hub (coordinates of A, all passive: a floating base's). control_step with
/// `staged` takes them as they are: the estimator's least squares (passive_solve) and the null
/// space's routes share one factorization of A_p per step.
void passive_stage(const MatRef& A, const std::vector<int>& passive, const std::vector<int>& hub, LawWorkspace& ws);
/// x = A_p^+ y by passive_stage's factorizations, where its margin puts sigma_min(A_p) above
/// the rank rule's threshold at ||A_p||_F >= sigma_max: A_p then has full column rank, and
/// A_p^+ y is its least-squares solution, R^-1 Q^T y (by blocks, the union of theirs). False
/// where the margin does not certify that (the caller decides by the SVD).
bool passive_solve(LawWorkspace& ws, double rtol, const VecRef& y, Vec& x);

/// Eq. (28) at one sample: the feedback step -dt A_p^T K_w phi (when `correct`) and the
/// feedforward q_p_dot = -A_p^+ A_a q_a_dot of eq. (3) (least squares when r > m).
void estimator_step(const MatRef& A, const VecRef& phi, const Mat& Kw, double dt, const VecRef& qdot_a,
                    const std::vector<int>& active, const std::vector<int>& passive, bool correct, double rtol,
                    Vec& step, Vec& qdot_p);
/// The same with the buffers of `work`.
void estimator_step(const MatRef& A, const VecRef& phi, const Mat& Kw, double dt, const VecRef& qdot_a,
                    const std::vector<int>& active, const std::vector<int>& passive, bool correct, double rtol,
                    EstimatorWork& work, Vec& step, Vec& qdot_p);

/// A jumped estimate has converged when the monitor is below kJumpSettled times the jump
/// threshold (the feedback has stopped moving it, up to the forgetting) and the loops close
/// at it: ||phi(q_hat)|| <= kJumpSettledResidual [rad or m]. (A gradient flow such as (28)
/// can stall near a point where phi is not zero: the monitor alone would call that converged.)
constexpr double kJumpSettled = 0.1;
constexpr double kJumpSettledResidual = 1e-5;

/// The jump monitor after a feedback step: max |step_i| [rad] plus the previous value
/// forgotten at the rate 1/time [1/s]. `jumped` turns true when it exceeds the threshold and
/// false again once the estimate has converged (above), with `residual` = ||phi|| at the
/// estimate before the step.
void jump_monitor(double& monitor, bool& jumped, const Vec& step, double dt, double threshold, double time,
                  double residual);

}  // namespace projctl
