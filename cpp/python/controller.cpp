// projctl._core: the compiled controller (projctl/controller.hpp) and what a step returns.
//
// `Controller.update` and `Controller.torque` are one call each: the readings go in, the
// controller's own ControlOutput comes back, whose arrays are read-only views on buffers the
// controller owns. The next call overwrites them; `ControlOutput.copy()` keeps a step.
#include "bindings.hpp"

#include <nanobind/ndarray.h>
#include <nanobind/stl/shared_ptr.h>
#include <nanobind/stl/string.h>
#include <nanobind/stl/tuple.h>
#include <nanobind/stl/vector.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>

#include "projctl/allocation.hpp"
#include "projctl/controller.hpp"
#include "projctl/law.hpp"

namespace nb = nanobind;
using namespace nb::literals;
using projctl::Mat;
using projctl::Vec;

namespace {

using Ints = std::vector<int>;

const projctl::StepOutput& output(nb::handle self) { return *nb::inst_ptr<projctl::StepOutput>(self); }

/// This instant's values of a target the caller computes (a Python trajectory), checked.
void explicit_target(projctl::Target& target, const In1& xd, const In1& vd, const In1& ad, Eigen::Index k) {
  if (static_cast<Eigen::Index>(xd.shape(0)) != k || static_cast<Eigen::Index>(vd.shape(0)) != k ||
      static_cast<Eigen::Index>(ad.shape(0)) != k)
    throw std::invalid_argument("trajectory(t) must return x_d, xd_dot, xdd_d of the task's size " +
                                std::to_string(k));
  target.kind = projctl::kTargetExplicit;
  target.p0 = map(xd);
  target.p1 = map(vd);
  target.p2 = map(ad);
  if (!target.p0.allFinite() || !target.p1.allFinite() || !target.p2.allFinite())
    throw std::invalid_argument("trajectory(t) returned a value that is not finite (x_d, xd_dot or xdd_d)");
}

}  // namespace

void bind_controller(nb::module_& m) {
  nb::class_<projctl::LawParams>(m, "LawParams",
                                 "A control law: its name (the core's registry: paper, consistent, setpoint), the "
                                 "gains Kp, Kd (k x k), the damping, the rank tolerance, the motors' and the passive "
                                 "joints' coordinates, and the coordinates the legs share (a floating base's).")
      .def(
          "__init__",
          [](projctl::LawParams* self, const std::string& name, const Mat& Kp, const Mat& Kd, double damping,
             double rtol, const Ints& active, const Ints& passive, const Ints& hub) {
            std::vector<int> at;  // (the hub's places among the passive joints: none missing)
            if (!projctl::positions(hub, passive, at))
              throw std::invalid_argument("hub: every entry must be a passive coordinate (a floating base's)");
            new (self) projctl::LawParams{&projctl::law_named(name), Kp, Kd, damping, rtol, active, passive, {}, hub};
          },
          "name"_a, "Kp"_a, "Kd"_a, "damping"_a, "rtol"_a, "active"_a, "passive"_a, "hub"_a = Ints())
      .def_prop_ro("name", [](const projctl::LawParams& p) { return std::string(p.law->name); })
      .def_ro("Kp", &projctl::LawParams::Kp)
      .def_ro("Kd", &projctl::LawParams::Kd)
      .def_ro("damping", &projctl::LawParams::damping)
      .def_ro("rtol", &projctl::LawParams::rtol)
      .def_ro("active", &projctl::LawParams::active)
      .def_ro("passive", &projctl::LawParams::passive)
      .def_ro("hub", &projctl::LawParams::hub, "The coordinates the legs share (a floating base's): the null space's route through them.");

  nb::class_<projctl::EstimatorParams>(
      m, "EstimatorParams",
      "The passive-joint estimator (28): K_w = W^T K W (r x r), whether its feedback applies, and its jump monitor "
      "(threshold [rad], forgetting time [s]).")
      .def(
          "__init__",
          [](projctl::EstimatorParams* self, const Mat& Kw, bool dynamic, double jump_threshold, double jump_time) {
            new (self) projctl::EstimatorParams{Kw, dynamic, jump_threshold, jump_time};
          },
          "Kw"_a, "dynamic"_a, "jump_threshold"_a, "jump_time"_a)
      .def_ro("Kw", &projctl::EstimatorParams::Kw)
      .def_ro("dynamic", &projctl::EstimatorParams::dynamic)
      .def_ro("jump_threshold", &projctl::EstimatorParams::jump_threshold)
      .def_ro("jump_time", &projctl::EstimatorParams::jump_time);

  nb::class_<projctl::Target>(m, "Target",
                              "A desired task motion the core evaluates (law.hpp): kind 0 explicit values, 1 a sine, "
                              "2 a table of rows [x_d, xd_dot, xdd_d], 3 piecewise polynomials. Called with t [s], "
                              "it gives (x_d, xd_dot, xdd_d) as the controller evaluates them.")
      .def(
          "__init__",
          [](projctl::Target* self, int kind, const Vec& p0, const Vec& p1, const Vec& p2, const Vec& p3,
             const Mat& table, double t0, double h) {
            if (kind < projctl::kTargetExplicit || kind > projctl::kTargetPiecewise)
              throw std::invalid_argument("kind: not a target kind");
            new (self) projctl::Target{kind, p0, p1, p2, p3, table, t0, h};
          },
          "kind"_a, "p0"_a, "p1"_a, "p2"_a, "p3"_a, "table"_a, "t0"_a, "h"_a)
      .def_ro("kind", &projctl::Target::kind)
      .def_ro("p0", &projctl::Target::p0)
      .def_ro("p1", &projctl::Target::p1)
      .def_ro("p2", &projctl::Target::p2)
      .def_ro("p3", &projctl::Target::p3)
      .def_ro("table", &projctl::Target::table)
      .def_ro("t0", &projctl::Target::t0)
      .def_ro("h", &projctl::Target::h)
      .def(
          "__call__",
          [](const projctl::Target& target, double t) {
            Vec x, v, a;
            projctl::target_at(target, t, -1, x, v, a);
            return nb::make_tuple(owned(x), owned(v), owned(a));
          },
          "t"_a);

  nb::class_<projctl::StepOutput>(
      m, "ControlOutput",
      "One control step: the motor torque sent [N m], the law's values and the status.\n\n"
      "From ``update`` and ``torque`` the arrays are read-only views on the controller's buffers:\n"
      "valid until the controller's next call of the same entry point, which overwrites them.\n"
      "``copy()`` keeps a step (or ``.copy()`` one array).")
      .def(
          "__init__",
          [](projctl::StepOutput* self, const Vec& tau_a, const Vec& tau_par, const Vec& tau_perp, const Vec& x,
             const Vec& x_d, const Vec& q, const Vec& qdot, const Vec& phi, const Vec& qdd, double assumption1_margin,
             double actuation_margin, double task_margin, bool near_singular, bool estimator_jump) {
            // A torque made outside the projected allocation (a baseline form): status "baseline".
            auto* s = new (self) projctl::StepOutput();
            s->command.tau_a = tau_a;
            s->command.tau_perp = tau_perp;
            s->command.allocation.tau_a = tau_a;
            s->command.allocation.status = projctl::kBaseline;
            s->command.near_singular = near_singular;
            s->command.status = projctl::step_status(projctl::kBaseline, estimator_jump, near_singular);
            auto& r = s->result;
            r.law.tau_par = tau_par;
            r.law.tau_a = tau_a;
            r.law.qdd = qdd;
            r.x = x;
            r.x_d = x_d;
            r.q = q;
            r.qdot = qdot;
            r.phi = phi;
            r.law.sc[projctl::kAssumption1] = assumption1_margin;
            r.law.sc[projctl::kActuation] = actuation_margin;
            r.law.sc[projctl::kTask] = task_margin;
            r.law.sc[projctl::kJumped] = estimator_jump ? 1.0 : 0.0;
          },
          "tau_a"_a, "tau_par"_a, "tau_perp"_a, "x"_a, "x_d"_a, "q"_a, "qdot"_a, "phi"_a, "qdd"_a,
          "assumption1_margin"_a, "actuation_margin"_a, "task_margin"_a, "near_singular"_a = false,
          "estimator_jump"_a = false)
      .def_prop_ro("tau_a", [](nb::handle s) { return view(output(s).command.tau_a, s); },
                   "The motor torque sent [N m]: finite, within the limits when limits are set.")
      .def_prop_ro("contact_wrench", [](nb::handle s) { return view(output(s).command.contact_wrench, s); },
                   "The wrench each contact receives under the torque sent, as the model plans it: 6 per contact, "
                   "force [N] and moment about the sole's centre [N m] in the contact's axes (empty without "
                   "contacts).")
      .def_prop_ro("tau_par", [](nb::handle s) { return view(output(s).result.law.tau_par, s); },
                   "The tangential torque P tau (N) [N m].")
      .def_prop_ro("tau_perp", [](nb::handle s) { return view(output(s).command.tau_perp, s); },
                   "[tau_a; 0] - tau_par of the torque sent (N) [N m], eqs. (8)-(9).")
      .def_prop_ro("tau_min_norm", [](nb::handle s) { return view(output(s).result.law.tau_a, s); },
                   "The minimum-norm motor torque (15) of the law's demand [N m], before limits and friction.")
      .def_prop_ro("x", [](nb::handle s) { return view(output(s).result.x, s); }, "The task value.")
      .def_prop_ro("x_d", [](nb::handle s) { return view(output(s).result.x_d, s); }, "The desired task value.")
      .def_prop_ro("q", [](nb::handle s) { return view(output(s).result.q, s); },
                   "The configuration the law used [rad] (the estimate, from ``update``).")
      .def_prop_ro("qdot", [](nb::handle s) { return view(output(s).result.qdot, s); },
                   "The velocity the law used [rad/s].")
      .def_prop_ro("phi", [](nb::handle s) { return view(output(s).result.phi, s); },
                   "The closure residual at q [m, rad].")
      .def_prop_ro("qdd", [](nb::handle s) { return view(output(s).result.law.qdd, s); },
                   "The joint acceleration the law commands [rad/s^2] (zero for the set-point law).")
      .def_prop_ro("assumption1_margin",
                   [](const projctl::StepOutput& s) { return s.result.law.sc[projctl::kAssumption1]; },
                   "sigma_min(A_p).")
      .def_prop_ro("actuation_margin",
                   [](const projctl::StepOutput& s) { return s.result.law.sc[projctl::kActuation]; },
                   "sigma_min(Z_a).")
      .def_prop_ro("task_margin", [](const projctl::StepOutput& s) { return s.result.law.sc[projctl::kTask]; },
                   "sigma_min(Lambda P).")
      .def_prop_ro("near_singular", [](const projctl::StepOutput& s) { return s.command.near_singular; },
                   "A margin, or the product of the actuation and task margins, is below the controller's "
                   "singular_margin.")
      .def_prop_ro("runaway", [](const projctl::StepOutput& s) { return s.command.runaway; },
                   "The commanded acceleration alone would move a joint by more than 0.1 rad (or m) within one "
                   "control period: a torque out of proportion.")
      .def_prop_ro("estimator_jump", [](const projctl::StepOutput& s) { return s.result.law.sc[projctl::kJumped] > 0.5; },
                   "The passive-joint estimate has jumped since the last reset.")
      .def_prop_ro("restarted", [](const projctl::StepOutput& s) { return s.restarted; },
                   "The estimator restarted from its estimate at this step, after a gap longer than max_gap.")
      .def_prop_ro("status", [](const projctl::StepOutput& s) { return projctl::status_name(s.command.status); },
                   "The step's status: \"invalid\" first, then \"estimator-jump\", \"near-singular\", then the "
                   "allocation's.")
      .def_prop_ro(
          "allocation",
          [](nb::handle self) -> nb::object {
            const projctl::StepOutput& s = output(self);
            if (s.command.allocation.status == projctl::kBaseline) return nb::none();
            return nb::cast(&s.command.allocation, nb::rv_policy::reference_internal, self);
          },
          "The allocation's result (its own status, error and limit ratio); None for a baseline torque form.")
      .def("copy", [](const projctl::StepOutput& s) { return projctl::StepOutput(s); },
           "A step of its own, not overwritten by the controller's next call.")
      .def("__repr__", [](const projctl::StepOutput& s) {
        std::string out = "ControlOutput(status='" + std::string(projctl::status_name(s.command.status)) + "', tau_a=[";
        for (Eigen::Index i = 0; i < s.command.tau_a.size(); ++i)
          out += (i ? ", " : "") + std::to_string(s.command.tau_a(i));
        return out + "] N m)";
      });

  nb::class_<PyController>(m, "Controller",
                           "The compiled step of a controller: its law, estimator, target and actuation.")
      .def("__init__",
           [](PyController* self, std::shared_ptr<projctl::Evaluator> ev, int task_start, int task_stop) {
             new (self) PyController();
             self->ctrl = std::make_shared<projctl::Controller>(ev, task_start, task_stop, projctl::LawParams(),
                                                                projctl::EstimatorParams(), 0.0);
             self->rt = std::make_unique<projctl::RealtimeController>(self->ctrl, projctl::Target{},
                                                                      Vec::Zero(ev->nv()), 0.1);
           },
           "evaluator"_a, "task_start"_a, "task_stop"_a)
      .def("set_law", [](PyController& c, const projctl::LawParams& law) { c.ctrl->set_law(law); }, "law"_a)
      .def("set_estimator",
           [](PyController& c, const projctl::EstimatorParams& est) { c.ctrl->set_estimator(est); }, "estimator"_a)
      .def("set_singular_margin", [](PyController& c, double v) { c.ctrl->set_singular_margin(v); }, "margin"_a)
      .def("set_allocation",
           [](PyController& c, const projctl::AllocationSettings& s, Eigen::Index n) {
             c.ctrl->actuation().set_allocation(s, n);
           },
           "settings"_a, "n"_a)
      .def("set_singular_cap", [](PyController& c, const Vec& cap) { c.ctrl->actuation().set_singular_cap(cap); },
           "cap"_a)
      .def("set_period", [](PyController& c, double period) { c.ctrl->actuation().set_period(period); }, "period"_a,
           "The control period T [s] of the runaway rule (0: none).")
      .def("set_drives",
           [](PyController& c, const Vec& offset, const Vec& viscous, const Vec& coulomb, double velocity) {
             projctl::Drives d = friction_drives(viscous, coulomb, velocity);
             d.offset = offset;
             c.ctrl->actuation().set_drives(d);
           },
           "offset"_a, "viscous"_a, "coulomb"_a, "velocity"_a,
           "The encoders' offsets [rad] and the motors' friction (empty vectors: none).")
      .def("set_target", [](PyController& c, const projctl::Target& target) { c.rt->set_target(target); }, "target"_a)
      .def(
          "set_contacts",
          [](PyController& c, const projctl::ContactSet& contacts) { c.ctrl->actuation().set_contacts(contacts); },
          "contacts"_a, "The contacts whose conditions every step's allocation keeps.")
      .def(
          "compensate",
          [](const PyController& c, const Vec& tau, const Vec& qdot_a) {
            Vec out = tau;
            c.ctrl->actuation().compensate(out, qdot_a);
            return out;
          },
          "tau"_a, "qdot_a"_a, "tau + the drives' friction at qdot_a [N m], clipped to the limit.")
      .def("reset", [](PyController& c, const Vec& q_a, const Vec& qhat_p) { c.rt->reset(q_a, qhat_p); }, "q_a"_a,
           "qhat_p"_a, "Start an episode from the reading q_a [rad] and the passive estimate qhat_p [rad].")
      .def("set_state",
           [](PyController& c, const Vec& qhat, const Vec& feedforward, double monitor, bool jumped, bool started,
              double t) {
             c.rt->set_state(projctl::EstimatorState{qhat, feedforward, monitor, jumped}, started, t);
           },
           "qhat"_a, "feedforward"_a, "monitor"_a, "jumped"_a, "started"_a, "t"_a)
      .def_prop_ro("state",
                   [](const PyController& c) {
                     const auto& s = c.rt->state();
                     return nb::make_tuple(Vec(s.qhat), Vec(s.feedforward), s.monitor, s.jumped);
                   },
                   "(q_hat [rad], the feedforward [rad/s], the jump monitor [rad], jumped), copied.")
      .def_prop_ro("started", [](const PyController& c) { return c.rt->started(); })
      .def_prop_ro("time", [](const PyController& c) { return c.rt->time(); }, "The last sample's time [s].")
      .def_prop_ro("restarts", [](const PyController& c) { return c.rt->restarts(); })
      .def_prop_rw("max_gap", [](const PyController& c) { return c.rt->max_gap(); },
                   [](PyController& c, double v) { c.rt->set_max_gap(v); })
      .def(
          "update",
          [](PyController& c, double t, const In1& q_a, const In1& qdot_a) -> const projctl::StepOutput& {
            return c.rt->step(t, map(q_a), map(qdot_a));
          },
          "t"_a, "q_a"_a, "qdot_a"_a, nb::rv_policy::reference_internal,
          "One step toward the controller's compiled target: the clock, the estimator, the law, the command.")
      .def(
          "update",
          [](PyController& c, double t, const In1& q_a, const In1& qdot_a, const In1& xd, const In1& vd,
             const In1& ad) -> const projctl::StepOutput& {
            explicit_target(c.rt->target(), xd, vd, ad, c.ctrl->task_stop() - c.ctrl->task_start());
            return c.rt->step(t, map(q_a), map(qdot_a));
          },
          "t"_a, "q_a"_a, "qdot_a"_a, "x_d"_a, "xd_dot"_a, "xdd_d"_a, nb::rv_policy::reference_internal,
          "One step toward this instant's desired values (of a trajectory computed by the caller).")
      .def(
          "torque",
          [](PyController& c, double t, const In1& q, const In1& qdot, double manifold_tolerance, bool jumped)
              -> const projctl::StepOutput& { return c.rt->torque(t, map(q), map(qdot), manifold_tolerance, jumped); },
          "t"_a, "q"_a, "qdot"_a, "manifold_tolerance"_a, "jumped"_a = false, nb::rv_policy::reference_internal,
          "The step from a full state, no estimator (its own buffers).")
      .def(
          "torque",
          [](PyController& c, double t, const In1& q, const In1& qdot, double manifold_tolerance, bool jumped,
             const In1& xd, const In1& vd, const In1& ad) -> const projctl::StepOutput& {
            explicit_target(c.rt->target(), xd, vd, ad, c.ctrl->task_stop() - c.ctrl->task_start());
            return c.rt->torque(t, map(q), map(qdot), manifold_tolerance, jumped);
          },
          "t"_a, "q"_a, "qdot"_a, "manifold_tolerance"_a, "jumped"_a, "x_d"_a, "xd_dot"_a, "xdd_d"_a,
          nb::rv_policy::reference_internal);
}
