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
#include <cmath>
#include <atomic>
#include <chrono>
#include <condition_variable>
#include <deque>
#include <exception>
#include <functional>
#include <limits>
#include <mutex>
#include <optional>
#include <thread>
#include <tuple>

#if !defined(_WIN32)
#include <dlfcn.h>
#include <pthread.h>
#endif

#include "owned_arrays.hpp"
#include "hqp_native/collision.hpp"
#include "hqp_native/model.hpp"
#include "hqp_native/packing.hpp"
#include "hqp_native/step.hpp"
#include "hqp_native/task_rows.hpp"

namespace nb = nanobind;
using namespace hqp_native;
using hqp_bindings::owned;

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
                           const VectorX& effort, const VectorX& armature) {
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
  return Kinematics(
      build_model(joints, frames, inertia_of(0), lower, upper, velocity, effort, armature));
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
                   const std::vector<double>& geometry, int nq, int nv, int njoints) {
  // The row count follows from the kind and the selection; `dim` must agree
  // (the caller's Task.dim), so a task can never write outside its rows.
  TaskSpec t;
  if (kind < 0 || kind > static_cast<int>(TaskKind::SelfCollision))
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
    case TaskKind::CoMSupport:
      // One row per polygon edge (the edges come with the task's values).
      if (dim < 3) throw std::invalid_argument("com_support: at least 3 edges");
      t.normals.setZero(dim, 2);
      t.edge_offsets.setZero(dim);
      expected = dim;
      break;
    case TaskKind::HalfSpace: expected = 1; break;
    case TaskKind::Distance:
      // rows: the spheres' joints; geometry: centres (3 + 3) in them, radii.
      if (rows.size() != 2 || geometry.size() != 8)
        throw std::invalid_argument("distance: joints (2), centres (6) and radii (2)");
      rows_below(njoints);
      t.joint1 = rows[0];
      t.joint2 = rows[1];
      t.centre1 = Vector3(geometry[0], geometry[1], geometry[2]);
      t.centre2 = Vector3(geometry[3], geometry[4], geometry[5]);
      t.radius1 = geometry[6];
      t.radius2 = geometry[7];
      expected = 1;
      break;
    case TaskKind::SelfCollision:
      // its pairs within activation at the last evaluation; the evaluator comes after
      // (Step.attach_self_collision)
      if (dim < 0) throw std::invalid_argument("self_collision: row count >= 0");
      expected = dim;
      break;
  }
  if (dim != expected)
    throw std::invalid_argument("task row count " + std::to_string(dim) + ", expected " +
                                std::to_string(expected));
  t.dim = expected;
  t.target_q = VectorX::Zero(nq);
  return t;
}

// A task's target, gain, weight, max_step and gaze roll (NativeRows._setting);
// for the inequality tasks, `values` is their geometry: com_support the
// edge normals (2k, row by row), offsets (k) and margin; half_space the
// normal (3), plane point (3), frame point (3) and margin; distance the
// minimum distance.
void set_task(TaskRows& rows, int i, double gain, double weight, double max_step,
              const Eigen::Ref<const VectorX>& values, double roll) {
  if (i < 0 || i >= rows.size()) throw std::out_of_range("task index");
  TaskSpec& t = rows.task(i);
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
    case TaskKind::CoMSupport: {
      const Eigen::Index k = t.dim;
      if (values.size() != 3 * k + 1) throw std::invalid_argument("com_support: (3k + 1,)");
      for (Eigen::Index r = 0; r < k; ++r) {
        t.normals(r, 0) = values[2 * r];
        t.normals(r, 1) = values[2 * r + 1];
      }
      t.edge_offsets = values.segment(2 * k, k);
      t.margin = values[3 * k];
      break;
    }
    case TaskKind::HalfSpace:
      if (values.size() != 10) throw std::invalid_argument("half_space: (10,)");
      t.normal = values.head<3>();
      t.target_point = values.segment<3>(3);
      t.offset = values.segment<3>(6);
      t.margin = values[9];
      break;
    case TaskKind::Distance:
      if (values.size() != 1) throw std::invalid_argument("distance: min_distance (1,)");
      t.margin = values[0];
      break;
    case TaskKind::SelfCollision:
      if (values.size() != 2)
        throw std::invalid_argument("self_collision: min_distance, activation (2,)");
      t.margin = values[0];
      t.activation = values[1];
      break;
  }
  t.gain = gain;
  t.weight = weight;
  t.max_step = max_step;
  t.roll = roll;
}

// (task, gain, weight, max_step, values, roll): one task's settings, as set_task takes them.
using TaskSetting = std::tuple<int, double, double, double, VectorX, double>;

// set_task for each of `settings` in order (NativeRows._send_all: the changed tasks in one
// call). A setting refused by set_task throws, with the ones before it applied.
void set_tasks(TaskRows& rows, const std::vector<TaskSetting>& settings) {
  for (const auto& [i, gain, weight, max_step, values, roll] : settings)
    set_task(rows, i, gain, weight, max_step, values, roll);
}

using SpecTuple = std::tuple<int, int, int, int, std::vector<int>, std::vector<double>>;

// The TaskSpecs of (kind, dim, frame, reference, rows, geometry) tuples (NativeRows._spec).
std::vector<TaskSpec> make_specs(const ModelHandle& model, const std::vector<SpecTuple>& specs) {
  std::vector<TaskSpec> tasks;
  const int nframes = model.kin.model.nframes;
  for (const auto& [kind, dim, frame, reference, rows, geometry] : specs) {
    if (frame < 0 || frame >= nframes || reference < 0 || reference >= nframes)
      throw std::out_of_range("task frame id");
    tasks.push_back(make_spec(kind, dim, frame, reference, rows, geometry, model.kin.model.nq,
                              model.kin.model.nv, model.kin.model.njoints));
  }
  return tasks;
}

// A target task's settings as the task keeps them (hqp.Task._shared_settings): one
// float64 block [state, gain, weight, max_step, roll, the target's numbers], written by
// the task's setters and read at every step (under the GIL). state 1: the target is set;
// 0: not yet, or being written; -1: the task gave this block up (a target of another
// size). max_step NaN: the kind's default.
using SettingsBlock = nb::ndarray<double, nb::ndim<1>, nb::c_contig, nb::device::cpu>;
constexpr Index kSettingsHead = 5;  // the numbers before the target's

struct SharedSettings {
  int task;                 // its index in the rows
  SettingsBlock block;      // a reference to the task's array (kept alive)
  double default_max_step;  // the kind's max_step for this task's rows
};

// The target's size in a block of task kind `t` (0: a kind without a target).
Index target_size(const TaskSpec& t) {
  switch (t.kind) {
    case TaskKind::Translation:
    case TaskKind::Gaze:
    case TaskKind::CoM:
      return 3;
    case TaskKind::Orientation:
    case TaskKind::FrameWorld:
    case TaskKind::FrameLocal:
    case TaskKind::RelativeFrame:
      return 12;
    case TaskKind::Posture:
      return t.target_q.size();
    default:
      return 0;
  }
}

// A fused step (hqp_native/step.hpp) on its own copy of the model and task rows.
struct StepHandle {
  Kinematics kin;
  TaskRows rows;
  FusedStep step;
  std::vector<std::unique_ptr<SelfCollisionEvaluator>> collisions;  // the tasks' evaluators
  std::vector<SharedSettings> shared;  // the target tasks' settings blocks
  double q_limit2 = std::numeric_limits<double>::infinity();  // largest |q|^2 run takes
  std::mutex busy;

  StepHandle(const ModelHandle& m, std::vector<TaskSpec> tasks, StepSpec spec)
      : kin(PinModel(m.kin.model)), rows(kin, std::move(tasks)), step(kin, rows, std::move(spec)) {}
};

// Step.run's fallback for a q outside set_q_limit (or of the wrong length): the caller's
// checks raise what is wrong with it (hqp/executors/native/step.py).
constexpr int FALLBACK_Q = 100;

// One step's inputs, checked, as Step.run takes them.
struct StepInput {
  VectorX q, dq_prev;
  std::vector<Sides> guess;
  StepSettings set;
};

StepInput step_input(const StepHandle& h, VectorX q, VectorX dq_prev, const IntVec& working,
                     const IntVec& lengths, double mu, bool check, double ratio, double min_step,
                     int tries, bool hold) {
  const auto& model = h.kin.model;
  if (q.size() != model.nq || (dq_prev.size() != 0 && dq_prev.size() != model.nv))
    throw std::invalid_argument("q (nq,) and dq_prev (nv,) or empty");
  const Index k = static_cast<Index>(h.step.spec().filters.size());
  return {std::move(q), std::move(dq_prev), guess_of(working, lengths, k),
          StepSettings{mu, check, ratio, min_step, std::max(tries, 0), hold}};
}

// Read every shared settings block into the rows (the GIL held: a setter writes a block
// under the GIL, so none is read half-written). Returns -1, or the first task whose block
// the step cannot use (its target not set or given up, or a non-finite number there): the
// step is then handed back, and the pipeline raises or steps as it does.
int read_settings(StepHandle& h) {
  for (const SharedSettings& s : h.shared) {
    const double* p = s.block.data();
    const Index n = static_cast<Index>(s.block.shape(0)) - kSettingsHead;
    if (p[0] != 1.0) return s.task;
    const Eigen::Map<const VectorX> target(p + kSettingsHead, n);
    if (!target.allFinite()) return s.task;
    set_task(h.rows, s.task, p[1], p[2], std::isnan(p[3]) ? s.default_max_step : p[3], target,
             p[4]);
  }
  return -1;
}

// The step's settings read and the step run on `h`, the GIL held at entry and released for
// the step itself; Busy when another thread runs it.
void run_step(StepHandle& h, const StepInput& in, StepOutput& out) {
  std::unique_lock<std::mutex> lock(h.busy, std::try_to_lock);
  if (!lock.owns_lock()) {
    out.fallback = FALLBACK_ROWS;
    out.rows_code = RowsStatus::Busy;
    return;
  }
  const int unread = read_settings(h);
  if (unread >= 0) {
    out.fallback = FALLBACK_ROWS;
    out.rows_task = unread;
    return;
  }
  nb::gil_scoped_release release;
  h.step.run(in.q, in.dq_prev, in.guess, in.set, out);
}

// Step.run's tuple: (fallback, rows code, rows task, reals, ints, gave-up level, checked,
// held tasks, task starts), two arrays that own their buffers. reals: dq (n), q ⊕ dq (nq),
// the level scales (k), e (m), J (m × n, row-major), dx as weighed (m), dx solved (m),
// lower (n), upper (n), then pack's reals; ints: pack's. A handed-back step's are empty.
nb::tuple step_tuple(StepOutput& out) {
  auto [report, ints] = pack(out.sol);
  Vec reals;
  if (out.fallback == FALLBACK_NONE) {
    const Index n = out.sol.dq.size(), m = out.e.size();
    if (out.J.rows() != m || out.J.cols() != n || out.dx0.size() != m || out.dx.size() != m ||
        out.lb.size() != n || out.ub.size() != n)
      throw std::logic_error("fused step output of inconsistent sizes");
    const Index k = static_cast<Index>(out.scales.size());
    reals.resize(3 * n + out.q_next.size() + k + 3 * m + m * n + report.size());
    Index at = 0;
    auto put = [&](const double* p, Index size) {
      std::copy(p, p + size, reals.data() + at);
      at += size;
    };
    put(out.sol.dq.data(), n);
    put(out.q_next.data(), out.q_next.size());
    put(out.scales.data(), k);
    put(out.e.data(), m);
    put(out.J.data(), m * n);
    put(out.dx0.data(), m);
    put(out.dx.data(), m);
    put(out.lb.data(), n);
    put(out.ub.data(), n);
    put(report.data(), report.size());
  }
  return nb::make_tuple(out.fallback, out.rows_code, out.rows_task, owned(std::move(reals)),
                        owned(std::move(ints)), out.gave_up, out.checked, out.held,
                        out.task_start);
}

using StepArgs = std::tuple<VectorX, VectorX, IntVec, IntVec, double, bool, double, double, int,
                            bool>;

class StepBatch;

// The process's batch workers: started at the first batch that asks for them and kept,
// idle on a condition variable, for the batches after it (starting and joining threads at
// every batch cost more than a batch of small steps gains). One mutex guards the pool and
// every batch's queue. Never destroyed: the threads are detached and end with the process.
struct BatchPool {
  std::mutex m;
  std::condition_variable work;  // a worker waits here for a queued step
  std::condition_variable done;  // a caller waits here for a step to end
  std::vector<StepBatch*> active;  // the batches whose queued steps workers may take
  std::atomic<unsigned> queued{0};  // steps queued so far, read by spinning workers
  int threads = 0;

  void grow(int n);  // at least n worker threads (m held)
};

// Wait up to kSpin for `counter` to move from `seen`, without the pool's mutex (`g`
// released meanwhile, taken again at return): a thread put to sleep on a condition
// variable can take a large share of a batch of small steps to wake on a virtual machine
// (its idle vCPU is descheduled), so a worker that slept between the batches of a loop
// missed most of the next batch's steps; 2 ms covers the Python between two batches.
constexpr auto kSpin = std::chrono::microseconds(2000);

// Whether it moved (false: the time ran out).
bool spin_on(const std::atomic<unsigned>& counter, unsigned seen,
             std::unique_lock<std::mutex>& g) {
  g.unlock();
  const auto until = std::chrono::steady_clock::now() + kSpin;
  bool moved = true;
  for (unsigned k = 1; counter.load(std::memory_order_acquire) == seen; ++k) {
    std::this_thread::yield();  // the core goes to a thread that can run (a loaded machine)
    if (k % 16 == 0 && std::chrono::steady_clock::now() > until) {
      moved = false;
      break;
    }
  }
  g.lock();
  return moved;
}

// The process's pool; a forked child starts an empty one of its own at its first batch (its
// parent's workers are not in it, and the parent's mutex may have been held at the fork).
BatchPool* g_batch_pool = nullptr;  // leaked on purpose: see BatchPool

BatchPool& batch_pool() {
  static const bool registered = [] {
#if !defined(_WIN32)
    pthread_atfork(nullptr, nullptr, [] { g_batch_pool = nullptr; });
#endif
    return true;
  }();
  (void)registered;
  if (g_batch_pool == nullptr) g_batch_pool = new BatchPool;
  return *g_batch_pool;
}

// Many independent steps, run while the caller builds the results of those already done
// (hqp/batch.py). The caller — one Python thread, the GIL held — submits every step, then
// waits for each in order and builds its result; up to `workers` threads of the process's
// pool run the submitted steps without the GIL, and a waiting caller runs a queued step
// itself rather than sleep. A step's answer does not depend on the thread that runs it.
// Each step's handle stays locked (its `busy` mutex, taken by the caller at submit) until
// the caller has its output.
class StepBatch {
 public:
  explicit StepBatch(int workers) : owner_(std::this_thread::get_id()), workers_(workers) {
    if (workers < 0) throw std::invalid_argument("workers >= 0");
    if (workers == 0) return;
    BatchPool& p = batch_pool();
    std::lock_guard<std::mutex> g(p.m);
    p.grow(workers);
    p.active.push_back(this);
  }
  StepBatch(const StepBatch&) = delete;
  StepBatch& operator=(const StepBatch&) = delete;
  ~StepBatch() { stop(); }

  // Lock `h`, read its settings (the GIL held) and queue its step; its index in the batch.
  // A handle that is busy or whose settings cannot be read is done at once (handed back).
  size_t submit(StepHandle& h, StepArgs args) {
    own();
    auto& [q, prev, working, lengths, mu, check, ratio, min_step, tries, hold] = args;
    Entry e;
    e.h = &h;
    e.in = step_input(h, std::move(q), std::move(prev), working, lengths, mu, check, ratio,
                      min_step, tries, hold);
    BatchPool& p = batch_pool();
    {
      std::lock_guard<std::mutex> g(p.m);
      if (stopping_) throw std::logic_error("the batch is closed");
      for (const Entry& other : entries_)
        if (other.h == &h) throw std::invalid_argument("a step appears twice");
    }
    e.lock = std::unique_lock<std::mutex>(h.busy, std::try_to_lock);
    e.state = kReady;
    if (!e.lock.owns_lock()) {
      e.out.fallback = FALLBACK_ROWS;
      e.out.rows_code = RowsStatus::Busy;
      e.state = kDone;
    } else if (const int unread = read_settings(h); unread >= 0) {
      e.out.fallback = FALLBACK_ROWS;
      e.out.rows_task = unread;
      e.state = kDone;
    }
    const bool ready = e.state == kReady;
    size_t i;
    {
      std::lock_guard<std::mutex> g(p.m);
      entries_.push_back(std::move(e));  // a deque: the entries already queued stay put
      i = entries_.size() - 1;
    }
    if (ready && workers_ > 0) {
      p.queued.fetch_add(1, std::memory_order_release);
      p.work.notify_one();
    }
    return i;
  }

  // Step i's output (Step.run's tuple), once it has run; the GIL is released while waiting.
  nb::tuple wait(size_t i) {
    own();
    BatchPool& p = batch_pool();
    Entry* e;
    {
      std::lock_guard<std::mutex> g(p.m);
      if (i >= entries_.size()) throw std::out_of_range("no such step in the batch");
      e = &entries_[i];
      if (e->waited) throw std::logic_error("a step's output is read once");
    }
    {
      nb::gil_scoped_release release;
      std::unique_lock<std::mutex> g(p.m);
      bool spun = false;
      while (e->state != kDone) {
        Entry* job = e->state == kReady ? e : next_ready();
        if (job != nullptr) {
          take(*job, g, false);
        } else if (!spun) {  // step i runs on a worker: it ends soon
          spun = !spin_on(finished_, finished_.load(std::memory_order_relaxed), g);
        } else {
          p.done.wait(g);
        }
      }
      e->waited = true;
    }
    e->lock = {};  // the handle is free again
    if (e->failed) std::rethrow_exception(e->failed);
    return step_tuple(e->out);
  }

  // Close the batch once the steps the workers are running end; queued steps that no one
  // waited for are not run, and their handles are unlocked (call it from the thread that
  // made the batch: a mutex is unlocked by the thread that locked it).
  void stop() {
    BatchPool& p = batch_pool();
    std::unique_lock<std::mutex> g(p.m);
    if (stopping_) return;
    stopping_ = true;
    p.active.erase(std::remove(p.active.begin(), p.active.end(), this), p.active.end());
    p.done.wait(g, [this] { return running_ == 0; });
    entries_.clear();  // the handles of steps no one waited for are free again
  }

  // A pool thread: run the queued steps of the open batches, sleep when there are none.
  static void work(BatchPool& p) {
    std::unique_lock<std::mutex> g(p.m);
    bool spun = false;
    for (;;) {
      Entry* job = nullptr;
      StepBatch* from = nullptr;
      for (StepBatch* b : p.active)
        if (b->running_ < b->workers_ && (job = b->next_ready()) != nullptr) {
          from = b;
          break;
        }
      if (job == nullptr) {
        if (spun) {
          p.work.wait(g);
          spun = false;
        } else {  // the next batch usually follows at once
          spun = !spin_on(p.queued, p.queued.load(std::memory_order_relaxed), g);
        }
        continue;
      }
      spun = false;
      ++from->running_;
      from->take(*job, g, true);
    }
  }

 private:
  enum State { kReady, kRunning, kDone };
  struct Entry {
    StepHandle* h = nullptr;
    StepInput in;
    StepOutput out;
    std::unique_lock<std::mutex> lock;
    std::exception_ptr failed;
    State state = kDone;
    bool waited = false;
  };

  void own() const {
    if (std::this_thread::get_id() != owner_)
      throw std::logic_error("a StepBatch is used by the thread that made it");
  }

  // The first queued step not yet taken (the pool's mutex held), or nullptr.
  Entry* next_ready() {
    while (next_ < entries_.size() && entries_[next_].state != kReady) ++next_;
    return next_ < entries_.size() ? &entries_[next_] : nullptr;
  }

  // Run a ready step: taken under the lock `g` holds, run without it, marked done under it
  // (by a pool worker: `worker`, which running_ counted).
  void take(Entry& e, std::unique_lock<std::mutex>& g, bool worker) {
    e.state = kRunning;
    g.unlock();
    try {
      e.h->step.run(e.in.q, e.in.dq_prev, e.in.guess, e.in.set, e.out);
    } catch (...) {
      e.failed = std::current_exception();
    }
    g.lock();
    e.state = kDone;
    if (worker) --running_;
    finished_.fetch_add(1, std::memory_order_release);
    batch_pool().done.notify_all();
  }

  const std::thread::id owner_;
  const int workers_;
  int running_ = 0;  // pool workers running one of this batch's steps
  std::atomic<unsigned> finished_{0};  // steps run to their end, read by a spinning caller
  std::deque<Entry> entries_;
  size_t next_ = 0;
  bool stopping_ = false;
};

void BatchPool::grow(int n) {
  for (; threads < n; ++threads) std::thread(StepBatch::work, std::ref(*this)).detach();
}

// A self-collision evaluator (hqp_native/collision.hpp) for `model`: the coal
// part in libhqp_collision, opened from `library` (Python checked its coal
// version first). The library stays loaded for the process (dlopen counts
// references; nothing is unloaded).
std::unique_ptr<SelfCollisionEvaluator> open_self_collision(const PinModel& model,
                                                            const std::string& library,
                                                            SelfCollisionSpec spec) {
#if defined(_WIN32)
  (void)model;
  (void)library;
  (void)spec;
  throw std::runtime_error("the coal self-collision rows are built on POSIX systems only");
#else
  void* handle = dlopen(library.c_str(), RTLD_NOW | RTLD_LOCAL);
  if (handle == nullptr) throw std::runtime_error(std::string("dlopen: ") + dlerror());
  auto make = reinterpret_cast<MakeSelfCollision>(dlsym(handle, kMakeSelfCollision));
  auto version = reinterpret_cast<CoalVersion>(dlsym(handle, kCoalVersion));
  if (make == nullptr || version == nullptr)
    throw std::runtime_error(library + " lacks hqp's entry points");
  if (std::string(version()) != HQP_COAL_VERSION)
    throw std::runtime_error(library + " was built on coal " + version() +
                             ", the kinematics module on coal " HQP_COAL_VERSION);
  spec.njoints = model.njoints;
  spec.nv = model.nv;
  spec.support.assign(static_cast<size_t>(model.njoints) * static_cast<size_t>(model.nv), 0);
  for (int j = 1; j < model.njoints; ++j)
    for (auto s : model.supports[static_cast<size_t>(j)]) {
      if (s == 0) continue;
      const int a = model.idx_vs[s], n = model.nvs[s];
      for (int c = a; c < a + n; ++c)
        spec.support[static_cast<size_t>(j) * static_cast<size_t>(model.nv) +
                     static_cast<size_t>(c)] = 1;
    }
  std::string error;
  std::unique_ptr<SelfCollisionEvaluator> evaluator(make(&spec, &error));
  if (!evaluator) throw std::invalid_argument(error);
  return evaluator;
#endif
}

// The self-collision rows on their own copy of the model (the kinematics here).
struct CollisionHandle {
  Kinematics kin;
  std::unique_ptr<SelfCollisionEvaluator> evaluator;
  std::vector<double> poses;  // the joints' world placements, njoints × 12
  std::mutex busy;

  CollisionHandle(const ModelHandle& m, const std::string& library, SelfCollisionSpec spec)
      : kin(PinModel(m.kin.model)),
        evaluator(open_self_collision(kin.model, library, std::move(spec))),
        poses(12 * static_cast<size_t>(kin.model.njoints), 0.0) {}
};

using ShapeTuple = std::tuple<int, std::vector<double>, std::vector<int>, std::vector<double>>;

// The SelfCollisionSpec of SelfCollision.__init__'s arguments.
SelfCollisionSpec collision_spec(const std::vector<ShapeTuple>& shapes,
                                 const std::vector<int>& parents,
                                 const std::vector<double>& placements,
                                 const std::vector<double>& centres,
                                 const std::vector<double>& radii, const std::vector<int>& first,
                                 const std::vector<int>& second, double gjk_tolerance,
                                 double bound_slack) {
  SelfCollisionSpec spec;
  for (const auto& [kind, points, triangles, sizes] : shapes)
    spec.shapes.push_back({kind, points, triangles, sizes});
  spec.parents = parents;
  spec.placements = placements;
  spec.centres = centres;
  spec.radii = radii;
  spec.first = first;
  spec.second = second;
  spec.gjk_tolerance = gjk_tolerance;
  spec.bound_slack = bound_slack;
  return spec;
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
      .def("mass_matrix",
           [](ModelHandle& h, const VectorX& q) {
             h.check_q(q);
             PinData data(h.kin.model);
             Eigen::MatrixXd M;
             hqp_native::mass_matrix(h.kin.model, data, q, M);
             return M;
           },
           "M(q) (nv, nv), as the fused step's W = 'inertia' computes it.")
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
           const VectorX& velocity, const VectorX& effort, const VectorX& armature) {
          return new ModelHandle(make_kinematics(kinds, parents, placements, axes, names,
                                                 inertias, frame_names, frame_joints,
                                                 frame_parents, frame_placements, frame_types,
                                                 lower, upper, velocity, effort, armature));
        },
        nb::rv_policy::take_ownership);

  nb::class_<RowsHandle>(m, "Rows")
      .def("__init__",
           [](RowsHandle* self, const ModelHandle& model, const std::vector<SpecTuple>& specs) {
             new (self) RowsHandle(model, make_specs(model, specs));
           })
      .def_prop_ro("rows", [](RowsHandle& h) { return h.rows.rows(); })
      .def("set_task",
           [](RowsHandle& h, int i, double gain, double weight, double max_step,
              const VectorX& values, double roll) {
             std::lock_guard<std::mutex> lock(h.busy);
             set_task(h.rows, i, gain, weight, max_step, values, roll);
           })
      .def("set_tasks",
           [](RowsHandle& h, const std::vector<TaskSetting>& settings) {
             std::lock_guard<std::mutex> lock(h.busy);
             set_tasks(h.rows, settings);
           },
           "set_task for each (task, gain, weight, max_step, values, roll), in order.")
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

  auto step_class = nb::class_<StepHandle>(m, "Step");
  step_class
      .def("__init__",
           [](StepHandle* self, const ModelHandle& model, const std::vector<SpecTuple>& specs,
              const std::vector<Index>& offsets, const std::vector<int>& profile,
              const std::vector<double>& threshold, const std::vector<double>& max_damping,
              const std::vector<int>& task_start, const std::vector<int>& task_level,
              const Eigen::MatrixXd& S, const std::vector<std::int64_t>& q_index,
              const VectorX& q_min, const VectorX& q_max, const VectorX& step_max,
              const VectorX& accel_max, const VectorX& brake_decel, double gain, bool accel,
              const std::vector<double>& tolerances, int iterations_per_row,
              const std::vector<double>& gates, bool inertia) {
             const int nq = model.kin.model.nq, nv = model.kin.model.nv;
             std::vector<TaskSpec> tasks = make_specs(model, specs);
             const size_t k = profile.size();
             if (threshold.size() != k || max_damping.size() != k || offsets.size() != k + 1 ||
                 task_start.size() != tasks.size() + 1 || task_level.size() != tasks.size())
               throw std::invalid_argument("level or task arrays of inconsistent sizes");
             int rows = 0;
             for (size_t t = 0; t < tasks.size(); ++t) {
               if (task_start[t] != rows || task_level[t] < 0 || size_t(task_level[t]) >= k)
                 throw std::invalid_argument("task rows or levels out of order");
               rows += tasks[t].dim;
             }
             if (task_start.back() != rows || offsets.front() != 0 || offsets.back() != rows)
               throw std::invalid_argument("task rows and level offsets disagree");
             for (size_t i = 0; i < k; ++i)
               if (offsets[i] > offsets[i + 1]) throw std::invalid_argument("offsets decrease");
             if (!(S.size() == 0 || (S.rows() == nv && S.cols() == nv)))
               throw std::invalid_argument("metric factor (nv, nv) or empty");
             if (inertia && S.size() != 0)
               throw std::invalid_argument("W = M(q) (inertia) takes no constant metric factor");
             if (q_index.size() != size_t(nv) || q_min.size() != nv || q_max.size() != nv ||
                 step_max.size() != nv || accel_max.size() != nv || brake_decel.size() != nv)
               throw std::invalid_argument("bound arrays (nv,)");
             for (std::int64_t j : q_index)
               if (j >= nq) throw std::out_of_range("q_index past nq");
             if (tolerances.size() != 12 || gates.size() != 4)
               throw std::invalid_argument("12 tolerances and 4 gates");
             StepSpec spec;
             spec.offsets = offsets;
             for (size_t i = 0; i < k; ++i)
               spec.filters.push_back({profile[i], threshold[i], max_damping[i]});
             spec.task_start = task_start;
             spec.task_level = task_level;
             spec.S = S;
             spec.bounds = {q_index, q_min, q_max, step_max, accel_max, brake_decel, gain, accel};
             const auto& T = tolerances;
             spec.tol = {T[0], T[1], T[2], T[3], T[4], T[5], T[6], T[7], T[8], T[9], T[10],
                         T[11], iterations_per_row};
             spec.linearity_floor = gates[0];
             spec.linearity_share = gates[1];
             spec.hold_met = gates[2];
             spec.hold_min_step = gates[3];
             spec.inertia = inertia;
             new (self) StepHandle(model, std::move(tasks), std::move(spec));
           })
      .def_prop_ro("rows", [](StepHandle& h) { return h.rows.rows(); })
      .def("set_task",
           [](StepHandle& h, int i, double gain, double weight, double max_step,
              const VectorX& values, double roll) {
             std::lock_guard<std::mutex> lock(h.busy);
             set_task(h.rows, i, gain, weight, max_step, values, roll);
           })
      .def("set_tasks",
           [](StepHandle& h, const std::vector<TaskSetting>& settings) {
             std::lock_guard<std::mutex> lock(h.busy);
             set_tasks(h.rows, settings);
           },
           "set_task for each (task, gain, weight, max_step, values, roll), in order.")
      .def("attach_self_collision",
           [](StepHandle& h, int i, const std::string& library,
              const std::vector<ShapeTuple>& shapes, const std::vector<int>& parents,
              const std::vector<double>& placements, const std::vector<double>& centres,
              const std::vector<double>& radii, const std::vector<int>& first,
              const std::vector<int>& second, double gjk_tolerance, double bound_slack) {
             // Task i's pairs on an evaluator of the step's own (its broad phase's state
             // is the step's), built from SelfCollision.__init__'s arguments.
             std::lock_guard<std::mutex> lock(h.busy);
             if (i < 0 || i >= h.rows.size() ||
                 h.rows.task(i).kind != TaskKind::SelfCollision)
               throw std::invalid_argument("task " + std::to_string(i) +
                                           " is not a self_collision task");
             h.collisions.push_back(open_self_collision(
                 h.kin.model, library,
                 collision_spec(shapes, parents, placements, centres, radii, first, second,
                                gjk_tolerance, bound_slack)));
             h.rows.task(i).collision = h.collisions.back().get();
           },
           "Hand task i (a self_collision) its pairs: SelfCollision's arguments after the "
           "model.")
      .def("share_settings",
           [](StepHandle& h, int i, SettingsBlock block, double default_max_step) {
             // Task i's settings are read from `block` at every run (it replaces what
             // set_task gave; a later block for the same task replaces this one).
             std::lock_guard<std::mutex> lock(h.busy);
             if (i < 0 || i >= h.rows.size()) throw std::out_of_range("task index");
             const Index n = target_size(h.rows.task(i));
             if (n == 0) throw std::invalid_argument("task " + std::to_string(i) +
                                                     " has no target");
             if (static_cast<Index>(block.shape(0)) != kSettingsHead + n)
               throw std::invalid_argument("settings block of task " + std::to_string(i) +
                                           ": (" + std::to_string(kSettingsHead + n) + ",)");
             for (SharedSettings& s : h.shared)
               if (s.task == i) {
                 s.block = block;
                 s.default_max_step = default_max_step;
                 return;
               }
             h.shared.push_back({i, block, default_max_step});
           },
           nb::arg("task"), nb::arg("block").noconvert(), nb::arg("default_max_step"),
           "Read task i's settings from `block` (state, gain, weight, max_step or NaN, roll, "
           "target) at every run.")
      .def("set_q_limit",
           [](StepHandle& h, double limit2) {
             std::lock_guard<std::mutex> lock(h.busy);
             h.q_limit2 = limit2;
           },
           nb::arg("limit_squared"),
           "The largest |q|^2 run steps from; run hands a longer, non-finite or "
           "wrong-length q back (fallback FALLBACK_Q) before anything is read.")
      .def("run",
           [](StepHandle& h, VectorX q, VectorX dq_prev, const IntVec& working,
              const IntVec& lengths, double mu, bool check, double ratio, double min_step,
              int tries, bool hold) {
             if (q.size() != h.kin.model.nq || !(q.squaredNorm() <= h.q_limit2)) {
               StepOutput out;  // Python's checks say what is wrong with q
               out.fallback = FALLBACK_Q;
               return step_tuple(out);
             }
             const StepInput in = step_input(h, std::move(q), std::move(dq_prev), working,
                                             lengths, mu, check, ratio, min_step, tries, hold);
             StepOutput out;
             run_step(h, in, out);
             return step_tuple(out);
           },
           "One fused step: (fallback, rows code, rows task, reals, ints, gave-up level, "
           "checked, held tasks, task starts); see step_tuple and "
           "hqp/executors/native/step.py.");

  // The holding of met tasks inside the fused step (hqp_native/holding.hpp).
  step_class
      .def("set_holding",
           [](StepHandle& h, const Eigen::MatrixXd& W, int profile, double threshold,
              double max_damping, const std::vector<double>& tolerances, int pin_rounds,
              int bound_rounds, int iterations) {
             const Index n = h.kin.model.nv;
             if (!(W.size() == 0 || (W.rows() == n && W.cols() == n)))
               throw std::invalid_argument("metric (nv, nv) or empty");
             if (tolerances.size() != 8 || pin_rounds < 0 || bound_rounds < 0 || iterations < 0)
               throw std::invalid_argument(
                   "8 tolerances, pin_rounds, bound_rounds and iterations >= 0");
             HoldSpec spec;
             spec.W = W;
             spec.no_filter = {profile, threshold, max_damping};
             const auto& T = tolerances;
             spec.tie_break = T[0];
             spec.tolerance = T[1];
             spec.row_band = T[2];
             spec.feasibility = T[3];
             spec.row_tolerance = T[4];
             spec.kkt = T[5];
             spec.active = T[6];
             spec.dual = T[7];
             spec.pin_rounds = pin_rounds;
             spec.bound_rounds = bound_rounds;
             spec.iterations = iterations;
             std::lock_guard<std::mutex> lock(h.busy);
             h.step.set_holding(std::move(spec));
           },
           "The holding's constants (TIE_BREAK, HOLD_TOLERANCE, HOLD_ROW_BAND, "
           "FEASIBILITY_TOLERANCE, HOLD_ROW_TOLERANCE, HOLD_KKT_TOLERANCE, "
           "ACTIVE_BOUND_TOLERANCE, EXACT_DUAL_TOLERANCE), PIN_ROUNDS, BOUND_ROUNDS and "
           "hold_iterations.")
      .def("last_hold",
           [](StepHandle& h) {
             std::lock_guard<std::mutex> lock(h.busy);
             const HoldOutput& o = h.step.last_hold();
             return nb::make_tuple(o.code, Vec(o.total), VectorX(o.q_held), o.errors,
                                   o.iterations, o.stopped_by_iterations);
           },
           "The last run's holding: (code 0 none / 1 held / 2 the Python holding must take "
           "the step, total dq, q ⊕ dq, the held tasks' errors, iterations, stopped by "
           "hold_iterations).");
  nb::class_<StepBatch>(m, "StepBatch",
                        "Many independent steps: submit each, then wait for each in order "
                        "(hqp/batch.py); up to `workers` threads of the process's pool run them "
                        "with the GIL released.")
      .def(nb::init<int>(), nb::arg("workers"))
      .def("submit", &StepBatch::submit, nb::arg("step"), nb::arg("args"),
           "Lock the step, read its settings and queue Step.run(*args); its index.")
      .def("wait", &StepBatch::wait, nb::arg("index"),
           "Step.run's tuple of the step at `index`, once run (the caller runs queued steps "
           "while it waits).")
      .def("stop",
           [](StepBatch& batch) {
             nb::gil_scoped_release release;
             batch.stop();
           },
           "Close the batch once the pool's workers end its running steps; queued steps "
           "not waited for are not run.");
  m.attr("FALLBACK_Q") = FALLBACK_Q;
  m.attr("COAL_VERSION") = HQP_COAL_VERSION;
  nb::class_<CollisionHandle>(m, "SelfCollision")
      .def("__init__",
           [](CollisionHandle* self, const ModelHandle& model, const std::string& library,
              const std::vector<ShapeTuple>& shapes, const std::vector<int>& parents,
              const std::vector<double>& placements, const std::vector<double>& centres,
              const std::vector<double>& radii, const std::vector<int>& first,
              const std::vector<int>& second, double gjk_tolerance, double bound_slack) {
             new (self) CollisionHandle(model, library,
                                        collision_spec(shapes, parents, placements, centres,
                                                       radii, first, second, gjk_tolerance,
                                                       bound_slack));
           })
      .def("evaluate",
           [](CollisionHandle& h, In1 q, double activation) {
             const auto& model = h.kin.model;
             if (q.shape(0) != static_cast<size_t>(model.nq))
               throw std::invalid_argument("q must have nq entries");
             Eigen::Map<const VectorX> qm(q.data(), model.nq);
             Eigen::VectorXi active;
             VectorX distance;
             RowMatrix p1, p2, n, J;
             int computed = 0;
             {
               nb::gil_scoped_release release;
               std::lock_guard<std::mutex> lock(h.busy);
               pinocchio::computeJointJacobians(model, h.kin.data, qm);
               for (int j = 0; j < model.njoints; ++j) {
                 const SE3& T = h.kin.data.oMi[static_cast<size_t>(j)];
                 double* pose = h.poses.data() + 12 * static_cast<size_t>(j);
                 for (int a = 0; a < 3; ++a) {
                   for (int b = 0; b < 3; ++b) pose[3 * a + b] = T.rotation()(a, b);
                   pose[9 + a] = T.translation()[a];
                 }
               }
               const SelfCollisionRows& rows =
                   h.evaluator->evaluate(h.poses.data(), h.kin.data.J.data(), activation);
               active = Eigen::Map<const Eigen::VectorXi>(
                   rows.active.data(), static_cast<Eigen::Index>(rows.active.size()));
               distance = rows.distance;
               p1 = rows.point1;
               p2 = rows.point2;
               n = rows.normal;
               J = rows.jacobian;
               computed = rows.computed;
             }
             return nb::make_tuple(owned(std::move(active)), owned(std::move(distance)),
                                   owned(std::move(p1)), owned(std::move(p2)),
                                   owned(std::move(n)), owned(std::move(J)), computed);
           },
           nb::arg("q"), nb::arg("activation"));
}
