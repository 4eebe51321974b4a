// Actuation::finish: the step's status order, the near-singular cap, the friction
// compensation clipped to the limit, and the refusal of a non-finite torque.
#include <cmath>
#include <stdexcept>

#include "check.hpp"
#include "projctl/controller.hpp"

using namespace projctl;

namespace {

LawResult law_of(double b, double margin) {
  // two motors on one degree of freedom (Z_a = [1; 1] / sqrt(2)), N = 2, the motors are q
  LawResult law;
  law.Za.resize(2, 1);
  law.Za << 1.0 / std::sqrt(2.0), 1.0 / std::sqrt(2.0);
  law.b = Vec::Constant(1, b);
  law.tau_a = law.Za * law.b;  // the minimum-norm torque (15)
  law.tau_par = law.tau_a;
  law.sc.fill(0.0);
  law.sc[kAssumption1] = law.sc[kActuation] = law.sc[kTask] = margin;
  law.sc[kDemand] = std::abs(b);
  return law;
}

const std::vector<int> kActive{0, 1};

void status_order_and_cap() {
  Actuation a;
  a.set_allocation(AllocationSettings{}, 2);
  a.set_singular_margin(1e-2);
  Command c;
  a.finish(law_of(1.0, 1.0), kActive, false, Vec::Zero(2), c);
  CHECK(c.status == kOk && !c.near_singular);
  CHECK_NEAR(c.tau_a(0), 1.0 / std::sqrt(2.0), 1e-15);
  a.finish(law_of(1.0, 1e-3), kActive, false, Vec::Zero(2), c);
  CHECK(c.status == kNearSingular && c.allocation.status == kOk);
  a.finish(law_of(1.0, 1e-3), kActive, true, Vec::Zero(2), c);
  CHECK(c.status == kEstimatorJump);  // the jump comes before near-singular
  a.set_singular_cap(Vec::Constant(2, 0.1));
  a.finish(law_of(1.0, 1e-3), kActive, false, Vec::Zero(2), c);
  CHECK_NEAR(c.tau_a.cwiseAbs().maxCoeff(), 0.1, 1e-15);  // capped on a near-singular step only
  a.finish(law_of(1.0, 1.0), kActive, false, Vec::Zero(2), c);
  CHECK_NEAR(c.tau_a(0), 1.0 / std::sqrt(2.0), 1e-15);
}

void invalid_comes_first() {
  Actuation a;
  a.set_allocation(AllocationSettings{}, 2);
  Command c;
  LawResult law = law_of(1.0, 1.0);
  law.tau_a(1) = std::nan("");
  law.sc[kDemand] = INFINITY;
  a.finish(law, kActive, true, Vec::Zero(2), c);
  CHECK(c.status == kInvalid && c.tau_a.isZero(0.0));
}

void friction_is_added_and_clipped() {
  Actuation a;
  AllocationSettings s;
  s.method = Method::kBounded;
  s.limit = Vec::Constant(2, 1.0);
  a.set_allocation(s, 2);
  Drives d;
  d.viscous = Vec::Constant(2, 0.5);
  d.coulomb = Vec::Zero(2);
  a.set_drives(d);
  Command c;
  // tau_a = (0.5, 0.5) + 0.5 * (1, 2) = (1.0, 1.5) -> clipped to (1.0, 1.0): cut 0.5
  a.finish(law_of(1.0 / std::sqrt(2.0), 1.0), kActive, false, Vec::LinSpaced(2, 1.0, 2.0), c);
  CHECK_NEAR(c.tau_a(0), 1.0, 1e-15);
  CHECK_NEAR(c.tau_a(1), 1.0, 1e-15);
  CHECK(c.allocation.status == kClipped);
  CHECK_NEAR(c.allocation.tangential_error, 0.5, 1e-12);
  d.viscous = Vec::Constant(2, -1.0);
  CHECK_THROWS(a.set_drives(d));
}

}  // namespace

int main() {
  status_order_and_cap();
  invalid_comes_first();
  friction_is_added_and_clipped();
  return projctl_test::failures();
}
