// The step's cascades: the hierarchical QP (exact, lexicographic) and the
// analytic stack of tasks, on a problem handed over as arrays.
#pragma once

#include <algorithm>
#include <cstdint>
#include <string>
#include <vector>

#include "hqp_native/active_set.hpp"
#include "hqp_native/linalg.hpp"

namespace hqp_native {

/// The filter profiles the core evaluates (hqp.filtering's compiled codes).
enum Profile : int { CONTINUOUS = 0, STEP = 1, NONE = 2 };

struct LevelFilter {
  int profile;
  double threshold;
  double max_damping;
};

/// Whether the filter can give some singular value a nonzero α² (a damped step).
inline bool can_damp(const LevelFilter& f) {
  return f.profile != NONE && f.threshold > 0.0 && f.max_damping != 0.0;
}

/// α² of each singular value (hqp.filtering's built-in profiles).
inline Vec damping(const Vec& s, const LevelFilter& f) {
  Vec a2 = Vec::Zero(s.size());
  const double lam2 = f.max_damping * f.max_damping;
  for (Index i = 0; i < s.size(); ++i) {
    if (f.profile == CONTINUOUS) {
      if (f.threshold > 0.0) {
        const double ratio = s[i] / f.threshold;
        a2[i] = ratio < 1.0 ? lam2 * (1.0 - ratio * ratio) : 0.0;
      }
    } else if (f.profile == STEP) {
      a2[i] = s[i] < f.threshold ? lam2 : 0.0;
    }
  }
  return a2;
}

/// The filtered inverse's gains σ/(σ² + α²); zero for an undamped σ ≤ rank tolerance.
inline Vec gains(const Vec& s, const Vec& a2, double rank_tol) {
  Vec g = Vec::Zero(s.size());
  for (Index i = 0; i < s.size(); ++i) {
    const double d2 = s[i] * s[i] + a2[i];
    if (d2 > rank_tol * rank_tol && !(s[i] <= rank_tol && a2[i] == 0.0)) g[i] = s[i] / d2;
  }
  return g;
}

/// A step problem: levels are rows offsets[i]:offsets[i+1] of J and dx; a row
/// with row_lower = row_upper = 0 is an equality, any other bounds J δq − δX.
struct Problem {
  Mat J;
  Vec dx;
  std::vector<Index> offsets;
  Vec row_lower, row_upper;
  std::vector<LevelFilter> filters;
  Vec lb, ub;      ///< joint step bounds (±inf for none)
  Mat S;           ///< metric factor (n, n), or 0×0 for the identity
  Vec z;           ///< null-space vector (stack), or empty
  double mu = 0.0; ///< null damping (hqp)
  /// Warm start: per level and the regularisation, the working set its QP
  /// ended with in the previous step (one side per QP row), or empty: cold.
  std::vector<Sides> guess;
};

/// What a step computed: the report numbers, level by level (the last entry of
/// the per-level vectors is the hqp regularisation).
struct Solution {
  int error = 0;  ///< 0 ok, 1 infeasible start, 2 bound violation (both bugs)
  std::string message;
  Vec dq;
  std::vector<Vec> sigma, alpha2;
  std::vector<int> rank, status, iterations;
  std::vector<double> residual;
  std::vector<Sides> working;  ///< per level and the regularisation (empty: no QP ran)
  Eigen::Matrix<std::int8_t, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor> sides;
};

inline Eigen::Matrix<std::int8_t, 1, Eigen::Dynamic> bound_sides(const Vec& dq, const Vec& lb,
                                                                 const Vec& ub, double tol) {
  Eigen::Matrix<std::int8_t, 1, Eigen::Dynamic> out =
      Eigen::Matrix<std::int8_t, 1, Eigen::Dynamic>::Zero(dq.size());
  for (Index j = 0; j < dq.size(); ++j) {
    if (std::isfinite(lb[j]) && dq[j] <= lb[j] + tol) out[j] = -1;
    if (std::isfinite(ub[j]) && dq[j] >= ub[j] - tol) out[j] = 1;
  }
  return out;
}

/// The lexicographic cascade of the reference executor
/// (hqp/executors/reference/lexicographic.py, _Cascade): point y, free basis Z,
/// the inequality rows carried down with the slack their level needed.
class Cascade {
 public:
  Cascade(const Problem& P, const Tolerances& tol)
      : P_(P), tol_(tol), n_(P.J.cols()), metric_(P.S.size() != 0) {
    for (Index j = 0; j < n_; ++j)
      if (std::isfinite(P.lb[j]) || std::isfinite(P.ub[j])) boxed_.push_back(j);
    y_ = Vec::Zero(n_);
    Z_ = Mat::Identity(n_, n_);
    C_ = Mat::Zero(0, n_);
    double finite_max = 0.0;
    for (Index j = 0; j < n_; ++j) {
      if (std::isfinite(P.lb[j])) finite_max = std::max(finite_max, std::abs(P.lb[j]));
      if (std::isfinite(P.ub[j])) finite_max = std::max(finite_max, std::abs(P.ub[j]));
    }
    box_scale_ = 1.0 + finite_max;
    // A level's QP objective is a function of the point alone, not of the step from the
    // point above it, unless it damps the step (μ, or a filter's α²). Below a level whose
    // optimum is a set, the levels' search set is the same whichever optimum it returns
    // (its frozen coordinates and slacks are unique), so the point it returns matters only
    // if some lower level damps: the regularisation (min ‖y‖²) is a function of that set.
    const Index k = static_cast<Index>(P.filters.size());
    point_matters_.assign(static_cast<size_t>(k), false);
    for (Index i = k - 2; i >= 0; --i)
      point_matters_[static_cast<size_t>(i)] =
          point_matters_[static_cast<size_t>(i + 1)] || P.mu > 0.0 || can_damp(P.filters[i + 1]);
  }

  Vec to_dq(const Vec& y) const { return metric_ ? Vec(P_.S * y) : y; }
  const Vec& y() const { return y_; }

  /// Level i; appends its numbers to `out`. Returns false on a start outside
  /// the constraints (a bug), with out.error set.
  bool level(Index i, Solution& out) {
    const Index a = P_.offsets[i], b = P_.offsets[i + 1], m = b - a, r = Z_.cols();
    const auto J = P_.J.middleRows(a, m);
    const auto dx = P_.dx.segment(a, m);
    std::vector<Index> eq, ineq;
    for (Index k = 0; k < m; ++k)
      (P_.row_lower[a + k] == 0.0 && P_.row_upper[a + k] == 0.0 ? eq : ineq).push_back(k);
    Mat Jt_e, Jt_I;
    if (metric_) {
      const Mat Jt = J * P_.S;
      Jt_e = take_rows(Jt, eq);
      Jt_I = take_rows(Jt, ineq);
    } else {
      Jt_e = take_rows(J, eq);
      Jt_I = take_rows(J, ineq);
    }
    const Mat A = Jt_e * Z_;
    const Vec r_e = take(dx, eq) - Jt_e * y_;
    const LevelSvd f(A);
    const Index p = f.s.size();
    const Vec& s = f.s;
    const Vec a2 = damping(s, P_.filters[i]);
    const Index rank = count_above(s, tol_.rank);
    const Vec d2 = s.cwiseProduct(s) + a2;
    std::vector<bool> frozen(p);
    for (Index k = 0; k < p; ++k) frozen[k] = s[k] > tol_.rank;
    const Vec g = gains(s, a2, tol_.rank);
    const Vec cvec = f.Ut_times(r_e);
    Vec u = f.V_times(g.cwiseProduct(cvec));
    const Mat M_I = Jt_I * Z_;
    const Index m_I = static_cast<Index>(ineq.size());
    const Vec r_I = take(dx, ineq) - Jt_I * y_;
    Vec lo_I(m_I), hi_I(m_I);
    for (Index k = 0; k < m_I; ++k) {
      lo_I[k] = P_.row_lower[a + ineq[k]] + r_I[k];
      hi_I[k] = P_.row_upper[a + ineq[k]] + r_I[k];
    }
    Vec w = Vec::Zero(m_I);
    Status status = r ? UNCONSTRAINED : NO_FREEDOM;
    int iters = 0;
    Sides working;
    Vec lo, hi;
    row_bounds(lo, hi);
    const double level_scale =
        std::max({finite_abs_max(take(dx, ineq)), finite_abs_max(Jt_I.cwiseAbs() * y_.cwiseAbs()),
                  finite_abs_max(lo_I), finite_abs_max(hi_I)});
    if (r && !(meets(row_values(u), lo, hi, row_scale_) && meets(M_I * u, lo_I, hi_I, level_scale))) {
      const Mat G = row_matrix();
      // The level's QP in x = (u, w).
      Vec d = Vec::Zero(p), target = Vec::Zero(p);
      for (Index k = 0; k < p; ++k)
        if (frozen[k]) {
          d[k] = std::sqrt(d2[k]);
          target[k] = s[k] * cvec[k] / d[k];
        }
      Mat R_u = d.asDiagonal() * f.V(p).transpose();
      Vec b_u = target;
      Mat N(r, 0);
      if (P_.mu > 0.0) {
        // The kernel of (A; M_I); without inequality rows, that of A: V's complement.
        N = m_I ? kernel(vstack(A, M_I), tol_.rank) : f.complement(rank);
        R_u = vstack(R_u, std::sqrt(P_.mu) * N.transpose());
        b_u = concat(b_u, Vec::Zero(N.cols()));
      }
      const Index q = R_u.rows();
      Mat Rm = Mat::Zero(q + m_I, r + m_I);
      Rm.topLeftCorner(q, r) = R_u;
      Rm.bottomRightCorner(m_I, m_I).setIdentity();
      const Vec bm = concat(b_u, Vec::Zero(m_I));
      Mat GG = Mat::Zero(G.rows() + m_I, r + m_I);
      GG.topLeftCorner(G.rows(), r) = G;
      GG.bottomLeftCorner(m_I, r) = M_I;
      GG.bottomRightCorner(m_I, m_I) = -Mat::Identity(m_I, m_I);
      Vec u0;
      if (!start(G, lo, hi, u0, out)) return false;
      const Vec v0 = M_I * u0;
      Vec x0(r + m_I);
      x0.head(r) = u0;
      for (Index k = 0; k < m_I; ++k) x0[r + k] = v0[k] - std::clamp(v0[k], lo_I[k], hi_I[k]);
      // With inequality rows the level's optimum is not unique; least_norm_point picks
      // one by a rule of the problem's where the point matters below, and elsewhere any
      // optimum gives the same step: either way the warm start may stop at any optimum.
      const bool matters = point_matters_[static_cast<size_t>(i)];
      QpResult qp = active_set_qp(Rm, bm, GG, concat(lo, lo_I), concat(hi, hi_I), x0, tol_,
                                  guess(i), m_I > 0 || !matters);
      working = std::move(qp.working);
      u = qp.x.head(r);
      w = qp.x.tail(m_I);
      status = qp.status;
      iters = qp.iterations;
      if (m_I && matters)
        iters += least_norm_point(G, lo, hi, f.V(rank).transpose(), N, M_I, lo_I,
                                  hi_I, working, u, w);
      else if (m_I)
        w = excess(M_I * u, lo_I, hi_I);
    } else if (!r && m_I) {
      for (Index k = 0; k < m_I; ++k) w[k] = -std::clamp(0.0, lo_I[k], hi_I[k]);
    }
    y_ += Z_ * u;
    started_ = true;
    if (m_I) {
      C_ = vstack(C_, take_rows(J, ineq));
      Vec add_lo(m_I), add_hi(m_I);
      for (Index k = 0; k < m_I; ++k) {
        add_lo[k] = P_.row_lower[a + ineq[k]] + dx[ineq[k]] + w[k];
        add_hi[k] = P_.row_upper[a + ineq[k]] + dx[ineq[k]] + w[k];
      }
      c_lo_ = concat(c_lo_, add_lo);
      c_hi_ = concat(c_hi_, add_hi);
    }
    // The frozen directions are the first `rank` (σ descending): Z keeps the rest.
    Z_ = f.shrink(Z_, rank);
    out.sigma.push_back(s);
    out.alpha2.push_back(a2);
    out.rank.push_back(static_cast<int>(rank));
    out.status.push_back(status);
    out.iterations.push_back(iters);
    out.working.push_back(std::move(working));
    out.sides.row(i) = bound_sides(to_dq(y_), P_.lb, P_.ub, tol_.active);
    return true;
  }

  /// The least-norm step among a level's optima, from one optimum u (the reference's
  /// _least_norm_point): its optimal set is {u feasible : Vfᵀu = Vfᵀu*, Nᵀu = Nᵀu*,
  /// excess of M_I u = w*} (the frozen coordinates, the μ-damped ones and the slacks are
  /// unique); the level's point is the least-norm u in it, so that the levels below (whose
  /// filter and μ act on their own step from this point) do not depend on how the QP was
  /// solved. Sets u and w; returns the iterations. `held` (the level QP's working set, one
  /// side per row of G and then of M_I) is its warm start: u holds those rows, and the QP
  /// (strictly convex) has one optimum whichever rows it starts from.
  int least_norm_point(const Mat& G, const Vec& lo, const Vec& hi, const Mat& Vf, const Mat& N,
                       const Mat& M_I, const Vec& lo_I, const Vec& hi_I, const Sides& held,
                       Vec& u, Vec& w) const {
    const Index r = u.size(), nG = G.rows(), nf = Vf.rows() + N.cols(), m_I = M_I.rows();
    w = excess(M_I * u, lo_I, hi_I);
    const Mat fixed = vstack(Vf, N.transpose());
    const Vec f = fixed * u;
    const Mat G2 = vstack(vstack(G, fixed), M_I);
    const Vec lo2 = concat(concat(lo, f), lo_I + w), hi2 = concat(concat(hi, f), hi_I + w);
    Sides guess;
    if (static_cast<Index>(held.size()) == nG + m_I) {
      guess.assign(static_cast<size_t>(nG + nf + m_I), 0);
      std::copy(held.begin(), held.begin() + nG, guess.begin());
      std::copy(held.begin() + nG, held.end(), guess.begin() + nG + nf);
    }
    QpResult qp = active_set_qp(Mat::Identity(r, r), Vec::Zero(r), G2, lo2, hi2, u, tol_,
                                guess);
    u = qp.x;
    return qp.iterations;
  }

  /// The last level, min ½‖y‖² over what remains.
  bool regularize(Solution& out) {
    const Index r = Z_.cols();
    Vec u = -Z_.transpose() * y_;
    Status status = r ? UNCONSTRAINED : NO_FREEDOM;
    int iters = 0;
    Sides working;
    Vec lo, hi;
    row_bounds(lo, hi);
    if (r && !meets(row_values(u), lo, hi, row_scale_)) {
      const Mat G = row_matrix();
      Vec u0;
      if (!start(G, lo, hi, u0, out)) return false;
      QpResult qp = active_set_qp(Mat::Identity(r, r), -Z_.transpose() * y_, G, lo, hi, u0, tol_,
                                  guess(static_cast<Index>(P_.filters.size())));
      working = std::move(qp.working);
      u = qp.x;
      status = qp.status;
      iters = qp.iterations;
    }
    y_ += Z_ * u;
    started_ = true;
    out.sigma.push_back(Vec::Ones(r));
    out.alpha2.push_back(Vec::Zero(r));
    out.rank.push_back(static_cast<int>(r));
    out.status.push_back(status);
    out.iterations.push_back(iters);
    out.working.push_back(std::move(working));
    return true;
  }

  /// The final δq, rounding noise clipped off the box.
  bool finish(Solution& out) {
    Vec dq = to_dq(y_);
    double excess = 0.0;
    for (Index j = 0; j < n_; ++j)
      excess = std::max(excess, std::max(P_.lb[j] - dq[j], dq[j] - P_.ub[j]));
    if (excess > tol_.clip * box_scale_) {
      out.error = 2;
      out.message = "the step leaves its bounds by " + std::to_string(excess) +
                    " (a bug: every iterate is feasible)";
      return false;
    }
    out.dq = dq.cwiseMax(P_.lb).cwiseMin(P_.ub);
    return true;
  }

 private:
  /// v − clamp(v, lo, hi): how far each row lies outside its bounds (its slack).
  static Vec excess(const Vec& v, const Vec& lo, const Vec& hi) {
    Vec w(v.size());
    for (Index k = 0; k < v.size(); ++k) w[k] = v[k] - std::clamp(v[k], lo[k], hi[k]);
    return w;
  }

  /// The warm start of QP `i` (a level, or the regularisation at k), or none.
  const Sides& guess(Index i) const {
    static const Sides none;
    return i < static_cast<Index>(P_.guess.size()) ? P_.guess[i] : none;
  }

  /// Bounds of the box and carried rows on u: lo ≤ G u ≤ hi around the current point.
  ///
  /// Also sets row_scale_, the size of the terms lo and hi are differences of (their
  /// rounding grows with it): |C| |δq0| for the carried rows, not C δq0.
  void row_bounds(Vec& lo, Vec& hi) {
    const Vec dq0 = to_dq(y_);
    const Index nb = static_cast<Index>(boxed_.size()), nc = C_.rows();
    lo.resize(nb + nc);
    hi.resize(nb + nc);
    for (Index k = 0; k < nb; ++k) {
      const Index j = boxed_[k];
      lo[k] = P_.lb[j] - dq0[j];
      hi[k] = P_.ub[j] - dq0[j];
    }
    double scale = 0.0;
    for (Index k = 0; k < nb; ++k) scale = std::max(scale, std::abs(dq0[boxed_[k]]));
    if (nc) {
      const Vec shift = C_ * dq0;
      lo.tail(nc) = c_lo_ - shift;
      hi.tail(nc) = c_hi_ - shift;
      scale = std::max({scale, finite_abs_max(C_.cwiseAbs() * dq0.cwiseAbs()),
                        finite_abs_max(c_lo_), finite_abs_max(c_hi_)});
    }
    row_scale_ = scale;
  }

  /// G of the box and carried rows (nb + nc, r): only built where a QP runs.
  Mat row_matrix() const {
    const Mat SZ = metric_ ? Mat(P_.S * Z_) : Z_;
    const Index nb = static_cast<Index>(boxed_.size()), nc = C_.rows();
    Mat G(nb + nc, Z_.cols());
    for (Index k = 0; k < nb; ++k) G.row(k) = SZ.row(boxed_[k]);
    if (nc) G.bottomRows(nc) = C_ * SZ;
    return G;
  }

  /// G u without G: the box rows of S Z u, then the carried rows C S Z u.
  Vec row_values(const Vec& u) const {
    const Vec du = to_dq(Z_ * u);
    const Index nb = static_cast<Index>(boxed_.size()), nc = C_.rows();
    Vec v(nb + nc);
    for (Index k = 0; k < nb; ++k) v[k] = du[boxed_[k]];
    if (nc) v.tail(nc) = C_ * du;
    return v;
  }

  /// Whether lo ≤ v ≤ hi up to rounding (scale: the size of the bounds' terms).
  bool meets(const Vec& v, const Vec& lo, const Vec& hi, double scale) const {
    const double t = tol_.feasibility * (box_scale_ + abs_max(v) + scale);
    for (Index k = 0; k < v.size(); ++k)
      if (!(v[k] >= lo[k] - t && v[k] <= hi[k] + t)) return false;
    return true;
  }

  /// Whether u = 0 violates no row by more than the clip tolerance: the
  /// rounding of a level's accepted point (S Z u against S y, up to 7e-12 with an
  /// inertia metric), which the QP's start absorbs.
  bool within_rounding(const Vec& lo, const Vec& hi) const {
    const double t = tol_.clip * (box_scale_ + row_scale_);
    for (Index k = 0; k < lo.size(); ++k)
      if (!(lo[k] <= t && hi[k] >= -t)) return false;
    return true;
  }

  /// A feasible u: 0 when the current point is feasible (up to rounding), else
  /// (before any level moved, nothing carried) the box projection of y = 0.
  bool start(const Mat& G, const Vec& lo, const Vec& hi, Vec& u0, Solution& out) const {
    const Index r = Z_.cols();
    if (meets(Vec::Zero(G.rows()), lo, hi, row_scale_) ||
        (started_ && within_rounding(lo, hi))) {
      u0 = Vec::Zero(r);
      return true;
    }
    if (started_ || C_.rows() || r != n_) {
      out.error = 1;
      out.message = "the point the levels above reached violates their constraints (a bug)";
      return false;
    }
    const Vec dq = to_dq(y_).cwiseMax(P_.lb).cwiseMin(P_.ub);
    const Vec y = metric_ ? Vec(P_.S.partialPivLu().solve(dq)) : dq;
    u0 = Z_.transpose() * (y - y_);
    return true;
  }

  const Problem& P_;
  const Tolerances& tol_;
  Index n_;
  bool metric_;
  std::vector<Index> boxed_;
  Vec y_;
  Mat Z_, C_;
  Vec c_lo_, c_hi_;
  bool started_ = false;
  std::vector<bool> point_matters_;  ///< per level: a level below damps its step
  double box_scale_ = 1.0;
  double row_scale_ = 0.0;  ///< set by row_bounds
};

/// ‖(J_e δq − δX_e, excess_I)‖ of level i at δq.
inline double level_residual(const Problem& P, Index i, const Vec& dq) {
  const Index a = P.offsets[i], m = P.offsets[i + 1] - a;
  const Vec v = P.J.middleRows(a, m) * dq - P.dx.segment(a, m);
  double sum = 0.0;
  for (Index k = 0; k < m; ++k) {
    const double e = std::max(std::max(P.row_lower[a + k] - v[k], v[k] - P.row_upper[a + k]), 0.0);
    sum += e * e;
  }
  return std::sqrt(sum);
}

/// After the cascade's last level: the regularisation, δq, the residuals and the
/// joint bounds' sides, into `out` (a failure leaves its error there).
inline void close_hqp(Cascade& cascade, const Problem& P, const Tolerances& tol,
                      Solution& out) {
  const Index k = static_cast<Index>(P.filters.size());
  if (!cascade.regularize(out) || !cascade.finish(out)) return;
  for (Index i = 0; i < k; ++i) out.residual.push_back(level_residual(P, i, out.dq));
  out.residual.push_back(cascade.y().norm());
  out.sides.row(k) = bound_sides(out.dq, P.lb, P.ub, tol.active);
}

/// One hqp step, exactly (the reference executor's mathematics).
inline Solution solve_hqp(const Problem& P, const Tolerances& tol) {
  const Index k = static_cast<Index>(P.filters.size()), n = P.J.cols();
  Solution out;
  out.sides = decltype(out.sides)::Zero(k + 1, n);
  Cascade cascade(P, tol);
  for (Index i = 0; i < k; ++i)
    if (!cascade.level(i, out)) return out;
  close_hqp(cascade, P, tol, out);
  return out;
}

/// solve_hqp that can solve the same problem again from a level on.
///
/// Level i of the cascade reads only its own rows (J, δX, row bounds, filter,
/// warm start), μ, the joint bounds and the cascade the levels above it left
/// (point, free basis, carried rows). So when a problem differs from the last
/// one solved only in the δX and warm start of levels ≥ `from`, the cascade
/// before level `from` is the last solve's: resolve() starts there, and the
/// levels above keep their numbers (and their SVDs and QPs are not run again).
/// A linearity check's re-solve (the δX of the levels below a failing task
/// scaled) is such a problem. The result equals a whole re-solve up to
/// rounding, which a near-singular level below can amplify (2e-10 on a
/// stretched arm): the fused step, held to the Python pipeline's whole
/// re-solves to 1e-12, does not call it.
class ResumableHqp {
 public:
  /// solve_hqp(P, tol); with `keep`, keeping the cascade before each level
  /// below the first, which resolve() starts from.
  Solution solve(const Problem& P, const Tolerances& tol, bool keep = true) {
    before_.clear();
    problem_ = keep ? &P : nullptr;
    tol_ = &tol;
    return run(P, tol, 0, nullptr, keep);
  }

  /// P solved again from level `from`. `last` is the solution of the last call
  /// on this same Problem object, whose J, row bounds, filters, joint bounds,
  /// metric and μ are unchanged since, and δX changed only in levels ≥ from;
  /// from = 0 (or no usable last solve) solves the whole cascade.
  Solution resolve(const Problem& P, const Tolerances& tol, Index from, const Solution* last) {
    const Index k = static_cast<Index>(P.filters.size());
    // before_[i - 1] is the cascade before level i (i >= 1)
    const bool resume = from > 0 && from < k && last != nullptr && &P == problem_ &&
                        &tol == tol_ && static_cast<Index>(before_.size()) >= from &&
                        !last->error && static_cast<Index>(last->working.size()) >= from &&
                        static_cast<Index>(last->sigma.size()) >= from &&
                        last->sides.rows() == k + 1 && last->sides.cols() == P.J.cols();
    if (!resume) return solve(P, tol);
    while (static_cast<Index>(before_.size()) > from) before_.pop_back();  // levels < from hold
    return run(P, tol, from, last, true);
  }

 private:
  Solution run(const Problem& P, const Tolerances& tol, Index from, const Solution* last,
               bool keep) {
    const Index k = static_cast<Index>(P.filters.size()), n = P.J.cols();
    Solution out;
    if (from > 0) {
      const size_t f = static_cast<size_t>(from);
      auto head = [f](const auto& v) { return std::vector(v.begin(), v.begin() + f); };
      out.sigma = head(last->sigma);
      out.alpha2 = head(last->alpha2);
      out.rank = head(last->rank);
      out.status = head(last->status);
      out.iterations = head(last->iterations);
      out.working = head(last->working);
      out.sides = last->sides;
    } else {
      out.sides = decltype(out.sides)::Zero(k + 1, n);
    }
    Cascade cascade = from > 0 ? before_.back() : Cascade(P, tol);
    for (Index i = from; i < k; ++i) {
      if (keep && i > from) before_.push_back(cascade);  // the cascade before level i
      if (!cascade.level(i, out)) return out;
    }
    close_hqp(cascade, P, tol, out);
    return out;
  }

  std::vector<Cascade> before_;  ///< before_[i - 1]: the cascade before level i of the last solve
  const Problem* problem_ = nullptr;  ///< the problem they are of (none: not kept)
  const Tolerances* tol_ = nullptr;
};

/// The corrected algorithm 6 (hqp/executors/reference/stack.py, _cascade), and
/// z projected into the null space of the whole stack.
inline Solution solve_stack(const Problem& P, const Tolerances& tol) {
  const Index k = static_cast<Index>(P.filters.size()), n = P.J.cols();
  const bool metric = P.S.size() != 0;
  Solution out;
  Vec y = Vec::Zero(n);
  Mat Z = Mat::Identity(n, n);
  for (Index i = 0; i < k; ++i) {
    const Index a = P.offsets[i], m = P.offsets[i + 1] - a;
    const Mat J = P.J.middleRows(a, m);
    const Mat Jt = metric ? Mat(J * P.S) : J;
    Svd f = thin_svd(Jt * Z);
    const Index p = f.s.size();
    const Vec a2 = damping(f.s, P.filters[i]);
    const Vec g = gains(f.s, a2, tol.rank);
    const Vec u = f.V.leftCols(p) * g.cwiseProduct(f.U.leftCols(p).transpose() *
                                                   (P.dx.segment(a, m) - Jt * y));
    y += Z * u;
    const Index rank = count_above(f.s, tol.rank);
    Z = shrink(Z, f.V.leftCols(rank));
    out.sigma.push_back(f.s);
    out.alpha2.push_back(a2);
    out.rank.push_back(static_cast<int>(rank));
  }
  Vec dq = metric ? Vec(P.S * y) : y;
  if (P.z.size()) {
    const Mat Jt = metric ? Mat(P.J * P.S) : P.J;
    Svd f = thin_svd(Jt);
    const Mat Vr = f.V.leftCols(count_above(f.s, tol.rank));
    if (!metric) {
      dq += P.z - Vr * (Vr.transpose() * P.z);
    } else {
      const Vec yz = P.S.partialPivLu().solve(P.z);
      dq += P.S * (yz - Vr * (Vr.transpose() * yz));
    }
  }
  out.dq = dq;
  for (Index i = 0; i < k; ++i) {
    const Index a = P.offsets[i], m = P.offsets[i + 1] - a;
    out.residual.push_back((P.J.middleRows(a, m) * dq - P.dx.segment(a, m)).norm());
  }
  return out;
}

}  // namespace hqp_native
