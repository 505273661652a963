// The self-collision rows (tasks/self_collision.py) on coal, behind an
// interface that names neither coal nor pinocchio.
//
// The evaluator lives in its own shared library (src/collision.cpp,
// libhqp_collision), the one part of hqp linked to a compiled library of the
// pin wheels (libcoal). The kinematics module opens it with dlopen only
// after Python has checked that the runtime coal is the one it was built
// against (hqp/executors/native/collision.py), so a different coal can
// never break the rest of the native core.
#pragma once

#include <Eigen/Core>

#include <string>
#include <vector>

namespace hqp_native {

// The coal shapes the evaluator rebuilds from data.
enum class ShapeKind : int { Convex = 0, Sphere = 1, Capsule = 2, Cylinder = 3, Box = 4 };

// One collision geometry's shape, in its own frame.
struct ShapeSpec {
  int kind = 0;                 // a ShapeKind
  std::vector<double> points;   // Convex: vertices (k × 3) [m], row by row
  std::vector<int> triangles;   // Convex: faces (t × 3), vertex indices
  std::vector<double> sizes;    // Sphere: r; Capsule, Cylinder: r, half length; Box: half sides
};

// A robot's collision geometries and the pairs a self_collision task watches.
struct SelfCollisionSpec {
  int njoints = 0;
  int nv = 0;
  std::vector<ShapeSpec> shapes;   // per geometry
  std::vector<int> parents;        // per geometry: its parent joint
  std::vector<double> placements;  // per geometry: pose in the parent joint, 12 (R rows, t)
  std::vector<double> centres;     // per geometry: bounding-sphere centre (3) in its frame [m]
  std::vector<double> radii;       // per geometry: bounding-sphere radius [m]
  std::vector<int> first, second;  // the pairs' geometries (first < second), in row order
  std::vector<unsigned char> support;  // (njoints × nv): 1 where a velocity moves the joint
  double gjk_tolerance = 1e-10;    // coal's GJK tolerance [m]
  double bound_slack = 1e-6;       // subtracted from the broad phase's bounds [m]
};

using CollisionRowMatrix = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;

// The pairs closer than the activation distance at one configuration, in pair order.
struct SelfCollisionRows {
  std::vector<int> active;       // positions in the spec's pair list (increasing)
  Eigen::VectorXd distance;      // (m,) signed distances [m]
  CollisionRowMatrix point1;     // (m, 3) witness points on the first geometry [m]
  CollisionRowMatrix point2;     // (m, 3) witness points on the second geometry [m]
  CollisionRowMatrix normal;     // (m, 3) unit normals from the first to the second
  CollisionRowMatrix jacobian;   // (m, nv) ∂d/∂q = nᵀ (J(w₂) − J(w₁)) [m/rad]
  int computed = 0;              // pairs given to coal in this evaluation
};

class SelfCollisionEvaluator {
 public:
  virtual ~SelfCollisionEvaluator() = default;

  // The rows at the joints' world placements `joint_poses` (njoints × 12:
  // rotation rows, translation) and pinocchio's world Jacobian `J` (6 × nv,
  // column-major, data.J after computeJointJacobians). A pair is left out
  // only when its distance is `activation` or more (the bounds of
  // hqp.collision._Workspace.lower_bounds, carried from the last call).
  virtual const SelfCollisionRows& evaluate(const double* joint_poses, const double* J,
                                            double activation) = 0;
};

// The library's entry points (extern "C", looked up by name).
using MakeSelfCollision = SelfCollisionEvaluator* (*)(const SelfCollisionSpec* spec,
                                                      std::string* error);
using CoalVersion = const char* (*)();
constexpr const char* kMakeSelfCollision = "hqp_make_self_collision";
constexpr const char* kCoalVersion = "hqp_collision_coal_version";

}  // namespace hqp_native
