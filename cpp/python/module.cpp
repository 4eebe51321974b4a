// projctl._core: the compiled core (cpp/src) as the Python layers see it.
//
// Small arguments travel as Eigen vectors and matrices (nanobind copies numpy arrays into
// them). One binding file per concept: allocation.cpp, controller.cpp, and this file for the
// evaluator, the plant, the loop, the law's pieces and the test hooks (projctl._core.testing).
#include <nanobind/eigen/dense.h>
#include <nanobind/nanobind.h>
#include <nanobind/ndarray.h>
#include <nanobind/stl/shared_ptr.h>
#include <nanobind/stl/string.h>
#include <nanobind/stl/tuple.h>
#include <nanobind/stl/vector.h>

#include <chrono>
#include <cstdint>
#include <cstring>
#include <limits>
#include <stdexcept>

#include "bindings.hpp"
#include "projctl/controller.hpp"
#include "projctl/description.hpp"
#include "projctl/dynamics.hpp"
#include "projctl/evaluator.hpp"
#include "projctl/law.hpp"
#include "projctl/tolerance.hpp"

namespace nb = nanobind;
using namespace nb::literals;
using projctl::Mat;
using projctl::Vec;

namespace {

using RowMat = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
using Out1 = nb::ndarray<double, nb::ndim<1>, nb::c_contig, nb::device::cpu>;
using Ints = std::vector<int>;

Array1 empty_array() {
  double* data;
  return new_array(0, &data);
}

template <class V>
double* put(double* out, const V& v) {
  for (Eigen::Index i = 0; i < v.size(); ++i) out[i] = v(i);
  return out + v.size();
}

std::vector<projctl::FrameMap> frame_maps(const Eigen::Matrix<int64_t, Eigen::Dynamic, Eigen::Dynamic>& ints,
                                          const RowMat& S, const RowMat& Rt, const RowMat& pt) {
  // ints: K x 8; S, Rt: K x 9 (row-major 3 x 3 each); pt: K x 3
  std::vector<projctl::FrameMap> maps(static_cast<size_t>(ints.rows()));
  for (Eigen::Index k = 0; k < ints.rows(); ++k) {
    auto& mp = maps[static_cast<size_t>(k)];
    mp.ia = static_cast<int>(ints(k, 0));
    mp.ib = static_cast<int>(ints(k, 1));
    mp.nt = static_cast<int>(ints(k, 2));
    mp.nr = static_cast<int>(ints(k, 3));
    mp.row = static_cast<int>(ints(k, 4));
    for (int i = 0; i < 3; ++i) mp.rc[i] = static_cast<int>(ints(k, 5 + i));
    for (int i = 0; i < 3; ++i)
      for (int j = 0; j < 3; ++j) {
        mp.S(i, j) = S(k, 3 * i + j);
        mp.Rt(i, j) = Rt(k, 3 * i + j);
      }
    mp.pt = pt.row(k).transpose();
  }
  return maps;
}

}  // namespace

NB_MODULE(_core, m) {
  m.doc() = "The compiled core of projctl (C++ against Pinocchio and Eigen).";
  m.attr("DEFAULT_RTOL") = projctl::kDefaultRtol;
  m.attr("EXACT_RTOL") = projctl::kExactRtol;
  bind_allocation(m);
  bind_contact(m);
  bind_controller(m);
  m.def("threshold", &projctl::threshold, "s_max"_a, "rtol"_a);
  m.def("is_exact", &projctl::is_exact, "error"_a, "demand"_a);

  nb::class_<projctl::Evaluator>(m, "Evaluator")
      .def("__init__",
           [](projctl::Evaluator* self, const std::string& model_text, const std::vector<int64_t>& frames,
              const Eigen::Matrix<int64_t, Eigen::Dynamic, Eigen::Dynamic>& ints, const RowMat& S, const RowMat& Rt,
              const RowMat& pt, const std::vector<int>& sizes) {
             if (sizes.size() != 6) throw std::invalid_argument("sizes: six counts");
             projctl::PlanSizes s{sizes[0], sizes[1], sizes[2], sizes[3], sizes[4], sizes[5]};
             std::vector<pinocchio::FrameIndex> ids(frames.begin(), frames.end());
             new (self) projctl::Evaluator(projctl::Evaluator::from_text(model_text, ids, frame_maps(ints, S, Rt, pt), s));
           },
           "model_text"_a, "frames"_a, "ints"_a, "S"_a, "Rt"_a, "pt"_a, "sizes"_a)
      .def_prop_ro("nq", &projctl::Evaluator::nq)
      .def_prop_ro("nv", &projctl::Evaluator::nv)
      .def("terms",
           [](projctl::Evaluator& ev, const Vec& q, const Vec& qdot, bool tasks) {
             projctl::Terms t = ev.terms(q, qdot, tasks);
             return nb::make_tuple(RowMat(t.M), Vec(t.nle - t.g), t.g, t.values, RowMat(t.jacobian), t.drift);
           },
           "q"_a, "qdot"_a, "tasks"_a)
      .def("maps",
           [](projctl::Evaluator& ev, const Vec& q, bool jacobians, bool tasks) {
             Vec val;
             Mat jac;
             ev.maps(q, jacobians, tasks, val, jac);
             return nb::make_tuple(val, RowMat(jac));
           },
           "q"_a, "jacobians"_a, "tasks"_a)
      .def("values", &projctl::Evaluator::values, "q"_a)
      .def("qdd",
           [](projctl::Evaluator& ev, const Vec& q, const Vec& qdot, const Vec& tau, double alpha, double beta,
              double rtol) { return projctl::evaluate_qdd(ev, q, qdot, tau, alpha, beta, rtol); },
           "q"_a, "qdot"_a, "tau"_a, "alpha"_a, "beta"_a, "rtol"_a)
      .def("bare_seconds",
           [](projctl::Evaluator& ev, const Vec& q, const Vec& v, int repeats) {
             // The Pinocchio calls of one control step, timed in C++: one pass, crba with
             // every frame's placement and LOCAL Jacobian (the estimator reads the closures'),
             // then nonLinearEffects with the frames' accelerations. The floor of `update`.
             const auto& s = ev.sizes();
             const auto start = std::chrono::steady_clock::now();
             for (int i = 0; i < repeats; ++i) {
               ev.kinematics(q, s.frames);
               ev.motion(v, s.frames, false);
             }
             const std::chrono::duration<double> took = std::chrono::steady_clock::now() - start;
             return took.count() / repeats;
           },
           "q"_a, "v"_a, "repeats"_a);

  nb::class_<projctl::Plant>(m, "Plant")
      .def("__init__",
           [](projctl::Plant* self, std::shared_ptr<projctl::Evaluator> ev, const Ints& active, double alpha,
              double beta, double rtol, double h, int substeps) {
             new (self) projctl::Plant(ev, active, alpha, beta, rtol, h, substeps);
           },
           "evaluator"_a, "active"_a, "alpha"_a, "beta"_a, "rtol"_a, "h"_a, "substeps"_a)
      .def("period",
           [](projctl::Plant& p, const Vec& q0, const Vec& v0, const Vec& tau_a) -> Array1 {
             // [q; q_dot; the values of every frame map at the final q], or empty when tau_a
             // is not finite or not of the motors' length.
             if (tau_a.size() != static_cast<Eigen::Index>(p.active().size())) return empty_array();
             Vec q = q0, v = v0;
             if (!p.period(q, v, tau_a)) return empty_array();
             const Vec values = p.values(q);
             double* out;
             Array1 arr = new_array(static_cast<size_t>(q.size() + v.size() + values.size()), &out);
             put(put(put(out, q), v), values);
             return arr;
           },
           "q"_a, "qdot"_a, "tau_a"_a)
      .def("set_friction", &projctl::Plant::set_friction, "viscous"_a, "coulomb"_a, "coulomb_velocity"_a);

  m.def(
      "simulate",
      [](projctl::Plant& plant, PyController& c, const Vec& q, const Vec& v, const Vec& qhat,
         const Vec& feedforward, double monitor, bool jumped, double dt, double divergence2, nb::tuple log) {
        // log: the LogArrays fields, C-contiguous, float64 except status (int64)
        using D = nb::ndarray<double, nb::c_contig, nb::device::cpu>;
        using I = nb::ndarray<int64_t, nb::c_contig, nb::device::cpu>;
        auto d = [&](size_t i) { return nb::cast<D>(log[i]); };
        D t = d(0), lq = d(1), lv = d(2), lh = d(3), ltau = d(4), lx = d(5), lxd = d(6), lphi = d(7), ln = d(8),
          le = d(9), la1 = d(11), lac = d(12), lta = d(13);
        I ls = nb::cast<I>(log[10]);
        projctl::LogView view;
        view.steps = static_cast<int64_t>(t.shape(0));
        view.t = t.data();
        view.q = lq.data();
        view.qdot = lv.data();
        view.qhat_p = lh.data();
        view.tau_a = ltau.data();
        view.x = lx.data();
        view.x_d = lxd.data();
        view.phi = lphi.data();
        view.tau_par_norm = ln.data();
        view.tangential_error = le.data();
        view.status = ls.data();
        view.assumption1_margin = la1.data();
        view.actuation_margin = lac.data();
        view.task_margin = lta.data();
        D lw = d(14);
        if (lw.ndim() == 2 && lw.shape(1) > 0) {
          view.contact_wrench = lw.data();
          view.wrench_size = static_cast<int64_t>(lw.shape(1));
        }
        projctl::EstimatorState est;
        est.qhat = qhat;
        est.feedforward = feedforward;
        est.monitor = monitor;
        est.jumped = jumped;
        projctl::LoopEnd end;
        {
          nb::gil_scoped_release release;
          end = projctl::simulate(plant, *c.ctrl, c.rt->target(), q, v, est, dt, divergence2, view);
        }
        return nb::make_tuple(end.done, end.diverged, end.q, end.qdot, end.values, end.estimator.qhat,
                              end.estimator.feedforward, end.estimator.monitor, end.estimator.jumped, end.t_last);
      },
      "plant"_a, "controller"_a, "q"_a, "qdot"_a, "qhat"_a, "feedforward"_a, "monitor"_a, "jumped"_a,
      "dt"_a, "divergence2"_a, "log"_a);

  m.def(
      "control_step",
      [](const Mat& M, const Vec& h, const Vec& g, const Mat& A, const Vec& Adot, const Vec& qdot, const Mat& L,
         const Vec& Ldot, const Vec& x, const Vec& xd, const Vec& vd, const Vec& ad, const projctl::LawParams& law) {
        const projctl::LawResult r = projctl::control_step(M, h, g, A, Adot, qdot, L, Ldot, x, xd, vd, ad, law);
        Vec sc(projctl::kScalars);
        for (int i = 0; i < projctl::kScalars; ++i) sc(i) = r.sc[static_cast<size_t>(i)];
        return nb::make_tuple(r.tau_par, r.tau_a, RowMat(r.Za), r.b, sc, r.tau_perp, r.qdd);
      },
      "M"_a, "h"_a, "g"_a, "A"_a, "Adot"_a, "qdot"_a, "L"_a, "Ldot"_a, "x"_a, "xd"_a, "vd"_a, "ad"_a, "law"_a);
  m.def(
      "estimator_step",
      [](const Mat& A, const Vec& phi, const Mat& Kw, double dt, const Vec& qdot_a, const Ints& active,
         const Ints& passive, bool correct, double rtol, const Ints& hub) {
        Vec step, qdot_p;
        projctl::EstimatorWork work;  // (hub: coordinates of A, all passive, as LawParams takes them)
        std::vector<int> at;
        if (!projctl::positions(hub, passive, at))
          throw std::invalid_argument("hub: every entry must be a passive coordinate");
        work.hub = hub;
        projctl::estimator_step(A, phi, Kw, dt, qdot_a, active, passive, correct, rtol, work, step, qdot_p);
        return nb::make_tuple(step, qdot_p);
      },
      "A"_a, "phi"_a, "Kw"_a, "dt"_a, "qdot_a"_a, "active"_a, "passive"_a, "correct"_a, "rtol"_a, "hub"_a = Ints());
  m.def(
      "jump_monitor",
      [](double monitor, bool jumped, const Vec& step, double dt, double threshold, double time, double residual) {
        projctl::jump_monitor(monitor, jumped, step, dt, threshold, time, residual);
        return nb::make_tuple(monitor, jumped);
      },
      "monitor"_a, "jumped"_a, "step"_a, "dt"_a, "threshold"_a, "time"_a, "residual"_a);
  m.def("constrained_qdd",
        [](const Mat& M, const Vec& h, const Vec& tau, const Mat& A, const Vec& Adot, const Vec& phi, const Vec& qdot,
           double alpha, double beta, double rtol) {
          return projctl::constrained_qdd(M, h, tau, A, Adot, phi, qdot, alpha, beta, rtol);
        },
        "M"_a, "h"_a, "tau"_a, "A"_a, "Adot"_a, "phi"_a, "qdot"_a,
        "alpha"_a, "beta"_a, "rtol"_a);
  // The kernels' test and benchmark hooks, apart from the product: projctl._core.testing.
  nb::module_ t = m.def_submodule("testing", "Test and benchmark hooks of the compiled kernels (not the product).");
  t.def("constrained_qdd_projected", &projctl::constrained_qdd_projected, "M"_a, "h"_a, "tau"_a, "A"_a, "Adot"_a,
        "phi"_a, "qdot"_a, "alpha"_a, "beta"_a, "rtol"_a);
  t.def(
      "thin_svd",
      [](const Mat& B, double rtol) {
        const projctl::ThinSvd s = projctl::thin_svd(B, rtol);
        return nb::make_tuple(RowMat(s.U), s.s, RowMat(s.V.transpose()));
      },
      "B"_a, "rtol"_a);
  t.def("status_name", &projctl::status_name, "code"_a, "The name of a status code.");
  m.def(
      "column_blocks",
      [](const Mat& B) {
        projctl::ColumnBlocks blocks;
        blocks.update(B);
        return nb::make_tuple(blocks.cols, blocks.rows);
      },
      "B"_a,
      "The independent blocks of B's columns, as the law reads them (A_p's: the legs): (columns, rows) per block, "
      "by first column; a row of zeros is in none.");
  m.def("near_singular", &projctl::near_singular, "assumption1"_a, "actuation"_a, "task"_a, "margin"_a,
        "Whether a step with these margins has left the law's domain (projctl/tolerance.hpp).");
  t.def(
      "null_space",
      [](const Mat& A, long N, double rtol) {
        const projctl::NullSpace ns = projctl::null_space(A, N, rtol);
        return nb::make_tuple(RowMat(ns.Z), ns.rank, RowMat(ns.Apinv));
      },
      "A"_a, "N"_a, "rtol"_a);
  t.def(
      "null_space_split",
      [](const Mat& A, const Ints& active, const Ints& passive, double rtol, const Vec& b, const Ints& hub,
         bool hub_qr, bool particular) {
        // The law's null space (null_space_only with the passive split; sigma(A_p) from a full
        // SVD, where the law's margin gives the same sigma_min and a lower bound on sigma_max)
        // and A^+ b by pinv_times: (Z, rank, route, A^+ b, the legs eliminated on the QR route
        // by blocks, or through A_p's HubQR on the route through the hub, A^+ whole by its
        // columns, or with `particular` a solution X0 of A X0 = I on the route through the hub).
        const auto m = static_cast<Eigen::Index>(passive.size());
        const Mat Ap = A(Eigen::all, passive);
        projctl::PassiveSplit split{&active, &passive, std::numeric_limits<double>::infinity(), 0.0, &Ap};
        if (m > 0 && A.rows() < m) split.sigma_min = 0.0;
        if (m > 0 && A.rows() >= m) {
          const Vec s = projctl::singular_values(Ap);
          split.sigma_min = s(m - 1);
          split.sigma_max = s(0);
        }
        projctl::ColumnBlocks blocks, a_blocks;  // A_p's and A's independent blocks, as the law reads them
        blocks.update(Ap);
        split.blocks = &blocks;
        split.a_blocks = &a_blocks;
        if (!hub.empty()) split.hub = &hub;
        projctl::HubQR hq;  // A_p's, as the law's margin makes it where A_p is tall with the hub's columns
        std::vector<int> ap_hub;
        if (hub_qr && !hub.empty() && Ap.rows() > m && projctl::positions(hub, passive, ap_hub) && hq.compute(Ap, ap_hub))
          split.hub_qr = &hq;
        projctl::NullSpaceWork work;
        // the blocks' factorizations, as the law's margin makes them (the legs' elimination takes them)
        work.block_lus.resize(blocks.size());
        work.block_qrs.resize(blocks.size());
        work.block_factors.assign(blocks.size(), projctl::GramFactor());
        for (size_t k = 0; k < blocks.size(); ++k)
          if (!blocks.rows[k].empty())
            work.block_factors[k] = projctl::factor_gram(Ap(projctl::indices(blocks.rows[k]), projctl::indices(blocks.cols[k])),
                                                         work.block_lus[k], work.block_qrs[k]);
        work.factored_blocks = &blocks;
        projctl::NullSpace ns;
        projctl::null_space_only(A, A.cols(), rtol, work, ns, &split);
        Vec x;
        projctl::pinv_times(work, ns, b, x);
        long eliminated = 0;  // legs whose passive joints the QR route by blocks eliminated
        if (ns.route == projctl::kRouteQrBlocks)
          for (const auto& leg : work.legs) eliminated += leg.ap_block >= 0;
        if (ns.route == projctl::kRouteHub && work.hub_elim) eliminated = static_cast<long>(hq.legs());
        // A^+ whole, by its columns (pinv_columns), where the rank is full
        Mat P(A.cols(), 0);
        if (ns.rank == A.rows()) {
          std::vector<int> all(static_cast<size_t>(A.rows()));
          for (size_t i = 0; i < all.size(); ++i) all[i] = static_cast<int>(i);
          projctl::pinv_columns(work, ns, A.rows(), all, P, particular);
        }
        return nb::make_tuple(RowMat(ns.Z), ns.rank, ns.route, x, eliminated, RowMat(P));
      },
      "A"_a, "active"_a, "passive"_a, "rtol"_a, "b"_a, "hub"_a = Ints(), "hub_qr"_a = true, "particular"_a = false);
  t.def(
      "singular_values", [](const Mat& B) { return projctl::singular_values(B); }, "B"_a);
  t.def(
      "hub_qr",
      [](const Mat& B, const Ints& hub, const Vec& y) {
        // (R, its column order, argmin ||B x - y||), or None where B does not have the form
        projctl::HubQR f;
        if (!f.compute(B, hub)) return nb::object(nb::none());
        Vec x;
        f.solve(y, x);
        return nb::object(nb::make_tuple(RowMat(f.R()), f.order(), x));
      },
      "B"_a, "hub"_a, "y"_a);
  nb::class_<projctl::ExtremesState>(t, "Extremes")
      .def(nb::init<>())
      .def(
          "__call__",
          [](projctl::ExtremesState& st, const Mat& B) {
            // (sigma_min, the lower bound on sigma_max, whether the bound answered), with B's
            // factorization made as a control step makes it: an LU where square, a QR where tall
            projctl::SmallLU lu;
            projctl::SmallQR qr;
            const projctl::GramFactor f = projctl::factor_gram(B, lu, qr);
            double lo = 0.0, hi = 0.0;
            const bool bound = projctl::singular_extremes(B, f, st, lo, hi);
            return nb::make_tuple(lo, hi, bound);
          },
          "B"_a)
      .def_prop_rw(
          "X", [](const projctl::ExtremesState& st) { return Mat(st.X); },
          [](projctl::ExtremesState& st, const Mat& X) { st.X = X; },
          "the estimates of the smallest right singular vectors (the next call's start)")
      .def_prop_ro(
          "warm", [](const projctl::ExtremesState& st) { return Mat(st.warm); },
          "the right singular vectors of the last full SVD's matrix");
  nb::enum_<projctl::Triangle>(t, "Triangle", "Which triangle of T a triangular_solve takes, and whether transposed.")
      .value("LOWER", projctl::Triangle::kLower)
      .value("UNIT_LOWER", projctl::Triangle::kUnitLower)
      .value("UPPER", projctl::Triangle::kUpper)
      .value("LOWER_TRANSPOSED", projctl::Triangle::kLowerTransposed)
      .value("UNIT_LOWER_TRANSPOSED", projctl::Triangle::kUnitLowerTransposed)
      .value("UPPER_TRANSPOSED", projctl::Triangle::kUpperTransposed);
  t.def(
      "triangular_solve",
      [](const Mat& T, projctl::Triangle which, Mat B) {
        // op(T)^-1 B for the leading n x n triangle of T, n = B's rows (T may have more rows:
        // its leading dimension is then larger than n, as for a QR's R)
        if (T.rows() < B.rows() || T.cols() < B.rows())
          throw std::invalid_argument("T: needs at least B's rows in both dimensions");
        projctl::triangular_solve(T.data(), B.rows(), T.rows(), which, B.data(), B.cols(), B.rows());
        return B;
      },
      "T"_a, "which"_a, "B"_a);
  t.def(
      "rotation_log",
      [](const Eigen::Matrix3d& E) { return Eigen::Vector3d(projctl::rotation_log(E)); },
      "E"_a, "log3(E) = theta u [rad] of a rotation matrix E (the frame maps' rotation vector)");
  t.def(
      "busy",
      [](long iterations) {
        // Fixed arithmetic and nothing else (no allocation, no memory traffic): the tail of its
        // timings is the machine's (interrupts, other tenants), the floor of any call's tail.
        double x = 1.0;
        for (long k = 0; k < iterations; ++k) x = x * 1.0000001 + 1e-9;
        return x;
      },
      "iterations"_a);
  t.def(
      "description_info",
      [](const std::string& path) {
        // (nq, nv, motors, passive joints, rate [Hz]) of a description, read by the C++ loader.
        const projctl::Description d = projctl::load_description(path);
        return nb::make_tuple(d.evaluator->nq(), d.evaluator->nv(), d.active.size(), d.passive.size(), d.rate);
      },
      "path"_a);
  t.def(
      "realtime_seconds",
      [](const std::string& path, const Vec& q_a, const Vec& qdot_a, int calls) {
        // The C++ API's update, timed in a C++ loop on a description: what a C++ control loop
        // pays per step (the readings held; the clock advancing at the description's rate).
        projctl::Description d = projctl::load_description(path);
        projctl::RealtimeController& rc = *d.controller;
        double t = 0.0;
        for (int i = 0; i < calls / 10 + 1; ++i) rc.update(t += 1.0 / d.rate, q_a, qdot_a);
        const auto start = std::chrono::steady_clock::now();
        for (int i = 0; i < calls; ++i) rc.update(t += 1.0 / d.rate, q_a, qdot_a);
        const std::chrono::duration<double> took = std::chrono::steady_clock::now() - start;
        return took.count() / calls;
      },
      "path"_a, "q_a"_a, "qdot_a"_a, "calls"_a);
  t.def(
      "realtime_latencies",
      [](const std::string& path, const RowMat& q_a, const RowMat& qdot_a, const Vec& t, const Vec& qhat_p,
         Out1 out) {
        // The C++ API's update timed call by call in a C++ loop along a logged path (row i of
        // q_a, qdot_a at t[i], cycled; the controller reset, untimed, at each cycle's start):
        // the tail a C++ control loop sees. out[i]: the i-th call [ns].
        projctl::Description d = projctl::load_description(path);
        projctl::RealtimeController& rc = *d.controller;
        const Eigen::Index steps = q_a.rows();
        if (steps == 0 || qdot_a.rows() != steps || t.size() != steps)
          throw std::invalid_argument("realtime_latencies: q_a, qdot_a and t must have one row per sample");
        std::vector<Vec> qa(static_cast<size_t>(steps)), va(static_cast<size_t>(steps));
        for (Eigen::Index i = 0; i < steps; ++i) {
          qa[static_cast<size_t>(i)] = q_a.row(i).transpose();
          va[static_cast<size_t>(i)] = qdot_a.row(i).transpose();
        }
        double* dst = out.data();
        const size_t calls = out.shape(0);
        Eigen::Index k = 0;
        for (size_t i = 0; i < calls; ++i, ++k) {
          if (k == steps) k = 0;
          if (k == 0) rc.reset(qa[0], qhat_p);
          const auto start = std::chrono::steady_clock::now();
          rc.update(t(k), qa[static_cast<size_t>(k)], va[static_cast<size_t>(k)]);
          const std::chrono::duration<double, std::nano> took = std::chrono::steady_clock::now() - start;
          dst[i] = took.count();
        }
      },
      "path"_a, "q_a"_a, "qdot_a"_a, "t"_a, "qhat_p"_a, "out"_a);
  t.def(
      "busy_latencies",
      [](long iterations, Out1 out) {
        // The fixed arithmetic of `busy`, timed call by call in a C++ loop the same way as
        // realtime_latencies: the machine's own tail at that duration. out[i] [ns].
        double x = 1.0;
        double* dst = out.data();
        for (size_t i = 0; i < out.shape(0); ++i) {
          const auto start = std::chrono::steady_clock::now();
          for (long k = 0; k < iterations; ++k) x = x * 1.0000001 + 1e-9;
          const std::chrono::duration<double, std::nano> took = std::chrono::steady_clock::now() - start;
          dst[i] = took.count();
        }
        return x;
      },
      "iterations"_a, "out"_a);
}
