// PI adaptive law (10) written with an integral state:
//   theta = theta_I - s Gamma_p eta,   theta_I' = -s Gamma_I eta,
// integrated by forward Euler at the controller step h. The s on the
// proportional term makes it -2 eta^T Gamma_p eta / |theta_r*| in V' for
// either sign (SPEC §2 omits it, which destabilises s = -1 for Gamma_p > 0).
#pragma once

#include <Eigen/Core>

#include <cmath>
#include <limits>

#include "tmrac/errors.hpp"
#include "tmrac/hot.hpp"
#include "tmrac/robust.hpp"

namespace tmrac {

template <int M = Eigen::Dynamic>
class PIAdaptiveLaw {
 public:
  using Vector = Eigen::Matrix<double, M, 1>;
  using Matrix = Eigen::Matrix<double, M, M>;

  PIAdaptiveLaw() = default;

  //! gamma_i symmetric positive definite, gamma_p symmetric positive
  //! semidefinite, theta0 the initial integral state (empty means zero).
  //! m is the regressor size; gamma_p empty means zero.
  PIAdaptiveLaw(Eigen::Index m, const Eigen::MatrixXd& gamma_i, const Eigen::MatrixXd& gamma_p,
                const Eigen::VectorXd& theta0, double h, int sign,
                const RobustModification& robust = {}) {
    check::order<M>(m, "gamma_i");
    check::shape(gamma_i, m, m, "gamma_i");
    check::positive_definite(gamma_i, "gamma_i");
    const Eigen::MatrixXd Gp = gamma_p.size() == 0 ? Eigen::MatrixXd::Zero(m, m) : gamma_p;
    check::shape(Gp, m, m, "gamma_p");
    check::positive_semidefinite(Gp, "gamma_p");
    check::positive(h, "dt");
    check::sign(sign, "sign");
    if (theta0.size() != 0) {
      check::shape(theta0, m, 1, "theta0");
      check::finite(theta0, "theta0");
      theta0_ = theta0;
    } else {
      theta0_ = Vector::Zero(m);
    }
    gamma_p_ = (sign * 0.5) * (Gp + Gp.transpose());
    step_gain_ = (h * sign * 0.5) * (gamma_i + gamma_i.transpose());
    leak_gain_ = (h * 0.5) * (gamma_i + gamma_i.transpose());
    // Diagonal gains (the usual gamma * I) take m products instead of m^2;
    // the off-diagonal terms would add exact zeros, so the result is the same.
    diagonal_ = is_diagonal(gamma_p_) && is_diagonal(step_gain_);
    gamma_p_diag_ = gamma_p_.diagonal();
    step_gain_diag_ = step_gain_.diagonal();
    leak_gain_diag_ = leak_gain_.diagonal();
    robust::check(robust, m, Eigen::VectorXd(theta0_));
    robust_ = robust;
    leaking_ = robust.leaks();
    ball_ = std::isfinite(robust.ball_radius);
    box_ = robust.box_lower.size() != 0;
    if (box_) {
      box_lower_ = robust.box_lower;
      box_upper_ = robust.box_upper;
    }
    leak_ = Vector::Zero(m);
    work_ = Vector::Zero(m);
    theta_i_ = theta0_;
    next_ = theta0_;
  }

  //! The same law at another compile-time size (fixed <-> dynamic).
  template <int M2>
  explicit PIAdaptiveLaw(const PIAdaptiveLaw<M2>& o)
      : gamma_p_(o.gamma_p_),
        step_gain_(o.step_gain_),
        leak_gain_(o.leak_gain_),
        diagonal_(o.diagonal_),
        gamma_p_diag_(o.gamma_p_diag_),
        step_gain_diag_(o.step_gain_diag_),
        leak_gain_diag_(o.leak_gain_diag_),
        robust_(o.robust_),
        leaking_(o.leaking_),
        ball_(o.ball_),
        box_(o.box_),
        box_lower_(o.box_ ? Vector(o.box_lower_) : Vector::Zero(o.theta_i_.size())),
        box_upper_(o.box_ ? Vector(o.box_upper_) : Vector::Zero(o.theta_i_.size())),
        leak_(o.leak_),
        work_(o.work_),
        theta0_(o.theta0_),
        theta_i_(o.theta_i_),
        next_(o.next_) {}

  Eigen::Index size() const noexcept { return theta_i_.size(); }
  const Vector& theta_i() const noexcept { return theta_i_; }
  const Vector& theta0() const noexcept { return theta0_; }

  template <class Derived>
  void set_theta_i(const Eigen::MatrixBase<Derived>& theta_i) noexcept {
    theta_i_ = theta_i;
  }

  //! theta = theta_I - s Gamma_p eta.
  template <class DerivedEta, class DerivedTheta>
  TMRAC_HOT void gains(const Eigen::MatrixBase<DerivedEta>& eta,
                       Eigen::MatrixBase<DerivedTheta>& theta) const noexcept {
    if (diagonal_) {
      theta = theta_i_ - gamma_p_diag_.cwiseProduct(eta);
    } else {
      theta.noalias() = theta_i_ - gamma_p_ * eta;
    }
  }

  //! theta^T omega for theta = theta_I - s Gamma_p (S omega), evaluated as
  //! theta_I^T omega - S omega^T (s Gamma_p) omega (equal up to rounding): both
  //! products need omega only, so S, the end of the longest dependency chain
  //! (through the reference model), enters in one last multiply-add.
  template <class DerivedOmega>
  TMRAC_HOT double response(const Eigen::MatrixBase<DerivedOmega>& omega, double S) noexcept {
    if (diagonal_) {
      return theta_i_.dot(omega) - S * gamma_p_diag_.cwiseProduct(omega).dot(omega);
    }
    work_.noalias() = gamma_p_ * omega;
    return theta_i_.dot(omega) - S * work_.dot(omega);
  }

  const RobustModification& robust() const noexcept { return robust_; }

  //! The next theta_I = Pi(theta_I - h s Gamma_I eta - h sigma Gamma_I theta_I), with
  //! sigma = the fixed, switching and e-modification terms (S for the last), into a
  //! buffer that commit() takes; false if it is not finite (an update that overflows),
  //! so that the caller can refuse the step with theta_I unchanged.
  template <class DerivedEta>
  TMRAC_HOT bool prepare(const Eigen::MatrixBase<DerivedEta>& eta, double S = 0.0) noexcept {
    double sigma = 0.0;
    if (leaking_) sigma = leak(S);
    // The same operations as theta_I -= ... in place (Eigen evaluates a - M b as a copy of
    // a, then a matrix-vector product subtracted from it), into next_.
    if (diagonal_) {
      next_ = theta_i_ - step_gain_diag_.cwiseProduct(eta);
    } else {
      next_.noalias() = theta_i_ - step_gain_ * eta;
    }
    if (leaking_) next_ -= sigma * leak_;
    if (ball_ || box_) project(next_);
    return detail::all_finite(next_);
  }
  //! theta_I <- the last prepare()'s (a swap: no copy at dynamic size).
  TMRAC_HOT void commit() noexcept { theta_i_.swap(next_); }

  //! prepare() and commit() whatever the result.
  template <class DerivedEta>
  TMRAC_HOT void advance(const Eigen::MatrixBase<DerivedEta>& eta, double S = 0.0) noexcept {
    prepare(eta, S);
    commit();
  }

  void reset() noexcept { theta_i_ = theta0_; }

 private:
  template <int>
  friend class PIAdaptiveLaw;

  //! leak_ = h Gamma_I theta_I before the step; returns sigma of this step.
  double leak(double S) noexcept {
    const double sigma = robust_.sigma + robust_.nu * std::abs(S) +
                         robust::switching_sigma(theta_i_.norm(), robust_.sigma0, robust_.M0);
    if (diagonal_) {
      leak_ = leak_gain_diag_.cwiseProduct(theta_i_);
    } else {
      leak_.noalias() = leak_gain_ * theta_i_;
    }
    return sigma;
  }

  //! Pi: onto the ball, then the box.
  void project(Vector& theta) const noexcept {
    if (ball_) {
      double norm = theta.norm();
      // Entries above about 1e154 overflow the sum of squares, and radius / inf would zero
      // theta: the norm is then taken of theta scaled by its largest entry (finite norms keep
      // norm()'s bits).
      if (norm == std::numeric_limits<double>::infinity()) {
        const double big = theta.cwiseAbs().maxCoeff();
        norm = big * (theta / big).norm();
      }
      if (norm > robust_.ball_radius) theta *= robust_.ball_radius / norm;
    }
    if (box_) theta = theta.cwiseMax(box_lower_).cwiseMin(box_upper_);
  }

  static bool is_diagonal(const Matrix& a) {
    for (Eigen::Index j = 0; j < a.cols(); ++j) {
      for (Eigen::Index i = 0; i < a.rows(); ++i) {
        if (i != j && a(i, j) != 0.0) return false;
      }
    }
    return true;
  }

  Matrix gamma_p_;    // s Gamma_p
  Matrix step_gain_;  // h s Gamma_I
  Matrix leak_gain_;  // h Gamma_I
  bool diagonal_ = false;  // s Gamma_p and h s Gamma_I both diagonal
  Vector gamma_p_diag_, step_gain_diag_, leak_gain_diag_;
  RobustModification robust_;
  bool leaking_ = false;   // robust_.leaks()
  bool ball_ = false;      // projection onto |theta_I| <= ball_radius
  bool box_ = false;
  Vector box_lower_, box_upper_;
  Vector leak_;       // workspace: h Gamma_I theta_I
  Vector work_;       // workspace: s Gamma_p omega
  Vector theta0_;
  Vector theta_i_;
  Vector next_;  // workspace: prepare()'s theta_I
};

}  // namespace tmrac
