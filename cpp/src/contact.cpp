#include "projctl/contact.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>

namespace projctl {

namespace {

using Index = Eigen::Index;

constexpr double kPi = 3.14159265358979323846;

/// The rows C w <= c of one contact's conditions on its wrench w = (f, m) (6).
void contact_conditions(const Contact& c, Mat& C, Vec& rhs) {
  const Index rows = c.faces + 1 + (c.flat ? 4 : 0) + (c.torsion > 0.0 ? 2 : 0);
  C.setZero(rows, 6);
  rhs.setZero(rows);
  // the pyramid inscribed in |f_t| <= mu f_z, its vertices on the axes: face k's normal at
  // the angle (2k + 1) pi / K, at the distance mu f_z cos(pi / K)
  const double reach = c.mu * std::cos(kPi / c.faces);
  for (int k = 0; k < c.faces; ++k) {
    const double a = (2.0 * k + 1.0) * kPi / c.faces;
    C(k, 0) = std::cos(a);
    C(k, 1) = std::sin(a);
    C(k, 2) = -reach;
  }
  C(c.faces, 2) = -1.0;  // f_z >= min_normal
  rhs(c.faces) = -c.min_normal;
  if (c.flat) {
    // the centre of pressure (-m_y, m_x) / f_z in the sole: |m_x| <= half_width f_z,
    // |m_y| <= half_length f_z
    const Index o = c.faces + 1;
    C(o, 3) = 1.0;
    C(o, 2) = -c.half_width;
    C(o + 1, 3) = -1.0;
    C(o + 1, 2) = -c.half_width;
    C(o + 2, 4) = 1.0;
    C(o + 2, 2) = -c.half_length;
    C(o + 3, 4) = -1.0;
    C(o + 3, 2) = -c.half_length;
  }
  if (c.torsion > 0.0) {  // |m_z| <= mu torsion f_z
    const Index o = rows - 2;
    C(o, 5) = 1.0;
    C(o, 2) = -c.mu * c.torsion;
    C(o + 1, 5) = -1.0;
    C(o + 1, 2) = -c.mu * c.torsion;
  }
}

[[noreturn]] void bad(const Contact& c, const std::string& what) {
  throw std::invalid_argument("contact '" + c.name + "': " + what);
}

}  // namespace

ContactSet::ContactSet(std::vector<Contact> contacts, int r) : contacts_(std::move(contacts)), r_(r) {
  Index rows = 0;
  std::vector<char> used(static_cast<size_t>(std::max(r, 0)), 0);
  for (const Contact& c : contacts_) {
    if (c.size != 2 && c.size != 3 && c.size != 6) bad(c, "size must be 2 (a point in a plane), 3 (a point) or 6 (a flat foot)");
    if (c.row < 0 || c.row + c.size > r)
      bad(c, "its rows must lie among the " + std::to_string(r) + " closure rows");
    for (int i = c.row; i < c.row + c.size; ++i) {
      if (used[static_cast<size_t>(i)]) bad(c, "its rows overlap another contact's");
      used[static_cast<size_t>(i)] = 1;
    }
    if (c.wrench.rows() != 6 || c.wrench.cols() != c.size || !c.wrench.allFinite())
      bad(c, "wrench must be a finite 6 x size map");
    if (!(c.mu > 0.0) || !std::isfinite(c.mu)) bad(c, "mu must be a friction coefficient > 0");
    if (!(c.min_normal >= 0.0) || !std::isfinite(c.min_normal)) bad(c, "min_normal must be >= 0 [N]");
    if (c.faces < 4 || c.faces % 4 != 0) bad(c, "faces must be a multiple of 4, at least 4");
    if (c.flat && (!(c.half_length > 0.0) || !(c.half_width > 0.0) || !std::isfinite(c.half_length) ||
                   !std::isfinite(c.half_width)))
      bad(c, "a flat foot needs a sole: half_length and half_width > 0 [m]");
    if (!(c.torsion >= 0.0) || !std::isfinite(c.torsion)) bad(c, "torsion must be a lever >= 0 [m]");
    if (!(c.weight >= 0.0) || !std::isfinite(c.weight)) bad(c, "weight must be >= 0 [(N m)^2 / N^2]");
    rows += c.faces + 1 + (c.flat ? 4 : 0) + (c.torsion > 0.0 ? 2 : 0);
  }
  D_.setZero(rows, r);
  e_.setZero(rows);
  Index o = 0;
  Mat C;
  Vec rhs;
  for (const Contact& c : contacts_) {
    contact_conditions(c, C, rhs);
    D_.block(o, c.row, C.rows(), c.size) = C * c.wrench;
    e_.segment(o, C.rows()) = rhs;
    o += C.rows();
    C_.push_back(C);
    c_.push_back(rhs);
  }
  // the weighted components: sqrt(weight) (f_x, f_y, m / l) of each weighted contact
  Index weighted = 0;
  for (const Contact& c : contacts_)
    if (c.weight > 0.0) weighted += c.flat ? 5 : 2;
  S_.setZero(weighted, r);
  o = 0;
  for (const Contact& c : contacts_) {
    if (!(c.weight > 0.0)) continue;
    const double root = std::sqrt(c.weight);
    S_.block(o, c.row, 2, c.size) = root * c.wrench.topRows(2);
    o += 2;
    if (c.flat) {
      const double lever = std::max(c.half_length, c.half_width);
      S_.block(o, c.row, 3, c.size) = (root / lever) * c.wrench.bottomRows(3);
      o += 3;
    }
  }
  // the contacts' rows of the multipliers, in order, and the conditions on them alone
  for (const Contact& c : contacts_)
    for (int i = c.row; i < c.row + c.size; ++i) crow_.push_back(i);
  Dc_ = D_(Eigen::all, crow_);
  Sc_ = S_(Eigen::all, crow_);
}

void ContactSet::update(const Mat& M, const Vec& h, const MatRef& A, const VecRef& drift,
                        const std::vector<int>& active) {
  if (contacts_.empty()) return;
  const Index N = M.rows(), r = A.rows(), n = static_cast<Index>(active.size());
  if (r != r_ || A.cols() != N || drift.size() != r || h.size() != N)
    throw std::invalid_argument("contacts: A, Adot q_dot and h must be of the mechanism's sizes");
  // W lambda = A M^-1 (h - S^T tau_a) - Adot q_dot, W = A M^-1 A^T. With M = L L^T and
  // Y = L^-1 A^T: W = Y^T Y (a symmetric rank update), A M^-1 h = Y^T L^-1 h and
  // A M^-1 S^T = Y^T L^-1 S^T: one triangular solve of A^T where M^-1 A^T and the product
  // A (M^-1 A^T) took two and a full product (0.85x the time on digit_like_2legs_6D, N = 54,
  // r = 48, paired)
  llt_.compute(M);
  X_ = A.transpose();
  llt_.matrixL().solveInPlace(X_);
  yh_ = h;
  llt_.matrixL().solveInPlace(yh_);
  Ya_.setZero(N, n);
  for (Index i = 0; i < n; ++i) Ya_(active[static_cast<size_t>(i)], i) = 1.0;
  llt_.matrixL().solveInPlace(Ya_);
  W_.resize(r, r);
  W_.triangularView<Eigen::Lower>().setZero();
  W_.selfadjointView<Eigen::Lower>().rankUpdate(X_.transpose());
  W_.triangularView<Eigen::StrictlyUpper>() = W_.transpose();
  y_.noalias() = X_.transpose() * yh_;
  y_ -= drift;
  Xa_.noalias() = X_.transpose() * Ya_;  // A M^-1 S^T (r x n)
  // W is positive definite where A has full row rank: its Cholesky factor; else (or where
  // that factor is not trustworthy) the least-norm multipliers by a complete orthogonal
  // decomposition
  wllt_.compute(W_);
  const bool definite = wllt_.info() == Eigen::Success &&
                        wllt_.matrixLLT().diagonal().minCoeff() > 1e-7 * wllt_.matrixLLT().diagonal().maxCoeff();
  if (definite) {
    lam0_ = wllt_.solve(y_);
    L_ = wllt_.solve(Xa_);
  } else {
    cod_.compute(W_);
    lam0_ = cod_.solve(y_);
    L_ = cod_.solve(Xa_);
  }
  L_ = -L_;
  lamc_ = lam0_(crow_);
  Lc_ = L_(crow_, Eigen::all);
  conditions_of_map();
}

void ContactSet::update_projected(const Mat& M, const Vec& h, const MatRef& Z, const Mat& Bc, const Vec& qdd_p,
                                  const std::vector<int>& active) {
  if (contacts_.empty()) return;
  const Index N = M.rows(), d = Z.cols(), n = static_cast<Index>(active.size());
  const Index rc = static_cast<Index>(crow_.size());
  if (Z.rows() != N || Bc.rows() != N || Bc.cols() != rc || qdd_p.size() != N || h.size() != N)
    throw std::invalid_argument("contacts: Z, the contacts' columns of A^+ and the particular acceleration must be "
                                "of the mechanism's sizes");
  // q_dd(tau_a) = q_dd_p + Z u: Z^T (M q_dd + h - S^T tau_a) = 0 gives
  // u = (Z^T M Z)^-1 (Z_a^T tau_a - Z^T (h + M q_dd_p)); then A^T lambda = M q_dd + h - S^T tau_a,
  // whose contacts' rows are Bc^T (M q_dd + h - S^T tau_a), Bc = A^+ E_c^T
  // (Bc^T M Z before its d x n factor: rc d (N + n) in place of N n (d + rc))
  MZ_.noalias() = M * Z;
  ZMZ_.noalias() = Z.transpose() * MZ_;
  zllt_.compute(ZMZ_);
  T_.resize(d, n);
  for (Index i = 0; i < n; ++i) T_.col(i) = Z.row(active[static_cast<size_t>(i)]).transpose();  // Z_a^T
  zllt_.solveInPlace(T_);
  BMZ_.noalias() = Bc.transpose() * MZ_;  // Bc^T M Z (rc x d)
  Lc_.noalias() = BMZ_ * T_;             // Bc^T M Z (Z^T M Z)^-1 Z_a^T
  for (Index i = 0; i < n; ++i) Lc_.col(i) -= Bc.row(active[static_cast<size_t>(i)]).transpose();  // - Bc^T S^T
  v_.noalias() = M * qdd_p;  // M q_dd_p
  w_ = h + v_;
  u0_.noalias() = Z.transpose() * w_;
  zllt_.solveInPlace(u0_);
  w_.noalias() -= MZ_ * u0_;  // M q_dd(0) + h
  lamc_.noalias() = Bc.transpose() * w_;
  conditions_of_map();
}

void ContactSet::conditions_of_map() {
  ineq_.G.noalias() = Dc_ * Lc_;
  ineq_.g = e_;
  ineq_.g.noalias() -= Dc_ * lamc_;
  ineq_.R.noalias() = Sc_ * Lc_;
  ineq_.s.noalias() = Sc_ * lamc_;
}

void ContactSet::wrenches_of_rows(const VecRef& lambda_c, Vec& out) const {
  out.setZero(6 * static_cast<Index>(contacts_.size()));
  Index o = 0;
  for (size_t k = 0; k < contacts_.size(); ++k) {
    const Contact& c = contacts_[k];
    out.segment(6 * static_cast<Index>(k), 6).noalias() = c.wrench * lambda_c.segment(o, c.size);
    o += c.size;
  }
}

void ContactSet::wrenches_of(const VecRef& lambda, Vec& out) const {
  if (lambda.size() != r_) throw std::invalid_argument("contacts: lambda must have the mechanism's r entries");
  lam_ = lambda(crow_);
  wrenches_of_rows(lam_, out);
}

void ContactSet::wrenches(const VecRef& tau_a, Vec& out) const {
  if (contacts_.empty() || Lc_.size() == 0) {
    out.resize(0);
    return;
  }
  lam_ = lamc_;  // (a kept buffer: called at every step)
  lam_.noalias() += Lc_ * tau_a;
  wrenches_of_rows(lam_, out);
}

double ContactSet::wrench_violation(const VecRef& w) const {
  if (w.size() != 6 * static_cast<Index>(contacts_.size()))
    throw std::invalid_argument("contacts: a wrench vector has 6 entries per contact");
  double worst = -std::numeric_limits<double>::infinity();
  for (size_t k = 0; k < contacts_.size(); ++k)
    worst = std::max(worst, (C_[k] * w.segment(6 * static_cast<Index>(k), 6) - c_[k]).maxCoeff());
  return worst;
}

double ContactSet::violation(const VecRef& lambda) const {
  if (D_.rows() == 0) return -std::numeric_limits<double>::infinity();
  return (D_ * lambda - e_).maxCoeff();
}

}  // namespace projctl
