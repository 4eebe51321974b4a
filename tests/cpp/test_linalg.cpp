// The small dense kernels (projctl/linalg.hpp) against Eigen's own decompositions.
#include <Eigen/Dense>

#include "check.hpp"
#include "projctl/linalg.hpp"

using namespace projctl;

int main() {
  std::srand(3);
  for (int n : {1, 2, 3, 5, 8, 13}) {
    // the thin SVD reconstructs B and its singular values are JacobiSVD's
    const Mat B = Mat::Random(n + 2, n);
    const ThinSvd s = thin_svd(B, 1e-9);
    const Mat back = s.U * s.s.asDiagonal() * s.V.transpose();
    CHECK((back - B).norm() <= 1e-12 * B.norm());
    const Eigen::JacobiSVD<Mat> ref(B);
    CHECK((s.all - ref.singularValues()).norm() <= 1e-12 * ref.singularValues()(0));
    // triangular solves against Eigen's triangularView
    Mat T = Mat::Random(n, n);
    T.diagonal().array() += 4.0;
    Mat X = Mat::Random(n, 3);
    const Mat want = T.triangularView<Eigen::Lower>().solve(X);
    triangular_solve(T, Triangle::kLower, X);
    CHECK((X - want).norm() <= 1e-12 * want.norm());
    // the LU of a square matrix solves it
    Mat A = Mat::Random(n, n);
    A.diagonal().array() += 3.0;
    SmallLU lu;
    lu.compute(A);
    Vec x = Vec::Random(n);
    const Vec rhs = A * x;
    Vec got = rhs;
    lu.solve_in_place(got);
    CHECK((got - x).norm() <= 1e-10 * x.norm());
  }
  return projctl_test::failures();
}
