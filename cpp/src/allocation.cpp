#include "projctl/allocation.hpp"

#include <algorithm>
#include <cmath>
#include <optional>
#include <stdexcept>
#include <vector>

#include <eiquadprog/eiquadprog-fast.hpp>

#include "projctl/tolerance.hpp"

namespace projctl {

namespace {

using Index = Eigen::Index;

constexpr double kInf = 1e20;       // "no bound": a bound at or beyond it is not a constraint
constexpr double kLpReg = 1e-9;     // the proximal weight that makes an LP a strictly convex QP
constexpr double kSoftReg = 1e-6;   // the same for the soft preload's LP
constexpr double kFeasTol = 1e-9;   // [N m], relative to max(1, |bound|): a solution this close is feasible

const char* const kNames[] = {"min-norm", "bounded", "min-max", "weighted", "preload"};

/// min 1/2 x^T H x + g^T x s.t. l <= C x <= u (H positive definite; |bounds| >= kInf are
/// none) by eiquadprog's Goldfarb-Idnani dual active-set method: exact on its final active
/// set, with no tolerance to tune, and preallocated for the slot's shape.
struct QpSlot {
  eiquadprog::solvers::EiquadprogFast qp;
  Index dim = -1, rows = -1;
  Vec x;
  Mat CI, CE;
  Vec ci0, ce0;
  Mat K;
  Vec rhs;
  Eigen::FullPivLU<Mat> lu;

  bool solve(const Mat& H, const Vec& g, const Mat& C, const Vec& l, const Vec& u) {
    const Index n = H.rows(), m = C.rows();
    // the finite bounds as CI x + ci0 >= 0: C_i x - l_i >= 0, u_i - C_i x >= 0
    Index k = 0;
    for (Index i = 0; i < m; ++i) k += (l(i) > -kInf) + (u(i) < kInf);
    if (dim != n || rows != k) {
      qp.reset(static_cast<size_t>(n), 0, static_cast<size_t>(k));
      qp.setMaxIter(static_cast<int>(10 * (n + k) + 10));  // (a dual active-set step adds or drops one row)
      CI.resize(k, n);
      ci0.resize(k);
      CE.resize(0, n);
      ce0.resize(0);
      dim = n;
      rows = k;
    }
    Index j = 0;
    for (Index i = 0; i < m; ++i) {
      if (l(i) > -kInf) {
        CI.row(j) = C.row(i);
        ci0(j++) = -l(i);
      }
      if (u(i) < kInf) {
        CI.row(j) = -C.row(i);
        ci0(j++) = u(i);
      }
    }
    x.resize(n);
    const auto status = qp.solve_quadprog(H, g, CE, ce0, CI, ci0, x);  // min x' H x + 2 g' x: the same minimiser
    if (status != eiquadprog::solvers::EIQUADPROG_FAST_OPTIMAL || !x.allFinite()) return false;
    refine(H, g, C, l, u);
    return violation(C, l, u, x) <= kFeasTol * scale(l, u);
  }

  /// The KKT system on the final active set, solved once more by a full-pivoting LU: the
  /// dual updates lose digits where H is tiny next to the constraints (the LPs' 1e-9 proximal
  /// weight); the exact solution on that set is kept where it stays feasible.
  void refine(const Mat& H, const Vec& g, const Mat& C, const Vec& l, const Vec& u) {
    const Index n = H.rows();
    const Index q = static_cast<Index>(qp.getActiveSetSize());
    if (q == 0) return;
    const auto& act = qp.getActiveSet();
    K.setZero(n + q, n + q);
    K.topLeftCorner(n, n) = H;
    rhs.resize(n + q);
    rhs.head(n) = -g;
    for (Index j = 0; j < q; ++j) {
      const Index i = act(j);
      K.block(n + j, 0, 1, n) = CI.row(i);
      K.block(0, n + j, n, 1) = CI.row(i).transpose();
      rhs(n + j) = -ci0(i);
    }
    lu.compute(K);
    if (!lu.isInvertible()) return;
    const Vec sol = lu.solve(rhs);
    const Vec xr = sol.head(n);
    if (xr.allFinite() && violation(C, l, u, xr) <= 1e-12 * scale(l, u)) x = xr;
  }

  static double scale(const Vec& l, const Vec& u) {
    double s = 1.0;
    for (Index i = 0; i < l.size(); ++i) {
      if (std::abs(l(i)) < kInf) s = std::max(s, std::abs(l(i)));
      if (std::abs(u(i)) < kInf) s = std::max(s, std::abs(u(i)));
    }
    return s;
  }

  static double violation(const Mat& C, const Vec& l, const Vec& u, const Vec& x) {
    const Vec cx = C * x;
    double v = 0.0;
    for (Index i = 0; i < cx.size(); ++i) v = std::max({v, l(i) - cx(i), cx(i) - u(i)});
    return std::isfinite(v) ? v : std::numeric_limits<double>::infinity();
  }
};

void check_vector(const Vec& v, Index n, const char* name, const char* fix) {
  if (v.size() != 0 && v.size() != n)
    throw std::invalid_argument(std::string("allocation ") + name + " must have one entry per motor (" +
                                std::to_string(n) + "), got " + std::to_string(v.size()) + ": " + fix);
  if (!v.allFinite())
    throw std::invalid_argument(std::string("allocation ") + name + " must be finite: " + fix);
}

}  // namespace

const char* method_name(Method method) { return kNames[static_cast<int>(method)]; }

bool keeps(const Inequalities& in, const VecRef& t) {
  if (in.G.rows() == 0) return true;
  const double tol = kFeasTol * std::max(1.0, in.g.cwiseAbs().maxCoeff());
  return (in.G * t - in.g).maxCoeff() <= tol;
}

const char* status_name(int64_t status) {
  static const char* const names[kStatuses] = {"ok",       "unreachable",   "invalid",        "limited",      "clipped",
                                               "baseline", "near-singular", "estimator-jump", "preload-unmet",
                                               "runaway",  "contact-unmet"};
  return status >= 0 && status < kStatuses ? names[status] : "unknown";
}

Method method_from_name(const std::string& name) {
  for (int i = 0; i < 5; ++i)
    if (name == kNames[i]) return static_cast<Method>(i);
  throw std::invalid_argument("allocation method must be one of min-norm, bounded, min-max, weighted, preload; got '" +
                              name + "'");
}

struct Allocator::Impl {
  AllocationSettings s;
  Index n = 0;
  // the reduced problem: Z_a's thin SVD, tau_0, N (null(P1))
  ThinSvd svd;
  SvdWork svd_work;
  Mat U, N, WN, H, C, Q, RN;
  Vec vb, beq, tau0, produced, lo, hi, base, g, l, u, t, d, wv, rs, zs, cand;
  Vec bv, tauc, top, ntop, res;  // (Allocator::solve's)
  Eigen::LLT<Mat> hllt;
  QpSlot box, soft, polish2, ls, minmax;
  Eigen::HouseholderQR<Mat> qr;
  const Inequalities* extra = nullptr;  // kept besides the bounds during one solve (none: nullptr)
  Mat CX;
  Vec lx, ux;

  /// Whether t keeps the extra inequalities (see keeps()).
  bool holds(const Vec& t) const { return extra == nullptr || keeps(*extra, t); }

  void reduce(const MatRef& Za, const VecRef& b, const ZaFactors* factors, double& reach_err) {
    const Index d = Za.cols();
    if (factors && factors->qr && factors->qr->matrix().rows() == n && factors->qr->matrix().cols() == d && n > d) {
      // Z_a = Q [R; 0] of full column rank: range(Z_a) = range(Q_1), its complement Q_2, and
      // every b reached (V is square)
      Q.setIdentity(n, n);
      factors->qr->apply_q(Q);
      U = Q.leftCols(d);
      N = Q.rightCols(n - d);
      tau0.setZero(n);
      auto head = tau0.head(d);
      head = b;
      triangular_solve(factors->qr->matrix(), Triangle::kUpperTransposed, head);
      factors->qr->apply_q(tau0);
      produced = b;
      reach_err = 0.0;
      return;
    }
    if (factors && factors->lu && factors->lu->matrix().rows() == n && d == n) {  // Z_a square, nonsingular
      U.setIdentity(n, n);
      N.resize(n, 0);
      tau0 = b;
      factors->lu->solve_transposed_in_place(tau0);
      produced = b;
      reach_err = 0.0;
      return;
    }
    thin_svd(Za, s.rtol, nullptr, svd_work, svd);
    const ThinSvd& z = svd;
    const Index k = z.rank;
    U = z.U.leftCols(k);
    vb.noalias() = z.V.leftCols(k).transpose() * b;
    produced.noalias() = z.V.leftCols(k) * vb;
    beq = vb.cwiseQuotient(z.s.head(k));
    tau0.noalias() = U * beq;
    reach_err = (b - produced).norm();
    // N: an orthonormal basis of the complement of range(U), from U's full QR
    if (k == 0) {
      N.setIdentity(n, n);
    } else if (k == n) {
      N.resize(n, 0);
    } else {
      qr.compute(U);
      Q.setIdentity(n, n);
      Q.applyOnTheLeft(qr.householderQ());
      N = Q.rightCols(n - k);
    }
  }

  /// min (t - ref)^T W (t - ref) over t = base + N z with lo <= t <= hi.
  bool internal_qp(const Vec& base_, const Vec& lo_, const Vec& hi_, const Vec* w, const Vec* ref, QpSlot& slot,
                   Vec& out) {
    const Index p = N.cols();
    if (p == 0) {
      out = base_;
      return (base_ - lo_).minCoeff() >= 0.0 && (hi_ - base_).minCoeff() >= 0.0 && holds(base_);
    }
    if (p == 1 && extra == nullptr) return internal_line(base_, lo_, hi_, w, ref, out);
    if (w)
      wv = *w;
    else
      wv.setOnes(n);
    WN = wv.asDiagonal() * N;
    H.noalias() = N.transpose() * WN;
    if (ref)
      d = base_ - *ref;
    else
      d = base_;
    g.noalias() = WN.transpose() * d;
    if (extra != nullptr && extra->R.rows() > 0) {  // + ||R (base + N z) + s||^2
      RN.noalias() = extra->R * N;
      H.noalias() += RN.transpose() * RN;
      rs = extra->s;
      rs.noalias() += extra->R * base_;
      g.noalias() += RN.transpose() * rs;
      // the unconstrained optimum, where it keeps the bounds and the inequalities (the common
      // case: feet well inside their cones), without the active-set solver
      hllt.compute(H);
      if (hllt.info() == Eigen::Success) {
        zs = hllt.solve(g);
        cand = base_;
        cand.noalias() -= N * zs;
        if ((cand - lo_).minCoeff() >= 0.0 && (hi_ - cand).minCoeff() >= 0.0 && keeps(*extra, cand)) {
          out = cand;
          return true;
        }
      }
    }
    l = lo_ - base_;
    u = hi_ - base_;
    bool ok;
    if (extra == nullptr) {
      ok = slot.solve(H, g, N, l, u);
    } else {
      // the bounds on N z, then G (base + N z) <= g
      const Index k = extra->G.rows();
      CX.resize(n + k, p);
      CX.topRows(n) = N;
      CX.bottomRows(k).noalias() = extra->G * N;
      lx.resize(n + k);
      ux.resize(n + k);
      lx.head(n) = l;
      ux.head(n) = u;
      lx.tail(k).setConstant(-kInf);
      ux.tail(k) = extra->g;
      ux.tail(k).noalias() -= extra->G * base_;
      ok = slot.solve(H, g, CX, lx, ux);
    }
    if (!ok) {
      out = base_;
      return false;
    }
    out = base_;
    out.noalias() += N * slot.x;
    out = out.cwiseMax(lo_).cwiseMin(hi_);
    return true;
  }

  /// internal_qp for one internal direction v, in closed form: the bounds cut the line
  /// base + v z to [z_lo, z_hi] (empty: infeasible); the quadratic's clamped minimiser there.
  bool internal_line(const Vec& base_, const Vec& lo_, const Vec& hi_, const Vec* w, const Vec* ref, Vec& out) {
    const auto v = N.col(0);
    double zlo = -std::numeric_limits<double>::infinity(), zhi = std::numeric_limits<double>::infinity();
    for (Index i = 0; i < n; ++i) {
      if (v(i) == 0.0) {
        if (base_(i) < lo_(i) || base_(i) > hi_(i)) {
          out = base_;
          return false;
        }
        continue;
      }
      const double a = (lo_(i) - base_(i)) / v(i), c = (hi_(i) - base_(i)) / v(i);
      zlo = std::max(zlo, std::min(a, c));
      zhi = std::min(zhi, std::max(a, c));
    }
    if (zlo > zhi) {
      out = base_;
      return false;
    }
    double num = 0.0, den = 0.0;
    for (Index i = 0; i < n; ++i) {
      const double wi = w ? (*w)(i) : 1.0;
      num += wi * v(i) * (base_(i) - (ref ? (*ref)(i) : 0.0));
      den += wi * v(i) * v(i);
    }
    const double z = std::min(std::max(-num / den, zlo), zhi);
    out = (base_ + z * v).cwiseMax(lo_).cwiseMin(hi_);
    return true;
  }

  /// argmin (t - ref)^T W (t - ref) over t = tau_0 + N z, closed form.
  void closest(const Vec* w, const Vec* ref, Vec& out) {
    const Index p = N.cols();
    out = tau0;
    if (p == 0 || (!w && !ref)) return;
    if (!w) {
      out.noalias() += N * (N.transpose() * *ref);  // N^T tau_0 = 0
      return;
    }
    WN = w->asDiagonal() * N;
    if (ref)
      d = tau0 - *ref;
    else
      d = tau0;
    H.noalias() = N.transpose() * WN;
    hllt.compute(H);
    zs.noalias() = WN.transpose() * d;
    hllt.solveInPlace(zs);
    out.noalias() -= N * zs;
  }

  /// The torque of the motion within the limits with the least total floor violation
  /// sum_i max(0, tau_min,i - sigma_i t_i) (an LP), then the closest to ref in W.
  bool soft_preload(const Vec& lim, const Vec* w, const Vec* ref, Vec& out) {
    const Index p = N.cols();
    if (p == 0) {
      out = tau0;
      return (tau0.cwiseAbs() - lim).maxCoeff() <= 0.0;
    }
    // variables (z, e): min 1^T e, e >= 0, -lim <= tau_0 + N z <= lim, sigma (tau_0 + N z) + e >= floor
    const Index nv = p + n;
    // (a proximal weight of 1e-6 [1/(N m)]: with 1e-9 the dual active-set method cycles on this
    // degenerate LP; the total violation stays within 1e-6 max(1, ||t||^2) of the LP's)
    Mat Hs = kSoftReg * Mat::Identity(nv, nv);
    Vec gs = Vec::Zero(nv);
    gs.tail(n).setOnes();
    Mat Cs = Mat::Zero(3 * n, nv);
    Vec ls(3 * n), us(3 * n);
    Cs.block(0, p, n, n).setIdentity();
    Cs.block(n, 0, n, p) = N;
    Cs.block(2 * n, 0, n, p) = s.signs.asDiagonal() * N;
    Cs.block(2 * n, p, n, n).setIdentity();
    ls << Vec::Zero(n), -lim - tau0, s.floor - s.signs.cwiseProduct(tau0);
    us << Vec::Constant(n, kInf), lim - tau0, Vec::Constant(n, kInf);
    if (!soft.solve(Hs, gs, Cs, ls, us)) {
      out = tau0;
      return false;
    }
    const Vec t1 = (tau0 + N * soft.x.head(p)).cwiseMax(-lim).cwiseMin(lim);
    // the floors met as far as the LP met them (less a hair), closest to ref
    Vec reached = s.floor.cwiseMin(s.signs.cwiseProduct(t1)) - 1e-9 * s.floor.cwiseMax(1.0);
    Vec lo2(n), hi2(n);
    for (Index i = 0; i < n; ++i) {
      lo2(i) = s.signs(i) > 0 ? reached(i) : -lim(i);
      hi2(i) = s.signs(i) > 0 ? lim(i) : -reached(i);
    }
    if (!internal_qp(tau0, lo2, hi2, w, ref, polish2, out)) out = t1;
    return true;
  }

  /// min ||Z_a^T t - b||^2 (+ 1e-10 ||t||^2) with |t| <= lim, and the extra inequalities
  /// where there are some; false where no torque keeps those (without them: cannot fail).
  bool bounded_least_squares(const MatRef& Za, const Vec& b, const Vec& lim, Vec& out) {
    Mat Hl = Za * Za.transpose();
    Hl.diagonal().array() += 1e-10;
    const Vec gl = -(Za * b);
    const Index k = extra ? extra->G.rows() : 0;
    Mat C(n + k, n);
    C.topRows(n).setIdentity();
    Vec lo(n + k), hi(n + k);
    lo.head(n) = -lim;
    hi.head(n) = lim;
    if (extra) {
      C.bottomRows(k) = extra->G;
      lo.tail(k).setConstant(-kInf);
      hi.tail(k) = extra->g;
    }
    if (ls.solve(Hl, gl, C, lo, hi)) {
      out = ls.x.cwiseMax(-lim).cwiseMin(lim);
      return true;
    }
    if (extra) return false;
    // projected gradient from 0 (feasible): cannot fail
    out.setZero(n);
    const double step = 1.0 / std::max(Hl.operatorNorm(), 1e-12);
    for (int it = 0; it < 500; ++it) out = (out - step * (Hl * out + gl)).cwiseMax(-lim).cwiseMin(lim);
    return true;
  }

  /// min level s.t. |t_i| <= level w_i over the torques of the motion; then the least norm at
  /// that level. Returns false where the LP fails.
  bool min_max(const Vec& w, double& level, Vec& out) {
    const Index p = N.cols();
    if (p == 0) {
      out = tau0;
      level = tau0.cwiseAbs().cwiseQuotient(w).maxCoeff();
      return true;
    }
    // variables (z, level): N z - w level <= -tau_0, -N z - w level <= tau_0, and
    // 0 <= level <= level(tau_0) (a bounded set, which holds the feasible point (0, level(tau_0)))
    const Index nv = p + 1;
    const double level0 = tau0.cwiseAbs().cwiseQuotient(w).maxCoeff();
    Mat Hm = kLpReg * Mat::Identity(nv, nv);
    Vec gm = Vec::Zero(nv);
    gm(p) = 1.0;
    Mat Cm = Mat::Zero(2 * n + 1, nv);
    Cm.topLeftCorner(n, p) = N;
    Cm.block(0, p, n, 1) = -w;
    Cm.block(n, 0, n, p) = -N;
    Cm.block(n, p, n, 1) = -w;
    Cm(2 * n, p) = 1.0;
    Vec lm = Vec::Constant(2 * n + 1, -kInf), um(2 * n + 1);
    um << -tau0, tau0, level0;
    lm(2 * n) = 0.0;
    // (every z is a torque of the motion: the level of the solver's z bounds the optimum,
    // whether or not it reports the LP solved)
    minmax.solve(Hm, gm, Cm, lm, um);
    if (!minmax.x.allFinite()) {
      out = tau0;
      level = std::numeric_limits<double>::infinity();
      return false;
    }
    const Vec t1 = tau0 + N * minmax.x.head(p);
    level = t1.cwiseAbs().cwiseQuotient(w).maxCoeff();
    const Vec cap = w * (level * (1.0 + 1e-9)) + Vec::Constant(n, 1e-12);
    if (!internal_qp(tau0, -cap, cap, nullptr, nullptr, box, out)) out = t1;
    return true;
  }
};

Allocator::Allocator() : impl_(std::make_unique<Impl>()) {}
Allocator::Allocator(const AllocationSettings& settings, Eigen::Index n) : Allocator() { set(settings, n); }
Allocator::~Allocator() = default;
Allocator::Allocator(Allocator&&) noexcept = default;
Allocator& Allocator::operator=(Allocator&&) noexcept = default;

void Allocator::set(const AllocationSettings& s, Eigen::Index n) {
  const char* name = method_name(s.method);
  const std::string m = std::string("allocation='") + name + "'";
  if (!(s.rtol > 0.0) || !std::isfinite(s.rtol))
    throw std::invalid_argument("allocation rtol must be a positive number");
  check_vector(s.limit, n, "limit", "give one positive torque limit [N m] per motor, or none");
  if (s.limit.size() && !(s.limit.minCoeff() > 0.0))
    throw std::invalid_argument("allocation limit must be > 0 [N m] for every motor");
  const bool needs_limit = s.method == Method::kBounded || s.method == Method::kPreload;
  if (needs_limit && s.limit.size() == 0)
    throw std::invalid_argument(m + " needs torque limits: pass torque_limit (or use allocation='min-norm')");
  check_vector(s.weights, n, "weights", "give one positive weight [1/(N m)^2] per motor, or none");
  if (s.weights.size()) {
    if (s.method != Method::kWeighted && s.method != Method::kPreload)
      throw std::invalid_argument(m + " reads no weights: use allocation='weighted' or 'preload', or drop the weights");
    if (!(s.weights.minCoeff() > 0.0))
      throw std::invalid_argument("allocation weights must be > 0 for every motor");
  }
  check_vector(s.internal, n, "internal preload", "give one torque [N m] per motor, or none");
  if (s.internal.size() && s.method == Method::kMinMax)
    throw std::invalid_argument("allocation='min-max' takes no internal preload: drop it, or use 'weighted'");
  check_vector(s.signs, n, "preload signs", "give +1 or -1 per motor");
  check_vector(s.floor, n, "preload floor", "give one floor >= 0 [N m] per motor");
  if (s.method == Method::kPreload) {
    if (s.signs.size() == 0 || s.floor.size() == 0)
      throw std::invalid_argument(m + " needs a preload: signs (+1 or -1 per motor) and a floor [N m]");
    for (Index i = 0; i < n; ++i) {
      if (s.signs(i) != 1.0 && s.signs(i) != -1.0)
        throw std::invalid_argument("preload signs must be +1 or -1, one per motor");
      if (!(s.floor(i) >= 0.0)) throw std::invalid_argument("preload floor must be >= 0 [N m] for every motor");
      if (!(s.floor(i) < s.limit(i)))
        throw std::invalid_argument("preload floor must lie below the torque limit of every motor: lower the floor "
                                    "or raise torque_limit");
    }
  } else if (s.signs.size() || s.floor.size()) {
    throw std::invalid_argument(m + " reads no preload: use allocation='preload', or drop the preload");
  }
  const Index previous = impl_->n;
  impl_->s = s;
  impl_->n = n;
  if (previous != n) impl_->svd_work = SvdWork();
}

const AllocationSettings& Allocator::settings() const { return impl_->s; }
Eigen::Index Allocator::motors() const { return impl_->n; }

void Allocator::solve(const MatRef& Za, const VecRef& b_in, AllocationResult& out, const ZaFactors* given,
                      const Inequalities* extra) {
  Impl& I = *impl_;
  const Index n = I.n;
  const AllocationSettings& s = I.s;
  if (Za.rows() != n || b_in.size() != Za.cols())
    throw std::invalid_argument("allocation: Z_a must have one row per motor and b one entry per column of Z_a");
  if (extra != nullptr && extra->G.rows() == 0) extra = nullptr;
  if (extra != nullptr) {
    if (extra->G.cols() != n || extra->g.size() != extra->G.rows())
      throw std::invalid_argument("allocation: the inequalities G tau_a <= g need one column of G per motor");
    if (s.method == Method::kPreload || s.method == Method::kMinMax)
      throw std::invalid_argument(std::string("allocation='") + method_name(s.method) +
                                  "' keeps no contacts: use 'min-norm', 'bounded' or 'weighted'");
    if (!(extra->G.allFinite() && extra->g.allFinite())) extra = nullptr;  // (the step is refused below)
  }
  struct Reset {
    Impl& impl;
    ~Reset() { impl.extra = nullptr; }
  } reset{I};
  I.extra = extra;
  out.method = s.method;
  const bool has_lim = s.limit.size() > 0;
  const Vec& lim = s.limit;
  Vec& b = I.bv;  // (kept buffers: a warm step allocates nothing)
  b = b_in;
  out.demand = b.norm();
  double reach_err = 0.0;
  bool finite_in = Za.allFinite() && b.allFinite();
  if (finite_in) {
    I.reduce(Za, b, given, reach_err);
    finite_in = I.tau0.allFinite();
  }
  if (!finite_in || !std::isfinite(out.demand)) {
    // A non-finite demand: nothing sensible to send. Within limits, the clipped finite part
    // of (15); without, zero torque.
    if (has_lim) {
      Vec t0 = finite_in ? I.tau0 : Vec::Zero(n);
      for (Index i = 0; i < n; ++i)
        if (!std::isfinite(t0(i))) t0(i) = 0.0;
      out.tau_a = t0.cwiseMax(-lim).cwiseMin(lim);
      out.status = kClipped;
      out.limit_ratio = out.tau_a.cwiseAbs().cwiseQuotient(lim).maxCoeff();
    } else {
      out.tau_a.setZero(n);
      out.status = kInvalid;
      out.limit_ratio = std::numeric_limits<double>::quiet_NaN();
    }
    out.tangential_error = std::numeric_limits<double>::infinity();
    return;
  }
  const bool unreachable = !is_exact(reach_err, out.demand);
  if (unreachable) b = I.produced;
  int64_t status = unreachable ? kUnreachable : kOk;
  const int64_t exact = unreachable ? kUnreachable : -1;  // the status of an exact torque, if not its own
  const bool reads_w = s.method == Method::kWeighted || s.method == Method::kPreload;
  const Vec* w = reads_w && s.weights.size() ? &s.weights : nullptr;
  const Vec* ref = s.method != Method::kMinMax && s.internal.size() ? &s.internal : nullptr;
  Vec& tau_c = I.tauc;
  I.closest(w, ref, tau_c);
  Vec& tau = out.tau_a;
  auto fallback = [&]() {
    // The motion does not fit the limits: the bounded torque of least tangential error, and
    // the least norm among those (the same tangential torque).
    Vec t1;
    I.bounded_least_squares(Za, b, lim, t1);
    const Vec base = I.U * (I.U.transpose() * t1);
    if (!I.internal_qp(base, -lim, lim, nullptr, nullptr, I.box, tau)) tau = t1;
  };
  auto fits = [&](const Vec& t) { return (t.cwiseAbs() - lim).maxCoeff() <= 0.0; };
  if (extra != nullptr) {  // (preload and min-max were refused above)
    // The contacts' conditions are constraints of the same problem; min-norm is bounded here
    // (clipping would break them), and without limits the bounds are none.
    Vec& top = I.top;
    if (has_lim)
      top = lim;
    else
      top.setConstant(n, kInf);
    Vec& ntop = I.ntop;
    ntop = -top;
    const bool weighted = extra->R.rows() > 0;  // (then the closest torque is not the optimum)
    if (!weighted && (!has_lim || fits(tau_c)) && I.holds(tau_c)) {
      tau = tau_c;
    } else if (I.internal_qp(I.tau0, ntop, top, w, ref, I.box, tau)) {
      if (has_lim && (tau.cwiseAbs() - lim * (1.0 - kExactRtol)).maxCoeff() >= 0.0)
        status = exact >= 0 ? exact : kLimited;
    } else {
      // No torque within the limits produces the motion and keeps the contacts: the closest
      // motion that keeps them (least tangential error), the least norm among those.
      status = kContactUnmet;
      Vec t1;
      if (I.bounded_least_squares(Za, b, top, t1)) {
        const Vec base = I.U * (I.U.transpose() * t1);
        Vec t2;
        if (I.internal_qp(base, ntop, top, nullptr, nullptr, I.box, t2) && I.holds(t2))
          tau = t2;
        else
          tau = t1;
      } else {
        // no torque keeps them at all: the limits' own fallback
        I.extra = nullptr;
        if (has_lim)
          fallback();
        else
          tau = I.tau0;
      }
    }
  } else {
  switch (s.method) {
    case Method::kMinNorm:
      tau = tau_c;
      if (has_lim && !fits(tau)) {
        tau = tau.cwiseMax(-lim).cwiseMin(lim);
        status = kClipped;
      }
      break;
    case Method::kBounded:
    case Method::kWeighted:
      if (!has_lim || fits(tau_c)) {
        tau = tau_c;
      } else if (I.internal_qp(I.tau0, -lim, lim, w, ref, I.box, tau)) {
        status = exact >= 0 ? exact : kLimited;
      } else {
        status = kClipped;
        fallback();
      }
      break;
    case Method::kPreload: {
      Vec lo(n), hi(n);
      for (Index i = 0; i < n; ++i) {
        lo(i) = s.signs(i) > 0 ? s.floor(i) : -lim(i);
        hi(i) = s.signs(i) > 0 ? lim(i) : -s.floor(i);
      }
      if ((tau_c - lo).minCoeff() >= 0.0 && (hi - tau_c).minCoeff() >= 0.0) {
        tau = tau_c;
      } else if (!I.internal_qp(I.tau0, lo, hi, w, ref, I.box, tau)) {
        if (I.soft_preload(lim, w, ref, tau)) {
          status = exact >= 0 ? exact : kPreloadUnmet;
        } else {
          status = kClipped;
          fallback();
        }
      }
      if ((status == kOk || status == kUnreachable) && (tau.cwiseAbs() - lim * (1.0 - kExactRtol)).maxCoeff() >= 0.0)
        status = exact >= 0 ? exact : kLimited;
      break;
    }
    case Method::kMinMax: {
      const Vec wl = has_lim ? lim : Vec::Ones(n);
      double level = 0.0;
      if (!I.min_max(wl, level, tau)) tau = I.tau0;
      if (has_lim && level > 1.0 + kExactRtol) {
        status = kClipped;
        fallback();
      } else if (has_lim && level > 1.0 - kExactRtol) {
        status = exact >= 0 ? exact : kLimited;
      }
      break;
    }
  }
  }
  // A torque that no longer produces the demand in floating point (a finite but huge internal
  // preload without a limit: its rounding alone, eps ||tau||, swamps b) is no more a torque to
  // send than a NaN: the exact statuses promise Z_a^T tau = b to 1e-6 of the demand.
  const bool exact_status = status == kOk || status == kLimited;
  auto produced_error = [&]() {  // ||Z_a^T tau - b|| (into a kept buffer)
    I.res.noalias() = Za.transpose() * tau;
    I.res -= b;
    return I.res.stableNorm();
  };
  const bool swamped = tau.allFinite() && exact_status && !unreachable && !(produced_error() <= 1e-6 * out.demand + 1e-9);
  if (!tau.allFinite() || swamped) {
    if (has_lim) {
      Vec t0 = I.tau0;
      for (Index i = 0; i < n; ++i)
        if (!std::isfinite(t0(i))) t0(i) = 0.0;
      tau = t0;
      status = kClipped;
    } else {
      tau.setZero(n);
      status = kInvalid;
    }
  }
  if (has_lim) tau = tau.cwiseMax(-lim).cwiseMin(lim);
  // the produced error and the unproducible part are orthogonal
  const double produced_err = produced_error();
  out.tangential_error = std::hypot(produced_err, unreachable ? reach_err : 0.0);
  if (status == kInvalid) out.tangential_error = std::numeric_limits<double>::infinity();
  out.status = status;
  out.limit_ratio = has_lim ? tau.cwiseAbs().cwiseQuotient(lim).maxCoeff() : std::numeric_limits<double>::quiet_NaN();
}

bool Allocator::preload_feasible(const MatRef& Za, const VecRef& b, const Vec& signs, const Vec& floor,
                                 const Vec& limit, Vec& tau) {
  Impl& I = *impl_;
  if (Za.rows() != I.n || b.size() != Za.cols() || signs.size() != I.n || floor.size() != I.n ||
      (limit.size() != 0 && limit.size() != I.n))
    throw std::invalid_argument("preload_feasible: Z_a, signs, floor and limit must have one row or entry per motor");
  double reach_err = 0.0;
  I.reduce(Za, b, nullptr, reach_err);
  Vec lo(I.n), hi(I.n);
  for (Index i = 0; i < I.n; ++i) {
    const double top = limit.size() ? limit(i) : kInf;
    lo(i) = signs(i) > 0 ? floor(i) : -top;
    hi(i) = signs(i) > 0 ? top : -floor(i);
  }
  return I.internal_qp(I.tau0, lo, hi, nullptr, nullptr, I.box, tau);
}

}  // namespace projctl
