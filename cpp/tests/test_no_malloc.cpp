// The real-time path (step, advance, reset, set_band) must not allocate.
// Built with EIGEN_RUNTIME_NO_MALLOC (CMakeLists.txt) as its own program.
#include "no_malloc_guard.hpp"  // first: it configures Eigen

#define DOCTEST_CONFIG_IMPLEMENT_WITH_MAIN
#include <doctest/doctest.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <random>
#include <string>
#include <utility>
#include <vector>

#include "test_support.hpp"

namespace {

using Eigen::VectorXd;
constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
constexpr double kInf = std::numeric_limits<double>::infinity();

double sink = 0.0;

template <int N>
void exercise(const tt::Case& c, bool tube) {
  tt::Case cc = c;
  cc.p.tube = tube;
  tmrac::StateFeedbackTMRAC<N> ctrl(tmrac::ReferenceModel(cc.A_r, cc.b_r), cc.p);
  tmrac::LinearPlant<N> plant(cc.A, cc.b, cc.p.dt);
  const Eigen::Index n = ctrl.order();
  double sum = 0.0;
  int refused_accepted = 0, not_ok = 0;

  nm::begin();
  for (int k = 0; k < 3000; ++k) {
    if (k % 1000 == 999) {
      ctrl.reset();
      plant.reset();
    }
    if (k % 50 == 0) {
      const double lo = -1.0 + 0.001 * (k % 200), hi = lo + 1.5;
      ctrl.set_band(lo, hi);
      // Refused bands must not allocate either (nor be accepted).
      refused_accepted += ctrl.set_band(hi, lo) + ctrl.set_band(kNaN, hi);
    }
    const double r = tt::reference(k * cc.p.dt, n == 1 ? 3.0 : 1.0);
    double u;
    if (k % 2 == 0) {
      u = ctrl.step(plant.state(), r);
    } else {  // the caller's vector as a dynamic Map (as from Python)
      u = ctrl.step(Eigen::Map<const VectorXd>(plant.state().data(), n), r);
    }
    not_ok += ctrl.status() != tmrac::StepStatus::ok;
    sum += u + ctrl.theta().sum() + ctrl.omega().sum() + ctrl.e().sum() + ctrl.xr().sum();
    plant.advance(u, 0.01);
  }
  nm::end();

  CHECK_NO_ALLOCATION();
  CHECK(refused_accepted == 0);
  CHECK(not_ok == 0);
  CHECK(std::isfinite(sum));
  sink += sum;
}

//! Bad samples (and a non-finite u): no allocation, every carried state
//! bitwise untouched, the last good u returned, and later steps as if the
//! bad ones never happened.
template <int N>
void bad_samples(const tt::Case& c) {
  using Ctrl = tmrac::StateFeedbackTMRAC<N>;
  const tmrac::ReferenceModel ref(c.A_r, c.b_r);
  Ctrl ctrl(ref, c.p), twin(ref, c.p);
  tmrac::LinearPlant<N> plant(c.A, c.b, c.p.dt);
  const Eigen::Index n = ctrl.order();
  for (int k = 0; k < 300; ++k) {  // leave the initial state first
    const double u = ctrl.step(plant.state(), 1.0);
    twin.step(plant.state(), 1.0);
    plant.advance(u);
  }
  // Snapshots sized here so that assigning them later does not allocate.
  typename Ctrl::Regressor theta_i = ctrl.theta_i_state();
  typename Ctrl::State xr = ctrl.xr_state();
  VectorXd x_bad = plant.state(), x_long = VectorXd::Zero(n + 1), x_short = VectorXd::Zero(n - 1);
  // Finite but so large that eta = S omega overflows: u is not finite.
  const VectorXd x_huge = VectorXd::Constant(n, 1e200);
  int states_changed = 0, u_changed = 0, status_wrong = 0, twin_differs = 0;

  nm::begin();
  for (int k = 0; k < 200; ++k) {
    const double r = 1.0;
    const double good_u = ctrl.step(plant.state(), r);
    const double twin_u = twin.step(plant.state(), r);
    twin_differs += !tt::bitwise_equal(good_u, twin_u);
    status_wrong += ctrl.status() != tmrac::StepStatus::ok;
    theta_i = ctrl.theta_i_state();
    xr = ctrl.xr_state();
    const double theta_c = ctrl.theta_c_state();

    for (int bad = 0; bad < 6 + static_cast<int>(n); ++bad) {
      double u;
      tmrac::StepStatus expected = tmrac::StepStatus::invalid_input;
      x_bad = plant.state();
      switch (bad) {
        case 5:
          u = ctrl.step(x_huge, r);
          expected = tmrac::StepStatus::invalid_output;
          break;
        case 0: u = ctrl.step(plant.state(), kNaN); break;
        case 1: u = ctrl.step(plant.state(), kInf); break;
        case 2: u = ctrl.step(plant.state(), -kInf); break;
        case 3: u = ctrl.step(x_long, r); break;  // mis-sized
        case 4: u = ctrl.step(x_short, r); break;  // size n - 1 (0 for n = 1)
        default:  // NaN or inf in each component in turn
          x_bad(bad - 6) = (k % 2 == 0) ? kNaN : kInf;
          u = ctrl.step(x_bad, r);
      }
      status_wrong += ctrl.status() != expected;
      u_changed += !tt::bitwise_equal(u, good_u);
      states_changed += !tt::bitwise_equal(ctrl.theta_i_state(), theta_i) +
                        !tt::bitwise_equal(ctrl.xr_state(), xr) +
                        !tt::bitwise_equal(ctrl.theta_c_state(), theta_c);
    }
    plant.advance(good_u);
  }
  nm::end();

  CHECK_NO_ALLOCATION();
  CHECK(states_changed == 0);
  CHECK(u_changed == 0);
  CHECK(status_wrong == 0);
  CHECK(twin_differs == 0);
}

//! One configuration of the adaptation: a name and the change from the defaults.
struct Option {
  const char* name;
  void (*apply)(tmrac::AdaptationParameters& p, Eigen::Index m);
};

//! Every option of AdaptationParameters that changes what a step runs.
const Option kOptions[] = {
    {"default", [](tmrac::AdaptationParameters&, Eigen::Index) {}},
    {"sigma", [](tmrac::AdaptationParameters& p, Eigen::Index) { p.robust.sigma = 0.1; }},
    {"switching sigma",
     [](tmrac::AdaptationParameters& p, Eigen::Index) {
       p.robust.sigma0 = 0.5;
       p.robust.M0 = 0.5;  // small: active in the run
     }},
    {"e-modification", [](tmrac::AdaptationParameters& p, Eigen::Index) { p.robust.nu = 0.2; }},
    {"dead zone", [](tmrac::AdaptationParameters& p, Eigen::Index) { p.robust.dead_zone = 0.02; }},
    {"ball",
     [](tmrac::AdaptationParameters& p, Eigen::Index) {
       p.theta0.resize(0);
       p.robust.ball_radius = 1.5;
     }},
    {"box",
     [](tmrac::AdaptationParameters& p, Eigen::Index m) {
       p.theta0.resize(0);
       p.robust.box_lower = VectorXd::Constant(m, -1.0);
       p.robust.box_upper = VectorXd::Constant(m, 1.0);
     }},
    {"u_max with hedging",
     [](tmrac::AdaptationParameters& p, Eigen::Index) {
       p.u_max = 1.0;
       p.hedge = true;
     }},
    {"u_max without hedging",
     [](tmrac::AdaptationParameters& p, Eigen::Index) {
       p.u_max = 1.0;
       p.hedge = false;
     }},
    {"parametrization 2",
     [](tmrac::AdaptationParameters& p, Eigen::Index) { p.parametrization = 2; }},
    {"classical (tube off)", [](tmrac::AdaptationParameters& p, Eigen::Index) { p.tube = false; }},
    {"all robust options and a limit",
     [](tmrac::AdaptationParameters& p, Eigen::Index m) {
       p.theta0.resize(0);
       p.robust.sigma = 0.05;
       p.robust.sigma0 = 0.5;
       p.robust.M0 = 0.5;
       p.robust.nu = 0.1;
       p.robust.dead_zone = 0.01;
       p.robust.ball_radius = 3.0;
       p.robust.box_lower = VectorXd::Constant(m, -2.0);
       p.robust.box_upper = VectorXd::Constant(m, 2.0);
       p.u_max = 1.5;
     }},
};

//! Counts of what went wrong in a run (all must stay zero).
struct Faults {
  int not_ok = 0, bad_status = 0, states_changed = 0, u_changed = 0, refused_accepted = 0;
};

void check_faults(const Faults& f, double sum) {
  CHECK_NO_ALLOCATION();
  CHECK(f.not_ok == 0);
  CHECK(f.bad_status == 0);
  CHECK(f.states_changed == 0);
  CHECK(f.u_changed == 0);
  CHECK(f.refused_accepted == 0);
  CHECK(std::isfinite(sum));
}

//! State feedback in one configuration: steps with band moves and resets, and every
//! 7th step a bad sample (NaN in x, then NaN r) that must change no state.
template <int N>
void state_feedback_option(const tt::Case& c, const Option& option) {
  using Ctrl = tmrac::StateFeedbackTMRAC<N>;
  tt::Case cc = c;
  option.apply(cc.p, c.A_r.rows() + 1);
  Ctrl ctrl(tmrac::ReferenceModel(cc.A_r, cc.b_r), cc.p);
  tmrac::LinearPlant<N> plant(cc.A, cc.b, cc.p.dt);
  static_assert(noexcept(ctrl.step(plant.state(), 1.0)), "step must be noexcept");
  static_assert(noexcept(ctrl.reset()), "reset must be noexcept");
  static_assert(noexcept(ctrl.set_band(0.0, 1.0)), "set_band must be noexcept");
  const Eigen::Index n = ctrl.order();
  typename Ctrl::Regressor theta_i = ctrl.theta_i_state();
  typename Ctrl::State xr = ctrl.xr_state(), x_bad = plant.state();
  Faults f;
  double sum = 0.0;

  nm::begin();
  for (int k = 0; k < 2000; ++k) {
    if (k == 1500) {
      ctrl.reset();
      plant.reset();
    }
    if (k % 50 == 0) {
      ctrl.set_band(-1.0 + 0.001 * (k % 200), 0.5);
      f.refused_accepted += ctrl.set_band(1.0, -1.0) + ctrl.set_band(kNaN, 1.0);
    }
    const double r = tt::reference(k * cc.p.dt, n == 1 ? 3.0 : 1.0);
    const double u = ctrl.step(plant.state(), r);
    f.not_ok += ctrl.status() != tmrac::StepStatus::ok;
    if (k % 7 == 0) {
      theta_i = ctrl.theta_i_state();
      xr = ctrl.xr_state();
      const double theta_c = ctrl.theta_c_state();
      x_bad = plant.state();
      x_bad(k % n) = kNaN;
      double bad_u = ctrl.step(x_bad, r);
      f.u_changed += !tt::bitwise_equal(bad_u, u);
      f.bad_status += ctrl.status() != tmrac::StepStatus::invalid_input;
      bad_u = ctrl.step(plant.state(), kNaN);
      f.u_changed += !tt::bitwise_equal(bad_u, u);
      f.bad_status += ctrl.status() != tmrac::StepStatus::invalid_input;
      f.states_changed += !tt::bitwise_equal(ctrl.theta_i_state(), theta_i) +
                          !tt::bitwise_equal(ctrl.xr_state(), xr) +
                          !tt::bitwise_equal(ctrl.theta_c_state(), theta_c);
    }
    sum += u + ctrl.theta().sum() + ctrl.omega().sum() + ctrl.u_command() + ctrl.hedge();
    plant.advance(u, 0.01);
  }
  nm::end();
  check_faults(f, sum);
  sink += sum;
}

//! Output feedback in one configuration, as state_feedback_option.
template <int N, int NR>
void output_feedback_option(const Option& option) {
  using Ctrl = tmrac::OutputFeedbackTMRAC<N, NR>;
  tt::OutputFeedbackCase c = tt::output_feedback2();
  option.apply(c.p, 4);
  const tmrac::ReferenceModel model(c.reference.A, c.reference.b, c.reference.c);
  Ctrl ctrl(model, 2, c.p);
  tmrac::LinearPlant<> plant(c.plant.A, c.plant.b, c.p.dt, VectorXd(), c.plant.c);
  static_assert(noexcept(ctrl.step(1.0, 1.0)), "step must be noexcept");
  static_assert(noexcept(ctrl.reset()), "reset must be noexcept");
  static_assert(noexcept(ctrl.set_band(0.0, 1.0)), "set_band must be noexcept");
  typename Ctrl::Regressor theta_i = ctrl.theta_i_state();
  typename Ctrl::ReferenceState xr = ctrl.xr_state();
  typename Ctrl::FilterState x1 = ctrl.x1_state(), x2 = ctrl.x2_state();
  Faults f;
  double sum = 0.0;

  nm::begin();
  for (int k = 0; k < 2000; ++k) {
    if (k == 1500) {
      ctrl.reset();
      plant.reset();
    }
    if (k % 50 == 0) {
      ctrl.set_band(-1.0 + 0.001 * (k % 200), 0.5);
      f.refused_accepted += ctrl.set_band(1.0, -1.0) + ctrl.set_band(kNaN, 1.0);
    }
    const double r = tt::reference(k * c.p.dt, 1.0);
    const double y = plant.output();
    const double u = ctrl.step(y, r);
    f.not_ok += ctrl.status() != tmrac::StepStatus::ok;
    if (k % 7 == 0) {
      theta_i = ctrl.theta_i_state();
      xr = ctrl.xr_state();
      x1 = ctrl.x1_state();
      x2 = ctrl.x2_state();
      const double theta_c = ctrl.theta_c_state();
      for (const auto& [yb, rb] : {std::pair{kNaN, r}, std::pair{y, kInf}}) {
        const double bad_u = ctrl.step(yb, rb);
        f.u_changed += !tt::bitwise_equal(bad_u, u);
        f.bad_status += ctrl.status() != tmrac::StepStatus::invalid_input;
      }
      f.states_changed += !tt::bitwise_equal(ctrl.theta_i_state(), theta_i) +
                          !tt::bitwise_equal(ctrl.xr_state(), xr) +
                          !tt::bitwise_equal(ctrl.x1_state(), x1) +
                          !tt::bitwise_equal(ctrl.x2_state(), x2) +
                          !tt::bitwise_equal(ctrl.theta_c_state(), theta_c);
    }
    sum += u + ctrl.theta().sum() + ctrl.omega().sum() + ctrl.u_command() + ctrl.hedge();
    plant.advance(u, 0.01);
  }
  nm::end();
  check_faults(f, sum);
  sink += sum;
}

// ---- MIMO (SPEC §9) -------------------------------------------------------------------

//! A MIMO problem of n states and m inputs: Example 3 for (4, 2), else A_r = -2 I +
//! 0.5 superdiag, B lower bidiagonal (1, 0.5), B_r = B diag(2, 2.5, ...), plant
//! A = A_r - B Λ K^T (matched), B_true = B Λ, Λ = diag(0.6, 0.7, ...); Γ_I = 10 I, Γ_p = I,
//! box ±0.5 per input.
struct MimoCase {
  Eigen::MatrixXd A_r, B_r, A, B_true;
  tmrac::MimoParameters p;
};

MimoCase mimo_case(Eigen::Index n, Eigen::Index m) {
  using Eigen::MatrixXd;
  MimoCase c;
  MatrixXd B = MatrixXd::Zero(n, m);
  if (n == 4 && m == 2) {
    c.A.resize(4, 4);
    c.A << 0, 1, 0, 0, 1, -0.2, 0.5, 0, 0, 0, 0, 1, 0.5, 0, -2, -0.1;
    B(1, 0) = B(3, 1) = 1.0;
    c.A_r.resize(4, 4);
    c.A_r << 0, 1, 0, 0, -4, -3.2, 0, 0, 0, 0, 0, 1, 0, 0, -4, -3.2;
    c.B_r = 4.0 * B;
    c.B_true = B * Eigen::Vector2d(0.6, 0.8).asDiagonal();
  } else {
    c.A_r = -2.0 * MatrixXd::Identity(n, n);
    for (Eigen::Index i = 0; i + 1 < n; ++i) c.A_r(i, i + 1) = 0.5;
    VectorXd kr(m), lambda(m);
    for (Eigen::Index j = 0; j < m; ++j) {
      B(j, j) = 1.0;
      if (j + 1 < n) B(j + 1, j) = 0.5;
      kr(j) = 2.0 + 0.5 * static_cast<double>(j);
      lambda(j) = 0.6 + 0.1 * static_cast<double>(j % 4);
    }
    c.B_r = B * kr.asDiagonal();
    MatrixXd K(n, m);  // K^T: m x n
    for (Eigen::Index i = 0; i < n; ++i)
      for (Eigen::Index j = 0; j < m; ++j) K(i, j) = 0.4 * static_cast<double>((i + 2 * j) % 3 - 1);
    c.B_true = B * lambda.asDiagonal();
    c.A = c.A_r - c.B_true * K.transpose();
  }
  c.p.dt = 1e-3;
  c.p.gamma_i = 10.0 * MatrixXd::Identity(n + m, n + m);
  c.p.gamma_p = MatrixXd::Identity(n + m, n + m);
  c.p.lower = VectorXd::Constant(m, -0.5);
  c.p.upper = VectorXd::Constant(m, 0.5);
  c.p.B = B;
  return c;
}

//! A non-identity effort weight: 2 on the diagonal, 0.5 beside it (SPD).
Eigen::MatrixXd weight(Eigen::Index m) {
  Eigen::MatrixXd R = 2.0 * Eigen::MatrixXd::Identity(m, m);
  for (Eigen::Index i = 0; i + 1 < m; ++i) R(i, i + 1) = R(i + 1, i) = 0.5;
  return R;
}

//! One MIMO configuration (r = n + m regressor entries, m inputs).
struct MimoOption {
  const char* name;
  void (*apply)(tmrac::MimoParameters& p, Eigen::Index r, Eigen::Index m);
};

//! kOptions for the MIMO controller, plus the objective's other terms (SPEC §10).
const MimoOption kMimoOptions[] = {
    {"default", [](tmrac::MimoParameters&, Eigen::Index, Eigen::Index) {}},
    {"sigma", [](tmrac::MimoParameters& p, Eigen::Index, Eigen::Index) { p.robust.sigma = 0.1; }},
    {"switching sigma",
     [](tmrac::MimoParameters& p, Eigen::Index, Eigen::Index) {
       p.robust.sigma0 = 0.5;
       p.robust.M0 = 0.5;
     }},
    {"e-modification",
     [](tmrac::MimoParameters& p, Eigen::Index, Eigen::Index) { p.robust.nu = 0.2; }},
    {"dead zone",
     [](tmrac::MimoParameters& p, Eigen::Index, Eigen::Index) { p.robust.dead_zone = 0.02; }},
    {"ball",
     [](tmrac::MimoParameters& p, Eigen::Index, Eigen::Index) { p.robust.ball_radius = 1.5; }},
    {"box",
     [](tmrac::MimoParameters& p, Eigen::Index r, Eigen::Index m) {
       p.box_lower = Eigen::MatrixXd::Constant(r, m, -1.0);
       p.box_upper = Eigen::MatrixXd::Constant(r, m, 1.0);
     }},
    {"u_max with hedging",
     [](tmrac::MimoParameters& p, Eigen::Index, Eigen::Index m) {
       p.u_max = VectorXd::Constant(m, 1.0);
       p.hedge = true;
     }},
    {"u_max without hedging",
     [](tmrac::MimoParameters& p, Eigen::Index, Eigen::Index m) {
       p.u_max = VectorXd::Constant(m, 1.0);
       p.hedge = false;
     }},
    {"parametrization 2",
     [](tmrac::MimoParameters& p, Eigen::Index, Eigen::Index) { p.parametrization = 2; }},
    {"classical (tube off)",
     [](tmrac::MimoParameters& p, Eigen::Index, Eigen::Index) { p.tube = false; }},
    {"all robust options and a limit",
     [](tmrac::MimoParameters& p, Eigen::Index r, Eigen::Index m) {
       p.robust.sigma = 0.05;
       p.robust.sigma0 = 0.5;
       p.robust.M0 = 0.5;
       p.robust.nu = 0.1;
       p.robust.dead_zone = 0.01;
       p.robust.ball_radius = 3.0;
       p.box_lower = Eigen::MatrixXd::Constant(r, m, -2.0);
       p.box_upper = Eigen::MatrixXd::Constant(r, m, 2.0);
       p.u_max = VectorXd::Constant(m, 1.5);
     }},
    {"objective R_rate and W",
     [](tmrac::MimoParameters& p, Eigen::Index, Eigen::Index m) {
       p.objective.R_rate = 0.5 * Eigen::MatrixXd::Identity(m, m);
       p.objective.W = 0.2 * Eigen::MatrixXd::Identity(m, m);
     }},
};

//! The MIMO controller in one configuration: steps (x as the plant's vector and as a dynamic
//! Map, as from Python) with band moves, refused bands and a reset; every 7th step bad
//! samples (NaN in x, NaN / inf in r, x and r of the wrong size) and every 70th an x so large
//! that u is not finite (its u_c QP sees a non-finite f, so tries every active set: 3^m
//! solves). Each must change no state and return the last good u.
template <int N, int M>
void mimo_option(const MimoCase& c, const MimoOption& option, bool weighted) {
  using Ctrl = tmrac::MimoStateFeedbackTMRAC<N, M>;
  const Eigen::Index n = c.A_r.rows(), m = c.B_r.cols();
  tmrac::MimoParameters p = c.p;
  option.apply(p, n + m, m);
  if (weighted) p.R = weight(m);
  Ctrl ctrl(c.A_r, c.B_r, p);
  tmrac::MimoLinearPlant<N, M> plant(c.A, c.B_true, p.dt);
  using In = typename Ctrl::Input;
  static_assert(noexcept(ctrl.step(plant.state(), std::declval<const In&>())),
                "step must be noexcept");
  static_assert(noexcept(ctrl.reset()), "reset must be noexcept");
  static_assert(noexcept(ctrl.set_band(std::declval<const In&>(), std::declval<const In&>())),
                "set_band must be noexcept");
  // Everything the loop uses, sized here.
  In r = In::Zero(m), r_bad = In::Zero(m), d = In::Constant(m, 0.01), lo = In::Zero(m),
     hi = In::Constant(m, 0.5), u = In::Zero(m), u_good = In::Zero(m);
  typename Ctrl::State x_bad = plant.state();
  const VectorXd x_long = VectorXd::Zero(n + 1), x_short = VectorXd::Zero(n - 1),
                 r_long = VectorXd::Zero(m + 1), lo_long = VectorXd::Constant(m + 1, -1.0),
                 hi_long = VectorXd::Constant(m + 1, 1.0);
  const VectorXd x_huge = VectorXd::Constant(n, 1e200);
  VectorXd x_dyn = VectorXd::Zero(n);
  typename Ctrl::State xr = ctrl.xr_state();
  typename Ctrl::Square theta_c = ctrl.theta_c_state();
  Eigen::MatrixXd theta_i = ctrl.theta_i_state();
  Faults f;
  int invalid_output_wrong = 0, max_candidates = 0;
  double sum = 0.0;
  auto unchanged = [&] {  // pauses the guard: theta_i_state() allocates at dynamic size
    nm::pause();
    const bool same = tt::bitwise_equal(ctrl.theta_i_state(), theta_i) &&
                      tt::bitwise_equal(ctrl.xr_state(), xr) &&
                      tt::bitwise_equal(ctrl.theta_c_state(), theta_c);
    nm::resume();
    return same;
  };

  nm::begin();
  for (int k = 0; k < 2000; ++k) {
    if (k == 1500) {
      ctrl.reset();
      plant.reset();
    }
    if (k % 50 == 0) {
      lo.setConstant(-1.0 + 0.001 * (k % 200));
      hi.setConstant(0.5);
      if (m > 1) hi(1) = lo(1);  // a degenerate band on one input (lower == upper)
      ctrl.set_band(lo, hi);
      f.refused_accepted += ctrl.set_band((hi.array() + 1.0).matrix(), hi);  // lower > upper
      r_bad = lo, r_bad(m - 1) = kNaN;
      f.refused_accepted += ctrl.set_band(r_bad, hi);
      f.refused_accepted += ctrl.set_band(lo_long, hi_long);  // wrong size
    }
    for (Eigen::Index j = 0; j < m; ++j) {
      r(j) = tt::reference(k * p.dt + 0.7 * static_cast<double>(j), j % 2 ? -1.0 : 1.0);
    }
    if (k % 2 == 0) {
      u = ctrl.step(plant.state(), r);
    } else {
      x_dyn = plant.state();
      u = ctrl.step(Eigen::Map<const VectorXd>(x_dyn.data(), n), r);
    }
    f.not_ok += ctrl.status() != tmrac::StepStatus::ok;
    max_candidates = std::max(max_candidates, ctrl.qp_candidates());
    // (before the bad samples: a refused step leaves the states, not the last signals)
    sum += u.sum() + ctrl.theta().sum() + ctrl.omega().sum() + ctrl.u_command().sum() +
           ctrl.hedge().sum() + ctrl.theta_c().sum();
    if (k % 7 == 0) {
      nm::pause();
      theta_i = ctrl.theta_i_state();
      nm::resume();
      xr = ctrl.xr_state();
      theta_c = ctrl.theta_c_state();
      u_good = u;
      x_bad = plant.state();
      x_bad(k % n) = (k % 2) ? kNaN : kInf;
      r_bad = r, r_bad(k % m) = (k % 3) ? kNaN : -kInf;
      auto bad = [&](const In& got, tmrac::StepStatus expected) {
        f.u_changed += !tt::bitwise_equal(got, u_good);
        f.bad_status += ctrl.status() != expected;
      };
      bad(ctrl.step(x_bad, r), tmrac::StepStatus::invalid_input);
      bad(ctrl.step(plant.state(), r_bad), tmrac::StepStatus::invalid_input);
      bad(ctrl.step(x_long, r), tmrac::StepStatus::invalid_input);
      bad(ctrl.step(x_short, r), tmrac::StepStatus::invalid_input);
      bad(ctrl.step(plant.state(), r_long), tmrac::StepStatus::invalid_input);
      if (k % 70 == 0) {
        const In& got = ctrl.step(x_huge, r);
        f.u_changed += !tt::bitwise_equal(got, u_good);
        invalid_output_wrong += ctrl.status() != tmrac::StepStatus::invalid_output;
        if (p.tube && p.parametrization == 1 && m > 1) {
          max_candidates = std::max(max_candidates, ctrl.qp_candidates());
        }
      }
      f.states_changed += !unchanged();
    }
    plant.advance(u, d);
  }
  nm::end();
  INFO("n = " << n << ", m = " << m << std::string(N == Eigen::Dynamic ? " dynamic" : " fixed")
              << ", option: " << std::string(option.name)
              << std::string(weighted ? ", R weighted" : ""));
  check_faults(f, sum);
  CHECK(invalid_output_wrong == 0);
  if (p.tube && m > 1) CHECK(max_candidates >= 1);
  sink += sum + max_candidates;
}

//! BoxQP alone on pregenerated problems: strictly convex H = GᵀG with G = I + a random
//! matrix (entries up to ±3 in two of three problems: coupled enough that some need the
//! enumeration of every active set), singular H (two equal columns of G), infinite bounds,
//! coinciding bounds, and a non-finite f. Returns the largest candidate count seen.
template <int M>
int box_qp_alone(Eigen::Index m, int problems) {
  using Matrix = Eigen::Matrix<double, M, M>;
  using Vector = Eigen::Matrix<double, M, 1>;
  std::mt19937_64 rng(11 + static_cast<unsigned>(m));
  std::vector<Matrix> H;
  std::vector<Vector> f, lo, hi;
  for (int t = 0; t < problems; ++t) {
    Eigen::MatrixXd G = tt::random_matrix(rng, m, m) * ((t % 3 != 2) ? 3.0 : 0.5);
    G.diagonal().array() += 1.0;
    if (t % 5 == 1 && m > 1) G.col(0) = G.col(1);  // singular H
    H.push_back(G.transpose() * G);
    f.push_back(G.transpose() * (5.0 * tt::random_matrix(rng, m, 1)));
    Vector l = Vector::Constant(m, -0.5), u = Vector::Constant(m, 0.5);
    if (t % 7 == 2) l(0) = -kInf;
    if (t % 7 == 3) u(m - 1) = kInf;
    if (t % 11 == 4) l(m / 2) = u(m / 2) = 0.25;
    if (t % 13 == 5) f.back()(0) = kNaN;
    lo.push_back(l), hi.push_back(u);
  }
  tmrac::BoxQP<M> qp(m);
  Vector z = Vector::Zero(m);
  int most = 0, outside = 0;
  nm::begin();
  for (int t = 0; t < problems; ++t) {
    const std::size_t i = static_cast<std::size_t>(t);
    qp.solve(H[i], f[i], lo[i], hi[i], z);
    most = std::max(most, qp.candidates());
    if (std::isfinite(f[i].sum())) {
      outside += ((z - lo[i]).minCoeff() < 0.0) + ((hi[i] - z).minCoeff() < 0.0);
    }
    if constexpr (M == Eigen::Dynamic) {  // the same through Maps (as the binding passes them)
      qp.solve(Eigen::Map<const Eigen::MatrixXd>(H[i].data(), m, m),
               Eigen::Map<const VectorXd>(f[i].data(), m), lo[i], hi[i], z);
    }
  }
  nm::end();
  INFO("BoxQP<" << (M == Eigen::Dynamic ? std::string("Dynamic") : std::to_string(M))
                << ">, m = " << m);
  CHECK_NO_ALLOCATION();
  CHECK(outside == 0);
  sink += z.sum();
  return most;
}

}  // namespace

TEST_CASE("no-malloc: the detector itself catches an allocation") {
  // Without this, a silently disabled guard would make every check pass.
  nm::begin();
  {
    VectorXd v(64);
    v.setOnes();
    sink += v.sum();
    int* p = new int(3);
    sink += *p;
    delete p;
  }
  nm::end();
  CHECK(nm::eigen_failures >= 1);
  CHECK(nm::last_failure.find("heap allocation is forbidden") != std::string::npos);
  CHECK(nm::new_calls >= 1);
}

TEST_CASE("no-malloc: step, advance, reset, set_band") {
  const tt::Case c1 = tt::example1(), c3 = tt::three_state();
  for (bool tube : {true, false}) {
    INFO("tube = " << tube);
    exercise<Eigen::Dynamic>(c1, tube);
    exercise<Eigen::Dynamic>(c3, tube);
    exercise<1>(c1, tube);
    exercise<3>(c3, tube);
  }
}

TEST_CASE("no-malloc: a bad sample or output changes nothing and returns the last good u") {
  bad_samples<Eigen::Dynamic>(tt::example1());
  bad_samples<Eigen::Dynamic>(tt::three_state());
  bad_samples<1>(tt::example1());
  bad_samples<3>(tt::three_state());
}

TEST_CASE("no-malloc: state feedback in every configuration, fixed and dynamic size") {
  const tt::Case c1 = tt::example1(), c3 = tt::three_state();
  for (const Option& option : kOptions) {
    INFO("option: " << std::string(option.name));
    state_feedback_option<1>(c1, option);
    state_feedback_option<Eigen::Dynamic>(c1, option);
    state_feedback_option<3>(c3, option);
    state_feedback_option<Eigen::Dynamic>(c3, option);
  }
}

TEST_CASE("no-malloc: output feedback in every configuration, fixed and dynamic size") {
  for (const Option& option : kOptions) {
    INFO("option: " << std::string(option.name));
    output_feedback_option<2, 1>(option);
    output_feedback_option<Eigen::Dynamic, Eigen::Dynamic>(option);
  }
}

TEST_CASE("no-malloc: MIMO step, reset, set_band and bad samples in every configuration") {
  const MimoCase c42 = mimo_case(4, 2), c43 = mimo_case(4, 3), c84 = mimo_case(8, 4),
                 c88 = mimo_case(8, 8);
  constexpr int D = Eigen::Dynamic;
  for (const MimoOption& option : kMimoOptions) {
    for (bool weighted : {false, true}) {
      mimo_option<4, 2>(c42, option, weighted);
      mimo_option<8, 4>(c84, option, weighted);
      mimo_option<D, D>(c42, option, weighted);
      mimo_option<D, D>(c43, option, weighted);
      mimo_option<D, D>(c84, option, weighted);
      mimo_option<D, D>(c88, option, weighted);  // m = 8: the largest QP
    }
  }
  mimo_option<8, 8>(c88, kMimoOptions[0], true);
  mimo_option<4, D>(c42, kMimoOptions[0], false);
  mimo_option<D, 2>(c42, kMimoOptions[0], false);
}

TEST_CASE("no-malloc: BoxQP<M> and BoxQP<Dynamic>::solve, the full enumeration included") {
  constexpr int D = Eigen::Dynamic;
  for (Eigen::Index m = 1; m <= tmrac::box_qp_max_size; ++m) {
    const int most = box_qp_alone<D>(m, m == 8 ? 600 : 1500);
    // past the first candidate and the m + 1 updates: the enumeration of every active set
    if (m >= 3) CHECK(most > m + 2);
  }
  for (int most : {box_qp_alone<1>(1, 1500), box_qp_alone<2>(2, 1500), box_qp_alone<3>(3, 1500),
                   box_qp_alone<4>(4, 1500), box_qp_alone<8>(8, 600)}) {
    sink += most;
  }
  CHECK(box_qp_alone<8>(8, 600) > 8 + 2);
}
