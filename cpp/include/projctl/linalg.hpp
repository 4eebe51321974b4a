// Small dense linear algebra of a control step: SVDs truncated by the rank rule, null
// spaces, pseudo-inverses and a Cholesky factorization with a relative pivot test.
#pragma once

#include <Eigen/Core>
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

/// The null space of A (r x N) and its pseudo-inverse: Z (N x (N - rank)) an orthonormal
/// basis of null(A), A^+ (N x r). `by_qr`: found from the QR of A^T (then A^+ b can also be
/// applied without forming A^+, see `pinv_times`).
struct NullSpace {
  Mat Z;
  Eigen::Index rank = 0;
  Mat Apinv;
  bool by_qr = false;
};

/// The buffers of an SVD, kept by a caller that repeats it on matrices of one shape, so that
/// a warm call allocates nothing.
struct SvdWork {
  Mat Bt, W, Vr, Qv, PU, U, V;
  Vec sv, norms, d, values;
  std::vector<Eigen::Index> order;
  Eigen::ColPivHouseholderQR<Mat> qr;
};

/// The buffers of a null-space computation (see null_space).
struct NullSpaceWork {
  Eigen::HouseholderQR<Mat> qr;
  Mat R, Rinv, Q;
  Vec t;
  SvdWork svd;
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
/// The same without forming A^+ on the QR path (`out.Apinv` is then left empty: apply it
/// with `pinv_times`). A control step needs A^+ only on one vector, and forming it (with the
/// whole Q) is a third of a large mechanism's step.
void null_space_only(const MatRef& A, Eigen::Index N, double rtol, NullSpaceWork& work, NullSpace& out);
/// out = A^+ b, for the null space `ns` that `work` computed (either path): on the QR path
/// Q [R^-T b; 0], by the Householder reflectors.
void pinv_times(const NullSpaceWork& work, const NullSpace& ns, const VecRef& b, Vec& out);


/// The index-th singular value of B counting from 1 (its smallest when index = cols):
/// inf for index 0, 0 when B has fewer than `index` singular values.
double singular_value(const MatRef& B, Eigen::Index index, Mat* warm, SvdWork& work);

/// Lower Cholesky factor L of a symmetric S; false when a squared pivot falls below
/// rel times the largest diagonal entry (S singular or nearly so at that scale).
bool cholesky(const Mat& S, double rel, Mat& L);
/// B <- (L L^T)^-1 B, in place.
template <class Derived>
void cholesky_solve_in_place(const Mat& L, Eigen::MatrixBase<Derived>& B) {
  L.triangularView<Eigen::Lower>().solveInPlace(B);
  L.transpose().triangularView<Eigen::Upper>().solveInPlace(B);
}

}  // namespace projctl
