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
struct WorkingFactors {
  Mat Gw;
  Eigen::ColPivHouseholderQR<Mat> qr;
  Eigen::CompleteOrthogonalDecomposition<Mat> cod;
  Index rank = 0;  ///< of Gw (pivots |R_ii| > working_rank, non-increasing under the pivoting)

  void factor(const Mat& G, const std::vector<Index>& work, const Mat& R, bool identity,
              const Tolerances& tol) {
    const Index nv = G.cols(), w = static_cast<Index>(work.size());
    Gw = take_rows(G, work);
    rank = 0;
    if (w) {
      qr.compute(Gw.transpose());
      const Mat& QR = qr.matrixQR();
      for (Index i = 0; i < std::min(w, nv); ++i) rank += std::abs(QR(i, i)) > tol.working_rank;
    }
    if (!identity && rank < nv && R.rows()) {
      cod.setThreshold(tol.lstsq_rcond);
      if (w) {
        Mat RQ = R;
        RQ.applyOnTheRight(qr.householderQ());
        cod.compute(RQ.rightCols(nv - rank));
      } else {
        cod.compute(R);
      }
    }
  }

  /// The minimum-norm step t = Y (R Y)⁺ (b − R x) in the kernel (Y Yᵀ (b − x) for R = I),
  /// into t (nv,); `residual` is scratch of R's rows.
  void step(const Mat& R, const Vec& b, const Vec& x, bool identity, Vec& t,
            Vec& residual) const {
    const Index nv = x.size(), w = Gw.rows();
    if (rank == nv || !R.rows()) {
      t.setZero();
      return;
    }
    if (identity) {
      t = b - x;
      if (!w) return;
      t.applyOnTheLeft(qr.householderQ().adjoint());
      t.head(rank).setZero();
    } else {
      residual.noalias() = b - R * x;
      if (!w) {
        t = cod.solve(residual);
        return;
      }
      t.head(rank).setZero();
      t.tail(nv - rank) = cod.solve(residual);
    }
    t.applyOnTheLeft(qr.householderQ());
  }

  /// The multipliers λ = (Gwᵀ)⁺ g: from the QR of Gwᵀ when the rows are independent (the
  /// active set keeps them so), else the minimum-norm least-squares solution.
  Vec multipliers(const Vec& g, const Tolerances& tol) const {
    const Index w = Gw.rows();
    if (rank == w && qr.rank() == w) return qr.solve(g);
    return min_norm_solve(Gw.transpose(), g, tol.lstsq_rcond);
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
/// sign.
inline bool warm_point(const Mat& R, const Vec& b, const Mat& G, const Vec& lo, const Vec& hi,
                       const std::vector<Index>& work, const std::vector<int>& side,
                       const std::vector<bool>& equality, const Tolerances& tol,
                       double dual_scale, bool any_optimum, bool identity, WorkingFactors& F,
                       Vec& x, bool& feasible) {
  const Index nv = G.cols(), w = static_cast<Index>(work.size());
  feasible = false;
  if (w > nv) return false;
  // The working factors of the held rows (F keeps them for the iteration that may follow).
  F.factor(G, work, R, identity, tol);
  if (F.rank < w) return false;
  const auto R1 = F.qr.matrixQR().topLeftCorner(w, w);
  if (R1.diagonal().cwiseAbs().minCoeff() <= tol.independent_row) return false;
  Vec t(w);
  for (Index k = 0; k < w; ++k) {
    const Index j = work[k];
    t[k] = side[j] > 0 ? hi[j] : lo[j];
  }
  // Gwᵀ P = Q R: the least-norm x with Gw x = t is Q (R₁⁻ᵀ Pᵀ t, 0).
  Vec xw = Vec::Zero(nv);
  xw.head(w) = R1.transpose().triangularView<Eigen::Lower>().solve(
      F.qr.colsPermutation().transpose() * t);
  xw.applyOnTheLeft(F.qr.householderQ());
  const bool flat_kernel = w < nv && !identity &&
                           (!R.rows() || F.cod.rank() < nv - w);  // free directions of no cost
  if (flat_kernel && !any_optimum) return false;  // not the only optimum
  if (w < nv && R.rows()) {
    // The cost's minimum-norm optimum in the held rows' kernel: the KKT test below accepts
    // or rejects the point, so it need not match the cold path's rounding.
    Vec p(nv), residual(R.rows());
    F.step(R, b, xw, identity, p, residual);
    xw += p;
  }
  // The rows it does not hold must be met exactly, as the cold iterates meet them: the
  // levels below start from this point and accept only rounding on the rows they carry.
  const Vec Gx = G * xw;
  std::vector<bool> held(static_cast<size_t>(G.rows()), false);
  for (Index j : work) held[static_cast<size_t>(j)] = true;
  x = xw;
  for (Index j = 0; j < G.rows(); ++j)
    if (!held[static_cast<size_t>(j)] && !(Gx[j] >= lo[j] && Gx[j] <= hi[j])) return false;
  feasible = true;
  const Vec grad = identity ? Vec(xw - b) : Vec(R.transpose() * (R * xw - b));
  const Vec lam = F.multipliers(-grad, tol);
  // Stationarity over the whole space (the held rows' span must hold −grad).
  if ((F.Gw.transpose() * lam + grad).norm() > tol.dual * dual_scale) return false;
  std::vector<Index> strict;  // held rows whose multiplier is not zero, and the equalities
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
inline bool strictly_convex(const Mat& R, bool identity, const Tolerances& tol) {
  if (identity) return true;
  if (R.rows() < R.cols()) return false;
  return cod_of(R, tol.lstsq_rcond).rank() == R.cols();
}

/// The rows of `candidates` (in order) that x holds at their side, kept where independent of
/// `work` and of those kept before them, appended to `work`: the residual of a row's
/// projection off the span so far is the pivot the working factors' QR measures rank by.
inline void add_held_rows(const Mat& G, const Vec& lo, const Vec& hi, const Vec& x,
                          const std::vector<std::pair<Index, int>>& candidates, double slack,
                          const Tolerances& tol, std::vector<Index>& work,
                          std::vector<int>& side, std::vector<bool>& in_work) {
  const Index nv = G.cols();
  Mat basis(nv, nv);  // orthonormal span of the working rows
  Index filled = 0;
  auto residual = [&](Index j) {
    Vec v = G.row(j).transpose();
    for (int pass = 0; pass < 2; ++pass)  // twice: Gram–Schmidt keeps its orthogonality
      if (filled) v -= basis.leftCols(filled) * (basis.leftCols(filled).transpose() * v);
    return v;
  };
  for (Index j : work) {
    Vec v = residual(j);
    const double nrm = v.norm();
    if (nrm > tol.working_rank && filled < nv) basis.col(filled++) = v / nrm;
  }
  const Vec Gx = G * x;
  for (const auto& [j, s] : candidates) {
    if (filled == nv) break;
    const double target = s > 0 ? hi[j] : lo[j];
    if (!(std::abs(Gx[j] - target) <= slack)) continue;  // x does not hold it
    Vec v = residual(j);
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
inline QpResult active_set_qp(const Mat& R, const Vec& b, const Mat& G_in, const Vec& lo_in,
                              const Vec& hi_in, const Vec& x0, const Tolerances& tol,
                              const Sides& guess = {}, bool any_optimum = false) {
  const Index nv = x0.size();
  Vec x = x0;
  const double inf = std::numeric_limits<double>::infinity();
  Vec norms = G_in.rows() ? Vec(G_in.rowwise().norm()) : Vec::Zero(0);
  const double big = std::max(1.0, norms.size() ? norms.maxCoeff() : 0.0);
  std::vector<Index> kept;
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
  Mat G(c, nv);
  Vec lo(c), hi(c);
  for (Index k = 0; k < c; ++k) {
    const Index i = kept[k];
    G.row(k) = G_in.row(i) / norms[i];
    lo[k] = lo_in[i] / norms[i];
    hi[k] = hi_in[i] / norms[i];
  }
  const int max_iter = tol.iterations_per_row * static_cast<int>(c + nv) + 100;
  std::vector<bool> equality(c), finite_lo(c), finite_hi(c);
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
  std::vector<Index> work;
  std::vector<int> side(c, 0);  // −1 held at lo, +1 held at hi
  std::vector<bool> in_work(c, false);
  // Equality rows hold from the start (x0 meets them); keep an independent subset: each
  // row in turn where the rows kept with it have σ_min > independent_row. Where all of
  // them have it (E Eᵀ − independent_row·I positive definite: σ_min > 1e-5, far above the
  // Cholesky's rounding), every prefix has it too (interlacing): all are kept, no SVDs.
  std::vector<Index> eq_rows;
  for (Index j = 0; j < c; ++j)
    if (equality[j]) eq_rows.push_back(j);
  bool all_independent = eq_rows.size() <= 1;
  if (!all_independent && static_cast<Index>(eq_rows.size()) <= nv) {
    const Mat E = take_rows(G, eq_rows);
    Mat gram = E * E.transpose();
    gram.diagonal().array() -= tol.independent_row;
    all_independent = Eigen::LLT<Mat>(gram).info() == Eigen::Success;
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
  auto working_of = [&](const std::vector<int>& sd) {
    Sides out(static_cast<size_t>(G_in.rows()), 0);
    for (Index k = 0; k < c; ++k)
      if (!equality[k]) out[static_cast<size_t>(kept[k])] = static_cast<std::int8_t>(sd[k]);
    return out;
  };
  // The identity cost (the regularisation, the least-norm QPs): the step is the
  // projection of b − x on the working rows' kernel, with no least-squares solve.
  const bool identity = R.rows() == nv && R.cols() == nv && R.isIdentity(0.0);
  // The working rows' factors, kept while the working set does not change (a full step
  // is followed by a zero one at the same rows).
  WorkingFactors F;
  bool factored = false;
  int spent = 0;
  if (static_cast<Index>(guess.size()) == G_in.rows()) {
    std::vector<Index> trial = work;
    std::vector<int> trial_side = side;
    std::vector<std::pair<Index, int>> guessed;
    for (Index k = 0; k < c; ++k) {
      const int g = guess[static_cast<size_t>(kept[k])];
      if (equality[k] || g == 0 || !(g > 0 ? finite_hi[k] : finite_lo[k])) continue;
      trial.push_back(k);
      trial_side[k] = g;
      guessed.emplace_back(k, g);
    }
    if (trial.size() > work.size()) {
      spent = 1;
      Vec x_w;
      bool feasible = false;
      if (warm_point(R, b, G, lo, hi, trial, trial_side, equality, tol, dual_scale,
                     any_optimum, identity, F, x_w, feasible))
        return {x_w, OPTIMAL, 1, working_of(trial_side)};
      if (any_optimum || strictly_convex(R, identity, tol)) {
        if (feasible) {
          x = x_w;
          work = trial;
          side = trial_side;
          for (Index k : trial) in_work[k] = true;
          factored = true;  // F holds these rows' factors
        } else {
          // x0 meets its rows to rounding: a row it holds within that is held.
          const double slack = tol.feasibility * (1.0 + x.norm() + bound_max);
          add_held_rows(G, lo, hi, x, guessed, slack, tol, work, side, in_work);
        }
      }
    }
  }
  // The iteration's vectors, sized once.
  Vec p(nv), residual(R.rows()), Rp(R.rows()), grad(nv), Gp(c), Gx(c), ratio(c);
  std::vector<int> dir(static_cast<size_t>(c));
  for (int it = 1 + spent; it <= max_iter + spent; ++it) {
    x_scale = 1.0 + x.norm() + bound_max;
    dual_scale = 1.0 + r_norm * (r_norm * x_scale + b_norm);
    if (!factored) {
      F.factor(G, work, R, identity, tol);
      factored = true;
    }
    F.step(R, b, x, identity, p, residual);
    const double p_norm = p.norm();
    if (R.rows()) Rp.noalias() = R * p;
    // A step that changes the cost by no more than its rounding is zero too: along a tiny
    // singular value of R Y the least-squares step is rounding noise divided by it.
    if (p_norm <= tol.step * x_scale ||
        (R.rows() && Rp.norm() <= tol.step * (r_norm * x_scale + b_norm))) {
      if (work.empty()) return {x, OPTIMAL, it, working_of(side)};
      if (identity) {
        grad = b - x;  // −∇
      } else {
        residual.noalias() = b - R * x;
        grad.noalias() = R.transpose() * residual;
      }
      const Vec lam = F.multipliers(grad, tol);
      Index leaving = -1;
      for (size_t w = 0; w < work.size(); ++w) {
        const Index j = work[w];
        const double nu = side[j] * lam[static_cast<Index>(w)];
        if (!equality[j] && nu < -tol.dual * dual_scale && (leaving < 0 || j < leaving))
          leaving = j;  // Bland: the smallest index
      }
      if (leaving < 0) return {x, OPTIMAL, it, working_of(side)};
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
  return {x, ITERATION_LIMIT, max_iter + spent, working_of(side)};
}

}  // namespace hqp_native
