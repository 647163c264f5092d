// State-feedback Tube MRAC (Section 3, Theorem 1), one fixed step at a time
// in the order of SPEC §5.
#pragma once

#include <Eigen/Dense>

#include <cmath>

#include "tmrac/adaptive_law.hpp"
#include "tmrac/discretization.hpp"
#include "tmrac/errors.hpp"
#include "tmrac/lyapunov.hpp"
#include "tmrac/projection.hpp"
#include "tmrac/reference_model.hpp"
#include "tmrac/tube.hpp"

namespace tmrac {

//! What a step did with its sample.
enum class StepStatus {
  ok = 0,             //!< u computed, internal state advanced
  invalid_input = 1,  //!< non-finite or mis-sized x or r: last good u returned, state untouched
  invalid_output = 2  //!< the computed u was not finite: last good u returned, state untouched
};

struct StateFeedbackParameters {
  double dt{1e-3};          //!< controller step h [s]
  Eigen::MatrixXd Q;        //!< Lyapunov weight Q = Q^T > 0, n x n; empty: identity
  Eigen::MatrixXd gamma_i;  //!< integral gain Gamma_I = Gamma_I^T > 0, (n+1) x (n+1)
  Eigen::MatrixXd gamma_p;  //!< proportional gain Gamma_p = Gamma_p^T >= 0; empty: zero
  bool tube{true};          //!< false: classical MRAC, u_c = 0 and theta_c unused
  Band band{};              //!< [u_c^-, u_c^+]
  double gamma_c{1.0};      //!< theta_c adaptation gain, > 0
  double eps{0.5};          //!< lower bound on |theta_r*| = s (1 + theta_c*), > 0
  int sign{1};              //!< s = sign(theta_r*), +1 or -1
  Eigen::VectorXd theta0;   //!< initial integral state theta_I(0), n+1; empty: zero
  double theta_c0{0.0};     //!< initial theta_c, clipped into s (1 + theta_c) >= eps
  Eigen::VectorXd xr0;      //!< initial reference state, n; empty: zero
};

//! Plant order N fixed at compile time, or Eigen::Dynamic.
//! The constructor validates and allocates (it throws InvalidParameter);
//! step() neither allocates nor throws.
template <int N = Eigen::Dynamic>
class StateFeedbackTMRAC {
 public:
  static constexpr int M = N == Eigen::Dynamic ? Eigen::Dynamic : N + 1;
  using State = Eigen::Matrix<double, N, 1>;
  using Regressor = Eigen::Matrix<double, M, 1>;
  using Parameters = StateFeedbackParameters;

  StateFeedbackTMRAC(const ReferenceModel& reference, const Parameters& p)
      : n_(reference.order()),
        reference_(reference),
        ref_(reference.A, reference.b, p.dt),
        law_(n_ + 1, p.gamma_i, p.gamma_p, p.theta0, p.dt, p.sign),
        gain_(p.gamma_c, p.eps, p.sign, p.theta_c0, p.dt),
        dt_(p.dt),
        tube_(p.tube),
        band_(p.band) {
    check::order<N>(n_, "A_r");
    const Eigen::MatrixXd Q = p.Q.size() == 0 ? Eigen::MatrixXd::Identity(n_, n_) : p.Q;
    check::shape(Q, n_, n_, "Q");
    P_ = solve_lyapunov(reference.A, Q);
    Pb_ = P_ * reference.b;
    if (p.tube) check::band(p.band.lower, p.band.upper, "tube");
    if (p.xr0.size() != 0) {
      check::shape(p.xr0, n_, 1, "xr0");
      check::finite(p.xr0, "xr0");
      xr0_ = p.xr0;
    } else {
      xr0_ = State::Zero(n_);
    }
    e_ = State::Zero(n_);
    xr_ = State::Zero(n_);
    omega_ = Regressor::Zero(n_ + 1);
    eta_ = Regressor::Zero(n_ + 1);
    theta_ = Regressor::Zero(n_ + 1);
    reset();
  }

  //! One controller step at t_k: reads x_k and r_k, returns u_k (held until
  //! the next step) and advances the reference model, theta_I and theta_c.
  //! A bad sample returns the last good u and leaves every state untouched.
  template <class Derived>
  double step(const Eigen::MatrixBase<Derived>& x, double r) noexcept {
    if (x.size() != n_ || !std::isfinite(r) || !x.allFinite()) {
      status_ = StepStatus::invalid_input;
      return u_;
    }
    xr_ = ref_.state();
    e_ = x - xr_;
    S_ = e_.dot(Pb_);
    if constexpr (N == Eigen::Dynamic) {
      omega_.head(n_) = x;
    } else {
      omega_.template head<N>() = x;
    }
    omega_(n_) = r;
    eta_ = S_ * omega_;
    law_.gains(eta_, theta_);
    v_ = theta_.dot(omega_);
    theta_c_ = gain_.value();
    if (tube_) {
      uc_ = tube_argmin(v_, 1.0 + theta_c_, band_);
      ua_ = v_ + theta_c_ * uc_;
    } else {
      uc_ = 0.0;
      ua_ = v_;
    }
    const double u = ua_ + uc_;
    if (!std::isfinite(u)) {
      status_ = StepStatus::invalid_output;
      return u_;
    }
    u_ = u;
    ref_.advance(r + uc_);
    law_.advance(eta_);
    if (tube_) gain_.advance(S_, uc_);
    status_ = StepStatus::ok;
    return u_;
  }

  //! Back to the initial state given at construction.
  void reset() noexcept {
    ref_.set_state(xr0_);
    law_.reset();
    gain_.reset();
    xr_ = xr0_;
    e_.setZero();
    omega_.setZero();
    eta_.setZero();
    law_.gains(eta_, theta_);
    theta_c_ = gain_.value();
    S_ = v_ = ua_ = uc_ = u_ = 0.0;
    status_ = StepStatus::ok;
  }

  //! Moves the band between steps; an invalid band (non-finite or
  //! lower > upper) is refused and the old one kept.
  bool set_band(double lower, double upper) noexcept {
    const Band b{lower, upper};
    if (!b.valid()) return false;
    band_ = b;
    return true;
  }

  // Configuration.
  Eigen::Index order() const noexcept { return n_; }
  double dt() const noexcept { return dt_; }
  bool tube_enabled() const noexcept { return tube_; }
  const Band& band() const noexcept { return band_; }
  int sign() const noexcept { return gain_.sign(); }
  double eps() const noexcept { return gain_.eps(); }
  const Eigen::MatrixXd& P() const noexcept { return P_; }
  const ReferenceModel& reference() const noexcept { return reference_; }
  //! The discretised reference model, in its current state.
  const ZohSystem<N>& reference_discrete() const noexcept { return ref_; }
  const State& xr0() const noexcept { return xr0_; }

  // Signals of the last step, all at its instant t_k.
  StepStatus status() const noexcept { return status_; }
  const State& e() const noexcept { return e_; }
  const State& xr() const noexcept { return xr_; }
  double S() const noexcept { return S_; }
  const Regressor& omega() const noexcept { return omega_; }
  const Regressor& eta() const noexcept { return eta_; }
  const Regressor& theta() const noexcept { return theta_; }
  double theta_c() const noexcept { return theta_c_; }
  double v() const noexcept { return v_; }
  double ua() const noexcept { return ua_; }
  double uc() const noexcept { return uc_; }
  double u() const noexcept { return u_; }

  // Internal state carried to the next step.
  const State& xr_state() const noexcept { return ref_.state(); }
  const Regressor& theta_i_state() const noexcept { return law_.theta_i(); }
  double theta_c_state() const noexcept { return gain_.value(); }

 private:
  Eigen::Index n_;
  ReferenceModel reference_;
  ZohSystem<N> ref_;
  PIAdaptiveLaw<M> law_;
  CorrectionGain gain_;
  double dt_;
  bool tube_;
  Band band_;
  Eigen::MatrixXd P_;
  State Pb_;
  State xr0_;

  StepStatus status_ = StepStatus::ok;
  State e_, xr_;
  Regressor omega_, eta_, theta_;
  double S_ = 0.0, v_ = 0.0, theta_c_ = 0.0, ua_ = 0.0, uc_ = 0.0, u_ = 0.0;
};

}  // namespace tmrac
