// Contacts: the conditions on a wrench against their closed forms (the pyramid exact along
// the axes and inscribed between them, the floor, the centre of pressure, the yaw moment),
// the affine map of a point mass held by the ground (lambda = h - tau), and the allocation
// that keeps inequalities (a closed form of two motors on one degree of freedom), and the
// contacts' weighted wrench term in that allocation (closed forms, with and without an
// active inequality).
#include <cmath>
#include <stdexcept>

#include "check.hpp"
#include "projctl/allocation.hpp"
#include "projctl/contact.hpp"

using namespace projctl;

namespace {

ContactSet flat_foot() {
  Contact c;
  c.name = "foot";
  c.row = 0;
  c.size = 6;
  c.wrench = Mat::Identity(6, 6);
  c.mu = 0.5;
  c.min_normal = 1.0;
  c.half_length = 0.1;
  c.half_width = 0.05;
  c.faces = 8;
  c.flat = true;
  c.torsion = 0.02;
  return ContactSet({c}, 6);
}

Vec wrench(double fx, double fy, double fz, double mx = 0, double my = 0, double mz = 0) {
  Vec w(6);
  w << fx, fy, fz, mx, my, mz;
  return w;
}

void conditions() {
  const ContactSet s = flat_foot();
  CHECK(s.conditions() == 8 + 1 + 4 + 2);
  CHECK(s.wrench_violation(wrench(0, 0, 10)) < 0.0);
  // along an axis the pyramid is the cone: |f_x| <= mu f_z exactly
  CHECK(s.wrench_violation(wrench(0.5 * 10 * 0.9999, 0, 10)) < 0.0);
  CHECK(s.wrench_violation(wrench(0, -0.5 * 10 * 1.0001, 10)) > 0.0);
  // with 8 faces the vertices lie every 45 degrees (exact there) and the faces between them
  // are at mu f_z cos(pi/8), along their normals at 22.5 degrees
  const double pi = 3.14159265358979323846;
  const double reach = 0.5 * 10 * std::cos(pi / 8);
  const double c = std::cos(pi / 8), sn = std::sin(pi / 8), d = 1.0 / std::sqrt(2.0);
  CHECK(s.wrench_violation(wrench(0.999 * 5 * d, 0.999 * 5 * d, 10)) < 0.0);
  CHECK(s.wrench_violation(wrench(1.001 * 5 * d, 1.001 * 5 * d, 10)) > 0.0);
  CHECK(s.wrench_violation(wrench(0.999 * reach * c, 0.999 * reach * sn, 10)) < 0.0);
  CHECK(s.wrench_violation(wrench(1.001 * reach * c, 1.001 * reach * sn, 10)) > 0.0);
  CHECK(s.wrench_violation(wrench(0, 0, 0.9)) > 0.0);  // the floor f_z >= 1 N
  CHECK_NEAR(s.wrench_violation(wrench(0, 0, 0.9)), 0.1, 1e-15);
  // the centre of pressure: |m_y| <= 0.1 f_z, |m_x| <= 0.05 f_z
  CHECK(s.wrench_violation(wrench(0, 0, 10, 0, 0.99)) < 0.0);
  CHECK(s.wrench_violation(wrench(0, 0, 10, 0, -1.01)) > 0.0);
  CHECK(s.wrench_violation(wrench(0, 0, 10, 0.49, 0)) < 0.0);
  CHECK(s.wrench_violation(wrench(0, 0, 10, 0.51, 0)) > 0.0);
  // the yaw moment: |m_z| <= mu torsion f_z = 0.1 N m
  CHECK(s.wrench_violation(wrench(0, 0, 10, 0, 0, 0.099)) < 0.0);
  CHECK(s.wrench_violation(wrench(0, 0, 10, 0, 0, -0.101)) > 0.0);
  bool refused = false;
  try {
    Contact bad;
    bad.name = "bad";
    bad.size = 6;
    bad.wrench = Mat::Identity(6, 6);
    bad.faces = 6;
    ContactSet({bad}, 6);
  } catch (const std::invalid_argument&) {
    refused = true;
  }
  CHECK(refused);
}

// A point foot whose multipliers are its force (a point mass held by the ground).
Contact point_foot(double weight = 0.0) {
  Contact c;
  c.name = "point";
  c.size = 3;
  c.wrench = Mat::Zero(6, 3);
  c.wrench.topRows(3).setIdentity();
  c.mu = 0.8;
  c.weight = weight;
  return c;
}

void point_mass_on_the_ground() {
  // M qdd + h = tau + lambda, qdd = 0 (A = I): lambda = h - tau, for every tau
  ContactSet s({point_foot()}, 3);
  const Mat M = 2.0 * Mat::Identity(3, 3);
  Vec h(3);
  h << 0.0, 0.0, 2.0 * 9.81;
  s.update(M, h, Mat::Identity(3, 3), Vec::Zero(3), {0, 1, 2});
  Vec tau(3);
  tau << 1.0, -2.0, 3.0;
  Vec w;
  s.wrenches(tau, w);
  CHECK_NEAR(w(0), -1.0, 1e-12);
  CHECK_NEAR(w(1), 2.0, 1e-12);
  CHECK_NEAR(w(2), 2.0 * 9.81 - 3.0, 1e-12);
  // G tau <= g is the conditions on h - tau
  const auto& in = s.inequalities();
  const Vec lhs = in.G * tau - in.g;
  const Vec direct = s.D() * (h - tau) - s.e();
  CHECK((lhs - direct).cwiseAbs().maxCoeff() < 1e-12);
}

void allocation_keeps_inequalities() {
  // two motors on one degree of freedom, Z_a = [1; 1] / sqrt(2), demand b: the minimum norm
  // torque is (b, b) / sqrt(2); with tau_1 <= 0.1 it is (0.1, sqrt(2) b - 0.1)
  Allocator alloc(AllocationSettings{}, 2);
  Mat Za(2, 1);
  Za << 1.0 / std::sqrt(2.0), 1.0 / std::sqrt(2.0);
  const double b = 1.0;
  Inequalities one{Mat(1, 2), Vec::Constant(1, 0.1)};
  one.G << 1.0, 0.0;
  AllocationResult out;
  alloc.solve(Za, Vec::Constant(1, b), out, nullptr, &one);
  CHECK(out.status == kOk);
  CHECK_NEAR(out.tau_a(0), 0.1, 1e-12);
  CHECK_NEAR(out.tau_a(1), std::sqrt(2.0) * b - 0.1, 1e-12);
  // both capped at 0.1: the motion cannot be made; the closest that keeps them is (0.1, 0.1)
  Inequalities both{Mat::Identity(2, 2), Vec::Constant(2, 0.1)};
  alloc.solve(Za, Vec::Constant(1, b), out, nullptr, &both);
  CHECK(out.status == kContactUnmet);
  CHECK_NEAR(out.tau_a(0), 0.1, 1e-9);
  CHECK_NEAR(out.tau_a(1), 0.1, 1e-9);
  CHECK_NEAR(out.tangential_error, b - 0.2 / std::sqrt(2.0), 1e-9);
}

void weighted_wrench() {
  // the point mass with weight 4: R tau + s = 2 (f_x, f_y) = 2 (h - tau) over x and y
  ContactSet s({point_foot(4.0)}, 3);
  Vec h(3);
  h << 0.5, -1.0, 2.0 * 9.81;
  s.update(2.0 * Mat::Identity(3, 3), h, Mat::Identity(3, 3), Vec::Zero(3), {0, 1, 2});
  const auto& in = s.inequalities();
  CHECK(in.R.rows() == 2 && in.R.cols() == 3);
  Mat R(2, 3);
  R << -2.0, 0.0, 0.0, 0.0, -2.0, 0.0;
  CHECK((in.R - R).cwiseAbs().maxCoeff() < 1e-12);
  CHECK_NEAR(in.s(0), 1.0, 1e-12);
  CHECK_NEAR(in.s(1), -2.0, 1e-12);
  // two motors on one degree of freedom, t_1 + t_2 = sqrt(2) b: min |t|^2 + t_1^2 has
  // 2 t_1 = t_2, t = (sqrt(2) / 3, 2 sqrt(2) / 3) b (the unconstrained optimum)
  Allocator alloc(AllocationSettings{}, 2);
  Mat Za(2, 1);
  Za << 1.0 / std::sqrt(2.0), 1.0 / std::sqrt(2.0);
  Inequalities loose{Mat::Identity(2, 2), Vec::Constant(2, 10.0), Mat(1, 2), Vec::Zero(1)};
  loose.R << 1.0, 0.0;
  AllocationResult out;
  alloc.solve(Za, Vec::Constant(1, 1.0), out, nullptr, &loose);
  CHECK(out.status == kOk);
  CHECK_NEAR(out.tau_a(0), std::sqrt(2.0) / 3.0, 1e-12);
  CHECK_NEAR(out.tau_a(1), 2.0 * std::sqrt(2.0) / 3.0, 1e-12);
  // with t_2 <= 0.8 (active): t = (sqrt(2) - 0.8, 0.8), the active-set solver's answer
  Inequalities tight = loose;
  tight.g(1) = 0.8;
  alloc.solve(Za, Vec::Constant(1, 1.0), out, nullptr, &tight);
  CHECK(out.status == kOk);
  CHECK_NEAR(out.tau_a(0), std::sqrt(2.0) - 0.8, 1e-9);
  CHECK_NEAR(out.tau_a(1), 0.8, 1e-9);
}

}  // namespace

int main() {
  conditions();
  point_mass_on_the_ground();
  allocation_keeps_inequalities();
  weighted_wrench();
  return projctl_test::failures();
}
