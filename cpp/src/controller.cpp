#include "projctl/controller.hpp"

#include <cmath>
#include <string>
#include <limits>
#include <stdexcept>

#include "projctl/tolerance.hpp"

namespace projctl {

Controller::Controller(std::shared_ptr<Evaluator> ev, int task_start, int task_stop, LawParams law,
                       EstimatorParams estimator, double singular_margin)
    : ev_(std::move(ev)), task_start_(task_start), task_stop_(task_stop), law_(std::move(law)),
      est_(std::move(estimator)) {
  actuation_.set_singular_margin(singular_margin);
  actuation_.set_allocation(AllocationSettings{}, static_cast<Eigen::Index>(law_.active.size()));
  if (task_start < 0 || task_stop < task_start || task_stop > ev_->sizes().rows)
    throw std::invalid_argument("task rows out of the plan's range");
  law_.task_columns = ev_->coordinate_rows(task_start_, task_stop_);
}

void Controller::set_law(LawParams law) {
  law_ = std::move(law);
  law_.task_columns = ev_->coordinate_rows(task_start_, task_stop_);
  const auto n = static_cast<Eigen::Index>(law_.active.size());
  if (actuation_.allocator().motors() != n) actuation_.set_allocation(AllocationSettings{}, n);
}

void Controller::step(EstimatorState& state, const VecRef& q_a, const VecRef& qdot_a, double dt, bool correct, double t,
                      long row, const Target& target, StepResult& out) {
  Evaluator& ev = *ev_;
  const PlanSizes& s = ev.sizes();
  const auto& active = law_.active;
  const auto& passive = law_.passive;
  Vec& vd = vd_;
  Vec& ad = ad_;
  target_at(target, t, row, out.x_d, vd, ad);
  check_target(target, out.x_d);
  // The estimator (28), one explicit Euler step: the estimate at this reading is the last
  // state carried over the period by its feedforward, and the law is evaluated there, in the
  // same pass. The corrector, evaluated at that point, moves the state for the next reading.
  Vec& q = out.q;
  q = state.qhat;
  for (size_t i = 0; i < active.size(); ++i) q(active[i]) = q_a(static_cast<Eigen::Index>(i));
  for (size_t i = 0; i < passive.size(); ++i) q(passive[i]) += dt * state.feedforward(static_cast<Eigen::Index>(i));
  Vec& step = step_;
  ev.kinematics(q, s.frames);
  zero_.setZero(ev.nv());
  ev.frame_maps(s.maps, s.rows, zero_, 1, val_, jac_, unused_);  // (no drifts: q_dot is not known yet)
  const auto phi = val_.head(s.r);
  const auto A = jac_.topRows(s.r);
  Vec& qdot_p = qdot_p_;
  // A_p's margin and factorizations, for the estimator's least squares and then the law's
  passive_stage(A, passive, law_.hub, work_);
  est_work_.staged = &work_;
  estimator_step(A, phi, est_.Kw, dt, qdot_a, active, passive, correct, law_.rtol, est_work_, step, qdot_p);
  est_work_.staged = nullptr;  // (a pointer into this controller: a copy of it must not keep it)
  jump_monitor(state.monitor, state.jumped, step, dt, est_.jump_threshold, est_.jump_time, phi.norm());
  out.qdot.resize(ev.nv());
  for (size_t i = 0; i < active.size(); ++i) out.qdot(active[i]) = qdot_a(static_cast<Eigen::Index>(i));
  for (size_t i = 0; i < passive.size(); ++i) out.qdot(passive[i]) = qdot_p(static_cast<Eigen::Index>(i));
  state.qhat = q;
  for (size_t i = 0; i < passive.size(); ++i) state.qhat(passive[i]) += step(static_cast<Eigen::Index>(i));
  state.feedforward = qdot_p;
  out.qdot_p = qdot_p;
  // The rest of the evaluation at the estimate (its velocity terms), then the law.
  law_at(out, false);
  out.law.sc[kMonitor] = state.monitor;
  out.law.sc[kJumped] = state.jumped ? 1.0 : 0.0;
}

void Controller::evaluate(const VecRef& q, const VecRef& qdot, double t, const Target& target, StepResult& out) {
  const Eigen::Index N = ev_->nv();
  if (q.size() != N || qdot.size() != N || !q.allFinite() || !qdot.allFinite())
    throw std::invalid_argument("q and qdot must be finite vectors of the mechanism's " + std::to_string(N) +
                                " joint coordinates [rad], [rad/s]");
  target_at(target, t, -1, out.x_d, vd_, ad_);
  check_target(target, out.x_d);
  out.q = q;
  out.qdot = qdot;
  out.qdot_p.resize(static_cast<Eigen::Index>(law_.passive.size()));
  for (size_t i = 0; i < law_.passive.size(); ++i) out.qdot_p(static_cast<Eigen::Index>(i)) = qdot(law_.passive[i]);
  law_at(out, true);
  out.law.sc[kMonitor] = 0.0;
  out.law.sc[kJumped] = 0.0;
}

void Controller::check_target(const Target& target, const Vec& xd) const {
  const Eigen::Index k_task = task_stop_ - task_start_;
  if (xd.size() != k_task || vd_.size() != k_task || ad_.size() != k_task ||
      (target.kind == kTargetTable && target.table.rows() == 0))
    throw std::invalid_argument("the target's values x_d, xd_dot, xdd_d must have the task's size " +
                                std::to_string(k_task));
}

void Controller::law_at(StepResult& out, bool kinematics) {
  Evaluator& ev = *ev_;
  const PlanSizes& s = ev.sizes();
  Vec& vd = vd_;
  Vec& ad = ad_;
  Vec& val = val_;
  Vec& drift = drift_;
  Mat& jac = jac_;
  if (kinematics) {
    ev.kinematics(out.q, s.frames);
    ev.motion(out.qdot, s.frames, law_.law->reads_gravity);
    ev.frame_maps(s.maps, s.rows, out.qdot, 2, val, jac, drift);
  } else {  // (the values and Jacobians are the estimator's, from this step's kinematics)
    ev.motion(out.qdot, s.frames, law_.law->reads_gravity);
    ev.frame_drifts(s.maps, s.rows, out.qdot, drift);
  }
  const int r = s.r, t0 = task_start_, k = task_stop_ - task_start_;
  out.x = val.segment(t0, k);
  out.phi = val.head(r);
  control_step(ev.mass_matrix(), ev.nle(), ev.g(), jac.topRows(r), drift.head(r), out.qdot, jac.middleRows(t0, k),
               drift.segment(t0, k), out.x, out.x_d, vd, ad, law_, work_, out.law, !kinematics);
}

void Actuation::set_allocation(const AllocationSettings& settings, Eigen::Index n) {
  if (!contacts_.empty() && (settings.method == Method::kPreload || settings.method == Method::kMinMax))
    throw std::invalid_argument(std::string("allocation='") + method_name(settings.method) +
                                "' keeps no contacts: use 'min-norm', 'bounded' or 'weighted'");
  allocator_.set(settings, n);
}

void Actuation::set_contacts(ContactSet contacts) {
  const Method m = allocator_.settings().method;
  if (!contacts.empty() && (m == Method::kPreload || m == Method::kMinMax))
    throw std::invalid_argument(std::string("allocation='") + method_name(m) +
                                "' keeps no contacts: use 'min-norm', 'bounded' or 'weighted'");
  contacts_ = std::move(contacts);
}

void Controller::finish(const StepResult& r, bool jumped, const VecRef& qdot_a, Command& out) {
  ContactSet& contacts = actuation_.contacts();
  if (!contacts.empty()) {
    // From the law's null space of this step: A^+'s columns of the contacts' rows (or a
    // solution of A X = E_c^T, the same on the vectors the map applies them to: those
    // orthogonal to null(A)) and the particular acceleration -A^+ Adot q_dot, by the route
    // that null space took (a d x d system where the r x r W = A M^-1 A^T cost O(N^2 r) to form)
    const int rows = ev_->sizes().r;
    const std::vector<int>& crow = contacts.contact_rows();
    pinv_columns(work_.nsw, work_.ns, rows, crow, contact_Bc_, true);
    if (work_.drift_done) {  // the law's own A^+ Adot q_dot, of the same Adot q_dot and null space
      contact_qddp_ = -work_.drift;
    } else {
      pinv_times(work_.nsw, work_.ns, drift_.head(rows), contact_qddp_);
      contact_qddp_ = -contact_qddp_;
    }
    contacts.update_projected(ev_->mass_matrix(), ev_->nle(), work_.ns.Z, contact_Bc_, contact_qddp_, law_.active);
  }
  const ZaFactors za{r.law.Za.rows() > r.law.Za.cols() ? &work_.za_qr : nullptr,
                     r.law.Za.rows() == r.law.Za.cols() ? &work_.za_lu : nullptr};
  actuation_.finish(r.law, law_.active, jumped, qdot_a, out, &za);
}

void Actuation::set_singular_margin(double margin) {
  if (!(margin >= 0.0) || !std::isfinite(margin))
    throw std::invalid_argument("singular_margin must be a finite number >= 0");
  singular_margin_ = margin;
}

void Actuation::set_period(double period) {
  if (!(period >= 0.0) || !std::isfinite(period))
    throw std::invalid_argument("the control period must be a finite number >= 0 [s]");
  period_ = period;
}

void Actuation::set_singular_cap(const Vec& cap) {
  if (cap.size() && (cap.size() != allocator_.motors() || !cap.allFinite() || !(cap.minCoeff() > 0.0)))
    throw std::invalid_argument("singular_torque_cap must give one positive torque [N m] per motor, or none");
  cap_ = cap;
}

void Actuation::set_drives(const Drives& drives) {
  const auto n = allocator_.motors();
  auto check = [n](const Vec& v, const char* what, bool nonnegative) {
    if (v.size() != 0 && v.size() != n)
      throw std::invalid_argument(std::string("drives: ") + what + " must have one entry per motor or none");
    if (!v.allFinite() || (nonnegative && v.size() && v.minCoeff() < 0.0))
      throw std::invalid_argument(std::string("drives: ") + what + " must be finite" +
                                  (nonnegative ? " and >= 0" : ""));
  };
  check(drives.offset, "offset", false);
  check(drives.viscous, "viscous", true);
  check(drives.coulomb, "coulomb", true);
  if (drives.viscous.size() != drives.coulomb.size())
    throw std::invalid_argument("drives: give viscous and coulomb friction together");
  if (!(drives.velocity > 0.0) || !std::isfinite(drives.velocity))
    throw std::invalid_argument("drives: velocity must be a positive number [rad/s]");
  drives_ = drives;
}

double Actuation::compensate(Vec& tau, const VecRef& qdot_a) const {
  if (drives_.viscous.size() == 0) return 0.0;
  tau.array() += drives_.viscous.array() * qdot_a.array() +
                 drives_.coulomb.array() * (qdot_a.array() / drives_.velocity).tanh();
  const Vec& lim = allocator_.settings().limit;
  if (lim.size() == 0) return 0.0;
  double cut2 = 0.0;
  for (Eigen::Index i = 0; i < tau.size(); ++i) {
    const double c = std::min(std::max(tau(i), -lim(i)), lim(i));
    cut2 += (tau(i) - c) * (tau(i) - c);
    tau(i) = c;
  }
  return std::sqrt(cut2);
}

void Actuation::finish(const LawResult& law, const std::vector<int>& active, bool jumped, const VecRef& qdot_a,
                       Command& out, const ZaFactors* za) {
  const auto& sc = law.sc;
  const AllocationSettings& s = allocator_.settings();
  const Vec& lim = s.limit;
  AllocationResult& a = out.allocation;
  const bool has_lim = lim.size() > 0;
  const double nan = std::numeric_limits<double>::quiet_NaN();
  const bool plain = s.method == Method::kMinNorm && !has_lim && s.internal.size() == 0;
  const bool fits = has_lim && law.tau_a.allFinite() && (law.tau_a.cwiseAbs() - lim).maxCoeff() <= 0.0;
  const bool least_norm = s.method == Method::kBounded || s.method == Method::kMinNorm;
  const Inequalities* ineq = contacts_.empty() ? nullptr : &contacts_.inequalities();
  // the minimum-norm torque keeps the contacts' conditions (a non-finite one is refused below)
  const bool kept = ineq == nullptr || !law.tau_a.allFinite() || keeps(*ineq, law.tau_a);
  if (kept && (plain || (least_norm && s.internal.size() == 0 && fits && is_exact(sc[kError], sc[kDemand])))) {
    // No limit active: the bounded QP's solution, and the clipped minimum-norm torque, are
    // the minimum-norm torque the law already has (eq. (16) -> (15)).
    a.tau_a = law.tau_a;
    a.status = is_exact(sc[kError], sc[kDemand]) ? kOk : kUnreachable;
    a.tangential_error = sc[kError];
    a.demand = sc[kDemand];
    a.limit_ratio = has_lim ? law.tau_a.cwiseAbs().cwiseQuotient(lim).maxCoeff() : nan;
  } else {
    allocator_.solve(law.Za, law.b, a, law.za_factored ? za : nullptr, ineq);
  }
  const double th = singular_margin_;
  out.near_singular = near_singular(sc[kAssumption1], sc[kActuation], sc[kTask], th);
  out.runaway = period_ > 0.0 && law.qdd.size() > 0 &&
                0.5 * law.qdd.cwiseAbs().maxCoeff() * period_ * period_ > kRunawayStep;
  Vec& tau = out.tau_a;
  tau = a.tau_a;
  if (!(tau.allFinite() && std::isfinite(sc[kDemand]))) {
    // Never send a NaN or an inf to a motor, nor the torque of a demand whose norm overflows:
    // zero torque, and say so.
    tau.setZero(allocator_.motors());
    a.status = kInvalid;
    a.tangential_error = std::numeric_limits<double>::infinity();
    a.demand = a.limit_ratio = nan;
    contacts_.wrenches(tau, out.contact_wrench);
  } else {
    if ((out.near_singular || out.runaway) && cap_.size()) tau = tau.cwiseMax(-cap_).cwiseMin(cap_);
    contacts_.wrenches(tau, out.contact_wrench);  // (the friction compensation cancels the drives' own loss)
    const double cut = compensate(tau, qdot_a);
    if (cut > 0.0) {
      a.status = kClipped;
      a.tangential_error += cut;
    }
    if (has_lim) a.limit_ratio = tau.cwiseAbs().cwiseQuotient(lim).maxCoeff();
  }
  a.tau_a = tau;
  out.tau_perp = -law.tau_par;
  for (size_t i = 0; i < active.size(); ++i) out.tau_perp(active[i]) += tau(static_cast<Eigen::Index>(i));
  a.method = s.method;
  out.status = step_status(a.status, jumped, out.near_singular, out.runaway);
}

namespace {

template <class V>
void put_row(double* base, int64_t i, const V& v) {
  const Eigen::Index n = v.size();
  for (Eigen::Index j = 0; j < n; ++j) base[i * n + j] = v(j);
}

}  // namespace

LoopEnd simulate(Plant& plant, Controller& ctrl, const Target& target, Vec q, Vec v,
                 EstimatorState est, double dt, double divergence2, const LogView& log) {
  const auto& p_active = plant.active();
  const auto& passive = ctrl.law().passive;
  const int pr = plant.evaluator().sizes().r;
  const int pt0 = ctrl.task_start(), k = ctrl.task_stop() - ctrl.task_start();
  const Eigen::Index n = static_cast<Eigen::Index>(p_active.size());
  LoopEnd end;
  double t_prev = 0.0;
  Vec q_a(n), qdot_a(n), values;
  StepResult r;
  Command cmd;
  const Vec& tau_a = cmd.tau_a;
  for (int64_t i = 0; i < log.steps; ++i) {
    const double t = static_cast<double>(i) * dt;
    const double speed2 = v.squaredNorm();
    if (!std::isfinite(q.squaredNorm() + speed2) || speed2 > divergence2) {
      end.done = i;
      end.diverged = true;
      values = plant.values(q);
      break;
    }
    for (Eigen::Index j = 0; j < n; ++j) {
      q_a(j) = q(p_active[static_cast<size_t>(j)]);
      qdot_a(j) = v(p_active[static_cast<size_t>(j)]);
    }
    double step_dt = 0.0;
    if (i == 0)
      est.feedforward.setZero();
    else
      step_dt = t - t_prev;
    t_prev = t;
    ctrl.step(est, q_a, qdot_a, step_dt, ctrl.estimator().dynamic && step_dt > 0.0, t, static_cast<long>(i), target,
              r);
    ctrl.finish(r, est.jumped, qdot_a, cmd);
    log.t[i] = t;
    put_row(log.q, i, q);
    put_row(log.qdot, i, v);
    for (size_t j = 0; j < passive.size(); ++j) log.qhat_p[i * static_cast<int64_t>(passive.size()) + j] = r.q(passive[j]);
    put_row(log.tau_a, i, tau_a);
    if (log.contact_wrench != nullptr && cmd.contact_wrench.size() == log.wrench_size)
      put_row(log.contact_wrench, i, cmd.contact_wrench);
    // The period's first stage evaluates every frame map at this step's q: the values logged.
    if (i < log.steps - 1)
      plant.period(q, v, tau_a, &values);
    else
      values = plant.values(q);
    put_row(log.x, i, values.segment(pt0, k));
    put_row(log.phi, i, values.head(pr));
    put_row(log.x_d, i, r.x_d);
    log.tau_par_norm[i] = r.law.tau_par.norm();
    log.tangential_error[i] = cmd.allocation.tangential_error;
    log.status[i] = cmd.status;
    log.assumption1_margin[i] = r.law.sc[kAssumption1];
    log.actuation_margin[i] = r.law.sc[kActuation];
    log.task_margin[i] = r.law.sc[kTask];
    end.done = i + 1;
  }
  end.q = q;
  end.qdot = v;
  end.values = values;
  end.estimator = est;
  end.t_last = t_prev;
  return end;
}

RealtimeController::RealtimeController(std::shared_ptr<Controller> ctrl, Target target, Vec qhat0, double max_gap)
    : ctrl_(std::move(ctrl)), target_(std::move(target)) {
  set_max_gap(max_gap);
  state_.qhat = std::move(qhat0);
  state_.feedforward = Vec::Zero(static_cast<Eigen::Index>(ctrl_->law().passive.size()));
}

void RealtimeController::set_max_gap(double max_gap) {
  if (!(max_gap > 0.0) || !std::isfinite(max_gap)) throw std::invalid_argument("max_gap must be a positive time [s]");
  max_gap_ = max_gap;
}

void RealtimeController::reset(const Vec& q_a, const Vec& qhat_p) {
  const auto& law = ctrl_->law();
  if (q_a.size() != static_cast<Eigen::Index>(law.active.size()) ||
      qhat_p.size() != static_cast<Eigen::Index>(law.passive.size()) || !q_a.allFinite() || !qhat_p.allFinite())
    throw std::invalid_argument("reset: q_a and qhat_p must be finite vectors of the motors' and the passive joints' length");
  state_.qhat.resize(ctrl_->evaluator().nv());
  for (size_t i = 0; i < law.active.size(); ++i) state_.qhat(law.active[i]) = q_a(static_cast<Eigen::Index>(i));
  for (size_t i = 0; i < law.passive.size(); ++i) state_.qhat(law.passive[i]) = qhat_p(static_cast<Eigen::Index>(i));
  state_.feedforward.setZero(static_cast<Eigen::Index>(law.passive.size()));
  state_.monitor = 0.0;
  state_.jumped = false;
  started_ = false;
  restarts_ = 0;
}

void RealtimeController::set_state(const EstimatorState& state, bool started, double t) {
  const auto m = static_cast<Eigen::Index>(ctrl_->law().passive.size());
  if (state.qhat.size() != ctrl_->evaluator().nv() || state.feedforward.size() != m || !state.qhat.allFinite() ||
      !state.feedforward.allFinite() || !std::isfinite(state.monitor) || !std::isfinite(t))
    throw std::invalid_argument("set_state: q_hat, the feedforward, the monitor and t must be finite, of the "
                                "mechanism's and the passive joints' sizes");
  state_ = state;
  started_ = started;
  t_ = t;
}

const StepOutput& RealtimeController::step(double t, const VecRef& q_a, const VecRef& qdot_a) {
  const auto n = static_cast<Eigen::Index>(ctrl_->law().active.size());
  if (!std::isfinite(t)) throw std::invalid_argument("t must be a finite number [s]");
  if (q_a.size() != n || !q_a.allFinite())
    throw std::invalid_argument("q_a must be a finite vector of the " + std::to_string(n) + " motors' angles [rad]");
  if (qdot_a.size() != n || !qdot_a.allFinite())
    throw std::invalid_argument("qdot_a must be a finite vector of the " + std::to_string(n) +
                                " motors' velocities [rad/s]");
  if (started_ && t < t_)
    throw std::invalid_argument("t must not decrease between updates (got " + std::to_string(t) + " after " +
                                std::to_string(t_) + "); call reset()");
  if (state_.qhat.size() != ctrl_->evaluator().nv() ||
      state_.feedforward.size() != static_cast<Eigen::Index>(ctrl_->law().passive.size()))
    throw std::invalid_argument("the estimator's state does not fit the controller: call reset(q_a, qhat_p) first");
  double dt = started_ ? t - t_ : 0.0;
  EstimatorState& state = trial_;
  state = state_;  // (into kept storage: the step works on a copy until it succeeds)
  const bool restart = !started_ || dt > max_gap_;
  if (restart) {  // the first sample, or a restart after a long gap
    dt = 0.0;
    state.feedforward.setZero();
  }
  const bool correct = ctrl_->estimator().dynamic && dt > 0.0;
  const Drives& drives = ctrl_->actuation().drives();
  if (drives.offset.size()) {  // the encoders read q_a + offset
    reading_ = q_a - drives.offset;
    ctrl_->step(state, reading_, qdot_a, dt, correct, t, -1, target_, step_.result);
  } else {
    ctrl_->step(state, q_a, qdot_a, dt, correct, t, -1, target_, step_.result);
  }
  ctrl_->finish(step_.result, state.jumped, qdot_a, step_.command);
  step_.restarted = restart && started_;
  if (step_.restarted) ++restarts_;
  std::swap(state_, trial_);
  t_ = t;
  started_ = true;
  return step_;
}

const Output& RealtimeController::update(double t, const VecRef& q_a, const VecRef& qdot_a) {
  const StepOutput& s = step(t, q_a, qdot_a);
  const Command& command = s.command;
  const StepResult& work = s.result;
  out_.tau_a = command.tau_a;
  out_.status = command.status;
  out_.allocation_status = command.allocation.status;
  out_.tangential_error = command.allocation.tangential_error;
  out_.limit_ratio = command.allocation.limit_ratio;
  out_.assumption1_margin = work.law.sc[kAssumption1];
  out_.actuation_margin = work.law.sc[kActuation];
  out_.task_margin = work.law.sc[kTask];
  out_.x = work.x;
  out_.x_d = work.x_d;
  out_.qhat = work.q;
  return out_;
}

const StepOutput& RealtimeController::torque(double t, const VecRef& q, const VecRef& qdot,
                                             double manifold_tolerance, bool jumped) {
  if (!std::isfinite(t)) throw std::invalid_argument("t must be a finite number [s]");
  Controller& c = *ctrl_;
  c.evaluate(q, qdot, t, target_, torque_.result);
  const double off = torque_.result.phi.norm();
  if (!(off <= manifold_tolerance))
    throw std::invalid_argument("the state is off the constraint manifold (||phi|| = " + std::to_string(off) +
                                " > manifold_tolerance = " + std::to_string(manifold_tolerance) +
                                "): pass mechanism.project(q, qdot)");
  const auto& active = c.law().active;
  Vec& qdot_a = qdot_a_;
  qdot_a.resize(static_cast<Eigen::Index>(active.size()));
  for (size_t i = 0; i < active.size(); ++i) qdot_a(static_cast<Eigen::Index>(i)) = qdot(active[i]);
  torque_.result.law.sc[kJumped] = jumped ? 1.0 : 0.0;
  c.finish(torque_.result, jumped, qdot_a, torque_.command);
  torque_.restarted = false;
  return torque_;
}

}  // namespace projctl
