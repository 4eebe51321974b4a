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
  {
    // sigma_min along a fast path of tall B = U_k diag(s) V^T (U_k turned by a Givens rotation
    // a step, so ||B_k - B_0||_F passes Weyl's gap s_2 - s_1 = 0.45 within a few steps): once
    // past it, the trace bound certifies each step, the value JacobiSVD's to 5e-11
    const int rows = 9, n = 6;
    const Vec s = (Vec(n) << 3.0, 2.0, 1.5, 1.0, 0.5, 0.05).finished();
    const Eigen::HouseholderQR<Mat> qu(Mat::Random(rows, rows)), qv(Mat::Random(n, n));
    Mat U = qu.householderQ(), S = Mat::Zero(rows, n);
    const Mat V = qv.householderQ();
    S.diagonal() = s;
    const double c = std::cos(0.05), sn = std::sin(0.05);
    ExtremesState st;
    SmallLU lu;
    SmallQR qr;
    int certified = 0;
    for (int k = 0; k < 30; ++k) {
      for (int i = 0; i < rows; ++i) {  // U <- U G, G turning columns (k mod rows, k + 1 mod rows)
        const int a = k % rows, b = (k + 1) % rows;
        const double ua = U(i, a), ub = U(i, b);
        U(i, a) = c * ua - sn * ub;
        U(i, b) = sn * ua + c * ub;
      }
      const Mat B = U * S * V.transpose();
      double smin = 0.0, smax = 0.0;
      const bool bound = singular_extremes(B, factor_gram(B, lu, qr), st, smin, smax);
      CHECK_NEAR(smin, 0.05, 5e-11 * 0.05);
      CHECK(smax <= 3.0 * (1 + 1e-12) && smax >= 0.5);
      if (k >= 10) certified += bound ? 1 : 0;
    }
    CHECK(certified == 20);
  }
  return projctl_test::failures();
}
