// A pinocchio model rebuilt in C++ from plain data (joints, placements,
// inertias, frames), and its kinematics workspace.
//
// pinocchio is used header-only: no pinocchio library is linked, so the
// module does not depend on the binary layout of the runtime's pinocchio.
// Python hands the model over as numbers (hqp/executors/native/kinematics.py).
#pragma once

#include <pinocchio/algorithm/center-of-mass.hpp>
#include <pinocchio/algorithm/crba.hpp>
#include <pinocchio/algorithm/frames.hpp>
#include <pinocchio/algorithm/jacobian.hpp>
#include <pinocchio/algorithm/joint-configuration.hpp>
#include <pinocchio/algorithm/kinematics.hpp>
#include <pinocchio/multibody/data.hpp>
#include <pinocchio/multibody/model.hpp>

#include <array>
#include <stdexcept>
#include <string>
#include <vector>

namespace hqp_native {

using PinModel = pinocchio::Model;
using PinData = pinocchio::Data;
using SE3 = pinocchio::SE3;
using Vector3 = Eigen::Vector3d;
using Matrix3 = Eigen::Matrix3d;
using VectorX = Eigen::VectorXd;
using Matrix6x = PinData::Matrix6x;

// The joint kinds the core builds, in the order of their integer codes. The
// names are pinocchio's JointModel::shortname() (Python reads this list).
inline const std::vector<std::string>& joint_kind_names() {
  static const std::vector<std::string> names = {
      "JointModelRX",   "JointModelRY",   "JointModelRZ",
      "JointModelRevoluteUnaligned",
      "JointModelRUBX", "JointModelRUBY", "JointModelRUBZ",
      "JointModelRevoluteUnboundedUnaligned",
      "JointModelPX",   "JointModelPY",   "JointModelPZ",
      "JointModelPrismaticUnaligned",
      "JointModelFreeFlyer", "JointModelSpherical", "JointModelSphericalZYX",
      "JointModelPlanar", "JointModelTranslation"};
  return names;
}

// One joint: its kind code (index in joint_kind_names()), parent joint, the
// placement in the parent joint's frame, the axis (unaligned kinds only), its
// name and the inertia of the body it carries.
struct JointSpec {
  int kind;
  int parent;
  SE3 placement;
  Vector3 axis;
  std::string name;
  pinocchio::Inertia inertia;
};

// One frame (frames 1.. of the model: frame 0, "universe", comes with Model).
struct FrameSpec {
  std::string name;
  int parent_joint;
  int parent_frame;
  SE3 placement;
  int type;  // pinocchio::FrameType
};

inline pinocchio::JointModel make_joint(int kind, const Vector3& axis) {
  using namespace pinocchio;
  switch (kind) {
    case 0: return JointModelRX();
    case 1: return JointModelRY();
    case 2: return JointModelRZ();
    case 3: return JointModelRevoluteUnaligned(axis);
    case 4: return JointModelRUBX();
    case 5: return JointModelRUBY();
    case 6: return JointModelRUBZ();
    case 7: return JointModelRevoluteUnboundedUnaligned(axis);
    case 8: return JointModelPX();
    case 9: return JointModelPY();
    case 10: return JointModelPZ();
    case 11: return JointModelPrismaticUnaligned(axis);
    case 12: return JointModelFreeFlyer();
    case 13: return JointModelSpherical();
    case 14: return JointModelSphericalZYX();
    case 15: return JointModelPlanar();
    case 16: return JointModelTranslation();
    default: throw std::invalid_argument("unknown joint kind code " + std::to_string(kind));
  }
}

// The model of `joints` (joints 1.., in order) and `frames` (frames 1..), with
// the body inertias of joints 0.. (`universe_inertia` for joint 0), the
// position, velocity and effort limits (nq, nv, nv) and the armature (nv, or
// empty: none), which pinocchio's CRBA adds to the mass matrix's diagonal.
inline PinModel build_model(const std::vector<JointSpec>& joints,
                            const std::vector<FrameSpec>& frames,
                            const pinocchio::Inertia& universe_inertia, const VectorX& lower,
                            const VectorX& upper, const VectorX& velocity,
                            const VectorX& effort, const VectorX& armature = VectorX()) {
  PinModel model;
  for (const JointSpec& j : joints) {
    if (j.parent < 0 || j.parent >= model.njoints)
      throw std::invalid_argument("joint " + j.name + ": parent " + std::to_string(j.parent) +
                                  " is not an earlier joint");
    const auto id = model.addJoint(static_cast<pinocchio::JointIndex>(j.parent),
                                   make_joint(j.kind, j.axis), j.placement, j.name);
    model.inertias[id] = j.inertia;
  }
  model.inertias[0] = universe_inertia;
  for (const FrameSpec& f : frames) {
    if (f.parent_joint < 0 || f.parent_joint >= model.njoints || f.parent_frame < 0 ||
        f.parent_frame >= model.nframes)
      throw std::invalid_argument("frame " + f.name + ": parent joint or frame out of range");
    model.addFrame(pinocchio::Frame(f.name, static_cast<pinocchio::JointIndex>(f.parent_joint),
                                    static_cast<pinocchio::FrameIndex>(f.parent_frame),
                                    f.placement, static_cast<pinocchio::FrameType>(f.type)),
                   false);
  }
  if (lower.size() != model.nq || upper.size() != model.nq || velocity.size() != model.nv ||
      effort.size() != model.nv)
    throw std::invalid_argument("limit vectors do not match the model's nq, nv");
  model.lowerPositionLimit = lower;
  model.upperPositionLimit = upper;
  model.velocityLimit = velocity;
  model.effortLimit = effort;
  if (armature.size() != 0) {
    if (armature.size() != model.nv)
      throw std::invalid_argument("the armature does not match the model's nv");
    model.armature = armature;
  }
  return model;
}

// The model and its kinematics at one configuration: what hqp.Robot.update
// computes (joint placements, joint Jacobians, frame placements), plus the
// centre of mass and its Jacobian when asked.
struct Kinematics {
  PinModel model;
  PinData data;

  explicit Kinematics(PinModel m) : model(std::move(m)), data(model) {}

  // pinocchio.computeJointJacobians + updateFramePlacements at q (nq).
  void update(const Eigen::Ref<const VectorX>& q) {
    pinocchio::computeJointJacobians(model, data, q);
    pinocchio::updateFramePlacements(model, data);
  }

  // pinocchio.jacobianCenterOfMass on the kinematics of the last update:
  // data.com[0] (3,) [m] and data.Jcom (3, nv).
  void update_com() { pinocchio::jacobianCenterOfMass(model, data, false); }

  // The frame's Jacobian (6, nv) at the last update, in `reference` axes.
  void frame_jacobian(pinocchio::FrameIndex frame, pinocchio::ReferenceFrame reference,
                      Matrix6x& J) {
    J.setZero();
    pinocchio::getFrameJacobian(model, data, frame, reference, J);
  }
};

// The joint-space inertia matrix M(q) (nv, nv) into `M`: pinocchio's CRBA on `data`
// (its own workspace: CRBA moves the joint placements), symmetrised from the upper
// triangle CRBA fills, as hqp.Robot.mass_matrix does.
inline void mass_matrix(const PinModel& model, PinData& data, const Eigen::Ref<const VectorX>& q,
                        Eigen::MatrixXd& M) {
  pinocchio::crba(model, data, q);
  M = data.M;
  M.triangularView<Eigen::StrictlyLower>() = data.M.transpose();
}

}  // namespace hqp_native
