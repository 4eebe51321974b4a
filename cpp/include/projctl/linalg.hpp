// Small dense linear algebra of a control step: SVDs truncated by the rank rule, null
// spaces, pseudo-inverses and a Cholesky factorization with a relative pivot test.
#pragma once

#include <Eigen/Core>
#include <Eigen/LU>
#include <Eigen/QR>
#include <algorithm>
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
/// elimination of the passive joints (rank(A) = m certified, see null_space_only), or the
/// route block by block (A's independent blocks, the legs: each by eliminating its passive
/// joints or by the QR of its A_b^T, full row rank certified), or the route through a hub (the
/// legs' blocks once a floating base's columns are set aside: see null_space_only).
enum NullSpaceRoute { kRouteSvd = 0, kRouteQr = 1, kRoutePassive = 2, kRouteQrBlocks = 3, kRouteHub = 4 };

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

class HubQR;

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
  const std::vector<int>* hub = nullptr;   // the columns the legs share (a floating base's), or none
  const HubQR* hub_qr = nullptr;           // A_p's HubQR on that hub, made this step for its margin, or none
};

/// An index array for Eigen's indexed views that refers to `v` (a view copies a std::vector
/// index array into itself: a heap allocation at every use in a control step).
inline Eigen::Map<const Eigen::ArrayXi> indices(const std::vector<int>& v) {
  return {v.data(), static_cast<Eigen::Index>(v.size())};
}

/// out <- the position in `of` of each entry of `items` (a floating base's coordinates among
/// the passive joints'); false, with out empty, where an entry is not in `of`.
inline bool positions(const std::vector<int>& items, const std::vector<int>& of, std::vector<int>& out) {
  out.clear();
  for (int c : items) {
    const auto at = std::find(of.begin(), of.end(), c);
    if (at == of.end()) {
      out.clear();
      return false;
    }
    out.push_back(static_cast<int>(at - of.begin()));
  }
  return true;
}

/// Which triangle of T a triangular_solve takes, and whether transposed.
enum class Triangle { kLower, kUnitLower, kUpper, kLowerTransposed, kUnitLowerTransposed, kUpperTransposed };

/// B <- op(T)^-1 B in place, for the n x n triangle `which` of T (column-major, leading
/// dimension ldt) and the n x k column-major B (leading dimension ldb). Substitution four
/// columns of T at a time over contiguous columns (a 4 x 4 block's chain in registers, the
/// rest of the block independent): at a control step's sizes (n, k below about 40) Eigen's
/// blocked triangular solves spend more on packing the blocks than on the arithmetic. A zero
/// pivot is not trapped (an inf or NaN results).
void triangular_solve(const double* T, Eigen::Index n, Eigen::Index ldt, Triangle which, double* B, Eigen::Index k,
                      Eigen::Index ldb);
/// The same on Eigen objects: T a matrix whose leading n x n block holds the triangle, B a
/// matrix, vector or block of one with n rows and unit inner stride.
template <class TDerived, class Derived>
void triangular_solve(const Eigen::DenseBase<TDerived>& T, Triangle which, Eigen::DenseBase<Derived>& B) {
  static_assert(!static_cast<bool>(Derived::IsRowMajor), "B must be column-major");
  triangular_solve(T.derived().data(), B.rows(), T.derived().outerStride(), which, B.derived().data(), B.cols(),
                   B.derived().outerStride());
}
/// X <- X L^-T in place, for the n x n lower triangle of L and the N x n column-major X: the
/// solve on the right of a Cholesky QR (S = Q L^T).
void solve_right_lower_transposed(const Mat& L, Mat& X);

/// P A = L U with partial pivoting, for the small square matrices of a control step (A_p and
/// its legs' blocks), where Eigen's PartialPivLU spends more on its bookkeeping than on the
/// factorization. The factors are the plain right-looking elimination's (LAPACK's getf2),
/// kept in one matrix; solves by triangular_solve. A zero pivot is not
/// trapped: callers factor only matrices certified nonsingular.
class SmallLU {
 public:
  template <class Derived>
  void compute(const Eigen::MatrixBase<Derived>& A) {
    lu_ = A;
    factor();
  }
  /// B <- A^-1 B (B: a vector or a matrix with A's rows). A zero column of B stays zero and
  /// is not solved for: a leg's block of A_p^-1 A_a has the other legs' motors' columns zero.
  template <class Derived>
  void solve_in_place(Eigen::MatrixBase<Derived>& B) const {
    for (Eigen::Index k = 0; k < lu_.rows(); ++k)
      if (piv_[static_cast<size_t>(k)] != k) B.row(k).swap(B.row(piv_[static_cast<size_t>(k)]));
    for (Eigen::Index j = 0; j < B.cols();) {  // runs of consecutive nonzero columns
      Eigen::Index e = j;
      while (e < B.cols() && !B.col(e).isZero(0.0)) ++e;
      if (e > j) {
        auto run = B.middleCols(j, e - j);
        triangular_solve(lu_, Triangle::kUnitLower, run);
        triangular_solve(lu_, Triangle::kUpper, run);
      }
      j = e + 1;
    }
  }
  /// B <- A^-T B: with A = P^T L U, A^T = U^T L^T P, so B <- P^T L^-T U^-T B.
  template <class Derived>
  void solve_transposed_in_place(Eigen::MatrixBase<Derived>& B) const {
    triangular_solve(lu_, Triangle::kUpperTransposed, B);
    triangular_solve(lu_, Triangle::kUnitLowerTransposed, B);
    for (Eigen::Index k = lu_.rows() - 1; k >= 0; --k)
      if (piv_[static_cast<size_t>(k)] != k) B.row(k).swap(B.row(piv_[static_cast<size_t>(k)]));
  }
  /// The factors: L strictly below the diagonal (unit diagonal), U on and above it.
  const Mat& matrix() const { return lu_; }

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
  /// Takes the blocks `bl` of a matrix whose blocks' LUs the caller makes itself, each into
  /// block(k), as compute would.
  void assign(const ColumnBlocks& bl) {
    blocks_ = &bl;
    lus_.resize(bl.size());
  }
  SmallLU& block(size_t k) { return lus_[k]; }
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
  Mat Bt, W, Vr, Qv, PU, U, V;
  Vec sv, norms, d, pairs;
  std::vector<Eigen::Index> order, slots;  // (slots, pairs: the Jacobi rounds' scratch)
  Eigen::ColPivHouseholderQR<Mat> qr;
};

/// How singular_extremes solves with B^T B, from a factorization of B made this step by the
/// caller (who then reuses it): B = P L U for a square B (`lu`), or B = Q R for a tall one
/// (`qr`). (B^T B)^-1 is then U^-1 L^-1 L^-T U^-T, or R^-1 R^-T. Neither: the full SVD answers.
struct GramFactor {
  const SmallLU* lu = nullptr;
  const SmallQR* qr = nullptr;
  const Mat* r = nullptr;  // or an upper triangle R with R^T R = B^T B (HubQR's, of B in its order)
};

/// B P = Q R for a tall B (r x m) whose columns are a hub H and legs: B[:, rest] has
/// independent blocks B_b (ColumnBlocks, r_b >= m_b: a leg's passive joints, on a floating base
/// whose coordinates are H). Each B_b = Q_b [R_b; 0] rotates the leg's rows of B_H into
/// [T_b; C_b]; the rows C (every C_b, then the rows on H alone) factor as C = Q_C [R_C; 0].
/// P orders the columns leg by leg, then H, and R = [[diag(R_b), T], [0, R_C]] is upper
/// triangular: a QR per leg, O(sum_b r_b m_b^2), in place of the O(r m^2) of the whole,
/// which the hub's columns, in every foot's rows, make one block.
class HubQR {
 public:
  /// False where B does not have that form (a leg with more columns than rows, or fewer rows
  /// in C than H has columns); nothing is then factored (valid() is false).
  bool compute(const MatRef& B, const std::vector<int>& hub);
  bool valid() const { return valid_; }
  /// R (m x m, zero below the diagonal), in the column order `order()`.
  const Mat& R() const { return R_; }
  const std::vector<int>& order() const { return order_; }
  /// The legs: leg b's rows of B, its columns (B's, in R_b's order) and B_b = Q_b [R_b; 0].
  size_t legs() const { return qrs_.size(); }
  const std::vector<int>& leg_rows(size_t b) const { return blocks_.rows[b]; }
  const std::vector<int>& leg_columns(size_t b) const { return cols_[b]; }
  const SmallQR& leg_qr(size_t b) const { return qrs_[b]; }
  /// Q_b^T B_H on leg b's rows: [T_b; C_b].
  const Mat& leg_hub(size_t b) const { return T_[b]; }
  /// The rows of B with no entry outside H.
  const std::vector<int>& hub_rows() const { return free_rows_; }
  /// B's columns in R's order.
  void gather(const MatRef& B, Mat& out) const;
  /// x = argmin ||B x - y|| (x in B's column order): x_H = R_C^-1 (Q_C^T c)_H from the rows C,
  /// then each leg's x_b = R_b^-1 (beta_T - T_b x_H), beta = Q_b^T y_b.
  void solve(const VecRef& y, Vec& x);

 private:
  bool valid_ = false;
  std::vector<int> key_, rest_, order_, free_rows_;
  ColumnBlocks blocks_;
  std::vector<std::vector<int>> cols_;  // each leg's B columns
  std::vector<SmallQR> qrs_;
  std::vector<Mat> T_;                  // [T_b; C_b]
  SmallQR cqr_;
  Mat Brest_, C_, R_;
  std::vector<char> seen_;
  std::vector<Vec> betas_;
  Vec gamma_, xh_, xb_;
};

/// What singular_extremes keeps from one call to the next along a sequence of matrices of one
/// shape (one per A_p block, and Z_a): the last full SVD's matrix B_0, bounds on its singular
/// values, and the warm starts.
struct ExtremesState {
  Mat warm;            // the right singular vectors of B_0 (the full SVD's warm start), decreasing
  Mat ref;             // B_0
  double second = 0.0;  // <= sigma_{n-1}(B_0), the second smallest (inf for n = 1); 0: no bound
  double top = 0.0;     // >= sigma_max(B_0) - its rounding
  double rho = 0.0;     // the last call's sigma_min^2
  Mat X;               // the last call's estimates of the k smallest right singular vectors
  Mat Y, Xn, V;        // scratch
  Vec d, g;
  Vec s;               // the full SVD's singular values
  Mat inv;             // R^-1 (the trace bound on the gap)
  Vec u, Bu;           // an estimate of the top right singular vector (kept by power steps), B u
  double trace_ratio = 0.0;  // sigma_min^2 tr((B^T B)^-1) where last seen (0: not yet)
  SvdWork svd;
};

/// sigma_min of B (m x n, m >= n) and a lower bound on sigma_max, certified without an SVD
/// where it can be, along a sequence of nearby matrices (`state`, updated). For n <= 2 both
/// are exact (a column's norm; one Jacobi rotation of two columns).
///
/// Where an earlier call's full SVD of B_0 left a bound s_2 on its second smallest singular
/// value, Weyl's inequality gives sigma_{n-1}(B) >= s_2 - ||B - B_0||_F = b, so beta = b^2 <=
/// lambda_2(B^T B) where b > 0. Where that gap is too narrow to certify (or gone) and `f`
/// holds an R (R^T R = B^T B: a QR, or HubQR's), the trace gives another: tr((R^T R)^-1) =
/// sum_i 1 / lambda_i, so 1 / lambda_2 <= ||R^-1||_F^2 - 1 / rho for any rho >= lambda_1 (R^-1
/// in O(n^3 / 6), with the rounding of R and of R^-1 bounded). It clears rho wherever
/// sigma_min^-2 outweighs the rest of that sum, however far B has moved from B_0; a B it
/// certifies becomes the next B_0, with that bound as s_2. Where the last one made could not
/// clear rho, it is not made again before the next full SVD. From the last call's estimates of
/// the k smallest right singular vectors (k <= 3: the first k that left sigma_{n-k} above 3
/// sigma_min at B_0), subspace inverse iteration with B^T B (through the caller's
/// factorization `f`: O(k n^2) a pass) and Rayleigh-Ritz (a Jacobi SVD of the m x k B X)
/// give a unit x. Its Rayleigh quotient rho = ||B x||^2 and residual g = B^T B x - rho x, with
/// rho < beta, bound sigma_min^2 in [rho - ||g||^2 / (beta - rho), rho] (the Kato-Temple
/// inequality; ||g|| is taken with its rounding, (m + n) eps ||B||_F^2). The result is sqrt(rho) where that interval
/// is within 1e-10 of rho (relative: sigma_min to 5e-11, against the 1e-9 of the margins'
/// tests), after at most three passes; otherwise the full SVD's (warm-started from the last
/// one's vectors), which becomes the next B_0. The smallest converges at the rate
/// (sigma_min / sigma_{n-k})^2 a pass, so a second singular value close to the smallest does
/// not slow it. sigma_max's bound is the largest of B's column norms, sigma_max(B_0) -
/// ||B - B_0||_F (Weyl again) and, where that has fallen by 10 %, ||B u|| for a unit u that a
/// power step each such call keeps near the top right singular vector. True where the bound
/// answered.
bool singular_extremes(const MatRef& B, const GramFactor& f, ExtremesState& state, double& sigma_min,
                       double& sigma_max);
/// B factored for singular_extremes as a control step factors it (the factorization its
/// routes then reuse): an LU into `lu` where B is square, a QR into `qr` where it is tall;
/// none where it is wide (the full SVD answers).
GramFactor factor_gram(const MatRef& B, SmallLU& lu, SmallQR& qr);

/// A block of A (a leg: rows and columns no other block touches) whose passive joints are
/// eliminated through the factorization of their block of A_p (see null_space_only). With the
/// rows of that A_p block rotated by its Q where it is tall (nothing where square), then the
/// leg's rows with no passive entry, A_b = [[R, T], [0, E]] (columns: passive, active); Y0 =
/// R^-1 T, E^T = Q_E R_E, and null(A_b) is spanned by [W; -Y0 W] (rows: active, passive), W an
/// orthonormal basis of null(E).
struct LegElimination {
  int ap_block = -1;              // the A_p block (-1: the leg takes the QR of A_b^T)
  std::vector<int> act, pas;      // A's columns: the leg's motors; its passive joints (that block's order)
  std::vector<int> extra;         // the leg's rows with no passive entry
  Mat X, Y0, Zb;                  // Q^T A_b's motor columns; Y0; Z_b (rows: act, then pas)
  SmallQR eqr;                    // E^T = Q_E R_E (e > 0)
  Mat E, Ri, G, L;                // (scratch of the leg's own shapes: a warm step allocates nothing)
  Eigen::Index e = 0;             // E's rows
};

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
  // The A_p whose factorization (`lu`, `blu` or `pqr`, as the passive route takes it for that
  // shape) a caller made this step, for its margin; the route then takes it.
  const Mat* factored_of = nullptr;
  // A_p's blocks' factorizations made this step for their margins (`block_factors`, on the
  // blocks `factored_blocks` of A_p; LUs where square, QRs where tall), which the QR route by
  // blocks takes to eliminate a leg's passive joints
  std::vector<SmallLU> block_lus;
  std::vector<SmallQR> block_qrs;
  std::vector<GramFactor> block_factors;
  const ColumnBlocks* factored_blocks = nullptr;
  std::vector<SmallQR> qrs;  // the QR route by blocks: A_b^T = Q_b R_b
  std::vector<Mat> Rinvs;
  std::vector<LegElimination> legs;  // (or the elimination, per block)
  std::vector<int> ap_of, block_of;  // A's column -> A_p's (-1: a motor); A_p's column -> its block
  Vec xa, ta;
  const ColumnBlocks* qr_blocks = nullptr;
  Mat X, Y, S, G, L, Yb, Zb;
  Vec xp, xq, vb, wb;
  const std::vector<int>* passive = nullptr;  // the last passive route's split (for pinv_times)
  bool residual_failed = false;  // A_a left range(A_p) once: rank(A) > m, skip the passive route
  // The route through the hub H (hub_key, as last given): the other columns B (increasing),
  // A_B = A[:, B] with its blocks (the legs); each block's A's columns, its QR (of A_b^T where
  // wide, of A_b where tall) with R_b^-1, and its A_Hb (rotated to [T_b; C_b] where tall); the
  // tall legs' rows on the hub C, the QR of C^T with R_C^-1, and N_H
  std::vector<int> hub_key, hub_rest;
  ColumnBlocks hub_blocks;
  std::vector<std::vector<int>> hub_cols;
  std::vector<SmallQR> hub_qrs;
  std::vector<Mat> hub_Rinvs, hub_T;
  SmallQR hub_cqr;
  Mat hub_C, hub_cRinv, hub_N;
  Mat AB, Hb;
  // Or, where A_p's HubQR came with the split (`hub_elim`), the legs' passive joints
  // eliminated through it: K (the motors, then H), each leg's top rows [F_b, T_b] of Q_b^T A
  // on K and its passive columns (A's), the rest of the rows A_K' with the QR of A_K'^T
  bool hub_elim = false;
  const HubQR* elim_hub = nullptr;
  std::vector<int> elim_keep;
  std::vector<std::vector<int>> elim_cols, elim_kcols;  // per leg: its passive joints; its columns of K
  std::vector<Mat> elim_top;                            // per leg: [F_b, T_b] on those columns
  Mat elim_red, elim_G, elim_Rinv;
  SmallQR elim_qr_red;
  // A^+ on the route through the hub (pinv_times, pinv_columns)
  Vec e, ecol;
  std::vector<int> jb;
  Mat Bv, Xo, Bh, Xh, Xj, Gam, Vb, Wb, Ub, Pz;
  std::vector<Mat> Vbs;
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
/// is a block's): a leg whose passive joints make one block of A_p, factored this step for its
/// margin (`work.block_factors`), by eliminating them (LegElimination: its rank certified by
/// sigma_min(A_b) >= 1 / (1 / sigma_min(R) + sqrt(1 + ||Y0||_F^2) / sigma_min(E)), from the
/// right inverse [[R^-1, -Y0 E^+], [0, E^+]]), any other by the QR of A_b^T. Otherwise, with
/// a hub (`split.hub`, the columns H that the legs share: a floating base's), the route
/// through it: A = [A_H, A_B] where A_B = A[:, B] over the other columns has independent blocks
/// A_b (the legs: r_b x n_b, r_b <= n_b), each of full row rank certified by the QR
/// A_b^T = Q_b R_b (1 / ||R_b^-1||_F <= sigma_min(A_b), against the whole ||A||_F, since
/// sigma_min(A) >= sigma_min(A_B): ||A^T y|| >= ||A_B^T y||). Each leg's rows then hold for any
/// x_H at x_b = -A_b^+ A_Hb x_H + Z_b u_b, so null(A) is spanned by
/// S = [[I, 0], [-A_B^+ A_H, Z_B]] (rows H, B; Z_B = diag(Z_b), Z_b = Q_b [0; I]), and Z is
/// S's Q factor (Cholesky QR; S^T S >= I, since A_B^+ A_H lies in range(A_B^T), orthogonal to
/// Z_B). That costs a QR per leg in place of the QR of the whole N x r A^T, which a floating
/// base's columns, shared by every foot's rows, make one block. Where `split.hub_qr` brings
/// A_p's HubQR on that hub (made this step for the margin), the route first eliminates each
/// leg's passive joints through it: rotated by Q_b^T, leg b's rows are [R_b, F_b] on (its
/// passive joints, K = the motors and H) and [0, A_K'b] below, so null(A) is spanned by
/// S = [[Z_K'], [-R_P^-1 F Z_K']] (Z_K' from the QR of the small A_K'^T, whose rows are the
/// legs' bottom rows and the rows on H alone), with sigma_min(A) >= 1 / (1 / sigma_min(A_p) +
/// sqrt(1 + ||F||_F^2 / sigma_min(A_p)^2) / l_K) (l_K = 1 / ||R_K^-1||_F) from the right
/// inverse [[R_P^-1, -R_P^-1 F A_K'^+], [0, A_K'^+]]. Else the QR or SVD route, as
/// without `split`. Every route gives the rule's rank and the same
/// projector Z Z^T (tested).
void null_space_only(const MatRef& A, Eigen::Index N, double rtol, NullSpaceWork& work, NullSpace& out,
                     const PassiveSplit* split = nullptr);
/// out = A^+ b, for the null space `ns` that `work` computed (any route): on the QR route
/// Q [R^-T b; 0], by the Householder reflectors; on the passive route (I - Z Z^T) x0 with
/// x0 = [0; A_p^+ b], a solution of A x0 = b (in the least-squares sense for r > m); on the
/// route through the hub the same with x0 = [0; A_B^+ b], block by block Q_b [R_b^-T b_b; 0].
void pinv_times(NullSpaceWork& work, const NullSpace& ns, const VecRef& b, Vec& out);
/// out = A^+ E (N x k), E the columns of the r x r identity at `rows`: A^+'s columns of those
/// rows (a legged step's contacts'). On the route through the hub all at once, each leg's
/// factors on its own rows' columns; on the others column by column (pinv_times). With
/// `particular`, on the route through the hub, a solution X0 of A X0 = E instead, which is
/// A^+ E plus a part in null(A) (the projection (I - Z Z^T) left out): X0^T v = (A^+ E)^T v
/// for every v orthogonal to null(A), such as A^T lambda (the contacts' map takes no other).
void pinv_columns(NullSpaceWork& work, const NullSpace& ns, Eigen::Index r, const std::vector<int>& rows, Mat& out,
                  bool particular = false);


/// G = B^T B (Eigen's product).
void gram(const MatRef& B, Mat& G);

/// Lower Cholesky factor L of a symmetric S (its lower triangle read); false when a squared pivot falls below
/// rel times the largest diagonal entry (S singular or nearly so at that scale).
bool cholesky(const Mat& S, double rel, Mat& L);
/// B <- (L L^T)^-1 B, in place.
template <class Derived>
void cholesky_solve_in_place(const Mat& L, Eigen::MatrixBase<Derived>& B) {
  triangular_solve(L, Triangle::kLower, B);
  triangular_solve(L, Triangle::kLowerTransposed, B);
}

}  // namespace projctl
