// The whole hqp step in one call: kinematics and the built-in tasks' rows at
// q, their weighting, the joint step bounds, the cascade, the linearity check
// (rows at q ⊕ δq, the levels below a disagreeing task halved until that
// cannot help, or at rest once halving stops helping), the detection
// of the tasks the step holds, their holding (holding.hpp), and q ⊕ δq.
//
// The Python pipeline it replaces is hqp/schemes/base.py (Scheme.step,
// _linearity_checked, _disagreeing_level), hqp/assemble.py, hqp/limits.py
// (StepBounds) and hqp/holding.py; hqp/executors/native/step.py
// decides when this step applies and builds the result from its numbers.
//
// A self_collision task has a row per pair within its activation distance,
// so the rows' layout (each task's first row, the level offsets, the rows'
// bounds) is the one at q of each step (StepOutput::task_start), and the
// holding reads it again at each candidate.
//
// With W = "inertia" (StepSpec::inertia) the metric is M(q) at the step's q:
// its Cholesky factor gives S = L⁻ᵀ (hqp.filtering.metric_root_inverse) for
// the cascade, the linearity check's re-solves and the holding, whose every
// projection keeps the step's W and S (hqp.holding: the problem's metric, at q).
#pragma once

#include <cmath>
#include <cstdint>
#include <limits>
#include <memory>
#include <vector>

#include <Eigen/Cholesky>

#include "hqp_native/cascade.hpp"
#include "hqp_native/holding.hpp"
#include "hqp_native/kernels.hpp"
#include "hqp_native/task_rows.hpp"

namespace hqp_native {

/// The one place the fused step calls the cascade (its top-level entry), into `out` on
/// the step's own arrays.
inline void run_cascade(const Problem& P, const Tolerances& tol, HqpWorkspace& ws,
                        Solution& out) {
  solve_hqp(P, tol, ws, out);
}

/// hqp.StepBounds as numbers (per tangent coordinate; q_index −1: no position bound).
struct BoundsSpec {
  std::vector<std::int64_t> q_index;
  Vec q_min, q_max, step_max, accel_max, brake_decel;
  double gain = 1.0;
  bool accel = false;  ///< an acceleration bound exists (a_max given)
};

/// What a fused step is asked for, beyond the tasks: fixed while the scheme's
/// layout and step limits are.
struct StepSpec {
  std::vector<Index> offsets;        ///< level row ranges (k + 1) at construction
  std::vector<LevelFilter> filters;  ///< per level
  std::vector<int> task_start;       ///< first row of each task (tasks + 1) at construction
  std::vector<int> task_level;       ///< level of each task
  Mat S;                             ///< metric factor (n, n), or 0×0 for the identity
  BoundsSpec bounds;
  Tolerances tol;
  double linearity_floor = 0.0;   ///< hqp.schemes.base.LINEARITY_FLOOR
  double linearity_share = 0.0;   ///< hqp.schemes.base.LINEARITY_SHARE
  double hold_met = 0.0;          ///< hqp.executors.constants.HOLD_MET_TOLERANCE
  double hold_min_step = 0.0;     ///< hqp.holding.HOLD_MIN_STEP
  bool inertia = false;  ///< W = M(q) at each step (S then empty: the step's own)
};

/// The per-step settings a user may change between steps.
struct StepSettings {
  double mu = 0.0;              ///< null damping
  bool check = false;           ///< the linearity check is on
  double ratio = 1.0;           ///< its ρ
  double min_step = 0.0;        ///< max |δq_i| at or below which it is skipped [rad]
  int tries = 0;                ///< its re-solves at most
  bool hold = false;            ///< detect the held tasks
};

/// Why the fused step handed the step back to the Python pipeline (0: it did not).
enum StepFallback : int {
  FALLBACK_NONE = 0,
  FALLBACK_ROWS = 1,       ///< the rows at q failed (non-finite q, gaze target at the eye)
  FALLBACK_CASCADE = 2,    ///< the cascade reported an error (Python raises it)
  FALLBACK_CAPPED = 3,     ///< a level hit the active set's cap (the QP back-ends solve it)
  FALLBACK_CANDIDATE = 4,  ///< the rows at q ⊕ δq failed (Python raises what it raises)
  FALLBACK_METRIC = 5,     ///< M(q) is not positive definite (Python raises it)
};

/// Everything a fused step computed.
struct StepOutput {
  int fallback = FALLBACK_NONE;
  int rows_code = 0, rows_task = -1;  ///< the failed evaluation's RowsStatus
  Vec e;            ///< errors at q (m,)
  RowMatrix J;      ///< weighted Jacobian at q (m, n)
  Vec dx0;          ///< δX as weighed (m,)
  Vec dx;           ///< δX solved: dx0 with the linearity scales (m,)
  Vec lb, ub;       ///< the joint step bounds (n,)
  Solution sol;     ///< the final cascade
  std::vector<double> scales;  ///< per level (k): the linearity check's factors
  int gave_up = -1;            ///< level at which the check gave up, or −1
  bool checked = false;        ///< the linearity check ran
  std::vector<int> held;       ///< tasks the step holds (with settings.hold)
  Vec q_next;                  ///< q ⊕ δq (nq,)
  std::vector<int> task_start; ///< first row of each task at q (tasks + 1): the layout
};

/// ‖v‖ for the check's comparisons (math.hypot in Python: scaled, no overflow).
inline double scaled_norm(const Eigen::Ref<const Vec>& v) {
  const double big = v.size() ? v.cwiseAbs().maxCoeff() : 0.0;
  if (big == 0.0 || !std::isfinite(big)) return big;
  return big * (v / big).norm();
}

/// A task the linearity check found disagreeing (Scheme._disagreeing_level's tuple).
struct Disagreement {
  int level = -1;  ///< its level, or −1: every checked task agrees
  int task = -1;   ///< its index in the task list
  double shortfall = 0.0;  ///< (1 − ρ) predicted − achieved decrease (inf: non-finite error)
};

/// hqp.schemes.base._halving_fell_short: one halving of the levels below the
/// failing level removed less than half its task's shortfall (under a
/// quadratic model the levels below at rest would not remove it either; joint
/// bounds break the model, so the check then tries them at rest).
inline bool halving_fell_short(const Disagreement& last, const Disagreement& found) {
  if (last.level < 0 || last.level != found.level || last.task != found.task) return false;
  return std::isfinite(last.shortfall) && std::isfinite(found.shortfall) &&
         2.0 * found.shortfall > last.shortfall;
}

/// The fused step on one kinematics workspace and one task list.
class FusedStep {
 public:
  FusedStep(Kinematics& kin, TaskRows& rows, StepSpec spec)
      : kin_(kin), rows_(rows), spec_(std::move(spec)), S_(spec_.S),
        holding_(kin_, rows_, spec_.task_level, S_, spec_.tol) {
    layout(spec_.task_start);
    if (spec_.inertia) mass_data_ = std::make_unique<PinData>(kin_.model);
  }

  TaskRows& rows() { return rows_; }
  const StepSpec& spec() const { return spec_; }

  /// The holding's constants; until set, held steps are held by the Python holding.
  void set_holding(HoldSpec spec) {
    hold_spec_ = std::move(spec);
    hold_spec_.ready = true;
  }
  /// What the holding did in the last run (code NONE: it did not run).
  const HoldOutput& last_hold() const { return hold_; }

  /// One step at q (nq, finite and valid: checked by the caller), from the
  /// previous step dq_prev (n, or empty: none) and the warm start `guess`.
  void run(const Eigen::Ref<const VectorX>& q, const Vec& dq_prev,
           const std::vector<Sides>& guess, const StepSettings& set, StepOutput& out) {
    const PinModel& model = kin_.model;
    const Index k = static_cast<Index>(spec_.filters.size());
    out = StepOutput{};
    hold_ = HoldOutput{};
    if (spec_.inertia && !metric(q)) {
      out.fallback = FALLBACK_METRIC;
      return;
    }
    RowsStatus status = rows_.evaluate_resized(q, out.e, out.J, &out.dx0);
    if (status.code != RowsStatus::Ok) {
      out.fallback = FALLBACK_ROWS;
      out.rows_code = status.code;
      out.rows_task = status.task;
      return;
    }
    // a self_collision task's rows are the pairs within activation at q: the layout is q's
    out.task_start = rows_.starts();
    if (rows_.variable()) layout(out.task_start);
    const Index m = rows_.rows();
    bounds(q, dq_prev, out.lb, out.ub);
    Problem& P = problem_;  // assigned in place: the arrays of the last step's are kept
    P.J = out.J;
    P.dx = out.dx0;
    P.offsets = offsets_;
    P.row_lower = row_lower_;
    P.row_upper = row_upper_;
    P.filters = spec_.filters;
    P.lb = out.lb;
    P.ub = out.ub;
    P.S = S_;
    P.z.resize(0);
    P.mu = set.mu;
    P.guess = guess;
    out.dx = out.dx0;
    out.scales.assign(static_cast<size_t>(k), 1.0);
    // with the check on, the cascade is kept for its re-solves (resolve)
    const bool check = set.check && m > 0;
    if (!solve(P, out, check ? &out.scales : nullptr)) return;
    if (check && out.sol.dq.cwiseAbs().maxCoeff() > set.min_step) {
      out.checked = true;
      VectorX q1(model.nq);
      Disagreement last;    // the previous attempt's
      bool probed = false;  // the levels below were tried at rest
      bool rested = false;  // ... and every task agreed there (rest_*: that step)
      for (int attempt = 0; attempt <= set.tries; ++attempt) {
        pinocchio::integrate(model, q, out.sol.dq, q1);
        Disagreement found;
        if (!disagreeing_level(q1, out, set.ratio, found)) return;
        const int level = found.level;
        if (level < 0) break;
        if (rested) {
          // One halving after an agreeing rest did not agree either: the rest
          // is taken, with its evaluation at its candidate (the holding's first).
          out.sol = std::move(rest_sol_);
          out.scales = rest_scales_;
          scaled_dx(out.scales, out.task_start, out.dx0, out.dx);
          e1_.swap(rest_e1_);
          J1_.swap(rest_J1_);
          break;
        }
        if (attempt == set.tries) {
          out.gave_up = level;
          break;
        }
        if (!probed && level + 1 < k && halving_fell_short(last, found)) {
          // Would any halving below help? The levels below at rest say (one
          // solve; not counted as a try).
          probed = true;
          std::vector<double> rest(out.scales);
          for (Index i = level + 1; i < k; ++i) rest[static_cast<size_t>(i)] = 0.0;
          scaled_dx(rest, out.task_start, out.dx0, out.dx);
          P.dx = out.dx;
          P.guess = out.sol.working;  // as the pipeline: from the last solve's working sets
          if (!resolve(P, rest, out)) return;
          pinocchio::integrate(model, q, out.sol.dq, q1);
          Disagreement still;
          if (!disagreeing_level(q1, out, set.ratio, still)) return;
          if (still.level >= 0 && still.level <= level) {
            out.scales = rest;
            out.gave_up = still.level;
            break;
          }
          if (still.level < 0) {
            rested = true;
            rest_sol_ = out.sol;
            rest_scales_ = rest;
            rest_e1_ = e1_;
            rest_J1_ = J1_;
          }
        }
        last = found;
        const Index first = level + 1 < k ? level + 1 : level;
        for (Index i = first; i < k; ++i) out.scales[static_cast<size_t>(i)] *= 0.5;
        scaled_dx(out.scales, out.task_start, out.dx0, out.dx);
        P.dx = out.dx;
        // From the last solve's working sets, as the pipeline (Scheme._linearity_checked):
        // the levels down to the failing one are the same problems, their sets optimal.
        P.guess = out.sol.working;
        if (!resolve(P, out.scales, out)) return;
      }
    }
    if (set.hold) held_tasks(out);
    if (set.hold && hold_spec_.ready && !out.held.empty()) {
      if (spec_.inertia) hold_spec_.W = M_;  // the projections' metric: the step's, at q
      // the linearity check's last evaluation is at q ⊕ δq: the holding's first (not
      // with self_collision rows, which the check leaves out)
      const bool at = out.checked && !rows_.variable();
      holding_.run(hold_spec_, q, out.sol.dq, out.J, out.task_start, out.held, out.lb, out.ub,
                   set.mu, hold_, at ? &e1_ : nullptr, at ? &J1_ : nullptr);
    }
    out.q_next.resize(model.nq);
    pinocchio::integrate(model, q, out.sol.dq, out.q_next);
  }

 private:
  // W = M(q) into M_ and its factor S = L⁻ᵀ (M = L Lᵀ) into S_; false when M(q) is not
  // positive definite (Cholesky fails, as numpy.linalg.cholesky does in the pipeline).
  bool metric(const Eigen::Ref<const VectorX>& q) {
    mass_matrix(kin_.model, *mass_data_, q, M_);
    llt_.compute(M_);
    if (llt_.info() != Eigen::Success) return false;
    S_.setIdentity(M_.rows(), M_.cols());
    llt_.matrixL().solveInPlace(S_);
    S_.transposeInPlace();
    return S_.allFinite();
  }

  // dx = dx0 with each level's factor (k) on its equality tasks' rows (task layout
  // `start`): an inequality task's δX is its bound, kept (Scheme._linearity_checked).
  void scaled_dx(const std::vector<double>& factors, const std::vector<int>& start,
                 const Vec& dx0, Vec& dx) const {
    dx = dx0;
    for (int t = 0; t < rows_.size(); ++t) {
      if (is_inequality(rows_.task(t).kind)) continue;
      const Index a = start[static_cast<size_t>(t)], b = start[static_cast<size_t>(t) + 1];
      const int level = spec_.task_level[static_cast<size_t>(t)];
      dx.segment(a, b - a) = dx0.segment(a, b - a) * factors[static_cast<size_t>(level)];
    }
  }

  // The cascade on P into out.sol; false (and out.fallback set) when the
  // Python pipeline must take the step over. With `scales` (the levels' δX
  // factors of P), the cascade before each level is kept for resolve().
  bool solve(const Problem& P, StepOutput& out, const std::vector<double>* scales) {
    if (scales != nullptr) {
      kept_.solve(P, spec_.tol, out.sol);
      kept_scales_ = *scales;
    } else {
      run_cascade(P, spec_.tol, cascade_, out.sol);
    }
    return accepted(out);
  }

  // P solved again after a change of its δX factors to `scales` (the linearity
  // check's re-solves, as Scheme._linearity_checked's): from the first level
  // whose factor changed since the last solve, the levels above keep their
  // numbers (ResumableHqp). The Python pipeline re-solves from the same level
  // (hqp.executors.native.run.KeptHqp), so the two agree to rounding.
  bool resolve(const Problem& P, const std::vector<double>& scales, StepOutput& out) {
    Index from = 0;
    while (from < static_cast<Index>(scales.size()) &&
           scales[static_cast<size_t>(from)] == kept_scales_[static_cast<size_t>(from)])
      ++from;
    kept_.resolve(P, spec_.tol, from, out.sol);
    kept_scales_ = scales;
    return accepted(out);
  }

  bool accepted(StepOutput& out) {
    if (out.sol.error) {
      out.fallback = FALLBACK_CASCADE;
      return false;
    }
    for (int s : out.sol.status)
      if (s == ITERATION_LIMIT) {
        out.fallback = FALLBACK_CAPPED;
        return false;
      }
    return true;
  }

  // The level offsets and the rows' bounds on J δq − δX of the task layout
  // `start`: 0 for the equalities, [0, +inf) for the inequality tasks' rows
  // (hqp.assemble; √weight leaves 0 and inf as they are).
  void layout(const std::vector<int>& start) {
    const size_t k = spec_.filters.size();
    offsets_.assign(k + 1, 0);
    for (int t = 0; t < rows_.size(); ++t)
      offsets_[static_cast<size_t>(spec_.task_level[static_cast<size_t>(t)]) + 1] =
          start[static_cast<size_t>(t) + 1];
    for (size_t i = 0; i < k; ++i) offsets_[i + 1] = std::max(offsets_[i + 1], offsets_[i]);
    const Index m = start.back();
    row_lower_ = Vec::Zero(m);
    row_upper_ = Vec::Zero(m);
    for (int t = 0; t < rows_.size(); ++t)
      if (is_inequality(rows_.task(t).kind)) {
        const Index a = start[static_cast<size_t>(t)], b = start[static_cast<size_t>(t) + 1];
        row_upper_.segment(a, b - a).setConstant(std::numeric_limits<double>::infinity());
      }
  }

  void bounds(const Eigen::Ref<const VectorX>& q, const Vec& dq_prev, Vec& lb, Vec& ub) const {
    const BoundsSpec& b = spec_.bounds;
    const std::int64_t n = static_cast<std::int64_t>(b.q_index.size());
    lb.resize(n);
    ub.resize(n);
    const bool use_prev = b.accel && dq_prev.size() == n;
    const Vec& prev = use_prev ? dq_prev : b.step_max;
    auto v = [n](const Vec& x) { return View1<const double>{x.data(), 1, n}; };
    step_bounds(View1<const double>{q.data(), 1, q.size()},
                View1<const std::int64_t>{b.q_index.data(), 1, n}, v(b.q_min), v(b.q_max),
                b.gain, v(b.step_max), v(prev), v(b.accel_max), use_prev, v(b.brake_decel),
                lb.data(), ub.data());
  }

  // Scheme._disagreeing_level: the first task of the highest level whose
  // achieved error decrease at q1 = q ⊕ δq is below (1 − ρ) of the predicted
  // one, with its shortfall (inf: non-finite error), or level −1 in `found`;
  // false when the rows at q1 fail.
  bool disagreeing_level(const VectorX& q1, StepOutput& out, double ratio, Disagreement& found) {
    // self_collision's pairs are not evaluated at q1: the check skips inequality tasks
    const RowsStatus status = rows_.evaluate_resized(q1, e1_, J1_, nullptr, false);
    if (status.code != RowsStatus::Ok) {
      out.fallback = FALLBACK_CANDIDATE;
      out.rows_code = status.code;
      out.rows_task = status.task;
      return false;
    }
    predicted_.noalias() = out.J * out.sol.dq;
    found = Disagreement{};
    const int tasks = rows_.size();
    const std::vector<int>& start1 = rows_.starts();  // the rows at q1
    for (int t = 0; t < tasks; ++t) {
      const Index a = out.task_start[static_cast<size_t>(t)],
                  b = out.task_start[static_cast<size_t>(t) + 1];
      const double w = rows_.task(t).weight;
      const double scale = w == 1.0 ? 1.0 : 1.0 / std::sqrt(w);
      const Index a1 = start1[static_cast<size_t>(t)];
      if (start1[static_cast<size_t>(t) + 1] - a1 != b - a) continue;  // self_collision at q1
      const auto e1 = e1_.segment(a1, b - a);
      if (!e1.allFinite()) {
        found = {spec_.task_level[static_cast<size_t>(t)], t,
                 std::numeric_limits<double>::infinity()};
        return true;
      }
      if (is_inequality(rows_.task(t).kind)) continue;  // its bound's rows keep it
      const auto e0 = out.e.segment(a, b - a);
      const double before = scaled_norm(e0);
      const double predicted_decrease =
          before - scaled_norm(e0 + predicted_.segment(a, b - a) * scale);
      if (predicted_decrease <= spec_.linearity_floor + spec_.linearity_share * before) continue;
      const double achieved_decrease = before - scaled_norm(e1);
      if (achieved_decrease < (1.0 - ratio) * predicted_decrease) {
        found = {spec_.task_level[static_cast<size_t>(t)], t,
                 (1.0 - ratio) * predicted_decrease - achieved_decrease};
        return true;
      }
    }
    return true;
  }

  // hqp.holding.held_tasks on the final step, with Scheme._hold_step's gate
  // on ‖δq‖: an equality task within hold_met of its target before and
  // (predicted) after the step, an inequality task within hold_met of its
  // bounds (e ≥ 0 here) before and after.
  void held_tasks(StepOutput& out) {
    const Vec& dq = out.sol.dq;
    if (!dq.allFinite() || dq.squaredNorm() <= spec_.hold_min_step * spec_.hold_min_step) return;
    predicted_.noalias() = out.J * dq;
    const int tasks = rows_.size();
    for (int t = 0; t < tasks; ++t) {
      const Index a = out.task_start[static_cast<size_t>(t)],
                  b = out.task_start[static_cast<size_t>(t) + 1];
      const bool inequality = is_inequality(rows_.task(t).kind);
      if (b == a) {
        if (inequality) out.held.push_back(t);
        continue;
      }
      const double w = rows_.task(t).weight;
      const double s = w == 1.0 ? 1.0 : 1.0 / std::sqrt(w);
      const auto e0 = out.e.segment(a, b - a);
      const Vec e1 = e0 + predicted_.segment(a, b - a) * s;
      if (inequality) {
        if (-e0.minCoeff() <= spec_.hold_met && -e1.minCoeff() <= spec_.hold_met)
          out.held.push_back(t);
        continue;
      }
      if (e0.cwiseAbs().maxCoeff() > spec_.hold_met) continue;
      if (e1.cwiseAbs().maxCoeff() <= spec_.hold_met) out.held.push_back(t);
    }
  }

  Kinematics& kin_;
  TaskRows& rows_;
  StepSpec spec_;
  Mat S_;  // the metric factor of this step (spec_.S, or M(q)'s with spec_.inertia)
  Mat M_;  // with spec_.inertia: M(q) of this step
  Eigen::LLT<Mat> llt_;
  std::unique_ptr<PinData> mass_data_;  // with spec_.inertia: CRBA's workspace
  std::vector<Index> offsets_;  // level row ranges (k + 1) of the last step's layout
  Vec row_lower_, row_upper_;
  Vec e1_, predicted_;
  RowMatrix J1_;
  // The linearity check's agreeing step with the levels below at rest: its
  // solution, scales and rows at its candidate.
  Solution rest_sol_;
  std::vector<double> rest_scales_;
  ResumableHqp kept_;                ///< the step's cascade, kept for its re-solves
  std::vector<double> kept_scales_;  ///< the δX factors of its last solve
  Vec rest_e1_;
  RowMatrix rest_J1_;
  HoldSpec hold_spec_;
  HoldOutput hold_;
  Holding holding_;
  HqpWorkspace cascade_;  // the cascade's arrays, this step's alone (one thread at a time)
  Problem problem_;       // the cascade's problem of the last run
};

}  // namespace hqp_native
