// Small dense linear algebra of a control step: SVDs truncated by the rank rule, null
// spaces, pseudo-inverses and a Cholesky factorization with a relative pivot test.
#pragma once

#include <Eigen/Core>

namespace projctl {

using Mat = Eigen::MatrixXd;
using Vec = Eigen::VectorXd;

/// The thin SVD B = U diag(s) V^T truncated by the rank rule (s > rtol max(1, s_max)),
/// with every singular value in `all` (min(rows, cols), decreasing).
struct ThinSvd {
  Mat U;  // rows x rank
  Vec s;  // rank
  Mat V;  // cols x rank
  Vec all;
  Eigen::Index rank = 0;
};

/// The null space of A (r x N) and the rank part of its SVD, from one SVD: Z (N x (N - rank))
/// is an orthonormal basis of null(A); A = U diag(s) V^T over the rank.
struct NullSpace {
  Mat Z;
  Eigen::Index rank = 0;
  Mat U;
  Vec s;
  Mat V;
};

ThinSvd thin_svd(const Mat& B, double rtol);
NullSpace null_space(const Mat& A, Eigen::Index N, double rtol);

/// A^+ b from the rank part of the SVD of A: V diag(1/s) U^T b.
Vec pinv_apply(const Mat& U, const Vec& s, const Mat& V, const Vec& b);
/// B^+ with the rank rule.
Mat pinv(const Mat& B, double rtol);

/// The index-th singular value of B counting from 1 (its smallest when index = cols):
/// inf for index 0, 0 when B has fewer than `index` singular values.
double singular_value(const Mat& B, Eigen::Index index);

/// Lower Cholesky factor L of a symmetric S; false when a squared pivot falls below
/// rel times the largest diagonal entry (S singular or nearly so at that scale).
bool cholesky(const Mat& S, double rel, Mat& L);
/// (L L^T)^-1 B.
Mat cholesky_solve(const Mat& L, Mat B);

}  // namespace projctl
