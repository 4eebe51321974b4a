#include "projctl/law.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

namespace projctl {

namespace {

Mat columns(const MatRef& A, const std::vector<int>& cols) {
  Mat out(A.rows(), static_cast<Eigen::Index>(cols.size()));
  for (size_t j = 0; j < cols.size(); ++j) out.col(static_cast<Eigen::Index>(j)) = A.col(cols[j]);
  return out;
}

Mat rows_of(const Mat& A, const std::vector<int>& rows) {
  Mat out(static_cast<Eigen::Index>(rows.size()), A.cols());
  for (size_t i = 0; i < rows.size(); ++i) out.row(static_cast<Eigen::Index>(i)) = A.row(rows[i]);
  return out;
}

}  // namespace

void target_at(const Target& target, double t, long row, Vec& x, Vec& v, Vec& a) {
  if (target.kind == kTargetExplicit) {
    x = target.p0;
    v = target.p1;
    a = target.p2;
    return;
  }
  if (target.kind == kTargetSine) {
    const Eigen::Index k = target.p0.size();
    x.resize(k);
    v.resize(k);
    a.resize(k);
    for (Eigen::Index i = 0; i < k; ++i) {
      const double arg = target.p2(i) * t + target.p3(i);
      const double s = std::sin(arg), c = std::cos(arg);
      x(i) = target.p0(i) + target.p1(i) * s;
      v(i) = target.p1(i) * target.p2(i) * c;
      a(i) = -target.p1(i) * target.p2(i) * target.p2(i) * s;
    }
    return;
  }
  long i = row >= 0 ? row : std::lround((t - target.t0) / target.h);
  i = std::min<long>(std::max<long>(i, 0), static_cast<long>(target.table.rows()) - 1);
  const Eigen::Index k = target.table.cols() / 3;
  x = target.table.row(i).segment(0, k).transpose();
  v = target.table.row(i).segment(k, k).transpose();
  a = target.table.row(i).segment(2 * k, k).transpose();
}

Vec passive_velocity(const Mat& A, const VecRef& qdot_a, const std::vector<int>& active,
                     const std::vector<int>& passive, double rtol) {
  const Eigen::Index m = static_cast<Eigen::Index>(passive.size());
  if (m == 0) return Vec(0);
  const Mat Ap = columns(A, passive);
  const Vec Aq = columns(A, active) * qdot_a;
  // Where A_p is well conditioned (no Cholesky pivot of A_p^T A_p below 1e-8 of the largest,
  // so cond(A_p) < 1e4 and the normal equations lose at most 1e-8 relative), the normal
  // equations, which cost a fraction of an SVD; else A_p^+ by the rank rule.
  Mat L;
  if (cholesky(Ap.transpose() * Ap, 1e-8, L)) return -cholesky_solve(L, Ap.transpose() * Aq);
  const ThinSvd svd = thin_svd(Ap, rtol);
  return -pinv_apply(svd.U, svd.s, svd.V, Aq);
}

void estimator_step(const Mat& A, const Vec& phi, const Mat& Kw, double dt, const VecRef& qdot_a,
                    const std::vector<int>& active, const std::vector<int>& passive, bool correct, double rtol,
                    Vec& step, Vec& qdot_p) {
  if (correct)
    step = -dt * (columns(A, passive).transpose() * (Kw * phi));
  else
    step = Vec::Zero(static_cast<Eigen::Index>(passive.size()));
  qdot_p = passive_velocity(A, qdot_a, active, passive, rtol);
}

void jump_monitor(double& monitor, bool& jumped, const Vec& step, double dt, double threshold, double time) {
  // A genuine motion moves the estimate through the feedforward, not the feedback: a large
  // feedback move means the estimate was far off, possibly converging onto another branch.
  const double size = step.size() ? step.cwiseAbs().maxCoeff() : 0.0;
  monitor = monitor * std::exp(-dt / time) + size;
  jumped = jumped || monitor > threshold;
}

LawResult control_step(const MatRef& M, const VecRef& h, const VecRef& g, const MatRef& A, const VecRef& Adot,
                       const VecRef& qdot, const MatRef& L, const VecRef& Ldot, const VecRef& x, const VecRef& xd,
                       const VecRef& vd, const VecRef& ad,
                       const LawParams& law, LawWorkspace* ws) {
  const Eigen::Index N = qdot.size();
  const NullSpace ns = null_space(A, N, law.rtol);
  const Eigen::Index d = ns.Z.cols();
  const Eigen::Index k = L.rows();
  const Vec xdot = L * qdot;
  const ThinSvd lz = thin_svd(L * ns.Z, law.rtol, ws ? &ws->lz : nullptr);
  LawResult out;
  out.sc[kTask] = lz.all.size() >= k ? lz.all(k - 1) : 0.0;
  Vec tau;
  if (law.law == kLawPaper) {
    const Vec bracket = ad - Ldot + law.Kd * (vd - xdot) + law.Kp * (xd - x);
    out.qdd = pinv(L, law.rtol) * bracket;
    tau = h + M * out.qdd;
  } else if (law.law == kLawConsistent) {
    // qdd* = Z (Lambda Z)^+ w - A^+ Adot q_dot,
    // w = a* - Lambdadot q_dot + Lambda A^+ Adot q_dot, a* = xdd_d + K_D (xd_dot - x_dot) + K_P (x_d - x)
    const Vec drift = ns.Apinv * Adot;
    const Vec w = L * drift + ad - Ldot + law.Kd * (vd - xdot) + law.Kp * (xd - x);
    Vec u = lz.U.transpose() * w;
    for (Eigen::Index i = 0; i < u.size(); ++i) {
      const double s = lz.s(i);
      u(i) *= law.damping > 0.0 ? s / (s * s + law.damping * law.damping) : 1.0 / s;
    }
    out.qdd = ns.Z * (lz.V * u) - drift;
    tau = M * out.qdd + h;
  } else {
    out.qdd = Vec::Zero(N);
    tau = g - L.transpose() * (law.Kd * xdot + law.Kp * (x - xd));
  }
  out.b = ns.Z.transpose() * tau;
  out.tau_par = ns.Z * out.b;
  out.Za = rows_of(ns.Z, law.active);
  // tau_a = (Z_a^T)^+ b, the minimum-norm solution of Z_a^T tau_a = b (eq. (15))
  const ThinSvd za = thin_svd(out.Za, law.rtol, ws ? &ws->za : nullptr);
  out.tau_a = za.U * (za.V.transpose() * out.b).cwiseQuotient(za.s);
  const double err = (out.Za.transpose() * out.tau_a - out.b).norm();
  out.tau_perp = -out.tau_par;
  for (size_t i = 0; i < law.active.size(); ++i) out.tau_perp(law.active[i]) += out.tau_a(static_cast<Eigen::Index>(i));
  out.sc[kRank] = static_cast<double>(ns.rank);
  out.sc[kAssumption1] =
      singular_value(columns(A, law.passive), static_cast<Eigen::Index>(law.passive.size()), ws ? &ws->ap : nullptr);
  out.sc[kActuation] = d > 0 ? (za.all.size() >= d ? za.all(d - 1) : 0.0) : std::numeric_limits<double>::infinity();
  out.sc[kError] = err;
  out.sc[kDemand] = out.b.norm();
  return out;
}

}  // namespace projctl
