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

/// α² of each singular value (hqp.filtering's built-in profiles), into a2.
inline void damping(const Vec& s, const LevelFilter& f, Vec& a2) {
  a2.setZero(s.size());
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
}

inline Vec damping(const Vec& s, const LevelFilter& f) {
  Vec a2;
  damping(s, f, a2);
  return a2;
}

/// The filtered inverse's gains σ/(σ² + α²) into g; zero for an undamped σ ≤ rank
/// tolerance.
inline void gains(const Vec& s, const Vec& a2, double rank_tol, Vec& g) {
  g.setZero(s.size());
  for (Index i = 0; i < s.size(); ++i) {
    const double d2 = s[i] * s[i] + a2[i];
    if (d2 > rank_tol * rank_tol && !(s[i] <= rank_tol && a2[i] == 0.0)) g[i] = s[i] / d2;
  }
}

inline Vec gains(const Vec& s, const Vec& a2, double rank_tol) {
  Vec g;
  gains(s, a2, rank_tol, g);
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

  /// Ready for a cascade of k levels on n variables: no error, every per-level entry
  /// there (k + 1) and the arrays kept, so that a solve of the last one's shape into it
  /// allocates nothing.
  void reset(Index k, Index n) {
    const size_t k1 = static_cast<size_t>(k) + 1;
    error = 0;
    message.clear();
    sigma.resize(k1);
    alpha2.resize(k1);
    rank.assign(k1, 0);
    status.assign(k1, 0);
    iterations.assign(k1, 0);
    residual.assign(k1, 0.0);
    working.resize(k1);
    for (Sides& w : working) w.clear();
    sides.setZero(static_cast<Index>(k1), n);
  }

  /// reset(k, n) for a re-solve from level `from`: the entries of the levels above it kept,
  /// the others cleared, no array reallocated.
  void reset_from(Index from, Index k, Index n) {
    const size_t k1 = static_cast<size_t>(k) + 1, at = static_cast<size_t>(from);
    error = 0;
    message.clear();
    sigma.resize(k1);
    alpha2.resize(k1);
    rank.resize(k1);
    status.resize(k1);
    iterations.resize(k1);
    working.resize(k1);
    for (size_t i = at; i < k1; ++i) {
      rank[i] = status[i] = iterations[i] = 0;
      working[i].clear();
    }
    residual.assign(k1, 0.0);
    if (sides.rows() != static_cast<Index>(k1) || sides.cols() != n)
      sides.setZero(static_cast<Index>(k1), n);
    else
      sides.bottomRows(static_cast<Index>(k1 - at)).setZero();
  }

  /// The entries of the first `levels` QPs only, no residuals: a cascade that stopped.
  void truncate(size_t levels) {
    sigma.resize(levels);
    alpha2.resize(levels);
    rank.resize(levels);
    status.resize(levels);
    iterations.resize(levels);
    working.resize(levels);
    residual.clear();
    dq.resize(0);
  }
};

/// The sides of the joint bounds dq is at (−1 lower, +1 upper, 0 neither), into row.
template <typename Row>
void write_sides(const Vec& dq, const Vec& lb, const Vec& ub, double tol, Row&& row) {
  for (Index j = 0; j < dq.size(); ++j) {
    std::int8_t v = 0;
    if (std::isfinite(lb[j]) && dq[j] <= lb[j] + tol) v = -1;
    if (std::isfinite(ub[j]) && dq[j] >= ub[j] - tol) v = 1;
    row[j] = v;
  }
}

/// The scratch of one cascade level (or the regularisation), reused from solve to solve:
/// sized at its first use, it is not resized again while the level keeps its shape.
struct LevelWork {
  std::vector<Index> eq, ineq;
  std::vector<bool> frozen;
  Mat Jt, JeT, JIT, At, M_I, G, Vp, Vr, Vk, N, AM, AMt, Nfull, Rm, GG, fixed, G2, I, Znext;
  Vec r_e, a2, d2, g, cvec, gc, u, r_I, lo_I, hi_I, w, lo, hi, d, target, bm, x0, v0, u0, glo,
      ghi, t, Mu, rv, absy, absI, fu, lo2, hi2, zero, b, Zu;
  Sides guess;
  LevelSvd svd;
  Eigen::JacobiSVD<Mat> kernel_svd;
  SmallQr kernel_qr;
  ActiveSetWork qp, least_norm;
  QpResult qp_out, least_norm_out;
};

/// The scratch of the cascade as a whole: one LevelWork per level and the regularisation,
/// and the arrays the levels share one after another.
struct CascadeScratch {
  std::vector<LevelWork> levels;
  Vec dq0, du, shift, absd, absCd, Zu, v;
  Mat SZ, absC;
};

/// What the cascade carries from one level to the next: its point, free basis and carried
/// rows (a re-solve from a level resumes from it). Assigned in place: a state of the shape
/// of the last one saved into it allocates nothing.
struct CascadeState {
  Vec y;
  Mat Z;  ///< (n, r)
  Mat C;  ///< (nc, n)
  Vec c_lo, c_hi;
  bool started = false;
};

/// The lexicographic cascade of the reference executor
/// (hqp/executors/reference/lexicographic.py, _Cascade): point y, free basis Z,
/// the inequality rows carried down with the slack their level needed.
///
/// Its state (y, Z, the carried rows) is kept in arrays sized once per problem shape
/// (Z in the leading columns of an n × n array, the carried rows in the leading rows of
/// one with a row per problem row), and every intermediate in a CascadeScratch of the
/// caller's: a copy (ResumableHqp's) shares the scratch, not the state.
class Cascade {
 public:
  explicit Cascade(CascadeScratch* ws) : ws_(ws) {}

  /// Ready for the first level of P.
  void reset(const Problem& P, const Tolerances& tol) {
    P_ = &P;
    tol_ = &tol;
    n_ = P.J.cols();
    metric_ = P.S.size() != 0;
    boxed_.clear();
    for (Index j = 0; j < n_; ++j)
      if (std::isfinite(P.lb[j]) || std::isfinite(P.ub[j])) boxed_.push_back(j);
    y_.setZero(n_);
    Z_.setIdentity(n_, n_);
    r_ = n_;
    C_.resize(P.J.rows(), n_);  // at most every row is carried
    c_lo_.resize(P.J.rows());
    c_hi_.resize(P.J.rows());
    nc_ = 0;
    started_ = false;
    row_scale_ = 0.0;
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
    if (ws_->levels.size() < static_cast<size_t>(k) + 1) ws_->levels.resize(static_cast<size_t>(k) + 1);
  }

  const Vec& y() const { return y_; }

  /// The state before the next level, into s.
  void save(CascadeState& s) const {
    s.y = y_;
    s.Z = Z_.leftCols(r_);
    s.C = C_.topRows(nc_);
    s.c_lo = c_lo_.head(nc_);
    s.c_hi = c_hi_.head(nc_);
    s.started = started_;
  }

  /// Back to a state saved on the problem of the last reset().
  void restore(const CascadeState& s) {
    y_ = s.y;
    r_ = s.Z.cols();
    Z_.leftCols(r_) = s.Z;
    nc_ = s.C.rows();
    C_.topRows(nc_) = s.C;
    c_lo_.head(nc_) = s.c_lo;
    c_hi_.head(nc_) = s.c_hi;
    started_ = s.started;
  }

  /// Level i; writes its numbers into entry i of `out` (reset for this problem). Returns
  /// false on a start outside the constraints (a bug), with out.error set.
  bool level(Index i, Solution& out) {
    const Problem& P = *P_;
    const Tolerances& tol = *tol_;
    LevelWork& L = ws_->levels[static_cast<size_t>(i)];
    const Index a = P.offsets[i], b = P.offsets[i + 1], m = b - a, r = r_;
    const auto J = P.J.middleRows(a, m);
    const auto dx = P.dx.segment(a, m);
    const auto Z = Z_.leftCols(r);
    std::vector<Index>&eq = L.eq, &ineq = L.ineq;
    eq.clear();
    ineq.clear();
    for (Index k = 0; k < m; ++k)
      (P.row_lower[a + k] == 0.0 && P.row_upper[a + k] == 0.0 ? eq : ineq).push_back(k);
    const Index m_e = static_cast<Index>(eq.size()), m_I = static_cast<Index>(ineq.size());
    // The level's rows as columns (n, m_e) and (n, m_I): their products with the free basis
    // and the point are dot products of contiguous columns.
    L.JeT.resize(n_, m_e);
    L.JIT.resize(n_, m_I);
    if (metric_) {
      L.Jt.resize(m, n_);
      L.Jt.noalias() = J * P.S;
      for (Index k = 0; k < m_e; ++k) L.JeT.col(k) = L.Jt.row(eq[static_cast<size_t>(k)]);
      for (Index k = 0; k < m_I; ++k) L.JIT.col(k) = L.Jt.row(ineq[static_cast<size_t>(k)]);
    } else {
      for (Index k = 0; k < m_e; ++k) L.JeT.col(k) = J.row(eq[static_cast<size_t>(k)]);
      for (Index k = 0; k < m_I; ++k) L.JIT.col(k) = J.row(ineq[static_cast<size_t>(k)]);
    }
    const Mat &JeT = L.JeT, &JIT = L.JIT;
    L.At.resize(r, m_e);
    product_tn(Z, JeT, L.At);
    L.r_e.resize(m_e);
    for (Index k = 0; k < m_e; ++k) L.r_e[k] = dx[eq[static_cast<size_t>(k)]] - JeT.col(k).dot(y_);
    L.svd.compute_transposed(L.At);
    const LevelSvd& f = L.svd;
    const Index p = f.s.size();
    const Vec& s = f.s;
    damping(s, P.filters[i], L.a2);
    const Vec& a2 = L.a2;
    const Index rank = count_above(s, tol.rank);
    L.d2 = s.cwiseProduct(s) + a2;
    std::vector<bool>& frozen = L.frozen;
    frozen.assign(static_cast<size_t>(p), false);
    for (Index k = 0; k < p; ++k) frozen[k] = s[k] > tol.rank;
    gains(s, a2, tol.rank, L.g);
    f.Ut_times(L.r_e, L.cvec, L.t);
    const Vec& cvec = L.cvec;
    L.gc = L.g.cwiseProduct(cvec);
    Vec& u = L.u;
    f.V_times(L.gc, u);
    L.M_I.resize(m_I, r);
    product_tn(JIT, Z, L.M_I);
    const Mat& M_I = L.M_I;
    L.r_I.resize(m_I);
    for (Index k = 0; k < m_I; ++k)
      L.r_I[k] = dx[ineq[static_cast<size_t>(k)]] - JIT.col(k).dot(y_);
    Vec &lo_I = L.lo_I, &hi_I = L.hi_I;
    lo_I.resize(m_I);
    hi_I.resize(m_I);
    for (Index k = 0; k < m_I; ++k) {
      lo_I[k] = P.row_lower[a + ineq[k]] + L.r_I[k];
      hi_I[k] = P.row_upper[a + ineq[k]] + L.r_I[k];
    }
    Vec& w = L.w;
    w.setZero(m_I);
    Status status = r ? UNCONSTRAINED : NO_FREEDOM;
    int iters = 0;
    bool qp_ran = false;
    Vec &lo = L.lo, &hi = L.hi;
    row_bounds(lo, hi);
    double dx_max = 0.0;  // the largest finite |δX| of the inequality rows
    for (Index k = 0; k < m_I; ++k) {
      const double v = dx[ineq[static_cast<size_t>(k)]];
      if (std::isfinite(v)) dx_max = std::max(dx_max, std::abs(v));
    }
    L.absy = y_.cwiseAbs();
    L.absI.resize(m_I);
    for (Index k = 0; k < m_I; ++k) L.absI[k] = JIT.col(k).cwiseAbs().dot(L.absy);
    const double level_scale = std::max({dx_max, finite_abs_max(L.absI), finite_abs_max(lo_I),
                                         finite_abs_max(hi_I)});
    auto analytic_point_meets = [&] {
      row_values(u, L.rv);
      if (!meets(L.rv, lo, hi, row_scale_)) return false;
      L.Mu.noalias() = M_I * u;
      return meets(L.Mu, lo_I, hi_I, level_scale);
    };
    // met: row_values left Z u of this u in ws_->Zu
    const bool met = r && analytic_point_meets();
    if (r && !met) {
      row_matrix(L.G);
      const Mat& G = L.G;
      const Index nG = G.rows();
      // The level's QP in x = (u, w).
      L.d.setZero(p);
      L.target.setZero(p);
      for (Index k = 0; k < p; ++k)
        if (frozen[k]) {
          L.d[k] = std::sqrt(L.d2[k]);
          L.target[k] = s[k] * cvec[k] / L.d[k];
        }
      f.V(p, L.Vp);
      Mat& N = L.N;
      if (P.mu == 0.0) N.resize(r, 0);  // (not resized to 0 and back where μ > 0)
      if (P.mu > 0.0) {
        // The kernel of (A; M_I); without inequality rows, that of A: V's complement.
        if (m_I) {
          L.AM.resize(m_e + m_I, r);
          L.AM.topRows(m_e) = L.At.transpose();
          L.AM.bottomRows(m_I) = M_I;
          kernel_of_stack(L, r, tol.rank);
        } else {
          f.complement(rank, N);
        }
      }
      const Index q = p + N.cols();
      Mat& Rm = L.Rm;
      Rm.setZero(q + m_I, r + m_I);
      Rm.topLeftCorner(p, r) = L.d.asDiagonal() * L.Vp.transpose();
      if (N.cols()) Rm.block(p, 0, N.cols(), r) = std::sqrt(P.mu) * N.transpose();
      Rm.bottomRightCorner(m_I, m_I).setIdentity();
      L.bm.setZero(q + m_I);
      L.bm.head(p) = L.target;
      Mat& GG = L.GG;
      GG.setZero(nG + m_I, r + m_I);
      GG.topLeftCorner(nG, r) = G;
      GG.bottomLeftCorner(m_I, r) = M_I;
      GG.bottomRightCorner(m_I, m_I) = -Mat::Identity(m_I, m_I);
      Vec& u0 = L.u0;
      if (!start(lo, hi, u0, out)) return false;
      L.v0.noalias() = M_I * u0;
      L.x0.resize(r + m_I);
      L.x0.head(r) = u0;
      for (Index k = 0; k < m_I; ++k)
        L.x0[r + k] = L.v0[k] - std::clamp(L.v0[k], lo_I[k], hi_I[k]);
      L.glo.resize(nG + m_I);
      L.ghi.resize(nG + m_I);
      L.glo.head(nG) = lo;
      L.glo.tail(m_I) = lo_I;
      L.ghi.head(nG) = hi;
      L.ghi.tail(m_I) = hi_I;
      // With inequality rows the level's optimum is not unique; least_norm_point picks
      // one by a rule of the problem's where the point matters below, and elsewhere any
      // optimum gives the same step: either way the warm start may stop at any optimum.
      const bool matters = point_matters_[static_cast<size_t>(i)];
      active_set_qp(Rm, L.bm, GG, L.glo, L.ghi, L.x0, tol, guess(i), m_I > 0 || !matters, L.qp,
                    L.qp_out);
      const QpResult& qp = L.qp_out;
      qp_ran = true;
      u = qp.x.head(r);
      w = qp.x.tail(m_I);
      status = qp.status;
      iters = qp.iterations;
      if (m_I && matters) {
        f.V(rank, L.Vr);
        iters += least_norm_point(L, qp.working);
      } else if (m_I) {
        L.Mu.noalias() = M_I * u;
        excess(L.Mu, lo_I, hi_I, w);
      }
    } else if (!r && m_I) {
      for (Index k = 0; k < m_I; ++k) w[k] = -std::clamp(0.0, lo_I[k], hi_I[k]);
    }
    if (met) {
      y_ += ws_->Zu;
    } else {
      L.Zu.noalias() = Z * u;
      y_ += L.Zu;
    }
    started_ = true;
    if (m_I) {
      for (Index k = 0; k < m_I; ++k) {
        const Index row = ineq[static_cast<size_t>(k)];
        C_.row(nc_ + k) = J.row(row);
        c_lo_[nc_ + k] = P.row_lower[a + row] + dx[row] + w[k];
        c_hi_[nc_ + k] = P.row_upper[a + row] + dx[row] + w[k];
      }
      nc_ += m_I;
    }
    // The frozen directions are the first `rank` (σ descending): Z keeps the rest.
    r_ = f.shrink_in_place(Z_, rank, L.Znext);
    const size_t at = static_cast<size_t>(i);
    out.sigma[at] = s;
    out.alpha2[at] = a2;
    out.rank[at] = static_cast<int>(rank);
    out.status[at] = status;
    out.iterations[at] = iters;
    if (qp_ran) out.working[at] = L.qp_out.working;
    else out.working[at].clear();
    write_sides(to_dq(y_), P.lb, P.ub, tol.active, out.sides.row(i));
    return true;
  }

  /// The least-norm step among a level's optima, from one optimum u (the reference's
  /// _least_norm_point): its optimal set is {u feasible : Vfᵀu = Vfᵀu*, Nᵀu = Nᵀu*,
  /// excess of M_I u = w*} (the frozen coordinates, the μ-damped ones and the slacks are
  /// unique); the level's point is the least-norm u in it, so that the levels below (whose
  /// filter and μ act on their own step from this point) do not depend on how the QP was
  /// solved. Reads the level's G, lo, hi, Vr (Vf = Vrᵀ), N, M_I, lo_I, hi_I from L and sets
  /// its u and w; returns the iterations. `held` (the level QP's working set, one side per
  /// row of G and then of M_I) is its warm start: u holds those rows, and the QP (strictly
  /// convex) has one optimum whichever rows it starts from.
  int least_norm_point(LevelWork& L, const Sides& held) const {
    const Mat &G = L.G, &M_I = L.M_I, &N = L.N;
    Vec &u = L.u, &w = L.w;
    const Index r = u.size(), nG = G.rows(), nr = L.Vr.cols(), nf = nr + N.cols(),
                m_I = M_I.rows();
    L.Mu.noalias() = M_I * u;
    excess(L.Mu, L.lo_I, L.hi_I, w);
    Mat& fixed = L.fixed;
    fixed.resize(nf, r);
    fixed.topRows(nr) = L.Vr.transpose();
    fixed.bottomRows(N.cols()) = N.transpose();
    L.fu.noalias() = fixed * u;
    Mat& G2 = L.G2;
    G2.resize(nG + nf + m_I, r);
    G2.topRows(nG) = G;
    G2.middleRows(nG, nf) = fixed;
    G2.bottomRows(m_I) = M_I;
    L.lo2.resize(nG + nf + m_I);
    L.hi2.resize(nG + nf + m_I);
    L.lo2.head(nG) = L.lo;
    L.hi2.head(nG) = L.hi;
    L.lo2.segment(nG, nf) = L.fu;
    L.hi2.segment(nG, nf) = L.fu;
    L.lo2.tail(m_I) = L.lo_I + w;
    L.hi2.tail(m_I) = L.hi_I + w;
    Sides& guess = L.guess;
    guess.clear();
    if (static_cast<Index>(held.size()) == nG + m_I) {
      guess.assign(static_cast<size_t>(nG + nf + m_I), 0);
      std::copy(held.begin(), held.begin() + nG, guess.begin());
      std::copy(held.begin() + nG, held.end(), guess.begin() + nG + nf);
    }
    L.I.setIdentity(r, r);
    L.zero.setZero(r);
    active_set_qp(L.I, L.zero, G2, L.lo2, L.hi2, u, *tol_, guess, false, L.least_norm,
                  L.least_norm_out);
    u = L.least_norm_out.x;
    return L.least_norm_out.iterations;
  }

  /// The last level, min ½‖y‖² over what remains (entry k of `out`).
  bool regularize(Solution& out) {
    const Problem& P = *P_;
    const Index k = static_cast<Index>(P.filters.size()), r = r_;
    LevelWork& L = ws_->levels[static_cast<size_t>(k)];
    const auto Z = Z_.leftCols(r);
    Vec& u = L.u;
    u.resize(r);
    u.noalias() = -Z.transpose() * y_;
    Status status = r ? UNCONSTRAINED : NO_FREEDOM;
    int iters = 0;
    bool qp_ran = false;
    Vec &lo = L.lo, &hi = L.hi;
    row_bounds(lo, hi);
    if (r) row_values(u, L.rv);
    const bool met = r && meets(L.rv, lo, hi, row_scale_);  // ws_->Zu: Z u of this u
    if (r && !met) {
      row_matrix(L.G);
      if (!start(lo, hi, L.u0, out)) return false;
      L.I.setIdentity(r, r);
      L.b.resize(r);
      L.b.noalias() = -Z.transpose() * y_;
      active_set_qp(L.I, L.b, L.G, lo, hi, L.u0, *tol_, guess(k), false, L.qp, L.qp_out);
      qp_ran = true;
      u = L.qp_out.x;
      status = L.qp_out.status;
      iters = L.qp_out.iterations;
    }
    if (met) {
      y_ += ws_->Zu;
    } else {
      L.Zu.noalias() = Z * u;
      y_ += L.Zu;
    }
    started_ = true;
    const size_t at = static_cast<size_t>(k);
    out.sigma[at].setOnes(r);
    out.alpha2[at].setZero(r);
    out.rank[at] = static_cast<int>(r);
    out.status[at] = status;
    out.iterations[at] = iters;
    if (qp_ran) out.working[at] = L.qp_out.working;
    else out.working[at].clear();
    return true;
  }

  /// The final δq, rounding noise clipped off the box.
  bool finish(Solution& out) {
    const Problem& P = *P_;
    const Vec& dq = to_dq(y_);
    double excess = 0.0;
    for (Index j = 0; j < n_; ++j)
      excess = std::max(excess, std::max(P.lb[j] - dq[j], dq[j] - P.ub[j]));
    if (excess > tol_->clip * box_scale_) {
      out.error = 2;
      out.message = "the step leaves its bounds by " + std::to_string(excess) +
                    " (a bug: every iterate is feasible)";
      return false;
    }
    out.dq = dq.cwiseMax(P.lb).cwiseMin(P.ub);
    return true;
  }

 private:
  /// out = v − clamp(v, lo, hi): how far each row lies outside its bounds (its slack).
  static void excess(const Vec& v, const Vec& lo, const Vec& hi, Vec& out) {
    out.resize(v.size());
    for (Index k = 0; k < v.size(); ++k) out[k] = v[k] - std::clamp(v[k], lo[k], hi[k]);
  }

  /// L.N: an orthonormal basis (r, r − rank) of the kernel of L.AM (rank: σ > tol), as
  /// linalg.hpp's kernel(L.AM, tol) computes it.
  void kernel_of_stack(LevelWork& L, Index r, double tol) {
    if (L.AM.rows() == 0 || r == 0) {
      L.N.setIdentity(r, r);
      return;
    }
    const unsigned thin = Eigen::ComputeThinU | Eigen::ComputeThinV;
    const bool tall = L.AM.rows() >= r;
    if (tall) {
      L.kernel_svd.compute(L.AM, thin);
    } else {
      L.AMt = L.AM.transpose();
      L.kernel_svd.compute(L.AMt, thin);
    }
    const Index k = count_above(L.kernel_svd.singularValues(), tol);
    if (k == 0) {
      L.N.setIdentity(r, r);
      return;
    }
    L.Vk = (tall ? L.kernel_svd.matrixV() : L.kernel_svd.matrixU()).leftCols(k);
    L.kernel_qr.compute(L.Vk);
    L.Nfull.setIdentity(r, r);
    apply_reflectors_left(L.kernel_qr.matrixQR(), L.kernel_qr.hCoeffs(),
                          L.kernel_qr.hCoeffs().size(), false, L.Nfull);
    L.N = L.Nfull.rightCols(r - k);
  }

  /// S y (the metric's δq of y), or y itself: into the cascade's scratch.
  const Vec& to_dq(const Vec& y) const {
    if (!metric_) return y;
    ws_->dq0.resize(n_);
    ws_->dq0.noalias() = P_->S * y;
    return ws_->dq0;
  }

  /// The warm start of QP `i` (a level, or the regularisation at k), or none.
  const Sides& guess(Index i) const {
    static const Sides none;
    return i < static_cast<Index>(P_->guess.size()) ? P_->guess[i] : none;
  }

  /// Bounds of the box and carried rows on u: lo ≤ G u ≤ hi around the current point.
  ///
  /// Also sets row_scale_, the size of the terms lo and hi are differences of (their
  /// rounding grows with it): |C| |δq0| for the carried rows, not C δq0.
  void row_bounds(Vec& lo, Vec& hi) {
    const Problem& P = *P_;
    const Vec& dq0 = to_dq(y_);
    const Index nb = static_cast<Index>(boxed_.size()), nc = nc_;
    lo.resize(nb + nc);
    hi.resize(nb + nc);
    for (Index k = 0; k < nb; ++k) {
      const Index j = boxed_[k];
      lo[k] = P.lb[j] - dq0[j];
      hi[k] = P.ub[j] - dq0[j];
    }
    double scale = 0.0;
    for (Index k = 0; k < nb; ++k) scale = std::max(scale, std::abs(dq0[boxed_[k]]));
    if (nc) {
      const auto C = C_.topRows(nc);
      ws_->shift.resize(nc);
      ws_->shift.noalias() = C * dq0;
      lo.tail(nc) = c_lo_.head(nc) - ws_->shift;
      hi.tail(nc) = c_hi_.head(nc) - ws_->shift;
      ws_->absC = C.cwiseAbs();
      ws_->absd = dq0.cwiseAbs();
      ws_->absCd.resize(nc);
      ws_->absCd.noalias() = ws_->absC * ws_->absd;
      scale = std::max({scale, finite_abs_max(ws_->absCd), finite_abs_max(c_lo_.head(nc)),
                        finite_abs_max(c_hi_.head(nc))});
    }
    row_scale_ = scale;
  }

  /// G of the box and carried rows (nb + nc, r), into G: only built where a QP runs.
  void row_matrix(Mat& G) const {
    const auto Z = Z_.leftCols(r_);
    const Index nb = static_cast<Index>(boxed_.size()), nc = nc_;
    G.resize(nb + nc, r_);
    auto fill = [&](const auto& SZ) {
      for (Index k = 0; k < nb; ++k) G.row(k) = SZ.row(boxed_[k]);
      if (nc) G.bottomRows(nc).noalias() = C_.topRows(nc) * SZ;
    };
    if (!metric_) return fill(Z);
    Mat& SZ = ws_->SZ;  // n × n, its first r_ columns used: levels of other r share it
    if (SZ.rows() != n_ || SZ.cols() != n_) SZ.resize(n_, n_);
    auto SZr = SZ.leftCols(r_);
    SZr.noalias() = P_->S * Z;
    fill(SZr);
  }

  /// G u without G, into v: the box rows of S Z u, then the carried rows C S Z u.
  void row_values(const Vec& u, Vec& v) const {
    ws_->Zu.resize(n_);
    ws_->Zu.noalias() = Z_.leftCols(r_) * u;
    const Vec& du = to_dq(ws_->Zu);
    const Index nb = static_cast<Index>(boxed_.size()), nc = nc_;
    v.resize(nb + nc);
    for (Index k = 0; k < nb; ++k) v[k] = du[boxed_[k]];
    if (nc) v.tail(nc).noalias() = C_.topRows(nc) * du;
  }

  /// Whether lo ≤ v ≤ hi up to rounding (scale: the size of the bounds' terms).
  bool meets(const Vec& v, const Vec& lo, const Vec& hi, double scale) const {
    const double t = tol_->feasibility * (box_scale_ + abs_max(v) + scale);
    for (Index k = 0; k < v.size(); ++k)
      if (!(v[k] >= lo[k] - t && v[k] <= hi[k] + t)) return false;
    return true;
  }

  /// meets(0, lo, hi, scale).
  bool meets_zero(const Vec& lo, const Vec& hi, double scale) const {
    const double t = tol_->feasibility * (box_scale_ + scale);
    for (Index k = 0; k < lo.size(); ++k)
      if (!(0.0 >= lo[k] - t && 0.0 <= hi[k] + t)) return false;
    return true;
  }

  /// Whether u = 0 violates no row by more than the clip tolerance: the
  /// rounding of a level's accepted point (S Z u against S y, up to 7e-12 with an
  /// inertia metric), which the QP's start absorbs.
  bool within_rounding(const Vec& lo, const Vec& hi) const {
    const double t = tol_->clip * (box_scale_ + row_scale_);
    for (Index k = 0; k < lo.size(); ++k)
      if (!(lo[k] <= t && hi[k] >= -t)) return false;
    return true;
  }

  /// A feasible u: 0 when the current point is feasible (up to rounding), else
  /// (before any level moved, nothing carried) the box projection of y = 0.
  bool start(const Vec& lo, const Vec& hi, Vec& u0, Solution& out) const {
    const Index r = r_;
    if (meets_zero(lo, hi, row_scale_) || (started_ && within_rounding(lo, hi))) {
      u0.setZero(r);
      return true;
    }
    if (started_ || nc_ || r != n_) {
      out.error = 1;
      out.message = "the point the levels above reached violates their constraints (a bug)";
      return false;
    }
    const Problem& P = *P_;
    const Vec dq = to_dq(y_).cwiseMax(P.lb).cwiseMin(P.ub);
    const Vec y = metric_ ? Vec(P.S.partialPivLu().solve(dq)) : dq;
    u0 = Z_.leftCols(r).transpose() * (y - y_);
    return true;
  }

  CascadeScratch* ws_;
  const Problem* P_ = nullptr;
  const Tolerances* tol_ = nullptr;
  Index n_ = 0;
  bool metric_ = false;
  std::vector<Index> boxed_;
  Vec y_;
  Mat Z_;       ///< the free basis in its first r_ columns
  Index r_ = 0;
  Mat C_;       ///< the carried rows in its first nc_ rows
  Vec c_lo_, c_hi_;
  Index nc_ = 0;
  bool started_ = false;
  std::vector<bool> point_matters_;  ///< per level: a level below damps its step
  double box_scale_ = 1.0;
  double row_scale_ = 0.0;  ///< set by row_bounds
};

/// The arrays of hqp solves, reused from solve to solve: a solve of the last one's shape
/// allocates nothing where its QPs end in working sets of sizes solved before. It belongs
/// to one caller (a fused step, a binding call, a thread of a batch), never shared between
/// threads; a copy is a fresh one (the arrays are scratch, not state).
struct HqpWorkspace {
  CascadeScratch scratch;
  Cascade cascade{&scratch};

  HqpWorkspace() = default;
  HqpWorkspace(const HqpWorkspace&) {}
  HqpWorkspace& operator=(const HqpWorkspace&) { return *this; }
};

/// ‖(J_e δq − δX_e, excess_I)‖ of level i at δq; v is scratch.
inline double level_residual(const Problem& P, Index i, const Vec& dq, Vec& v) {
  const Index a = P.offsets[i], m = P.offsets[i + 1] - a;
  if (v.size() < m) v.resize(m);  // levels of other sizes share it: grown only
  auto r = v.head(m);
  r.noalias() = P.J.middleRows(a, m) * dq;
  r -= P.dx.segment(a, m);
  double sum = 0.0;
  for (Index k = 0; k < m; ++k) {
    const double e = std::max(std::max(P.row_lower[a + k] - r[k], r[k] - P.row_upper[a + k]), 0.0);
    sum += e * e;
  }
  return std::sqrt(sum);
}

/// After the cascade's last level: the regularisation, δq, the residuals and the
/// joint bounds' sides, into `out` (a failure leaves its error there).
inline void close_hqp(Cascade& cascade, const Problem& P, const Tolerances& tol,
                      CascadeScratch& ws, Solution& out) {
  const Index k = static_cast<Index>(P.filters.size());
  if (!cascade.regularize(out)) {
    out.truncate(static_cast<size_t>(k));
    return;
  }
  if (!cascade.finish(out)) {
    out.truncate(static_cast<size_t>(k) + 1);
    return;
  }
  for (Index i = 0; i < k; ++i)
    out.residual[static_cast<size_t>(i)] = level_residual(P, i, out.dq, ws.v);
  out.residual[static_cast<size_t>(k)] = cascade.y().norm();
  write_sides(out.dq, P.lb, P.ub, tol.active, out.sides.row(k));
}

/// One hqp step, exactly (the reference executor's mathematics), into `out`, on the
/// arrays of `ws`.
inline void solve_hqp(const Problem& P, const Tolerances& tol, HqpWorkspace& ws,
                      Solution& out) {
  const Index k = static_cast<Index>(P.filters.size()), n = P.J.cols();
  out.reset(k, n);
  Cascade& cascade = ws.cascade;
  cascade.reset(P, tol);
  for (Index i = 0; i < k; ++i)
    if (!cascade.level(i, out)) {
      out.truncate(static_cast<size_t>(i));
      return;
    }
  close_hqp(cascade, P, tol, ws.scratch, out);
}

/// One hqp step on arrays of its own (a one-off call).
inline Solution solve_hqp(const Problem& P, const Tolerances& tol) {
  HqpWorkspace ws;
  Solution out;
  solve_hqp(P, tol, ws, out);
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
/// stretched arm): the fused step (FusedStep::resolve) and the Python
/// pipeline (bindings' KeptHqp) both re-solve through it, so they agree.
class ResumableHqp {
 public:
  /// solve_hqp(P, tol) into `out`; with `keep`, keeping the cascade's state before each
  /// level below the first, which resolve() starts from.
  void solve(const Problem& P, const Tolerances& tol, Solution& out, bool keep = true) {
    saved_ = 0;
    problem_ = keep ? &P : nullptr;
    tol_ = &tol;
    run(P, tol, 0, out, keep);
  }

  /// P solved again from level `from`, into `out`, which holds the solution of the last
  /// call on this same Problem object, whose J, row bounds, filters, joint bounds, metric
  /// and μ are unchanged since, and δX changed only in levels ≥ from: the entries of the
  /// levels above `from` are kept, the others replaced. from = 0 (or no usable last solve)
  /// solves the whole cascade.
  void resolve(const Problem& P, const Tolerances& tol, Index from, Solution& out) {
    const Index k = static_cast<Index>(P.filters.size());
    // states_[i - 1] is the cascade before level i (i >= 1)
    const bool resume = from > 0 && from < k && &P == problem_ && &tol == tol_ &&
                        static_cast<Index>(saved_) >= from && !out.error &&
                        static_cast<Index>(out.working.size()) >= from &&
                        static_cast<Index>(out.sigma.size()) >= from &&
                        out.sides.rows() == k + 1 && out.sides.cols() == P.J.cols();
    if (!resume) return solve(P, tol, out);
    saved_ = static_cast<size_t>(from);  // the states before the levels < from hold
    run(P, tol, from, out, true);
  }

 private:
  void run(const Problem& P, const Tolerances& tol, Index from, Solution& out, bool keep) {
    const Index k = static_cast<Index>(P.filters.size()), n = P.J.cols();
    Cascade& cascade = ws_.cascade;
    if (from > 0) {
      out.reset_from(from, k, n);
      cascade.restore(states_[saved_ - 1]);
    } else {
      out.reset(k, n);
      cascade.reset(P, tol);
    }
    for (Index i = from; i < k; ++i) {
      if (keep && i > from) save(cascade);  // the state before level i
      if (!cascade.level(i, out)) {
        out.truncate(static_cast<size_t>(i));
        return;
      }
    }
    close_hqp(cascade, P, tol, ws_.scratch, out);
  }

  /// The next saved state: into the arrays of an earlier solve's where there is one.
  void save(const Cascade& cascade) {
    if (states_.size() <= saved_) states_.resize(saved_ + 1);
    cascade.save(states_[saved_]);
    ++saved_;
  }

  HqpWorkspace ws_;
  /// states_[i - 1], i ≤ saved_: the cascade's state before level i of the last solve (the
  /// entries beyond saved_ are arrays kept for the next solves).
  std::vector<CascadeState> states_;
  size_t saved_ = 0;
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
