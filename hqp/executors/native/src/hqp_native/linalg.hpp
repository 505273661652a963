// Small dense linear algebra of the step: full SVDs, minimum-norm least squares.
#pragma once

#include <Eigen/Dense>
#include <Eigen/SVD>

#include <cmath>
#include <vector>

namespace hqp_native {

using Mat = Eigen::MatrixXd;
using Vec = Eigen::VectorXd;
using Index = Eigen::Index;

/// A = U diag(s) Vᵀ with U (m, m), s (min(m, r),) descending, V (r, r); empty
/// factors of the right shapes for an empty A.
struct Svd {
  Mat U;
  Vec s;
  Mat V;
};

inline Svd full_svd(const Mat& A) {
  const Index m = A.rows(), r = A.cols();
  if (m == 0 || r == 0) return {Mat::Identity(m, m), Vec::Zero(0), Mat::Identity(r, r)};
  Eigen::JacobiSVD<Mat> svd(A, Eigen::ComputeFullU | Eigen::ComputeFullV);
  return {svd.matrixU(), svd.singularValues(), svd.matrixV()};
}

inline Vec singular_values(const Mat& A) {
  if (A.rows() == 0 || A.cols() == 0) return Vec::Zero(0);
  Eigen::JacobiSVD<Mat> svd(A);
  return svd.singularValues();
}

inline Index count_above(const Vec& s, double tol) {
  Index k = 0;
  for (Index i = 0; i < s.size(); ++i) k += s[i] > tol;
  return k;
}

/// Orthonormal basis (r, r − rank) of the kernel of A (rank: σ > tol).
inline Mat kernel(const Mat& A, double tol) {
  Svd f = full_svd(A);
  const Index rank = count_above(f.s, tol);
  return f.V.rightCols(A.cols() - rank);
}

/// The minimum-norm least-squares solution of A x ≈ b; singular values at or
/// below rcond · σ_max count as zero (LAPACK gelsd's convention).
inline Vec lstsq(const Mat& A, const Vec& b, double rcond) {
  if (A.rows() == 0 || A.cols() == 0) return Vec::Zero(A.cols());
  Eigen::JacobiSVD<Mat> svd(A, Eigen::ComputeThinU | Eigen::ComputeThinV);
  const Vec& s = svd.singularValues();
  const double cut = rcond * (s.size() ? s[0] : 0.0);
  Vec c = svd.matrixU().transpose() * b;
  for (Index i = 0; i < s.size(); ++i) c[i] = s[i] > cut ? c[i] / s[i] : 0.0;
  return svd.matrixV() * c;
}

/// Rows `rows` of A, in order.
inline Mat take_rows(const Mat& A, const std::vector<Index>& rows) {
  Mat out(static_cast<Index>(rows.size()), A.cols());
  for (size_t i = 0; i < rows.size(); ++i) out.row(static_cast<Index>(i)) = A.row(rows[i]);
  return out;
}

inline Vec take(const Vec& v, const std::vector<Index>& rows) {
  Vec out(static_cast<Index>(rows.size()));
  for (size_t i = 0; i < rows.size(); ++i) out[static_cast<Index>(i)] = v[rows[i]];
  return out;
}

inline Mat vstack(const Mat& A, const Mat& B) {
  Mat out(A.rows() + B.rows(), A.cols());
  out.topRows(A.rows()) = A;
  out.bottomRows(B.rows()) = B;
  return out;
}

inline Vec concat(const Vec& a, const Vec& b) {
  Vec out(a.size() + b.size());
  out.head(a.size()) = a;
  out.tail(b.size()) = b;
  return out;
}

/// max |v_i| (0 for an empty v).
inline double abs_max(const Vec& v) { return v.size() ? v.cwiseAbs().maxCoeff() : 0.0; }

}  // namespace hqp_native
