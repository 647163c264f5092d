// State-feedback Tube MRAC for m inputs (SPEC §9), one fixed step at a time in the order of
// SPEC §5. Column j of Θ_I is input j's PI law: exactly the single-input law of
// adaptive_law.hpp with S = s_j and sign S_Λ,jj, so every robust term acts per input. u_c is
// the exact minimiser of (v + G u_c)ᵀ R (v + G u_c) over the box (box_qp.hpp); with one
// input it is the paper's clamp, and the controller is StateFeedbackTMRAC's step for step.
#pragma once

#include <Eigen/Core>

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <type_traits>
#include <vector>

#include "tmrac/adaptive_law.hpp"
#include "tmrac/basis.hpp"
#include "tmrac/box_qp.hpp"
#include "tmrac/errors.hpp"
#include "tmrac/hot.hpp"
#include "tmrac/objective.hpp"
#include "tmrac/projection.hpp"
#include "tmrac/robust.hpp"
#include "tmrac/step_status.hpp"
#include "tmrac/tube.hpp"
#include "tmrac/tube_adaptation.hpp"

namespace tmrac {

//! Size of n + p + m, or Eigen::Dynamic.
constexpr int regressor_size(int n, int m, int p = 0) {
  return n == Eigen::Dynamic || m == Eigen::Dynamic || p == Eigen::Dynamic ? Eigen::Dynamic
                                                                           : n + p + m;
}

//! Discrete pair of x' = A x + B u with u held over a step (exact ZOH); m inputs.
void zoh_inputs(const Eigen::MatrixXd& A, const Eigen::MatrixXd& B, double h, Eigen::MatrixXd& Phi,
                Eigen::MatrixXd& Gamma);

//! x_{k+1} = Phi x_k + Gamma u_k with u of M entries. Construction allocates; advance does not.
template <int N = Eigen::Dynamic, int M = Eigen::Dynamic>
class MimoZoh {
 public:
  using Vector = Eigen::Matrix<double, N, 1>;
  using Input = Eigen::Matrix<double, M, 1>;

  MimoZoh() = default;
  MimoZoh(const Eigen::MatrixXd& A, const Eigen::MatrixXd& B, double h) {
    Eigen::MatrixXd Phi, Gamma;
    zoh_inputs(A, B, h, Phi, Gamma);
    check::order<N>(A.rows(), "A");
    check::order<M>(B.cols(), "B");
    Phi_ = Phi;
    Gamma_ = Gamma;
    x_ = next_ = Vector::Zero(A.rows());
    drive_ = Vector::Zero(A.rows());
  }
  //! The same pair and state at other compile-time sizes (the caller checks them).
  template <int N2, int M2>
  explicit MimoZoh(const MimoZoh<N2, M2>& o)
      : Phi_(o.Phi()), Gamma_(o.Gamma()), x_(o.state()), next_(o.state()), drive_(o.state()) {}

  Eigen::Index order() const noexcept { return x_.size(); }
  Eigen::Index inputs() const noexcept { return Gamma_.cols(); }
  const Eigen::Matrix<double, N, N>& Phi() const noexcept { return Phi_; }
  const Eigen::Matrix<double, N, M>& Gamma() const noexcept { return Gamma_; }
  const Vector& state() const noexcept { return x_; }
  template <class Derived>
  void set_state(const Eigen::MatrixBase<Derived>& x) noexcept {
    x_ = x;
  }

  //! Phi x + Gamma u, both products into members first (the same sums at fixed and dynamic
  //! sizes, and no temporary).
  template <class Derived>
  TMRAC_HOT void advance(const Eigen::MatrixBase<Derived>& u) noexcept {
    next_.noalias() = Phi_ * x_;
    drive_.noalias() = Gamma_ * u;
    x_ = next_ + drive_;
  }

 private:
  Eigen::Matrix<double, N, N> Phi_;
  Eigen::Matrix<double, N, M> Gamma_;
  Vector x_, next_, drive_;
};

//! A simulated plant x' = A x + B (u + d), B = the true B Λ, advanced by exact ZOH.
template <int N = Eigen::Dynamic, int M = Eigen::Dynamic>
class MimoLinearPlant {
 public:
  using Vector = Eigen::Matrix<double, N, 1>;
  using Input = Eigen::Matrix<double, M, 1>;

  MimoLinearPlant(const Eigen::MatrixXd& A, const Eigen::MatrixXd& B, double h,
                  const Eigen::VectorXd& x0 = Eigen::VectorXd())
      : zoh_(A, B, h) {
    if (x0.size() != 0) {
      check::shape(x0, A.rows(), 1, "x0");
      check::finite(x0, "x0");
      x0_ = x0;
    } else {
      x0_ = Vector::Zero(A.rows());
    }
    input_ = Input::Zero(B.cols());
    reset();
  }

  Eigen::Index order() const noexcept { return zoh_.order(); }
  Eigen::Index inputs() const noexcept { return zoh_.inputs(); }
  const Vector& state() const noexcept { return zoh_.state(); }
  const MimoZoh<N, M>& discrete() const noexcept { return zoh_; }
  void reset() noexcept { zoh_.set_state(x0_); }

  template <class DU, class DD>
  void advance(const Eigen::MatrixBase<DU>& u, const Eigen::MatrixBase<DD>& d) noexcept {
    input_ = u + d;
    zoh_.advance(input_);
  }
  template <class DU>
  void advance(const Eigen::MatrixBase<DU>& u) noexcept {
    zoh_.advance(u);
  }

 private:
  MimoZoh<N, M> zoh_;
  Vector x0_;
  Input input_;
};

//! What a user-defined MIMO minimiser sees (u = v + G u_c, G column-major m x m); it writes
//! u_c (m entries, inside [lower, upper]) to `uc`.
struct MimoArgminProblem {
  Eigen::Index m;
  const double* v;
  const double* G;
  const double* u_prev;
  const double* r;
  const double* lower;
  const double* upper;
};
using MimoArgminFunction = void (*)(const MimoArgminProblem& problem, double* uc, void* data);

//! SPEC §10 for m inputs, besides the effort weight R (MimoParameters::R):
//! J = u^T R u + (u - u_prev)^T R_rate (u - u_prev) + (u_c - u_pref)^T W (u_c - u_pref).
struct MimoObjective {
  Eigen::MatrixXd R_rate;  //!< m x m, symmetric >= 0; empty: zero
  Eigen::MatrixXd W;       //!< m x m, symmetric >= 0; empty: zero
  Objective::Preference preference{Objective::Preference::value};
  Eigen::VectorXd u_pref;  //!< m entries inside the band; empty: zero
  //! |u| <= u_bound where the band allows: one input only (inf: none).
  double u_bound{std::numeric_limits<double>::infinity()};
  MimoArgminFunction argmin{nullptr};  //!< a user-defined minimiser instead
  void* argmin_data{nullptr};
};

struct MimoParameters {
  double dt{1e-3};            //!< controller step h [s]
  Eigen::MatrixXd gamma_i;    //!< Gamma_I = Gamma_I^T > 0, (n+m) x (n+m)
  Eigen::MatrixXd gamma_p;    //!< Gamma_p = Gamma_p^T >= 0; empty: zero
  bool tube{true};            //!< false: classical MRAC, u_c = 0
  Eigen::VectorXd lower;      //!< u_c^-, m entries
  Eigen::VectorXd upper;      //!< u_c^+, m entries
  double gamma_c{1.0};        //!< Theta_c adaptation gain, > 0
  double eps{0.5};            //!< bound on S_Λ,ii (1 + Theta_c,ii), > 0
  Eigen::VectorXi sign;       //!< diagonal of S_Λ, m entries of +-1; empty: all +1
  Eigen::MatrixXd theta0;     //!< Theta_I(0), (n+m) x m; empty: zero
  int parametrization{1};     //!< 1: Theta_c adapted; 2: u_c a bounded disturbance (G = I)
  RobustModification robust;  //!< per input (column); box_lower/upper unused here
  Eigen::MatrixXd box_lower;  //!< projection of Theta_I onto a box, (n+m) x m; empty: off
  Eigen::MatrixXd box_upper;
  Eigen::VectorXd u_max;      //!< per-input actuator limit, m entries (inf: none); empty: none
  bool hedge{true};  //!< move the reference model by what the actuator could not deliver
  Eigen::MatrixXd Q;  //!< Lyapunov weight, n x n; empty: identity
  Eigen::MatrixXd R;  //!< effort weight R = R^T > 0, m x m; empty: identity
  Eigen::MatrixXd B;  //!< known input matrix, n x m, full column rank; empty: B_r
  Eigen::VectorXd xr0;  //!< initial reference state, n; empty: zero
  MimoObjective objective;  //!< the second goal's other terms (SPEC §10); default none
};

//! The saved state of a MIMO controller.
struct MimoState {
  Eigen::VectorXd xr;  //!< reference-model state, n
  Eigen::MatrixXd theta_i;  //!< Theta_I, (n+m) x m
  Eigen::MatrixXd theta_c;  //!< Theta_c, m x m
  Eigen::VectorXd u;  //!< last good control, m
  Eigen::VectorXd lower, upper;  //!< current band (ignored by classical controllers)
};

namespace detail {
//! What construction computes once: validated copies and P. Throws InvalidParameter.
struct MimoSetup {
  Eigen::MatrixXd A_r, B_r, B, P, PB, R, gamma_p, theta0, box_lower, box_upper;
  Eigen::MatrixXd R_rate, W;  // zero when not given
  Eigen::VectorXd u_pref;
  bool effort_only = true;    // R_rate = W = 0
  Eigen::VectorXd lower, upper, u_max, xr0;
  Eigen::VectorXi sign;
  bool identity_R = true;
};
//! p_basis: the basis functions' count (the regressor is n + p_basis + m).
MimoSetup mimo_setup(const Eigen::MatrixXd& A_r, const Eigen::MatrixXd& B_r,
                     const MimoParameters& p, Eigen::Index p_basis = 0);
//! Throws InvalidParameter naming the first field of s that does not fit.
//! Checks o for m inputs and the band (u_pref inside it); fills the setup's copies.
void check_mimo_objective(const MimoObjective& o, Eigen::Index m, bool tube,
                          const Eigen::VectorXd& lower, const Eigen::VectorXd& upper, MimoSetup& s);
void check_mimo_state(const MimoState& s, Eigen::Index n, Eigen::Index p, Eigen::Index m, bool tube,
                      const Eigen::VectorXi& sign, double eps,
                      const std::vector<RobustModification>& robust);
}  // namespace detail

//! Plant order N and inputs M fixed at compile time, or Eigen::Dynamic; Basis the phi(x)
//! of SPEC §11 (basis.hpp; NoBasis: the linear controller). The constructor validates and
//! allocates (it throws InvalidParameter); step() neither allocates nor throws.
template <int N = Eigen::Dynamic, int M = Eigen::Dynamic, class Basis = NoBasis>
class MimoStateFeedbackTMRAC {
 public:
  static constexpr int R = regressor_size(N, M, Basis::Size);
  using State = Eigen::Matrix<double, N, 1>;
  using Input = Eigen::Matrix<double, M, 1>;
  using Regressor = Eigen::Matrix<double, R, 1>;
  using Gains = Eigen::Matrix<double, R, M>;
  using Square = Eigen::Matrix<double, M, M>;
  using Law = PIAdaptiveLaw<R>;
  using Parameters = MimoParameters;

  MimoStateFeedbackTMRAC(const Eigen::MatrixXd& A_r, const Eigen::MatrixXd& B_r,
                         const Parameters& p, const Basis& basis = Basis())
      : basis_(basis),
        setup_(checked_setup(A_r, B_r, p, basis.size())),
        n_(A_r.rows()),
        m_(B_r.cols()),
        p_(basis.size()),
        ref_(A_r, B_r, p.dt),
        qp_(m_),
        dt_(p.dt),
        tube_(p.tube),
        second_(p.parametrization == 2),
        dead_zone_(p.robust.dead_zone),
        hedge_on_(p.hedge && setup_.u_max.array().isFinite().any()),
        limited_(setup_.u_max.array().isFinite().any()) {
    check::order<N>(n_, "A_r");
    check::order<M>(m_, "B_r");
    const Eigen::Index r = n_ + p_ + m_;
    if constexpr (M == Eigen::Dynamic) {
      laws_.reserve(static_cast<std::size_t>(m_));
      gains_.reserve(static_cast<std::size_t>(m_));
    }
    robust_.clear();
    for (Eigen::Index j = 0; j < m_; ++j) {
      RobustModification rj = p.robust;
      rj.box_lower.resize(0), rj.box_upper.resize(0);
      if (setup_.box_lower.size() != 0) {
        rj.box_lower = setup_.box_lower.col(j);
        rj.box_upper = setup_.box_upper.col(j);
      }
      const int s = setup_.sign(j);
      Law law(r, p.gamma_i, setup_.gamma_p, setup_.theta0.col(j), p.dt, s, rj);
      CorrectionGain gain(p.gamma_c, p.eps, s, 0.0, p.dt);
      if constexpr (M == Eigen::Dynamic) {
        laws_.push_back(law), gains_.push_back(gain);
      } else {
        laws_[static_cast<std::size_t>(j)] = law, gains_[static_cast<std::size_t>(j)] = gain;
      }
      robust_.push_back(rj);
    }
    step_gain_c_ = Input::Zero(m_);
    for (Eigen::Index j = 0; j < m_; ++j) step_gain_c_(j) = p.dt * setup_.sign(j) * p.gamma_c;
    PB_ = setup_.PB;
    R_ = setup_.R;
    objective_ = p.objective;
    use_objective();
    lower_ = setup_.lower, upper_ = setup_.upper;
    u_max_ = setup_.u_max;
    xr0_ = setup_.xr0;
    x_in_ = e_ = xr_ = State::Zero(n_);
    omega_ = Regressor::Zero(r);
    eta_ = theta_ = Gains::Zero(r, m_);
    theta_c0_ = Square::Zero(m_, m_);
    for (Eigen::Index j = 0; j < m_; ++j) theta_c0_(j, j) = gain(j).initial();
    theta_c_ = theta_c_state_ = theta_c_next_ = theta_c0_;
    G_ = RG_ = H_ = Square::Zero(m_, m_);
    pref_ = Input::Zero(m_);
    s_ = sdz_ = v_ = ua_ = uc_ = u_cmd_ = u_ = hedge_ = f_ = Rv_ = ur_ = u_step_ = Input::Zero(m_);
    reset();
  }

  //! The same controller, state and last signals at other compile-time sizes (fixed <->
  //! dynamic); throws InvalidParameter if a size differs. Allocates.
  template <int N2, int M2>
  explicit MimoStateFeedbackTMRAC(const MimoStateFeedbackTMRAC<N2, M2, Basis>& o)
      : basis_(o.basis_),
        setup_(o.setup_),
        n_((check::order<N>(o.n_, "A_r"), o.n_)),
        m_((check::order<M>(o.m_, "B_r"), o.m_)),
        p_(o.p_),
        ref_(o.ref_),
        qp_(o.m_),
        dt_(o.dt_),
        tube_(o.tube_),
        second_(o.second_),
        dead_zone_(o.dead_zone_),
        hedge_on_(o.hedge_on_),
        limited_(o.limited_),
        robust_(o.robust_),
        PB_(o.PB_),
        R_(o.R_),
        G_(o.G_),
        RG_(o.RG_),
        H_(o.H_),
        R_rate_(o.R_rate_),
        W_(o.W_),
        RR_(o.RR_),
        objective_(o.objective_),
        scalar_(o.scalar_),
        u_pref_(o.u_pref_),
        pref_(o.pref_),
        theta_c0_(o.theta_c0_),
        theta_c_(o.theta_c_),
        theta_c_state_(o.theta_c_state_),
        theta_c_next_(o.theta_c_next_),
        step_gain_c_(o.step_gain_c_),
        lower_(o.lower_),
        upper_(o.upper_),
        u_max_(o.u_max_),
        xr0_(o.xr0_),
        status_(o.status_),
        x_in_(o.x_in_),
        e_(o.e_),
        xr_(o.xr_),
        omega_(o.omega_),
        eta_(o.eta_),
        theta_(o.theta_),
        s_(o.s_),
        sdz_(o.sdz_),
        v_(o.v_),
        ua_(o.ua_),
        uc_(o.uc_),
        u_cmd_(o.u_cmd_),
        u_(o.u_),
        hedge_(o.hedge_),
        f_(o.f_),
        Rv_(o.Rv_),
        ur_(o.ur_),
        u_step_(o.u_step_),
        lost_(o.lost_),
        qp_tried_(o.qp_tried_) {
    for (Eigen::Index j = 0; j < m_; ++j) {
      const Law law(o.law(j));
      if constexpr (M == Eigen::Dynamic) {
        laws_.push_back(law), gains_.push_back(o.gain(j));
      } else {
        laws_[static_cast<std::size_t>(j)] = law, gains_[static_cast<std::size_t>(j)] = o.gain(j);
      }
    }
  }

  //! One step at t_k: reads x_k and r_k (m entries), returns u_k (held until the next
  //! step). A bad sample returns the last good u and leaves every state untouched.
  template <class DX, class DR>
  TMRAC_HOT const Input& step(const Eigen::MatrixBase<DX>& x,
                              const Eigen::MatrixBase<DR>& r) noexcept {
    if (x.size() != n_ || r.size() != m_ || !detail::all_finite(x) || !detail::all_finite(r)) {
      status_ = StepStatus::invalid_input;
      return u_;
    }
    // x and r are read once, before any member changes: either may be one of them.
    x_in_ = x;
    omega_.tail(m_) = r;
    xr_ = ref_.state();
    e_ = x_in_ - xr_;
    omega_.head(n_) = x_in_;
    if (p_ != 0) {
      auto phi = omega_.segment(n_, p_);
      basis_.evaluate(x_in_, phi);
      if (!detail::all_finite(phi)) {
        status_ = StepStatus::invalid_output;
        return u_;
      }
    }
    for (Eigen::Index j = 0; j < m_; ++j) s_(j) = e_.dot(PB_.col(j));
    compute();
    if (!detail::all_finite(u_step_) ||
        !prepare_gains()) {  // a non-finite u, or an overflowing update
      status_ = StepStatus::invalid_output;
      return u_;
    }
    u_ = u_step_;
    ur_ = omega_.tail(m_) + uc_ + hedge_;
    ref_.advance(ur_);
    advance_gains();
    status_ = lost_ ? StepStatus::control_lost : StepStatus::ok;
    return u_;
  }

  //! Back to the initial state given at construction.
  void reset() noexcept {
    ref_.set_state(xr0_);
    u_pref_ = setup_.u_pref;  // set_u_pref is a per-step input: back to the objective's own
    scalar_.u_pref = setup_.u_pref(0);
    for (Eigen::Index j = 0; j < m_; ++j) law(j).reset();
    theta_c_state_ = theta_c0_;
    theta_c_ = theta_c0_;
    xr_ = xr0_;
    e_.setZero(), omega_.setZero(), eta_.setZero();
    for (Eigen::Index j = 0; j < m_; ++j) {
      auto col = theta_.col(j);
      law(j).gains(eta_.col(j), col);
    }
    s_.setZero(), sdz_.setZero(), v_.setZero(), ua_.setZero(), uc_.setZero();
    u_cmd_.setZero(), u_.setZero(), hedge_.setZero();
    lost_ = false;
    status_ = StepStatus::ok;
  }

  //! Moves the band between steps; an invalid band (non-finite, lower > upper, wrong size)
  //! is refused and the old one kept.
  template <class DL, class DU>
  bool set_band(const Eigen::MatrixBase<DL>& lower, const Eigen::MatrixBase<DU>& upper) noexcept {
    if (lower.size() != m_ || upper.size() != m_) return false;
    for (Eigen::Index j = 0; j < m_; ++j) {
      if (!Band{lower(j), upper(j)}.valid()) return false;
    }
    lower_ = lower, upper_ = upper;
    return true;
  }

  //! Replaces the objective's terms between steps (R stays); throws InvalidParameter naming
  //! the field and keeps the old one if it does not fit. Allocates.
  void set_objective(const MimoObjective& o) {
    detail::MimoSetup s = setup_;
    detail::check_mimo_objective(o, m_, tube_, VectorXdOf(lower_), VectorXdOf(upper_), s);
    setup_ = std::move(s);
    objective_ = o;
    use_objective();
  }
  const MimoObjective& objective() const noexcept { return objective_; }

  //! The preferred u_c of the next steps (Preference::value), an input like r: reset()
  //! returns to the objective's own; refused unless finite and inside the band, entry by entry.
  //! It does not judge whether the objective uses it (classical, W = 0: it has no effect).
  template <class Derived>
  bool set_u_pref(const Eigen::MatrixBase<Derived>& u_pref) noexcept {
    if (u_pref.size() != m_) return false;
    for (Eigen::Index j = 0; j < m_; ++j) {
      if (!(u_pref(j) >= lower_(j) && u_pref(j) <= upper_(j))) return false;
    }
    u_pref_ = u_pref;
    scalar_.u_pref = u_pref_(0);
    return true;
  }

  //! The adapted state, to be saved. Allocates.
  MimoState state() const {
    MimoState s;
    s.xr = ref_.state();
    s.theta_i.resize(n_ + p_ + m_, m_);
    for (Eigen::Index j = 0; j < m_; ++j) s.theta_i.col(j) = law(j).theta_i();
    s.theta_c = theta_c_state_;
    s.u = u_;
    s.lower = lower_, s.upper = upper_;
    return s;
  }

  //! Continues from a saved state; throws InvalidParameter and changes nothing if it does
  //! not fit this controller.
  void set_state(const MimoState& s) {
    detail::check_mimo_state(s, n_, p_, m_, tube_, setup_.sign, eps(), robust_);
    ref_.set_state(s.xr);
    for (Eigen::Index j = 0; j < m_; ++j) law(j).set_theta_i(s.theta_i.col(j));
    theta_c_state_ = s.theta_c;
    for (Eigen::Index j = 0; j < m_; ++j) {
      theta_c_state_(j, j) = gain(j).project(theta_c_state_(j, j));
    }
    if (tube_) lower_ = s.lower, upper_ = s.upper;
    u_ = s.u;
    status_ = StepStatus::ok;
  }

  // Configuration.
  Eigen::Index order() const noexcept { return n_; }
  Eigen::Index inputs() const noexcept { return m_; }
  //! p, the basis functions' count.
  Eigen::Index basis_size() const noexcept { return p_; }
  const Basis& basis() const noexcept { return basis_; }
  double dt() const noexcept { return dt_; }
  bool tube_enabled() const noexcept { return tube_; }
  int parametrization() const noexcept { return second_ ? 2 : 1; }
  double eps() const noexcept { return gain(0).eps(); }
  const Eigen::VectorXi& sign() const noexcept { return setup_.sign; }
  const Eigen::MatrixXd& P() const noexcept { return setup_.P; }
  const Eigen::MatrixXd& A_r() const noexcept { return setup_.A_r; }
  const Eigen::MatrixXd& B_r() const noexcept { return setup_.B_r; }
  const Eigen::MatrixXd& B() const noexcept { return setup_.B; }
  const Eigen::MatrixXd& R_weight() const noexcept { return setup_.R; }
  const Input& u_max() const noexcept { return u_max_; }
  const Input& lower() const noexcept { return lower_; }
  const Input& upper() const noexcept { return upper_; }
  const MimoZoh<N, M>& reference_discrete() const noexcept { return ref_; }
  const State& xr0() const noexcept { return xr0_; }
  //! Active sets the u_c QP tried in the last step (0 when it was not solved).
  int qp_candidates() const noexcept { return qp_tried_; }

  // Signals of the last step, all at its instant t_k.
  StepStatus status() const noexcept { return status_; }
  const State& e() const noexcept { return e_; }
  const State& xr() const noexcept { return xr_; }
  const Input& s() const noexcept { return s_; }
  const Regressor& omega() const noexcept { return omega_; }
  //! phi(x_k), the middle of omega.
  auto phi() const noexcept { return omega_.segment(n_, p_); }
  const Gains& eta() const noexcept { return eta_; }
  const Gains& theta() const noexcept { return theta_; }
  const Square& theta_c() const noexcept { return theta_c_; }
  const Input& v() const noexcept { return v_; }
  const Input& ua() const noexcept { return ua_; }
  const Input& uc() const noexcept { return uc_; }
  const Input& u() const noexcept { return u_; }
  const Input& u_command() const noexcept { return u_cmd_; }
  const Input& hedge() const noexcept { return hedge_; }
  bool control_lost() const noexcept { return lost_; }

  // Internal state carried to the next step.
  const State& xr_state() const noexcept { return ref_.state(); }
  Gains theta_i_state() const {
    Gains t(n_ + p_ + m_, m_);
    for (Eigen::Index j = 0; j < m_; ++j) t.col(j) = law(j).theta_i();
    return t;
  }
  const Square& theta_c_state() const noexcept { return theta_c_state_; }

 private:
  template <int, int, class>
  friend class MimoStateFeedbackTMRAC;

  using Laws = std::conditional_t<M == Eigen::Dynamic, std::vector<Law>,
                                  std::array<Law, static_cast<std::size_t>(M < 1 ? 1 : M)>>;
  using CGains =
      std::conditional_t<M == Eigen::Dynamic, std::vector<CorrectionGain>,
                         std::array<CorrectionGain, static_cast<std::size_t>(M < 1 ? 1 : M)>>;
  Law& law(Eigen::Index j) noexcept { return laws_[static_cast<std::size_t>(j)]; }
  const Law& law(Eigen::Index j) const noexcept { return laws_[static_cast<std::size_t>(j)]; }
  const CorrectionGain& gain(Eigen::Index j) const noexcept {
    return gains_[static_cast<std::size_t>(j)];
  }

  //! Signals of the step from omega_ and s_, into members; u into u_step_.
  TMRAC_HOT void compute() noexcept {
    theta_c_ = theta_c_state_;
    for (Eigen::Index j = 0; j < m_; ++j) {
      const double sj = s_(j);
      const double sdz = dead_zone_ > 0.0 ? robust::dead_zone(sj, dead_zone_) : sj;
      sdz_(j) = sdz;
      eta_.col(j) = sdz * omega_;
      auto col = theta_.col(j);
      law(j).gains(eta_.col(j), col);
      v_(j) = law(j).response(omega_, sdz);
    }
    qp_tried_ = 0;
    if (!detail::all_finite(v_)) {  // the sample is refused: no QP for it
      u_step_.setConstant(std::numeric_limits<double>::quiet_NaN());
      return;
    }
    if (tube_ && !second_) {
      if (m_ == 1 && !objective_.argmin) {  // SPEC §10's scalar form, at every size
        uc_(0) = objective_argmin(scalar_, v_(0), 1.0 + theta_c_(0, 0), u_(0), omega_(n_),
                                  Band{lower_(0), upper_(0)});
      } else {
        G_ = theta_c_.transpose();
        G_.diagonal().array() += 1.0;
        argmin();
      }
      ua_ = v_;
      ua_.noalias() += theta_c_.transpose() * uc_;
    } else if (tube_) {
      if (m_ == 1 && !objective_.argmin) {
        uc_(0) = objective_argmin(scalar_, v_(0), 1.0, u_(0), omega_(n_),
                                  Band{lower_(0), upper_(0)});
      } else {
        G_.setIdentity();
        argmin();
      }
      ua_ = v_;
    } else {
      uc_.setZero();
      ua_ = v_;
    }
    u_cmd_ = ua_ + uc_;
    hedge_.setZero();
    lost_ = false;
    if (objective_.argmin && tube_ && !admissible_uc()) {
      u_step_.setConstant(std::numeric_limits<double>::quiet_NaN());  // the step refuses it
      return;
    }
    if (limited_) {
      limit();
    } else {
      u_step_ = u_cmd_;
    }
  }

  static Eigen::VectorXd VectorXdOf(const Input& v) { return Eigen::VectorXd(v); }

  //! The compile-time sizes first, under the parameters' own names (the members built from
  //! A_r and B_r would throw under theirs).
  static detail::MimoSetup checked_setup(const Eigen::MatrixXd& A_r, const Eigen::MatrixXd& B_r,
                                         const Parameters& p, Eigen::Index p_basis) {
    check::order<N>(A_r.rows(), "A_r");
    check::order<M>(B_r.cols(), "B_r");
    return detail::mimo_setup(A_r, B_r, p, p_basis);
  }

  //! The objective's fixed parts into members (after construction or set_objective).
  void use_objective() {
    R_rate_ = setup_.R_rate;
    W_ = setup_.W;
    RR_ = setup_.R + setup_.R_rate;
    u_pref_ = setup_.u_pref;
    scalar_ = Objective{};
    scalar_.R = setup_.R(0, 0), scalar_.R_rate = setup_.R_rate(0, 0), scalar_.W = setup_.W(0, 0);
    scalar_.preference = objective_.preference;
    scalar_.u_pref = setup_.u_pref(0);
    scalar_.u_bound = objective_.u_bound;
  }

  //! u_c = argmin over the box of J (SPEC §10): H = G^T (R + R_rate) G + W,
  //! f = G^T (R v + R_rate (v - u_prev)) - W u_pref; with R_rate = W = 0, H = G^T R G and
  //! f = G^T R v.
  void argmin() noexcept {
    if (objective_.argmin) {
      const MimoArgminProblem problem{m_,           v_.data(),          G_.data(),
                                      u_.data(),    omega_.data() + n_, lower_.data(),
                                      upper_.data()};
      objective_.argmin(problem, uc_.data(), objective_.argmin_data);
      return;
    }
    if (!setup_.effort_only) {
      if (objective_.preference == Objective::Preference::nearest_zero) {
        pref_ = (-omega_.tail(m_)).cwiseMax(lower_).cwiseMin(upper_);
      } else {
        pref_ = u_pref_;
      }
      RG_.noalias() = RR_.lazyProduct(G_);
      H_.noalias() = G_.transpose().lazyProduct(RG_);
      H_ += W_;
      Rv_.noalias() = R_ * v_;
      f_ = v_ - u_;
      Rv_.noalias() += R_rate_ * f_;
      f_.noalias() = G_.transpose() * Rv_;
      f_.noalias() -= W_ * pref_;
    } else if (setup_.identity_R) {
      // lazyProduct: coefficient-based at every size (Eigen's GEMM would take a workspace)
      H_.noalias() = G_.transpose().lazyProduct(G_);
      f_.noalias() = G_.transpose() * v_;
    } else {
      RG_.noalias() = R_.lazyProduct(G_);
      H_.noalias() = G_.transpose().lazyProduct(RG_);
      Rv_.noalias() = R_ * v_;
      f_.noalias() = G_.transpose() * Rv_;
    }
    qp_.solve(H_, f_, lower_, upper_, uc_);
    qp_tried_ = qp_.candidates();
  }

  bool admissible_uc() const noexcept {
    for (Eigen::Index j = 0; j < m_; ++j) {
      if (!(uc_(j) >= lower_(j) && uc_(j) <= upper_(j))) return false;
    }
    return true;
  }

  //! u_step_ = u_cmd_ limited per input, the hedge and lost_ set (SISO's limit, per input,
  //! with the diagonal estimate of K_r*).
  void limit() noexcept {
    bool finite = true;
    for (Eigen::Index j = 0; j < m_; ++j) {
      const double cmd = u_cmd_(j), um = u_max_(j);
      finite = finite && std::isfinite(cmd);
      const double u = std::clamp(cmd, -um, um);
      if (hedge_on_ && u != cmd) {
        double deficit = u - cmd;
        const double cap = control_lost_factor * um;
        if (std::abs(deficit) > cap) lost_ = true, deficit = std::copysign(cap, deficit);
        hedge_(j) = deficit / theta_r_estimate(j);
      }
      u_step_(j) = u;
    }
    if (!finite) u_step_.setConstant(std::numeric_limits<double>::quiet_NaN());
  }

  //! Input j's estimate of K_r*,jj, bounded away from zero: 1 + Theta_c,jj when Theta_c is
  //! adapted, else the r-gain Theta(n + j, j) clipped to S_Λ,jj Theta >= eps.
  double theta_r_estimate(Eigen::Index j) const noexcept {
    if (tube_ && !second_) return 1.0 + theta_c_(j, j);
    const int s = setup_.sign(j);
    return s * std::max(s * theta_(n_ + p_ + j, j), gain(j).eps());
  }

  //! Theta_I and Theta_c of the next step from the last compute(), taken by advance_gains();
  //! false if any entry is not finite (an update that overflows: the step is refused).
  TMRAC_HOT bool prepare_gains() noexcept {
    bool finite = true;
    for (Eigen::Index j = 0; j < m_; ++j) finite = law(j).prepare(eta_.col(j), s_(j)) && finite;
    if (tube_ && !second_) {
      theta_c_next_ = theta_c_state_;
      for (Eigen::Index j = 0; j < m_; ++j) {
        const double k = step_gain_c_(j) * sdz_(j);
        theta_c_next_.col(j) -= k * uc_;
        theta_c_next_(j, j) = gain(j).project(theta_c_next_(j, j));
      }
      finite = finite && detail::all_finite(theta_c_next_);
    }
    return finite;
  }

  //! Theta_I and Theta_c to the next step, from the last prepare_gains().
  TMRAC_HOT void advance_gains() noexcept {
    for (Eigen::Index j = 0; j < m_; ++j) law(j).commit();
    if (tube_ && !second_) theta_c_state_.swap(theta_c_next_);
  }

  Basis basis_;
  detail::MimoSetup setup_;
  Eigen::Index n_, m_, p_;
  MimoZoh<N, M> ref_;
  BoxQP<M> qp_;
  double dt_;
  bool tube_, second_;
  double dead_zone_;
  bool hedge_on_, limited_;
  Laws laws_;
  CGains gains_;
  std::vector<RobustModification> robust_;
  Eigen::Matrix<double, N, M> PB_;
  Square R_, G_, RG_, H_, R_rate_, W_, RR_;
  MimoObjective objective_;
  Objective scalar_;  // the objective of one input, as the single-input controllers use it
  Input u_pref_, pref_;
  Square theta_c0_, theta_c_, theta_c_state_;
  Square theta_c_next_;  // prepare_gains()' Theta_c
  Input step_gain_c_, lower_, upper_, u_max_;
  State xr0_;

  StepStatus status_ = StepStatus::ok;
  State x_in_, e_, xr_;
  Regressor omega_;
  Gains eta_, theta_;
  Input s_, sdz_, v_, ua_, uc_, u_cmd_, u_, hedge_, f_, Rv_, ur_, u_step_;
  bool lost_ = false;
  int qp_tried_ = 0;
};

}  // namespace tmrac
