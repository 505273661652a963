// The Python binding of the native executor: arrays in, report numbers out.
// Python validates; the computation runs with the GIL released.
#include <nanobind/eigen/dense.h>
#include <nanobind/nanobind.h>
#include <nanobind/stl/string.h>
#include <nanobind/stl/tuple.h>
#include <nanobind/stl/vector.h>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <thread>

#include "hqp_native/cascade.hpp"

namespace nb = nanobind;
using namespace hqp_native;

namespace {

Problem make_problem(const Mat& J, const Vec& dx, const std::vector<Index>& offsets,
                     const Vec& row_lower, const Vec& row_upper,
                     const std::vector<int>& profile, const Vec& threshold,
                     const Vec& max_damping, const Vec& lb, const Vec& ub, const Mat& S,
                     const Vec& z, double mu) {
  Problem P{J, dx, offsets, row_lower, row_upper, {}, lb, ub, S, z, mu};
  for (size_t i = 0; i < profile.size(); ++i)
    P.filters.push_back({profile[i], threshold[static_cast<Index>(i)],
                         max_damping[static_cast<Index>(i)]});
  return P;
}

auto as_tuple(Solution&& s) {
  return std::make_tuple(s.error, std::move(s.message), std::move(s.dq), std::move(s.sigma),
                         std::move(s.alpha2), std::move(s.rank), std::move(s.residual),
                         std::move(s.sides), std::move(s.status), std::move(s.iterations));
}

}  // namespace

NB_MODULE(_core, m) {
  m.doc() = "The native executor's cascades (C++ on Eigen).";

  nb::class_<Tolerances>(m, "Tolerances")
      .def(nb::init<>())
      .def_rw("rank", &Tolerances::rank)
      .def_rw("feasibility", &Tolerances::feasibility)
      .def_rw("clip", &Tolerances::clip)
      .def_rw("active", &Tolerances::active)
      .def_rw("step", &Tolerances::step)
      .def_rw("dual", &Tolerances::dual)
      .def_rw("lstsq_rcond", &Tolerances::lstsq_rcond)
      .def_rw("zero_row", &Tolerances::zero_row)
      .def_rw("independent_row", &Tolerances::independent_row)
      .def_rw("working_rank", &Tolerances::working_rank)
      .def_rw("direction", &Tolerances::direction)
      .def_rw("tie", &Tolerances::tie)
      .def_rw("iterations_per_row", &Tolerances::iterations_per_row);

  m.def(
      "solve_hqp",
      [](const Mat& J, const Vec& dx, const std::vector<Index>& offsets, const Vec& row_lower,
         const Vec& row_upper, const std::vector<int>& profile, const Vec& threshold,
         const Vec& max_damping, const Vec& lb, const Vec& ub, const Mat& S, double mu,
         const Tolerances& tol) {
        const Problem P = make_problem(J, dx, offsets, row_lower, row_upper, profile, threshold,
                                       max_damping, lb, ub, S, Vec(), mu);
        Solution s;
        {
          nb::gil_scoped_release release;
          s = solve_hqp(P, tol);
        }
        return as_tuple(std::move(s));
      },
      "One exact hqp step: (error, message, dq, sigma per level, alpha2, rank, residual, "
      "sides (k+1, n), status, iterations); the last entry of each list is the "
      "regularisation.");

  m.def(
      "solve_hqp_batch",
      [](const std::vector<Mat>& J, const std::vector<Vec>& dx,
         const std::vector<std::vector<Index>>& offsets, const std::vector<Vec>& row_lower,
         const std::vector<Vec>& row_upper, const std::vector<std::vector<int>>& profile,
         const std::vector<Vec>& threshold, const std::vector<Vec>& max_damping,
         const std::vector<Vec>& lb, const std::vector<Vec>& ub, const std::vector<Mat>& S,
         double mu, const Tolerances& tol, int threads) {
        const size_t count = J.size();
        std::vector<Problem> problems;
        problems.reserve(count);
        for (size_t i = 0; i < count; ++i)
          problems.push_back(make_problem(J[i], dx[i], offsets[i], row_lower[i], row_upper[i],
                                          profile[i], threshold[i], max_damping[i], lb[i],
                                          ub[i], S[i], Vec(), mu));
        std::vector<Solution> solutions(count);
        {
          nb::gil_scoped_release release;
          // Each problem is solved by the same sequential code whichever thread takes it:
          // the results are those of a serial loop, bit for bit.
          std::atomic<size_t> next{0};
          auto work = [&] {
            for (size_t i = next++; i < count; i = next++) solutions[i] = solve_hqp(problems[i], tol);
          };
          const size_t n_threads = std::max<size_t>(1, std::min<size_t>(threads, count));
          std::vector<std::thread> pool;
          for (size_t t = 1; t < n_threads; ++t) pool.emplace_back(work);
          work();
          for (auto& t : pool) t.join();
        }
        nb::list out;
        for (auto& s : solutions) out.append(nb::cast(as_tuple(std::move(s))));
        return out;
      },
      "solve_hqp on many independent problems (lists of the same arguments), on `threads` "
      "threads with the GIL released; a list of solve_hqp's tuples, in order.");

  m.def(
      "solve_stack",
      [](const Mat& J, const Vec& dx, const std::vector<Index>& offsets,
         const std::vector<int>& profile, const Vec& threshold, const Vec& max_damping,
         const Mat& S, const Vec& z, const Tolerances& tol) {
        const Index m = J.rows(), n = J.cols();
        const Problem P = make_problem(J, dx, offsets, Vec::Zero(m), Vec::Zero(m), profile,
                                       threshold, max_damping, Vec::Constant(n, -INFINITY),
                                       Vec::Constant(n, INFINITY), S, z, 0.0);
        Solution s;
        {
          nb::gil_scoped_release release;
          s = solve_stack(P, tol);
        }
        return std::make_tuple(std::move(s.dq), std::move(s.sigma), std::move(s.alpha2),
                               std::move(s.rank), std::move(s.residual));
      },
      "The corrected algorithm 6: (dq, sigma per level, alpha2, rank, residual).");
}
