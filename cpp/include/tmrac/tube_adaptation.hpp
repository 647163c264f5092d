// The part of Tube MRAC shared by every controller: from a regressor omega
// and the scalar error signal S (e^T P b_r for state feedback, e for output
// feedback) compute theta, u_c, u_a, u; then advance theta_I and theta_c.
#pragma once

#include <Eigen/Core>

#include <algorithm>
#include <cmath>
#include <limits>

#include "tmrac/adaptive_law.hpp"
#include "tmrac/errors.hpp"
#include "tmrac/hot.hpp"
#include "tmrac/objective.hpp"
#include "tmrac/projection.hpp"
#include "tmrac/robust.hpp"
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
  //! 1: u_c in the regressor through theta_c (Theorem 1/2); 2: u_c treated as a bounded
  //! disturbance, no theta_c and no projection, u_c = clamp(-u_a) (Section 4.8 (ii)).
  int parametrization{1};
  RobustModification robust{};  //!< sigma/e-modification, dead zone, theta projection
  //! Actuator limit |u| <= u_max applied to the returned u [units of u]; inf: none.
  double u_max{std::numeric_limits<double>::infinity()};
  //! With a finite u_max: move the reference model by what the actuator could not
  //! deliver, (u_sat - u) / theta_r estimate, so adaptation does not wind up.
  bool hedge{true};
  //! The second goal u_c minimises over the band (SPEC §10); default: the paper's u^2.
  Objective objective{};
};

//! With hedging, a command beyond the actuator limit by more than control_lost_factor *
//! u_max (|u_command - u| > 50 u_max) means the plant is past what the limited actuator can
//! hold: the step reports StepStatus::control_lost, and the hedge takes the deficit
//! clamped to that size, so the reference model's input stays within
//! r + u_c +/- control_lost_factor * u_max / |theta_r estimate| (<= 50 u_max / eps).
//! 50: the hedged and unhedged test configurations recover from transients of 20-30 u_max.
inline constexpr double control_lost_factor = 50.0;

template <int M = Eigen::Dynamic>
class TubeAdaptation {
 public:
  using Regressor = Eigen::Matrix<double, M, 1>;

  TubeAdaptation() = default;

  TubeAdaptation(Eigen::Index m, const AdaptationParameters& p)
      : law_(m, p.gamma_i, p.gamma_p, p.theta0, p.dt, p.sign, p.robust),
        gain_(p.gamma_c, p.eps, p.sign, p.theta_c0, p.dt),
        tube_(p.tube),
        band_(p.band),
        second_(p.parametrization == 2),
        dead_zone_(p.robust.dead_zone),
        u_max_(p.u_max),
        limited_(std::isfinite(p.u_max)),
        hedge_on_(p.hedge && std::isfinite(p.u_max)),
        paper_(paper(p.objective)),
        objective_(p.objective),
        u_pref0_(p.objective.u_pref) {
    if (p.tube) check::band(p.band.lower, p.band.upper, "tube");
    detail::check_objective(p.objective, p.band, p.tube);
    if (p.parametrization != 1 && p.parametrization != 2) {
      throw InvalidParameter("parametrization",
                             "must be 1 or 2, got " + std::to_string(p.parametrization));
    }
    if (std::isnan(p.u_max) || !(p.u_max > 0.0)) {
      throw InvalidParameter("u_max", "must be > 0 (inf: no limit), got " + check::num(p.u_max));
    }
    eta_ = Regressor::Zero(m);
    theta_ = Regressor::Zero(m);
    reset();
  }

  //! The same adaptation at another compile-time size (fixed <-> dynamic).
  template <int M2>
  explicit TubeAdaptation(const TubeAdaptation<M2>& o)
      : law_(o.law_),
        gain_(o.gain_),
        tube_(o.tube_),
        band_(o.band_),
        second_(o.second_),
        dead_zone_(o.dead_zone_),
        u_max_(o.u_max_),
        limited_(o.limited_),
        hedge_on_(o.hedge_on_),
        paper_(o.paper_),
        eta_(o.eta_),
        theta_(o.theta_),
        S_(o.S_),
        Sdz_(o.Sdz_),
        v_(o.v_),
        theta_c_(o.theta_c_),
        ua_(o.ua_),
        uc_(o.uc_),
        u_cmd_(o.u_cmd_),
        hedge_(o.hedge_),
        theta_c_next_(o.theta_c_next_),
        lost_(o.lost_),
        objective_(o.objective_),
        u_pref0_(o.u_pref0_) {}

  //! Signals of one step from omega and S, for reference r after u_prev; no state changes.
  //! Returns u, limited to |u| <= u_max; not finite if the command is not, or if a
  //! user-defined minimiser returned an inadmissible u_c.
  template <class Derived>
  TMRAC_HOT double compute(const Eigen::MatrixBase<Derived>& omega, double S, double r,
                           double u_prev) noexcept {
    S_ = S;
    const double Sdz = dead_zone_ > 0.0 ? robust::dead_zone(S, dead_zone_) : S;
    Sdz_ = Sdz;
    eta_ = Sdz * omega;
    law_.gains(eta_, theta_);  // recorded; v below does not wait for it
    v_ = law_.response(omega, Sdz);
    theta_c_ = gain_.value();
    // The paper's objective takes tube.hpp's clamp (objective_argmin's result for it) without
    // reading the objective: a step of today's configurations does what it did before §10.
    if (tube_ && !second_) {
      const double g = 1.0 + theta_c_;
      uc_ = paper_ ? tube_argmin(v_, g, band_)
                   : objective_argmin(objective_, v_, g, u_prev, r, band_);
      ua_ = v_ + theta_c_ * uc_;
    } else if (tube_) {
      uc_ = paper_ ? tube_argmin(v_, 1.0, band_)  // (16): clamp(-u_a)
                   : objective_argmin(objective_, v_, 1.0, u_prev, r, band_);
      ua_ = v_;
    } else {
      uc_ = 0.0;
      ua_ = v_;
    }
    u_cmd_ = ua_ + uc_;
    hedge_ = 0.0;
    lost_ = false;
    if (!paper_ && objective_.argmin && tube_ && !(uc_ >= band_.lower && uc_ <= band_.upper)) {
      return std::numeric_limits<double>::quiet_NaN();  // the caller refuses the step
    }
    // Without a limit u is the command itself (the clamp would lengthen u's latency chain);
    // a non-finite u is the caller's to refuse either way.
    return limited_ ? limit() : u_cmd_;
  }

  //! theta_I and theta_c of the next step from the last compute(), taken by advance();
  //! false if either is not finite (an update that overflows: the caller refuses the step).
  TMRAC_HOT bool prepare() noexcept {
    const bool finite = law_.prepare(eta_, S_);
    theta_c_next_ = tube_ && !second_ ? gain_.next(Sdz_, uc_) : gain_.value();
    return finite && std::isfinite(theta_c_next_);
  }

  //! theta_I and theta_c to the next step, from the last prepare().
  TMRAC_HOT void advance() noexcept {
    law_.commit();
    gain_.take(theta_c_next_);
  }

  //! The reference model's input for reference r: r + u_c + hedge. The hedge (0 unless
  //! hedging) is added in every configuration: dropping a + 0.0 would turn a -0 input
  //! into a -0 reference state.
  double reference_input(double r) const noexcept { return r + uc_ + hedge_; }

  //! Added to the reference model's input by the controllers (0 unless hedging).
  double hedge() const noexcept { return hedge_; }
  //! u before the actuator limit.
  double u_command() const noexcept { return u_cmd_; }
  //! Whether the last compute()'s command exceeded the limit by more than
  //! control_lost_factor * u_max, with hedging (never without: wind-up is not reported).
  bool control_lost() const noexcept { return lost_; }

  void reset() noexcept {
    law_.reset();
    gain_.reset();
    objective_.u_pref = u_pref0_;
    eta_.setZero();
    law_.gains(eta_, theta_);
    theta_c_ = gain_.value();
    S_ = Sdz_ = v_ = ua_ = uc_ = u_cmd_ = hedge_ = 0.0;
    lost_ = false;
  }

  bool set_band(double lower, double upper) noexcept {
    const Band b{lower, upper};
    if (!b.valid()) return false;
    band_ = b;
    return true;
  }

  //! Replaces the objective between steps; throws InvalidParameter (and keeps the old one)
  //! if it does not fit the band.
  void set_objective(const Objective& o) {
    detail::check_objective(o, band_, tube_);
    objective_ = o;
    u_pref0_ = o.u_pref;
    paper_ = paper(o);
  }
  const Objective& objective() const noexcept { return objective_; }

  //! The preferred u_c of the next steps (Preference::value), an input like r: reset()
  //! returns to the objective's own; refused unless finite and inside the band. It does not
  //! judge whether the objective uses it (classical, W = 0: it has no effect).
  bool set_u_pref(double u_pref) noexcept {
    if (!(u_pref >= band_.lower && u_pref <= band_.upper)) return false;
    objective_.u_pref = u_pref;
    return true;
  }

  //! Restores theta_I, theta_c and the band (already validated by the caller).
  template <class Derived>
  void restore(const Eigen::MatrixBase<Derived>& theta_i, double theta_c,
               const Band& band) noexcept {
    law_.set_theta_i(theta_i);
    gain_.set_value(theta_c);
    band_ = band;
  }

  Eigen::Index size() const noexcept { return law_.size(); }
  bool tube_enabled() const noexcept { return tube_; }
  int parametrization() const noexcept { return second_ ? 2 : 1; }
  double u_max() const noexcept { return u_max_; }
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

  //! The paper's J = R u^2 (any R > 0), whose minimiser is tube_argmin's clamp.
  static bool paper(const Objective& o) noexcept {
    return !o.argmin && o.effort_only() && !(o.u_bound < std::numeric_limits<double>::infinity());
  }

  //! u_cmd_ limited to |u| <= u_max, the hedge and lost_ set; NaN for a non-finite command.
  double limit() noexcept {
    const double u = std::clamp(u_cmd_, -u_max_, u_max_);
    if (hedge_on_ && u != u_cmd_) {
      // Bounded: through Gamma_p the hedge feeds x_r back into itself with a gain that grows
      // as |omega|^2, a loop that goes unstable in discrete time once the plant runs away.
      double deficit = u - u_cmd_;
      const double cap = control_lost_factor * u_max_;
      lost_ = std::abs(deficit) > cap;
      if (lost_) deficit = std::copysign(cap, deficit);
      hedge_ = deficit / theta_r_estimate();
    }
    return std::isfinite(u_cmd_) ? u : std::numeric_limits<double>::quiet_NaN();
  }

  //! Estimate of theta_r* = b_r / b, bounded away from zero: 1 + theta_c
  //! when theta_c is adapted (its projection keeps s(1 + theta_c) >= eps),
  //! else the r-gain (last entry of theta) clipped to s theta_r >= eps.
  double theta_r_estimate() const noexcept {
    const int s = gain_.sign();
    if (tube_ && !second_) return 1.0 + theta_c_;
    const double tr = theta_(theta_.size() - 1);
    return s * std::max(s * tr, gain_.eps());
  }

  PIAdaptiveLaw<M> law_;
  CorrectionGain gain_;
  bool tube_ = true;
  Band band_;
  bool second_ = false;
  double dead_zone_ = 0.0;
  double u_max_ = std::numeric_limits<double>::infinity();
  bool limited_ = false;   // u_max finite
  bool hedge_on_ = false;
  bool paper_ = true;  // paper(objective_): the step takes tube_argmin
  Regressor eta_, theta_;
  // Sdz_: dz(S), the dead-zoned S that advance() feeds theta_c.
  double S_ = 0.0, Sdz_ = 0.0, v_ = 0.0, theta_c_ = 0.0, ua_ = 0.0, uc_ = 0.0;
  double u_cmd_ = 0.0, hedge_ = 0.0;
  double theta_c_next_ = 0.0;  // prepare()'s theta_c
  bool lost_ = false;  // the command exceeded the limit by more than control_lost_factor u_max
  // Last: read by the step only for objectives other than the paper's.
  Objective objective_;
  double u_pref0_ = 0.0;  // the objective's own u_pref, restored by reset()
};

//! The accessors every controller forwards to its TubeAdaptation (CRTP:
//! Derived keeps it as the private member core_ and befriends this class).
template <class Derived, int M>
class AdaptationAccessors {
 public:
  using Regressor = Eigen::Matrix<double, M, 1>;

  //! Moves the band between steps; an invalid band (non-finite or
  //! lower > upper) is refused and the old one kept.
  bool set_band(double lower, double upper) noexcept { return core().set_band(lower, upper); }
  //! The objective u_c minimises (SPEC §10); set_objective throws InvalidParameter (keeping
  //! the old one) if the new one does not fit; set_u_pref moves Preference::value's point.
  const Objective& objective() const noexcept { return core().objective(); }
  void set_objective(const Objective& o) { core().set_objective(o); }
  bool set_u_pref(double u_pref) noexcept { return core().set_u_pref(u_pref); }

  // Configuration.
  bool tube_enabled() const noexcept { return core().tube_enabled(); }
  int parametrization() const noexcept { return core().parametrization(); }
  double u_max() const noexcept { return core().u_max(); }
  const Band& band() const noexcept { return core().band(); }
  int sign() const noexcept { return core().sign(); }
  double eps() const noexcept { return core().eps(); }

  // Signals of the last step.
  //! u before the actuator limit (equal to u without one).
  double u_command() const noexcept { return core().u_command(); }
  //! Whether the last step's command exceeded u_max by more than control_lost_factor * u_max.
  bool control_lost() const noexcept { return core().control_lost(); }
  //! What hedging added to the reference model's input this step.
  double hedge() const noexcept { return core().hedge(); }
  const Regressor& eta() const noexcept { return core().eta(); }
  const Regressor& theta() const noexcept { return core().theta(); }
  double theta_c() const noexcept { return core().theta_c(); }
  double v() const noexcept { return core().v(); }
  double ua() const noexcept { return core().ua(); }
  double uc() const noexcept { return core().uc(); }

  // Internal state carried to the next step.
  const Regressor& theta_i_state() const noexcept { return core().law().theta_i(); }
  double theta_c_state() const noexcept { return core().correction().value(); }

 private:
  const TubeAdaptation<M>& core() const noexcept {
    return static_cast<const Derived&>(*this).core_;
  }
  TubeAdaptation<M>& core() noexcept { return static_cast<Derived&>(*this).core_; }
};

}  // namespace tmrac
