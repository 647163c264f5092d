// State-feedback Tube MRAC (Section 3, Theorem 1), one fixed step at a time
// in the order of SPEC §5.
#pragma once

#include <Eigen/Core>

#include <cmath>

#include "tmrac/controller_state.hpp"
#include "tmrac/discretization.hpp"
#include "tmrac/errors.hpp"
#include "tmrac/lyapunov.hpp"
#include "tmrac/reference_model.hpp"
#include "tmrac/tube_adaptation.hpp"

namespace tmrac {

struct StateFeedbackParameters : AdaptationParameters {
  Eigen::MatrixXd Q;    //!< Lyapunov weight Q = Q^T > 0, n x n; empty: identity
  Eigen::VectorXd xr0;  //!< initial reference state, n; empty: zero
};

//! Plant order N fixed at compile time, or Eigen::Dynamic.
//! The constructor validates and allocates (it throws InvalidParameter);
//! step() neither allocates nor throws.
template <int N = Eigen::Dynamic>
class StateFeedbackTMRAC
    : public AdaptationAccessors<StateFeedbackTMRAC<N>,
                                 N == Eigen::Dynamic ? Eigen::Dynamic : N + 1> {
 public:
  static constexpr int M = N == Eigen::Dynamic ? Eigen::Dynamic : N + 1;
  using State = Eigen::Matrix<double, N, 1>;
  using Regressor = Eigen::Matrix<double, M, 1>;
  using Parameters = StateFeedbackParameters;

  StateFeedbackTMRAC(const ReferenceModel& reference, const Parameters& p)
      : n_(checked_order(reference)),
        reference_(reference),
        ref_(reference.A, reference.b, p.dt),
        core_(n_ + 1, p),
        dt_(p.dt) {
    const Eigen::MatrixXd Q = p.Q.size() == 0 ? Eigen::MatrixXd::Identity(n_, n_) : p.Q;
    check::shape(Q, n_, n_, "Q");
    P_ = solve_lyapunov(reference.A, Q);
    Pb_ = P_ * reference.b;
    if (p.xr0.size() != 0) {
      check::shape(p.xr0, n_, 1, "xr0");
      check::finite(p.xr0, "xr0");
      xr0_ = p.xr0;
    } else {
      xr0_ = State::Zero(n_);
    }
    e_ = State::Zero(n_);
    xr_ = State::Zero(n_);
    x_in_ = State::Zero(n_);
    omega_ = Regressor::Zero(n_ + 1);
    reset();
  }

  //! The same controller, state and last signals at another compile-time
  //! order (fixed <-> dynamic); throws InvalidParameter if the order differs.
  template <int N2>
  explicit StateFeedbackTMRAC(const StateFeedbackTMRAC<N2>& o)
      : n_(o.n_),
        reference_(o.reference_),
        ref_((check::order<N>(o.n_, "order"), o.ref_)),
        core_(o.core_),
        dt_(o.dt_),
        P_(o.P_),
        Pb_(o.Pb_),
        xr0_(o.xr0_),
        status_(o.status_),
        e_(o.e_),
        xr_(o.xr_),
        x_in_(o.x_in_),
        omega_(o.omega_),
        u_(o.u_) {}

  //! One controller step at t_k: reads x_k and r_k, returns u_k (held until
  //! the next step) and advances the reference model, theta_I and theta_c.
  //! A bad sample returns the last good u and leaves every state untouched.
  template <class Derived>
  TMRAC_HOT double step(const Eigen::MatrixBase<Derived>& x, double r) noexcept {
    constexpr bool sized = N != Eigen::Dynamic && Derived::SizeAtCompileTime == N;
    if ((!sized && x.size() != n_) || !std::isfinite(r) || !detail::all_finite(x)) {
      status_ = StepStatus::invalid_input;
      return u_;
    }
    // x is read once, before any member changes: x may be one of them (ctrl.xr()).
    if constexpr (N == Eigen::Dynamic) {
      x_in_ = x;
      xr_ = ref_.state();
      e_ = x_in_ - xr_;
      omega_.head(n_) = x_in_;
      omega_(n_) = r;
      return finish(omega_, e_.dot(Pb_), r);
    } else {
      // In locals, which also spares the compiler reloading what a store to a
      // member might have changed; then recorded.
      const State xv = x;
      const State e = xv - ref_.state();
      Regressor omega;
      omega.template head<N>() = xv;
      omega(N) = r;
      xr_ = ref_.state();
      e_ = e;
      omega_ = omega;
      return finish(omega, e.dot(Pb_), r);
    }
  }

  //! Back to the initial state given at construction.
  void reset() noexcept {
    ref_.set_state(xr0_);
    core_.reset();
    xr_ = xr0_;
    e_.setZero();
    omega_.setZero();
    u_ = 0.0;
    status_ = StepStatus::ok;
  }

  //! The adapted state, to be saved. Allocates.
  ControllerState state() const {
    ControllerState s;
    s.xr = ref_.state();
    s.theta_i = core_.law().theta_i();
    s.theta_c = core_.correction().value();
    s.u = u_;
    s.band = core_.band();
    return s;
  }

  //! Continues from a saved state; throws InvalidParameter and changes
  //! nothing if it does not fit this controller.
  void set_state(const ControllerState& s) {
    detail::check_state(s, n_, n_ + 1, 0, core_.tube_enabled(), core_.sign(),
                        core_.correction().edge(), core_.law().robust());
    ref_.set_state(s.xr);
    core_.restore(s.theta_i, s.theta_c, core_.tube_enabled() ? s.band : core_.band());
    u_ = s.u;
    status_ = StepStatus::ok;
  }

  // Configuration.
  Eigen::Index order() const noexcept { return n_; }
  double dt() const noexcept { return dt_; }
  const Eigen::MatrixXd& P() const noexcept { return P_; }
  const ReferenceModel& reference() const noexcept { return reference_; }
  //! The discretised reference model, in its current state.
  const ZohSystem<N>& reference_discrete() const noexcept { return ref_; }
  const State& xr0() const noexcept { return xr0_; }

  // Signals of the last step, all at its instant t_k.
  StepStatus status() const noexcept { return status_; }
  const State& e() const noexcept { return e_; }
  const State& xr() const noexcept { return xr_; }
  double S() const noexcept { return core_.S(); }
  const Regressor& omega() const noexcept { return omega_; }
  double u() const noexcept { return u_; }

  // Internal state carried to the next step.
  const State& xr_state() const noexcept { return ref_.state(); }

 private:
  template <int>
  friend class StateFeedbackTMRAC;
  friend class AdaptationAccessors<StateFeedbackTMRAC<N>, M>;

  //! The rest of step() from the regressor and S.
  TMRAC_HOT double finish(const Regressor& omega, double S, double r) noexcept {
    const double u = core_.compute(omega, S, r, u_);
    if (!std::isfinite(u) || !core_.prepare()) {  // a non-finite u, or an overflowing update
      status_ = StepStatus::invalid_output;
      return u_;
    }
    u_ = u;
    ref_.advance(core_.reference_input(r));
    core_.advance();
    status_ = core_.control_lost() ? StepStatus::control_lost : StepStatus::ok;
    return u_;
  }

  static Eigen::Index checked_order(const ReferenceModel& reference) {
    check::order<N>(reference.order(), "A_r");
    return reference.order();
  }

  Eigen::Index n_;
  ReferenceModel reference_;
  ZohSystem<N> ref_;
  TubeAdaptation<M> core_;
  double dt_;
  Eigen::MatrixXd P_;
  State Pb_;
  State xr0_;

  StepStatus status_ = StepStatus::ok;
  State e_, xr_;
  State x_in_;  // dynamic size: the input, copied before the step changes anything
  Regressor omega_;
  double u_ = 0.0;
};

}  // namespace tmrac
