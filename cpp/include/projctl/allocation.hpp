// The actuator-torque allocation: from the reduced demand Z_a^T tau_a = b (b = Z^T tau_par)
// to motor torques tau_a within their limits. See docs/theory.md ("Allocation") for the
// problems; every QP and LP is solved by eiquadprog's dual active-set method, and one KKT solve
// on its final active set then gives the exact solution.
#pragma once

#include <cstdint>
#include <limits>
#include <memory>
#include <string>

#include "projctl/linalg.hpp"

namespace projctl {

/// The status codes, in the order of projctl.core.status.STATUSES.
enum Status : int64_t {
  kOk = 0,
  kUnreachable = 1,
  kInvalid = 2,
  kLimited = 3,
  kClipped = 4,
  kBaseline = 5,
  kNearSingular = 6,
  kEstimatorJump = 7,
  kPreloadUnmet = 8,
  kRunaway = 9,
  kContactUnmet = 10
};

/// The name of a status code ("ok", "unreachable", ...: projctl.core.status.STATUSES).
const char* status_name(int64_t status);
/// The number of status codes.
constexpr int kStatuses = 11;
/// A control step's status: "invalid" first, then "estimator-jump", "near-singular",
/// "runaway", then the allocation's own.
inline int64_t step_status(int64_t allocation, bool jumped, bool near_singular, bool runaway = false) {
  return allocation == kInvalid ? kInvalid
         : jumped               ? kEstimatorJump
         : near_singular        ? kNearSingular
         : runaway              ? kRunaway
                                : allocation;
}

/// The allocation methods (projctl.core.allocation.METHODS, in that order).
enum class Method : int { kMinNorm = 0, kBounded = 1, kMinMax = 2, kWeighted = 3, kPreload = 4 };

/// "min-norm", "bounded", "min-max", "weighted" or "preload".
const char* method_name(Method method);
/// The method of a name; throws std::invalid_argument naming the choices.
Method method_from_name(const std::string& name);

/// What an allocation reads besides the demand. Every vector has one entry per motor, or none.
///
/// * `limit` tau_max [N m] (> 0): |tau_a,i| <= tau_max,i. Needed by bounded and preload.
/// * `weights` w [1/(N m)^2] (> 0): the norm sum_i w_i tau_a,i^2 of weighted and preload
///   (none: all 1). Refused with any other method, which would ignore them.
/// * `signs` sigma (+1 or -1) and `floor` tau_min [N m] (>= 0, below the limit): preload's
///   sigma_i tau_a,i >= tau_min,i.
/// * `internal` xi [N m]: a motor torque whose internal part (in null(P1)) is added; refused by
///   min-max.
/// * `rtol`: the rank rule's tolerance (projctl/tolerance.hpp).
struct AllocationSettings {
  Method method = Method::kMinNorm;
  Vec limit, weights, signs, floor, internal;
  double rtol = 1e-9;
};

/// Linear inequalities G tau_a <= g [N] on the motor torques (a contact set's conditions,
/// projctl/contact.hpp), which an allocation keeps besides its limits.
struct Inequalities {
  Mat G;
  Vec g;
  /// A least-squares term ||R t + s||^2 added to the allocation's objective where R has rows
  /// (the contacts' weighted wrenches, ContactSet): it chooses among the torques that produce
  /// the motion, and never changes the motion.
  Mat R;
  Vec s;
};

/// Whether t keeps G t <= g, to 1e-9 of max(1, max |g_i|) [N]; true with no rows.
bool keeps(const Inequalities& in, const VecRef& t);

/// The torque sent and what it achieves: the status (kOk, kLimited, kClipped, kUnreachable,
/// kPreloadUnmet or kInvalid), the tangential error ||Z_a^T tau_a - b|| [N m], the demand
/// ||b|| [N m], max_i |tau_a,i| / tau_max,i (NaN without limits).
struct AllocationResult {
  Vec tau_a;
  int64_t status = kOk;
  Method method = Method::kMinNorm;
  double tangential_error = 0.0, demand = 0.0;
  double limit_ratio = std::numeric_limits<double>::quiet_NaN();
};

/// Z_a (n x d) of full column rank d, certified by the caller under the rank rule (the law's
/// actuation margin above its threshold), with the factorization the law solved (15) with: its
/// QR where n > d, its LU where square. range(Z_a) and its complement are then Q's columns
/// (the identity's where square), and the minimum-norm torque Q [R^-T b; 0] (Z_a^-T b).
struct ZaFactors {
  const SmallQR* qr = nullptr;
  const SmallLU* lu = nullptr;
};

/// The allocation of one controller: its settings (validated), and its solvers' storage, kept
/// from one step to the next so that a step of unchanged shapes allocates little (each solve
/// starts afresh: the dual active-set method begins at the unconstrained minimum).
///
/// Methods (with the thin SVD Z_a = U S V^T, tau_0 = U S^-1 V^T b the minimum-norm torque (15),
/// and N an orthonormal basis of null(U^T) = null(P1), the internal torques):
/// * min-norm: tau_0 (plus the internal part of xi), clipped to the limits ("clipped");
/// * bounded: eq. (16), min ||tau_a||^2 over tau_0 + N z with |tau_a| <= tau_max;
/// * weighted: min (tau_a - xi)^T W (tau_a - xi) over the same set (the limits if any);
/// * preload: the same with sigma_i tau_a,i >= tau_min,i; where no torque keeps every floor,
///   the one of least total floor violation (an LP), "preload-unmet";
/// * min-max: min max_i |tau_a,i| / tau_max,i (an LP), then the least norm at that level.
/// Where the motion does not fit the limits: the bounded torque of least tangential error,
/// and the least norm among those ("clipped").
/// With inequalities (the contacts' conditions): min-norm, bounded and weighted keep them as
/// constraints of the same problem (min-norm as bounded: clipping would break them); where no
/// torque within the limits produces the motion and keeps them, the torque of least tangential
/// error that keeps them and the limits, the least norm among those ("contact-unmet"; where
/// none keeps them, the limits' fallback). Preload and min-max take none. A non-finite demand gives zero torque without
/// limits ("invalid"), the clipped finite part of (15) with them ("clipped"). With limits,
/// |tau_a| <= tau_max always holds exactly.
class Allocator {
 public:
  Allocator();
  /// The settings for n motors, checked (std::invalid_argument names the field and the fix).
  Allocator(const AllocationSettings& settings, Eigen::Index n);
  ~Allocator();
  Allocator(Allocator&&) noexcept;
  Allocator& operator=(Allocator&&) noexcept;
  Allocator(const Allocator&) = delete;
  Allocator& operator=(const Allocator&) = delete;

  /// Replace the settings (checked as the constructor does).
  void set(const AllocationSettings& settings, Eigen::Index n);
  const AllocationSettings& settings() const;
  Eigen::Index motors() const;

  /// The allocation of Z_a^T tau_a = b (Z_a n x d). `given`: Z_a's factorization where the
  /// caller certified its full column rank (the law's margin), in place of a thin SVD.
  /// `extra`: inequalities G tau_a <= g kept besides the limits (none: nullptr).
  void solve(const MatRef& Za, const VecRef& b, AllocationResult& out, const ZaFactors* given = nullptr,
             const Inequalities* extra = nullptr);

  /// Whether some torque of the motion Z_a^T tau_a = b keeps every sign and floor of
  /// (signs, floor) within the limit (empty: none), and the least-norm such torque [N m] (the
  /// minimum-norm torque (15) where none). Reads only `rtol` of the settings.
  bool preload_feasible(const MatRef& Za, const VecRef& b, const Vec& signs, const Vec& floor, const Vec& limit,
                        Vec& tau);

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace projctl
