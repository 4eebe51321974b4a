// The laws of the registry (cpp/src/laws/), through control_step, against their closed forms
// on a hand-built chain: N = 3 coordinates, one closure q0 = q1 (A = [1 -1 0]), motors 0 and 2,
// the task x = (q0, q2) (Lambda = [e0; e2]). Then Z = [[1,1,0]/sqrt 2, e2], Lambda Z =
// diag(1/sqrt 2, 1), A^+ = A^T / 2, and each law's acceleration and torque follow by hand.
#include <cmath>
#include <stdexcept>
#include <string>

#include "check.hpp"
#include "projctl/law.hpp"

using namespace projctl;

namespace {

struct Chain {
  Mat M{3, 3}, A{1, 3}, L{2, 3};
  Vec h{3}, g{3}, Adot{1}, qdot{3}, Ldot{2}, x{2}, xd{2}, vd{2}, ad{2};
  Chain() {
    M << 2.0, 0.3, 0.1, 0.3, 1.5, 0.2, 0.1, 0.2, 1.2;
    A << 1.0, -1.0, 0.0;
    L << 1.0, 0.0, 0.0, 0.0, 0.0, 1.0;
    h << 0.4, -0.7, 1.1;
    g << 0.2, -0.5, 0.9;
    Adot << 0.3;
    qdot << 0.5, 0.5, -0.2;
    Ldot << 0.05, -0.02;
    x << 0.1, 0.2;
    xd << 0.15, 0.1;
    vd << 0.4, 0.1;
    ad << 1.0, -2.0;
  }
  LawParams params(const std::string& name) const {
    LawParams p;
    p.law = &law_named(name);
    p.Kp = Mat::Identity(2, 2) * 40.0;
    p.Kd = Mat::Identity(2, 2) * 9.0;
    p.active = {0, 2};
    p.passive = {1};
    return p;
  }
  LawResult step(const LawParams& p) const { return control_step(M, h, g, A, Adot, qdot, L, Ldot, x, xd, vd, ad, p); }
  // w = xdd_d - Lambdadot q_dot + K_D (xd_dot - x_dot) + K_P (x_d - x), x_dot = Lambda q_dot
  Vec w() const { return ad - Ldot + 9.0 * (vd - L * qdot) + 40.0 * (xd - x); }
  // the projection onto the tangent space: Z Z^T
  Mat ZZt() const {
    Mat P(3, 3);
    P << 0.5, 0.5, 0.0, 0.5, 0.5, 0.0, 0.0, 0.0, 1.0;
    return P;
  }
};

void check_vec(const Vec& a, const Vec& b, double tol) {
  CHECK(a.size() == b.size());
  if (a.size() == b.size())
    for (Eigen::Index i = 0; i < a.size(); ++i) CHECK_NEAR(a(i), b(i), tol);
}

void test_registry() {
  CHECK(laws().size() == 3);
  for (const Law* law : laws()) CHECK(&law_named(law->name) == law);
  CHECK(LawParams{}.law == &law_named("consistent"));
  bool named = false;
  try {
    law_named("pd");
  } catch (const std::invalid_argument& e) {
    const std::string what = e.what();
    named = what.find("'paper', 'consistent', 'setpoint'") != std::string::npos && what.find("'pd'") != std::string::npos;
  }
  CHECK(named);
  CHECK(law_named("setpoint").reads_gravity && !law_named("paper").reads_gravity);
  CHECK(law_named("consistent").inverts_task_map && !law_named("paper").inverts_task_map);
}

void test_paper() {  // qdd = Lambda^+ w = (w0, 0, w1)
  const Chain c;
  const LawResult r = c.step(c.params("paper"));
  const Vec w = c.w();
  Vec qdd(3);
  qdd << w(0), 0.0, w(1);
  check_vec(r.qdd, qdd, 1e-12);
  check_vec(r.tau_par, c.ZZt() * (c.h + c.M * qdd), 1e-12);
}

void test_consistent() {
  // w' = w + Lambda A^+ Adot q_dot = w + (0.15, 0); qdd = Z (Lambda Z)^-1 w' - A^+ Adot q_dot
  // = (w0, w0 + 0.3, w1): Lambda qdd = w and A qdd = -Adot q_dot, both by hand.
  const Chain c;
  const LawResult r = c.step(c.params("consistent"));
  const Vec w = c.w();
  Vec qdd(3);
  qdd << w(0), w(0) + 0.3, w(1);
  check_vec(r.qdd, qdd, 1e-12);
  check_vec(r.tau_par, c.ZZt() * (c.h + c.M * qdd), 1e-12);
}

void test_setpoint() {  // tau = g - Lambda^T (K_D x_dot + K_P (x - x_d)), qdd = 0
  const Chain c;
  const LawResult r = c.step(c.params("setpoint"));
  const Vec tau = c.g - c.L.transpose() * (9.0 * (c.L * c.qdot) + 40.0 * (c.x - c.xd));
  check_vec(r.qdd, Vec::Zero(3), 0.0);
  check_vec(r.tau_par, c.ZZt() * tau, 1e-12);
}

}  // namespace

int main() {
  test_registry();
  test_paper();
  test_consistent();
  test_setpoint();
  return projctl_test::failures();
}
