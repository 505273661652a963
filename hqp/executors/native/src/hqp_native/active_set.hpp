// An exact primal active-set method for min ½‖R x − b‖² s.t. lo ≤ G x ≤ hi.
#pragma once

#include <algorithm>
#include <cstdint>
#include <limits>
#include <vector>

#include "hqp_native/linalg.hpp"

namespace hqp_native {

/// Every tolerance of the exact solver, handed in from hqp/executors/constants.py.
struct Tolerances {
  double rank;              ///< σ at or below this (absolute) counts as zero
  double feasibility;       ///< relative row violation that is rounding
  double clip;              ///< relative box violation of the final δq clipped off
  double active;            ///< a joint this close to a bound is active [rad]
  double step;              ///< relative subspace step that is zero
  double dual;              ///< relative multiplier below −dual is negative
  double lstsq_rcond;       ///< relative cut-off of the least-squares solves
  double zero_row;          ///< relative norm of a constraint row that is zero
  double independent_row;   ///< smallest σ of an independent equality subset
  double working_rank;      ///< σ of the working rows above this span them
  double direction;         ///< relative |G p| below which a row does not block
  double tie;               ///< relative slack of a tie between blocking rows
  int iterations_per_row;   ///< cap: iterations_per_row × (rows + variables) + 100
};

enum Status : int { UNCONSTRAINED = 0, OPTIMAL = 1, NO_FREEDOM = 2, ITERATION_LIMIT = 3 };

struct QpResult {
  Vec x;
  Status status;
  int iterations;
  std::vector<std::int8_t> working;  ///< per row of G: −1 held at lo, +1 at hi, 0 free
};

using Sides = std::vector<std::int8_t>;

/// The factors of one working set of the active set: a column-pivoted QR of Gwᵀ, whose
/// Q's trailing columns Y span the kernel of the working rows Gw, and a complete orthogonal
/// decomposition of R Y. Y is never formed: R Y is R Q's trailing columns and a step in the
/// kernel is Q applied to (0, v) (the reflectors on one vector, not an r × r product).
/// Refactoring rows of the shape of the last ones allocates nothing.
struct WorkingFactors {
  Mat Gw;
  SmallColPivQr qr;
  SmallCod cod;
  SmallCod dependent;  ///< of Gwᵀ, for dependent rows
  Index rank = 0;  ///< of Gw (pivots |R_ii| > working_rank, non-increasing under the pivoting)

  /// RQ is the caller's scratch.
  void factor(const Mat& G, const std::vector<Index>& work, const Mat& R, bool identity,
              const Tolerances& tol, Mat& RQ) {
    const Index nv = G.cols(), w = static_cast<Index>(work.size());
    Gw.resize(w, nv);
    for (Index k = 0; k < w; ++k) Gw.row(k) = G.row(work[static_cast<size_t>(k)]);
    rank = 0;
    if (w) {
      qr.compute(Gw.transpose());
      const Mat& QR = qr.matrixQR();
      for (Index i = 0; i < std::min(w, nv); ++i) rank += std::abs(QR(i, i)) > tol.working_rank;
    }
    if (!identity && rank < nv && R.rows()) {
      cod.setThreshold(tol.lstsq_rcond);
      if (w) {
        RQ = R;
        apply_reflectors_right(qr.matrixQR(), qr.hCoeffs(), qr.hCoeffs().size(), RQ);
        cod.compute(RQ.rightCols(nv - rank));
      } else {
        cod.compute(R);
      }
    }
  }

  /// The minimum-norm step t = Y (R Y)⁺ (b − R x) in the kernel (Y Yᵀ (b − x) for R = I),
  /// into t (nv,); `residual` (R's rows), c and y are scratch.
  void step(const Mat& R, const Vec& b, const Vec& x, bool identity, Vec& t, Vec& residual,
            Vec& c, Vec& y) const {
    const Index nv = x.size(), w = Gw.rows();
    if (rank == nv || !R.rows()) {
      t.setZero();
      return;
    }
    if (identity) {
      t = b - x;
      if (!w) return;
      apply_q(qr, true, t);
      t.head(rank).setZero();
    } else {
      residual.noalias() = b - R * x;
      if (!w) {
        cod_solve(cod, residual, t, c, y);
        return;
      }
      t.head(rank).setZero();
      cod_solve(cod, residual, t.tail(nv - rank), c, y);
    }
    apply_q(qr, false, t);
  }

  /// The multipliers λ = (Gwᵀ)⁺ g into lam (w,): from the QR of Gwᵀ when the rows are
  /// independent (the active set keeps them so), else the minimum-norm least-squares
  /// solution. c and y are scratch.
  void multipliers(const Vec& g, const Tolerances& tol, Vec& lam, Vec& c, Vec& y) {
    const Index w = Gw.rows();
    lam.resize(w);
    if (rank == w && qr.rank() == w) {
      qr_solve(qr, g, lam, c);
      return;
    }
    if (w == 0 || Gw.cols() == 0) {
      lam.setZero();
      return;
    }
    dependent.setThreshold(tol.lstsq_rcond);
    dependent.compute(Gw.transpose());
    cod_solve(dependent, g, lam, c, y);
  }
};

/// The scratch of one active_set_qp call site, reused from call to call: sized at its
/// first use, it allocates nothing on a problem of the shape of the last one. The working
/// factors are kept per working-set size, so an iteration that adds or drops a row
/// refactors into arrays of the right shape.
struct ActiveSetWork {
  Vec norms, lo, hi, x, p, residual, Rp, grad, Gp, Gx, ratio, lam, c, y, xw, t, v, coef, proj;
  Mat G, E, gram, RQ, basis;
  Eigen::LLT<Mat> llt;
  SmallCod convex;
  std::vector<Index> kept, work, eq_rows, trial, strict;
  std::vector<int> side, trial_side, dir;
  std::vector<bool> equality, finite_lo, finite_hi, in_work, held;
  std::vector<std::pair<Index, int>> guessed;
  std::vector<WorkingFactors> factors;  ///< factors[w]: of a working set of w rows

  /// The factors of a working set of w rows (nv: the QP's variables, w ≤ nv); sized for
  /// every w at once, so that the references stay valid.
  WorkingFactors& factors_of(size_t w, Index nv) {
    const size_t size = std::max(w, static_cast<size_t>(nv)) + 1;
    if (factors.size() < size) factors.resize(size);
    return factors[w];
  }
};

/// The optimum of min ½‖R x − b‖² with the rows `work` of G held at their
/// sides (minimum-norm in the subspace they leave), if it is a KKT point of
/// the whole QP (every other row within its bounds, no held inequality
/// pulling away from its bound) and the QP's only optimum; false otherwise
/// or for dependent rows.
///
/// Uniqueness: R has full column rank on the kernel of the rows held with a
/// nonzero multiplier (and the equality rows). Then every feasible direction
/// either leaves a row whose multiplier makes the cost grow or has curvature.
/// Where the optimum is not unique (a level's inequality rows leave directions
/// of zero cost), the point chosen decides what the levels below measure their
/// damped step from, so only the cold iteration may choose it: a warm start
/// must not change the answer.
///
/// Where the rows are independent, x is set to the point that holds them (optimal or not)
/// and F to their factors; `feasible` says whether x meets every other row: then it is a
/// start from which the active set may drop the held rows whose multipliers have the wrong
/// sign. W is the call site's scratch.
inline bool warm_point(const Mat& R, const Vec& b, const Mat& G, const Vec& lo, const Vec& hi,
                       const std::vector<Index>& work, const std::vector<int>& side,
                       const std::vector<bool>& equality, const Tolerances& tol,
                       double dual_scale, bool any_optimum, bool identity, WorkingFactors& F,
                       ActiveSetWork& W, Vec& x, bool& feasible) {
  const Index nv = G.cols(), w = static_cast<Index>(work.size());
  feasible = false;
  if (w > nv) return false;
  // The working factors of the held rows (F keeps them for the iteration that may follow).
  F.factor(G, work, R, identity, tol, W.RQ);
  if (F.rank < w) return false;
  const auto R1 = F.qr.matrixQR().topLeftCorner(w, w);
  if (R1.diagonal().cwiseAbs().minCoeff() <= tol.independent_row) return false;
  Vec& t = W.t;
  t.resize(w);
  for (Index k = 0; k < w; ++k) {
    const Index j = work[k];
    t[k] = side[j] > 0 ? hi[j] : lo[j];
  }
  // Gwᵀ P = Q R: the least-norm x with Gw x = t is Q (R₁⁻ᵀ Pᵀ t, 0).
  Vec& xw = W.xw;
  xw.setZero(nv);
  const auto& perm = F.qr.colsPermutation().indices();
  for (Index k = 0; k < w; ++k) xw[k] = t[perm.coeff(k)];
  R1.transpose().triangularView<Eigen::Lower>().solveInPlace(xw.head(w));
  apply_q(F.qr, false, xw);
  const bool flat_kernel = w < nv && !identity &&
                           (!R.rows() || F.cod.rank() < nv - w);  // free directions of no cost
  if (flat_kernel && !any_optimum) return false;  // not the only optimum
  if (w < nv && R.rows()) {
    // The cost's minimum-norm optimum in the held rows' kernel: the KKT test below accepts
    // or rejects the point, so it need not match the cold path's rounding.
    W.p.resize(nv);
    W.residual.resize(R.rows());
    F.step(R, b, xw, identity, W.p, W.residual, W.c, W.y);
    xw += W.p;
  }
  // The rows it does not hold must be met exactly, as the cold iterates meet them: the
  // levels below start from this point and accept only rounding on the rows they carry.
  Vec& Gx = W.Gx;
  Gx.noalias() = G * xw;
  W.held.assign(static_cast<size_t>(G.rows()), false);
  for (Index j : work) W.held[static_cast<size_t>(j)] = true;
  x = xw;
  for (Index j = 0; j < G.rows(); ++j)
    if (!W.held[static_cast<size_t>(j)] && !(Gx[j] >= lo[j] && Gx[j] <= hi[j])) return false;
  feasible = true;
  Vec& grad = W.grad;
  if (identity) {
    grad = xw - b;
  } else {
    W.Rp.noalias() = R * xw;
    W.Rp -= b;
    grad.noalias() = R.transpose() * W.Rp;
  }
  W.v = -grad;
  F.multipliers(W.v, tol, W.lam, W.c, W.y);
  const Vec& lam = W.lam;
  // Stationarity over the whole space (the held rows' span must hold −grad).
  W.proj.noalias() = F.Gw.transpose() * lam;
  W.proj += grad;
  if (W.proj.norm() > tol.dual * dual_scale) return false;
  std::vector<Index>& strict = W.strict;  // held rows whose multiplier is not zero, and the equalities
  strict.clear();
  for (Index k = 0; k < w; ++k) {
    const Index j = work[k];
    if (!equality[j] && side[j] * lam[k] < -tol.dual * dual_scale) return false;
    if (equality[j] || side[j] * lam[k] > tol.dual * dual_scale) strict.push_back(j);
  }
  if (!any_optimum && !identity && static_cast<Index>(strict.size()) < w) {
    // A held row with a zero multiplier may be left at no first-order cost: the optimum
    // is unique only if R has full column rank on the kernel of the other held rows.
    const Mat Ys = complement(thin_svd(take_rows(G, strict)).V);
    if (Ys.cols()) {
      if (!R.rows()) return false;
      if (cod_of(R * Ys, tol.lstsq_rcond).rank() < Ys.cols()) return false;
    }
  }
  return true;
}

/// Whether min ½‖R x − b‖² is strictly convex (R has full column rank, at the rank cut of
/// the least-squares solves): then the QP has one optimum and every start reaches it.
/// `cod` is the caller's.
inline bool strictly_convex(const Mat& R, bool identity, const Tolerances& tol,
                            SmallCod& cod) {
  if (identity) return true;
  if (R.rows() < R.cols()) return false;
  if (R.rows() == 0 || R.cols() == 0) return R.cols() == 0;
  cod.setThreshold(tol.lstsq_rcond);
  cod.compute(R);
  return cod.rank() == R.cols();
}

/// The rows of `candidates` (in order) that x holds at their side, kept where independent of
/// `work` and of those kept before them, appended to `work`: the residual of a row's
/// projection off the span so far is the pivot the working factors' QR measures rank by.
inline void add_held_rows(const Mat& G, const Vec& lo, const Vec& hi, const Vec& x,
                          const std::vector<std::pair<Index, int>>& candidates, double slack,
                          const Tolerances& tol, ActiveSetWork& W, std::vector<Index>& work,
                          std::vector<int>& side, std::vector<bool>& in_work) {
  const Index nv = G.cols();
  Mat& basis = W.basis;  // orthonormal span of the working rows
  basis.resize(nv, nv);
  Index filled = 0;
  Vec& v = W.v;
  auto residual = [&](Index j) {
    v = G.row(j).transpose();
    for (int pass = 0; pass < 2; ++pass)  // twice: Gram–Schmidt keeps its orthogonality
      if (filled) {
        W.coef.noalias() = basis.leftCols(filled).transpose() * v;
        W.proj.noalias() = basis.leftCols(filled) * W.coef;
        v -= W.proj;
      }
  };
  for (Index j : work) {
    residual(j);
    const double nrm = v.norm();
    if (nrm > tol.working_rank && filled < nv) basis.col(filled++) = v / nrm;
  }
  Vec& Gx = W.Gx;
  Gx.noalias() = G * x;
  for (const auto& [j, s] : candidates) {
    if (filled == nv) break;
    const double target = s > 0 ? hi[j] : lo[j];
    if (!(std::abs(Gx[j] - target) <= slack)) continue;  // x does not hold it
    residual(j);
    const double nrm = v.norm();
    if (!(nrm > tol.working_rank)) continue;
    basis.col(filled++) = v / nrm;
    work.push_back(j);
    side[j] = s;
    in_work[j] = true;
  }
}


/// The primal active-set method of the reference executor
/// (hqp/executors/reference/lexicographic.py, active_set_qp), step for step:
/// minimum-norm subspace steps (the Hessian RᵀR is only semi-definite),
/// independent working sets, Bland's rule for entering and leaving rows.
///
/// `guess` (one side per row of G, or empty) is a warm start: the rows it
/// holds, with the equality rows, are tried first as the working set, and the
/// point they give is returned only if it meets the KKT conditions (primal
/// and dual feasible: a global optimum of the convex QP) and is the QP's only
/// optimum (warm_point; any optimum with `any_optimum`, for a caller that
/// then chooses among the optima by a rule of its own). Otherwise, where that
/// choice cannot change the answer (any optimum will do, or the cost is strictly
/// convex: one optimum), the method starts from the part of the guess it can
/// hold: the guessed point with its rows held when it meets every other row,
/// else x0 with the guessed rows x0 already holds, and removes the rows of wrong
/// multiplier sign one at a time as a cold start does. Elsewhere it starts cold
/// from x0 (the cold iteration chooses among the optima). The attempt counts as
/// one iteration.
///
/// The answer goes into `out` and every intermediate into W (the call site's scratch): a
/// call on a problem of the shape of the last one on W allocates nothing where it ends
/// at the warm point or in working sets of sizes W has seen.
inline void active_set_qp(const Mat& R, const Vec& b, const Mat& G_in, const Vec& lo_in,
                          const Vec& hi_in, const Vec& x0, const Tolerances& tol,
                          const Sides& guess, bool any_optimum, ActiveSetWork& W,
                          QpResult& out) {
  const Index nv = x0.size();
  Vec& x = W.x;
  x = x0;
  const double inf = std::numeric_limits<double>::infinity();
  Vec& norms = W.norms;
  norms.resize(G_in.rows());
  if (G_in.rows()) norms = G_in.rowwise().norm();
  const double big = std::max(1.0, norms.size() ? norms.maxCoeff() : 0.0);
  std::vector<Index>& kept = W.kept;
  kept.clear();
  for (Index i = 0; i < G_in.rows(); ++i)
    if (norms[i] > tol.zero_row * big && (std::isfinite(lo_in[i]) || std::isfinite(hi_in[i])))
      kept.push_back(i);
  const Index c = static_cast<Index>(kept.size());
  // The scale of x from the bounds as given: a row of tiny norm has a huge
  // normalised bound, which would loosen the step test by as much.
  double bound_max = 0.0;
  for (Index i : kept) {
    if (std::isfinite(lo_in[i])) bound_max = std::max(bound_max, std::abs(lo_in[i]));
    if (std::isfinite(hi_in[i])) bound_max = std::max(bound_max, std::abs(hi_in[i]));
  }
  Mat& G = W.G;
  Vec &lo = W.lo, &hi = W.hi;
  G.resize(c, nv);
  lo.resize(c);
  hi.resize(c);
  for (Index k = 0; k < c; ++k) {
    const Index i = kept[k];
    G.row(k) = G_in.row(i) / norms[i];
    lo[k] = lo_in[i] / norms[i];
    hi[k] = hi_in[i] / norms[i];
  }
  const int max_iter = tol.iterations_per_row * static_cast<int>(c + nv) + 100;
  std::vector<bool> &equality = W.equality, &finite_lo = W.finite_lo, &finite_hi = W.finite_hi;
  equality.assign(static_cast<size_t>(c), false);
  finite_lo.assign(static_cast<size_t>(c), false);
  finite_hi.assign(static_cast<size_t>(c), false);
  for (Index k = 0; k < c; ++k) {
    equality[k] = lo[k] == hi[k];
    finite_lo[k] = std::isfinite(lo[k]);
    finite_hi[k] = std::isfinite(hi[k]);
  }
  const double r_norm = R.size() ? R.norm() : 0.0;
  const double b_norm = b.norm();
  // Scaled by the iterate, not only the start: an ill-conditioned level's optimum can lie
  // 1e5 from it, where the rounding of p and of the multipliers grows with |x|.
  double x_scale = 1.0 + x.norm() + bound_max;
  double dual_scale = 1.0 + r_norm * (r_norm * x_scale + b_norm);
  std::vector<Index>& work = W.work;
  work.clear();
  std::vector<int>& side = W.side;  // −1 held at lo, +1 held at hi
  side.assign(static_cast<size_t>(c), 0);
  std::vector<bool>& in_work = W.in_work;
  in_work.assign(static_cast<size_t>(c), false);
  // Equality rows hold from the start (x0 meets them); keep an independent subset: each
  // row in turn where the rows kept with it have σ_min > independent_row. Where all of
  // them have it (E Eᵀ − independent_row·I positive definite: σ_min > 1e-5, far above the
  // Cholesky's rounding), every prefix has it too (interlacing): all are kept, no SVDs.
  std::vector<Index>& eq_rows = W.eq_rows;
  eq_rows.clear();
  for (Index j = 0; j < c; ++j)
    if (equality[j]) eq_rows.push_back(j);
  bool all_independent = eq_rows.size() <= 1;
  if (!all_independent && static_cast<Index>(eq_rows.size()) <= nv) {
    const Index ne = static_cast<Index>(eq_rows.size());
    W.E.resize(ne, nv);
    for (Index k = 0; k < ne; ++k) W.E.row(k) = G.row(eq_rows[static_cast<size_t>(k)]);
    W.gram.resize(ne, ne);
    W.gram.noalias() = W.E * W.E.transpose();
    W.gram.diagonal().array() -= tol.independent_row;
    all_independent = W.llt.compute(W.gram).info() == Eigen::Success;
  }
  for (Index j = 0; j < c; ++j) {
    if (!equality[j]) continue;
    if (all_independent || work.empty()) {  // a single row has unit norm: σ = 1
      work.push_back(j);
      in_work[j] = true;
      side[j] = 1;
      continue;
    }
    std::vector<Index> trial_rows = work;
    trial_rows.push_back(j);
    Vec s = singular_values(take_rows(G, trial_rows));
    if (s.size() && s.minCoeff() > tol.independent_row) {
      work.push_back(j);
      in_work[j] = true;
      side[j] = 1;
    }
  }
  auto finish = [&](Status status, int iterations, const std::vector<int>& sd) {
    out.x = x;
    out.status = status;
    out.iterations = iterations;
    out.working.assign(static_cast<size_t>(G_in.rows()), 0);
    for (Index k = 0; k < c; ++k)
      if (!equality[k]) out.working[static_cast<size_t>(kept[k])] = static_cast<std::int8_t>(sd[k]);
  };
  // The identity cost (the regularisation, the least-norm QPs): the step is the
  // projection of b − x on the working rows' kernel, with no least-squares solve.
  const bool identity = R.rows() == nv && R.cols() == nv && R.isIdentity(0.0);
  // The working rows' factors, kept while the working set does not change (a full step
  // is followed by a zero one at the same rows).
  bool factored = false;
  int spent = 0;
  if (static_cast<Index>(guess.size()) == G_in.rows()) {
    std::vector<Index>& trial = W.trial;
    trial = work;
    std::vector<int>& trial_side = W.trial_side;
    trial_side = side;
    std::vector<std::pair<Index, int>>& guessed = W.guessed;
    guessed.clear();
    for (Index k = 0; k < c; ++k) {
      const int g = guess[static_cast<size_t>(kept[k])];
      if (equality[k] || g == 0 || !(g > 0 ? finite_hi[k] : finite_lo[k])) continue;
      trial.push_back(k);
      trial_side[k] = g;
      guessed.emplace_back(k, g);
    }
    if (trial.size() > work.size()) {
      spent = 1;
      bool feasible = false;
      WorkingFactors& F = W.factors_of(trial.size(), nv);
      if (warm_point(R, b, G, lo, hi, trial, trial_side, equality, tol, dual_scale,
                     any_optimum, identity, F, W, out.x, feasible)) {
        x = out.x;
        finish(OPTIMAL, 1, trial_side);
        return;
      }
      if (any_optimum || strictly_convex(R, identity, tol, W.convex)) {
        if (feasible) {
          x = out.x;
          work = trial;
          side = trial_side;
          for (Index k : trial) in_work[k] = true;
          factored = true;  // F holds these rows' factors
        } else {
          // x0 meets its rows to rounding: a row it holds within that is held.
          const double slack = tol.feasibility * (1.0 + x.norm() + bound_max);
          add_held_rows(G, lo, hi, x, guessed, slack, tol, W, work, side, in_work);
        }
      }
    }
  }
  // The iteration's vectors, sized once.
  Vec &p = W.p, &residual = W.residual, &Rp = W.Rp, &grad = W.grad, &Gp = W.Gp, &Gx = W.Gx,
      &ratio = W.ratio;
  p.resize(nv);
  residual.resize(R.rows());
  Rp.resize(R.rows());
  grad.resize(nv);
  Gp.resize(c);
  Gx.resize(c);
  ratio.resize(c);
  std::vector<int>& dir = W.dir;
  dir.assign(static_cast<size_t>(c), 0);
  for (int it = 1 + spent; it <= max_iter + spent; ++it) {
    x_scale = 1.0 + x.norm() + bound_max;
    dual_scale = 1.0 + r_norm * (r_norm * x_scale + b_norm);
    WorkingFactors& F = W.factors_of(work.size(), nv);
    if (!factored) {
      F.factor(G, work, R, identity, tol, W.RQ);
      factored = true;
    }
    F.step(R, b, x, identity, p, residual, W.c, W.y);
    const double p_norm = p.norm();
    if (R.rows()) Rp.noalias() = R * p;
    // A step that changes the cost by no more than its rounding is zero too: along a tiny
    // singular value of R Y the least-squares step is rounding noise divided by it.
    if (p_norm <= tol.step * x_scale ||
        (R.rows() && Rp.norm() <= tol.step * (r_norm * x_scale + b_norm))) {
      if (work.empty()) return finish(OPTIMAL, it, side);
      if (identity) {
        grad = b - x;  // −∇
      } else {
        residual.noalias() = b - R * x;
        grad.noalias() = R.transpose() * residual;
      }
      F.multipliers(grad, tol, W.lam, W.c, W.y);
      const Vec& lam = W.lam;
      Index leaving = -1;
      for (size_t w = 0; w < work.size(); ++w) {
        const Index j = work[w];
        const double nu = side[j] * lam[static_cast<Index>(w)];
        if (!equality[j] && nu < -tol.dual * dual_scale && (leaving < 0 || j < leaving))
          leaving = j;  // Bland: the smallest index
      }
      if (leaving < 0) return finish(OPTIMAL, it, side);
      work.erase(std::find(work.begin(), work.end(), leaving));
      in_work[leaving] = false;
      side[leaving] = 0;
      factored = false;
      continue;
    }
    Gp.noalias() = G * p;
    Gx.noalias() = G * x;
    const double tol_dir = tol.direction * p_norm;
    ratio.setConstant(inf);
    std::fill(dir.begin(), dir.end(), 0);
    for (Index j = 0; j < c; ++j) {
      if (in_work[j]) continue;
      if (finite_hi[j] && Gp[j] > tol_dir) {
        ratio[j] = std::max(hi[j] - Gx[j], 0.0) / Gp[j];
        dir[j] = 1;
      } else if (finite_lo[j] && Gp[j] < -tol_dir) {
        ratio[j] = std::max(Gx[j] - lo[j], 0.0) / -Gp[j];
        dir[j] = -1;
      }
    }
    const double t = c ? ratio.minCoeff() : inf;
    if (t >= 1.0) {
      x += p;
      continue;
    }
    Index j = 0;
    while (!(ratio[j] <= t * (1.0 + tol.tie) + 1e-300)) ++j;  // Bland: the smallest tie
    x += t * p;
    work.push_back(j);
    in_work[j] = true;
    side[j] = dir[j];
    factored = false;
  }
  finish(ITERATION_LIMIT, max_iter + spent, side);
}

/// active_set_qp on scratch of its own (a one-off call: it allocates as it goes).
inline QpResult active_set_qp(const Mat& R, const Vec& b, const Mat& G_in, const Vec& lo_in,
                              const Vec& hi_in, const Vec& x0, const Tolerances& tol,
                              const Sides& guess = {}, bool any_optimum = false) {
  ActiveSetWork W;
  QpResult out;
  active_set_qp(R, b, G_in, lo_in, hi_in, x0, tol, guess, any_optimum, W, out);
  return out;
}

}  // namespace hqp_native
