// projctl._core: contacts (projctl/contact.hpp), the conditions on the ground's wrench and
// the affine map from the motor torques to it.
#include "bindings.hpp"

#include <nanobind/stl/string.h>
#include <nanobind/stl/vector.h>

#include "projctl/contact.hpp"

namespace nb = nanobind;
using namespace nb::literals;
using projctl::Mat;
using projctl::Vec;

void bind_contact(nb::module_& m) {
  nb::class_<projctl::Contact>(
      m, "Contact",
      "One contact: its closure rows [row, row + size), the map `wrench` (6 x size) from their multipliers to the "
      "ground's wrench on the foot (force [N], moment about the sole's centre [N m], in the contact's axes, z the "
      "ground's normal), the friction coefficient mu, the normal force's floor min_normal [N], the pyramid's faces "
      "and, for a flat foot, the sole's half sides [m] and the torsion lever [m] (|m_z| <= mu torsion f_z); weight "
      "[(N m)^2 / N^2] adds weight (|f_t|^2 + |m|^2 / l^2) to the squared torque norm the allocation minimises.")
      .def(
          "__init__",
          [](projctl::Contact* self, const std::string& name, int row, int size, const Mat& wrench, double mu,
             double min_normal, int faces, bool flat, double half_length, double half_width, double torsion,
             double weight) {
            new (self) projctl::Contact{name,        row,        size,  wrench, mu,     min_normal,
                                        half_length, half_width, faces, flat,   torsion, weight};
          },
          "name"_a, "row"_a, "size"_a, "wrench"_a, "mu"_a, "min_normal"_a, "faces"_a, "flat"_a, "half_length"_a,
          "half_width"_a, "torsion"_a = 0.0, "weight"_a = 0.0)
      .def_ro("name", &projctl::Contact::name)
      .def_ro("row", &projctl::Contact::row)
      .def_ro("size", &projctl::Contact::size)
      .def_ro("wrench", &projctl::Contact::wrench)
      .def_ro("mu", &projctl::Contact::mu)
      .def_ro("min_normal", &projctl::Contact::min_normal)
      .def_ro("faces", &projctl::Contact::faces)
      .def_ro("flat", &projctl::Contact::flat)
      .def_ro("half_length", &projctl::Contact::half_length)
      .def_ro("half_width", &projctl::Contact::half_width)
      .def_ro("torsion", &projctl::Contact::torsion)
      .def_ro("weight", &projctl::Contact::weight);

  nb::class_<projctl::ContactSet>(
      m, "ContactSet",
      "The contacts of a controller: their conditions D lambda <= e on the closure multipliers, and at each state "
      "the affine map lambda = lambda_0 + L tau_a of the constrained dynamics, as G tau_a <= g.")
      .def(nb::init<std::vector<projctl::Contact>, int>(), "contacts"_a, "r"_a)
      .def_prop_ro("contacts", &projctl::ContactSet::contacts)
      .def_prop_ro("D", &projctl::ContactSet::D, "The conditions' rows on the multipliers (conditions x r).")
      .def_prop_ro("e", &projctl::ContactSet::e, "Their bounds [N].")
      .def(
          "update",
          [](projctl::ContactSet& c, const Mat& M, const Vec& h, const Mat& A, const Vec& drift,
             const std::vector<int>& active) { c.update(M, h, A, drift, active); },
          "M"_a, "h"_a, "A"_a, "drift"_a, "active"_a,
          "The affine map at a state: M, h = C q_dot + g [N m], A, Adot q_dot and the motors' coordinates.")
      .def(
          "update_projected",
          [](projctl::ContactSet& c, const Mat& M, const Vec& h, const Mat& Z, const Mat& Bc, const Vec& qdd_p,
             const std::vector<int>& active) { c.update_projected(M, h, Z, Bc, qdd_p, active); },
          "M"_a, "h"_a, "Z"_a, "Bc"_a, "qdd_p"_a, "active"_a,
          "The same map from a null space: Z (any basis of null(A)), Bc = A^+'s columns of the contacts' rows "
          "and qdd_p = -A^+ Adot q_dot (what a controller's step uses).")
      .def_prop_ro(
          "contact_rows", &projctl::ContactSet::contact_rows, "The contacts' rows among the multipliers.")
      .def_prop_ro(
          "inequalities",
          [](const projctl::ContactSet& c) { return nb::make_tuple(c.inequalities().G, c.inequalities().g); },
          "(G, g) of the last update: the conditions as G tau_a <= g [N].")
      .def(
          "wrenches",
          [](const projctl::ContactSet& c, const Vec& tau_a) {
            Vec out;
            c.wrenches(tau_a, out);
            return out;
          },
          "tau_a"_a, "The wrenches (6 per contact) of the motor torque tau_a [N m] at the last update.")
      .def(
          "wrenches_of",
          [](const projctl::ContactSet& c, const Vec& lambda) {
            Vec out;
            c.wrenches_of(lambda, out);
            return out;
          },
          "lambda_"_a, "The wrenches (6 per contact) of the closure multipliers.")
      .def("violation", [](const projctl::ContactSet& c, const Vec& lambda) { return c.violation(lambda); },
           "lambda_"_a, "The largest violation of the conditions by the multipliers [N] (<= 0: all hold).")
      .def(
          "wrench_violation", [](const projctl::ContactSet& c, const Vec& w) { return c.wrench_violation(w); },
          "w"_a, "The largest violation of the conditions by the wrenches (6 per contact) [N] (<= 0: all hold).");
}
