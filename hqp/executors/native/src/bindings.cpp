// The Python binding of the native executor: arrays in, report numbers out.
// Python validates; the computation runs with the GIL released.
#include <nanobind/eigen/dense.h>
#include <nanobind/nanobind.h>
#include <nanobind/ndarray.h>
#include <nanobind/stl/string.h>
#include <nanobind/stl/tuple.h>
#include <nanobind/stl/vector.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <memory>
#include <mutex>
#include <thread>

#include "owned_arrays.hpp"
#include "hqp_native/cascade.hpp"
#include "hqp_native/kernels.hpp"
#include "hqp_native/packing.hpp"

namespace nb = nanobind;
using namespace hqp_native;
using hqp_bindings::owned;

namespace {

// Zero-copy views of C-contiguous float64 numpy arrays (anything else is converted once).
using RowMat = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
using MatIn = Eigen::Ref<const RowMat>;
using VecIn = Eigen::Ref<const Vec>;
using IntIn = Eigen::Ref<const IntVec>;

/// The problem; empty row bounds stand for equality rows, empty joint bounds for none.
Problem make_problem(const MatIn& J, const VecIn& dx, const std::vector<Index>& offsets,
                     const VecIn& row_lower, const VecIn& row_upper,
                     const std::vector<int>& profile, const std::vector<double>& threshold,
                     const std::vector<double>& max_damping, const VecIn& lb, const VecIn& ub,
                     const MatIn& S, const Vec& z, double mu) {
  const Index m = J.rows(), n = J.cols();
  Problem P{J,
            dx,
            offsets,
            row_lower.size() ? Vec(row_lower) : Vec::Zero(m),
            row_upper.size() ? Vec(row_upper) : Vec::Zero(m),
            {},
            lb.size() ? Vec(lb) : Vec::Constant(n, -INFINITY),
            ub.size() ? Vec(ub) : Vec::Constant(n, INFINITY),
            S,
            z,
            mu,
            {}};
  for (size_t i = 0; i < profile.size(); ++i)
    P.filters.push_back({profile[i], threshold[i], max_damping[i]});
  return P;
}

/// The warm start: `lengths` (k + 1) working-set sizes, `working` their sides in a row.
void set_guess(Problem& P, const IntIn& working, const IntIn& lengths) {
  P.guess = guess_of(working, lengths, static_cast<Index>(P.filters.size()));
}

/// (error, message, dq, reals, ints), reals and ints as `pack` lays them out
/// (hqp_native/packing.hpp); ints is empty on an error.
auto as_tuple(Solution&& s) {
  auto [reals, ints] = pack(s);
  if (s.error) ints.resize(0);
  return std::make_tuple(s.error, std::move(s.message), owned(std::move(s.dq)),
                         owned(std::move(reals)), owned(std::move(ints)));
}

// The workspaces of the binding's calls. A call leases one for its duration (a new one when
// none is free) and returns it, so each serves one call at a time, never two threads at
// once, and a call reuses the arrays of an earlier one of its shape.
class WorkspacePool {
 public:
  class Lease {
   public:
    explicit Lease(WorkspacePool& pool) : pool_(pool), ws_(pool.take()) {}
    ~Lease() { pool_.give(std::move(ws_)); }
    Lease(const Lease&) = delete;
    Lease& operator=(const Lease&) = delete;
    HqpWorkspace& operator*() { return *ws_; }

   private:
    WorkspacePool& pool_;
    std::unique_ptr<HqpWorkspace> ws_;
  };

 private:
  std::unique_ptr<HqpWorkspace> take() {
    std::lock_guard<std::mutex> guard(mutex_);
    if (free_.empty()) return std::make_unique<HqpWorkspace>();
    std::unique_ptr<HqpWorkspace> ws = std::move(free_.back());
    free_.pop_back();
    return ws;
  }
  void give(std::unique_ptr<HqpWorkspace> ws) {
    std::lock_guard<std::mutex> guard(mutex_);
    if (free_.size() < kKept) free_.push_back(std::move(ws));
  }

  static constexpr size_t kKept = 8;  // free workspaces kept; one returned beyond them is freed
  std::mutex mutex_;
  std::vector<std::unique_ptr<HqpWorkspace>> free_;
};

WorkspacePool& workspaces() {
  static WorkspacePool pool;
  return pool;
}

// Strided float64 / int64 arrays of the kernels.
using In1 = nb::ndarray<const double, nb::ndim<1>, nb::device::cpu>;
using Idx1 = nb::ndarray<const std::int64_t, nb::ndim<1>, nb::device::cpu>;

template <typename T, typename A>
View1<T> view1(const A& a, std::int64_t size, const char* name) {
  if (static_cast<std::int64_t>(a.shape(0)) != size)
    throw nb::value_error((std::string(name) + ": expected " + std::to_string(size) +
                           " entries, got " + std::to_string(a.shape(0))).c_str());
  return {static_cast<T*>(a.data()), static_cast<std::int64_t>(a.stride(0)), size};
}

/// One hqp problem solved and kept for re-solves with δX changed from a level
/// on (ResumableHqp): the Python pipeline's linearity check re-solves as the
/// fused step does (hqp_native::FusedStep::resolve).
class KeptHqp {
 public:
  KeptHqp(Problem P, const Tolerances& tol) : P_(std::move(P)), tol_(tol) {}

  /// The whole cascade, the states before each level kept.
  Solution solve() {
    cascade_.solve(P_, tol_, last_);
    return last_;
  }

  /// Solved again with δX `dx` (equal to the last solve's before level `from`),
  /// from the last solve's working sets; from the first level when there is no
  /// usable last solve.
  Solution resolve(Vec dx, Index from) {
    P_.dx = std::move(dx);
    P_.guess = last_.working;
    cascade_.resolve(P_, tol_, from, last_);
    return last_;
  }

  Index rows() const { return P_.dx.size(); }

 private:
  Problem P_;
  Tolerances tol_;
  ResumableHqp cascade_;
  Solution last_;
};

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
      [](const MatIn& J, const VecIn& dx, const std::vector<Index>& offsets,
         const VecIn& row_lower, const VecIn& row_upper, const std::vector<int>& profile,
         const std::vector<double>& threshold, const std::vector<double>& max_damping,
         const VecIn& lb, const VecIn& ub, const MatIn& S, const IntIn& working,
         const IntIn& lengths, double mu,
         const Tolerances& tol) {
        Problem P = make_problem(J, dx, offsets, row_lower, row_upper, profile, threshold,
                                 max_damping, lb, ub, S, Vec(), mu);
        set_guess(P, working, lengths);
        Solution s;
        {
          nb::gil_scoped_release release;
          WorkspacePool::Lease ws(workspaces());
          solve_hqp(P, tol, *ws, s);
        }
        return as_tuple(std::move(s));
      },
      "One exact hqp step, warm-started from the working sets (working, lengths) of a "
      "previous step's ints (empty: cold): (error, message, dq, reals, ints), packed as "
      "hqp/executors/native/run.py reads them; the last level is the regularisation.");

  nb::class_<KeptHqp>(m, "KeptHqp")
      .def(
          "__init__",
          [](KeptHqp* self, const MatIn& J, const VecIn& dx, const std::vector<Index>& offsets,
             const VecIn& row_lower, const VecIn& row_upper, const std::vector<int>& profile,
             const std::vector<double>& threshold, const std::vector<double>& max_damping,
             const VecIn& lb, const VecIn& ub, const MatIn& S, const IntIn& working,
             const IntIn& lengths, double mu, const Tolerances& tol) {
            Problem P = make_problem(J, dx, offsets, row_lower, row_upper, profile, threshold,
                                     max_damping, lb, ub, S, Vec(), mu);
            set_guess(P, working, lengths);
            new (self) KeptHqp(std::move(P), tol);
          },
          "solve_hqp's arguments: the problem, kept with its tolerances.")
      .def(
          "solve",
          [](KeptHqp& self) {
            Solution s;
            {
              nb::gil_scoped_release release;
              s = self.solve();
            }
            return as_tuple(std::move(s));
          },
          "solve_hqp's tuple, the cascade kept for resolve().")
      .def(
          "resolve",
          [](KeptHqp& self, const VecIn& dx, Index from) {
            if (from < 0) throw nb::value_error("from: a level index >= 0");
            if (dx.size() != self.rows()) throw nb::value_error("dx: one entry per row");
            Solution s;
            {
              nb::gil_scoped_release release;
              s = self.resolve(Vec(dx), from);
            }
            return as_tuple(std::move(s));
          },
          "The problem with δX `dx` (unchanged before level `from`) solved again from level "
          "`from`, from the last solve's working sets: solve_hqp's tuple.");

  m.def(
      "time_hqp",
      [](const MatIn& J, const VecIn& dx, const std::vector<Index>& offsets,
         const VecIn& row_lower, const VecIn& row_upper, const std::vector<int>& profile,
         const std::vector<double>& threshold, const std::vector<double>& max_damping,
         const VecIn& lb, const VecIn& ub, const MatIn& S, const IntIn& working,
         const IntIn& lengths, double mu, const Tolerances& tol, int repeats) {
        if (repeats < 1) throw nb::value_error("repeats must be >= 1");
        Problem P = make_problem(J, dx, offsets, row_lower, row_upper, profile, threshold,
                                 max_damping, lb, ub, S, Vec(), mu);
        set_guess(P, working, lengths);
        std::vector<std::int64_t> ns(static_cast<size_t>(repeats));
        {
          nb::gil_scoped_release release;
          for (auto& t : ns) {
            const auto t0 = std::chrono::steady_clock::now();
            const Solution s = solve_hqp(P, tol);
            const auto t1 = std::chrono::steady_clock::now();
            t = std::chrono::duration_cast<std::chrono::nanoseconds>(t1 - t0).count();
          }
        }
        return ns;
      },
      "solve_hqp's arguments and a count: the wall time [ns] of each of `repeats` runs of "
      "the cascade alone (hqp_native::solve_hqp on the Problem built once, no argument "
      "conversion, no result packing): what a call costs below the binding.");

  m.def(
      "solve_hqp_batch",
      [](const std::vector<RowMat>& J, const std::vector<Vec>& dx,
         const std::vector<std::vector<Index>>& offsets, const std::vector<Vec>& row_lower,
         const std::vector<Vec>& row_upper, const std::vector<std::vector<int>>& profile,
         const std::vector<std::vector<double>>& threshold,
         const std::vector<std::vector<double>>& max_damping,
         const std::vector<Vec>& lb, const std::vector<Vec>& ub, const std::vector<RowMat>& S,
         const std::vector<IntVec>& working, const std::vector<IntVec>& lengths, double mu,
         const Tolerances& tol, int threads) {
        const size_t count = J.size();
        std::vector<Problem> problems;
        problems.reserve(count);
        for (size_t i = 0; i < count; ++i) {
          problems.push_back(make_problem(J[i], dx[i], offsets[i], row_lower[i], row_upper[i],
                                          profile[i], threshold[i], max_damping[i], lb[i],
                                          ub[i], S[i], Vec(), mu));
          set_guess(problems.back(), working[i], lengths[i]);
        }
        std::vector<Solution> solutions(count);
        {
          nb::gil_scoped_release release;
          // Each problem is solved by the same sequential code whichever thread takes it:
          // the results are those of a serial loop, bit for bit.
          std::atomic<size_t> next{0};
          auto work = [&] {
            WorkspacePool::Lease ws(workspaces());  // this thread's
            for (size_t i = next++; i < count; i = next++) solve_hqp(problems[i], tol, *ws, solutions[i]);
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
      [](const MatIn& J, const VecIn& dx, const std::vector<Index>& offsets,
         const std::vector<int>& profile, const std::vector<double>& threshold,
         const std::vector<double>& max_damping, const MatIn& S, const VecIn& z,
         const Tolerances& tol) {
        const Vec none;
        const Problem P = make_problem(J, dx, offsets, none, none, profile, threshold,
                                       max_damping, none, none, S, z, 0.0);
        Solution s;
        {
          nb::gil_scoped_release release;
          s = solve_stack(P, tol);
        }
        return std::make_tuple(std::move(s.dq), std::move(s.sigma), std::move(s.alpha2),
                               std::move(s.rank), std::move(s.residual));
      },
      "The corrected algorithm 6: (dq, sigma per level, alpha2, rank, residual).");

  m.def(
      "step_bounds",
      [](In1 q, Idx1 q_index, In1 q_min, In1 q_max, double gain, In1 step_max, In1 prev,
         In1 accel_max, bool use_prev, In1 brake_decel) {
        const std::int64_t n = static_cast<std::int64_t>(q_index.shape(0)),
                           nq = static_cast<std::int64_t>(q.shape(0));
        const auto idx = view1<const std::int64_t>(q_index, n, "q_index");
        for (std::int64_t j = 0; j < n; ++j)
          if (idx(j) >= nq) throw nb::value_error("q_index: an entry is past the end of q");
        Vec lo(n), hi(n);
        step_bounds(view1<const double>(q, nq, "q"), idx, view1<const double>(q_min, n, "q_min"),
                    view1<const double>(q_max, n, "q_max"), gain,
                    view1<const double>(step_max, n, "step_max"),
                    view1<const double>(prev, n, "prev"),
                    view1<const double>(accel_max, n, "accel_max"), use_prev,
                    view1<const double>(brake_decel, n, "brake_decel"), lo.data(), hi.data());
        return std::make_tuple(std::move(lo), std::move(hi));
      },
      "Step bounds per dof (hqp.limits.step_bounds): (lo, hi).");
}
