// projctl._core: the allocation (projctl/allocation.hpp) and the command of a step.
#include "bindings.hpp"

#include <nanobind/ndarray.h>
#include <nanobind/stl/optional.h>
#include <nanobind/stl/string.h>
#include <nanobind/stl/tuple.h>
#include <nanobind/stl/vector.h>

#include "projctl/allocation.hpp"
#include "projctl/controller.hpp"

namespace nb = nanobind;
using namespace nb::literals;
using projctl::Vec;

namespace {

Vec or_empty(const std::optional<Vec>& v) { return v ? *v : Vec(); }

}  // namespace

void bind_allocation(nb::module_& m) {
  nb::class_<projctl::AllocationSettings>(m, "AllocationSettings",
                                          "What an allocation reads besides the demand (projctl/allocation.hpp).")
      .def(
          "__init__",
          [](projctl::AllocationSettings* self, const std::string& method, std::optional<Vec> limit,
             std::optional<Vec> weights, std::optional<Vec> signs, std::optional<Vec> floor,
             std::optional<Vec> internal, double rtol) {
            new (self) projctl::AllocationSettings{projctl::method_from_name(method), or_empty(limit),
                                                   or_empty(weights),   or_empty(signs),
                                                   or_empty(floor),     or_empty(internal),
                                                   rtol};
          },
          "method"_a = "min-norm", "limit"_a.none() = nb::none(), "weights"_a.none() = nb::none(),
          "signs"_a.none() = nb::none(), "floor"_a.none() = nb::none(), "internal"_a.none() = nb::none(),
          "rtol"_a = 1e-9)
      .def_prop_ro("method", [](const projctl::AllocationSettings& s) { return std::string(projctl::method_name(s.method)); })
      .def_ro("limit", &projctl::AllocationSettings::limit)
      .def_ro("weights", &projctl::AllocationSettings::weights)
      .def_ro("signs", &projctl::AllocationSettings::signs)
      .def_ro("floor", &projctl::AllocationSettings::floor)
      .def_ro("internal", &projctl::AllocationSettings::internal)
      .def_ro("rtol", &projctl::AllocationSettings::rtol);

  nb::class_<projctl::AllocationResult>(m, "AllocationResult", "The torque an allocation sends and what it achieves.")
      .def_prop_ro(
          "tau_a",
          [](nb::handle self) { return view(nb::inst_ptr<projctl::AllocationResult>(self)->tau_a, self); },
          "The torque [N m] (a read-only view).")
      .def_prop_ro("status", [](const projctl::AllocationResult& a) { return projctl::status_name(a.status); },
                   "\"ok\", \"limited\", \"clipped\", \"unreachable\", \"preload-unmet\" or \"invalid\".")
      .def_ro("code", &projctl::AllocationResult::status, "The status's index in projctl.core.status.STATUSES.")
      .def_prop_ro("method", [](const projctl::AllocationResult& a) { return std::string(projctl::method_name(a.method)); })
      .def_ro("tangential_error", &projctl::AllocationResult::tangential_error,
              "||Z_a^T tau_a - b|| [N m], the part of the demand not produced.")
      .def_ro("demand", &projctl::AllocationResult::demand, "||b|| = ||P tau_par|| [N m].")
      .def_ro("limit_ratio", &projctl::AllocationResult::limit_ratio, "max_i |tau_a,i| / tau_max,i (NaN without limits).")
      .def_prop_ro("clipped", [](const projctl::AllocationResult& a) { return a.status == projctl::kClipped; },
                   "The demand could not be met within the limits.")
      .def_prop_ro("relative_error",
                   [](const projctl::AllocationResult& a) { return a.demand > 0.0 ? a.tangential_error / a.demand : 0.0; },
                   "tangential_error / demand (0 when the demand is 0).");

  nb::class_<projctl::Allocator>(m, "Allocator", "The allocation of one controller, warm-started between steps.")
      .def(nb::init<const projctl::AllocationSettings&, Eigen::Index>(), "settings"_a, "n"_a)
      .def("set", &projctl::Allocator::set, "settings"_a, "n"_a)
      .def_prop_ro("settings", &projctl::Allocator::settings)
      .def(
          "solve",
          [](projctl::Allocator& a, const projctl::Mat& Za, const Vec& b, std::optional<projctl::Mat> G,
             std::optional<Vec> g) {
            projctl::AllocationResult out;
            if (G.has_value() != g.has_value()) throw std::invalid_argument("solve: give G and g together");
            if (G) {
              const projctl::Inequalities extra{*G, *g};
              a.solve(Za, b, out, nullptr, &extra);
            } else {
              a.solve(Za, b, out);
            }
            return out;
          },
          "Z_a"_a, "b"_a, "G"_a.none() = nb::none(), "g"_a.none() = nb::none(),
          "The allocation of Z_a^T tau_a = b; with G, g also G tau_a <= g [N] (a contact set's conditions).")
      .def(
          "preload_feasible",
          [](projctl::Allocator& a, const projctl::Mat& Za, const Vec& b, const Vec& signs, const Vec& floor,
             std::optional<Vec> limit) {
            Vec tau;
            const bool ok = a.preload_feasible(Za, b, signs, floor, or_empty(limit), tau);
            return std::make_tuple(ok, tau);
          },
          "Z_a"_a, "b"_a, "signs"_a, "floor"_a, "limit"_a.none() = nb::none());

  nb::class_<projctl::Actuation>(m, "Actuation",
                                 "The motor side of a step: allocation, near-singular cap, friction, refusal.")
      .def(nb::init<>())
      .def(
          "set_allocation",
          [](projctl::Actuation& a, const projctl::AllocationSettings& s, Eigen::Index n) { a.set_allocation(s, n); },
          "settings"_a, "n"_a)
      .def("set_singular_margin", &projctl::Actuation::set_singular_margin, "margin"_a)
      .def("set_singular_cap", &projctl::Actuation::set_singular_cap, "cap"_a)
      .def("set_period", &projctl::Actuation::set_period, "period"_a)
      .def(
          "set_friction",
          [](projctl::Actuation& a, const Vec& viscous, const Vec& coulomb, double velocity) {
            a.set_drives(friction_drives(viscous, coulomb, velocity));
          },
          "viscous"_a, "coulomb"_a, "velocity"_a)
      .def(
          "finish",
          [](projctl::Actuation& a, const Vec& tau_par, const Vec& tau_a, const projctl::Mat& Za, const Vec& b,
             const std::vector<double>& sc, const Vec& qdot_a, bool jumped, const std::vector<int>& active) {
            projctl::LawResult law;
            law.tau_par = tau_par;
            law.tau_a = tau_a;
            law.Za = Za;
            law.b = b;
            if (sc.size() != law.sc.size()) throw std::invalid_argument("finish: the law's scalars");
            std::copy(sc.begin(), sc.end(), law.sc.begin());
            if (qdot_a.size() != tau_a.size() || active.size() != static_cast<size_t>(tau_a.size()))
              throw std::invalid_argument("finish: qdot_a and active must have one entry per motor");
            projctl::Command out;
            a.finish(law, active, jumped, qdot_a, out);
            return out;
          },
          "tau_par"_a, "tau_a"_a, "Z_a"_a, "b"_a, "scalars"_a, "qdot_a"_a, "jumped"_a, "active"_a)
      .def(
          "compensate",
          [](const projctl::Actuation& a, const Vec& tau, const Vec& qdot_a) {
            Vec out = tau;
            const double cut = a.compensate(out, qdot_a);
            return std::make_tuple(out, cut);
          },
          "tau"_a, "qdot_a"_a);

  nb::class_<projctl::Command>(m, "Command", "What the motors get from a law's result.")
      .def_ro("tau_a", &projctl::Command::tau_a)
      .def_ro("tau_perp", &projctl::Command::tau_perp)
      .def_ro("allocation", &projctl::Command::allocation)
      .def_ro("status", &projctl::Command::status)
      .def_ro("near_singular", &projctl::Command::near_singular)
      .def_ro("runaway", &projctl::Command::runaway)
      .def_ro("contact_wrench", &projctl::Command::contact_wrench);
}
