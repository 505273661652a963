// numpy arrays that own an Eigen object moved into a capsule: the bindings hand the
// core's results to Python without a copy (nanobind's Eigen caster copies an array
// under 1 kB through Python, numpy.copy). Binding-side only: hqp_native/ has no nanobind.
#pragma once

#include <nanobind/nanobind.h>
#include <nanobind/ndarray.h>

#include <Eigen/Core>

#include <cstddef>
#include <utility>

namespace hqp_bindings {

namespace nb = nanobind;

/// A 1-D numpy array owning `v` (n,).
template <typename T>
nb::ndarray<nb::numpy, T, nb::ndim<1>> owned(Eigen::Matrix<T, Eigen::Dynamic, 1>&& v) {
  using V = Eigen::Matrix<T, Eigen::Dynamic, 1>;
  V* held = new V(std::move(v));
  nb::capsule owner(held, [](void* p) noexcept { delete static_cast<V*>(p); });
  const size_t shape[1] = {static_cast<size_t>(held->size())};
  return nb::ndarray<nb::numpy, T, nb::ndim<1>>(held->data(), 1, shape, owner);
}

/// A 2-D C-ordered numpy array owning the row-major `M` (m, n).
template <typename T>
nb::ndarray<nb::numpy, T, nb::ndim<2>> owned(
    Eigen::Matrix<T, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>&& M) {
  using R = Eigen::Matrix<T, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
  R* held = new R(std::move(M));
  nb::capsule owner(held, [](void* p) noexcept { delete static_cast<R*>(p); });
  const size_t shape[2] = {static_cast<size_t>(held->rows()), static_cast<size_t>(held->cols())};
  return nb::ndarray<nb::numpy, T, nb::ndim<2>>(held->data(), 2, shape, owner);
}

}  // namespace hqp_bindings
