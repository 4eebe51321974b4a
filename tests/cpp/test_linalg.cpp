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
  {
    // A_p of two tall legs on a floating base (hub: columns 1, 6, 9): HubQR's R is upper
    // triangular with R^T R = (B P)^T (B P), and its least squares are the normal equations'
    const int rows = 14, m = 14;
    const std::vector<int> hub{1, 6, 9};
    Mat B = Mat::Zero(rows, m);
    const std::vector<int> leg1{0, 3, 5, 7, 10}, leg2{2, 4, 8, 11, 12, 13};
    for (int i = 0; i < 7; ++i)
      for (int c : leg1) B(i, c) = static_cast<double>(std::rand()) / RAND_MAX - 0.5;
    for (int i = 7; i < 14; ++i)
      for (int c : leg2) B(i, c) = static_cast<double>(std::rand()) / RAND_MAX - 0.5;
    for (int i = 0; i < rows; ++i)
      for (int c : hub) B(i, c) = static_cast<double>(std::rand()) / RAND_MAX - 0.5;
    HubQR f;
    CHECK(f.compute(B, hub));
    Mat Bp;
    f.gather(B, Bp);
    const Mat& R = f.R();
    CHECK(R.triangularView<Eigen::StrictlyLower>().toDenseMatrix().norm() == 0.0);
    CHECK((R.transpose() * R - Bp.transpose() * Bp).norm() <= 1e-12 * Bp.squaredNorm());
    const Vec y = Vec::Random(rows);
    Vec x;
    f.solve(y, x);
    const Vec want = (B.transpose() * B).ldlt().solve(B.transpose() * y);
    CHECK((x - want).norm() <= 1e-9 * want.norm());
    // the null space through the hub of [B^T's first rows]: a wide A whose legs share the hub
    NullSpaceWork work;
    NullSpace ns;
    const Mat A = B.topRows(9);  // (leg 1 tall, 7 rows on 5 joints: its rows constrain the hub; leg 2 wide, 2 on 6)
    const std::vector<int> active{0, 2}, passive{1, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13};
    PassiveSplit split{&active, &passive, 0.0, 0.0, nullptr, nullptr, nullptr, &hub};
    null_space_only(A, m, 1e-9, work, ns, &split);
    const Eigen::FullPivLU<Mat> lu(A);
    CHECK(ns.route == kRouteHub);
    CHECK(ns.rank == lu.rank());
    CHECK((A * ns.Z).norm() <= 1e-12 * A.norm());
    CHECK((ns.Z.transpose() * ns.Z - Mat::Identity(ns.Z.cols(), ns.Z.cols())).norm() <= 1e-12);
    CHECK(ns.Z.cols() == m - lu.rank());
  }
  return projctl_test::failures();
}
