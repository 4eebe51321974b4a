#include "projctl/evaluator.hpp"

#include <pinocchio/algorithm/center-of-mass.hpp>
#include <pinocchio/algorithm/crba.hpp>
#include <pinocchio/algorithm/rnea.hpp>
#include <pinocchio/algorithm/frames.hpp>
#include <pinocchio/algorithm/jacobian.hpp>
#include <pinocchio/algorithm/kinematics.hpp>
#include <pinocchio/spatial.hpp>

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

namespace projctl {

namespace {

// c(t) = 1/t^2 - (1 + cos t) / (2 t sin t) of Jlog3 = I + K/2 + c K^2, and c'(t).
void jlog_coefficients(double t, double& c, double& cp) {
  if (t < 1e-2) {
    const double t2 = t * t;
    c = 1.0 / 12.0 + t2 / 720.0 + t2 * t2 / 30240.0;
    cp = t / 360.0 + t2 * t / 7560.0;
    return;
  }
  const double half = 0.5 * t;
  const double cot = std::cos(half) / std::sin(half);
  const double csc2 = 1.0 / (std::sin(half) * std::sin(half));
  const double f = cot / (2.0 * t);
  const double fp = (-t * csc2 - 2.0 * cot) / (4.0 * t * t);
  c = 1.0 / (t * t) - f;
  cp = -2.0 / (t * t * t) - fp;
}

// Jlog3(theta) = I + K / 2 + c(t) K^2, K = [theta]x (Pinocchio's Jlog3, with the c(t) that
// hlog3_term also needs: one sin/cos pair per rotation map instead of two).
Eigen::Matrix3d jlog3(const Eigen::Vector3d& theta, double c) {
  const double t2 = theta.squaredNorm();
  Eigen::Matrix3d J = c * theta * theta.transpose();
  J.diagonal().array() += 1.0 - c * t2;
  J(0, 1) -= 0.5 * theta(2);
  J(0, 2) += 0.5 * theta(1);
  J(1, 0) += 0.5 * theta(2);
  J(1, 2) -= 0.5 * theta(0);
  J(2, 0) -= 0.5 * theta(1);
  J(2, 1) += 0.5 * theta(0);
  return J;
}

// (d/dt Jlog3(theta)) w along R_dot = R [w]x, with the series near theta = 0 where
// Pinocchio's Hlog3 divides by 1 - cos(theta).
Eigen::Vector3d hlog3_term(const Eigen::Vector3d& theta, const Eigen::Vector3d& w) {
  // With theta_dot = Jlog3 w and K = [theta]x: d/dt Jlog3 = [theta_dot]x / 2
  // + c ([theta_dot]x K + K [theta_dot]x) + c'(t) (theta . theta_dot / t) K^2.
  const double t2 = theta.squaredNorm();
  const double t = std::sqrt(t2);
  double c, cp;
  jlog_coefficients(t, c, cp);
  const double tw = theta.dot(w);
  const Eigen::Vector3d txw = theta.cross(w);
  const Eigen::Vector3d td = w + 0.5 * txw + c * (theta * tw - t2 * w);
  const Eigen::Vector3d tdxw = td.cross(w);
  Eigen::Vector3d out = 0.5 * tdxw + c * (td.cross(txw) + theta.cross(tdxw));
  if (t > 0.0) out += (cp * theta.dot(td) / t) * (theta * tw - t2 * w);
  return out;
}

}  // namespace

Eigen::Vector3d rotation_log(const Eigen::Matrix3d& E) {
  const Eigen::Matrix3d R = pinocchio::renormalize_rotation_matrix(E);
  const double cos_theta = 0.5 * (R.trace() - 1.0);
  if (!(cos_theta > 0.0)) return pinocchio::log3(E);
  const Eigen::Vector3d a(0.5 * (R(2, 1) - R(1, 2)), 0.5 * (R(0, 2) - R(2, 0)), 0.5 * (R(1, 0) - R(0, 1)));
  const double s2 = a.squaredNorm();
  if (s2 < 1e-6) return (1.0 + s2 / 6.0 + 0.075 * s2 * s2) * a;
  const double s = std::sqrt(s2);
  return (std::atan2(s, cos_theta) / s) * a;
}

Evaluator::Evaluator(const pinocchio::Model& model, std::vector<pinocchio::FrameIndex> frames,
                     std::vector<FrameMap> maps, PlanSizes sizes)
    : model_(model), data_(model_), frames_(std::move(frames)), maps_(std::move(maps)), sizes_(sizes) {
  for (auto f : frames_)
    if (f >= static_cast<pinocchio::FrameIndex>(model_.nframes)) throw std::invalid_argument("frame index out of range");
  for (const auto& mp : maps_) {
    const int F = static_cast<int>(frames_.size());
    if (mp.ia == kCoordinateMap) {
      if (mp.nt != 1 || mp.nr != 0 || mp.rc[0] < 0 || mp.rc[0] >= model_.nv || mp.row < 0 || mp.row + 1 > sizes_.rows)
        throw std::invalid_argument("coordinate map out of range");
      continue;
    }
    if (mp.ia == kComMap) {
      if (mp.nt < 1 || mp.nt > 3 || mp.nr != 0 || mp.row < 0 || mp.row + mp.nt > sizes_.rows)
        throw std::invalid_argument("centre-of-mass map out of range");
      com_ = true;
      continue;
    }
    if (mp.ia < 0 || mp.ia >= F || mp.ib >= F || mp.nt < 0 || mp.nt > 3 || mp.nr < 0 || mp.nr > 3 || mp.row < 0 ||
        mp.row + mp.nt + mp.nr > sizes_.rows)
      throw std::invalid_argument("frame map out of range");
  }
  if (sizes_.maps > static_cast<int>(maps_.size()) || sizes_.frames > static_cast<int>(frames_.size()) ||
      sizes_.closure_maps > sizes_.maps || sizes_.closure_frames > sizes_.frames || sizes_.r > sizes_.rows)
    throw std::invalid_argument("plan sizes inconsistent with its frames and maps");
  H_.resize(frames_.size());
  J_.assign(frames_.size(), pinocchio::Data::Matrix6x::Zero(6, model_.nv));
  // A mimic joint moves with another joint's column, outside its own support: there every
  // column is kept.
  for (pinocchio::JointIndex i = 1; i < static_cast<pinocchio::JointIndex>(model_.njoints); ++i)
    mimic_ = mimic_ || model_.joints[i].shortname().find("Mimic") != std::string::npos;
  const bool mimic = mimic_;
  spans_.resize(frames_.size());
  for (size_t f = 0; f < frames_.size(); ++f) {
    auto& runs = spans_[f];
    if (mimic) {
      runs.assign(1, {0, model_.nv});
      continue;
    }
    for (const pinocchio::JointIndex i : model_.supports[model_.frames[frames_[f]].parentJoint]) {
      if (i == 0) continue;
      const Eigen::Index first = model_.joints[i].idx_v(), len = model_.joints[i].nv();
      if (len == 0) continue;
      if (!runs.empty() && runs.back().first + runs.back().second == first)
        runs.back().second += len;
      else
        runs.emplace_back(first, len);
    }
  }
  acc_.assign(frames_.size(), pinocchio::Motion::Zero());
  zero_ = Vec::Zero(model_.nv);
}

void Evaluator::pass(const Vec& q, const Vec& v, int frames, Mode mode) {
  if (mode == Mode::Dynamics || mode == Mode::All) {
    kinematics(q, frames);
    motion(v, frames, mode == Mode::All);
    return;
  }
  q_ = q;
  if (mode == Mode::Jacobians) {
    pinocchio::computeJointJacobians(model_, data_, q);
  } else {
    pinocchio::forwardKinematics(model_, data_, q);
  }
  place_frames(frames, mode != Mode::Placements);
  if (com_ && frames == sizes_.frames) {  // (a task pass: the centre of mass is a task's)
    if (mode == Mode::Placements)
      pinocchio::centerOfMass(model_, data_, q, false);
    else
      pinocchio::jacobianCenterOfMass(model_, data_, q, true);
  }
}

void Evaluator::place_frames(int frames, bool jacobians) {
  for (int f = 0; f < frames; ++f) {
    const auto fid = frames_[static_cast<size_t>(f)];
    // Only the frames read (updateFramePlacements would place every frame).
    H_[f] = pinocchio::updateFramePlacement(model_, data_, fid);
    if (jacobians) {
      // getFrameJacobian assigns the columns of the frame's support and leaves the others, which
      // stay the zeros J_ was made with; only a mimic joint's column is added into.
      if (mimic_) J_[f].setZero();
      pinocchio::getFrameJacobian(model_, data_, fid, pinocchio::LOCAL, J_[f]);
    }
  }
}

void Evaluator::kinematics(const Vec& q, int frames) {
  q_ = q;
  // crba in the WORLD convention also places the joints and fills their Jacobians (what
  // computeJointJacobians does), so the frames' placements and Jacobians follow from it.
  pinocchio::crba(model_, data_, q, pinocchio::Convention::WORLD);
  M_ = data_.M;
  M_.triangularView<Eigen::StrictlyLower>() = M_.transpose();  // crba fills the upper triangle
  place_frames(frames, true);
  // (after the frames: this pass places the joints again, at the same q)
  if (com_ && frames == sizes_.frames) pinocchio::jacobianCenterOfMass(model_, data_, q, true);
}

void Evaluator::motion(const Vec& v, int frames, bool gravity) {
  // nonLinearEffects gives nle, the joint velocities and the accelerations at zero q_dd with
  // gravity, a_gf. Without gravity, a = a_gf + X_i g (the recursion of a_gf starts from -g at
  // the root and transports it to joint i). Only the joints carrying a frame read need a;
  // gravity is a pure linear motion, so X_i g = (R_i^T g, 0).
  pinocchio::nonLinearEffects(model_, data_, q_, v);
  for (int f = 0; f < frames; ++f) {
    const pinocchio::JointIndex i = model_.frames[frames_[static_cast<size_t>(f)]].parentJoint;
    if (i == 0) continue;
    data_.a[i].angular() = data_.a_gf[i].angular();
    data_.a[i].linear().noalias() = data_.a_gf[i].linear() + data_.oMi[i].rotation().transpose() * model_.gravity.linear();
  }
  if (gravity) pinocchio::computeGeneralizedGravity(model_, data_, q_);
  for (int f = 0; f < frames; ++f)
    acc_[f] = pinocchio::getFrameAcceleration(model_, data_, frames_[static_cast<size_t>(f)], pinocchio::LOCAL);
  if (com_ && frames == sizes_.frames) {
    // after the frames: the drift's pass sets data.a to the accelerations at zero q_dd
    // without gravity
    pinocchio::centerOfMass(model_, data_, q_, v, zero_, true);
    com_drift_ = data_.acom[0];
  }
}

void Evaluator::frame_maps(int maps, int rows, const Vec& qdot, int derivatives, Vec& val, Mat& jac,
                           Vec& drift) const {
  map_terms(maps, rows, qdot, &val, derivatives >= 1 ? &jac : nullptr, derivatives >= 2 ? &drift : nullptr);
}

void Evaluator::frame_drifts(int maps, int rows, const Vec& qdot, Vec& drift) const {
  map_terms(maps, rows, qdot, nullptr, nullptr, &drift);
}

void Evaluator::map_terms(int maps, int rows, const Vec& qdot, Vec* values, Mat* jacobian, Vec* drifts) const {
  const Eigen::Index N = model_.nv;
  Vec& val = values ? *values : val_scratch_;
  val.setZero(rows);
  if (jacobian) jacobian->setZero(rows, N);
  if (drifts) drifts->setZero(rows);
  const bool jacobians = jacobian != nullptr, derive = drifts != nullptr;
  Mat& jac = jacobian ? *jacobian : jac_scratch_;  // (written where `jacobians` only)
  Vec& drift = drifts ? *drifts : val_scratch_;     // (written where `derive` only)
  auto& Jrel = Jrel_;
  Jrel.resize(3, N);
  vel_.resize(J_.size());
  vel_made_.assign(J_.size(), 0);
  auto velocity = [&](int f) -> const Eigen::Matrix<double, 6, 1>& {
    const auto fs = static_cast<size_t>(f);
    if (!vel_made_[fs]) {
      vel_[fs].setZero();
      for (const auto& [first, len] : spans_[fs])
        vel_[fs].noalias() += J_[fs].middleCols(first, len) * qdot.segment(first, len);
      vel_made_[fs] = 1;
    }
    return vel_[fs];
  };
  for (int k = 0; k < maps; ++k) {
    const FrameMap& mp = maps_[static_cast<size_t>(k)];
    if (mp.ia == kCoordinateMap) {  // x = q[i]: Jacobian e_i, no drift (the rows were zeroed)
      val(mp.row) = q_(mp.rc[0]);
      if (jacobians) jac(mp.row, mp.rc[0]) = 1.0;
      continue;
    }
    if (mp.ia == kComMap) {  // x = S (c - pt)
      const Eigen::Vector3d d = data_.com[0] - mp.pt;
      for (int i = 0; i < mp.nt; ++i) {
        val(mp.row + i) = mp.S.row(i).dot(d);
        if (jacobians) jac.row(mp.row + i).noalias() = mp.S.row(i) * data_.Jcom;
        if (derive) drift(mp.row + i) = mp.S.row(i).dot(com_drift_);
      }
      continue;
    }
    const bool has_b = mp.ib >= 0;
    const Eigen::Matrix3d& Ra = H_[mp.ia].rotation();
    const Eigen::Matrix3d& Rb = has_b ? H_[mp.ib].rotation() : mp.Rt;
    const Eigen::Vector3d d = H_[mp.ia].translation() - (has_b ? H_[mp.ib].translation() : mp.pt);
    for (int i = 0; i < mp.nt; ++i) val(mp.row + i) = mp.S.row(i).dot(d);
    Eigen::Vector3d theta = Eigen::Vector3d::Zero();
    Eigen::Matrix3d E;
    if (mp.nr > 0) {
      E.noalias() = Rb.transpose() * Ra;
      theta = rotation_log(E);
      for (int i = 0; i < mp.nr; ++i) val(mp.row + mp.nt + i) = theta(mp.rc[i]);
    }
    if (!jacobians && !derive) continue;
    const auto& Ja = J_[mp.ia];
    if (mp.nt > 0) {
      Eigen::Vector3d ca = Eigen::Vector3d::Zero(), cb = Eigen::Vector3d::Zero();
      if (derive) {
        // classical accelerations of the origins: a_lin + omega x v (LOCAL quantities)
        const Eigen::Matrix<double, 6, 1>& va = velocity(mp.ia);
        ca = acc_[mp.ia].linear() + va.tail<3>().cross(va.head<3>());
        if (has_b) {
          const Eigen::Matrix<double, 6, 1>& vb = velocity(mp.ib);
          cb = acc_[mp.ib].linear() + vb.tail<3>().cross(vb.head<3>());
        }
      }
      for (int i = 0; i < mp.nt; ++i) {
        // row S_i (R_a J_a,lin - R_b J_b,lin) = w_a^T J_a,lin - w_b^T J_b,lin, w = R^T S_i^T
        // (over the frames' supports only: the row was zeroed, and is zero elsewhere)
        const Eigen::Vector3d wa = Ra.transpose() * mp.S.row(i).transpose();
        if (jacobians)
          for (const auto& [first, len] : spans_[static_cast<size_t>(mp.ia)])
            jac.row(mp.row + i).segment(first, len).noalias() = wa.transpose() * Ja.topRows<3>().middleCols(first, len);
        double dr = wa.dot(ca);
        if (has_b) {
          const Eigen::Vector3d wb = Rb.transpose() * mp.S.row(i).transpose();
          if (jacobians)
            for (const auto& [first, len] : spans_[static_cast<size_t>(mp.ib)])
              jac.row(mp.row + i).segment(first, len).noalias() -=
                  wb.transpose() * J_[mp.ib].topRows<3>().middleCols(first, len);
          dr -= wb.dot(cb);
        }
        if (derive) drift(mp.row + i) = dr;
      }
    }
    if (mp.nr > 0) {
      double c, cp;
      jlog_coefficients(theta.norm(), c, cp);
      const Eigen::Matrix3d Jl = jlog3(theta, c);
      if (jacobians) {
        Jrel.setZero();
        for (const auto& [first, len] : spans_[static_cast<size_t>(mp.ia)])
          Jrel.middleCols(first, len) = Ja.bottomRows<3>().middleCols(first, len);
        if (has_b)
          for (const auto& [first, len] : spans_[static_cast<size_t>(mp.ib)])
            Jrel.middleCols(first, len).noalias() -= E.transpose() * J_[mp.ib].bottomRows<3>().middleCols(first, len);
        // (rows zero outside the frames' supports, where J_rel is: written over those only)
        for (int i = 0; i < mp.nr; ++i) {
          auto row = jac.row(mp.row + mp.nt + i);
          for (const auto& [first, len] : spans_[static_cast<size_t>(mp.ia)])
            row.segment(first, len).noalias() = Jl.row(mp.rc[i]) * Jrel.middleCols(first, len);
          if (has_b)
            for (const auto& [first, len] : spans_[static_cast<size_t>(mp.ib)])
              row.segment(first, len).noalias() = Jl.row(mp.rc[i]) * Jrel.middleCols(first, len);
        }
      }
      if (derive) {
        // relative angular acceleration in frame a: alpha_a - E^T alpha_b + w x (E^T omega_b)
        // (J_rel q_dot = omega_a - E^T omega_b, from the frames' velocities)
        Eigen::Vector3d w = velocity(mp.ia).tail<3>();
        Eigen::Vector3d al = acc_[mp.ia].angular();
        if (has_b) {
          const Eigen::Vector3d eo = E.transpose() * velocity(mp.ib).tail<3>();
          w -= eo;
          al -= E.transpose() * acc_[mp.ib].angular();
          al += w.cross(eo);
        }
        const Eigen::Vector3d ht = hlog3_term(theta, w);
        for (int i = 0; i < mp.nr; ++i) drift(mp.row + mp.nt + i) = Jl.row(mp.rc[i]).dot(al) + ht(mp.rc[i]);
      }
    }
  }
}

std::vector<int> Evaluator::coordinate_rows(int start, int stop) const {
  std::vector<int> out(static_cast<size_t>(std::max(stop - start, 0)), -1);
  for (const FrameMap& mp : maps_)
    if (mp.ia == kCoordinateMap && mp.row >= start && mp.row < stop)
      out[static_cast<size_t>(mp.row - start)] = mp.rc[0];
  for (int c : out)
    if (c < 0) return {};
  return out;
}

Terms Evaluator::terms(const Vec& q, const Vec& qdot, bool tasks) {
  const int frames = tasks ? sizes_.frames : sizes_.closure_frames;
  const int maps = tasks ? sizes_.maps : sizes_.closure_maps;
  const int rows = tasks ? sizes_.rows : sizes_.r;
  pass(q, qdot, frames, Mode::All);
  Terms out;
  frame_maps(maps, rows, qdot, 2, out.values, out.jacobian, out.drift);
  out.M = mass_matrix();
  out.nle = data_.nle;
  out.g = data_.g;
  return out;
}

void Evaluator::maps(const Vec& q, bool jacobians, bool tasks, Vec& values, Mat& jacobian) {
  const int frames = tasks ? sizes_.frames : sizes_.closure_frames;
  const int maps = tasks ? sizes_.maps : sizes_.closure_maps;
  const int rows = tasks ? sizes_.rows : sizes_.r;
  pass(q, zero_, frames, jacobians ? Mode::Jacobians : Mode::Placements);
  Vec unused;
  frame_maps(maps, rows, zero_, jacobians ? 1 : 0, values, jacobian, unused);
  if (!jacobians) jacobian.setZero(rows, model_.nv);
}

Vec Evaluator::values(const Vec& q) {
  pass(q, zero_, sizes_.frames, Mode::Placements);
  Vec val, unused;
  Mat none;
  frame_maps(sizes_.maps, sizes_.rows, zero_, 0, val, none, unused);
  return val;
}

}  // namespace projctl
