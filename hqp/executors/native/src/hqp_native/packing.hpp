// A cascade's Solution and warm start in flat arrays: the layout both bindings hand to
// Python (hqp/executors/native/run.py reads it, for solve_hqp and the fused step alike).
#pragma once

#include <algorithm>
#include <cstdint>
#include <utility>
#include <vector>

#include "hqp_native/cascade.hpp"

namespace hqp_native {

using IntVec = Eigen::Matrix<std::int32_t, Eigen::Dynamic, 1>;

/// The report numbers in two arrays: reals = residual (k+1), every level's σ, every
/// level's α²; ints = rank, status, iterations, σ count (k+1 each), the sides (k+1, n)
/// row-major, the working-set sizes (k+1) and the working sets in a row.
inline std::pair<Vec, IntVec> pack(const Solution& s) {
  const Index k1 = static_cast<Index>(s.rank.size());
  Index ns = 0, nw = 0;
  for (const Vec& v : s.sigma) ns += v.size();
  for (const Sides& w : s.working) nw += static_cast<Index>(w.size());
  Vec reals(static_cast<Index>(s.residual.size()) + 2 * ns);
  Index at = 0;
  for (double r : s.residual) reals[at++] = r;
  for (const Vec& v : s.sigma) { reals.segment(at, v.size()) = v; at += v.size(); }
  for (const Vec& v : s.alpha2) { reals.segment(at, v.size()) = v; at += v.size(); }
  IntVec ints(5 * k1 + s.sides.size() + nw);
  at = 0;
  for (int v : s.rank) ints[at++] = v;
  for (int v : s.status) ints[at++] = v;
  for (int v : s.iterations) ints[at++] = v;
  for (const Vec& v : s.sigma) ints[at++] = static_cast<std::int32_t>(v.size());
  for (Index r = 0; r < s.sides.rows(); ++r)
    for (Index c = 0; c < s.sides.cols(); ++c) ints[at++] = s.sides(r, c);
  for (const Sides& w : s.working) ints[at++] = static_cast<std::int32_t>(w.size());
  for (const Sides& w : s.working)
    for (std::int8_t v : w) ints[at++] = v;
  return {std::move(reals), std::move(ints)};
}

/// The warm start of (working, lengths) (NativeWarmStart: k + 1 working-set sizes, their
/// sides in a row), or none when it is not this problem's.
template <typename W, typename L>
std::vector<Sides> guess_of(const W& working, const L& lengths, Index k) {
  std::vector<Sides> guess;
  if (lengths.size() != k + 1 || (lengths.array() < 0).any() ||
      lengths.template cast<Index>().sum() != working.size())
    return guess;
  Index at = 0;
  for (Index i = 0; i <= k; ++i) {
    Sides g(static_cast<size_t>(lengths[i]));
    for (Index j = 0; j < lengths[i]; ++j)
      g[static_cast<size_t>(j)] = static_cast<std::int8_t>(std::clamp(working[at + j], -1, 1));
    at += lengths[i];
    guess.push_back(std::move(g));
  }
  return guess;
}

}  // namespace hqp_native
