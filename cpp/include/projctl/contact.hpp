// Contacts: a frame touching the ground is a closure against the world whose multipliers are
// the ground's wrench on the foot, and that wrench must lie in the friction cone, push (a
// normal force of at least f_min) and, for a flat foot, keep its centre of pressure in the
// sole. See docs/legged.md.
#pragma once

#include <string>
#include <vector>

#include <Eigen/Cholesky>
#include <Eigen/QR>

#include "projctl/allocation.hpp"
#include "projctl/linalg.hpp"

namespace projctl {

/// One contact: its rows [row, row + size) of the stacked closures phi (and of the
/// multipliers lambda of M q_dd + h = tau + A^T lambda), and `wrench` (6 x size), the map from
/// those multipliers to the ground's wrench on the foot w = (f, m) [N], [N m], in the
/// contact's axes (z along the ground's normal) with the moment about the sole's centre.
///
/// The conditions on w: f_z >= min_normal [N]; the friction pyramid of `faces` faces inscribed
/// in the cone |f_t| <= mu f_z, with vertices on the axes (exact along x and y: a planar
/// contact's cone is kept exactly); for a flat foot (`flat`), the centre of pressure (-m_y,
/// m_x) / f_z in the sole, the rectangle |x| <= half_length, |y| <= half_width [m]; with
/// `torsion` > 0 [m], the yaw moment |m_z| <= mu torsion f_z.
///
/// `weight` [(N m)^2 / N^2] >= 0: the allocation adds weight (|f_t|^2 + |m|^2 / l^2) to the
/// squared norm of the motor torques it minimises (l the longer half side of a flat foot's
/// sole, no moment term for a point foot), so that of the torques producing the motion it
/// takes one that loads the friction cone and the sole's edges less; zero: the least norm.
struct Contact {
  std::string name;
  int row = 0, size = 3;
  Mat wrench;
  double mu = 0.5, min_normal = 0.0, half_length = 0.0, half_width = 0.0;
  int faces = 8;
  bool flat = false;
  double torsion = 0.0;
  double weight = 0.0;
};

/// The contacts of a controller and, at each step, the affine map from the motor torques to
/// their wrenches: lambda = lambda_0 + L tau_a from the constrained dynamics,
/// W lambda = A M^-1 (h - S^T tau_a) - Adot q_dot with W = A M^-1 A^T (its pseudo-inverse where
/// A loses rank: the least-norm multipliers), so every torque's wrenches, whether or not it
/// produces the law's motion, and the conditions as G tau_a <= g. Only the contacts' rows of
/// lambda are kept: the conditions and the wrenches read no other.
class ContactSet {
 public:
  ContactSet() = default;
  /// The contacts of a mechanism with r closure rows (checked: std::invalid_argument names the
  /// contact and the field).
  ContactSet(std::vector<Contact> contacts, int r);
  bool empty() const { return contacts_.empty(); }
  const std::vector<Contact>& contacts() const { return contacts_; }
  /// The number of condition rows (the pyramids' faces, the floors, the soles' sides).
  Eigen::Index conditions() const { return D_.rows(); }
  /// The contacts' rows among the r multipliers, contact by contact.
  const std::vector<int>& contact_rows() const { return crow_; }
  /// D (conditions x r) and e: the conditions D lambda <= e on the multipliers.
  const Mat& D() const { return D_; }
  const Vec& e() const { return e_; }

  /// The affine map at one state: M (N x N), h = C q_dot + g, A (r x N), Adot q_dot (r), the
  /// motors' coordinates; then inequalities() and wrenches() read it.
  void update(const Mat& M, const Vec& h, const MatRef& A, const VecRef& drift, const std::vector<int>& active);
  /// The same from a step's null space: Z (N x d, any basis of null(A)), Bc = A^+ E_c^T (N x
  /// the contacts' rows: A^+'s columns of those rows; or any solution of A Bc = E_c^T, which
  /// differs by a part in null(A) that the map never sees: it applies Bc^T only to vectors
  /// orthogonal to null(A), A^T lambda) and q_dd_p = -A^+ Adot q_dot (or any solution), the
  /// particular acceleration. The motion is q_dd = q_dd_p + Z (Z^T M Z)^-1 (Z_a^T tau_a -
  /// Z^T (h + M q_dd_p)) and the contacts' multipliers Bc^T (M q_dd + h - S^T tau_a): the same
  /// map as update's (the least-norm multipliers where A loses rank) without forming the
  /// r x r W, a d x d system in its place.
  void update_projected(const Mat& M, const Vec& h, const MatRef& Z, const Mat& Bc, const Vec& qdd_p,
                        const std::vector<int>& active);
  /// G tau_a <= g of the last update, with the contacts' weighted wrench terms as R tau_a + s
  /// (see Contact::weight).
  const Inequalities& inequalities() const { return ineq_; }
  /// The wrenches (6 per contact, in each contact's axes) of the motor torque tau_a.
  void wrenches(const VecRef& tau_a, Vec& out) const;
  /// The wrenches (6 per contact) of the multipliers lambda (r).
  void wrenches_of(const VecRef& lambda, Vec& out) const;
  /// The largest violation of the conditions by the multipliers lambda [N] (<= 0: all hold).
  double violation(const VecRef& lambda) const;
  /// The largest violation of the conditions by the wrenches w (6 per contact, as wrenches()
  /// gives them) [N] (<= 0: all hold).
  double wrench_violation(const VecRef& w) const;

 private:
  std::vector<Contact> contacts_;
  std::vector<Mat> C_;  // each contact's conditions C w <= c on its wrench
  std::vector<Vec> c_;
  Mat S_;  // the weighted wrench components (rows) of the multipliers: S lambda
  int r_ = 0;
  Mat D_;
  Vec e_;
  Inequalities ineq_;
  // update's multipliers of every row: lambda = lam0_ + L_ tau_a (their contacts' rows kept)
  Vec lam0_;
  Mat L_;
  // buffers
  Eigen::LLT<Mat> llt_, wllt_;
  Eigen::CompleteOrthogonalDecomposition<Mat> cod_;
  Mat X_, W_, Xa_, Ya_;
  Vec y_, yh_;
  // the contacts' rows: the map lambda_c = lamc_ + Lc_ tau_a, and the conditions on them
  std::vector<int> crow_;
  Mat Dc_, Sc_, Lc_;
  Vec lamc_;
  Eigen::LLT<Mat> zllt_;
  Mat MZ_, ZMZ_, T_, BMZ_;
  Vec v_, w_, u0_;
  mutable Vec lam_;  // wrenches()' multipliers of the contacts' rows
  void conditions_of_map();
  /// The wrenches (6 per contact) of the contacts' rows of the multipliers, in crow_'s order.
  void wrenches_of_rows(const VecRef& lambda_c, Vec& out) const;
};

}  // namespace projctl
