// The exact minimiser of a small convex box-constrained QP (SPEC §9's u_c step):
//   min ½ zᵀ H z + fᵀ z  over  lower <= z <= upper,  H = Hᵀ ⪰ 0,
// by the active sets: a KKT point is the solution of H z = -f on the free variables with the
// others at a bound, the gradient pointing out of the box at each bound. Every candidate is
// one m x m LDLT solve; the order below reaches the usual case in one to three.
#pragma once

#include <Eigen/Cholesky>
#include <Eigen/Core>

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <utility>

#include "tmrac/errors.hpp"
#include "tmrac/hot.hpp"

namespace tmrac {

//! Largest QP (inputs of a MIMO controller). The worst case tries 3^m + m + 2 active sets
//! (6571 at m = 8: the first, m + 1 updates, then every set), each one m x m LDLT solve,
//! O(m^3). Positive definite H takes one to three on the tests' random problems; a singular
//! H (a flat direction) may need the enumeration.
inline constexpr int box_qp_max_size = 8;

//! KKT tolerance of a candidate, relative to the size of H z and f (and of z and the bounds
//! for feasibility): the gradient on a free variable within it of zero, at a bound within it
//! of the right sign. Relative throughout, so a problem scaled by any factor gets the same
//! answer. 1e-10 accepts the
//! solution's rounding for condition numbers to about 1e5 and rejects wrong active sets,
//! whose gradient is off by the size of the data; a problem that no candidate meets to it
//! gets the candidate of least violation.
inline constexpr double box_qp_tolerance = 1e-10;

//! A pivot of the LDLT below this (relative to max |H_ij|) is a zero: the candidate's
//! reduced system is singular, and its free variables take one of its solutions.
inline constexpr double box_qp_pivot_tolerance = 1e-13;

namespace detail {
//! Throws InvalidParameter naming H, f, lower or upper (shapes, finiteness, symmetry, order).
void check_box_qp(const Eigen::MatrixXd& H, const Eigen::VectorXd& f, const Eigen::VectorXd& lower,
                  const Eigen::VectorXd& upper);
}  // namespace detail

template <int M = Eigen::Dynamic>
class BoxQP {
 public:
  using Matrix = Eigen::Matrix<double, M, M>;
  using Vector = Eigen::Matrix<double, M, 1>;

  BoxQP() : BoxQP(M == Eigen::Dynamic ? 1 : M) {}

  //! Allocates the workspace once (m <= box_qp_max_size); solve() allocates nothing.
  explicit BoxQP(Eigen::Index m) : ldlt_(checked_size(m)) {
    K_ = Matrix::Zero(m, m);
    z_ = z_raw_ = rhs_ = g_ = best_ = Vector::Zero(m);
  }

  Eigen::Index size() const noexcept { return z_.size(); }
  //! Active sets tried by the last solve().
  int candidates() const noexcept { return tried_; }

  //! z = the minimiser; true when a candidate met the KKT conditions to box_qp_tolerance,
  //! false when z is the candidate of least violation. z lies in the box either way.
  template <class DH, class Df, class Dl, class Du, class Dz>
  bool solve(const Eigen::MatrixBase<DH>& H, const Eigen::MatrixBase<Df>& f,
             const Eigen::MatrixBase<Dl>& lower, const Eigen::MatrixBase<Du>& upper,
             Eigen::MatrixBase<Dz>& z) noexcept {
    const int m = static_cast<int>(z_.size());
    tried_ = 0;
    best_violation_ = std::numeric_limits<double>::infinity();
    h_scale_ = H.cwiseAbs().maxCoeff();
    f_scale_ = f.cwiseAbs().maxCoeff();
    // 1: all free (bounds that coincide stay fixed).
    Pattern p{};
    for (int i = 0; i < m; ++i) p[i] = lower(i) == upper(i) ? at_lower : free;
    bool ok = try_pattern(H, f, lower, upper, p);
    // 2: up to m + 1 primal-dual updates from there: fix what left the box, free what
    // pushes into it.
    for (int it = 0; !ok && it <= m; ++it) {
      Pattern q = p;
      for (int i = 0; i < m; ++i) {
        if (lower(i) == upper(i)) continue;
        if (z_raw_(i) < lower(i)) {
          q[i] = at_lower;
        } else if (z_raw_(i) > upper(i)) {
          q[i] = at_upper;
        } else if ((p[i] == at_lower && g_(i) < 0.0) || (p[i] == at_upper && g_(i) > 0.0)) {
          q[i] = free;
        }
      }
      if (q == p) break;
      p = q;
      ok = try_pattern(H, f, lower, upper, p);
    }
    // 3: every active set, in a fixed order.
    if (!ok) {
      Pattern c{};
      while (!ok) {
        if (admissible(c, lower, upper)) ok = try_pattern(H, f, lower, upper, c);
        int i = 0;
        while (i < m && ++c[i] == 3) c[i++] = 0;
        if (i == m) break;
      }
    }
    z = ok ? z_ : best_;
    return ok;
  }

 private:
  static Eigen::Index checked_size(Eigen::Index m) {
    check::order<M>(m, "inputs");
    if (m < 1 || m > box_qp_max_size) {
      throw InvalidParameter("inputs", "the u_c QP takes 1.." + std::to_string(box_qp_max_size) +
                                           " inputs, got " + std::to_string(m));
    }
    return m;
  }

  enum : unsigned char { free = 0, at_lower = 1, at_upper = 2 };
  using Pattern = std::array<unsigned char, box_qp_max_size>;

  template <class Dl, class Du>
  bool admissible(const Pattern& p, const Eigen::MatrixBase<Dl>& lower,
                  const Eigen::MatrixBase<Du>& upper) const noexcept {
    for (Eigen::Index i = 0; i < z_.size(); ++i) {
      if (lower(i) == upper(i) && p[i] != at_lower) return false;  // one candidate for a point
      if (p[i] == at_lower && !std::isfinite(lower(i))) return false;
      if (p[i] == at_upper && !std::isfinite(upper(i))) return false;
    }
    return true;
  }

  //! Solves the candidate into z_ (inside the box), its gradient into g_; true if KKT.
  template <class DH, class Df, class Dl, class Du>
  bool try_pattern(const Eigen::MatrixBase<DH>& H, const Eigen::MatrixBase<Df>& f,
                   const Eigen::MatrixBase<Dl>& lower, const Eigen::MatrixBase<Du>& upper,
                   const Pattern& p) noexcept {
    const Eigen::Index m = z_.size();
    ++tried_;
    // K z = rhs: H's rows on the free variables, rows s e_i (s: H's scale, so that the
    // pivot floor below never drops them) on the fixed ones.
    for (Eigen::Index i = 0; i < m; ++i) {
      z_(i) = p[i] == at_lower ? lower(i) : (p[i] == at_upper ? upper(i) : 0.0);
    }
    const double s = h_scale_ > 0.0 ? h_scale_ : 1.0;
    rhs_.noalias() = H * z_;  // (a product under a minus would take a temporary)
    rhs_ = -rhs_ - f;
    for (Eigen::Index i = 0; i < m; ++i) {
      if (p[i] != free) rhs_(i) = s * z_(i);
    }
    const double pivot_floor = box_qp_pivot_tolerance * s;
    if constexpr (M == 2) {
      solve2(H, p, s, pivot_floor);
    } else {
      K_ = H;
      for (Eigen::Index i = 0; i < m; ++i) {
        if (p[i] == free) continue;
        K_.row(i).setZero();
        K_.col(i).setZero();
        K_(i, i) = s;
      }
      ldlt_.compute(K_);
      // K = P^T L D L^T P solved by plain loops (the same sums at fixed and dynamic sizes,
      // which Eigen's triangular solvers do not promise), zero pivots dropped.
      const auto& LD = ldlt_.matrixLDLT();
      rhs_ = ldlt_.transpositionsP() * rhs_;
      for (Eigen::Index i = 1; i < m; ++i) {
        double acc = rhs_(i);
        for (Eigen::Index j = 0; j < i; ++j) acc -= LD(i, j) * rhs_(j);
        rhs_(i) = acc;
      }
      for (Eigen::Index i = 0; i < m; ++i) {
        rhs_(i) = std::abs(LD(i, i)) > pivot_floor ? rhs_(i) / LD(i, i) : 0.0;
      }
      for (Eigen::Index i = m - 2; i >= 0; --i) {
        double acc = rhs_(i);
        for (Eigen::Index j = i + 1; j < m; ++j) acc -= LD(j, i) * rhs_(j);
        rhs_(i) = acc;
      }
      z_ = ldlt_.transpositionsP().transpose() * rhs_;
    }
    for (Eigen::Index i = 0; i < m; ++i) {  // exactly at their bounds ((s b) / s may round)
      if (p[i] != free) z_(i) = p[i] == at_lower ? lower(i) : upper(i);
    }
    z_raw_ = z_;
    // Feasibility to tolerance (relative to z and the finite bounds), then exactly.
    double violation = 0.0, x_scale = z_.cwiseAbs().maxCoeff();
    for (Eigen::Index i = 0; i < m; ++i) {
      if (std::isfinite(lower(i))) x_scale = std::max(x_scale, std::abs(lower(i)));
      if (std::isfinite(upper(i))) x_scale = std::max(x_scale, std::abs(upper(i)));
    }
    const double x_tol = box_qp_tolerance * x_scale + 1e-300;
    for (Eigen::Index i = 0; i < m; ++i) {
      if (!std::isfinite(z_(i))) violation = std::numeric_limits<double>::infinity();
      const double out = std::max(lower(i) - z_(i), z_(i) - upper(i));
      if (out > 0.0) violation = std::max(violation, out / x_tol);
    }
    z_ = z_.cwiseMax(lower).cwiseMin(upper);
    g_.noalias() = H * z_;
    g_ += f;
    const double g_tol = box_qp_tolerance * (h_scale_ * z_.cwiseAbs().maxCoeff() + f_scale_) +
                         1e-300;
    for (Eigen::Index i = 0; i < m; ++i) {
      const double bad = p[i] == free       ? std::abs(g_(i))
                         : p[i] == at_lower ? (lower(i) == upper(i) ? 0.0 : -g_(i))
                                            : g_(i);
      if (bad > 0.0) violation = std::max(violation, bad / g_tol);
    }
    if (tried_ == 1 || violation < best_violation_) {
      best_violation_ = violation;
      best_ = z_;
    }
    return violation <= 1.0;
  }

  //! The m = 2 case of the above, z_ from rhs_: Eigen's LDLT of the 2 x 2 K operation for
  //! operation (its lower triangle, the larger |diagonal| first; a zero pivot there ends it,
  //! as Eigen's does) and the same substitutions, without Eigen's general loops (the QP is
  //! half of a MIMO step at m = 2). Bit for bit the general path: test_box_qp's fixed <2>
  //! vs dynamic and bench/mimo_sim_bench compare them.
  template <class DH>
  void solve2(const Eigen::MatrixBase<DH>& H, const Pattern& p, double s,
              double pivot_floor) noexcept {
    const bool f0 = p[0] == free, f1 = p[1] == free;
    double d0 = f0 ? H(0, 0) : s, d1 = f1 ? H(1, 1) : s, l = f0 && f1 ? H(1, 0) : 0.0;
    const bool swap = std::abs(d1) > std::abs(d0);
    if (swap) std::swap(d0, d1);
    if (std::abs(d0) > 0.0) {
      l = l / d0;
      d1 -= l * (d0 * l);
    }
    double r0 = rhs_(0), r1 = rhs_(1);
    if (swap) std::swap(r0, r1);
    r1 -= l * r0;
    r0 = std::abs(d0) > pivot_floor ? r0 / d0 : 0.0;
    r1 = std::abs(d1) > pivot_floor ? r1 / d1 : 0.0;
    r0 -= l * r1;
    if (swap) std::swap(r0, r1);
    z_(0) = r0, z_(1) = r1;
  }

  Matrix K_;
  Vector z_, z_raw_, rhs_, g_, best_;
  Eigen::LDLT<Matrix> ldlt_;
  double h_scale_ = 0.0, f_scale_ = 0.0, best_violation_ = 0.0;
  int tried_ = 0;
};

}  // namespace tmrac
