// Small dense linear algebra of the step: thin SVDs, kernels, minimum-norm least squares.
#pragma once

#include <Eigen/Dense>
#include <Eigen/SVD>

#include <algorithm>
#include <cmath>
#include <vector>

namespace hqp_native {

using Mat = Eigen::MatrixXd;
using Vec = Eigen::VectorXd;
using Index = Eigen::Index;

/// A = U diag(s) Vᵀ with U (m, p), s (p,) descending, V (r, p), p = min(m, r);
/// empty factors of the right shapes for an empty A. Jacobi on the tall one of
/// A and Aᵀ (after Eigen's QR preconditioning): p × p work, not r × r.
struct Svd {
  Mat U;
  Vec s;
  Mat V;
};

inline Svd thin_svd(const Mat& A) {
  const Index m = A.rows(), r = A.cols();
  if (m == 0 || r == 0) return {Mat::Zero(m, 0), Vec::Zero(0), Mat::Zero(r, 0)};
  if (m >= r) {
    Eigen::JacobiSVD<Mat> svd(A, Eigen::ComputeThinU | Eigen::ComputeThinV);
    return {svd.matrixU(), svd.singularValues(), svd.matrixV()};
  }
  Eigen::JacobiSVD<Mat> svd(A.transpose(), Eigen::ComputeThinU | Eigen::ComputeThinV);
  return {svd.matrixV(), svd.singularValues(), svd.matrixU()};
}

inline Vec singular_values(const Mat& A) {
  if (A.rows() == 0 || A.cols() == 0) return Vec::Zero(0);
  if (A.rows() >= A.cols()) return Eigen::JacobiSVD<Mat>(A).singularValues();
  return Eigen::JacobiSVD<Mat>(A.transpose()).singularValues();
}

inline Index count_above(const Vec& s, double tol) {
  Index k = 0;
  for (Index i = 0; i < s.size(); ++i) k += s[i] > tol;
  return k;
}

/// An orthonormal basis (r, r − k) of the orthogonal complement of the k
/// orthonormal columns Vk (r, k): the last columns of Vk's Householder Q.
inline Mat complement(const Mat& Vk) {
  const Index r = Vk.rows(), k = Vk.cols();
  if (k == 0) return Mat::Identity(r, r);
  Eigen::HouseholderQR<Mat> qr(Vk);
  Mat Q = qr.householderQ() * Mat::Identity(r, r);
  return Q.rightCols(r - k);
}

/// Z · complement(Vk) (n, r − k) for Z (n, r): Vk's Householder reflectors
/// applied to Z directly (4 n r k flops, no r × r product).
inline Mat shrink(const Mat& Z, const Mat& Vk) {
  const Index r = Vk.rows(), k = Vk.cols();
  if (k == 0) return Z;
  Eigen::HouseholderQR<Mat> qr(Vk);
  Mat ZQ = Z;
  ZQ.applyOnTheRight(qr.householderQ());
  return ZQ.rightCols(r - k);
}

/// The SVD of a level's A (m, r), A = U diag(s) Vᵀ (s descending, p = min(m, r)), kept in
/// the form the cascade's null-space update uses: for a wide A (m < r) the Householder QR
/// Aᵀ = Q (R; 0) and the SVD Rᵀ = U diag(s) Wᵀ (m × m), so V = Q (W; 0) and the complement
/// of V's first k columns is Q (W's last m − k columns ⊕ I): one QR gives both the point's
/// step and the new basis. For a tall A (m ≥ r), A = Q (R; 0) and R = U_R diag(s) Wᵀ, so
/// U = Q (U_R; 0) and V = W (r × r, orthogonal), whose last r − k columns are that
/// complement.
class LevelSvd {
 public:
  Vec s;  ///< (p,)

  explicit LevelSvd(const Mat& A) : m_(A.rows()), r_(A.cols()), wide_(A.rows() < A.cols()) {
    if (m_ == 0 || r_ == 0) {
      U_ = Mat::Zero(m_, 0);
      s = Vec::Zero(0);
      W_ = Mat::Zero(wide_ ? 0 : r_, 0);
      return;
    }
    if (wide_) {
      qr_.compute(A.transpose());
      const Mat Rt = qr_.matrixQR().topRows(m_).triangularView<Eigen::Upper>().transpose();
      Eigen::JacobiSVD<Mat, Eigen::NoQRPreconditioner> svd(Rt, Eigen::ComputeFullU |
                                                                   Eigen::ComputeFullV);
      U_ = svd.matrixU();
      s = svd.singularValues();
      W_ = svd.matrixV();
    } else {
      qr_.compute(A);
      const Mat R = qr_.matrixQR().topRows(r_).triangularView<Eigen::Upper>();
      Eigen::JacobiSVD<Mat, Eigen::NoQRPreconditioner> svd(R, Eigen::ComputeFullU |
                                                                  Eigen::ComputeFullV);
      U_ = svd.matrixU();
      s = svd.singularValues();
      W_ = svd.matrixV();
    }
  }

  /// Uᵀ v for v (m,): (p,). For a tall A, U = Q (U_R; 0) is never formed.
  Vec Ut_times(const Vec& v) const {
    if (wide_ || r_ == 0) return U_.transpose() * v;
    Vec t = v;
    t.applyOnTheLeft(qr_.householderQ().adjoint());
    return U_.transpose() * t.head(r_);
  }

  /// V x for x (p,): (r,).
  Vec V_times(const Vec& x) const {
    if (!wide_) return W_ * x;
    Vec v = Vec::Zero(r_);
    if (m_ == 0) return v;
    v.head(m_).noalias() = W_ * x;
    v.applyOnTheLeft(qr_.householderQ());
    return v;
  }

  /// V's first k columns (r, k).
  Mat V(Index k) const {
    if (!wide_) return W_.leftCols(k);
    Mat v = Mat::Zero(r_, k);
    if (k == 0) return v;
    v.topRows(m_) = W_.leftCols(k);
    v.applyOnTheLeft(qr_.householderQ());
    return v;
  }

  /// An orthonormal basis (r, r − k) of the complement of V's first k columns.
  Mat complement(Index k) const {
    if (!wide_) return W_.rightCols(r_ - k);
    if (m_ == 0) return Mat::Identity(r_, r_);
    Mat c = Mat::Zero(r_, r_ - k);
    c.topLeftCorner(m_, m_ - k) = W_.rightCols(m_ - k);
    c.bottomRightCorner(r_ - m_, r_ - m_).setIdentity();
    c.applyOnTheLeft(qr_.householderQ());
    return c;
  }

  /// Z · complement(k) (n, r − k) for Z (n, r).
  Mat shrink(const Mat& Z, Index k) const {
    if (!wide_) {
      Mat out(Z.rows(), r_ - k);
      out.noalias() = Z * W_.rightCols(r_ - k);
      return out;
    }
    if (m_ == 0) return Z;
    Mat ZQ = Z;
    ZQ.applyOnTheRight(qr_.householderQ());
    Mat out(Z.rows(), r_ - k);
    out.leftCols(m_ - k).noalias() = ZQ.leftCols(m_) * W_.rightCols(m_ - k);
    out.rightCols(r_ - m_) = ZQ.rightCols(r_ - m_);
    return out;
  }

 private:
  Index m_, r_;
  bool wide_;
  Eigen::HouseholderQR<Mat> qr_;  ///< of Aᵀ (wide A) or of A (tall A)
  Mat U_;                         ///< U (m, m) for a wide A, U_R (r, r) for a tall one
  Mat W_;                         ///< (m, m) for a wide A, V (r, r) for a tall one
};

/// Orthonormal basis (r, r − rank) of the kernel of A (rank: σ > tol).
inline Mat kernel(const Mat& A, double tol) {
  Svd f = thin_svd(A);
  return complement(f.V.leftCols(count_above(f.s, tol)));
}

/// The complete orthogonal decomposition of A with the relative pivot cut-off `rcond`.
///
/// The threshold is set before the factorisation: Eigen builds the Z reflectors for the
/// rank of the threshold at compute() time, and solve() applies as many as rank() says
/// at call time, so a threshold set afterwards can read reflectors never written.
inline Eigen::CompleteOrthogonalDecomposition<Mat> cod_of(const Mat& A, double rcond) {
  Eigen::CompleteOrthogonalDecomposition<Mat> cod(A.rows(), A.cols());
  cod.setThreshold(rcond);
  cod.compute(A);
  return cod;
}

/// The minimum-norm least-squares solution of A x ≈ b by a complete orthogonal
/// decomposition; pivots |R_ii| of its column-pivoted QR at or below rcond · the
/// largest count as zero (LAPACK gelsd's relative cut, on the pivots instead of σ).
inline Vec min_norm_solve(const Mat& A, const Vec& b, double rcond) {
  if (A.rows() == 0 || A.cols() == 0) return Vec::Zero(A.cols());
  return cod_of(A, rcond).solve(b);
}

/// Rows `rows` of A, in order.
template <typename M>
Mat take_rows(const Eigen::MatrixBase<M>& A, const std::vector<Index>& rows) {
  Mat out(static_cast<Index>(rows.size()), A.cols());
  for (size_t i = 0; i < rows.size(); ++i) out.row(static_cast<Index>(i)) = A.row(rows[i]);
  return out;
}

template <typename V>
Vec take(const Eigen::MatrixBase<V>& v, const std::vector<Index>& rows) {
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

/// The largest finite |v_i| (0 for none): the size of the terms a bound is made of.
inline double finite_abs_max(const Vec& v) {
  double m = 0.0;
  for (Index k = 0; k < v.size(); ++k)
    if (std::isfinite(v[k])) m = std::max(m, std::abs(v[k]));
  return m;
}

}  // namespace hqp_native
