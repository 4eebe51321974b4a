// One whole control step (the estimator step, the evaluation at the estimate, the law),
// its status, the sampled-data loop with the internal plant, and a stateful controller for
// real-time loops written in C++.
#pragma once

#include <cstdint>
#include <memory>
#include <string>

#include "projctl/allocation.hpp"
#include "projctl/dynamics.hpp"
#include "projctl/evaluator.hpp"
#include "projctl/law.hpp"

namespace projctl {

/// What a robot's drives add to its model (projctl.model.drives): the encoders read q_a +
/// offset [rad]; each motor loses tau_f = viscous qdot + coulomb tanh(qdot / velocity) [N m],
/// which the controller adds to its torque. Empty vectors: none.
struct Drives {
  Vec offset;             // [rad], one per motor, or empty
  Vec viscous, coulomb;   // [N m s/rad], [N m], one per motor, or empty
  double velocity = 1e-2;  // [rad/s], the Coulomb law's smoothing velocity
};

/// What the motors get from a law's result: the torque sent [N m], the allocation's result
/// (its status and tangential error, after the drives' compensation), tau_perp = [tau_a; 0] -
/// tau_par, and the step's status: "invalid" first, then "estimator-jump", "near-singular",
/// then the allocation's.
struct Command {
  Vec tau_a, tau_perp;
  AllocationResult allocation;
  int64_t status = kOk;
  bool near_singular = false;
};

/// The motor side of a control step, after the law: the allocation within the limits, the
/// near-singular status and torque cap, the drives' friction compensation, and the refusal of
/// a non-finite torque (zero torque, "invalid"). One per controller.
class Actuation {
 public:
  /// The allocation's settings for n motors (checked: std::invalid_argument names the field).
  void set_allocation(const AllocationSettings& settings, Eigen::Index n);
  const AllocationSettings& allocation() const { return allocator_.settings(); }
  Allocator& allocator() { return allocator_; }
  /// The margin below which a step is "near-singular" (0: never).
  void set_singular_margin(double margin);
  double singular_margin() const { return singular_margin_; }
  /// The motor torque cap [N m] of near-singular steps (empty: none).
  void set_singular_cap(const Vec& cap);
  /// The drives' offsets and friction (checked: one entry per motor, finite, friction >= 0).
  void set_drives(const Drives& drives);
  const Drives& drives() const { return drives_; }

  /// The command of a law's result (`qdot_a` [rad/s] the motors' speeds, for the friction).
  void finish(const LawResult& law, const std::vector<int>& active, bool jumped, const VecRef& qdot_a,
              Command& out);
  /// The drives' friction tau_f(qdot_a) added to tau, clipped to the limit; the norm of what
  /// the limit cut [N m] (0 without friction or limit).
  double compensate(Vec& tau, const VecRef& qdot_a) const;

 private:
  Allocator allocator_;
  double singular_margin_ = 0.0;
  Vec cap_;
  Drives drives_;
};

/// Everything one control step computes.
struct StepResult {
  Vec q, qdot, qdot_p, phi, x, x_d;
  LawResult law;
};

/// The compiled step of a projected controller for a frame task (rows [task_start, task_stop)
/// of the plan's stacked values).
class Controller {
 public:
  Controller(std::shared_ptr<Evaluator> ev, int task_start, int task_stop, LawParams law, EstimatorParams estimator,
             double singular_margin);
  void set_law(LawParams law);
  void set_estimator(EstimatorParams estimator) { est_ = std::move(estimator); }
  void set_singular_margin(double margin) { actuation_.set_singular_margin(margin); }

  /// One step from the estimator's state: predictor q_hat_p + dt Q q_a_dot of the previous
  /// sample, phi and A at the reading, corrector -dt A_p^T K_w phi (when `correct`), then the
  /// full evaluation at the estimate and the law toward `target` at t [s] (`row`: the control
  /// step of a table target, -1 from t). `state` becomes the new estimator state.
  void step(EstimatorState& state, const VecRef& q_a, const VecRef& qdot_a, double dt, bool correct, double t, long row,
            const Target& target, StepResult& out);

  /// The command of the last step's result `r` (see Actuation::finish).
  void finish(const StepResult& r, bool jumped, const VecRef& qdot_a, Command& out) {
    actuation_.finish(r.law, law_.active, jumped, qdot_a, out);
  }
  Actuation& actuation() { return actuation_; }
  const Actuation& actuation() const { return actuation_; }

  const LawParams& law() const { return law_; }
  const EstimatorParams& estimator() const { return est_; }
  Evaluator& evaluator() { return *ev_; }
  int task_start() const { return task_start_; }
  int task_stop() const { return task_stop_; }
  double singular_margin() const { return actuation_.singular_margin(); }

 private:
  std::shared_ptr<Evaluator> ev_;
  int task_start_, task_stop_;
  LawParams law_;
  EstimatorParams est_;
  Actuation actuation_;
  LawWorkspace work_;
  EstimatorWork est_work_;
  // buffers of a step, kept so that a warm step allocates less
  Vec zero_, phi_, unused_, step_, qdot_p_, val_, drift_, vd_, ad_;
  Mat A_, jac_;
};

/// The preallocated log of a run, row-major buffers of `steps` rows (see projctl.simulation).
struct LogView {
  int64_t steps = 0;
  double *t = nullptr, *q = nullptr, *qdot = nullptr, *qhat_p = nullptr, *tau_a = nullptr, *x = nullptr,
         *x_d = nullptr, *phi = nullptr, *tau_par_norm = nullptr, *tangential_error = nullptr;
  int64_t* status = nullptr;
  double *assumption1_margin = nullptr, *actuation_margin = nullptr, *task_margin = nullptr;
};

/// What a run hands back: steps done, whether it diverged, the final plant state and its
/// frame-map values, the estimator's state and the time of the last step.
struct LoopEnd {
  int64_t done = 0;
  bool diverged = false;
  Vec q, qdot, values;
  EstimatorState estimator;
  double t_last = 0.0;
};

/// The sampled-data loop: encoders q_a, q_a_dot of the plant's active joints, the control
/// step with the estimator, the log, one RK4 period with the torque held (whose first stage's
/// pass gives the frame-map values logged). Stops, diverged, when the state is not finite or
/// |q_dot|^2 > divergence2.
LoopEnd simulate(Plant& plant, Controller& ctrl, const Target& target, Vec q, Vec qdot,
                 EstimatorState estimator, double dt, double divergence2, const LogView& log);

/// The motor command of one real-time step.
struct Output {
  Vec tau_a;  // [N m], zero on an invalid step, within the allocation's limits
  int64_t status = kOk, allocation_status = kOk;
  double limit_ratio = 0.0;  // max_i |tau_a,i| / tau_max,i (NaN without limits)
  double tangential_error = 0.0, assumption1_margin = 0.0, actuation_margin = 0.0, task_margin = 0.0;
  Vec x, x_d, qhat;  // the task value and its target, the estimated full configuration
};

/// A stateful tracking controller for a C++ control loop: encoders in, motor torques out,
/// with the estimator's clock (t must not decrease; a gap longer than max_gap restarts the
/// estimator from its estimate). Bad readings throw std::invalid_argument and leave the
/// controller as it was.
class RealtimeController {
 public:
  RealtimeController(std::shared_ptr<Controller> ctrl, Target target, Vec qhat0, double max_gap);
  /// Start an episode from the reading q_a and the passive estimate qhat_p.
  void reset(const Vec& q_a, const Vec& qhat_p);
  const Output& update(double t, const Vec& q_a, const Vec& qdot_a);
  Controller& controller() { return *ctrl_; }
  /// The drives' offsets and friction (checked: one entry per motor, finite, friction >= 0).
  void set_drives(const Drives& drives) { ctrl_->actuation().set_drives(drives); }
  const Drives& drives() const { return ctrl_->actuation().drives(); }

 private:
  std::shared_ptr<Controller> ctrl_;
  Target target_;
  EstimatorState state_, trial_;
  bool started_ = false;
  double t_ = 0.0, max_gap_;
  StepResult work_;
  Command command_;
  Output out_;
  Vec reading_;  // q_a - offset, kept storage
};

}  // namespace projctl
