#include <nanobind/nanobind.h>
#include <Eigen/Core>
namespace nb = nanobind;
NB_MODULE(_core, m) {
  m.attr("eigen_version") = EIGEN_WORLD_VERSION * 10000 + EIGEN_MAJOR_VERSION * 100 + EIGEN_MINOR_VERSION;
}
