// The step's small per-call arithmetic outside the cascade: the joint step
// bounds (hqp/limits.py, StepBounds) and the error and Jacobian rows of the
// translation, orientation and gaze tasks (tasks/_kernels.py). Each reads and
// writes strided views, so the tasks write straight into the step's rows.
#pragma once

#include <algorithm>
#include <cmath>
#include <cstdint>

namespace hqp_native {

/// A strided view of a float64 (or int64) array: v(i) / v(i, j).
template <typename T>
struct View1 {
  T* data;
  std::int64_t stride, size;
  T& operator()(std::int64_t i) const { return data[i * stride]; }
};

template <typename T>
struct View2 {
  T* data;
  std::int64_t s0, s1, rows, cols;
  T& operator()(std::int64_t i, std::int64_t j) const { return data[i * s0 + j * s1]; }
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

/// p − target of a point fixed in a frame, and its Jacobian ṗ = v_o + ω × (R offset).
inline void point_terms(View2<const double> pose, View1<const double> offset,
                        View1<const double> target, View2<const double> J6, View1<double> e,
                        View2<double> J) {
  double arm[3];
  for (int i = 0; i < 3; ++i) {
    arm[i] = pose(i, 0) * offset(0) + pose(i, 1) * offset(1) + pose(i, 2) * offset(2);
    e(i) = pose(i, 3) + arm[i] - target(i);
  }
  const double ax = arm[0], ay = arm[1], az = arm[2];
  for (std::int64_t c = 0; c < J6.cols; ++c) {
    const double wx = J6(3, c), wy = J6(4, c), wz = J6(5, c);
    J(0, c) = J6(0, c) + wy * az - wz * ay;
    J(1, c) = J6(1, c) + wz * ax - wx * az;
    J(2, c) = J6(2, c) + wx * ay - wy * ax;
  }
}

/// e = Rd e_local and J = Rd Jlog J_ω,local (the world rotation-vector error).
inline void orientation_terms(View2<const double> Rd, View1<const double> e_local,
                              View2<const double> Jlog, View2<const double> J_local,
                              View1<double> e, View2<double> J) {
  double M[3][3];  // Rd Jlog
  for (int i = 0; i < 3; ++i) {
    double acc = 0.0;
    for (int k = 0; k < 3; ++k) acc += Rd(i, k) * e_local(k);
    e(i) = acc;
    for (int j = 0; j < 3; ++j) {
      acc = 0.0;
      for (int k = 0; k < 3; ++k) acc += Rd(i, k) * Jlog(k, j);
      M[i][j] = acc;
    }
  }
  for (int i = 0; i < 3; ++i)
    for (std::int64_t c = 0; c < J_local.cols; ++c)
      J(i, c) = M[i][0] * J_local(3, c) + M[i][1] * J_local(4, c) + M[i][2] * J_local(5, c);
}

/// The gaze error and Jacobian (tasks.gaze.Gaze); returns the eye-to-target
/// distance [m], below 1e-9 without filling the outputs (the caller raises).
inline double gaze_terms(View2<const double> pose, View1<const double> target,
                         View2<const double> J_local, View2<const double> basis,
                         View1<const double> lateral, double roll, bool look_at,
                         View1<double> e, View2<double> J) {
  const double d0 = target(0) - pose(0, 3), d1 = target(1) - pose(1, 3),
               d2 = target(2) - pose(2, 3);
  double v[3];  // Rᵀ (target − origin): the target in head coordinates
  for (int i = 0; i < 3; ++i) v[i] = pose(0, i) * d0 + pose(1, i) * d1 + pose(2, i) * d2;
  const double dist = std::sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]);
  if (dist < 1e-9) return dist;
  double n[3];
  for (int i = 0; i < 3; ++i) n[i] = v[i] / dist;
  for (int i = 0; i < 2; ++i) e(i) = basis(i, 0) * n[0] + basis(i, 1) * n[1] + basis(i, 2) * n[2];
  // dv = [v]× ω_local − v_local; dn = (I − n nᵀ) dv / |v|; J = basis dn.
  double b0[3], b1[3];
  const double s0 = e(0), s1 = e(1);
  for (int i = 0; i < 3; ++i) {
    b0[i] = (basis(0, i) - s0 * n[i]) / dist;
    b1[i] = (basis(1, i) - s1 * n[i]) / dist;
  }
  double g[3] = {0.0, 0.0, 0.0};
  if (look_at) {
    double lw[3];  // R lateral
    for (int i = 0; i < 3; ++i)
      lw[i] = pose(i, 0) * lateral(0) + pose(i, 1) * lateral(1) + pose(i, 2) * lateral(2);
    e(2) = lw[2] - roll;
    // d(R l)_z = (ω_world × R l)_z with ω_world = R ω_local: the row is gᵀ ω_local
    // with g = Rᵀ (l_y, −l_x, 0).
    for (int i = 0; i < 3; ++i) g[i] = pose(0, i) * lw[1] - pose(1, i) * lw[0];
  }
  for (std::int64_t c = 0; c < J_local.cols; ++c) {
    const double wx = J_local(3, c), wy = J_local(4, c), wz = J_local(5, c);
    const double dv0 = v[1] * wz - v[2] * wy - J_local(0, c);
    const double dv1 = v[2] * wx - v[0] * wz - J_local(1, c);
    const double dv2 = v[0] * wy - v[1] * wx - J_local(2, c);
    J(0, c) = b0[0] * dv0 + b0[1] * dv1 + b0[2] * dv2;
    J(1, c) = b1[0] * dv0 + b1[1] * dv1 + b1[2] * dv2;
    if (look_at) J(2, c) = g[0] * wx + g[1] * wy + g[2] * wz;
  }
  return dist;
}

}  // namespace hqp_native
