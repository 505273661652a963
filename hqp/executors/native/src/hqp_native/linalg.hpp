// Small dense linear algebra of the step: thin SVDs, kernels, minimum-norm least squares.
#pragma once

#include <Eigen/Dense>
#include <Eigen/SVD>

#include <algorithm>
#include <cmath>
#include <limits>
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

/// The Householder reflector of the column c (n,), Eigen's makeHouseholderInPlace on raw
/// arrays: c becomes (β, ess) with (I − τ v vᵀ) c = β e₁ for v = (1, ess); returns τ.
inline double make_reflector(double* c, Index n) {
  Eigen::Map<Vec> tail(c + 1, n - 1);
  const double tail_sq = n == 1 ? 0.0 : tail.squaredNorm();
  const double c0 = c[0];
  if (tail_sq <= std::numeric_limits<double>::min()) {
    tail.setZero();
    return 0.0;
  }
  double beta = std::sqrt(c0 * c0 + tail_sq);
  if (c0 >= 0.0) beta = -beta;
  tail /= c0 - beta;
  c[0] = beta;
  return (beta - c0) / beta;
}

/// x (n,) ← (I − τ v vᵀ) x for v = (1, ess), ess (n − 1,): Eigen's applyHouseholderOnTheLeft
/// on one contiguous vector, on raw arrays (no expression dispatch at these sizes).
inline void reflect(const double* ess, double tau, Index n, double* x) {
  if (n == 1) {
    x[0] *= 1.0 - tau;
    return;
  }
  if (tau == 0.0) return;
  const Eigen::Map<const Vec> e(ess, n - 1);
  Eigen::Map<Vec> bottom(x + 1, n - 1);
  const double t = e.dot(bottom) + x[0];
  x[0] -= tau * t;
  bottom -= (tau * t) * e;
}

/// v ← Q v (transpose: Qᵀ v) for Q = H_0 ⋯ H_{len−1}, the Householder reflectors of a QR
/// (`vectors`: its matrixQR, below the diagonal; `coeffs`: its hCoeffs), each reflector as
/// Eigen's applyHouseholderOnTheLeft applies it to a vector. v: contiguous.
template <typename V>
void apply_reflectors(const Mat& vectors, const Vec& coeffs, Index len, bool transpose, V&& v) {
  const Index rows = vectors.rows();
  double* x = v.data();
  for (Index i = 0; i < len; ++i) {
    const Index k = transpose ? i : len - 1 - i;
    reflect(vectors.data() + k * vectors.outerStride() + k + 1, coeffs.coeff(k), rows - k,
            x + k);
  }
}

/// M ← Q M (transpose: Qᵀ M) column by column, M (rows, c) with contiguous columns.
template <typename M>
void apply_reflectors_left(const Mat& vectors, const Vec& coeffs, Index len, bool transpose,
                           M&& m) {
  for (Index c = 0; c < m.cols(); ++c) apply_reflectors(vectors, coeffs, len, transpose, m.col(c));
}

/// M ← M Q for Q = H_0 ⋯ H_{len−1} (M: (n, rows), contiguous columns), as Eigen's
/// HouseholderSequence::applyThisOnTheRight: H_k on M's columns k.. (w = M v, then
/// M −= (τ w) vᵀ), a block of rows at a time in SIMD registers: one pass over the columns
/// for w and one for the update, w never stored.
template <typename M>
void apply_reflectors_right(const Mat& vectors, const Vec& coeffs, Index len, M&& m) {
  using Eigen::internal::padd;
  using Eigen::internal::ploadu;
  using Eigen::internal::pmul;
  using Eigen::internal::pset1;
  using Eigen::internal::psub;
  using Eigen::internal::pstoreu;
  using Packet = Eigen::internal::packet_traits<double>::type;
  constexpr Index P = Eigen::internal::packet_traits<double>::size;
  const Index rows = vectors.rows(), n = m.rows(), ld = m.outerStride();
  for (Index k = 0; k < len; ++k) {
    const Index nk = rows - k;
    const double tau = coeffs.coeff(k);
    if (nk == 1) {
      m.col(k) *= 1.0 - tau;
      continue;
    }
    if (tau == 0.0) continue;
    const double* e = vectors.data() + k * vectors.outerStride() + k + 1;
    double* base = m.data() + k * ld;
    const Packet ptau = pset1<Packet>(tau);
    Index i = 0;
    for (; i + 2 * P <= n; i += 2 * P) {
      Packet w0 = ploadu<Packet>(base + i), w1 = ploadu<Packet>(base + i + P);
      for (Index j = 1; j < nk; ++j) {
        const double* c = base + j * ld + i;
        const Packet ej = pset1<Packet>(e[j - 1]);
        w0 = padd(w0, pmul(ej, ploadu<Packet>(c)));
        w1 = padd(w1, pmul(ej, ploadu<Packet>(c + P)));
      }
      w0 = pmul(w0, ptau);
      w1 = pmul(w1, ptau);
      pstoreu(base + i, psub(ploadu<Packet>(base + i), w0));
      pstoreu(base + i + P, psub(ploadu<Packet>(base + i + P), w1));
      for (Index j = 1; j < nk; ++j) {
        double* c = base + j * ld + i;
        const Packet ej = pset1<Packet>(e[j - 1]);
        pstoreu(c, psub(ploadu<Packet>(c), pmul(ej, w0)));
        pstoreu(c + P, psub(ploadu<Packet>(c + P), pmul(ej, w1)));
      }
    }
    for (; i < n; ++i) {
      double w = base[i];
      for (Index j = 1; j < nk; ++j) w += e[j - 1] * base[j * ld + i];
      w *= tau;
      base[i] -= w;
      for (Index j = 1; j < nk; ++j) base[j * ld + i] -= e[j - 1] * w;
    }
  }
}

/// The Householder QR of a small matrix (Eigen's unblocked householder_qr_inplace_unblocked
/// step for step, its reflectors applied column by column on raw arrays): matrixQR and
/// hCoeffs as Eigen's HouseholderQR stores them. Recomputing one of the last shape
/// allocates nothing.
class SmallQr {
 public:
  template <typename A>
  void compute(const A& a) {
    qr_ = a;
    factor();
  }
  /// Factor the matrix written into matrix() (rows × cols).
  void factor() {
    const Index rows = qr_.rows(), cols = qr_.cols(), size = std::min(rows, cols);
    h_.resize(size);
    for (Index k = 0; k < size; ++k) {
      const Index rem = rows - k;
      double* c = qr_.data() + k * rows + k;
      const double tau = make_reflector(c, rem);
      h_[k] = tau;
      for (Index j = k + 1; j < cols; ++j) reflect(c + 1, tau, rem, qr_.data() + j * rows + k);
    }
  }
  Mat& matrix() { return qr_; }
  const Mat& matrixQR() const { return qr_; }
  const Vec& hCoeffs() const { return h_; }

 private:
  Mat qr_;
  Vec h_;
};

/// The column-pivoted Householder QR of a small matrix: Eigen's
/// ColPivHouseholderQR::computeInPlace step for step (the same pivots, norm downdates and
/// rank rule), its reflectors applied column by column on raw arrays. Recomputing one of the
/// last shape allocates nothing.
class SmallColPivQr {
 public:
  using Permutation = Eigen::PermutationMatrix<Eigen::Dynamic, Eigen::Dynamic, int>;

  template <typename A>
  void compute(const A& a) {
    qr_ = a;
    factor();
  }
  const Mat& matrixQR() const { return qr_; }
  const Vec& hCoeffs() const { return h_; }
  const Permutation& colsPermutation() const { return perm_; }
  Index nonzeroPivots() const { return nonzero_; }
  Index cols() const { return qr_.cols(); }
  /// Eigen's setThreshold: the relative pivot cut-off of rank().
  void setThreshold(double t) {
    threshold_ = t;
    prescribed_ = true;
  }
  /// Eigen's rank(): pivots above |largest pivot| · the threshold (default ε · min(rows,
  /// cols)).
  Index rank() const {
    const double rel = prescribed_ ? threshold_
                                   : std::numeric_limits<double>::epsilon() *
                                         static_cast<double>(std::min(qr_.rows(), qr_.cols()));
    const double t = std::abs(max_pivot_) * rel;
    Index k = 0;
    for (Index i = 0; i < nonzero_; ++i) k += std::abs(qr_.coeff(i, i)) > t;
    return k;
  }

 private:
  void factor() {
    const Index rows = qr_.rows(), cols = qr_.cols(), size = std::min(rows, cols);
    const double eps = std::numeric_limits<double>::epsilon();
    h_.resize(size);
    transpositions_.resize(cols);
    updated_.resize(cols);
    direct_.resize(cols);
    for (Index k = 0; k < cols; ++k) updated_[k] = direct_[k] = qr_.col(k).norm();
    const double big = cols ? updated_.maxCoeff() * eps : 0.0;
    const double threshold_helper = big * big / static_cast<double>(rows);
    const double downdate_threshold = std::sqrt(eps);
    nonzero_ = size;
    max_pivot_ = 0.0;
    for (Index k = 0; k < size; ++k) {
      Index biggest;
      const double b = updated_.tail(cols - k).maxCoeff(&biggest);
      biggest += k;
      if (nonzero_ == size && b * b < threshold_helper * static_cast<double>(rows - k))
        nonzero_ = k;
      transpositions_[k] = biggest;
      if (k != biggest) {
        qr_.col(k).swap(qr_.col(biggest));
        std::swap(updated_[k], updated_[biggest]);
        std::swap(direct_[k], direct_[biggest]);
      }
      const Index rem = rows - k;
      double* c = qr_.data() + k * rows + k;
      const double tau = make_reflector(c, rem);
      const double beta = c[0];
      h_[k] = tau;
      if (std::abs(beta) > max_pivot_) max_pivot_ = std::abs(beta);
      for (Index j = k + 1; j < cols; ++j) reflect(c + 1, tau, rem, qr_.data() + j * rows + k);
      for (Index j = k + 1; j < cols; ++j) {
        if (updated_[j] == 0.0) continue;
        double t = std::abs(qr_(k, j)) / updated_[j];
        t = (1.0 + t) * (1.0 - t);
        t = t < 0.0 ? 0.0 : t;
        const double ratio = updated_[j] / direct_[j];
        if (t * (ratio * ratio) <= downdate_threshold) {
          direct_[j] = qr_.col(j).tail(rows - k - 1).norm();
          updated_[j] = direct_[j];
        } else {
          updated_[j] *= std::sqrt(t);
        }
      }
    }
    perm_.setIdentity(static_cast<int>(cols));
    for (Index k = 0; k < size; ++k)
      perm_.applyTranspositionOnTheRight(static_cast<int>(k),
                                         static_cast<int>(transpositions_[k]));
  }

  friend class SmallCod;
  Mat qr_;
  Vec h_, updated_, direct_;
  Eigen::Matrix<Index, Eigen::Dynamic, 1> transpositions_;
  Permutation perm_;
  Index nonzero_ = 0;
  double max_pivot_ = 0.0;
  double threshold_ = 0.0;
  bool prescribed_ = false;
};

/// The complete orthogonal decomposition of a small matrix: Eigen's
/// CompleteOrthogonalDecomposition (the same accessors, the same rank rule and Z
/// reflectors) on a SmallColPivQr. The threshold is set before compute().
class SmallCod {
 public:
  void setThreshold(double t) { qr_.setThreshold(t); }
  template <typename A>
  void compute(const A& a) {
    qr_.compute(a);
    complete();
  }
  Index rank() const { return qr_.rank(); }
  Index cols() const { return qr_.cols(); }
  const Mat& matrixQTZ() const { return qr_.qr_; }
  const Mat& matrixT() const { return qr_.qr_; }
  const Vec& hCoeffs() const { return qr_.hCoeffs(); }
  const Vec& zCoeffs() const { return z_; }
  const SmallColPivQr::Permutation& colsPermutation() const { return qr_.colsPermutation(); }

 private:
  // CompleteOrthogonalDecomposition::computeInPlace after the pivoted QR.
  void complete() {
    Mat& qr = qr_.qr_;
    const Index rank = qr_.rank(), cols = qr.cols(), rows = qr.rows();
    z_.resize(std::min(rows, cols));
    temp_.resize(cols);
    if (rank >= cols) return;
    for (Index k = rank - 1; k >= 0; --k) {
      if (k != rank - 1) qr.col(k).head(k + 1).swap(qr.col(rank - 1).head(k + 1));
      double beta;
      qr.row(k).tail(cols - rank + 1).makeHouseholderInPlace(z_(k), beta);
      qr(k, rank - 1) = beta;
      if (k > 0)
        qr.topRightCorner(k, cols - rank + 1)
            .applyHouseholderOnTheRight(qr.row(k).tail(cols - rank).adjoint(), z_(k),
                                        temp_.data());
      if (k != rank - 1) qr.col(k).head(k + 1).swap(qr.col(rank - 1).head(k + 1));
    }
  }

  SmallColPivQr qr_;
  Vec z_, temp_;
};

/// out (a.cols(), b.cols()) = aᵀ b by dot products of contiguous columns: the small
/// products of a level (a few rows on its free basis), without the blocked product's
/// packing.
template <typename A, typename B, typename O>
void product_tn(const A& a, const B& b, O&& out) {
  for (Index j = 0; j < b.cols(); ++j)
    for (Index i = 0; i < a.cols(); ++i) out(i, j) = a.col(i).dot(b.col(j));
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
template <typename Cod, typename Rhs, typename Dst>
void cod_solve(const Cod& cod, const Rhs& rhs, Dst&& dst, Vec& c, Vec& y) {
  const Index rank = cod.rank(), cols = cod.cols(), nr = rhs.size();
  if (rank == 0) {
    dst.setZero();
    return;
  }
  // c and y serve solves of other sizes: grown only, their heads used
  if (c.size() < nr) c.resize(nr);
  if (y.size() < cols) y.resize(cols);
  auto cc = c.head(nr);
  cc = rhs;
  apply_reflectors(cod.matrixQTZ(), cod.hCoeffs(), rank, true, cc);
  auto yy = y.head(cols);
  yy.head(rank) = cod.matrixT().topLeftCorner(rank, rank).template triangularView<Eigen::Upper>()
                     .solve(cc.head(rank));
  if (rank < cols) {
    // Zᴴ (z; 0): applyZAdjointOnTheLeftInPlace
    yy.tail(cols - rank).setZero();
    double work = 0.0;
    for (Index k = 0; k < rank; ++k) {
      if (k != rank - 1) std::swap(yy[k], yy[rank - 1]);
      yy.segment(rank - 1, cols - rank + 1)
          .applyHouseholderOnTheLeft(cod.matrixQTZ().row(k).tail(cols - rank).adjoint(),
                                     cod.zCoeffs()(k), &work);
      if (k != rank - 1) std::swap(yy[k], yy[rank - 1]);
    }
  }
  permute(cod.colsPermutation(), yy, dst);
}

/// qr.solve(rhs) into dst (qr.cols(),), step for step as Eigen's
/// ColPivHouseholderQR::_solve_impl, with `c` (rhs's size) as scratch.
template <typename QR, typename Rhs, typename Dst>
void qr_solve(const QR& qr, const Rhs& rhs, Dst&& dst, Vec& c) {
  const Index nz = qr.nonzeroPivots();
  if (nz == 0) {
    dst.setZero();
    return;
  }
  if (c.size() < rhs.size()) c.resize(rhs.size());  // grown only, its head used
  auto cc = c.head(rhs.size());
  cc = rhs;
  apply_q(qr, true, cc, nz);
  qr.matrixQR().topLeftCorner(nz, nz).template triangularView<Eigen::Upper>().solveInPlace(
      cc.head(nz));
  const auto& perm = qr.colsPermutation().indices();
  for (Index i = 0; i < nz; ++i) dst[perm.coeff(i)] = cc[i];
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

  /// The SVD of A (m, r) given as Aᵀ (r, m).
  void compute_transposed(const Eigen::Ref<const Mat>& At) {
    m_ = At.cols();
    r_ = At.rows();
    wide_ = m_ < r_;
    empty_ = m_ == 0 || r_ == 0;
    if (empty_) {
      s.resize(0);
      return;
    }
    if (wide_) qr_.compute(At);
    else qr_.compute(At.transpose());
    decompose_r();
  }

  void compute(const Eigen::Ref<const Mat>& A) {
    m_ = A.rows();
    r_ = A.cols();
    wide_ = m_ < r_;
    empty_ = m_ == 0 || r_ == 0;
    if (empty_) {
      s.resize(0);
      return;
    }
    if (wide_) qr_.compute(A.transpose());
    else qr_.compute(A);
    decompose_r();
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
  void V(Index k, Mat& out) const {
    if (!wide_ && !empty_) {
      out = W().leftCols(k);
      return;
    }
    out.setZero(r_, k);
    if (k == 0 || empty_) return;
    out.topRows(m_) = W().leftCols(k);
    apply_q_left(out);
  }

  /// An orthonormal basis (r, r − k) of the complement of V's first k columns, into out.
  void complement(Index k, Mat& out) const {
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
    apply_q_left(out);
  }

  /// Z's first r columns (n, r) replaced in place by Z · complement(k) (n, r − k), the
  /// level's Householder reflectors applied to Z directly; returns r − k. `tmp` is scratch.
  Index shrink_in_place(Mat& Z, Index k, Mat& tmp) const {
    if (empty_) return r_;
    const Index n = Z.rows();
    if (!wide_) {
      tmp.resize(n, r_ - k);
      tmp.noalias() = Z.leftCols(r_) * W().rightCols(r_ - k);
      Z.leftCols(r_ - k) = tmp;
      return r_ - k;
    }
    auto ZQ = Z.leftCols(r_);
    apply_reflectors_right(qr_.matrixQR(), qr_.hCoeffs(), qr_.hCoeffs().size(), ZQ);
    if (m_ > k) {
      tmp.resize(n, m_ - k);
      tmp.noalias() = ZQ.leftCols(m_) * W().rightCols(m_ - k);
    }
    // Z Q's trailing r − m columns move to columns m − k.. (a forward copy: columns are
    // contiguous, the target lies before the source)
    if (k > 0)
      std::copy(Z.data() + m_ * n, Z.data() + r_ * n, Z.data() + (m_ - k) * n);
    if (m_ > k) Z.leftCols(m_ - k) = tmp;
    return r_ - k;
  }

 private:
  void decompose_r() {
    const Mat& QR = qr_.matrixQR();
    if (wide_) R_ = QR.topRows(m_).triangularView<Eigen::Upper>().transpose();
    else R_ = QR.topRows(r_).triangularView<Eigen::Upper>();
    svd_.compute(R_, Eigen::ComputeFullU | Eigen::ComputeFullV);
    s.resize(wide_ ? m_ : r_);
    s = svd_.singularValues();
  }

  /// out ← Q out (Q of the level's QR).
  void apply_q_left(Mat& out) const {
    apply_reflectors_left(qr_.matrixQR(), qr_.hCoeffs(), qr_.hCoeffs().size(), false, out);
  }

  /// U (m, m) for a wide A, U_R (r, r) for a tall one.
  const Mat& U() const { return svd_.matrixU(); }
  /// (m, m) for a wide A, V (r, r) for a tall one.
  const Mat& W() const { return svd_.matrixV(); }

  Index m_ = 0, r_ = 0;
  bool wide_ = false, empty_ = true;
  SmallQr qr_;  ///< of Aᵀ (wide A) or of A (tall A)
  Mat R_;       ///< Rᵀ (m, m) for a wide A, R (r, r) for a tall one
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
