// The Allocator against hand-derived closed forms (projctl/allocation.hpp).
#include <cmath>
#include <stdexcept>

#include "check.hpp"
#include "projctl/allocation.hpp"

using projctl::AllocationResult;
using projctl::AllocationSettings;
using projctl::Allocator;
using projctl::Mat;
using projctl::Method;
using projctl::Vec;

namespace {

// Two motors driving one degree of freedom equally: Z_a = [1; 1] / sqrt(2), so the motion
// asks t1 + t2 = sqrt(2) b, and the internal torques are (1, -1) / sqrt(2).
Mat two_motors() {
  Mat Za(2, 1);
  Za << 1.0 / std::sqrt(2.0), 1.0 / std::sqrt(2.0);
  return Za;
}

Vec vec(std::initializer_list<double> v) {
  Vec out(static_cast<Eigen::Index>(v.size()));
  Eigen::Index i = 0;
  for (double x : v) out(i++) = x;
  return out;
}

void min_norm_is_the_pseudo_inverse() {
  // square Z_a: tau = Z_a^-T b
  Mat Za(2, 2);
  Za << 0.6, 0.0, 0.0, 0.8;
  Allocator a(AllocationSettings{}, 2);
  AllocationResult r;
  a.solve(Za, vec({1.2, 1.6}), r);
  CHECK(r.status == projctl::kOk);
  CHECK_NEAR(r.tau_a(0), 2.0, 1e-12);
  CHECK_NEAR(r.tau_a(1), 2.0, 1e-12);
  // redundant: the equal split t1 = t2 = b / sqrt(2)
  Allocator b(AllocationSettings{}, 2);
  b.solve(two_motors(), vec({std::sqrt(2.0)}), r);
  CHECK_NEAR(r.tau_a(0), 1.0, 1e-12);
  CHECK_NEAR(r.tau_a(1), 1.0, 1e-12);
}

void bounded_moves_the_load_to_the_free_motor() {
  // t1 + t2 = 2 with |t1| <= 0.5: the least norm puts t1 on its limit, t2 = 1.5
  AllocationSettings s;
  s.method = Method::kBounded;
  s.limit = vec({0.5, 3.0});
  Allocator a(s, 2);
  AllocationResult r;
  a.solve(two_motors(), vec({std::sqrt(2.0)}), r);
  CHECK(r.status == projctl::kLimited);
  CHECK_NEAR(r.tau_a(0), 0.5, 1e-12);
  CHECK_NEAR(r.tau_a(1), 1.5, 1e-12);
  CHECK(r.tangential_error < 1e-12);
  // the motion does not fit (t1 + t2 = 4 > 0.5 + 3): clipped at both limits
  a.solve(two_motors(), vec({4.0 / std::sqrt(2.0)}), r);
  CHECK(r.status == projctl::kClipped);
  CHECK_NEAR(r.tau_a(0), 0.5, 1e-9);
  CHECK_NEAR(r.tau_a(1), 3.0, 1e-9);
  CHECK_NEAR(r.tangential_error, 0.5 / std::sqrt(2.0), 1e-9);
}

void min_max_spreads_in_proportion_to_the_limits() {
  // t1 + t2 = 3 with limits (1, 2): the least max ratio has t1 / 1 = t2 / 2, t = (1, 2)
  AllocationSettings s;
  s.method = Method::kMinMax;
  s.limit = vec({1.0, 2.0});
  Allocator a(s, 2);
  AllocationResult r;
  a.solve(two_motors(), vec({3.0 / std::sqrt(2.0)}), r);
  CHECK_NEAR(r.tau_a(0), 1.0, 1e-8);
  CHECK_NEAR(r.tau_a(1), 2.0, 1e-8);
  CHECK_NEAR(r.limit_ratio, 1.0, 1e-8);
}

void weighted_shares_by_the_weights() {
  // min w1 t1^2 + w2 t2^2 s.t. t1 + t2 = c: t_i = c (1 / w_i) / (1 / w1 + 1 / w2)
  AllocationSettings s;
  s.method = Method::kWeighted;
  s.weights = vec({1.0, 3.0});
  Allocator a(s, 2);
  AllocationResult r;
  a.solve(two_motors(), vec({2.0 / std::sqrt(2.0)}), r);
  CHECK_NEAR(r.tau_a(0), 1.5, 1e-12);
  CHECK_NEAR(r.tau_a(1), 0.5, 1e-12);
}

void preload_keeps_the_signs() {
  // t1 + t2 = 0.2 with t1 >= 0.5 and t2 <= -0.5 (limits 2): t2 <= -0.5 forces
  // t1 = 0.2 - t2 >= 0.7, and the least norm is t2 = -0.5, t1 = 0.7.
  AllocationSettings s;
  s.method = Method::kPreload;
  s.limit = vec({2.0, 2.0});
  s.signs = vec({1.0, -1.0});
  s.floor = vec({0.5, 0.5});
  Allocator a(s, 2);
  AllocationResult r;
  a.solve(two_motors(), vec({0.2 / std::sqrt(2.0)}), r);
  CHECK(r.status == projctl::kOk || r.status == projctl::kLimited);
  CHECK_NEAR(r.tau_a(0), 0.7, 1e-12);
  CHECK_NEAR(r.tau_a(1), -0.5, 1e-12);
}

void a_non_finite_demand_sends_nothing_unchecked() {
  Allocator a(AllocationSettings{}, 2);
  AllocationResult r;
  a.solve(two_motors(), vec({std::nan("")}), r);
  CHECK(r.status == projctl::kInvalid);
  CHECK(r.tau_a.isZero(0.0));
  AllocationSettings s;
  s.method = Method::kBounded;
  s.limit = vec({1.0, 1.0});
  Allocator b(s, 2);
  b.solve(two_motors(), vec({INFINITY}), r);
  CHECK(r.status == projctl::kClipped);
  CHECK(r.tau_a.allFinite() && r.tau_a.cwiseAbs().maxCoeff() <= 1.0);
}

void bad_settings_are_refused() {
  AllocationSettings s;
  s.method = Method::kBounded;
  CHECK_THROWS(Allocator(s, 2));  // no limit
  s.limit = vec({1.0, -1.0});
  CHECK_THROWS(Allocator(s, 2));  // a negative limit
  s.limit = vec({1.0, 1.0});
  s.weights = vec({1.0, 1.0});
  CHECK_THROWS(Allocator(s, 2));  // weights that bounded would ignore
  s.method = Method::kWeighted;
  s.weights = vec({1.0, std::nan("")});
  CHECK_THROWS(Allocator(s, 2));
  s.weights = Vec();
  s.method = Method::kPreload;
  s.signs = vec({1.0, 0.0});
  s.floor = vec({0.1, 0.1});
  CHECK_THROWS(Allocator(s, 2));  // a sign of 0
  s.signs = vec({1.0, -1.0});
  s.floor = vec({0.1, 1.5});
  CHECK_THROWS(Allocator(s, 2));  // a floor above the limit
  CHECK_THROWS(projctl::method_from_name("fastest"));
}

}  // namespace

int main() {
  min_norm_is_the_pseudo_inverse();
  bounded_moves_the_load_to_the_free_motor();
  min_max_spreads_in_proportion_to_the_limits();
  weighted_shares_by_the_weights();
  preload_keeps_the_signs();
  a_non_finite_demand_sends_nothing_unchecked();
  bad_settings_are_refused();
  return projctl_test::failures();
}
