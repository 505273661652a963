// The built-in tasks' rows (tasks/*.py) in C++: each task's error and
// Jacobian written into consecutive rows of a stacked (m,) error and (m, nv)
// Jacobian, then optionally weighted as hqp.assemble.weigh does.
//
// The formulas are the tasks' own (their docstrings); this file writes them
// again on pinocchio's C++ so that a step's rows take one call.
#pragma once

#include <pinocchio/spatial/explog.hpp>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>
#include <vector>

#include "hqp_native/collision.hpp"
#include "hqp_native/model.hpp"

namespace hqp_native {

using RowMatrix = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;

enum class TaskKind : int {
  Translation = 0,
  Orientation = 1,
  FrameWorld = 2,
  FrameLocal = 3,
  RelativeFrame = 4,
  Gaze = 5,
  CoM = 6,
  Posture = 7,
  CoMSupport = 8,  // inequality rows from here on
  HalfSpace = 9,
  Distance = 10,
  SelfCollision = 11,  // a row per watched pair closer than its activation distance
};

// Whether a task kind's rows are inequalities (0 ≤ J δq − δX ≤ +inf).
inline bool is_inequality(TaskKind kind) {
  return kind == TaskKind::CoMSupport || kind == TaskKind::HalfSpace ||
         kind == TaskKind::Distance || kind == TaskKind::SelfCollision;
}

// One task: what it reads (frames, rows), its fixed geometry and its target.
struct TaskSpec {
  TaskKind kind;
  int dim = 0;
  int frame = 0;      // frame id (all frame tasks)
  int reference = 0;  // reference frame id (relative_frame)
  std::vector<int> rows;  // relative_frame: the selected rows of 6; com: axes; posture: dofs
  Vector3 offset = Vector3::Zero();  // translation: the point in frame coordinates [m]
  Eigen::Matrix<double, 2, 3> basis = Eigen::Matrix<double, 2, 3>::Zero();  // gaze
  Vector3 lateral = Vector3::Zero();  // gaze: lateral axis (local)
  bool look_at = true;                // gaze: 3 rows (with the roll row) or 2
  // The target, set by set_target: a position, a pose or a configuration.
  Vector3 target_point = Vector3::Zero();
  SE3 target_pose = SE3::Identity();
  VectorX target_q;
  double roll = 0.0;  // gaze roll*
  // com_support: the polygon's inward unit edge normals (k, 2) and offsets
  // (k,) in world x-y; half_space: the plane normal (3,) and, in
  // target_point, a point of the plane; both with `margin` [m]; distance:
  // `margin` is the minimum distance.
  Eigen::Matrix<double, Eigen::Dynamic, 2> normals;
  VectorX edge_offsets;
  Vector3 normal = Vector3::UnitZ();
  double margin = 0.0;
  // distance: two spheres fixed to joints (centres in the joints' frames, radii).
  int joint1 = 0, joint2 = 0;
  Vector3 centre1 = Vector3::Zero(), centre2 = Vector3::Zero();
  double radius1 = 0.0, radius2 = 0.0;
  // self_collision: its pairs' evaluator (collision.hpp, owned by the caller)
  // and the activation distance [m]; `margin` is the minimum distance. Its
  // row count (dim) is the pairs within activation at the last evaluation.
  SelfCollisionEvaluator* collision = nullptr;
  double activation = 0.0;
  // Weighting (hqp.assemble.weigh): δX = −gain e, ‖δX‖ ≤ max_step, × √weight.
  double gain = 1.0;
  double weight = 1.0;
  double max_step = std::numeric_limits<double>::infinity();
};

// Status of an evaluation: Ok, or what went wrong (and where).
struct RowsStatus {
  enum Code : int {
    Ok = 0,
    NonFiniteConfiguration = 1,
    GazeTargetAtEye = 2,
    Busy = 3,
    CoincidentSpheres = 4,  // a distance task's sphere centres coincide (no normal)
    NoEvaluator = 5,        // a self_collision task without its evaluator (task: which)
  };
  int code = Ok;
  int task = -1;  // the task concerned, for GazeTargetAtEye and CoincidentSpheres
};

// The gaze task refuses a target closer than this to the eye point [m]
// (the same check as tasks/gaze.py).
constexpr double kGazeMinDistance = 1e-9;

// A distance task whose sphere centres are closer than this has no normal [m].
constexpr double kCoincidentCentres = 1e-12;

inline Matrix3 skew(const Vector3& v) {
  Matrix3 S;
  S << 0.0, -v.z(), v.y(), v.z(), 0.0, -v.x(), -v.y(), v.x(), 0.0;
  return S;
}

// The rows of a set of tasks on one kinematics workspace. Scratch is
// allocated once, at construction; evaluate() does not allocate.
class TaskRows {
 public:
  TaskRows(Kinematics& kin, std::vector<TaskSpec> tasks)
      : kin_(kin), tasks_(std::move(tasks)) {
    const int nv = kin_.model.nv;
    J6_.setZero(6, nv);
    J6b_.setZero(6, nv);
    dv_.setZero(3, nv);
    Jp_.setZero(nv, nv);
    dq_.setZero(nv);
    for (const TaskSpec& t : tasks_) {
      m_ += t.dim;
      const bool com = t.kind == TaskKind::CoM || t.kind == TaskKind::CoMSupport;
      needs_com_ = needs_com_ || com;
      if (!com && t.kind != TaskKind::Posture && t.kind != TaskKind::Distance &&
          t.kind != TaskKind::SelfCollision)
        add_frame(t.frame);
      if (t.kind == TaskKind::RelativeFrame) add_frame(t.reference);
      variable_ = variable_ || t.kind == TaskKind::SelfCollision;
    }
    starts_.assign(tasks_.size() + 1, 0);
    for (size_t i = 0; i < tasks_.size(); ++i) starts_[i + 1] = starts_[i] + tasks_[i].dim;
    if (variable_) poses_.assign(12 * static_cast<size_t>(kin_.model.njoints), 0.0);
    kinematics_at_.setZero(kin_.model.nq);
  }

  // m, the stacked row count at the last evaluation (fixed without self_collision).
  int rows() const { return m_; }
  int size() const { return static_cast<int>(tasks_.size()); }
  TaskSpec& task(int i) { return tasks_.at(static_cast<size_t>(i)); }
  // Whether the row count may change between evaluations (a self_collision task).
  bool variable() const { return variable_; }
  // The first row of each task at the last evaluation (tasks + 1 entries).
  const std::vector<int>& starts() const { return starts_; }

  // evaluate() into outputs resized to the rows at q (a self_collision task's
  // row count is known only there). With collision false, self_collision
  // tasks are left out (0 rows) and their pairs not evaluated: the linearity
  // check, which does not compare inequality tasks. With a finite `band`, a
  // self_collision task has rows only for its pairs closer than its minimum
  // distance + band (within activation): for a caller that reads no row
  // farther from its bound (the holding's candidates) [m].
  RowsStatus evaluate_resized(const Eigen::Ref<const VectorX>& q, VectorX& e, RowMatrix& J,
                              VectorX* dx, bool collision = true,
                              double band = std::numeric_limits<double>::infinity()) {
    if (!q.allFinite()) return {RowsStatus::NonFiniteConfiguration, -1};
    kinematics(q);
    const RowsStatus status = collide(collision, band);
    if (status.code != RowsStatus::Ok) return status;
    e.resize(m_);
    J.resize(m_, kin_.model.nv);
    if (dx != nullptr) dx->resize(m_);
    return write_all(q, e, J, dx != nullptr ? dx->data() : nullptr);
  }

  // Kinematics at q, every task's error into e (m,) and Jacobian into J
  // (m, nv); with dx (non-null) also δX into dx (m,) and the √weight scaling
  // of J and dx, as hqp.assemble.weigh.
  RowsStatus evaluate(const Eigen::Ref<const VectorX>& q, Eigen::Ref<VectorX> e,
                      Eigen::Ref<RowMatrix> J, double* dx) {
    if (!q.allFinite()) return {RowsStatus::NonFiniteConfiguration, -1};
    kinematics(q);
    if (variable_) {  // rows of a count known only now: evaluate_resized's job
      const RowsStatus status = collide(true);
      if (status.code != RowsStatus::Ok) return status;
      if (e.size() != m_ || J.rows() != m_) return {RowsStatus::NoEvaluator, -1};
    }
    return write_all(q, e, J, dx);
  }

 private:
  // The joint Jacobians, and the placements of the frames the tasks read
  // only (a model has tens to hundreds of frames; each is one SE3 product).
  // Not computed again at the q of the last call, bit for bit: these rows are
  // the only writer of the kinematics' data, which are a function of q (the
  // holding's candidate evaluated without the pairs and then with them, the
  // linearity check's candidate taken as the holding's first, the next step
  // from q_next).
  void kinematics(const Eigen::Ref<const VectorX>& q) {
    const size_t bytes = static_cast<size_t>(q.size()) * sizeof(double);
    if (kinematics_known_ && kinematics_at_.size() == q.size() &&
        std::memcmp(kinematics_at_.data(), q.data(), bytes) == 0)
      return;
    kinematics_known_ = false;  // the data are in between while they are computed
    pinocchio::computeJointJacobians(kin_.model, kin_.data, q);
    for (int f : frames_)
      pinocchio::updateFramePlacement(kin_.model, kin_.data,
                                      static_cast<pinocchio::FrameIndex>(f));
    if (needs_com_) kin_.update_com();
    kinematics_at_ = q;
    kinematics_known_ = true;
  }

  // Each self_collision task's pairs within activation at the kinematics
  // just computed (its rows kept in collision_rows_), and the row layout.
  RowsStatus collide(bool collision,
                     double band = std::numeric_limits<double>::infinity()) {
    if (!variable_) return {};
    const auto& data = kin_.data;
    bool posed = false;
    collision_rows_.assign(tasks_.size(), nullptr);
    for (size_t i = 0; i < tasks_.size(); ++i) {
      TaskSpec& t = tasks_[i];
      if (t.kind != TaskKind::SelfCollision) continue;
      if (!collision) {
        t.dim = 0;
        continue;
      }
      if (t.collision == nullptr) return {RowsStatus::NoEvaluator, static_cast<int>(i)};
      if (!posed) {
        for (int j = 0; j < kin_.model.njoints; ++j) {
          const SE3& T = data.oMi[static_cast<size_t>(j)];
          double* pose = poses_.data() + 12 * static_cast<size_t>(j);
          for (int a = 0; a < 3; ++a) {
            for (int b = 0; b < 3; ++b) pose[3 * a + b] = T.rotation()(a, b);
            pose[9 + a] = T.translation()[a];
          }
        }
        posed = true;
      }
      const SelfCollisionRows& r = t.collision->evaluate(
          poses_.data(), data.J.data(), std::min(t.activation, t.margin + band));
      collision_rows_[i] = &r;
      t.dim = static_cast<int>(r.active.size());
    }
    m_ = 0;
    for (size_t i = 0; i < tasks_.size(); ++i) {
      starts_[i] = m_;
      m_ += tasks_[i].dim;
    }
    starts_.back() = m_;
    return {};
  }

  RowsStatus write_all(const Eigen::Ref<const VectorX>& q, Eigen::Ref<VectorX> e,
                       Eigen::Ref<RowMatrix> J, double* dx) {
    int a = 0;
    for (int i = 0; i < size(); ++i) {
      const TaskSpec& t = tasks_[static_cast<size_t>(i)];
      auto ei = e.segment(a, t.dim);
      auto Ji = J.middleRows(a, t.dim);
      if (t.kind == TaskKind::SelfCollision) {
        // e = d − min_distance, ∂d/∂q (tasks/self_collision.py)
        const SelfCollisionRows* r = collision_rows_[static_cast<size_t>(i)];
        if (t.dim > 0) {
          ei = r->distance.array() - t.margin;
          Ji = r->jacobian;
        }
      } else if (!write(t, q, ei, Ji)) {
        return {t.kind == TaskKind::Distance ? RowsStatus::CoincidentSpheres
                                             : RowsStatus::GazeTargetAtEye,
                i};
      }
      if (dx != nullptr) weigh(t, ei, Ji, dx + a);
      a += t.dim;
    }
    return {};
  }

  void add_frame(int f) {
    if (std::find(frames_.begin(), frames_.end(), f) == frames_.end()) frames_.push_back(f);
  }

  template <typename ErrorRows, typename JacobianRows>
  bool write(const TaskSpec& t, const Eigen::Ref<const VectorX>& q, ErrorRows e,
             JacobianRows J) {
    const auto& data = kin_.data;
    switch (t.kind) {
      case TaskKind::Translation: {
        // e = o + R offset − p*; J = J_v − [R offset]× J_ω (world-aligned).
        const SE3& pose = data.oMf[static_cast<size_t>(t.frame)];
        kin_.frame_jacobian(t.frame, pinocchio::LOCAL_WORLD_ALIGNED, J6_);
        const Vector3 arm = pose.rotation() * t.offset;
        e = pose.translation() + arm - t.target_point;
        J.noalias() = J6_.topRows<3>() - skew(arm) * J6_.bottomRows<3>();
        return true;
      }
      case TaskKind::Orientation: {
        // e = R* log3(R*ᵀ R); J = R* Jlog3(R*ᵀ R) J_ω,local.
        const SE3& pose = data.oMf[static_cast<size_t>(t.frame)];
        kin_.frame_jacobian(t.frame, pinocchio::LOCAL, J6_);
        rotation_rows(t.target_pose.rotation(), pose.rotation(), J6_.bottomRows<3>(), e, J);
        return true;
      }
      case TaskKind::FrameWorld: {
        // (p − p*, R* log3(R*ᵀ R)); J = (R J_v,local, R* Jlog3 J_ω,local).
        const SE3& pose = data.oMf[static_cast<size_t>(t.frame)];
        kin_.frame_jacobian(t.frame, pinocchio::LOCAL, J6_);
        e.head(3) = pose.translation() - t.target_pose.translation();
        J.topRows(3).noalias() = pose.rotation() * J6_.topRows<3>();
        auto e_rot = e.tail(3);
        auto J_rot = J.bottomRows(3);
        rotation_rows(t.target_pose.rotation(), pose.rotation(), J6_.bottomRows<3>(), e_rot,
                      J_rot);
        return true;
      }
      case TaskKind::FrameLocal: {
        // e = log6(T*⁻¹ T); J = Jlog6(T*⁻¹ T) J_local.
        const SE3& pose = data.oMf[static_cast<size_t>(t.frame)];
        kin_.frame_jacobian(t.frame, pinocchio::LOCAL, J6_);
        const SE3 rel = t.target_pose.actInv(pose);
        e = pinocchio::log6(rel).toVector();
        Eigen::Matrix<double, 6, 6> Jlog;
        pinocchio::Jlog6(rel, Jlog);
        J.noalias() = Jlog * J6_;
        return true;
      }
      case TaskKind::RelativeFrame: return relative_frame(t, e, J);
      case TaskKind::Gaze: return gaze(t, e, J);
      case TaskKind::CoM: {
        for (int r = 0; r < t.dim; ++r) {
          const int axis = t.rows[static_cast<size_t>(r)];
          e[r] = data.com[0][axis] - t.target_point[axis];
          J.row(r) = data.Jcom.row(axis);
        }
        return true;
      }
      case TaskKind::Posture: {
        // e = q ⊖ q* (tangent space); J = ∂(q ⊖ q*)/∂q (identity where nq = nv).
        const PinModel& model = kin_.model;
        pinocchio::difference(model, t.target_q, q, dq_);
        const bool euclidean = model.nq == model.nv;
        if (!euclidean) pinocchio::dDifference(model, t.target_q, q, Jp_, pinocchio::ARG1);
        for (int r = 0; r < t.dim; ++r) {
          const int dof = t.rows[static_cast<size_t>(r)];
          e[r] = dq_[dof];
          if (euclidean) {
            J.row(r).setZero();
            J(r, dof) = 1.0;
          } else {
            J.row(r) = Jp_.row(dof);
          }
        }
        return true;
      }
      case TaskKind::CoMSupport: {
        // e_i = n_iᵀ c_xy − o_i − margin; J_i = n_iᵀ J_com,xy (tasks/com_support.py).
        const auto& c = data.com[0];
        for (int r = 0; r < t.dim; ++r) {
          const double nx = t.normals(r, 0), ny = t.normals(r, 1);
          e[r] = (nx * c[0] + ny * c[1]) - t.edge_offsets[r] - t.margin;
          J.row(r) = nx * data.Jcom.row(0) + ny * data.Jcom.row(1);
        }
        return true;
      }
      case TaskKind::HalfSpace: {
        // e = nᵀ(o + R offset − p₀) − margin; J = nᵀ (J_v − [R offset]× J_ω).
        const SE3& pose = data.oMf[static_cast<size_t>(t.frame)];
        kin_.frame_jacobian(t.frame, pinocchio::LOCAL_WORLD_ALIGNED, J6_);
        const Vector3 arm = pose.rotation() * t.offset;
        const Vector3 p = pose.translation() + arm;
        e[0] = t.normal.dot(p - t.target_point) - t.margin;
        const Eigen::RowVector3d nt = t.normal.transpose();
        J.row(0).noalias() = nt * J6_.topRows<3>() - (nt * skew(arm)) * J6_.bottomRows<3>();
        return true;
      }
      case TaskKind::Distance: return distance(t, e, J);
    }
    return true;
  }

  // Two spheres (tasks/distance.py on a sphere pair, hqp.collision): the
  // centres' gap d = |c₂ − c₁| − r₁ − r₂, the normal n from 1 to 2, the
  // witness points w₁ = c₁ + r₁ n, w₂ = c₂ − r₂ n and
  // ∂d/∂q = Σ ± [n; (w − o_j) × n]ᵀ J_j (world-aligned joint Jacobians).
  template <typename ErrorRows, typename JacobianRows>
  bool distance(const TaskSpec& t, ErrorRows e, JacobianRows J) {
    const auto& data = kin_.data;
    const SE3& T1 = data.oMi[static_cast<size_t>(t.joint1)];
    const SE3& T2 = data.oMi[static_cast<size_t>(t.joint2)];
    const Vector3 c1 = T1.act(t.centre1), c2 = T2.act(t.centre2);
    const Vector3 gap = c2 - c1;
    const double size = gap.norm();
    if (!(size >= kCoincidentCentres)) return false;
    const Vector3 n = gap / size;
    e[0] = (size - t.radius1 - t.radius2) - t.margin;
    J.row(0).setZero();
    const Vector3 w[2] = {c2 - t.radius2 * n, c1 + t.radius1 * n};
    const int joints[2] = {t.joint2, t.joint1};
    const double signs[2] = {1.0, -1.0};
    for (int s = 0; s < 2; ++s) {
      if (joints[s] == 0) continue;
      const auto j = static_cast<pinocchio::JointIndex>(joints[s]);
      J6_.setZero();
      pinocchio::getJointJacobian(kin_.model, data, j, pinocchio::LOCAL_WORLD_ALIGNED, J6_);
      const Vector3 r = w[s] - data.oMi[j].translation();
      Eigen::Matrix<double, 1, 6> lever;
      lever.head<3>() = signs[s] * n.transpose();
      lever.tail<3>() = signs[s] * r.cross(n).transpose();
      J.row(0).noalias() += lever * J6_;
    }
    return true;
  }

  // e = R* log3(R*ᵀ R) (3,) and J = R* Jlog3(R*ᵀ R) Jw (3, nv), Jw the local
  // angular Jacobian.
  template <typename Angular, typename E, typename Jac>
  static void rotation_rows(const Matrix3& Rd, const Matrix3& R, const Angular& Jw, E& e,
                            Jac& J) {
    const Matrix3 rel = Rd.transpose() * R;
    Matrix3 Jlog;
    pinocchio::Jlog3(rel, Jlog);
    e = Rd * pinocchio::log3(rel);
    const Matrix3 M = Rd * Jlog;
    J.noalias() = M * Jw;
  }

  template <typename ErrorRows, typename JacobianRows>
  bool relative_frame(const TaskSpec& t, ErrorRows e, JacobianRows J) {
    // Both frames' world-aligned Jacobians; see tasks/relative_frame.py.
    const auto& data = kin_.data;
    const SE3& Tf = data.oMf[static_cast<size_t>(t.frame)];
    const SE3& Tr = data.oMf[static_cast<size_t>(t.reference)];
    kin_.frame_jacobian(t.frame, pinocchio::LOCAL_WORLD_ALIGNED, J6_);
    kin_.frame_jacobian(t.reference, pinocchio::LOCAL_WORLD_ALIGNED, J6b_);
    const Matrix3& Rr = Tr.rotation();
    const Matrix3& Rf = Tf.rotation();
    const Vector3 d = Tf.translation() - Tr.translation();
    // rows: the selected part of the 6 rows, (0..5), (0..2) or (3..5).
    const bool translation = t.rows.front() < 3;
    const bool orientation = t.rows.back() >= 3;
    int r = 0;
    if (translation) {
      e.head(3) = Rr.transpose() * d - t.target_pose.translation();
      J.topRows(3).noalias() = Rr.transpose() *
          (J6_.topRows<3>() - J6b_.topRows<3>() + skew(d) * J6b_.bottomRows<3>());
      r = 3;
    }
    if (orientation) {
      const Matrix3& Rd = t.target_pose.rotation();
      const Matrix3 rel = Rd.transpose() * (Rr.transpose() * Rf);
      Matrix3 Jlog;
      pinocchio::Jlog3(rel, Jlog);
      e.segment(r, 3) = Rd * pinocchio::log3(rel);
      const Matrix3 M = (Rd * Jlog) * Rf.transpose();
      J.middleRows(r, 3).noalias() = M * (J6_.bottomRows<3>() - J6b_.bottomRows<3>());
    }
    return true;
  }

  template <typename ErrorRows, typename JacobianRows>
  bool gaze(const TaskSpec& t, ErrorRows e, JacobianRows J) {
    // See tasks/gaze.py: v = Rᵀ (target − o), n = v / |v|, the sight rows
    // basis n with Jacobian basis (I − n nᵀ) v̇ / |v|, v̇ = [v]× ω − v_local;
    // the roll row (R l)_z − roll* with Jacobian (Rᵀ (l_y, −l_x, 0))ᵀ ω.
    const SE3& pose = kin_.data.oMf[static_cast<size_t>(t.frame)];
    kin_.frame_jacobian(t.frame, pinocchio::LOCAL, J6_);
    const Matrix3& R = pose.rotation();
    const Vector3 v = R.transpose() * (t.target_point - pose.translation());
    const double dist = v.norm();
    if (dist < kGazeMinDistance) return false;
    const Vector3 n = v / dist;
    const Eigen::Vector2d s = t.basis * n;
    e.head(2) = s;
    Eigen::Matrix<double, 2, 3> B;
    for (int i = 0; i < 2; ++i) B.row(i) = (t.basis.row(i) - s[i] * n.transpose()) / dist;
    const auto Jw = J6_.bottomRows<3>();
    dv_.noalias() = skew(v) * Jw;
    dv_ -= J6_.topRows<3>();
    J.topRows(2).noalias() = B * dv_;
    if (t.look_at) {
      const Vector3 lw = R * t.lateral;
      e[2] = lw.z() - t.roll;
      const Vector3 g = R.transpose() * Vector3(lw.y(), -lw.x(), 0.0);
      J.row(2).noalias() = g.transpose() * Jw;
    }
    return true;
  }

  // hqp.assemble.weigh for one task: δX = −gain e, norm clamped to max_step
  // (direction kept), then δX and J scaled by √weight.
  template <typename ErrorRows, typename JacobianRows>
  static void weigh(const TaskSpec& t, const ErrorRows& e, JacobianRows J, double* dx) {
    Eigen::Map<VectorX> d(dx, t.dim);
    d = -t.gain * e;
    if (t.max_step != std::numeric_limits<double>::infinity() && t.dim > 0) {
      const double big = d.cwiseAbs().maxCoeff();
      if (big != 0.0 && big * std::sqrt(static_cast<double>(t.dim)) > t.max_step) {
        const double norm = big * (d / big).norm();
        if (norm > t.max_step) d *= t.max_step / norm;
      }
    }
    if (t.weight != 1.0) {
      const double scale = std::sqrt(t.weight);
      d *= scale;
      J *= scale;
    }
  }

  Kinematics& kin_;
  std::vector<TaskSpec> tasks_;
  int m_ = 0;
  bool needs_com_ = false;
  bool variable_ = false;       // a self_collision task: rows change between evaluations
  std::vector<int> starts_;     // each task's first row at the last evaluation
  std::vector<double> poses_;   // the joints' world placements (njoints × 12) for coal
  VectorX kinematics_at_;       // the q of the kinematics in kin_.data
  bool kinematics_known_ = false;  // kinematics_at_ holds it
  std::vector<const SelfCollisionRows*> collision_rows_;  // per task, at the last evaluation
  std::vector<int> frames_;  // the frames the tasks read
  Matrix6x J6_, J6b_;
  Eigen::Matrix<double, 3, Eigen::Dynamic> dv_;
  Eigen::MatrixXd Jp_;
  VectorX dq_;
};

}  // namespace hqp_native
