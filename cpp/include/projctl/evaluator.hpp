// The one Pinocchio pass of a step and the frame maps read from it (closures, then tasks).
//
// A frame map is a selection of components of the pose of frame a relative to frame b
// (or to a fixed world placement): translation rows S (p_a - p_b) with S the rows of
// R_ref^T, and rotation components of log3(R_b^T R_a). Its Jacobian and its drift
// d/dt(J) q_dot come from Pinocchio's LOCAL frame Jacobians and accelerations.
#pragma once

#include <array>
#include <string>
#include <vector>

#include <pinocchio/multibody/data.hpp>
#include <pinocchio/multibody/model.hpp>

#include "projctl/linalg.hpp"

namespace projctl {

/// One frame map. ia, ib: frame slots in the plan (ib = -1: the fixed target Rt, pt); nt,
/// nr: numbers of translation and rotation components; row: its first row in the stacked
/// values; rc: the rotation components; S: the nt translation selection rows.
/// ia = kCoordinateMap: not a frame map but one joint coordinate, x = q[rc[0]] (one row,
/// nt = 1, nr = 0; Jacobian row e_rc[0], no drift): a joint task such as x = q_a.
constexpr int kCoordinateMap = -2;
/// ia = kComMap: the centre of mass c, x = S (c - pt) [m] (nt rows, nr = 0): its Jacobian
/// S J_com and its drift S a_com(q, q_dot, 0), from Pinocchio's centre-of-mass algorithms.
constexpr int kComMap = -3;

struct FrameMap {
  int ia = 0, ib = -1, nt = 0, nr = 0, row = 0;
  std::array<int, 3> rc{0, 1, 2};
  Eigen::Matrix3d S = Eigen::Matrix3d::Zero();
  Eigen::Matrix3d Rt = Eigen::Matrix3d::Identity();
  Eigen::Vector3d pt = Eigen::Vector3d::Zero();
};

/// Counts of an evaluation plan: the closures' frames and maps come first.
struct PlanSizes {
  int closure_frames = 0, frames = 0, closure_maps = 0, maps = 0, r = 0, rows = 0;
};

/// Evaluation depth of a pass: placements; and LOCAL frame Jacobians; and M, nle and the LOCAL
/// frame accelerations at zero joint acceleration (Dynamics); and g (All).
enum class Mode { Placements = 0, Jacobians = 1, Dynamics = 2, All = 3 };

/// One evaluation: M (N x N, symmetric), nle = C q_dot + g and g [N m], and the stacked
/// frame-map values, Jacobians and drifts.
struct Terms {
  Mat M;
  Vec nle, g, values, drift;
  Mat jacobian;
};

class Evaluator {
 public:
  /// A copy of `model`, its Data, the Pinocchio frames the maps read (closures' first) and the maps.
  Evaluator(const pinocchio::Model& model, std::vector<pinocchio::FrameIndex> frames, std::vector<FrameMap> maps,
            PlanSizes sizes);
  /// The same from Pinocchio's text serialization of the model (Model::saveToString).
  static Evaluator from_text(const std::string& model_text, std::vector<pinocchio::FrameIndex> frames,
                             std::vector<FrameMap> maps, PlanSizes sizes);

  const pinocchio::Model& model() const { return model_; }
  const PlanSizes& sizes() const { return sizes_; }
  /// The joint coordinate of each row in [start, stop) of the stacked values where every one
  /// of those rows is a coordinate map (x = q[c], Jacobian row e_c); empty otherwise.
  std::vector<int> coordinate_rows(int start, int stop) const;
  Eigen::Index nq() const { return model_.nq; }
  Eigen::Index nv() const { return model_.nv; }

  /// One Pinocchio pass at (q, v) for the first `frames` frames (see Mode). Mode::Dynamics makes
  /// crba (WORLD convention: it also places the joints and fills their Jacobians) and
  /// nonLinearEffects: half the cost of computeAllTerms, which also computes what a step does
  /// not read.
  void pass(const Vec& q, const Vec& v, int frames, Mode mode);
  /// The first half of a Mode::Dynamics pass, at q: crba (M, the joints' placements and their
  /// WORLD Jacobians), the frames' placements and LOCAL Jacobians, J_com. frame_maps with
  /// derivatives 1 may read it; motion completes it.
  void kinematics(const Vec& q, int frames);
  /// The second half, at the last kinematics' q and the velocity v: nonLinearEffects, the
  /// frames' LOCAL accelerations at zero joint acceleration, a_com, and with `gravity` g.
  void motion(const Vec& v, int frames, bool gravity);
  /// The first `maps` frame maps (`rows` rows) from the last pass; derivatives 0: values,
  /// 1: and Jacobians, 2: and drifts (the pass must have been that deep).
  void frame_maps(int maps, int rows, const Vec& qdot, int derivatives, Vec& values, Mat& jacobian,
                  Vec& drift) const;
  /// The drifts of the first `maps` frame maps alone (a Mode::Dynamics pass, or kinematics then
  /// motion): what frame_maps with derivatives 2 adds to its values and Jacobians.
  void frame_drifts(int maps, int rows, const Vec& qdot, Vec& drift) const;

  /// The symmetric mass matrix of the last Mode::Dynamics pass, nle and (Mode::All) g.
  const Mat& mass_matrix() const { return M_; }
  const Vec& nle() const { return data_.nle; }
  const Vec& g() const { return data_.g; }

  /// M, C q_dot + g, g and the maps (all of them, or the closures only) at (q, q_dot).
  Terms terms(const Vec& q, const Vec& qdot, bool tasks);
  /// Values, and with `jacobians` their Jacobians, of all maps or of the closures at q.
  void maps(const Vec& q, bool jacobians, bool tasks, Vec& values, Mat& jacobian);
  /// The values of every map at q (placements only).
  Vec values(const Vec& q);

 private:
  pinocchio::Model model_;
  pinocchio::Data data_;
  std::vector<pinocchio::FrameIndex> frames_;
  std::vector<FrameMap> maps_;
  PlanSizes sizes_;
  std::vector<pinocchio::SE3> H_;
  std::vector<pinocchio::Data::Matrix6x> J_;
  std::vector<pinocchio::Motion> acc_;
  Vec zero_;
  Vec q_;  // the configuration of the last pass (the coordinate maps read it)
  Mat M_;
  mutable Eigen::Matrix<double, 3, Eigen::Dynamic> Jrel_;  // scratch of frame_maps
  // frame_maps' scratch: each frame's LOCAL velocity J_f q_dot, made once per call where a
  // map reads it (a frame is read by several maps: the platform by every leg)
  mutable std::vector<Eigen::Matrix<double, 6, 1>> vel_;
  mutable std::vector<char> vel_made_;
  // Per frame, the velocity columns its Jacobian can have nonzero (its parent joint's support,
  // as runs of (first, length)): a leg's frame moves with its leg's joints only.
  std::vector<std::vector<std::pair<Eigen::Index, Eigen::Index>>> spans_;
  bool mimic_ = false;  // a mimic joint: Pinocchio adds into its mimicked column (see pass)
  bool com_ = false;    // a centre-of-mass map: the pass also computes c, J_com and a_com
  Eigen::Vector3d com_drift_ = Eigen::Vector3d::Zero();

  mutable Vec val_scratch_;  // map_terms' values where the caller takes the drifts only
  mutable Mat jac_scratch_;  // (never written)

  void place_frames(int frames, bool jacobians);
  void map_terms(int maps, int rows, const Vec& qdot, Vec* values, Mat* jacobian, Vec* drifts) const;
};

/// log3(E) = theta u [rad] for a rotation E, |theta| <= pi (the rotation vector of a frame map). A
/// loop's relative rotation is near the identity, and there Pinocchio's log3, which is written
/// without branches (for automatic differentiation) and so also works out the axis of the
/// theta = pi case at every call, costs most of the map. After Pinocchio's renormalization:
/// sin(theta) u = a = vee(E - E^T) / 2 and cos(theta) = (tr E - 1) / 2. Below pi / 2 (cos > 0)
/// theta = atan2(|a|, cos) is accurate and theta u = (theta / sin theta) a, by the series
/// theta / sin theta = arcsin(s) / s = 1 + s^2 / 6 + 3 s^4 / 40 (+ 5 s^6 / 112, under 5e-20 for
/// s = |a| < 1e-3) near 0. From pi / 2 on, where the axis must come from the symmetric part near
/// pi, Pinocchio's log3.
Eigen::Vector3d rotation_log(const Eigen::Matrix3d& E);

}  // namespace projctl
