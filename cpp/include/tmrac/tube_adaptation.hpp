// The part of Tube MRAC shared by every controller: from a regressor omega
// and the scalar error signal S (e^T P b_r for state feedback, e for output
// feedback) compute theta, u_c, u_a, u; then advance theta_I and theta_c.
#pragma once

#include <Eigen/Dense>

#include "tmrac/adaptive_law.hpp"
#include "tmrac/errors.hpp"
#include "tmrac/projection.hpp"
#include "tmrac/step_status.hpp"
#include "tmrac/tube.hpp"

namespace tmrac {

//! Gains, tube and projection settings common to all controllers.
struct AdaptationParameters {
  double dt{1e-3};          //!< controller step h [s]
  Eigen::MatrixXd gamma_i;  //!< integral gain Gamma_I = Gamma_I^T > 0, m x m (m: regressor size)
  Eigen::MatrixXd gamma_p;  //!< proportional gain Gamma_p = Gamma_p^T >= 0; empty: zero
  bool tube{true};          //!< false: classical MRAC, u_c = 0 and theta_c unused
  Band band{};              //!< [u_c^-, u_c^+]
  double gamma_c{1.0};      //!< theta_c adaptation gain, > 0
  double eps{0.5};          //!< lower bound on |theta_r*| = s (1 + theta_c*), > 0
  int sign{1};              //!< s, +1 or -1
  Eigen::VectorXd theta0;   //!< initial integral state theta_I(0), m; empty: zero
  double theta_c0{0.0};     //!< initial theta_c, clipped into s (1 + theta_c) >= eps
};

template <int M = Eigen::Dynamic>
class TubeAdaptation {
 public:
  using Regressor = Eigen::Matrix<double, M, 1>;

  TubeAdaptation() = default;

  TubeAdaptation(Eigen::Index m, const AdaptationParameters& p)
      : law_(m, p.gamma_i, p.gamma_p, p.theta0, p.dt, p.sign),
        gain_(p.gamma_c, p.eps, p.sign, p.theta_c0, p.dt),
        tube_(p.tube),
        band_(p.band) {
    if (p.tube) check::band(p.band.lower, p.band.upper, "tube");
    eta_ = Regressor::Zero(m);
    theta_ = Regressor::Zero(m);
    reset();
  }

  //! The same adaptation at another compile-time size (fixed <-> dynamic).
  template <int M2>
  explicit TubeAdaptation(const TubeAdaptation<M2>& o)
      : law_(o.law_), gain_(o.gain_), tube_(o.tube_), band_(o.band_), eta_(o.eta_),
        theta_(o.theta_), S_(o.S_), v_(o.v_), theta_c_(o.theta_c_), ua_(o.ua_), uc_(o.uc_) {}

  //! Signals of one step from omega and S; no state changes.
  template <class Derived>
  double compute(const Eigen::MatrixBase<Derived>& omega, double S) noexcept {
    S_ = S;
    eta_ = S * omega;
    law_.gains(eta_, theta_);
    v_ = theta_.dot(omega);
    theta_c_ = gain_.value();
    if (tube_) {
      uc_ = tube_argmin(v_, 1.0 + theta_c_, band_);
      ua_ = v_ + theta_c_ * uc_;
    } else {
      uc_ = 0.0;
      ua_ = v_;
    }
    return ua_ + uc_;
  }

  //! theta_I and theta_c to the next step, from the last compute().
  void advance() noexcept {
    law_.advance(eta_);
    if (tube_) gain_.advance(S_, uc_);
  }

  void reset() noexcept {
    law_.reset();
    gain_.reset();
    eta_.setZero();
    law_.gains(eta_, theta_);
    theta_c_ = gain_.value();
    S_ = v_ = ua_ = uc_ = 0.0;
  }

  bool set_band(double lower, double upper) noexcept {
    const Band b{lower, upper};
    if (!b.valid()) return false;
    band_ = b;
    return true;
  }

  //! Restores theta_I, theta_c and the band (already validated by the caller).
  template <class Derived>
  void restore(const Eigen::MatrixBase<Derived>& theta_i, double theta_c, const Band& band) noexcept {
    law_.set_theta_i(theta_i);
    gain_.set_value(theta_c);
    band_ = band;
  }

  Eigen::Index size() const noexcept { return law_.size(); }
  bool tube_enabled() const noexcept { return tube_; }
  const Band& band() const noexcept { return band_; }
  int sign() const noexcept { return gain_.sign(); }
  double eps() const noexcept { return gain_.eps(); }
  const PIAdaptiveLaw<M>& law() const noexcept { return law_; }
  const CorrectionGain& correction() const noexcept { return gain_; }

  double S() const noexcept { return S_; }
  const Regressor& eta() const noexcept { return eta_; }
  const Regressor& theta() const noexcept { return theta_; }
  double theta_c() const noexcept { return theta_c_; }
  double v() const noexcept { return v_; }
  double ua() const noexcept { return ua_; }
  double uc() const noexcept { return uc_; }

 private:
  template <int>
  friend class TubeAdaptation;

  PIAdaptiveLaw<M> law_;
  CorrectionGain gain_;
  bool tube_ = true;
  Band band_;
  Regressor eta_, theta_;
  double S_ = 0.0, v_ = 0.0, theta_c_ = 0.0, ua_ = 0.0, uc_ = 0.0;
};

}  // namespace tmrac
