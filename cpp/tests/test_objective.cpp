// SPEC §10, the objective u_c minimises (tmrac/objective.hpp):
//  * objective_argmin against cases computed by hand: the paper's clamp (R drops out, bit for
//    bit tube_argmin), W with a value and with the nearest-zero rule, R_rate, the amplitude
//    bound (active, infeasible, with g < 0), a user minimiser called with the step's problem;
//  * the extension point in closed loop: a user minimiser (Objective::argmin /
//    MimoObjective::argmin) returning a fixed admissible u_c is what the step uses (state and
//    output feedback, parametrization 2, MIMO), and sees v, g (G), u_prev, r and the band;
//  * one returning u_c outside the band (or NaN) makes step() return the last good u with
//    StepStatus::invalid_output and no state changed; the next good step continues exactly as
//    a controller that never saw the refused one (state feedback, output feedback, MIMO).
#include <doctest/doctest.h>

#include <cmath>
#include <limits>
#include <vector>

#include "test_support.hpp"

namespace {

using Eigen::MatrixXd;
using Eigen::VectorXd;
using tmrac::ArgminProblem;
using tmrac::Band;
using tmrac::Objective;
using tmrac::objective_argmin;
using tmrac::StepStatus;
constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

//! J of SPEC §10 for one input, to check a hand-computed minimiser against its neighbours.
double J(const Objective& o, double v, double g, double u_prev, double pref, double uc) {
  const double u = v + g * uc;
  return o.R * u * u + o.R_rate * (u - u_prev) * (u - u_prev) + o.W * (uc - pref) * (uc - pref);
}

}  // namespace

TEST_CASE("objective_argmin: the paper's objective is tube_argmin bit for bit, R drops out") {
  const Band band{-1.0, 1.0};
  const double vs[] = {2.0, -2.0, 0.4, -0.37, 0.0, 1e-300, 123.456};
  const double gs[] = {0.8, 1.0, 1.7, -0.6, -1.5};
  for (double R : {1.0, 7.0, 1e-3}) {
    Objective o;
    o.R = R;
    for (double v : vs) {
      for (double g : gs) {
        const double got = objective_argmin(o, v, g, 3.0, -2.0, band);
        CHECK(tt::bitwise_equal(got, tmrac::tube_argmin(v, g, band)));
        CHECK(tt::bitwise_equal(got, std::clamp(-v * (1.0 / g), band.lower, band.upper)));
      }
    }
  }
  // by hand: v = 2, g = 0.8: -v/g = -2.5 -> -1; v = 0.4, g = 0.8: -0.5 (interior)
  CHECK(objective_argmin(Objective{}, 2.0, 0.8, 0.0, 0.0, band) == -1.0);
  CHECK(objective_argmin(Objective{}, 0.4, 0.8, 0.0, 0.0, band) == doctest::Approx(-0.5));
  // W = 0: u_pref does not matter, even outside the band
  Objective o;
  o.u_pref = 5.0;
  CHECK(tt::bitwise_equal(objective_argmin(o, 0.3, 1.2, 0.0, 0.0, band),
                          tmrac::tube_argmin(0.3, 1.2, band)));
}

TEST_CASE("objective_argmin: W, R_rate and the nearest-zero rule, computed by hand") {
  const Band band{-1.0, 1.0};
  SUBCASE("W with a value: v = 1, g = 2, W = 3, u_pref = 0.5 -> -(2 - 1.5)/(4 + 3) = -1/14") {
    Objective o;
    o.W = 3.0, o.u_pref = 0.5;
    const double z = objective_argmin(o, 1.0, 2.0, 0.0, 0.0, band);
    CHECK(z == doctest::Approx(-1.0 / 14.0).epsilon(1e-14));
    for (double dz : {1e-4, -1e-4})
      CHECK(J(o, 1.0, 2.0, 0.0, 0.5, z) < J(o, 1.0, 2.0, 0.0, 0.5, z + dz));
  }
  SUBCASE("R_rate: R = 1, R_rate = 2, v = 1, g = 1, u_prev = 3 -> -(1 - 4)/3 = 1, u = 2") {
    Objective o;
    o.R_rate = 2.0;
    CHECK(objective_argmin(o, 1.0, 1.0, 3.0, 0.0, Band{-2.0, 2.0}) == doctest::Approx(1.0));
    CHECK(objective_argmin(o, 1.0, 1.0, 3.0, 0.0, Band{-1.0, 0.5}) == 0.5);  // clamped
    CHECK(J(o, 1.0, 1.0, 3.0, 0.0, 1.0) == doctest::Approx(6.0));  // 2^2 + 2 (2 - 3)^2
    // R scales: R = 4, R_rate = 8 is the same minimiser
    Objective o4;
    o4.R = 4.0, o4.R_rate = 8.0;
    CHECK(objective_argmin(o4, 1.0, 1.0, 3.0, 0.0, Band{-2.0, 2.0}) == doctest::Approx(1.0));
  }
  SUBCASE("nearest zero: u_pref = clamp(-r, band); W = 1, v = 0, g = 1 -> u_pref / 2") {
    Objective o;
    o.W = 1.0, o.preference = Objective::Preference::nearest_zero, o.u_pref = -0.9;  // unused
    CHECK(objective_argmin(o, 0.0, 1.0, 0.0, -0.3, band) == doctest::Approx(0.15));
    CHECK(objective_argmin(o, 0.0, 1.0, 0.0, -5.0, band) == doctest::Approx(0.5));
    CHECK(objective_argmin(o, 0.0, 1.0, 0.0, 5.0, band) == doctest::Approx(-0.5));
    // band [0.1, 1], r = 0.2: pref = 0.1, the free minimiser 0.05 is clamped to 0.1
    CHECK(objective_argmin(o, 0.0, 1.0, 0.0, 0.2, Band{0.1, 1.0}) == 0.1);
  }
  SUBCASE("all three: v = -0.5, g = 1.5, u_prev = 0.2, R = 2, R_rate = 0.5, W = 4, pref -0.3") {
    Objective o;
    o.R = 2.0, o.R_rate = 0.5, o.W = 4.0, o.u_pref = -0.3;
    // num = g R v + g R_rate (v - u_prev) - W pref = -1.5 - 0.525 + 1.2 = -0.825
    // den = g^2 (R + R_rate) + W = 2.25 * 2.5 + 4 = 9.625
    const double z = objective_argmin(o, -0.5, 1.5, 0.2, 0.0, band);
    CHECK(z == doctest::Approx(0.825 / 9.625).epsilon(1e-14));
  }
}

TEST_CASE("objective_argmin: the amplitude bound |v + g u_c| <= u_bound, by hand") {
  const Band band{-1.0, 1.0};
  Objective o;
  o.u_bound = 1.5;
  // infeasible: |3 + u_c| <= 1.5 needs u_c in [-4.5, -1.5], outside the band: the paper's clamp
  CHECK(objective_argmin(o, 3.0, 1.0, 0.0, 0.0, band) == -1.0);
  // with W pulling to u_pref = 1: unconstrained 9/11, the bound's interval [-2.5, 0.5] -> 0.5
  o.W = 10.0, o.u_pref = 1.0;
  Objective free = o;
  free.u_bound = std::numeric_limits<double>::infinity();
  CHECK(objective_argmin(free, 1.0, 1.0, 0.0, 0.0, band) == doctest::Approx(9.0 / 11.0));
  const double z = objective_argmin(o, 1.0, 1.0, 0.0, 0.0, band);
  CHECK(z == doctest::Approx(0.5));
  CHECK(1.0 + z == doctest::Approx(1.5));  // |u| on the bound
  // infeasible with W: still the band point of least |u| (not the W optimum)
  CHECK(objective_argmin(o, 5.0, 1.0, 0.0, 0.0, band) == -1.0);
  // g < 0 (sign -1): v = 1, g = -0.8, bound 0.5: u_c in [0.625, 1.875] ∩ band = [0.625, 1];
  // W = 4 pulls to -1: unconstrained (-0.8 + 4)/(0.64 + 4) = -0.6897 -> 0.625, u = 0.5
  Objective n;
  n.W = 4.0, n.u_pref = -1.0, n.u_bound = 0.5;
  const double zn = objective_argmin(n, 1.0, -0.8, 0.0, 0.0, band);
  CHECK(zn == doctest::Approx(0.625));
  CHECK(1.0 - 0.8 * zn == doctest::Approx(0.5));
  // the bound not binding: the free minimiser
  o.u_bound = 100.0;
  CHECK(objective_argmin(o, 1.0, 1.0, 0.0, 0.0, band) == doctest::Approx(9.0 / 11.0));
}

namespace {

//! A user minimiser's record of what it was given, and what it returns.
struct Spy {
  double uc = 0.25;
  int calls = 0;
  ArgminProblem last{};
};

double spy_argmin(const ArgminProblem& p, void* data) {
  Spy& s = *static_cast<Spy*>(data);
  s.last = p;
  ++s.calls;
  return s.uc;
}

}  // namespace

TEST_CASE("objective_argmin: a user minimiser gets the step's problem and decides u_c") {
  Spy spy;
  Objective o;
  o.W = 3.0;  // ignored: the user minimiser replaces the built-in one
  o.argmin = spy_argmin, o.argmin_data = &spy;
  const double z = objective_argmin(o, 1.5, 0.9, -0.4, 2.5, Band{-0.7, 0.8});
  CHECK(z == 0.25);
  CHECK(spy.calls == 1);
  CHECK(spy.last.v == 1.5);
  CHECK(spy.last.g == 0.9);
  CHECK(spy.last.u_prev == -0.4);
  CHECK(spy.last.r == 2.5);
  CHECK(spy.last.band.lower == -0.7);
  CHECK(spy.last.band.upper == 0.8);
}

TEST_CASE("state feedback: a user minimiser's admissible u_c is the step's; it sees v, g, u_prev") {
  for (int parametrization : {1, 2}) {
    CAPTURE(parametrization);
    tt::Case c = tt::example1();
    c.p.parametrization = parametrization;
    Spy spy;
    c.p.objective.argmin = spy_argmin, c.p.objective.argmin_data = &spy;
    tmrac::StateFeedbackTMRAC<1> ctrl(tmrac::ReferenceModel(c.A_r, c.b_r), c.p);
    tmrac::LinearPlant<1> plant(c.A, c.b, c.p.dt);
    // the reference model of the same run, driven by r + 0.25
    tmrac::ZohSystem<1> ref(c.A_r, c.b_r, c.p.dt);
    double u_prev = 0.0;
    for (int k = 0; k < 3000; ++k) {
      const double r = 3.0 * std::sin(1e-3 * k) + 1.0;
      spy.uc = k % 2 ? 0.25 : -0.6;
      REQUIRE(tt::bitwise_equal(ctrl.xr_state()(0), ref.state()(0)));
      const double u = ctrl.step(plant.state(), r);
      REQUIRE(ctrl.status() == StepStatus::ok);
      CHECK(ctrl.uc() == spy.uc);
      CHECK(spy.last.v == ctrl.v());
      CHECK(spy.last.g == (parametrization == 1 ? 1.0 + ctrl.theta_c() : 1.0));
      CHECK(tt::bitwise_equal(spy.last.u_prev, u_prev));
      CHECK(spy.last.r == r);
      CHECK(spy.last.band.lower == -1.0);
      CHECK(spy.last.band.upper == 1.0);
      CHECK(u == doctest::Approx(ctrl.v() + spy.last.g * spy.uc).epsilon(1e-12));
      ref.advance(r + spy.uc);
      u_prev = u;
      plant.advance(u);
    }
    CHECK(spy.calls == 3000);
  }
}

namespace {

//! Every part of a saved SISO state, compared bit for bit.
bool same_state(const tmrac::ControllerState& a, const tmrac::ControllerState& b) {
  return tt::bitwise_equal(a.xr, b.xr) && tt::bitwise_equal(a.theta_i, b.theta_i) &&
         tt::bitwise_equal(a.theta_c, b.theta_c) && tt::bitwise_equal(a.x1, b.x1) &&
         tt::bitwise_equal(a.x2, b.x2) && tt::bitwise_equal(a.u, b.u) &&
         tt::bitwise_equal(a.band.lower, b.band.lower) &&
         tt::bitwise_equal(a.band.upper, b.band.upper);
}

//! The built-in minimiser, through the extension point: u_c = objective_argmin(objective).
double builtin_argmin(const ArgminProblem& p, void* data) {
  const Objective& o = *static_cast<const Objective*>(data);
  return objective_argmin(o, p.v, p.g, p.u_prev, p.r, p.band);
}

//! builtin_argmin, except at call `bad_at`, which returns `bad`.
struct Faulty {
  Objective builtin;
  int calls = 0, bad_at = -1;
  double bad = 2.0;
};

double faulty_argmin(const ArgminProblem& p, void* data) {
  Faulty& f = *static_cast<Faulty*>(data);
  const int call = f.calls++;
  if (call == f.bad_at) return f.bad;
  return objective_argmin(f.builtin, p.v, p.g, p.u_prev, p.r, p.band);
}

}  // namespace

TEST_CASE("state feedback: through the extension point the built-in minimiser is bit for bit") {
  tt::Case c = tt::example1();
  c.p.objective.W = 10.0, c.p.objective.R_rate = 3.0;
  c.p.objective.preference = Objective::Preference::nearest_zero;
  tt::Case user = c;
  Objective builtin = c.p.objective;
  user.p.objective.argmin = builtin_argmin, user.p.objective.argmin_data = &builtin;
  tmrac::StateFeedbackTMRAC<1> a(tmrac::ReferenceModel(c.A_r, c.b_r), c.p);
  tmrac::StateFeedbackTMRAC<1> b(tmrac::ReferenceModel(user.A_r, user.b_r), user.p);
  tmrac::LinearPlant<1> pa(c.A, c.b, c.p.dt), pb(c.A, c.b, c.p.dt);
  for (int k = 0; k < 5000; ++k) {
    const double ua = a.step(pa.state(), 3.0), ub = b.step(pb.state(), 3.0);
    REQUIRE(tt::bitwise_equal(ua, ub));
    pa.advance(ua), pb.advance(ub);
  }
  CHECK(same_state(a.state(), b.state()));
}

TEST_CASE("state feedback: u_c outside the band -> last good u, invalid_output, no state changed") {
  for (double bad : {2.0, -1.0000001, kNaN, std::numeric_limits<double>::infinity()}) {
    for (int parametrization : {1, 2}) {
      CAPTURE(bad);
      CAPTURE(parametrization);
      tt::Case c = tt::example1();
      c.p.parametrization = parametrization;
      Faulty f, twin_f;
      f.builtin.R_rate = 2.0, f.builtin.W = 5.0, f.builtin.u_pref = -0.5;
      twin_f.builtin = f.builtin;
      const int k_bad = 1234;
      f.bad_at = k_bad, f.bad = bad;
      tt::Case tc = c;
      c.p.objective.argmin = faulty_argmin, c.p.objective.argmin_data = &f;
      tc.p.objective.argmin = faulty_argmin, tc.p.objective.argmin_data = &twin_f;
      tmrac::StateFeedbackTMRAC<1> ctrl(tmrac::ReferenceModel(c.A_r, c.b_r), c.p);
      tmrac::StateFeedbackTMRAC<1> twin(tmrac::ReferenceModel(tc.A_r, tc.b_r), tc.p);
      tmrac::LinearPlant<1> plant(c.A, c.b, c.p.dt), twin_plant(c.A, c.b, c.p.dt);
      double last = 0.0;
      for (int k = 0; k < 3000; ++k) {
        const double r = 3.0;
        if (k == k_bad) {
          const tmrac::ControllerState before = ctrl.state();
          const Eigen::VectorXd thi = ctrl.theta_i_state();
          const double thc = ctrl.theta_c_state();
          const double u = ctrl.step(plant.state(), r);
          CHECK(ctrl.status() == StepStatus::invalid_output);
          CHECK(tt::bitwise_equal(u, last));
          CHECK(tt::bitwise_equal(ctrl.u(), last));
          CHECK(same_state(ctrl.state(), before));
          CHECK(tt::bitwise_equal(ctrl.theta_i_state(), thi));
          CHECK(tt::bitwise_equal(ctrl.theta_c_state(), thc));
          // the twin never sees this sample; both continue from the same state and u_prev
        }
        const double u = ctrl.step(plant.state(), r);
        REQUIRE(ctrl.status() == StepStatus::ok);
        const double ut = twin.step(twin_plant.state(), r);
        REQUIRE(tt::bitwise_equal(u, ut));
        last = u;
        plant.advance(u), twin_plant.advance(ut);
      }
      CHECK(same_state(ctrl.state(), twin.state()));
    }
  }
}

TEST_CASE("output feedback: the extension point, and an inadmissible u_c refused") {
  const tt::OutputFeedbackCase c = tt::output_feedback2();
  const tmrac::ReferenceModel model(c.reference.A, c.reference.b, c.reference.c);
  SUBCASE("a fixed admissible u_c is used; g = 1 + theta_c, r and u_prev as given") {
    tmrac::OutputFeedbackParameters p = c.p;
    Spy spy;
    spy.uc = -0.3;
    p.objective.argmin = spy_argmin, p.objective.argmin_data = &spy;
    tmrac::OutputFeedbackTMRAC<> ctrl(model, 2, p);
    tmrac::LinearPlant<> plant(c.plant.A, c.plant.b, p.dt, Eigen::VectorXd(), c.plant.c);
    double u_prev = 0.0;
    for (int k = 0; k < 2000; ++k) {
      const double u = ctrl.step(plant.output(), -2.0);
      REQUIRE(ctrl.status() == StepStatus::ok);
      CHECK(ctrl.uc() == -0.3);
      CHECK(spy.last.g == 1.0 + ctrl.theta_c());
      CHECK(spy.last.v == ctrl.v());
      CHECK(spy.last.r == -2.0);
      CHECK(tt::bitwise_equal(spy.last.u_prev, u_prev));
      u_prev = u;
      plant.advance(u);
    }
  }
  SUBCASE("outside the band: last good u, invalid_output, state (filters too) unchanged") {
    tmrac::OutputFeedbackParameters p = c.p, q = c.p;
    Faulty f, twin_f;
    f.builtin.W = 30.0, f.builtin.preference = Objective::Preference::nearest_zero;
    twin_f.builtin = f.builtin;
    f.bad_at = 700, f.bad = 1.5;
    p.objective.argmin = faulty_argmin, p.objective.argmin_data = &f;
    q.objective.argmin = faulty_argmin, q.objective.argmin_data = &twin_f;
    tmrac::OutputFeedbackTMRAC<> ctrl(model, 2, p), twin(model, 2, q);
    tmrac::LinearPlant<> plant(c.plant.A, c.plant.b, p.dt, Eigen::VectorXd(), c.plant.c);
    tmrac::LinearPlant<> twin_plant = plant;
    double last = 0.0;
    for (int k = 0; k < 2000; ++k) {
      if (k == 700) {
        const tmrac::ControllerState before = ctrl.state();
        const double u = ctrl.step(plant.output(), -2.0);
        CHECK(ctrl.status() == StepStatus::invalid_output);
        CHECK(tt::bitwise_equal(u, last));
        CHECK(same_state(ctrl.state(), before));
      }
      const double u = ctrl.step(plant.output(), -2.0);
      REQUIRE(ctrl.status() == StepStatus::ok);
      const double ut = twin.step(twin_plant.output(), -2.0);
      REQUIRE(tt::bitwise_equal(u, ut));
      last = u;
      plant.advance(u), twin_plant.advance(ut);
    }
    CHECK(same_state(ctrl.state(), twin.state()));
  }
}

// ---- MIMO -----------------------------------------------------------------------------------

namespace {

using tt::Example3;
using tt::example3;

Eigen::Vector2d example3_r(int k) {
  return k < 1500 ? Eigen::Vector2d(1.0, -1.0) : Eigen::Vector2d(-1.0, 0.5);
}

struct MimoSpy {
  Eigen::Vector2d uc{0.2, -0.35};
  int calls = 0, bad_at = -1;
  double bad = 0.7;  // written to entry 1 at call bad_at
  Eigen::Index m = 0;
  Eigen::Vector2d v, u_prev, r, lower, upper;
  Eigen::Matrix2d G;
};

void mimo_spy(const tmrac::MimoArgminProblem& p, double* uc, void* data) {
  MimoSpy& s = *static_cast<MimoSpy*>(data);
  s.m = p.m;
  for (int i = 0; i < 2; ++i) {
    s.v(i) = p.v[i], s.u_prev(i) = p.u_prev[i], s.r(i) = p.r[i];
    s.lower(i) = p.lower[i], s.upper(i) = p.upper[i];
  }
  s.G = Eigen::Map<const Eigen::Matrix2d>(p.G);  // column-major
  uc[0] = s.uc(0), uc[1] = s.uc(1);
  if (s.calls++ == s.bad_at) uc[1] = s.bad;
}

bool same_mimo_state(const tmrac::MimoState& a, const tmrac::MimoState& b) {
  return tt::bitwise_equal(a.xr, b.xr) && tt::bitwise_equal(a.theta_i, b.theta_i) &&
         tt::bitwise_equal(a.theta_c, b.theta_c) && tt::bitwise_equal(a.u, b.u) &&
         tt::bitwise_equal(a.lower, b.lower) && tt::bitwise_equal(a.upper, b.upper);
}

}  // namespace

TEST_CASE("mimo: a user minimiser's admissible u_c is the step's; it sees v, G, u_prev, r, box") {
  for (int parametrization : {1, 2}) {
    CAPTURE(parametrization);
    Example3 c = example3();
    c.p.parametrization = parametrization;
    MimoSpy spy;
    c.p.objective.argmin = mimo_spy, c.p.objective.argmin_data = &spy;
    tmrac::MimoStateFeedbackTMRAC<4, 2> ctrl(c.A_r, c.B_r, c.p);
    tmrac::MimoLinearPlant<4, 2> plant(c.A, c.B_true, c.p.dt);
    Eigen::Vector2d u_prev = Eigen::Vector2d::Zero();
    for (int k = 0; k < 3000; ++k) {
      spy.uc = k % 3 ? Eigen::Vector2d(0.2, -0.35) : Eigen::Vector2d(-0.5, 0.5);
      const Eigen::Vector2d u = ctrl.step(plant.state(), example3_r(k));
      REQUIRE(ctrl.status() == StepStatus::ok);
      CHECK(spy.m == 2);
      CHECK(tt::bitwise_equal(ctrl.uc(), spy.uc));
      CHECK(tt::bitwise_equal(spy.v, ctrl.v()));
      const Eigen::Matrix2d G = parametrization == 1 ? Eigen::Matrix2d(Eigen::Matrix2d::Identity() +
                                                                       ctrl.theta_c().transpose())
                                                     : Eigen::Matrix2d::Identity();
      CHECK(tt::bitwise_equal(spy.G, G));
      CHECK(tt::bitwise_equal(spy.u_prev, u_prev));
      CHECK(tt::bitwise_equal(spy.r, example3_r(k)));
      CHECK(tt::bitwise_equal(spy.lower, c.p.lower));
      CHECK(tt::bitwise_equal(spy.upper, c.p.upper));
      CHECK((u - (ctrl.v() + G * spy.uc)).cwiseAbs().maxCoeff() <= 1e-12 * (1.0 + u.norm()));
      u_prev = u;
      plant.advance(u);
    }
  }
}

TEST_CASE("mimo: u_c outside the box -> last good u, invalid_output, no state changed") {
  for (double bad : {0.7, -0.5000001, kNaN}) {
    CAPTURE(bad);
    Example3 c = example3();
    Example3 t = c;
    MimoSpy spy, twin_spy;
    spy.bad_at = 900, spy.bad = bad;
    c.p.objective.argmin = mimo_spy, c.p.objective.argmin_data = &spy;
    t.p.objective.argmin = mimo_spy, t.p.objective.argmin_data = &twin_spy;
    tmrac::MimoStateFeedbackTMRAC<> ctrl(c.A_r, c.B_r, c.p), twin(t.A_r, t.B_r, t.p);
    tmrac::MimoLinearPlant<> plant(c.A, c.B_true, c.p.dt), twin_plant(c.A, c.B_true, c.p.dt);
    Eigen::VectorXd last = Eigen::VectorXd::Zero(2);
    for (int k = 0; k < 2000; ++k) {
      if (k == 900) {
        const tmrac::MimoState before = ctrl.state();
        const Eigen::VectorXd u = ctrl.step(plant.state(), example3_r(k));
        CHECK(ctrl.status() == StepStatus::invalid_output);
        CHECK(tt::bitwise_equal(u, last));
        CHECK(same_mimo_state(ctrl.state(), before));
      }
      const Eigen::VectorXd u = ctrl.step(plant.state(), example3_r(k));
      REQUIRE(ctrl.status() == StepStatus::ok);
      const Eigen::VectorXd ut = twin.step(twin_plant.state(), example3_r(k));
      REQUIRE(tt::bitwise_equal(u, ut));
      last = u;
      plant.advance(u), twin_plant.advance(ut);
    }
    CHECK(same_mimo_state(ctrl.state(), twin.state()));
  }
}

TEST_CASE("mimo with one input: a user minimiser replaces the scalar form too") {
  tt::Case c = tt::example1();
  tmrac::MimoParameters q;
  q.dt = c.p.dt, q.gamma_i = c.p.gamma_i, q.gamma_p = c.p.gamma_p, q.Q = c.p.Q;
  q.lower = VectorXd::Constant(1, -1.0), q.upper = VectorXd::Constant(1, 1.0);
  q.B = MatrixXd(c.b_r);
  q.objective.W = MatrixXd::Constant(1, 1, 10.0);  // ignored
  struct One {
    static void argmin(const tmrac::MimoArgminProblem& p, double* uc, void* data) {
      *static_cast<int*>(data) += 1;
      uc[0] = p.m == 1 ? 0.125 : kNaN;
    }
  };
  int calls = 0;
  q.objective.argmin = One::argmin, q.objective.argmin_data = &calls;
  tmrac::MimoStateFeedbackTMRAC<> ctrl(c.A_r, MatrixXd(c.b_r), q);
  tmrac::LinearPlant<> plant(c.A, c.b, c.p.dt);
  for (int k = 0; k < 500; ++k) {
    const Eigen::VectorXd u = ctrl.step(plant.state(), VectorXd::Constant(1, 3.0));
    REQUIRE(ctrl.status() == StepStatus::ok);
    CHECK(ctrl.uc()(0) == 0.125);
    plant.advance(u(0));
  }
  CHECK(calls == 500);
}
