// The Python binding of the native kinematics and the built-in task rows:
// a pinocchio model built from plain data (hqp_native/model.hpp) and the
// rows of a task list (hqp_native/task_rows.hpp). Python validates names
// and targets (hqp/executors/native/kinematics.py); evaluation runs with
// the GIL released.
#include <nanobind/eigen/dense.h>
#include <nanobind/nanobind.h>
#include <nanobind/ndarray.h>
#include <nanobind/stl/optional.h>
#include <nanobind/stl/string.h>
#include <nanobind/stl/tuple.h>
#include <nanobind/stl/vector.h>

#include <algorithm>
#include <chrono>
#include <mutex>
#include <optional>
#include <tuple>

#include "hqp_native/model.hpp"
#include "hqp_native/task_rows.hpp"

namespace nb = nanobind;
using namespace hqp_native;

namespace {

using In1 = nb::ndarray<const double, nb::ndim<1>, nb::c_contig, nb::device::cpu>;
using Out1 = nb::ndarray<double, nb::ndim<1>, nb::c_contig, nb::device::cpu>;
using Out2 = nb::ndarray<double, nb::ndim<2>, nb::c_contig, nb::device::cpu>;
using RowMatrix4 = Eigen::Matrix<double, 4, 4, Eigen::RowMajor>;
using RowMatrix3 = Eigen::Matrix<double, 3, 3, Eigen::RowMajor>;

SE3 se3_of(const Eigen::Ref<const RowMatrix>& H, Eigen::Index row) {
  // H: (n, 12) rows of a rotation (row-major) then a translation.
  Eigen::Matrix3d R;
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) R(i, j) = H(row, 3 * i + j);
  return SE3(R, Vector3(H(row, 9), H(row, 10), H(row, 11)));
}

// The model as data: see NativeModel in kinematics.py for the layout.
Kinematics make_kinematics(const std::vector<int>& kinds, const std::vector<int>& parents,
                           const RowMatrix& placements, const RowMatrix& axes,
                           const std::vector<std::string>& names, const RowMatrix& inertias,
                           const std::vector<std::string>& frame_names,
                           const std::vector<int>& frame_joints,
                           const std::vector<int>& frame_parents,
                           const RowMatrix& frame_placements,
                           const std::vector<int>& frame_types, const VectorX& lower,
                           const VectorX& upper, const VectorX& velocity,
                           const VectorX& effort) {
  const size_t nj = kinds.size();
  if (parents.size() != nj || names.size() != nj || placements.rows() != Eigen::Index(nj) ||
      axes.rows() != Eigen::Index(nj) || inertias.rows() != Eigen::Index(nj + 1) ||
      placements.cols() != 12 || axes.cols() != 3 || inertias.cols() != 10)
    throw std::invalid_argument("joint arrays of inconsistent sizes");
  const size_t nf = frame_names.size();
  if (frame_joints.size() != nf || frame_parents.size() != nf || frame_types.size() != nf ||
      frame_placements.rows() != Eigen::Index(nf) || frame_placements.cols() != 12)
    throw std::invalid_argument("frame arrays of inconsistent sizes");
  auto inertia_of = [&](Eigen::Index row) {
    // mass, lever (3), rotational inertia at the centre of mass (xx, xy, yy, xz, yz, zz).
    Eigen::Matrix<double, 6, 1> I6;
    for (int k = 0; k < 6; ++k) I6[k] = inertias(row, 4 + k);
    return pinocchio::Inertia(inertias(row, 0),
                              Vector3(inertias(row, 1), inertias(row, 2), inertias(row, 3)),
                              pinocchio::Symmetric3(I6));
  };
  std::vector<JointSpec> joints;
  for (size_t i = 0; i < nj; ++i)
    joints.push_back({kinds[i], parents[i], se3_of(placements, Eigen::Index(i)),
                      axes.row(Eigen::Index(i)).transpose(), names[i],
                      inertia_of(Eigen::Index(i + 1))});
  std::vector<FrameSpec> frames;
  for (size_t f = 0; f < nf; ++f)
    frames.push_back({frame_names[f], frame_joints[f], frame_parents[f],
                      se3_of(frame_placements, Eigen::Index(f)), frame_types[f]});
  return Kinematics(build_model(joints, frames, inertia_of(0), lower, upper, velocity, effort));
}

// A model with its own data, for reading kinematics (tests, inspection).
struct ModelHandle {
  Kinematics kin;
  Matrix6x J6;

  explicit ModelHandle(Kinematics k) : kin(std::move(k)), J6(6, kin.model.nv) {}

  void check_q(const VectorX& q) const {
    if (q.size() != kin.model.nq) throw std::invalid_argument("q must have nq entries");
  }
  void check_frame(int frame) const {
    if (frame < 0 || frame >= kin.model.nframes) throw std::out_of_range("frame id");
  }
};

// A task list's rows on its own copy of the model (its own pinocchio data).
struct RowsHandle {
  Kinematics kin;
  TaskRows rows;
  std::mutex busy;

  RowsHandle(const ModelHandle& m, std::vector<TaskSpec> tasks)
      : kin(PinModel(m.kin.model)), rows(kin, std::move(tasks)) {}
};

TaskSpec make_spec(int kind, int dim, int frame, int reference, const std::vector<int>& rows,
                   const std::vector<double>& geometry, int nq, int nv) {
  // The row count follows from the kind and the selection; `dim` must agree
  // (the caller's Task.dim), so a task can never write outside its rows.
  TaskSpec t;
  if (kind < 0 || kind > static_cast<int>(TaskKind::Posture))
    throw std::invalid_argument("unknown task kind code " + std::to_string(kind));
  t.kind = static_cast<TaskKind>(kind);
  t.frame = frame;
  t.reference = reference;
  t.rows = rows;
  auto rows_below = [&](int limit) {
    for (int r : rows)
      if (r < 0 || r >= limit) throw std::out_of_range("task row index out of range");
  };
  int expected = 0;
  switch (t.kind) {
    case TaskKind::Translation:
      if (geometry.size() != 3) throw std::invalid_argument("translation: offset (3,)");
      t.offset = Vector3(geometry[0], geometry[1], geometry[2]);
      expected = 3;
      break;
    case TaskKind::Orientation: expected = 3; break;
    case TaskKind::FrameWorld:
    case TaskKind::FrameLocal: expected = 6; break;
    case TaskKind::RelativeFrame:
      if (!(rows.size() == 6 || rows.size() == 3) || rows.front() + int(rows.size()) - 1 != rows.back())
        throw std::invalid_argument("relative_frame: rows 0..5, 0..2 or 3..5");
      rows_below(6);
      expected = static_cast<int>(rows.size());
      break;
    case TaskKind::Gaze:
      if (geometry.size() != 10) throw std::invalid_argument("gaze: basis (6), lateral (3), mode");
      for (int i = 0; i < 2; ++i)
        for (int j = 0; j < 3; ++j) t.basis(i, j) = geometry[static_cast<size_t>(3 * i + j)];
      t.lateral = Vector3(geometry[6], geometry[7], geometry[8]);
      t.look_at = geometry[9] != 0.0;
      expected = t.look_at ? 3 : 2;
      break;
    case TaskKind::CoM:
      rows_below(3);
      expected = static_cast<int>(rows.size());
      break;
    case TaskKind::Posture:
      rows_below(nv);
      expected = static_cast<int>(rows.size());
      break;
  }
  if (dim != expected)
    throw std::invalid_argument("task row count " + std::to_string(dim) + ", expected " +
                                std::to_string(expected));
  t.dim = expected;
  t.target_q = VectorX::Zero(nq);
  return t;
}

}  // namespace

NB_MODULE(_kinematics, m) {
  m.doc() = "pinocchio kinematics (header-only) and the built-in task rows, in C++.";
  m.attr("JOINT_KINDS") = joint_kind_names();
  m.attr("PINOCCHIO_VERSION") = PINOCCHIO_VERSION;

  nb::class_<ModelHandle>(m, "Model")
      .def_prop_ro("nq", [](const ModelHandle& h) { return h.kin.model.nq; })
      .def_prop_ro("nv", [](const ModelHandle& h) { return h.kin.model.nv; })
      .def_prop_ro("njoints", [](const ModelHandle& h) { return h.kin.model.njoints; })
      .def_prop_ro("nframes", [](const ModelHandle& h) { return h.kin.model.nframes; })
      .def_prop_ro("idx_qs", [](const ModelHandle& h) { return h.kin.model.idx_qs; })
      .def_prop_ro("idx_vs", [](const ModelHandle& h) { return h.kin.model.idx_vs; })
      .def("update",
           [](ModelHandle& h, const VectorX& q) {
             h.check_q(q);
             h.kin.update(q);
             h.kin.update_com();
           })
      .def("frame_placement",
           [](ModelHandle& h, int frame) {
             h.check_frame(frame);
             return Eigen::Matrix4d(h.kin.data.oMf[static_cast<size_t>(frame)].toHomogeneousMatrix());
           })
      .def("frame_jacobian",
           [](ModelHandle& h, int frame, bool local) {
             h.check_frame(frame);
             h.kin.frame_jacobian(frame, local ? pinocchio::LOCAL : pinocchio::LOCAL_WORLD_ALIGNED,
                                  h.J6);
             return Eigen::MatrixXd(h.J6);
           })
      .def("com", [](ModelHandle& h) { return Vector3(h.kin.data.com[0]); })
      .def("com_jacobian", [](ModelHandle& h) { return Eigen::MatrixXd(h.kin.data.Jcom); })
      .def("integrate",
           [](ModelHandle& h, const VectorX& q, const VectorX& v) {
             h.check_q(q);
             if (v.size() != h.kin.model.nv) throw std::invalid_argument("v must have nv entries");
             VectorX out(h.kin.model.nq);
             pinocchio::integrate(h.kin.model, q, v, out);
             return out;
           });

  m.def("build_model",
        [](const std::vector<int>& kinds, const std::vector<int>& parents,
           const RowMatrix& placements, const RowMatrix& axes,
           const std::vector<std::string>& names, const RowMatrix& inertias,
           const std::vector<std::string>& frame_names, const std::vector<int>& frame_joints,
           const std::vector<int>& frame_parents, const RowMatrix& frame_placements,
           const std::vector<int>& frame_types, const VectorX& lower, const VectorX& upper,
           const VectorX& velocity, const VectorX& effort) {
          return new ModelHandle(make_kinematics(kinds, parents, placements, axes, names,
                                                 inertias, frame_names, frame_joints,
                                                 frame_parents, frame_placements, frame_types,
                                                 lower, upper, velocity, effort));
        },
        nb::rv_policy::take_ownership);

  nb::class_<RowsHandle>(m, "Rows")
      .def("__init__",
           [](RowsHandle* self, const ModelHandle& model,
              const std::vector<std::tuple<int, int, int, int, std::vector<int>,
                                           std::vector<double>>>& specs) {
             std::vector<TaskSpec> tasks;
             const int nv = model.kin.model.nv;
             const int nframes = model.kin.model.nframes;
             for (const auto& [kind, dim, frame, reference, rows, geometry] : specs) {
               if (frame < 0 || frame >= nframes || reference < 0 || reference >= nframes)
                 throw std::out_of_range("task frame id");
               tasks.push_back(make_spec(kind, dim, frame, reference, rows, geometry,
                                         model.kin.model.nq, nv));
             }
             new (self) RowsHandle(model, std::move(tasks));
           })
      .def_prop_ro("rows", [](RowsHandle& h) { return h.rows.rows(); })
      .def("set_task",
           [](RowsHandle& h, int i, double gain, double weight, double max_step,
              const VectorX& values, double roll) {
             std::lock_guard<std::mutex> lock(h.busy);
             if (i < 0 || i >= h.rows.size()) throw std::out_of_range("task index");
             TaskSpec& t = h.rows.task(i);
             switch (t.kind) {
               case TaskKind::Translation:
               case TaskKind::Gaze:
               case TaskKind::CoM:
                 if (values.size() != 3) throw std::invalid_argument("target point (3,)");
                 t.target_point = values;
                 break;
               case TaskKind::Orientation:
               case TaskKind::FrameWorld:
               case TaskKind::FrameLocal:
               case TaskKind::RelativeFrame: {
                 if (values.size() != 12) throw std::invalid_argument("target pose (12,)");
                 Eigen::Matrix3d R;
                 for (int a = 0; a < 3; ++a)
                   for (int b = 0; b < 3; ++b) R(a, b) = values[3 * a + b];
                 t.target_pose = SE3(R, values.tail<3>());
                 break;
               }
               case TaskKind::Posture:
                 if (values.size() != t.target_q.size())
                   throw std::invalid_argument("target configuration (nq,)");
                 t.target_q = values;
                 break;
             }
             t.gain = gain;
             t.weight = weight;
             t.max_step = max_step;
             t.roll = roll;
           })
      .def("evaluate",
           [](RowsHandle& h, In1 q, Out1 e, Out2 J, std::optional<Out1> dx) {
             const auto& model = h.kin.model;
             const size_t m = static_cast<size_t>(h.rows.rows());
             if (q.shape(0) != static_cast<size_t>(model.nq) || e.shape(0) != m ||
                 J.shape(0) != m || J.shape(1) != static_cast<size_t>(model.nv) ||
                 (dx && dx->shape(0) != m))
               throw std::invalid_argument("array shapes");
             Eigen::Map<const VectorX> qm(q.data(), model.nq);
             Eigen::Map<VectorX> em(e.data(), static_cast<Eigen::Index>(m));
             Eigen::Map<RowMatrix> Jm(J.data(), static_cast<Eigen::Index>(m), model.nv);
             double* dxp = dx ? dx->data() : nullptr;
             RowsStatus status;
             {
               nb::gil_scoped_release release;
               std::unique_lock<std::mutex> lock(h.busy, std::try_to_lock);
               if (!lock.owns_lock()) {
                 status = {RowsStatus::Busy, -1};
               } else {
                 status = h.rows.evaluate(qm, em, Jm, dxp);
               }
             }
             return std::make_tuple(status.code, status.task);
           },
           nb::arg("q"), nb::arg("e").noconvert(), nb::arg("J").noconvert(), nb::arg("dx").noconvert().none())
      .def("time_evaluate",
           [](RowsHandle& h, In1 q, Out1 e, Out2 J, std::optional<Out1> dx, int repeats) {
             // Median wall time [ns] of `repeats` evaluations, measured inside C++.
             const auto& model = h.kin.model;
             const size_t m = static_cast<size_t>(h.rows.rows());
             if (q.shape(0) != static_cast<size_t>(model.nq) || e.shape(0) != m ||
                 J.shape(0) != m || J.shape(1) != static_cast<size_t>(model.nv) ||
                 (dx && dx->shape(0) != m) || repeats < 1)
               throw std::invalid_argument("array shapes");
             Eigen::Map<const VectorX> qm(q.data(), model.nq);
             Eigen::Map<VectorX> em(e.data(), static_cast<Eigen::Index>(m));
             Eigen::Map<RowMatrix> Jm(J.data(), static_cast<Eigen::Index>(m), model.nv);
             double* dxp = dx ? dx->data() : nullptr;
             std::vector<double> ns(static_cast<size_t>(repeats));
             nb::gil_scoped_release release;
             std::lock_guard<std::mutex> lock(h.busy);
             for (auto& t : ns) {
               const auto t0 = std::chrono::steady_clock::now();
               h.rows.evaluate(qm, em, Jm, dxp);
               const auto t1 = std::chrono::steady_clock::now();
               t = std::chrono::duration<double, std::nano>(t1 - t0).count();
             }
             std::nth_element(ns.begin(), ns.begin() + repeats / 2, ns.end());
             return ns[static_cast<size_t>(repeats / 2)];
           },
           nb::arg("q"), nb::arg("e").noconvert(), nb::arg("J").noconvert(), nb::arg("dx").noconvert().none(), nb::arg("repeats"));
}
