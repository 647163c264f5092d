// Output-feedback Tube MRAC (Section 4, Theorem 2) for plants of relative
// degree one, one fixed step at a time in the order of SPEC §5.
#pragma once

#include <Eigen/Core>

#include <cmath>
#include <string>

#include "tmrac/controller_state.hpp"
#include "tmrac/discretization.hpp"
#include "tmrac/errors.hpp"
#include "tmrac/reference_model.hpp"
#include "tmrac/transfer_function.hpp"
#include "tmrac/tube_adaptation.hpp"

namespace tmrac {

struct OutputFeedbackParameters : AdaptationParameters {
  //! lambda(s), monic Hurwitz of degree n-1, highest power first; for n = 1 empty or {1}.
  Eigen::VectorXd lambda;
  Eigen::VectorXd xr0;  //!< initial reference state; empty: zero
};

//! The filter realisation of H_f(s) = [s^{n-2}, ..., s, 1]^T / lambda(s):
//! x' = Lambda x + e_1 v with Lambda the companion matrix of lambda, so the
//! state itself is H_f[v] in that order.
StateSpace filter_realization(const Eigen::VectorXd& lambda);

//! Throws unless W_r = c_r^T (sI - A_r)^{-1} b_r is of relative degree one and SPR.
void check_output_reference(const ReferenceModel& reference);

//! Throws unless the plant c^T (sI - A)^{-1} b suits Theorem 2: relative
//! degree one, minimum phase (unless allowed otherwise), and its
//! high-frequency gain of sign s * sign(k_r).
void check_output_plant(const StateSpace& plant, const ReferenceModel& reference, int sign,
                        bool allow_nonminimum_phase);

namespace detail {
//! lambda for a plant of order n: [1] (or empty) for n = 1, else monic Hurwitz of degree n - 1.
Eigen::VectorXd checked_lambda(const Eigen::VectorXd& lambda, Eigen::Index n);
//! Throws unless order >= 1.
Eigen::Index checked_output_order(Eigen::Index order);
}  // namespace detail

//! Plant order N and reference order NR fixed at compile time, or Eigen::Dynamic.
//! The constructor validates and allocates (it throws InvalidParameter);
//! step() neither allocates nor throws.
template <int N = Eigen::Dynamic, int NR = Eigen::Dynamic>
class OutputFeedbackTMRAC
    : public AdaptationAccessors<OutputFeedbackTMRAC<N, NR>,
                                 N == Eigen::Dynamic ? Eigen::Dynamic : 2 * N> {
 public:
  static constexpr int NF = N == Eigen::Dynamic ? Eigen::Dynamic : N - 1;
  static constexpr int M = N == Eigen::Dynamic ? Eigen::Dynamic : 2 * N;
  using Regressor = Eigen::Matrix<double, M, 1>;
  using FilterState = Eigen::Matrix<double, NF, 1>;
  using ReferenceState = Eigen::Matrix<double, NR, 1>;
  using Parameters = OutputFeedbackParameters;

  //! order: n, the degree of the plant's denominator D(s).
  OutputFeedbackTMRAC(const ReferenceModel& reference, Eigen::Index order, const Parameters& p)
      : n_(checked_order(order)),
        // A_r's order is checked before ref_ (fixed at NR) would name it "A".
        reference_((check::order<NR>(reference.order(), "A_r"), reference)),
        ref_(reference.A, reference.b, p.dt),
        core_(2 * n_, p),
        dt_(p.dt) {
    check_output_reference(reference);
    c_r_ = reference.c;
    lambda_ = checked_lambda(p.lambda, n_);
    if (n_ > 1) {
      const StateSpace f = filter_realization(lambda_);
      filter_u_ = ZohSystem<NF>(f.A, f.b, p.dt);
      filter_y_ = filter_u_;
    }
    if (p.xr0.size() != 0) {
      check::shape(p.xr0, reference.order(), 1, "xr0");
      check::finite(p.xr0, "xr0");
      xr0_ = p.xr0;
    } else {
      xr0_ = ReferenceState::Zero(reference.order());
    }
    omega_ = Regressor::Zero(2 * n_);
    reset();
  }

  //! The same controller, state and last signals at other compile-time
  //! sizes (fixed <-> dynamic); throws InvalidParameter if an order differs.
  template <int N2, int NR2>
  explicit OutputFeedbackTMRAC(const OutputFeedbackTMRAC<N2, NR2>& o)
      : n_((check::order<N>(o.n_, "order"), o.n_)),
        reference_(o.reference_),
        ref_((check::order<NR>(o.reference_.order(), "A_r"), o.ref_)),
        core_(o.core_),
        dt_(o.dt_),
        filter_u_(o.filter_u_),
        filter_y_(o.filter_y_),
        lambda_(o.lambda_),
        c_r_(o.c_r_),
        xr0_(o.xr0_),
        status_(o.status_),
        omega_(o.omega_),
        yr_(o.yr_),
        e_(o.e_),
        u_(o.u_) {}

  //! One controller step at t_k: reads y_k and r_k, returns u_k (held until
  //! the next step) and advances the reference model, the filters, theta_I
  //! and theta_c. A bad sample returns the last good u and changes no state.
  TMRAC_HOT double step(double y, double r) noexcept {
    if (!std::isfinite(y) || !std::isfinite(r)) {
      status_ = StepStatus::invalid_input;
      return u_;
    }
    yr_ = c_r_.dot(ref_.state());
    e_ = y - yr_;
    omega_(0) = y;
    omega_.segment(1, n_ - 1) = filter_u_.state();
    omega_.segment(n_, n_ - 1) = filter_y_.state();
    omega_(2 * n_ - 1) = r;
    const double u = core_.compute(omega_, e_, r, u_);
    if (!std::isfinite(u) || !core_.prepare()) {  // a non-finite u, or an overflowing update
      status_ = StepStatus::invalid_output;
      return u_;
    }
    u_ = u;
    ref_.advance(core_.reference_input(r));
    if (n_ > 1) {
      filter_u_.advance(u);
      filter_y_.advance(y);
    }
    core_.advance();
    status_ = core_.control_lost() ? StepStatus::control_lost : StepStatus::ok;
    return u_;
  }

  //! Back to the initial state given at construction (filters at zero).
  void reset() noexcept {
    ref_.set_state(xr0_);
    if (n_ > 1) {
      filter_u_.set_state(FilterState::Zero(n_ - 1));
      filter_y_.set_state(FilterState::Zero(n_ - 1));
    }
    core_.reset();
    omega_.setZero();
    yr_ = c_r_.dot(xr0_);
    e_ = u_ = 0.0;
    status_ = StepStatus::ok;
  }

  //! The adapted state, to be saved. Allocates.
  ControllerState state() const {
    ControllerState s;
    s.xr = ref_.state();
    s.theta_i = core_.law().theta_i();
    s.theta_c = core_.correction().value();
    s.x1 = Eigen::VectorXd(filter_u_.state());
    s.x2 = Eigen::VectorXd(filter_y_.state());
    s.u = u_;
    s.band = core_.band();
    return s;
  }

  //! Continues from a saved state; throws InvalidParameter and changes
  //! nothing if it does not fit this controller.
  void set_state(const ControllerState& s) {
    detail::check_state(s, reference_.order(), 2 * n_, n_ - 1, core_.tube_enabled(), core_.sign(),
                        core_.correction().edge(), core_.law().robust());
    ref_.set_state(s.xr);
    if (n_ > 1) {
      filter_u_.set_state(s.x1);
      filter_y_.set_state(s.x2);
    }
    core_.restore(s.theta_i, s.theta_c, core_.tube_enabled() ? s.band : core_.band());
    u_ = s.u;
    status_ = StepStatus::ok;
  }

  // Configuration.
  Eigen::Index order() const noexcept { return n_; }
  double dt() const noexcept { return dt_; }
  const Eigen::VectorXd& lambda() const noexcept { return lambda_; }
  const ReferenceModel& reference() const noexcept { return reference_; }
  const ZohSystem<NR>& reference_discrete() const noexcept { return ref_; }
  const ZohSystem<NF>& filter_discrete() const noexcept { return filter_u_; }
  const ReferenceState& xr0() const noexcept { return xr0_; }
  const ReferenceState& c_r() const noexcept { return c_r_; }

  // Signals of the last step, all at its instant t_k.
  StepStatus status() const noexcept { return status_; }
  double e() const noexcept { return e_; }
  double yr() const noexcept { return yr_; }
  const Regressor& omega() const noexcept { return omega_; }
  double u() const noexcept { return u_; }

  // Internal state carried to the next step.
  const ReferenceState& xr_state() const noexcept { return ref_.state(); }
  const FilterState& x1_state() const noexcept { return filter_u_.state(); }
  const FilterState& x2_state() const noexcept { return filter_y_.state(); }

 private:
  static Eigen::Index checked_order(Eigen::Index order) {
    check::order<N>(detail::checked_output_order(order), "order");
    return order;
  }

  static Eigen::VectorXd checked_lambda(const Eigen::VectorXd& lambda, Eigen::Index n) {
    return detail::checked_lambda(lambda, n);
  }

  template <int, int>
  friend class OutputFeedbackTMRAC;
  friend class AdaptationAccessors<OutputFeedbackTMRAC<N, NR>, M>;

  Eigen::Index n_;
  ReferenceModel reference_;
  ZohSystem<NR> ref_;
  TubeAdaptation<M> core_;
  double dt_;
  ZohSystem<NF> filter_u_, filter_y_;
  Eigen::VectorXd lambda_;
  ReferenceState c_r_, xr0_;

  StepStatus status_ = StepStatus::ok;
  Regressor omega_;
  double yr_ = 0.0, e_ = 0.0, u_ = 0.0;
};

}  // namespace tmrac
