// The Pinocchio pass of one evaluation, behind a plain C interface that numba calls
// directly (projctl/native.py builds this file against the installed Pinocchio).
//
// Nothing here is new dynamics: it makes the Pinocchio calls that
// projctl.mechanism.Mechanism._evaluate makes through the Python bindings
// (computeAllTerms, the placements of the frames read, getFrameJacobian and
// getFrameAcceleration in the LOCAL frame) and copies the results into row-major
// buffers. What it saves is the per-call cost of the bindings and of the numpy arrays
// they return.
#include <pinocchio/multibody.hpp>
#include <pinocchio/algorithm/compute-all-terms.hpp>
#include <pinocchio/algorithm/frames.hpp>
#include <pinocchio/algorithm/jacobian.hpp>
#include <pinocchio/algorithm/kinematics.hpp>
#include <pinocchio/serialization.hpp>

#include <cstdint>
#include <cstring>
#include <exception>
#include <string>
#include <vector>

namespace {

struct Evaluator {
  pinocchio::Model model;
  pinocchio::Data data;
  std::vector<pinocchio::FrameIndex> frames;
  pinocchio::Data::Matrix6x J;  // LOCAL frame Jacobian, column-major scratch
};

void copy_message(const char* what, char* err, int64_t errlen) {
  if (err == nullptr || errlen <= 0) return;
  std::strncpy(err, what, static_cast<size_t>(errlen - 1));
  err[errlen - 1] = '\0';
}

}  // namespace

extern "C" {

// The model from Pinocchio's text serialization (pinocchio.Model.saveToString()) and the
// frames to read; NULL on failure, with the reason in err.
void* projctl_evaluator_new(const char* text, int64_t len, const int64_t* frames, int64_t nframes,
                            char* err, int64_t errlen) {
  try {
    auto* e = new Evaluator();
    e->model.loadFromString(std::string(text, static_cast<size_t>(len)));
    e->data = pinocchio::Data(e->model);
    for (int64_t i = 0; i < nframes; ++i) {
      if (frames[i] < 0 || frames[i] >= static_cast<int64_t>(e->model.nframes)) {
        delete e;
        copy_message("frame index out of range", err, errlen);
        return nullptr;
      }
      e->frames.push_back(static_cast<pinocchio::FrameIndex>(frames[i]));
    }
    e->J = pinocchio::Data::Matrix6x::Zero(6, e->model.nv);
    return e;
  } catch (const std::exception& exc) {
    copy_message(exc.what(), err, errlen);
    return nullptr;
  }
}

void projctl_evaluator_free(void* handle) { delete static_cast<Evaluator*>(handle); }

int64_t projctl_evaluator_nv(void* handle) { return static_cast<Evaluator*>(handle)->model.nv; }

// One pass at (q, v) for the first `count` frames. mode 0: placements H (count x 4 x 4);
// mode 1: also the LOCAL Jacobians J (count x 6 x nv); mode 2: also M (nv x nv, both
// triangles), nle = C v + g, g (nv) and the LOCAL spatial accelerations at zero joint
// acceleration acc (count x 6, linear then angular). Buffers are C-ordered (row-major).
// Returns 0, or -1 when count exceeds the frames given at creation.
int64_t projctl_evaluate(void* handle, const double* q, const double* v, int64_t count, int64_t mode,
                         double* M, double* nle, double* g, double* H, double* J, double* acc) {
  auto* e = static_cast<Evaluator*>(handle);
  if (count > static_cast<int64_t>(e->frames.size())) return -1;
  const pinocchio::Model& model = e->model;
  pinocchio::Data& data = e->data;
  const Eigen::Index nv = model.nv;
  Eigen::Map<const Eigen::VectorXd> qm(q, model.nq);
  Eigen::Map<const Eigen::VectorXd> vm(v, nv);
  if (mode >= 2) {
    pinocchio::computeAllTerms(model, data, qm, vm);
  } else if (mode == 1) {
    pinocchio::computeJointJacobians(model, data, qm);
  } else {
    pinocchio::forwardKinematics(model, data, qm);
  }
  for (int64_t f = 0; f < count; ++f) {
    const pinocchio::FrameIndex fid = e->frames[static_cast<size_t>(f)];
    // Only the frames asked for (updateFramePlacements would place every frame).
    const pinocchio::SE3& oMf = pinocchio::updateFramePlacement(model, data, fid);
    double* Hf = H + 16 * f;
    for (int i = 0; i < 3; ++i) {
      for (int j = 0; j < 3; ++j) Hf[4 * i + j] = oMf.rotation()(i, j);
      Hf[4 * i + 3] = oMf.translation()(i);
    }
    Hf[12] = Hf[13] = Hf[14] = 0.0;
    Hf[15] = 1.0;
    if (mode >= 1) {
      e->J.setZero();
      pinocchio::getFrameJacobian(model, data, fid, pinocchio::LOCAL, e->J);
      double* Jf = J + 6 * nv * f;
      for (int i = 0; i < 6; ++i)
        for (Eigen::Index c = 0; c < nv; ++c) Jf[i * nv + c] = e->J(i, c);
    }
    if (mode >= 2) {
      const pinocchio::Motion a = pinocchio::getFrameAcceleration(model, data, fid, pinocchio::LOCAL);
      double* af = acc + 6 * f;
      for (int i = 0; i < 3; ++i) {
        af[i] = a.linear()(i);
        af[3 + i] = a.angular()(i);
      }
    }
  }
  if (mode >= 2) {
    for (Eigen::Index i = 0; i < nv; ++i) {
      for (Eigen::Index j = i; j < nv; ++j) {
        M[i * nv + j] = data.M(i, j);  // crba fills the upper triangle
        M[j * nv + i] = data.M(i, j);
      }
      nle[i] = data.nle(i);
      g[i] = data.g(i);
    }
  }
  return 0;
}

}  // extern "C"
