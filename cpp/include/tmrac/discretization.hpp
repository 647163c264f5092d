// Exact zero-order-hold discretisation and the discrete LTI system it yields.
#pragma once

#include <Eigen/Core>

#include "tmrac/errors.hpp"
#include "tmrac/hot.hpp"

namespace tmrac {

//! Largest |A|_1 h that zoh() accepts: up to it the relative error of Gamma
//! stays below ~1e-10 (it grows about linearly in |A|_1 h).
inline constexpr double zoh_max_norm_step = 1e6;

//! Discrete pair of `x' = A x + b u` with `u` held on `[kh, (k+1)h)`:
//! `Phi = e^{A h}`, `Gamma = ∫_0^h e^{A τ} dτ b`, from one exponential of the
//! augmented matrix [[A, b], [0, 0]] h (Eigen's MatrixFunctions, in
//! cpp/src/discretization.cpp). Allocates; call at setup only. Throws
//! InvalidParameter for non-finite A or b ("A", "b"), h not > 0 or
//! |A|_1 h > zoh_max_norm_step ("dt"; the result would lose accuracy) and
//! for a result that overflows ("A").
void zoh(const Eigen::MatrixXd& A, const Eigen::VectorXd& b, double h, Eigen::MatrixXd& Phi,
         Eigen::VectorXd& Gamma);

//! `x_{k+1} = Phi x_k + Gamma u_k`, state of order `N` (or `Eigen::Dynamic`).
//! Construction allocates (for dynamic sizes); `advance` does not.
template <int N = Eigen::Dynamic>
class ZohSystem {
 public:
  using Vector = Eigen::Matrix<double, N, 1>;
  using Matrix = Eigen::Matrix<double, N, N>;

  ZohSystem() = default;

  ZohSystem(const Eigen::MatrixXd& A, const Eigen::VectorXd& b, double h) {
    check::square(A, "A");
    check::order<N>(A.rows(), "A");
    check::shape(b, A.rows(), 1, "b");
    check::finite(A, "A");
    check::finite(b, "b");
    check::positive(h, "dt");
    Eigen::MatrixXd Phi;
    Eigen::VectorXd Gamma;
    zoh(A, b, h, Phi, Gamma);
    Phi_ = Phi;
    Gamma_ = Gamma;
    x_ = Vector::Zero(A.rows());
    next_ = Vector::Zero(A.rows());
  }

  //! The same system at another compile-time size (fixed <-> dynamic).
  template <int M>
  explicit ZohSystem(const ZohSystem<M>& other)
      : Phi_(other.Phi()), Gamma_(other.Gamma()), x_(other.state()), next_(other.state()) {}

  Eigen::Index order() const noexcept { return x_.size(); }
  const Matrix& Phi() const noexcept { return Phi_; }
  const Vector& Gamma() const noexcept { return Gamma_; }
  const Vector& state() const noexcept { return x_; }

  template <class Derived>
  void set_state(const Eigen::MatrixBase<Derived>& x) noexcept {
    x_ = x;
  }

  TMRAC_HOT void advance(double u) noexcept {
    if constexpr (N == Eigen::Dynamic) {
      next_.noalias() = Phi_ * x_;  // a member: a temporary would allocate
      x_ = next_ + Gamma_ * u;
    } else {
      const Vector next = Phi_ * x_;  // kept in registers
      x_ = next + Gamma_ * u;
    }
  }

 private:
  Matrix Phi_;
  Vector Gamma_;
  Vector x_;
  Vector next_;
};

}  // namespace tmrac
