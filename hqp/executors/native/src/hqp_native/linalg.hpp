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

/// Scratch whose resize only grows: the workspace of the Householder applications to a
/// matrix (Eigen's applyOnTheLeft / applyOnTheRight allocate theirs at every call).
class Scratch {
 public:
  void resize(Index n) {
    if (n > buf_.size()) buf_.resize(n);
  }
  double* data() { return buf_.data(); }

 private:
  Vec buf_;
};

/// h dst (dst a matrix), the reflectors applied one by one with `work` as scratch;
/// `identity`: dst is the identity (Eigen's HouseholderSequence × Identity).
template <typename H, typename D>
void apply_left(const H& h, D& dst, Scratch& work, bool identity = false) {
  h.applyThisOnTheLeft(dst, work, identity);
}

/// dst h (dst a matrix), with `work` as scratch.
template <typename H, typename D>
void apply_right(const H& h, D& dst, Scratch& work) {
  h.applyThisOnTheRight(dst, work);
}

/// v ← Q v (transpose: Qᵀ v) for Q = H_0 ⋯ H_{len−1}, the Householder reflectors of a QR
/// (`vectors`: its matrixQR, below the diagonal; `coeffs`: its hCoeffs), each reflector as
/// Eigen's applyHouseholderOnTheLeft applies it to a vector, without the temporary its
/// rank-one update allocates.
template <typename V>
void apply_reflectors(const Mat& vectors, const Vec& coeffs, Index len, bool transpose, V&& v) {
  const Index rows = vectors.rows();
  for (Index i = 0; i < len; ++i) {
    const Index k = transpose ? i : len - 1 - i;
    const Index n = rows - k;
    auto dst = v.tail(n);
    const double tau = coeffs.coeff(k);
    if (n == 1) {
      dst *= 1.0 - tau;
    } else if (tau != 0.0) {
      const auto essential = vectors.col(k).tail(n - 1);
      auto bottom = dst.tail(n - 1);
      double tmp = (essential.adjoint() * bottom).value();
      tmp += dst.coeff(0);
      dst.coeffRef(0) -= tau * tmp;
      bottom -= (tau * essential) * tmp;
    }
  }
}

/// v ← Q v (transpose: Qᵀ v) for the Q of a QR (HouseholderQR, ColPivHouseholderQR),
/// its first `len` reflectors (−1: all).
template <typename QR, typename V>
void apply_q(const QR& qr, bool transpose, V&& v, Index len = -1) {
  apply_reflectors(qr.matrixQR(), qr.hCoeffs(), len < 0 ? qr.hCoeffs().size() : len, transpose,
                   v);
}

/// x = P v for a permutation P (Eigen's `P * v` into a distinct x).
template <typename Perm, typename V, typename X>
void permute(const Perm& P, const V& v, X& x) {
  for (Index i = 0; i < v.size(); ++i) x[P.indices().coeff(i)] = v[i];
}

/// cod.solve(rhs) into dst (cod.cols(),), step for step as Eigen's
/// CompleteOrthogonalDecomposition::_solve_impl, with `c` (rhs's size) and `y` (dst's)
/// as scratch instead of temporaries.
template <typename Rhs, typename Dst>
void cod_solve(const Eigen::CompleteOrthogonalDecomposition<Mat>& cod, const Rhs& rhs, Dst&& dst,
               Vec& c, Vec& y) {
  const Index rank = cod.rank(), cols = cod.cols();
  if (rank == 0) {
    dst.setZero();
    return;
  }
  c = rhs;
  apply_reflectors(cod.matrixQTZ(), cod.hCoeffs(), rank, true, c);
  y.resize(cols);
  y.head(rank) = cod.matrixT().topLeftCorner(rank, rank).template triangularView<Eigen::Upper>()
                     .solve(c.head(rank));
  if (rank < cols) {
    // Zᴴ (z; 0): applyZAdjointOnTheLeftInPlace
    y.tail(cols - rank).setZero();
    double work = 0.0;
    for (Index k = 0; k < rank; ++k) {
      if (k != rank - 1) std::swap(y[k], y[rank - 1]);
      y.segment(rank - 1, cols - rank + 1)
          .applyHouseholderOnTheLeft(cod.matrixQTZ().row(k).tail(cols - rank).adjoint(),
                                     cod.zCoeffs()(k), &work);
      if (k != rank - 1) std::swap(y[k], y[rank - 1]);
    }
  }
  permute(cod.colsPermutation(), y, dst);
}

/// qr.solve(rhs) into dst (qr.cols(),), step for step as Eigen's
/// ColPivHouseholderQR::_solve_impl, with `c` (rhs's size) as scratch.
template <typename Rhs, typename Dst>
void qr_solve(const Eigen::ColPivHouseholderQR<Mat>& qr, const Rhs& rhs, Dst&& dst, Vec& c) {
  const Index nz = qr.nonzeroPivots();
  if (nz == 0) {
    dst.setZero();
    return;
  }
  c = rhs;
  apply_q(qr, true, c, nz);
  qr.matrixQR().topLeftCorner(nz, nz).template triangularView<Eigen::Upper>().solveInPlace(
      c.head(nz));
  const auto& perm = qr.colsPermutation().indices();
  for (Index i = 0; i < nz; ++i) dst[perm.coeff(i)] = c[i];
  for (Index i = nz; i < qr.cols(); ++i) dst[perm.coeff(i)] = 0.0;
}

/// The SVD of a level's A (m, r), A = U diag(s) Vᵀ (s descending, p = min(m, r)), kept in
/// the form the cascade's null-space update uses: for a wide A (m < r) the Householder QR
/// Aᵀ = Q (R; 0) and the SVD Rᵀ = U diag(s) Wᵀ (m × m), so V = Q (W; 0) and the complement
/// of V's first k columns is Q (W's last m − k columns ⊕ I): one QR gives both the point's
/// step and the new basis. For a tall A (m ≥ r), A = Q (R; 0) and R = U_R diag(s) Wᵀ, so
/// U = Q (U_R; 0) and V = W (r × r, orthogonal), whose last r − k columns are that
/// complement.
///
/// Reusable: compute() on an A of the shape of the last one allocates nothing, and the
/// products write into the caller's arrays.
class LevelSvd {
 public:
  Vec s;  ///< (p,)

  void compute(const Eigen::Ref<const Mat>& A) {
    m_ = A.rows();
    r_ = A.cols();
    wide_ = m_ < r_;
    empty_ = m_ == 0 || r_ == 0;
    if (empty_) {
      s.resize(0);
      return;
    }
    const Index p = wide_ ? m_ : r_;
    if (wide_) {
      qr_.compute(A.transpose());
      R_ = qr_.matrixQR().topRows(m_).triangularView<Eigen::Upper>().transpose();
    } else {
      qr_.compute(A);
      R_ = qr_.matrixQR().topRows(r_).triangularView<Eigen::Upper>();
    }
    svd_.compute(R_, Eigen::ComputeFullU | Eigen::ComputeFullV);
    s.resize(p);
    s = svd_.singularValues();
  }

  /// Uᵀ v (p,) for v (m,), into out; `t` is scratch. For a tall A, U = Q (U_R; 0) is never
  /// formed.
  void Ut_times(const Vec& v, Vec& out, Vec& t) const {
    if (empty_) {
      out.resize(0);
      return;
    }
    if (wide_) {
      out.noalias() = U().transpose() * v;
      return;
    }
    t = v;
    apply_q(qr_, true, t);
    out.noalias() = U().transpose() * t.head(r_);
  }

  /// V x (r,) for x (p,), into out.
  void V_times(const Vec& x, Vec& out) const {
    if (empty_) {
      out.setZero(r_);
      return;
    }
    if (!wide_) {
      out.noalias() = W() * x;
      return;
    }
    out.setZero(r_);
    out.head(m_).noalias() = W() * x;
    apply_q(qr_, false, out);
  }

  /// V's first k columns (r, k), into out.
  void V(Index k, Mat& out, Scratch& work) const {
    if (!wide_ && !empty_) {
      out = W().leftCols(k);
      return;
    }
    out.setZero(r_, k);
    if (k == 0 || empty_) return;
    out.topRows(m_) = W().leftCols(k);
    apply_left(qr_.householderQ(), out, work);
  }

  /// An orthonormal basis (r, r − k) of the complement of V's first k columns, into out.
  void complement(Index k, Mat& out, Scratch& work) const {
    if (empty_) {
      if (wide_ || r_ == 0) out.setIdentity(r_, r_);
      else out.resize(r_, 0);
      return;
    }
    if (!wide_) {
      out = W().rightCols(r_ - k);
      return;
    }
    out.setZero(r_, r_ - k);
    out.topLeftCorner(m_, m_ - k) = W().rightCols(m_ - k);
    out.bottomRightCorner(r_ - m_, r_ - m_).setIdentity();
    apply_left(qr_.householderQ(), out, work);
  }

  /// Z · complement(k) (n, r − k) for Z (n, r), into out (not Z's storage); ZQ is scratch.
  void shrink(const Eigen::Ref<const Mat>& Z, Index k, Mat& out, Mat& ZQ, Scratch& work) const {
    if (empty_) {
      if (wide_ || r_ == 0) out = Z;
      else out.resize(Z.rows(), 0);
      return;
    }
    out.resize(Z.rows(), r_ - k);
    if (!wide_) {
      out.noalias() = Z * W().rightCols(r_ - k);
      return;
    }
    ZQ = Z;
    apply_right(qr_.householderQ(), ZQ, work);
    out.leftCols(m_ - k).noalias() = ZQ.leftCols(m_) * W().rightCols(m_ - k);
    out.rightCols(r_ - m_) = ZQ.rightCols(r_ - m_);
  }

 private:
  /// U (m, m) for a wide A, U_R (r, r) for a tall one.
  const Mat& U() const { return svd_.matrixU(); }
  /// (m, m) for a wide A, V (r, r) for a tall one.
  const Mat& W() const { return svd_.matrixV(); }

  Index m_ = 0, r_ = 0;
  bool wide_ = false, empty_ = true;
  Eigen::HouseholderQR<Mat> qr_;  ///< of Aᵀ (wide A) or of A (tall A)
  Mat R_;                         ///< Rᵀ (m, m) for a wide A, R (r, r) for a tall one
  Eigen::JacobiSVD<Mat, Eigen::NoQRPreconditioner> svd_;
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
template <typename V>
double abs_max(const Eigen::MatrixBase<V>& v) {
  return v.size() ? v.cwiseAbs().maxCoeff() : 0.0;
}

/// The largest finite |v_i| (0 for none): the size of the terms a bound is made of.
template <typename V>
double finite_abs_max(const Eigen::MatrixBase<V>& v) {
  double m = 0.0;
  for (Index k = 0; k < v.size(); ++k)
    if (std::isfinite(v[k])) m = std::max(m, std::abs(v[k]));
  return m;
}

}  // namespace hqp_native
