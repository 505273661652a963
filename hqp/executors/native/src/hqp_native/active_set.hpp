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

/// The optimum of min ½‖R x − b‖² with the rows `work` of G held at their
/// sides (minimum-norm in the subspace they leave), if it is a KKT point of
/// the whole QP (every other row within its bounds, no held inequality
/// pulling away from its bound) and the QP's only optimum. False (x unset)
/// otherwise or for dependent rows.
///
/// Uniqueness: R has full column rank on the kernel of the rows held with a
/// nonzero multiplier (and the equality rows). Then every feasible direction
/// either leaves a row whose multiplier makes the cost grow or has curvature.
/// Where the optimum is not unique (a level's inequality rows leave directions
/// of zero cost), the point chosen decides what the levels below measure their
/// damped step from, so only the cold iteration may choose it: a warm start
/// must not change the answer.
inline bool warm_point(const Mat& R, const Vec& b, const Mat& G, const Vec& lo, const Vec& hi,
                       const std::vector<Index>& work, const std::vector<int>& side,
                       const std::vector<bool>& equality, const Tolerances& tol,
                       double dual_scale, bool any_optimum, Vec& x) {
  const Index nv = G.cols(), w = static_cast<Index>(work.size());
  if (w > nv) return false;
  const Mat Gw = take_rows(G, work);
  Svd f = thin_svd(Gw);
  if (f.s.size() < w || f.s.minCoeff() <= tol.independent_row) return false;
  Vec t(w);
  for (Index k = 0; k < w; ++k) {
    const Index j = work[k];
    t[k] = side[j] > 0 ? hi[j] : lo[j];
  }
  // Gw = U s Vᵀ with full row rank: x_p = V s⁻¹ Uᵀ t meets the held rows.
  Vec xw = f.V * (f.U.transpose() * t).cwiseQuotient(f.s);
  const Mat Y = complement(f.V);
  if (Y.cols() && !R.rows() && !any_optimum) return false;  // every free direction is flat
  if (Y.cols() && R.rows()) {
    // A rank-revealing QR, not an SVD: the KKT test below accepts or rejects the point,
    // so this solve need not match the cold path's rounding, only be a least-squares one.
    const auto cod = cod_of(R * Y, tol.lstsq_rcond);
    if (!any_optimum && cod.rank() < Y.cols()) return false;  // flat: not the only optimum
    xw += Y * cod.solve(b - R * xw);
  }
  // The rows it does not hold must be met exactly, as the cold iterates meet them: the
  // levels below start from this point and accept only rounding on the rows they carry.
  const Vec Gx = G * xw;
  std::vector<bool> held(static_cast<size_t>(G.rows()), false);
  for (Index j : work) held[static_cast<size_t>(j)] = true;
  for (Index j = 0; j < G.rows(); ++j)
    if (!held[static_cast<size_t>(j)] && !(Gx[j] >= lo[j] && Gx[j] <= hi[j])) return false;
  const Vec grad = R.transpose() * (R * xw - b);
  const Vec lam = f.U * (f.V.transpose() * -grad).cwiseQuotient(f.s);
  // Stationarity over the whole space (the held rows' span must hold −grad).
  if ((Gw.transpose() * lam + grad).norm() > tol.dual * dual_scale) return false;
  std::vector<Index> strict;  // held rows whose multiplier is not zero, and the equalities
  for (Index k = 0; k < w; ++k) {
    const Index j = work[k];
    if (!equality[j] && side[j] * lam[k] < -tol.dual * dual_scale) return false;
    if (equality[j] || side[j] * lam[k] > tol.dual * dual_scale) strict.push_back(j);
  }
  if (!any_optimum && static_cast<Index>(strict.size()) < w) {
    // A held row with a zero multiplier may be left at no first-order cost: the optimum
    // is unique only if R has full column rank on the kernel of the other held rows.
    const Mat Ys = complement(thin_svd(take_rows(G, strict)).V);
    if (Ys.cols()) {
      if (!R.rows()) return false;
      const auto cod = cod_of(R * Ys, tol.lstsq_rcond);
      if (cod.rank() < Ys.cols()) return false;
    }
  }
  x = xw;
  return true;
}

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

  /// The minimum-norm step p = Y (R Y)⁺ (b − R x) in the kernel (Y Yᵀ (b − x) for R = I).
  Vec step(const Mat& R, const Vec& b, const Vec& x, bool identity) const {
    const Index nv = x.size(), w = Gw.rows();
    if (rank == nv || !R.rows()) return Vec::Zero(nv);
    Vec t(nv);
    if (identity) {
      t = b - x;
      if (!w) return t;
      t.applyOnTheLeft(qr.householderQ().adjoint());
      t.head(rank).setZero();
    } else {
      const Vec v = cod.solve(b - R * x);
      if (!w) return v;
      t.head(rank).setZero();
      t.tail(nv - rank) = v;
    }
    t.applyOnTheLeft(qr.householderQ());
    return t;
  }

  /// The multipliers λ = (Gwᵀ)⁺ g: from the QR of Gwᵀ when the rows are independent (the
  /// active set keeps them so), else the minimum-norm least-squares solution.
  Vec multipliers(const Vec& g, const Tolerances& tol) const {
    const Index w = Gw.rows();
    if (rank == w && qr.rank() == w) return qr.solve(g);
    return min_norm_solve(Gw.transpose(), g, tol.lstsq_rcond);
  }
};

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
/// then chooses among the optima by a rule of its own); otherwise the method
/// starts cold from x0. That attempt counts as one iteration.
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
  // Equality rows hold from the start (x0 meets them); keep an independent subset.
  for (Index j = 0; j < c; ++j) {
    if (!equality[j]) continue;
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
  int spent = 0;
  if (static_cast<Index>(guess.size()) == G_in.rows()) {
    std::vector<Index> trial = work;
    std::vector<int> trial_side = side;
    for (Index k = 0; k < c; ++k) {
      const int g = guess[static_cast<size_t>(kept[k])];
      if (equality[k] || g == 0 || !(g > 0 ? finite_hi[k] : finite_lo[k])) continue;
      trial.push_back(k);
      trial_side[k] = g;
    }
    if (trial.size() > work.size()) {
      spent = 1;
      Vec x_w;
      if (warm_point(R, b, G, lo, hi, trial, trial_side, equality, tol, dual_scale,
                     any_optimum, x_w))
        return {x_w, OPTIMAL, 1, working_of(trial_side)};
    }
  }
  // The identity cost (the regularisation, the least-norm QPs): the step is the
  // projection of b − x on the working rows' kernel, with no least-squares solve.
  const bool identity = R.rows() == nv && R.cols() == nv && R.isIdentity(0.0);
  // The working rows' factors, kept while the working set does not change (a full step
  // is followed by a zero one at the same rows).
  WorkingFactors F;
  bool factored = false;
  for (int it = 1 + spent; it <= max_iter + spent; ++it) {
    x_scale = 1.0 + x.norm() + bound_max;
    dual_scale = 1.0 + r_norm * (r_norm * x_scale + b_norm);
    if (!factored) {
      F.factor(G, work, R, identity, tol);
      factored = true;
    }
    const Mat& Gw = F.Gw;
    const Vec p = F.step(R, b, x, identity);
    const double p_norm = p.norm();
    // A step that changes the cost by no more than its rounding is zero too: along a tiny
    // singular value of R Y the least-squares step is rounding noise divided by it.
    if (p_norm <= tol.step * x_scale ||
        (R.rows() && (R * p).norm() <= tol.step * (r_norm * x_scale + b_norm))) {
      if (work.empty()) return {x, OPTIMAL, it, working_of(side)};
      const Vec grad = identity ? Vec(x - b) : Vec(R.transpose() * (R * x - b));
      const Vec lam = F.multipliers(-grad, tol);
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
    const Vec Gp = G * p, Gx = G * x;
    const double tol_dir = tol.direction * p_norm;
    Vec ratio = Vec::Constant(c, inf);
    std::vector<int> dir(c, 0);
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
