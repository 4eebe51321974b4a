#include "projctl/linalg.hpp"

#include <Eigen/Cholesky>
#include <Eigen/SVD>
#include <limits>

#include "projctl/tolerance.hpp"

namespace projctl {

namespace {

// Up to this many columns the one-sided Jacobi SVD is used: faster than bidiagonalization
// at these sizes, and accurate to high relative precision on tiny singular values, which
// makes the rank decision reliable. Above it, Eigen's divide and conquer.
constexpr Eigen::Index kJacobiMaxCols = 10;

Eigen::Index count_rank(const Vec& s, double rtol) {
  if (s.size() == 0) return 0;
  const double tol = threshold(s(0), rtol);
  Eigen::Index k = 0;
  for (Eigen::Index i = 0; i < s.size(); ++i)
    if (s(i) > tol) ++k;
  return k;
}

template <class Svd>
void take(const Svd& svd, double rtol, bool full_v, Mat& U, Vec& s, Mat& V, Vec& all, Eigen::Index& rank) {
  all = svd.singularValues();
  rank = count_rank(all, rtol);
  U = svd.matrixU().leftCols(rank);
  s = all.head(rank);
  V = full_v ? Mat(svd.matrixV()) : Mat(svd.matrixV().leftCols(rank));
}

void decompose(const Mat& B, double rtol, bool full_v, Mat& U, Vec& s, Mat& V, Vec& all, Eigen::Index& rank) {
  const unsigned options = Eigen::ComputeThinU | (full_v ? Eigen::ComputeFullV : Eigen::ComputeThinV);
  if (B.cols() <= kJacobiMaxCols || B.rows() <= kJacobiMaxCols) {
    Eigen::JacobiSVD<Mat> svd(B, options);
    take(svd, rtol, full_v, U, s, V, all, rank);
  } else {
    Eigen::BDCSVD<Mat> svd(B, options);
    take(svd, rtol, full_v, U, s, V, all, rank);
  }
}

}  // namespace

ThinSvd thin_svd(const Mat& B, double rtol) {
  ThinSvd out;
  if (B.size() == 0) {
    out.U = Mat(B.rows(), 0);
    out.s = Vec(0);
    out.V = Mat(B.cols(), 0);
    out.all = Vec(0);
    return out;
  }
  decompose(B, rtol, false, out.U, out.s, out.V, out.all, out.rank);
  return out;
}

NullSpace null_space(const Mat& A, Eigen::Index N, double rtol) {
  NullSpace out;
  if (A.rows() == 0) {
    out.Z = Mat::Identity(N, N);
    out.U = Mat(0, 0);
    out.s = Vec(0);
    out.V = Mat(N, 0);
    return out;
  }
  Mat Vfull;
  Vec all;
  decompose(A, rtol, true, out.U, out.s, Vfull, all, out.rank);
  out.V = Vfull.leftCols(out.rank);
  out.Z = Vfull.rightCols(N - out.rank);
  return out;
}

Vec pinv_apply(const Mat& U, const Vec& s, const Mat& V, const Vec& b) {
  return V * (U.transpose() * b).cwiseQuotient(s);
}

Mat pinv(const Mat& B, double rtol) {
  const ThinSvd svd = thin_svd(B, rtol);
  return svd.V * svd.s.cwiseInverse().asDiagonal() * svd.U.transpose();
}

double singular_value(const Mat& B, Eigen::Index index) {
  if (index == 0) return std::numeric_limits<double>::infinity();
  if (std::min(B.rows(), B.cols()) < index) return 0.0;
  return thin_svd(B, 1.0).all(index - 1);
}

bool cholesky(const Mat& S, double rel, Mat& L) {
  const Eigen::Index n = S.rows();
  L.setZero(n, n);
  const double dmax = n ? S.diagonal().maxCoeff() : 0.0;
  for (Eigen::Index j = 0; j < n; ++j) {
    double p = S(j, j) - L.row(j).head(j).squaredNorm();
    if (!(p > rel * dmax)) return false;
    const double d = std::sqrt(p);
    L(j, j) = d;
    for (Eigen::Index i = j + 1; i < n; ++i) L(i, j) = (S(i, j) - L.row(i).head(j).dot(L.row(j).head(j))) / d;
  }
  return true;
}

Mat cholesky_solve(const Mat& L, Mat B) {
  L.triangularView<Eigen::Lower>().solveInPlace(B);
  L.transpose().triangularView<Eigen::Upper>().solveInPlace(B);
  return B;
}

}  // namespace projctl
