// The step's per-call arithmetic outside the cascade: the joint step bounds
// (hqp/limits.py, StepBounds), on strided views of the caller's arrays.
#pragma once

#include <algorithm>
#include <cmath>
#include <cstdint>

namespace hqp_native {

/// A strided view of a float64 (or int64) vector.
template <typename T>
struct View1 {
  T* data;
  std::int64_t stride, size;
  T& operator()(std::int64_t i) const { return data[i * stride]; }
};

/// The largest step toward a limit d away from which a stop within d remains
/// possible (hqp.limits.braking_step): 2d / (1/2 + sqrt(1/4 + 2d/A')).
inline double braking_step(double d, double decel) {
  return 2.0 * d / (0.5 + std::sqrt(0.25 + 2.0 * d / decel));
}

/// Step bounds per dof, the rules of hqp.StepBounds (see hqp.limits.step_bounds).
inline void step_bounds(View1<const double> q, View1<const std::int64_t> q_index,
                        View1<const double> q_min, View1<const double> q_max, double gain,
                        View1<const double> step_max, View1<const double> prev,
                        View1<const double> accel_max, bool use_prev,
                        View1<const double> brake_decel, double* lo, double* hi) {
  for (std::int64_t j = 0; j < q_index.size; ++j) {
    const double s = step_max(j);
    double lo_j = -s, hi_j = s;
    double hard_lo = -s, hard_hi = s;  // what the acceleration bound may not cross
    const std::int64_t iq = q_index(j);
    if (iq >= 0) {
      const double qj = q(iq);
      const bool brake = std::isfinite(brake_decel(j));
      if (std::isfinite(q_min(j))) {
        const double d = qj - q_min(j);
        lo_j = std::max(lo_j, gain * -d);
        hard_lo = std::max(hard_lo, std::min(-d, 0.0));
        if (brake && d > 0.0) lo_j = std::max(lo_j, -braking_step(d, brake_decel(j)));
      }
      if (std::isfinite(q_max(j))) {
        const double d = q_max(j) - qj;
        hi_j = std::min(hi_j, gain * d);
        hard_hi = std::min(hard_hi, std::max(d, 0.0));
        if (brake && d > 0.0) hi_j = std::min(hi_j, braking_step(d, brake_decel(j)));
      }
      if (lo_j > hi_j) {
        // Outside the range with a speed bound too small for the pull-back:
        // the fastest move back toward the range.
        lo_j = hi_j = qj < q_min(j) ? s : -s;
      }
      hard_lo = std::min(hard_lo, lo_j);
      hard_hi = std::max(hard_hi, hi_j);
    }
    if (use_prev) {
      const double a_lo = prev(j) - accel_max(j), a_hi = prev(j) + accel_max(j);
      if (a_hi < lo_j) {  // acceleration wins over position, within the hard box
        lo_j = hi_j = std::min(std::max(a_hi, hard_lo), hard_hi);
      } else if (a_lo > hi_j) {
        lo_j = hi_j = std::max(std::min(a_lo, hard_hi), hard_lo);
      } else {
        lo_j = std::max(lo_j, a_lo);
        hi_j = std::min(hi_j, a_hi);
      }
    }
    lo[j] = lo_j;
    hi[j] = hi_j;
  }
}

}  // namespace hqp_native
