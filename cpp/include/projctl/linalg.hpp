// Small dense linear algebra of a control step: SVDs truncated by the rank rule, null
// spaces, pseudo-inverses and a Cholesky factorization with a relative pivot test.
#pragma once

#include <Eigen/Core>
#include <Eigen/LU>
#include <Eigen/QR>
#include <vector>

namespace projctl {

using Mat = Eigen::MatrixXd;
using Vec = Eigen::VectorXd;
/// Read-only views: a block of a larger matrix or vector passes without a copy.
using MatRef = Eigen::Ref<const Mat>;
using VecRef = Eigen::Ref<const Vec>;

/// The thin SVD B = U diag(s) V^T truncated by the rank rule (s > rtol max(1, s_max)),
/// with every singular value in `all` (min(rows, cols), decreasing).
struct ThinSvd {
  Mat U;  // rows x rank
  Vec s;  // rank
  Mat V;  // cols x rank
  Vec all;
  Eigen::Index rank = 0;
};

/// How a null space was found: an SVD of A^T, the QR of A^T (full row rank certified), the
/// elimination of the passive joints (rank(A) = m certified, see null_space_only), or the QR
/// route block by block (A's independent blocks, the legs).
enum NullSpaceRoute { kRouteSvd = 0, kRouteQr = 1, kRoutePassive = 2, kRouteQrBlocks = 3 };

/// The null space of A (r x N) and its pseudo-inverse: Z (N x (N - rank)) an orthonormal
/// basis of null(A), A^+ (N x r). Off the SVD route A^+ b can be applied without forming
/// A^+ (`pinv_times`).
struct NullSpace {
  Mat Z;
  Eigen::Index rank = 0;
  Mat Apinv;
  int route = kRouteSvd;
};

/// The independent blocks of a matrix's columns: sets of columns that no row touches two of
/// (in A_p, the legs of a mechanism that share no passive joint), read from the matrix's exact
/// zeros, which is exact whatever their cause. A permuted block-diagonal matrix has the union
/// of its blocks' singular values, and its factorizations split into theirs.
struct ColumnBlocks {
  std::vector<std::vector<int>> cols, rows;  // per block; a row with no nonzero is in none
  Mat outside;                               // 1 where an entry lies outside every block
  std::vector<int> parent;
  /// Reads the blocks of B again where its shape changed or an entry outside the kept blocks
  /// is not exactly zero (NaN included); true when it did. A block structure comes from the
  /// topology, so it is kept: an entry that happens to vanish could only split a block, which
  /// the kept blocks merely do not exploit, and one block found stays one block.
  bool update(const MatRef& B);
  size_t size() const { return cols.size(); }
  /// Whether every block has as many rows as columns.
  bool square() const;
};

/// The split of A's columns into the active joints (n) and the passive joints (m), with
/// A_p = A[:, passive] and its extreme singular values (the Assumption 1 margin's SVD): what
/// null_space_only needs to eliminate the passive joints.
struct PassiveSplit {
  const std::vector<int>* active = nullptr;
  const std::vector<int>* passive = nullptr;
  double sigma_min = 0.0;  // sigma_min(A_p)
  double sigma_max = 0.0;  // sigma_max(A_p), or a lower bound on it (see singular_extremes)
  const Mat* Ap = nullptr;                 // A_p itself, as the caller gathered it
  const ColumnBlocks* blocks = nullptr;    // A_p's blocks (read on this A_p), or none
  ColumnBlocks* a_blocks = nullptr;        // A's blocks, kept by the caller (read where needed)
};

/// An index array for Eigen's indexed views that refers to `v` (a view copies a std::vector
/// index array into itself: a heap allocation at every use in a control step).
inline Eigen::Map<const Eigen::ArrayXi> indices(const std::vector<int>& v) {
  return {v.data(), static_cast<Eigen::Index>(v.size())};
}

/// P A = L U with partial pivoting, for the small square matrices of a control step (A_p and
/// its legs' blocks), where Eigen's PartialPivLU spends more on its bookkeeping than on the
/// factorization. The factors are the plain right-looking elimination's (LAPACK's getf2),
/// kept in one matrix; solves go through Eigen's triangular solves. A zero pivot is not
/// trapped: callers factor only matrices certified nonsingular.
class SmallLU {
 public:
  template <class Derived>
  void compute(const Eigen::MatrixBase<Derived>& A) {
    lu_ = A;
    factor();
  }
  /// B <- A^-1 B (B: a vector or a matrix with A's rows).
  template <class Derived>
  void solve_in_place(Eigen::MatrixBase<Derived>& B) const {
    for (Eigen::Index k = 0; k < lu_.rows(); ++k)
      if (piv_[static_cast<size_t>(k)] != k) B.row(k).swap(B.row(piv_[static_cast<size_t>(k)]));
    lu_.triangularView<Eigen::UnitLower>().solveInPlace(B);
    lu_.triangularView<Eigen::Upper>().solveInPlace(B);
  }

 private:
  void factor();
  Mat lu_;
  std::vector<Eigen::Index> piv_;  // row k was swapped with row piv_[k], in order
};

/// The LUs of a block-diagonal (up to a permutation) square matrix's square blocks (the legs
/// of A_p), and solves with the whole: x(cols_b) = A_b^-1 b(rows_b) for each block b.
class BlockLU {
 public:
  /// Factors the blocks `bl` of A (kept by the caller while this is in use).
  void compute(const Mat& A, const ColumnBlocks& bl) {
    blocks_ = &bl;
    lus_.resize(bl.size());
    for (size_t k = 0; k < bl.size(); ++k) lus_[k].compute(A(indices(bl.rows[k]), indices(bl.cols[k])));
  }
  /// Forgets the blocks: active() is false until the next compute.
  void clear() { blocks_ = nullptr; }
  bool active() const { return blocks_ != nullptr; }
  /// x <- A^-1 b (b, x: vectors or matrices with A's rows). `buf`, resized to b's shape, holds
  /// each block's part at its top: a solve cannot write into an indexed view, and a buffer of
  /// the whole's size is not allocated again from one block's size to the next.
  template <class In, class Out, class Buf>
  void solve(const In& b, Out& x, Buf& buf) const {
    const ColumnBlocks& bl = *blocks_;
    buf.resize(b.rows(), b.cols());
    for (size_t k = 0; k < bl.size(); ++k) {
      auto part = buf.topRows(static_cast<Eigen::Index>(bl.rows[k].size()));
      part = b(indices(bl.rows[k]), Eigen::all);
      lus_[k].solve_in_place(part);
      x(indices(bl.cols[k]), Eigen::all) = part;
    }
  }

 private:
  std::vector<SmallLU> lus_;
  const ColumnBlocks* blocks_ = nullptr;
};

/// A = Q R by Householder reflections (m x n, m >= n; LAPACK's geqr2), for the small
/// matrices of a control step, where Eigen's HouseholderQR allocates a workspace for every
/// application of Q. R lies in the upper triangle of matrix()'s first n rows; the reflectors
/// I - tau_k v_k v_k^T (v_k(k) = 1) below it. A zero column is no reflection (tau = 0).
class SmallQR {
 public:
  template <class Derived>
  void compute(const Eigen::MatrixBase<Derived>& A) {
    qr_ = A;
    factor();
  }
  /// The factored matrix: R on and above the diagonal.
  const Mat& matrix() const { return qr_; }
  /// B <- Q^T B (B with A's rows).
  template <class Derived>
  void apply_qt(Eigen::MatrixBase<Derived>& B) const {
    for (Eigen::Index k = 0; k < qr_.cols(); ++k) reflect(k, B);
  }
  /// B <- Q B.
  template <class Derived>
  void apply_q(Eigen::MatrixBase<Derived>& B) const {
    for (Eigen::Index k = qr_.cols() - 1; k >= 0; --k) reflect(k, B);
  }

 private:
  template <class Derived>
  void reflect(Eigen::Index k, Eigen::MatrixBase<Derived>& B) const {
    const double tau = tau_(k);
    if (tau == 0.0) return;
    const Eigen::Index len = qr_.rows() - k - 1;
    const auto v = qr_.col(k).tail(len);
    for (Eigen::Index j = 0; j < B.cols(); ++j) {
      const double s = tau * (B(k, j) + v.dot(B.col(j).tail(len)));
      B(k, j) -= s;
      B.col(j).tail(len) -= s * v;
    }
  }
  void factor();
  Mat qr_;
  Vec tau_;
};

/// The buffers of an SVD, kept by a caller that repeats it on matrices of one shape, so that
/// a warm call allocates nothing.
struct SvdWork {
  Mat Bt, W, Vr, Qv, PU, U, V, G;
  Vec sv, norms, d, pairs, ext;
  std::vector<Eigen::Index> order, slots;  // (slots, pairs: the Jacobi rounds' scratch)
  Eigen::ColPivHouseholderQR<Mat> qr;
};

/// sigma_min of B (m x n, m >= n) and a lower bound on sigma_max (the largest column norm of
/// B V), warm-started from `warm` (n x n orthogonal: the right singular vectors of a nearby
/// matrix, updated here; empty or another shape: a cold SVD). The Assumption 1 margin of a
/// control step, which needs no singular vector and no other singular value.
///
/// From the warm start, only the column of W = B V of smallest norm is rotated against the
/// others (one-sided Jacobi on that column alone) until its cross products are below what the
/// bound below needs.
/// Its squared norm rho is then the Rayleigh quotient of G = W^T W at e_j, with residual g (its
/// cross products); the other columns' Gram block G_22 is near diagonal, and with R_i the sum
/// of row i's cosines in G_22, Gershgorin and Ostrowski give lambda_min(G_22) >= beta =
/// min_i G_ii (1 - max_i R_i), a lower bound on lambda_2(G) by interlacing. Where beta > rho,
/// the Kato-Temple inequality bounds sigma_min^2 in [rho - ||g||^2 / (beta - rho), rho]; the
/// result is sqrt(rho) where that interval is within 1e-10 of rho (relative: sigma_min to
/// 5e-11, against the 1e-9 of the margins' tests), and otherwise
/// the full SVD's (the warm start then rotated to all of B's singular vectors). True where the
/// bound answered.
bool singular_extremes(const MatRef& B, Mat& warm, SvdWork& work, double& sigma_min, double& sigma_max);

/// The buffers of a null-space computation (see null_space).
struct NullSpaceWork {
  SmallQR qr;
  Mat R, Rinv, Q;
  Vec t;
  SvdWork svd;
  // the passive route: A_p = P L U (square) or its QR (tall), Y = A_p^+ A_a, S = [I; -Y]
  SmallLU lu;
  BlockLU blu;  // a block-diagonal A_p's (where active; else `lu`)
  SmallQR pqr;
  const Mat* pqr_of = nullptr;  // the A_p whose QR `pqr` holds, set by a caller that factored it this step
  std::vector<SmallQR> qrs;  // the QR route by blocks: A_b^T = Q_b R_b
  std::vector<Mat> Rinvs;
  const ColumnBlocks* qr_blocks = nullptr;
  Mat X, Y, S, G, L, Yb, Zb;
  Vec xp, xq, vb, wb;
  const std::vector<int>* passive = nullptr;  // the last passive route's split (for pinv_times)
  bool residual_failed = false;  // A_a left range(A_p) once: rank(A) > m, skip the passive route
};

/// `warm`, where given: the right singular vectors of the previous call on a matrix of the
/// same shape (or empty), to start the Jacobi sweeps from; updated. A control step's matrices
/// move little between samples, so the sweeps converge in one or two instead of eight; the
/// result is the SVD to rounding either way.
ThinSvd thin_svd(const Mat& B, double rtol, Mat* warm = nullptr);
/// The same into `out`, with the buffers of `work`.
void thin_svd(const MatRef& B, double rtol, Mat* warm, SvdWork& work, ThinSvd& out);
/// Every singular value of B, decreasing (no vectors).
Vec singular_values(const Mat& B, Mat* warm = nullptr);
/// The same into `s`, with the buffers of `work`.
void singular_values(const MatRef& B, Mat* warm, SvdWork& work, Vec& s);

/// The null space and pseudo-inverse of A with the rank rule. Where a certified bound proves
/// full row rank (sigma_min(A) >= 1 / ||R^-1||_F > rtol max(1, ||A||_F) >= the rule's
/// threshold, R from the QR factorization A^T = Q R), from that QR; otherwise from an SVD.
/// Both give the same rank, projector Z Z^T and A^+ (tested).
NullSpace null_space(const MatRef& A, Eigen::Index N, double rtol);
/// The same into `out`, with the buffers of `work`.
void null_space(const MatRef& A, Eigen::Index N, double rtol, NullSpaceWork& work, NullSpace& out);
/// The same without forming A^+ off the SVD route (`out.Apinv` is then left empty: apply it
/// with `pinv_times`). A control step needs A^+ only on one vector, and forming it (with the
/// whole Q) is a third of a large mechanism's step.
///
/// With `split` (the active and passive columns and sigma(A_p)), first the passive route:
/// when sigma_min(A_p) > rtol max(1, ||A||_F) (so sigma_m(A) >= sigma_min(A_p) passes the rank
/// rule at any sigma_max(A) <= ||A||_F) and, for r > m, the part of A_a outside range(A_p)
/// has ||Q_2^T A_a||_F <= rtol max(1, split.sigma_max) (so sigma_{m+1}(A) <= it fails the rule
/// at any sigma_max(A) >= sigma_max(A_p) >= split.sigma_max), the rule's rank is m and null(A) is spanned by
/// S = [I; -A_p^+ A_a] (rows: active, passive); Z is the Q factor of S (by Cholesky QR). That costs an LU of the
/// m x m A_p instead of the QR of the N x r A^T: the fully actuated mechanisms. Otherwise,
/// where A has independent blocks (`split.a_blocks`, the legs), the QR route block by block
/// (each block's full row rank certified against the whole ||A||_F: every singular value of A
/// is a block's); else the QR or SVD route, as without `split`. Every route gives the rule's rank and the same
/// projector Z Z^T (tested).
void null_space_only(const MatRef& A, Eigen::Index N, double rtol, NullSpaceWork& work, NullSpace& out,
                     const PassiveSplit* split = nullptr);
/// out = A^+ b, for the null space `ns` that `work` computed (any route): on the QR route
/// Q [R^-T b; 0], by the Householder reflectors; on the passive route (I - Z Z^T) x0 with
/// x0 = [0; A_p^+ b], a solution of A x0 = b (in the least-squares sense for r > m).
void pinv_times(NullSpaceWork& work, const NullSpace& ns, const VecRef& b, Vec& out);


/// Lower Cholesky factor L of a symmetric S; false when a squared pivot falls below
/// rel times the largest diagonal entry (S singular or nearly so at that scale).
bool cholesky(const Mat& S, double rel, Mat& L);
/// The same with the pivots compared to rel times `scale` (a block of a larger matrix, whose
/// largest diagonal entry is `scale`).
bool cholesky(const Mat& S, double rel, Mat& L, double scale);
/// B <- (L L^T)^-1 B, in place.
template <class Derived>
void cholesky_solve_in_place(const Mat& L, Eigen::MatrixBase<Derived>& B) {
  L.triangularView<Eigen::Lower>().solveInPlace(B);
  L.transpose().triangularView<Eigen::Upper>().solveInPlace(B);
}

}  // namespace projctl
