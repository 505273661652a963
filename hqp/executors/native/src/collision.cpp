// The self-collision evaluator on coal (hqp_native/collision.hpp): the
// geometries rebuilt from data once, then per call their placements, the
// broad phase of hqp.collision (bounding spheres and the bound carried from
// the last call), a per-pair lower bound (the gap along the pair's last
// normal), coal's distances of the pairs left, the witness points and the
// rows nᵀ (J(w₂) − J(w₁)) from pinocchio's world Jacobian. Every bound is a
// lower bound of the distance, so the pairs and rows returned are a function
// of the configuration alone; the carried state only decides how much GJK runs.
//
// Built as its own shared library linked to the pin wheels' libcoal; see
// collision.hpp for why.
#include <coal/collision_data.h>
#include <coal/distance.h>
#include <coal/distance_func_matrix.h>
#include <coal/narrowphase/narrowphase.h>
#include <coal/narrowphase/support_functions.h>
#include <coal/shape/convex.h>
#include <coal/shape/geometric_shapes.h>

#include <cmath>
#include <cstring>
#include <exception>
#include <limits>
#include <memory>
#include <mutex>
#include <string>
#include <utility>
#include <vector>

#include "hqp_native/collision.hpp"

namespace {

using hqp_native::CollisionRowMatrix;
using hqp_native::SelfCollisionRows;
using hqp_native::SelfCollisionSpec;
using hqp_native::ShapeKind;
using hqp_native::ShapeSpec;
using Matrix3 = Eigen::Matrix3d;
using Vector3 = Eigen::Vector3d;

Matrix3 rotation_of(const double* pose) {
  Matrix3 R;
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) R(i, j) = pose[3 * i + j];
  return R;
}

std::shared_ptr<coal::CollisionGeometry> make_shape(const ShapeSpec& s, int index) {
  const auto need = [&](size_t n, const char* what) {
    if (s.sizes.size() != n)
      throw std::invalid_argument("geometry " + std::to_string(index) + ": " + what);
  };
  switch (static_cast<ShapeKind>(s.kind)) {
    case ShapeKind::Convex: {
      if (s.points.empty() || s.points.size() % 3 != 0 || s.triangles.empty() ||
          s.triangles.size() % 3 != 0)
        throw std::invalid_argument("geometry " + std::to_string(index) +
                                    ": convex points (k, 3) and triangles (t, 3)");
      const size_t k = s.points.size() / 3, t = s.triangles.size() / 3;
      auto points = std::make_shared<std::vector<coal::Vec3s>>(k);
      for (size_t i = 0; i < k; ++i)
        (*points)[i] = coal::Vec3s(s.points[3 * i], s.points[3 * i + 1], s.points[3 * i + 2]);
      auto faces = std::make_shared<std::vector<coal::Triangle>>(t);
      for (size_t i = 0; i < t; ++i) {
        for (int c = 0; c < 3; ++c) {
          const int v = s.triangles[3 * i + static_cast<size_t>(c)];
          if (v < 0 || static_cast<size_t>(v) >= k)
            throw std::invalid_argument("geometry " + std::to_string(index) +
                                        ": a triangle names a vertex out of range");
        }
        (*faces)[i] = coal::Triangle(static_cast<size_t>(s.triangles[3 * i]),
                                     static_cast<size_t>(s.triangles[3 * i + 1]),
                                     static_cast<size_t>(s.triangles[3 * i + 2]));
      }
      return std::make_shared<coal::Convex<coal::Triangle>>(
          points, static_cast<unsigned int>(k), faces, static_cast<unsigned int>(t));
    }
    case ShapeKind::Sphere: need(1, "sphere radius"); return std::make_shared<coal::Sphere>(s.sizes[0]);
    case ShapeKind::Capsule:
      need(2, "capsule radius, half length");
      return std::make_shared<coal::Capsule>(s.sizes[0], 2.0 * s.sizes[1]);
    case ShapeKind::Cylinder:
      need(2, "cylinder radius, half length");
      return std::make_shared<coal::Cylinder>(s.sizes[0], 2.0 * s.sizes[1]);
    case ShapeKind::Box:
      need(3, "box half sides");
      return std::make_shared<coal::Box>(2.0 * s.sizes[0], 2.0 * s.sizes[1], 2.0 * s.sizes[2]);
  }
  throw std::invalid_argument("geometry " + std::to_string(index) + ": unknown shape kind " +
                              std::to_string(s.kind));
}

template <typename T>
bool same_bits(const std::vector<T>& a, const std::vector<T>& b) {
  return a.size() == b.size() &&
         (a.empty() || std::memcmp(a.data(), b.data(), a.size() * sizeof(T)) == 0);
}

// Bit for bit (−0.0 is not 0.0): a shared shape must be the one the data would build.
bool same_shape(const ShapeSpec& a, const ShapeSpec& b) {
  return a.kind == b.kind && same_bits(a.sizes, b.sizes) && same_bits(a.points, b.points) &&
         same_bits(a.triangles, b.triangles);
}

// The shapes of every evaluator alive, by their data: an evaluator built from
// the same geometry (a robot's task and its fused step, the next scheme on
// the robot) shares them instead of building them again, since building the
// hulls is most of a humanoid fused step's first call. A distance query only
// reads a shape, so evaluators on other threads may share it.
class ShapeCache {
 public:
  std::shared_ptr<coal::CollisionGeometry> shape(const ShapeSpec& s, int index) {
    {
      std::lock_guard<std::mutex> hold(lock_);
      for (const auto& [spec, built] : entries_)
        if (same_shape(spec, s))
          if (auto shared = built.lock()) return shared;
    }
    std::shared_ptr<coal::CollisionGeometry> made = make_shape(s, index);
    std::lock_guard<std::mutex> hold(lock_);
    std::vector<std::pair<ShapeSpec, std::weak_ptr<coal::CollisionGeometry>>> alive;
    for (auto& entry : entries_)
      if (!entry.second.expired()) alive.push_back(std::move(entry));
    alive.emplace_back(s, made);
    entries_ = std::move(alive);
    return made;
  }

 private:
  std::mutex lock_;
  std::vector<std::pair<ShapeSpec, std::weak_ptr<coal::CollisionGeometry>>> entries_;
};

ShapeCache& shape_cache() {
  static ShapeCache cache;
  return cache;
}

class Evaluator final : public hqp_native::SelfCollisionEvaluator {
 public:
  explicit Evaluator(const SelfCollisionSpec& spec) : spec_(spec) {
    const size_t g = spec.shapes.size();
    const size_t pairs = spec.first.size();
    if (spec.parents.size() != g || spec.placements.size() != 12 * g ||
        spec.centres.size() != 3 * g || spec.radii.size() != g || spec.second.size() != pairs ||
        spec.support.size() != static_cast<size_t>(spec.njoints) * static_cast<size_t>(spec.nv))
      throw std::invalid_argument("self-collision arrays of inconsistent sizes");
    for (size_t i = 0; i < g; ++i) {
      if (spec.parents[i] < 0 || spec.parents[i] >= spec.njoints)
        throw std::out_of_range("geometry parent joint out of range");
      shapes_.push_back(shape_cache().shape(spec.shapes[i], static_cast<int>(i)));
    }
    for (size_t k = 0; k < pairs; ++k)
      if (spec.first[k] < 0 || spec.second[k] < 0 || static_cast<size_t>(spec.first[k]) >= g ||
          static_cast<size_t>(spec.second[k]) >= g || spec.first[k] == spec.second[k])
        throw std::out_of_range("self-collision pair out of range");
    rotation_.resize(g);
    translation_.resize(g);
    centre_.resize(g);
    last_rotation_.resize(g);
    last_centre_.resize(g);
    moved_.resize(g);
    bound_.assign(pairs, -std::numeric_limits<double>::infinity());
    distance_.assign(pairs, std::numeric_limits<double>::quiet_NaN());
    witness1_.resize(pairs);
    axis_.resize(pairs);
    has_axis_.assign(pairs, 0);
    hints_.assign(2 * pairs, 0);
    witness2_.resize(pairs);
    normal_.resize(pairs);
    request_ = coal::DistanceRequest(true, true, 0.0, 0.0);
    request_.gjk_tolerance = spec.gjk_tolerance;
    for (size_t k = 0; k < pairs; ++k) {
      const coal::CollisionGeometry* a = shapes_[static_cast<size_t>(spec.first[k])].get();
      const coal::CollisionGeometry* b = shapes_[static_cast<size_t>(spec.second[k])].get();
      if (a->getObjectType() != coal::OT_GEOM || b->getObjectType() != coal::OT_GEOM ||
          table_.distance_matrix[a->getNodeType()][b->getNodeType()] == nullptr)
        throw std::invalid_argument("self-collision pair " + std::to_string(k) +
                                    ": coal has no distance between its two shapes");
    }
  }

  const SelfCollisionRows& evaluate(const double* joint_poses, const double* J,
                                    double activation) override {
    place(joint_poses);
    carry_bounds();
    const size_t pairs = spec_.first.size();
    std::vector<int>& active = out_.active;
    active.clear();
    out_.computed = 0;
    for (size_t k = 0; k < pairs; ++k) {
      if (!(bound_[k] < activation)) continue;
      // The gap along the pair's last separating direction bounds its distance
      // from below (any unit axis does): a pair it puts beyond activation is not
      // active, and GJK is not run on it.
      if (has_axis_[k]) {
        bound_[k] = std::max(bound_[k], separation(k) - spec_.bound_slack);
        if (!(bound_[k] < activation)) continue;
      }
      distance_[k] = compute(k);
      ++out_.computed;
      bound_[k] = std::max(bound_[k], distance_[k] - spec_.bound_slack);
      if (distance_[k] < activation) active.push_back(static_cast<int>(k));
    }
    write_rows(J);
    return out_;
  }

 private:
  // Every geometry's world pose (as pinocchio.updateGeometryPlacements) and
  // bounding-sphere centre.
  void place(const double* joint_poses) {
    for (size_t i = 0; i < shapes_.size(); ++i) {
      const double* joint = joint_poses + 12 * static_cast<size_t>(spec_.parents[i]);
      const double* local = spec_.placements.data() + 12 * i;
      const Matrix3 Rj = rotation_of(joint);
      const Vector3 tj(joint[9], joint[10], joint[11]);
      rotation_[i] = Rj * rotation_of(local);
      translation_[i] = Rj * Vector3(local[9], local[10], local[11]) + tj;
      centre_[i] = rotation_[i] * Vector3(spec_.centres[3 * i], spec_.centres[3 * i + 1],
                                          spec_.centres[3 * i + 2]) +
                   translation_[i];
    }
  }

  // hqp.collision._Workspace._advance: each pair's bound is the larger of
  // the spheres' gap and its last bound less how far its shapes can have moved.
  void carry_bounds() {
    const size_t g = shapes_.size();
    for (size_t i = 0; i < g; ++i) {
      if (placed_) {
        const double shift = (centre_[i] - last_centre_[i]).norm();
        const double turn = (rotation_[i] - last_rotation_[i]).squaredNorm();
        moved_[i] = shift + spec_.radii[i] * std::sqrt(0.5 * turn);
      }
      last_centre_[i] = centre_[i];
      last_rotation_[i] = rotation_[i];
    }
    for (size_t k = 0; k < spec_.first.size(); ++k) {
      const size_t a = static_cast<size_t>(spec_.first[k]);
      const size_t b = static_cast<size_t>(spec_.second[k]);
      const double sphere = (centre_[a] - centre_[b]).norm() -
                            (spec_.radii[a] + spec_.radii[b] + spec_.bound_slack);
      bound_[k] = placed_ ? std::max(sphere, bound_[k] - moved_[a] - moved_[b]) : sphere;
    }
    placed_ = true;
  }

  // One pair's distance by coal's distance function for its two shapes (the
  // table coal::distance reads) on this evaluator's solver, reset before each
  // pair to what a fresh solver starts from (the default GJK guess, no
  // support hint): the witness points do not depend on earlier queries, and
  // no solver is built per pair. GJK runs to convergence (no early stop
  // beyond activation): its normal is the next evaluations' axis.
  double compute(size_t k) {
    const size_t a = static_cast<size_t>(spec_.first[k]);
    const size_t b = static_cast<size_t>(spec_.second[k]);
    const coal::CollisionGeometry* sa = shapes_[a].get();
    const coal::CollisionGeometry* sb = shapes_[b].get();
    solver_.set(request_);
    solver_.cached_guess = coal::Vec3s(1, 0, 0);
    solver_.support_func_cached_guess = coal::support_func_guess_t::Zero();
    coal::DistanceResult& res = result_;
    res.clear();
    table_.distance_matrix[sa->getNodeType()][sb->getNodeType()](
        sa, coal::Transform3s(rotation_[a], translation_[a]), sb,
        coal::Transform3s(rotation_[b], translation_[b]), &solver_, request_, res);
    witness1_[k] = res.nearest_points[0];
    witness2_[k] = res.nearest_points[1];
    normal_[k] = res.normal;
    // The next evaluations' axis: the unit normal from the first geometry to
    // the second, in the first's frame (it turns with that geometry).
    const Vector3 axis = rotation_[a].transpose() * res.normal;
    const double size = axis.norm();
    has_axis_[k] = std::isfinite(size) && size > 0.0;
    if (has_axis_[k]) axis_[k] = axis / size;
    return res.min_distance;
  }

  // A lower bound of pair k's distance at the current placements: the gap
  // between its two geometries along its axis (support values, coal's
  // support functions; the value does not depend on the start vertex) [m].
  double separation(size_t k) {
    const size_t a = static_cast<size_t>(spec_.first[k]);
    const size_t b = static_cast<size_t>(spec_.second[k]);
    const Vector3 u = rotation_[a] * axis_[k];  // world, from the first toward the second
    const Vector3 ua = axis_[k];
    const Vector3 ub = -(rotation_[b].transpose() * u);
    const auto* sa = static_cast<const coal::ShapeBase*>(shapes_[a].get());
    const auto* sb = static_cast<const coal::ShapeBase*>(shapes_[b].get());
    // With the swept sphere: coal keeps a sphere's and a capsule's radius out of
    // their support points otherwise (GJK adds it at the end).
    constexpr int kWhole = coal::details::SupportOptions::WithSweptSphere;
    const Vector3 far_a = coal::details::getSupport<kWhole>(sa, ua, hints_[2 * k]);
    const Vector3 near_b = coal::details::getSupport<kWhole>(sb, ub, hints_[2 * k + 1]);
    return u.dot(rotation_[b] * near_b + translation_[b]) -
           u.dot(rotation_[a] * far_a + translation_[a]);
  }

  // hqp.collision.witness_jacobians and _unit_normals on the active pairs.
  void write_rows(const double* J) {
    const int nv = spec_.nv;
    const Eigen::Index m = static_cast<Eigen::Index>(out_.active.size());
    Eigen::Map<const Eigen::Matrix<double, 6, Eigen::Dynamic>> Jw(J, 6, nv);
    out_.distance.resize(m);
    out_.point1.resize(m, 3);
    out_.point2.resize(m, 3);
    out_.normal.resize(m, 3);
    out_.jacobian.setZero(m, nv);
    for (Eigen::Index r = 0; r < m; ++r) {
      const size_t k = static_cast<size_t>(out_.active[static_cast<size_t>(r)]);
      const Vector3& p1 = witness1_[k];
      const Vector3& p2 = witness2_[k];
      Vector3 n = normal_[k];
      const double norm = n.norm();
      if (!(norm > 0.5)) {  // coal leaves the normal unset for some shape pairs
        const Vector3 gap = p2 - p1;
        const double size = gap.norm();
        n = size > 0 ? Vector3(gap / size) : Vector3::UnitZ();
      } else {
        n /= norm;
      }
      out_.distance[r] = distance_[k];
      out_.point1.row(r) = p1.transpose();
      out_.point2.row(r) = p2.transpose();
      out_.normal.row(r) = n.transpose();
      // nᵀ J(w) = [n; w × n]ᵀ J on the columns of the joint's support; +2, −1.
      const int ends[2] = {spec_.parents[static_cast<size_t>(spec_.second[k])],
                           spec_.parents[static_cast<size_t>(spec_.first[k])]};
      const Vector3* points[2] = {&p2, &p1};
      for (int s = 0; s < 2; ++s) {
        const double sign = s == 0 ? 1.0 : -1.0;
        Eigen::Matrix<double, 1, 6> lever;
        lever.head<3>() = sign * n.transpose();
        lever.tail<3>() = sign * points[s]->cross(n).transpose();
        const unsigned char* support =
            spec_.support.data() + static_cast<size_t>(ends[s]) * static_cast<size_t>(nv);
        for (int c = 0; c < nv; ++c)
          if (support[c]) out_.jacobian(r, c) += lever.dot(Jw.col(c));
      }
    }
  }

  SelfCollisionSpec spec_;
  std::vector<std::shared_ptr<coal::CollisionGeometry>> shapes_;
  std::vector<Matrix3> rotation_, last_rotation_;
  std::vector<Vector3> translation_, centre_, last_centre_;
  std::vector<double> moved_, bound_, distance_;
  std::vector<Vector3> axis_;          // per pair: its last separating direction (first's frame)
  std::vector<unsigned char> has_axis_;
  std::vector<int> hints_;             // per pair and side: the support search's start vertex
  std::vector<Vector3> witness1_, witness2_, normal_;  // per pair, from its last distance
  bool placed_ = false;
  coal::DistanceRequest request_;
  coal::DistanceResult result_;
  coal::DistanceFunctionMatrix table_;  // coal's distance function per pair of shape kinds
  coal::GJKSolver solver_;
  SelfCollisionRows out_;
};

}  // namespace

extern "C" {

__attribute__((visibility("default"))) hqp_native::SelfCollisionEvaluator*
hqp_make_self_collision(const SelfCollisionSpec* spec, std::string* error) {
  try {
    return new Evaluator(*spec);
  } catch (const std::exception& exc) {
    if (error != nullptr) *error = exc.what();
  }
  return nullptr;
}

__attribute__((visibility("default"))) const char* hqp_collision_coal_version() {
  return COAL_VERSION;
}

}  // extern "C"
