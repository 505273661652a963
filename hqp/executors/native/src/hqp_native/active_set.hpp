// An exact primal active-set method for min ½‖R x − b‖² s.t. lo ≤ G x ≤ hi.
#pragma once

#include <algorithm>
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
};

/// The primal active-set method of the reference executor
/// (hqp/executors/reference/lexicographic.py, active_set_qp), step for step:
/// minimum-norm subspace steps (the Hessian RᵀR is only semi-definite),
/// independent working sets, Bland's rule for entering and leaving rows.
inline QpResult active_set_qp(const Mat& R, const Vec& b, const Mat& G_in, const Vec& lo_in,
                              const Vec& hi_in, const Vec& x0, const Tolerances& tol) {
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
  double bound_max = 0.0;
  for (Index k = 0; k < c; ++k) {
    equality[k] = lo[k] == hi[k];
    finite_lo[k] = std::isfinite(lo[k]);
    finite_hi[k] = std::isfinite(hi[k]);
    if (finite_lo[k]) bound_max = std::max(bound_max, std::abs(lo[k]));
    if (finite_hi[k]) bound_max = std::max(bound_max, std::abs(hi[k]));
  }
  const double x_scale = 1.0 + x.norm() + bound_max;
  const double r_norm = R.size() ? R.norm() : 0.0;
  const double dual_scale = 1.0 + r_norm * (r_norm * x_scale + b.norm());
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
  for (int it = 1; it <= max_iter; ++it) {
    Mat Gw(0, nv), Y;
    if (!work.empty()) {
      Gw = take_rows(G, work);
      Svd f = thin_svd(Gw);
      Y = complement(f.V.leftCols(count_above(f.s, tol.working_rank)));
    } else {
      Y = Mat::Identity(nv, nv);
    }
    Vec p = Vec::Zero(nv);
    if (Y.cols() && R.rows()) p = Y * lstsq(R * Y, b - R * x, tol.lstsq_rcond);
    const double p_norm = p.norm();
    if (p_norm <= tol.step * x_scale) {
      if (work.empty()) return {x, OPTIMAL, it};
      const Vec grad = R.transpose() * (R * x - b);
      const Vec lam = lstsq(Gw.transpose(), -grad, tol.lstsq_rcond);
      Index leaving = -1;
      for (size_t w = 0; w < work.size(); ++w) {
        const Index j = work[w];
        const double nu = side[j] * lam[static_cast<Index>(w)];
        if (!equality[j] && nu < -tol.dual * dual_scale && (leaving < 0 || j < leaving))
          leaving = j;  // Bland: the smallest index
      }
      if (leaving < 0) return {x, OPTIMAL, it};
      work.erase(std::find(work.begin(), work.end(), leaving));
      in_work[leaving] = false;
      side[leaving] = 0;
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
  }
  return {x, ITERATION_LIMIT, max_iter};
}

}  // namespace hqp_native
