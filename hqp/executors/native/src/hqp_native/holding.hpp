// The holding of met tasks inside the fused step: hqp/holding.py's Newton
// projection (`hold`, `_projection`, `_solve`, `_direct`, `_least_norm`,
// `_pinned`, `_refined`, `_optimal`), line for line, on the fused step's rows and cascade. Its
// module docstring is the algorithm; every tolerance is handed over from
// hqp/executors/constants.py (HoldSpec). One difference, in work only: at a
// candidate a self_collision task gets rows only for the pairs the projection
// can read (within twice its row band of their bound), where Python evaluates
// every pair within activation; the rows read, and so every number, are the same.
#pragma once

#include <algorithm>
#include <cmath>
#include <limits>
#include <map>
#include <utility>
#include <vector>

#include <Eigen/QR>
#include <Eigen/SVD>

#include "hqp_native/cascade.hpp"
#include "hqp_native/task_rows.hpp"

namespace hqp_native {

/// The holding's constants (hqp/executors/constants.py, hqp/holding.py) and the metric.
struct HoldSpec {
  bool ready = false;        ///< set_holding was called: the step may hold natively
  Mat W;                     ///< the metric W (n, n), or 0×0 for the identity
  LevelFilter no_filter;     ///< hqp.filtering.NO_FILTER
  double tie_break = 0.0;    ///< TIE_BREAK: the projections' damping at most
  double tolerance = 0.0;    ///< HOLD_TOLERANCE
  double row_band = 0.0;     ///< HOLD_ROW_BAND
  double feasibility = 0.0;  ///< FEASIBILITY_TOLERANCE
  double row_tolerance = 0.0;  ///< HOLD_ROW_TOLERANCE
  double kkt = 0.0;          ///< HOLD_KKT_TOLERANCE
  double active = 0.0;       ///< ACTIVE_BOUND_TOLERANCE
  double dual = 0.0;         ///< EXACT_DUAL_TOLERANCE
  int pin_rounds = 0;        ///< hqp.holding.PIN_ROUNDS
  int bound_rounds = 0;      ///< hqp.holding.BOUND_ROUNDS
  int iterations = 0;        ///< the scheme's hold_iterations
};

/// What the holding did (hqp.holding.HoldReport's numbers).
struct HoldOutput {
  enum Code : int {
    NONE = 0,      ///< nothing held, or not asked
    HELD = 1,      ///< the projection ran: total, errors, iterations, stopped
    HAND_BACK = 2  ///< a solve or an evaluation the Python holding handles (it raises or
                   ///< falls back to the QP back-ends): Python holds this step
  };
  int code = NONE;
  Vec total;                   ///< the displacement from q (n,)
  VectorX q_held;              ///< q ⊕ total (nq,)
  std::vector<double> errors;  ///< per held task, in the order of the held list
  int iterations = 0;          ///< projections applied
  bool stopped_by_iterations = false;  ///< hold_iterations used up with a task still off
};

/// The projection of one iteration (a StepProblem of hqp.holding._projection).
struct Projection {
  Mat J;
  Vec dx;
  std::vector<Index> offsets{0};
  std::vector<int> tags;       ///< per level: 2 × source level + 1 for its inequalities
  Vec row_lower, row_upper;    ///< empty: every row an equality
  Vec lb, ub;
  Index levels() const { return static_cast<Index>(tags.size()); }
  bool inequality(Index i) const { return tags[static_cast<size_t>(i)] % 2 == 1; }
};

/// The Newton projection of the held tasks of one fused step.
class Holding {
 public:
  Holding(Kinematics& kin, TaskRows& rows, const std::vector<int>& task_level, const Mat& S,
          const Tolerances& tol)
      : kin_(kin), rows_(rows), task_level_(task_level), S_(S), tol_(tol) {}

  /// hqp.holding.hold for the step dq from q (held: the held tasks, in task order; J0
  /// the weighted rows at q, laid out by task_start (tasks + 1: a self_collision
  /// task's rows at each candidate are its pairs within activation there, as
  /// hqp.holding._projection reads task.dim); lb, ub the step bounds; mu the scheme's null damping;
  /// e_at, J_at: the rows already evaluated at q ⊕ dq — the linearity check's last
  /// evaluation, hold's `at_candidate` — or null).
  void run(const HoldSpec& spec, const Eigen::Ref<const VectorX>& q, const Vec& dq,
           const RowMatrix& J0, const std::vector<int>& task_start, const std::vector<int>& held,
           const Vec& lb, const Vec& ub, double mu, HoldOutput& out,
           const VectorX* e_at = nullptr, const RowMatrix* J_at = nullptr) {
    const PinModel& model = kin_.model;
    const Index n = model.nv;
    spec_ = &spec;
    start0_ = &task_start;
    mu_ = std::min(mu, spec.tie_break);
    warms_.clear();
    out = HoldOutput{};
    held_.assign(static_cast<size_t>(rows_.size()), false);
    int last_level = 0;
    for (int t : held) {
      held_[static_cast<size_t>(t)] = true;
      last_level = std::max(last_level, task_level_[static_cast<size_t>(t)]);
    }
    errors_.assign(static_cast<size_t>(rows_.size()), 0.0);
    Vec total = dq;
    VectorX qc(model.nq), q1(model.nq);
    pinocchio::integrate(model, q, total, qc);
    int corrections = 0;
    bool stopped = false;
    Projection proj;
    Vec c;
    bool fresh = e_at != nullptr && J_at != nullptr;  // the rows at qc are given
    while (true) {
      // A self_collision task's rows at the candidate: its pairs within `cover`
      // of their bound, twice the band the projection reads (the held tasks'
      // errors without the pairs first; a pair's violation is inside any
      // cover, and when it widens the band, the rows are evaluated again).
      double cover = std::numeric_limits<double>::infinity();
      if (fresh) {
        e_ = *e_at;
        J_ = *J_at;
        fresh = false;
      } else {
        if (rows_.variable()) {
          if (rows_.evaluate_resized(qc, e_, J_, nullptr, false).code != RowsStatus::Ok) {
            out.code = HoldOutput::HAND_BACK;
            return;
          }
          cover = 2.0 * spec.row_band * std::max(held_worst(), spec.tolerance);
        }
        if (rows_.evaluate_resized(qc, e_, J_, nullptr, true, cover).code != RowsStatus::Ok) {
          out.code = HoldOutput::HAND_BACK;
          return;
        }
      }
      double worst = projection(J0, last_level, lb - total, ub - total, proj);
      while (2.0 * spec.row_band * std::max(worst, spec.tolerance) > cover) {
        cover = 2.0 * spec.row_band * std::max(worst, spec.tolerance);
        if (rows_.evaluate_resized(qc, e_, J_, nullptr, true, cover).code != RowsStatus::Ok) {
          out.code = HoldOutput::HAND_BACK;
          return;
        }
        worst = projection(J0, last_level, lb - total, ub - total, proj);
      }
      if (worst <= spec.tolerance) break;
      if (corrections >= spec.iterations) {
        stopped = true;
        break;
      }
      int status = solve(proj, c);
      if (status < 0) {
        out.code = HoldOutput::HAND_BACK;
        return;
      }
      if (!c.allFinite()) break;
      pinocchio::integrate(model, qc, c, q1);
      Vec step(n);
      pinocchio::difference(model, q, q1, step);
      total = step.cwiseMax(lb).cwiseMin(ub);
      pinocchio::integrate(model, q, total, qc);
      ++corrections;
    }
    out.code = HoldOutput::HELD;
    out.total = total;
    out.q_held = qc;
    out.iterations = corrections;
    bool off = false;
    for (int t : held) {
      const double e = errors_[static_cast<size_t>(t)];
      out.errors.push_back(e);
      if (e > spec.tolerance) off = true;
    }
    out.stopped_by_iterations = stopped && off;
  }

 private:
  struct Block {
    int task;
    bool kept;  ///< a task not held: J c = 0 with the Jacobian at q
    std::vector<Index> rows;  ///< an inequality task's rows near their bounds
  };

  // _projection: the problem at the rows e_, J_ (unweighted, at the candidate), and
  // each held task's error into errors_; returns the largest held error.
  double projection(const RowMatrix& J0, int last_level, const Vec& lb, const Vec& ub,
                    Projection& proj) {
    const HoldSpec& spec = *spec_;
    const Index n = kin_.model.nv;
    const int tasks = rows_.size();
    const std::vector<int>& start1 = rows_.starts();  // the rows e_, J_ at the candidate
    std::vector<std::vector<Block>> equalities(static_cast<size_t>(last_level) + 1),
        inequalities(static_cast<size_t>(last_level) + 1);
    double worst = 0.0;
    for (int t = 0; t < tasks; ++t) {
      const int level = task_level_[static_cast<size_t>(t)];
      if (level > last_level) break;
      const Index a = start1[static_cast<size_t>(t)], b = start1[static_cast<size_t>(t) + 1];
      const bool inequality = is_inequality(rows_.task(t).kind);
      const bool held = held_[static_cast<size_t>(t)];
      if (held || inequality) {
        const auto e = e_.segment(a, b - a);
        if (inequality) {
          if (held) {
            errors_[static_cast<size_t>(t)] = b > a ? std::max((-e).maxCoeff(), 0.0) : 0.0;
            worst = std::max(worst, errors_[static_cast<size_t>(t)]);
          }
          if (b > a) inequalities[static_cast<size_t>(level)].push_back({t, false, {}});
        } else {
          errors_[static_cast<size_t>(t)] = e.norm();
          worst = std::max(worst, errors_[static_cast<size_t>(t)]);
          equalities[static_cast<size_t>(level)].push_back({t, false, {}});
        }
      } else {
        equalities[static_cast<size_t>(level)].push_back({t, true, {}});
      }
    }
    // Rows far inside their bounds stay out of the QP (the next iterate's check sees them).
    const double band = spec.row_band * std::max(worst, spec.tolerance);
    for (auto& group : inequalities) {
      std::vector<Block> near;
      for (Block& blk : group) {
        const Index a = start1[static_cast<size_t>(blk.task)],
                    b = start1[static_cast<size_t>(blk.task) + 1];
        const double s = scale(blk.task);
        std::vector<Index> keep;
        for (Index r = a; r < b; ++r)
          if ((e_[r] * s) / s < band) keep.push_back(r);
        if (keep.empty()) continue;
        blk.rows = std::move(keep);
        near.push_back(std::move(blk));
      }
      group = std::move(near);
    }
    Index rows = 0;
    for (int level = 0; level <= last_level; ++level) {
      for (const Block& blk : equalities[static_cast<size_t>(level)])
        rows += start1[static_cast<size_t>(blk.task) + 1] - start1[static_cast<size_t>(blk.task)];
      for (const Block& blk : inequalities[static_cast<size_t>(level)])
        rows += static_cast<Index>(blk.rows.size());
    }
    const bool bounded = [&] {
      for (const auto& g : inequalities)
        if (!g.empty()) return true;
      return false;
    }();
    proj.J.resize(rows, n);
    proj.dx.resize(rows);
    proj.offsets.assign(1, 0);
    proj.tags.clear();
    proj.row_lower = bounded ? Vec(Vec::Zero(rows)) : Vec();
    proj.row_upper = bounded ? Vec(Vec::Zero(rows)) : Vec();
    proj.lb = lb;
    proj.ub = ub;
    Index at = 0;
    for (int level = 0; level <= last_level; ++level) {
      if (!equalities[static_cast<size_t>(level)].empty()) {
        for (const Block& blk : equalities[static_cast<size_t>(level)]) {
          const Index a = start1[static_cast<size_t>(blk.task)],
                      b = start1[static_cast<size_t>(blk.task) + 1];
          if (blk.kept) {  // an equality task: the same row count at q
            proj.J.middleRows(at, b - a) = J0.middleRows((*start0_)[static_cast<size_t>(blk.task)], b - a);
            proj.dx.segment(at, b - a).setZero();
          } else {
            const double s = scale(blk.task);
            if (s != 1.0) {
              proj.J.middleRows(at, b - a) = J_.middleRows(a, b - a) * s;
              proj.dx.segment(at, b - a) = -(e_.segment(a, b - a) * s);
            } else {
              proj.J.middleRows(at, b - a) = J_.middleRows(a, b - a);
              proj.dx.segment(at, b - a) = -e_.segment(a, b - a);
            }
          }
          at += b - a;
        }
        proj.offsets.push_back(at);
        proj.tags.push_back(2 * level);
      }
      if (!inequalities[static_cast<size_t>(level)].empty()) {
        for (const Block& blk : inequalities[static_cast<size_t>(level)]) {
          const double s = scale(blk.task);
          for (Index r : blk.rows) {
            if (s != 1.0) {
              proj.J.row(at) = J_.row(r) * s;
              proj.dx[at] = -(e_[r] * s);
            } else {
              proj.J.row(at) = J_.row(r);
              proj.dx[at] = -e_[r];
            }
            proj.row_upper[at] = std::numeric_limits<double>::infinity();
            ++at;
          }
        }
        proj.offsets.push_back(at);
        proj.tags.push_back(2 * level + 1);
      }
    }
    return worst;
  }

  // The largest error of the held tasks at the rows e_ (projection's errors).
  double held_worst() {
    const std::vector<int>& start = rows_.starts();
    double worst = 0.0;
    for (int t = 0; t < rows_.size(); ++t) {
      const Index a = start[static_cast<size_t>(t)], b = start[static_cast<size_t>(t) + 1];
      if (!held_[static_cast<size_t>(t)] || b == a) continue;
      const auto e = e_.segment(a, b - a);
      worst = std::max(worst, is_inequality(rows_.task(t).kind) ? std::max((-e).maxCoeff(), 0.0)
                                                                 : e.norm());
    }
    return worst;
  }

  double scale(int t) {
    const double w = rows_.task(t).weight;
    return w == 1.0 ? 1.0 : std::sqrt(w);
  }

  // _projected: the cascade on p, warm from the last projection of its shape; 0, or −1
  // when Python must take over (an error, or a level at the active set's cap).
  int projected(const Projection& p, Vec& c) {
    std::vector<Index> key(p.offsets);
    for (int tag : p.tags) key.push_back(-1 - tag);
    // no row bounds: every row an equality (0 = J c − dx), as the bindings expand them
    const Index rows = p.J.rows();
    Problem P{p.J, p.dx, p.offsets, p.row_lower.size() ? p.row_lower : Vec(Vec::Zero(rows)),
              p.row_upper.size() ? p.row_upper : Vec(Vec::Zero(rows)),
              std::vector<LevelFilter>(static_cast<size_t>(p.levels()), spec_->no_filter),
              p.lb, p.ub, S_, Vec(), mu_, {}};
    auto found = warms_.find(key);
    if (found != warms_.end()) P.guess = found->second;
    Solution& s = solution_;
    solve_hqp(P, tol_, cascade_, s);
    if (s.error) return -1;
    for (int status : s.status)
      if (status == ITERATION_LIMIT) return -1;
    warms_[key] = s.working;
    c = s.dq;
    return 0;
  }

  // _pinned: the equality levels of proj, and each inequality level's pinned rows.
  void pinned_problem(const Projection& proj, const std::map<Index, double>& pinned,
                      Projection& sub) {
    std::vector<Index> index;
    std::vector<double> target;
    sub.offsets.assign(1, 0);
    sub.tags.clear();
    for (Index i = 0; i < proj.levels(); ++i) {
      const Index a = proj.offsets[static_cast<size_t>(i)], b = proj.offsets[static_cast<size_t>(i) + 1];
      const size_t before = index.size();
      if (!proj.inequality(i)) {
        for (Index r = a; r < b; ++r) {
          index.push_back(r);
          target.push_back(proj.dx[r]);
        }
      } else {
        for (auto it = pinned.lower_bound(a); it != pinned.end() && it->first < b; ++it) {
          index.push_back(it->first);
          target.push_back(it->second + proj.dx[it->first]);
        }
      }
      if (index.size() == before) continue;
      sub.offsets.push_back(static_cast<Index>(index.size()));
      sub.tags.push_back(proj.tags[static_cast<size_t>(i)]);
    }
    const Index rows = static_cast<Index>(index.size());
    sub.J.resize(rows, proj.J.cols());
    sub.dx.resize(rows);
    for (Index r = 0; r < rows; ++r) {
      sub.J.row(r) = proj.J.row(index[static_cast<size_t>(r)]);
      sub.dx[r] = target[static_cast<size_t>(r)];
    }
    sub.row_lower.resize(0);
    sub.row_upper.resize(0);
    sub.lb = proj.lb;
    sub.ub = proj.ub;
  }

  // _refined: c and one refinement on the residual of sub's rows.
  int refined(const Projection& sub, Vec& c) {
    Vec residual = sub.dx - sub.J * c;
    if (residual.size() == 0 || residual.cwiseAbs().maxCoeff() <= spec_->feasibility) return 0;
    Projection again = sub;
    again.dx = residual;
    again.lb = sub.lb - c;
    again.ub = sub.ub - c;
    Vec step;
    if (projected(again, step) < 0) return -1;
    c += step;
    return 0;
  }

  // _least_norm: min ½‖c‖² s.t. A c = b, lb ≤ c ≤ ub by a joint-bound active set; false
  // when no round ends optimal. lam: the rows' multipliers; fixed: the joints at a bound.
  bool least_norm(const Mat& A, const Vec& b, const Vec& lb, const Vec& ub, Vec& c, Vec& lam,
                  std::vector<bool>& fixed) const {
    const HoldSpec& spec = *spec_;
    const Index m = A.rows(), n = A.cols();
    fixed.assign(static_cast<size_t>(n), false);
    c = Vec::Zero(n);
    std::vector<Index> free_idx;
    for (int round = 0; round <= spec.bound_rounds; ++round) {
      free_idx.clear();
      for (Index j = 0; j < n; ++j)
        if (!fixed[static_cast<size_t>(j)]) free_idx.push_back(j);
      const Index nf = static_cast<Index>(free_idx.size());
      if (nf < m) return false;
      Vec r = b;
      for (Index j = 0; j < n; ++j)
        if (fixed[static_cast<size_t>(j)]) r -= A.col(j) * c[j];
      if (m) {
        Mat At(nf, m);
        for (Index k = 0; k < nf; ++k) At.row(k) = A.col(free_idx[static_cast<size_t>(k)]).transpose();
        Eigen::HouseholderQR<Mat> qr(At);
        const auto R = qr.matrixQR().topRows(m).template triangularView<Eigen::Upper>();
        if (qr.matrixQR().topRows(m).diagonal().cwiseAbs().minCoeff() <= tol_.rank)
          return false;  // rows (nearly) dependent on the free joints: the cascade's case
        const Vec t = R.transpose().solve(r);
        lam = R.solve(t);
        Mat Q = qr.householderQ() * Mat::Identity(nf, m);
        const Vec x = Q * t;
        for (Index k = 0; k < nf; ++k) c[free_idx[static_cast<size_t>(k)]] = x[k];
      } else {
        lam.resize(0);
        for (Index j : free_idx) c[j] = 0.0;
      }
      if (!c.allFinite() || !lam.allFinite()) return false;
      bool violated = false;
      for (Index j : free_idx) {
        if (c[j] < lb[j] - spec.active) {
          c[j] = lb[j];
          fixed[static_cast<size_t>(j)] = violated = true;
        } else if (c[j] > ub[j] + spec.active) {
          c[j] = ub[j];
          fixed[static_cast<size_t>(j)] = violated = true;
        }
      }
      if (violated) continue;
      Vec nu = Vec::Zero(n);
      const Vec Atl = m ? Vec(A.transpose() * lam) : Vec(Vec::Zero(n));
      for (Index j = 0; j < n; ++j)
        if (fixed[static_cast<size_t>(j)]) nu[j] = c[j] - Atl[j];
      const double big = std::max(lam.size() ? lam.cwiseAbs().maxCoeff() : 0.0,
                                  nu.cwiseAbs().maxCoeff());
      Index worst = -1;
      double worst_abs = -1.0;
      for (Index j = 0; j < n; ++j) {
        if (!fixed[static_cast<size_t>(j)]) continue;
        const double sign = lb[j] == ub[j] ? 0.0 : (c[j] == lb[j] ? 1.0 : -1.0);
        if (sign * nu[j] < -spec.dual * big && std::abs(nu[j]) > worst_abs) {
          worst = j;
          worst_abs = std::abs(nu[j]);
        }
      }
      if (worst < 0) return true;
      fixed[static_cast<size_t>(worst)] = false;
    }
    return false;
  }

  // _direct: the projection as one least-norm problem with its pinned rows, accepted only
  // with its KKT certificate; false: the cascade decides.
  bool direct(const Projection& proj, Vec& c) const {
    const HoldSpec& spec = *spec_;
    if (S_.size() != 0) return false;
    const Index n = proj.J.cols();
    std::vector<Index> rows_eq, watched;
    for (Index i = 0; i < proj.levels(); ++i)
      for (Index r = proj.offsets[static_cast<size_t>(i)]; r < proj.offsets[static_cast<size_t>(i) + 1]; ++r)
        (proj.inequality(i) ? watched : rows_eq).push_back(r);
    std::map<Index, double> pinned;
    Vec lam;
    std::vector<bool> fixed;
    for (int round = 0; round <= spec.pin_rounds; ++round) {
      const Index m = static_cast<Index>(rows_eq.size() + pinned.size());
      Mat A(m, n);
      Vec b(m);
      Index at = 0;
      for (Index r : rows_eq) {
        A.row(at) = proj.J.row(r);
        b[at++] = proj.dx[r];
      }
      for (const auto& [r, bound] : pinned) {
        A.row(at) = proj.J.row(r);
        b[at++] = bound + proj.dx[r];
      }
      if (!least_norm(A, b, proj.lb, proj.ub, c, lam, fixed)) return false;
      if (m && ((A * c - b).cwiseAbs().array() > spec.row_tolerance).any()) return false;
      double stationarity = 0.0;
      const Vec Atl = m ? Vec(A.transpose() * lam) : Vec(Vec::Zero(n));
      for (Index j = 0; j < n; ++j)
        if (!fixed[static_cast<size_t>(j)]) stationarity += (c[j] - Atl[j]) * (c[j] - Atl[j]);
      if (std::sqrt(stationarity) > spec.kkt * c.norm()) return false;
      std::vector<Index> out;
      std::vector<bool> below;
      for (Index r : watched) {
        if (pinned.count(r)) continue;
        const double v = proj.J.row(r).dot(c) - proj.dx[r];
        const bool lo = v < proj.row_lower[r] - spec.feasibility;
        const bool hi = v > proj.row_upper[r] + spec.feasibility;
        if (lo || hi) {
          out.push_back(r);
          below.push_back(lo);
        }
      }
      if (out.empty()) {
        const double big = lam.size() ? lam.cwiseAbs().maxCoeff() : 0.0;
        Index k = static_cast<Index>(rows_eq.size());
        for (const auto& [r, bound] : pinned) {
          const double sign = bound == proj.row_lower[r] ? 1.0 : -1.0;
          if (sign * lam[k++] < -spec.dual * big) return false;
        }
        return true;
      }
      if (round == spec.pin_rounds) return false;
      for (size_t i = 0; i < out.size(); ++i)
        pinned[out[i]] = below[i] ? proj.row_lower[out[i]] : proj.row_upper[out[i]];
    }
    return false;
  }

  // _optimal: c satisfies the KKT conditions of min ½ cᵀWc under sub's rows (pinned
  // rows and the joint bounds c lies on active, of the sign that holds them).
  bool optimal(const Projection& proj, const Projection& sub, const Vec& c,
               const std::map<Index, double>& pinned) {
    const HoldSpec& spec = *spec_;
    const Index n = c.size();
    if (sub.J.rows() && ((sub.J * c - sub.dx).cwiseAbs().array() > spec.row_tolerance).any())
      return false;
    std::vector<double> signs;
    for (Index i = 0; i < proj.levels(); ++i) {
      const Index a = proj.offsets[static_cast<size_t>(i)], b = proj.offsets[static_cast<size_t>(i) + 1];
      if (!proj.inequality(i)) {
        for (Index r = a; r < b; ++r) signs.push_back(0.0);
      } else {
        for (auto it = pinned.lower_bound(a); it != pinned.end() && it->first < b; ++it)
          signs.push_back(it->second == proj.row_lower[it->first] ? 1.0 : -1.0);
      }
    }
    std::vector<Index> active;
    std::vector<double> bound_signs;
    for (Index j = 0; j < n; ++j) {
      const bool lo = c[j] <= proj.lb[j] + spec.active, hi = c[j] >= proj.ub[j] - spec.active;
      if (lo || hi) {
        active.push_back(j);
        bound_signs.push_back(lo && hi ? 0.0 : (lo ? 1.0 : -1.0));
      }
    }
    const Index r = sub.J.rows(), na = static_cast<Index>(active.size());
    Mat At = Mat::Zero(n, r + na);
    At.leftCols(r) = sub.J.transpose();
    for (Index j = 0; j < na; ++j) At(active[static_cast<size_t>(j)], r + j) = 1.0;
    signs.insert(signs.end(), bound_signs.begin(), bound_signs.end());
    const Vec g = spec.W.size() ? Vec(spec.W * c) : c;
    // numpy.linalg.lstsq: the minimum-norm least-squares λ, rcond = eps · max(shape)
    Eigen::JacobiSVD<Mat> svd(At, Eigen::ComputeThinU | Eigen::ComputeThinV);
    svd.setThreshold(std::numeric_limits<double>::epsilon() *
                     static_cast<double>(std::max(At.rows(), At.cols())));
    const Vec lam = svd.solve(g);
    if ((At * lam - g).norm() > spec.kkt * g.norm()) return false;
    const double big = lam.size() ? lam.cwiseAbs().maxCoeff() : 0.0;
    for (Index j = 0; j < lam.size(); ++j)
      if (signs[static_cast<size_t>(j)] * lam[j] < -spec.dual * big) return false;
    return true;
  }

  // _solve: equality solves first (pinning the rows a correction takes out), the QP
  // when they cannot tell. 0, or −1: Python takes over.
  int solve(const Projection& proj, Vec& c) {
    const HoldSpec& spec = *spec_;
    const Index n = kin_.model.nv;
    if (direct(proj, c)) return 0;
    if (proj.row_lower.size() == 0) return projected(proj, c);
    std::vector<Index> watched;
    for (Index i = 0; i < proj.levels(); ++i)
      if (proj.inequality(i))
        for (Index r = proj.offsets[static_cast<size_t>(i)]; r < proj.offsets[static_cast<size_t>(i) + 1]; ++r)
          watched.push_back(r);
    std::map<Index, double> pinned;
    std::vector<bool> free(watched.size(), true);
    Projection sub;
    for (int round = 0; round <= spec.pin_rounds; ++round) {
      pinned_problem(proj, pinned, sub);
      if (sub.J.rows()) {
        if (projected(sub, c) < 0) return -1;
      } else {
        c = Vec::Zero(n);
      }
      if (!pinned.empty() && c.allFinite() && refined(sub, c) < 0) return -1;
      if (!c.allFinite()) break;
      std::vector<size_t> out;
      std::vector<bool> below;
      for (size_t j = 0; j < watched.size(); ++j) {
        const Index row = watched[j];
        const double r = proj.J.row(row).dot(c) - proj.dx[row];
        const bool lo = r < proj.row_lower[row] - spec.feasibility;
        const bool hi = r > proj.row_upper[row] + spec.feasibility;
        if (lo || hi) {
          out.push_back(j);
          below.push_back(lo);
        }
      }
      if (out.empty()) {
        if (pinned.empty() || optimal(proj, sub, c, pinned)) return 0;
        break;
      }
      bool all_free = true;
      for (size_t j : out) all_free = all_free && free[j];
      if (round == spec.pin_rounds || !all_free) break;
      for (size_t i = 0; i < out.size(); ++i) {
        const Index row = watched[out[i]];
        pinned[row] = below[i] ? proj.row_lower[row] : proj.row_upper[row];
        free[out[i]] = false;
      }
    }
    return projected(proj, c);
  }

  Kinematics& kin_;
  TaskRows& rows_;
  const std::vector<int>* start0_ = nullptr;  // each task's first row at q (J0's layout)
  const std::vector<int>& task_level_;
  const Mat& S_;
  const Tolerances& tol_;
  const HoldSpec* spec_ = nullptr;
  double mu_ = 0.0;
  std::map<std::vector<Index>, std::vector<Sides>> warms_;
  HqpWorkspace cascade_;  // the projections' cascade arrays (this holding's alone)
  Solution solution_;
  std::vector<bool> held_;
  std::vector<double> errors_;
  VectorX e_;
  RowMatrix J_;
};

}  // namespace hqp_native
