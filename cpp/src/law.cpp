#include "projctl/law.hpp"

#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>

#include "laws/laws.hpp"
#include "projctl/tolerance.hpp"

namespace projctl {

const std::vector<const Law*>& laws() {
  static const std::vector<const Law*> registry{&law_files::kPaper, &law_files::kConsistent, &law_files::kSetpoint};
  return registry;
}

const Law& law_named(const std::string& name) {
  std::string choices;
  for (const Law* law : laws()) {
    if (name == law->name) return *law;
    choices += std::string(choices.empty() ? "'" : ", '") + law->name + "'";
  }
  throw std::invalid_argument("law must be one of " + choices + ", got '" + name + "'");
}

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
  if (target.kind == kTargetPiecewise) {
    const Vec& knots = target.p0;
    const Mat& C = target.table;
    const Eigen::Index segments = knots.size() - 1, k = C.cols();
    const Eigen::Index d1 = segments > 0 ? C.rows() / segments : 0;  // the degree + 1
    x.setZero(k);
    v.setZero(k);
    a.setZero(k);
    if (segments < 1 || d1 < 1) return;
    const bool before = !(t > knots(0)), after = t >= knots(segments);
    Eigen::Index seg = 0;
    if (after)
      seg = segments - 1;
    else if (!before)
      seg = std::min<Eigen::Index>(
          std::upper_bound(knots.data(), knots.data() + segments + 1, t) - knots.data() - 1, segments - 1);
    const double s = before ? 0.0 : after ? knots(segments) - knots(segments - 1) : t - knots(seg);
    const Eigen::Index r0 = seg * d1;
    for (Eigen::Index j = d1 - 1; j >= 0; --j) {  // Horner, for the value and its two derivatives
      a = a * s + 2.0 * v;
      v = v * s + x;
      x = x * s + C.row(r0 + j).transpose();
    }
    if (before || after) {  // held at rest
      v.setZero();
      a.setZero();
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

namespace {

constexpr Eigen::Index kTaskLuFrom = 6;

// (column by column: contiguous copies, where an indexed view goes entry by entry)
void passive_columns(const MatRef& A, const std::vector<int>& passive, Mat& Ap) {
  Ap.resize(A.rows(), static_cast<Eigen::Index>(passive.size()));
  for (size_t j = 0; j < passive.size(); ++j) Ap.col(static_cast<Eigen::Index>(j)) = A.col(passive[j]);
}

// sigma_min of A_p (r x m, r >= m > 0) and a lower bound on sigma_max (singular_extremes).
// Where A_p has independent blocks (ColumnBlocks: the legs), its singular values are the union
// of theirs, so each block has its own bound or SVD: for B equal blocks, 1/B^2 of the work.
// The factorizations the bound solves with are the ones the null space's routes then take
// (nsw.factored_of, nsw.block_factors): a one-block A_p's LU (square) or QR (tall) for the
// passive route, a square-block A_p's LUs per block likewise, and every block's LU or QR for
// the elimination of a leg's passive joints on the QR route by blocks.
void passive_extremes(const Mat& Ap, LawWorkspace& ws, double& smin, double& smax) {
  const Eigen::Index m = Ap.cols();
  const ColumnBlocks& bl = ws.ap_split;
  NullSpaceWork& nsw = ws.nsw;
  if (ws.ap_split.update(Ap)) {  // other blocks: their states do not apply
    ws.ap_ext.assign(bl.size(), ExtremesState());
    ws.ap_blocks.resize(bl.size());
    nsw.block_lus.resize(bl.size());
    nsw.block_qrs.resize(bl.size());
  }
  nsw.block_factors.assign(bl.size(), GramFactor());
  nsw.factored_blocks = &bl;
  if (bl.size() == 1 && Ap.rows() > m && !ws.ap_hub.empty() && ws.ap_hubqr.compute(Ap, ws.ap_hub)) {
    // A tall A_p, one block only through the floating base (double support): R of A_p P leg by
    // leg (HubQR), sigma(A_p P) = sigma(A_p). No factorization of A_p itself is left for the
    // null space's routes (the passive route, which factors it where it runs, fails there:
    // rank(A) > m). A square A_p (one foot down) keeps its LU, which the passive route takes.
    ws.ap_hubqr.gather(Ap, ws.ap_perm);
    GramFactor f;
    f.r = &ws.ap_hubqr.R();
    singular_extremes(ws.ap_perm, f, ws.ap_ext[0], smin, smax);
    ws.ap_by_hub = true;
    return;
  }
  if (bl.size() == 1) {
    const GramFactor f = factor_gram(Ap, nsw.lu, nsw.pqr);
    nsw.factored_of = &Ap;
    nsw.block_factors[0] = f;
    singular_extremes(Ap, f, ws.ap_ext[0], smin, smax);
    return;
  }
  const bool square = Ap.rows() == m && bl.square();
  if (square) {
    nsw.blu.assign(bl);
    nsw.factored_of = &Ap;
  }
  smin = std::numeric_limits<double>::infinity();
  smax = 0.0;
  for (size_t b = 0; b < bl.size(); ++b) {
    const auto rb = static_cast<Eigen::Index>(bl.rows[b].size()), mb = static_cast<Eigen::Index>(bl.cols[b].size());
    if (rb < mb) smin = 0.0;  // fewer rows than columns (or a zero column): rank deficient
    if (rb == 0) continue;
    ws.ap_blocks[b] = Ap(indices(bl.rows[b]), indices(bl.cols[b]));
    const GramFactor f = factor_gram(ws.ap_blocks[b], square ? nsw.blu.block(b) : nsw.block_lus[b], nsw.block_qrs[b]);
    nsw.block_factors[b] = f;
    double lo = 0.0, hi = 0.0;
    singular_extremes(ws.ap_blocks[b], f, ws.ap_ext[b], lo, hi);
    smax = std::max(smax, hi);
    if (rb >= mb) smin = std::min(smin, lo);
  }
}

// q_p_dot of eq. (3) from A_p, by the passive stage `lw` made at this A.
void passive_velocity_from(const MatRef& A, const VecRef& qdot_a, const std::vector<int>& active, double rtol,
                           LawWorkspace& lw, EstimatorWork& w, Vec& out) {
  w.Aq.setZero(A.rows());
  for (size_t i = 0; i < active.size(); ++i) w.Aq += A.col(active[i]) * qdot_a(static_cast<Eigen::Index>(i));
  if (passive_solve(lw, rtol, w.Aq, out)) {
    out = -out;
    return;
  }
  thin_svd(lw.Ap, rtol, nullptr, w.svd, w.aps);
  w.u.noalias() = w.aps.U.transpose() * w.Aq;
  w.u.array() /= w.aps.s.array();
  out.noalias() = -(w.aps.V * w.u);
}

}  // namespace

void estimator_step(const MatRef& A, const VecRef& phi, const Mat& Kw, double dt, const VecRef& qdot_a,
                    const std::vector<int>& active, const std::vector<int>& passive, bool correct, double rtol,
                    EstimatorWork& w, Vec& step, Vec& qdot_p) {
  LawWorkspace* lw = w.staged;
  if (!lw) {
    passive_stage(A, passive, w.hub, w.own);
    lw = &w.own;
  }
  if (correct) {
    w.kwphi.noalias() = Kw * phi;
    step.noalias() = lw->Ap.transpose() * w.kwphi;
    step *= -dt;
  } else {
    step.setZero(static_cast<Eigen::Index>(passive.size()));
  }
  if (passive.empty()) {
    qdot_p.resize(0);
    return;
  }
  passive_velocity_from(A, qdot_a, active, rtol, *lw, w, qdot_p);
}

void estimator_step(const MatRef& A, const VecRef& phi, const Mat& Kw, double dt, const VecRef& qdot_a,
                    const std::vector<int>& active, const std::vector<int>& passive, bool correct, double rtol,
                    Vec& step, Vec& qdot_p) {
  EstimatorWork w;
  estimator_step(A, phi, Kw, dt, qdot_a, active, passive, correct, rtol, w, step, qdot_p);
}

void jump_monitor(double& monitor, bool& jumped, const Vec& step, double dt, double threshold, double time,
                  double residual) {
  // A genuine motion moves the estimate through the feedforward, not the feedback: a large
  // feedback move means the estimate was far off, possibly converging onto another branch.
  const double size = step.size() ? step.cwiseAbs().maxCoeff() : 0.0;
  monitor = monitor * std::exp(-dt / time) + size;
  if (monitor > threshold)
    jumped = true;
  else if (jumped && monitor < kJumpSettled * threshold && residual <= kJumpSettledResidual)
    jumped = false;  // converged: the feedback has stopped moving the estimate, and the loops close
}

void passive_stage(const MatRef& A, const std::vector<int>& passive, const std::vector<int>& hub, LawWorkspace& ws) {
  passive_columns(A, passive, ws.Ap);
  const Eigen::Index m = ws.Ap.cols();
  ws.nsw.factored_of = nullptr;  // (an earlier step's factorizations are never taken for this one's)
  ws.nsw.factored_blocks = nullptr;
  ws.ap_by_hub = false;
  positions(hub, passive, ws.ap_hub);  // the hub's columns among A_p's (all passive, or none)
  double smin = std::numeric_limits<double>::quiet_NaN(), smax = 0.0;
  if (m > 0 && ws.Ap.rows() < m) {
    smin = 0.0;
    ws.nsw.block_factors.clear();
  } else if (m > 0) {
    passive_extremes(ws.Ap, ws, smin, smax);
  }
  ws.ap_sigma_min = smin;
  ws.ap_sigma_max = smax;
}

bool passive_solve(LawWorkspace& ws, double rtol, const VecRef& y, Vec& x) {
  const Mat& Ap = ws.Ap;
  const Eigen::Index m = Ap.cols();
  x.resize(m);
  if (m == 0) return true;
  if (!(ws.ap_sigma_min > threshold(Ap.norm(), rtol))) return false;
  if (ws.ap_by_hub) {
    ws.ap_hubqr.solve(y, x);
    return true;
  }
  const NullSpaceWork& nsw = ws.nsw;
  const ColumnBlocks& bl = ws.ap_split;
  if (bl.size() == 0 || nsw.block_factors.size() != bl.size()) return false;
  // B x = v by B's factor (B r_b x m_b, r_b >= m_b, of full column rank): v = Q^T v, then R^-1
  // on its head (a QR), or the LU's solve (square)
  auto solve = [](const GramFactor& f, auto& v, auto& u) {
    if (f.lu) {
      u = v;
      f.lu->solve_in_place(u);
      return true;
    }
    if (!f.qr) return false;
    f.qr->apply_qt(v);
    u = v.head(u.size());
    triangular_solve(f.qr->matrix(), Triangle::kUpper, u);
    return true;
  };
  if (bl.size() == 1) {  // (one block: the whole A_p factored, its zero rows included)
    ws.ap_y = y;
    return solve(nsw.block_factors[0], ws.ap_y, x);
  }
  ws.ap_y.resize(y.size());
  ws.ap_x.resize(m);
  for (size_t b = 0; b < bl.size(); ++b) {  // (the rows of no block read no passive joint)
    auto v = ws.ap_y.head(static_cast<Eigen::Index>(bl.rows[b].size()));
    auto u = ws.ap_x.head(static_cast<Eigen::Index>(bl.cols[b].size()));
    v = y(indices(bl.rows[b]));
    if (!solve(nsw.block_factors[b], v, u)) return false;
    x(indices(bl.cols[b])) = u;
  }
  return true;
}

void control_step(const MatRef& M, const VecRef& h, const VecRef& g, const MatRef& A, const VecRef& Adot,
                  const VecRef& qdot, const MatRef& L, const VecRef& Ldot, const VecRef& x, const VecRef& xd,
                  const VecRef& vd, const VecRef& ad, const LawParams& law, LawWorkspace& ws, LawResult& out,
                  bool staged) {
  const Eigen::Index N = qdot.size();
  // The Assumption 1 margin sigma_min(A_p) first: its factorizations also serve the null
  // space's routes (null_space_only).
  if (!staged) passive_stage(A, law.passive, law.hub, ws);
  ws.drift_done = false;
  const Eigen::Index m = ws.Ap.cols();
  PassiveSplit split{&law.active, &law.passive, m > 0 ? ws.ap_sigma_min : std::numeric_limits<double>::infinity(),
                     ws.ap_sigma_max, &ws.Ap, &ws.ap_split, &ws.a_split, law.hub.empty() ? nullptr : &law.hub};
  if (ws.ap_by_hub) split.hub_qr = &ws.ap_hubqr;  // (the legs' passive joints eliminated through it)
  null_space_only(A, N, law.rtol, ws.nsw, ws.ns, &split);
  const NullSpace& ns = ws.ns;
  const Eigen::Index d = ns.Z.cols();
  const Eigen::Index k = L.rows();
  // Lambda X: a coordinate task's rows gathered (what the product gives, without the product)
  const std::vector<int>& tc = law.task_columns;
  const bool gather = static_cast<Eigen::Index>(tc.size()) == k && k > 0;
  if (gather) {
    ws.xdot.resize(k);
    ws.LZ.resize(k, d);
    for (Eigen::Index i = 0; i < k; ++i) {
      const auto c = static_cast<Eigen::Index>(tc[static_cast<size_t>(i)]);
      ws.xdot(i) = qdot(c);
      ws.LZ.row(i) = ns.Z.row(c);
    }
  } else {
    ws.xdot.noalias() = L * qdot;
    ws.LZ.noalias() = L * ns.Z;
  }
  // The consistent law without damping, with as many task coordinates as degrees of freedom
  // (Lambda Z square, above 6 x 6): where the margin puts sigma_min(Lambda Z) above the rank
  // rule's threshold at ||Lambda Z||_F >= sigma_max, Lambda Z is invertible and
  // (Lambda Z)^+ w = (Lambda Z)^-1 w, by the margin's LU. Otherwise the thin SVD (and its
  // rule). Up to 6 x 6 the warm SVD's sweep costs as little as the LU and the bound (measured
  // along the Stewart platform's path, d = 6). Where the bound did not answer (the smallest
  // singular values close together), its full SVD ran on top of the LU: the SVD alone then
  // serves the next 32 steps.
  bool task_lu = false;
  if (ws.lz_wait > 0) {
    --ws.lz_wait;
  } else if (law.law->inverts_task_map && law.damping == 0.0 && k == d && d > kTaskLuFrom) {
    ws.lz_lu.compute(ws.LZ);
    GramFactor f;
    f.lu = &ws.lz_lu;
    double hi = 0.0;
    if (!singular_extremes(ws.LZ, f, ws.lz_ext, out.sc[kTask], hi)) ws.lz_wait = 32;
    task_lu = out.sc[kTask] > threshold(ws.LZ.norm(), law.rtol);
  }
  if (!task_lu) {
    thin_svd(ws.LZ, law.rtol, &ws.lz, ws.svd_lz, ws.lzs);
    out.sc[kTask] = ws.lzs.all.size() >= k ? ws.lzs.all(k - 1) : 0.0;
  }
  const LawInputs in{M, h, g, A, Adot, qdot, L, Ldot, x, xd, vd, ad, ns, task_lu};
  law.law->torque(in, law, ws, out.qdd, ws.tau);
  out.b.noalias() = ns.Z.transpose() * ws.tau;
  out.tau_par.noalias() = ns.Z * out.b;
  const Eigen::Index n = static_cast<Eigen::Index>(law.active.size());
  out.Za.resize(n, d);
  for (Eigen::Index i = 0; i < n; ++i) out.Za.row(i) = ns.Z.row(law.active[static_cast<size_t>(i)]);
  // tau_a = (Z_a^T)^+ b, the minimum-norm solution of Z_a^T tau_a = b (eq. (15)). Z has
  // orthonormal columns, so sigma_max(Z_a) <= 1 and the rank rule's threshold is rtol; where the
  // margin puts sigma_min(Z_a) above it, Z_a has full column rank d and tau_a is unique: Z_a^-T b
  // by the margin's LU (as many motors as degrees of freedom), or Q R^-T b by its QR (more
  // motors). Otherwise the thin SVD (and its rule).
  double actuation = std::numeric_limits<double>::infinity();
  bool solved = false;
  out.za_factored = false;
  if (d > 0 && n >= d) {
    const GramFactor f = factor_gram(out.Za, ws.za_lu, ws.za_qr);
    double hi = 0.0;
    singular_extremes(out.Za, f, ws.za_ext, actuation, hi);
    if (actuation > threshold(1.0 + 1e-12, law.rtol)) {
      if (n == d) {  // tau_a = Z_a^-T b
        out.tau_a = out.b;
        ws.za_lu.solve_transposed_in_place(out.tau_a);
      } else {  // Z_a = Q R of full column rank: tau_a = Q [R^-T b; 0], the minimum-norm solution
        out.tau_a.setZero(n);
        auto head = out.tau_a.head(d);
        head = out.b;
        triangular_solve(ws.za_qr.matrix(), Triangle::kUpperTransposed, head);
        ws.za_qr.apply_q(out.tau_a);
      }
      solved = true;
      out.za_factored = true;
    }
  }
  if (!solved) {
    thin_svd(out.Za, law.rtol, &ws.za, ws.svd_za, ws.zas);
    const ThinSvd& za = ws.zas;
    ws.tb.noalias() = za.V.transpose() * out.b;
    ws.tb.array() /= za.s.array();
    out.tau_a.noalias() = za.U * ws.tb;
    if (d > 0) actuation = za.all.size() >= d ? za.all(d - 1) : 0.0;
  }
  ws.res.noalias() = out.Za.transpose() * out.tau_a;
  ws.res -= out.b;
  out.tau_perp = -out.tau_par;
  for (Eigen::Index i = 0; i < n; ++i) out.tau_perp(law.active[static_cast<size_t>(i)]) += out.tau_a(i);
  out.sc[kRank] = static_cast<double>(ns.rank);
  out.sc[kAssumption1] = split.sigma_min;
  out.sc[kActuation] = actuation;
  out.sc[kError] = ws.res.norm();
  out.sc[kDemand] = out.b.norm();
}

LawResult control_step(const MatRef& M, const VecRef& h, const VecRef& g, const MatRef& A, const VecRef& Adot,
                       const VecRef& qdot, const MatRef& L, const VecRef& Ldot, const VecRef& x, const VecRef& xd,
                       const VecRef& vd, const VecRef& ad, const LawParams& law) {
  LawWorkspace ws;
  LawResult out;
  control_step(M, h, g, A, Adot, qdot, L, Ldot, x, xd, vd, ad, law, ws, out);
  return out;
}

}  // namespace projctl
