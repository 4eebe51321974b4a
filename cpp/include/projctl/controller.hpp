// One whole control step (the estimator step, the evaluation at the estimate, the law),
// its status, the sampled-data loop with the internal plant, and a stateful controller for
// real-time loops written in C++.
#pragma once

#include <cstdint>
#include <memory>
#include <string>

#include "projctl/allocation.hpp"
#include "projctl/contact.hpp"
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
/// `contact_wrench`: the wrench each contact receives under the torque sent, as the model
/// plans it (6 per contact: force [N] and moment about the sole's centre [N m], in the
/// contact's axes; empty without contacts).
struct Command {
  Vec tau_a, tau_perp, contact_wrench;
  AllocationResult allocation;
  int64_t status = kOk;
  bool near_singular = false;
  bool runaway = false;
};

/// How far [rad or m] the commanded acceleration alone may move a joint within one control
/// period, (1/2) max_i |qdd_i| T^2, before a step is "runaway": a sampled-data law assumes
/// that a period changes little, and a command beyond this is out of proportion whatever the
/// margins (a tracking error far too large, a state past a singularity).
constexpr double kRunawayStep = 0.1;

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
  /// The motor torque cap [N m] of near-singular and runaway steps (empty: none).
  void set_singular_cap(const Vec& cap);
  /// The control period T [s] the runaway rule reads (0: no rule).
  void set_period(double period);
  double period() const { return period_; }
  /// The drives' offsets and friction (checked: one entry per motor, finite, friction >= 0).
  void set_drives(const Drives& drives);
  const Drives& drives() const { return drives_; }
  /// The contacts whose conditions every allocation keeps (checked against the allocation:
  /// preload and min-max keep none). Their affine map is updated by the controller at each
  /// step, before finish().
  void set_contacts(ContactSet contacts);
  const ContactSet& contacts() const { return contacts_; }
  ContactSet& contacts() { return contacts_; }

  /// The command of a law's result (`qdot_a` [rad/s] the motors' speeds, for the friction);
  /// `za`: Z_a's factorization where the law certified and used it (law.za_factored).
  void finish(const LawResult& law, const std::vector<int>& active, bool jumped, const VecRef& qdot_a,
              Command& out, const ZaFactors* za = nullptr);
  /// The drives' friction tau_f(qdot_a) added to tau, clipped to the limit; the norm of what
  /// the limit cut [N m] (0 without friction or limit).
  double compensate(Vec& tau, const VecRef& qdot_a) const;

 private:
  Allocator allocator_;
  double singular_margin_ = 0.0;
  double period_ = 0.0;
  Vec cap_;
  Drives drives_;
  ContactSet contacts_;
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
  /// The law from a full state (q, qdot) [rad], [rad/s], no estimator: the evaluation at q
  /// and the law toward `target` at t [s] (throws std::invalid_argument for a state that is
  /// not finite or not of the mechanism's size, or a target of another size).
  void evaluate(const VecRef& q, const VecRef& qdot, double t, const Target& target, StepResult& out);

  /// The command of the last step's result `r` (see Actuation::finish); with contacts, their
  /// affine map at the last evaluation first.
  void finish(const StepResult& r, bool jumped, const VecRef& qdot_a, Command& out);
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
  Vec zero_, unused_, step_, qdot_p_, val_, drift_, vd_, ad_;
  Mat jac_;
  Mat contact_Bc_;  // A^+'s columns of the contacts' rows (ContactSet::update_projected)
  Vec contact_qddp_;

  void check_target(const Target& target, const Vec& xd) const;
  // the pass at out.q (its kinematics half too, or only its motion half after Controller::step
  // made the kinematics), out.qdot and the law toward out.x_d, vd_, ad_
  void law_at(StepResult& out, bool kinematics);
};

/// What one control step hands its caller: the step's values (the estimate, the task, the
/// law) and the command sent. `restarted`: the estimator restarted from its estimate at this
/// step, after a gap longer than max_gap (not at the first sample).
struct StepOutput {
  StepResult result;
  Command command;
  bool restarted = false;
};

/// The preallocated log of a run, row-major buffers of `steps` rows (see projctl.simulation).
struct LogView {
  int64_t steps = 0;
  double *t = nullptr, *q = nullptr, *qdot = nullptr, *qhat_p = nullptr, *tau_a = nullptr, *x = nullptr,
         *x_d = nullptr, *phi = nullptr, *tau_par_norm = nullptr, *tangential_error = nullptr;
  int64_t* status = nullptr;
  double *assumption1_margin = nullptr, *actuation_margin = nullptr, *task_margin = nullptr;
  double* contact_wrench = nullptr;  // 6 per contact, or none
  int64_t wrench_size = 0;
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
  /// One step: the clock, the estimator, the law and the command, as `step` then the lean
  /// Output that a C++ loop reads.
  const Output& update(double t, const VecRef& q_a, const VecRef& qdot_a);
  /// One step with everything it computed; its buffers are kept, and overwritten by the next
  /// step. The readings q_a [rad] are the encoders' (the drives' offset is removed here).
  const StepOutput& step(double t, const VecRef& q_a, const VecRef& qdot_a);
  /// The command from a full state (q, qdot), no estimator, no clock: its own buffers,
  /// overwritten by the next call. Throws std::invalid_argument where ||phi(q)|| exceeds
  /// manifold_tolerance [m, rad].
  /// `jumped`: the step's estimate has jumped (the caller's estimator says so).
  const StepOutput& torque(double t, const VecRef& q, const VecRef& qdot, double manifold_tolerance,
                           bool jumped = false);

  Controller& controller() { return *ctrl_; }
  std::shared_ptr<Controller> shared_controller() const { return ctrl_; }
  /// The drives' offsets and friction (checked: one entry per motor, finite, friction >= 0).
  void set_drives(const Drives& drives) { ctrl_->actuation().set_drives(drives); }
  const Drives& drives() const { return ctrl_->actuation().drives(); }
  void set_target(Target target) { target_ = std::move(target); }
  Target& target() { return target_; }
  const Target& target() const { return target_; }
  /// The estimator's state, and the clock: whether a sample was taken since the reset, and
  /// its time [s].
  const EstimatorState& state() const { return state_; }
  /// Replace the estimator's state and the clock (checked: q_hat of the mechanism's size,
  /// the feedforward of the passive joints', finite).
  void set_state(const EstimatorState& state, bool started, double t);
  bool started() const { return started_; }
  double time() const { return t_; }
  double max_gap() const { return max_gap_; }
  void set_max_gap(double max_gap);
  /// The restarts after a gap since the reset.
  int64_t restarts() const { return restarts_; }

 private:
  std::shared_ptr<Controller> ctrl_;
  Target target_;
  EstimatorState state_, trial_;
  bool started_ = false;
  double t_ = 0.0, max_gap_;
  int64_t restarts_ = 0;
  StepOutput step_, torque_;
  Output out_;
  Vec reading_, qdot_a_;  // q_a - offset, the motors' speeds of torque(): kept storage
};

}  // namespace projctl
