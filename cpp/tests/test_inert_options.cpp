// Options that are set but never act must not change a result, bit for bit:
// an actuator limit that is never reached (u_max = 1e300, no hedge) against
// none (u_max = inf). And the diagonal-gain shortcut of the adaptive law
// against a dense computation of the same law written out here.
#include <doctest/doctest.h>

#include <limits>
#include <random>

#include "test_support.hpp"

namespace {

template <int N>
void compare_inert_limit(const tt::Case& base) {
  tt::Case limited = base;
  limited.p.u_max = 1e300;  // never reached
  limited.p.hedge = false;
  const tmrac::ReferenceModel ref(base.A_r, base.b_r);
  tmrac::StateFeedbackTMRAC<N> free(ref, base.p), general(ref, limited.p);
  tmrac::LinearPlant<N> p1(base.A, base.b, base.p.dt), p2(p1);
  for (int k = 0; k < 5000; ++k) {
    const double r = tt::reference(k * base.p.dt, 1.5);
    const double u1 = free.step(p1.state(), r), u2 = general.step(p2.state(), r);
    REQUIRE(free.status() == tmrac::StepStatus::ok);
    REQUIRE(tt::bitwise_equal(u1, u2));
    REQUIRE(tt::bitwise_equal(free.xr(), general.xr()));
    REQUIRE(tt::bitwise_equal(free.e(), general.e()));
    REQUIRE(tt::bitwise_equal(free.omega(), general.omega()));
    REQUIRE(tt::bitwise_equal(free.theta(), general.theta()));
    REQUIRE(tt::bitwise_equal(free.uc(), general.uc()));
    REQUIRE(tt::bitwise_equal(free.xr_state(), general.xr_state()));
    p1.advance(u1);
    p2.advance(u2);
  }
}

template <int N, int NR>
void compare_inert_limit_output_feedback() {
  const tt::OutputFeedbackCase c = tt::output_feedback2();
  const auto& ref = c.reference;
  const auto& pl = c.plant;
  const double h = c.p.dt;
  tmrac::OutputFeedbackParameters q = c.p;
  q.u_max = 1e300;
  q.hedge = false;
  const tmrac::ReferenceModel model(ref.A, ref.b, ref.c);
  tmrac::OutputFeedbackTMRAC<N, NR> free(model, 2, c.p), general(model, 2, q);
  tmrac::LinearPlant<> p1(pl.A, pl.b, h, Eigen::VectorXd(), pl.c), p2(p1);
  for (int k = 0; k < 5000; ++k) {
    const double r = tt::reference(k * h, 1.0);
    const double u1 = free.step(p1.output(), r), u2 = general.step(p2.output(), r);
    REQUIRE(free.status() == tmrac::StepStatus::ok);
    REQUIRE(tt::bitwise_equal(u1, u2));
    REQUIRE(tt::bitwise_equal(free.omega(), general.omega()));
    REQUIRE(tt::bitwise_equal(free.theta_i_state(), general.theta_i_state()));
    REQUIRE(tt::bitwise_equal(free.theta_c_state(), general.theta_c_state()));
    p1.advance(u1);
    p2.advance(u2);
  }
}

}  // namespace

TEST_CASE("an actuator limit never reached changes nothing (state feedback)") {
  compare_inert_limit<1>(tt::example1());
  compare_inert_limit<Eigen::Dynamic>(tt::example1());
  tt::Case c = tt::three_state();  // made diagonal: the adaptive law's shortcut
  c.p.gamma_i = 2.0 * Eigen::MatrixXd::Identity(4, 4);
  c.p.gamma_p = 0.1 * Eigen::MatrixXd::Identity(4, 4);
  compare_inert_limit<3>(c);
  compare_inert_limit<Eigen::Dynamic>(c);
  compare_inert_limit<3>(tt::three_state());  // full gains
}

TEST_CASE("an actuator limit never reached changes nothing (output feedback)") {
  compare_inert_limit_output_feedback<Eigen::Dynamic, Eigen::Dynamic>();
  compare_inert_limit_output_feedback<2, 1>();
}

TEST_CASE("diagonal gains: the adaptive law's shortcut equals the dense law") {
  const Eigen::Index m = 4;
  const Eigen::VectorXd gi = Eigen::VectorXd::LinSpaced(m, 1.0, 9.0);
  const Eigen::VectorXd gp = Eigen::VectorXd::LinSpaced(m, 0.0, 0.8);
  const double h = 1e-2;
  for (int s : {1, -1}) {
    CAPTURE(s);
    tmrac::PIAdaptiveLaw<> law(m, gi.asDiagonal(), gp.asDiagonal(),
                               Eigen::VectorXd::LinSpaced(m, -1.0, 1.0), h, s);
    Eigen::VectorXd theta_i = law.theta_i();
    const Eigen::MatrixXd Gi = gi.asDiagonal(), Gp = gp.asDiagonal();
    std::mt19937_64 rng(7);
    std::uniform_real_distribution<double> uni(-3.0, 3.0);
    Eigen::VectorXd omega(m), theta(m);
    for (int k = 0; k < 500; ++k) {
      for (Eigen::Index i = 0; i < m; ++i) omega(i) = uni(rng);
      const double S = uni(rng);
      const Eigen::VectorXd eta = S * omega;
      law.gains(eta, theta);
      const Eigen::VectorXd theta_ref = theta_i - s * (Gp * eta);
      REQUIRE((theta - theta_ref).lpNorm<Eigen::Infinity>() <= 1e-12);
      const double v = law.response(omega, S);
      REQUIRE(std::abs(v - theta_ref.dot(omega)) <= 1e-11);
      law.advance(eta);
      theta_i -= h * s * (Gi * eta);
      REQUIRE((law.theta_i() - theta_i).lpNorm<Eigen::Infinity>() <= 1e-12);
    }
  }
}

TEST_CASE("signed zeros of the reference state: an inert limit keeps them") {
  // r = -0 and u_c = -0 (v = +0): r + u_c is -0 and the hedge's + 0.0 makes it +0,
  // with or without a limit.
  tt::Case c = tt::example1();
  c.p.xr0 = Eigen::VectorXd::Constant(1, -0.0);
  tt::Case g = c;
  g.p.u_max = 1e300;
  g.p.hedge = false;
  const tmrac::ReferenceModel ref(c.A_r, c.b_r);
  tmrac::StateFeedbackTMRAC<1> free(ref, c.p), general(ref, g.p);
  const Eigen::Matrix<double, 1, 1> x = Eigen::Matrix<double, 1, 1>::Zero();
  for (int k = 0; k < 3; ++k) {
    REQUIRE(tt::bitwise_equal(free.step(x, -0.0), general.step(x, -0.0)));
    REQUIRE(tt::bitwise_equal(free.xr_state(), general.xr_state()));
    REQUIRE(tt::bitwise_equal(free.xr(), general.xr()));
    REQUIRE(tt::bitwise_equal(free.e(), general.e()));
    CHECK(!std::signbit(free.xr_state()(0)));  // +0, as the note above says
  }
}
