// The default configuration (diagonal gains, no robust modification, tube in
// parametrization 1, no actuator limit) runs compute_as<true>/advance_as<true>,
// which skip the tests for every other option. They must compute what the
// general path computes, bit for bit, and must be chosen only for that
// configuration. (Bit for bit as built here, without floating-point contraction:
// with -mfma the compiler may fuse the two instantiations' products differently,
// and they then agree to rounding only.)
#include <doctest/doctest.h>

#include <limits>
#include <random>

#include "test_support.hpp"

namespace {

tmrac::AdaptationParameters plain_parameters(Eigen::Index m, int sign) {
  tmrac::AdaptationParameters p;
  p.dt = 1e-2;
  p.gamma_i = Eigen::VectorXd::LinSpaced(m, 1.0, 9.0).asDiagonal();
  p.gamma_p = Eigen::VectorXd::LinSpaced(m, 0.0, 0.8).asDiagonal();
  p.band = {-0.7, 1.3};
  p.gamma_c = 40.0;  // large: the projection of theta_c is active in the run
  p.eps = 0.5;
  p.sign = sign;
  p.theta0 = Eigen::VectorXd::LinSpaced(m, -1.0, 1.0);
  return p;
}

template <int M>
void compare_paths(Eigen::Index m, int sign) {
  const tmrac::AdaptationParameters p = plain_parameters(m, sign);
  tmrac::TubeAdaptation<M> plain(m, p), general(plain);
  REQUIRE(plain.plain());
  std::mt19937_64 rng(99 + static_cast<unsigned>(m));
  std::uniform_real_distribution<double> uni(-3.0, 3.0);
  Eigen::Matrix<double, M, 1> omega(m);
  int projected = 0;
  for (int k = 0; k < 2000; ++k) {
    for (Eigen::Index i = 0; i < m; ++i) omega(i) = uni(rng);
    const double S = uni(rng);
    const double u1 = plain.template compute_as<true>(omega, S);
    const double u2 = general.template compute_as<false>(omega, S);
    REQUIRE(tt::bitwise_equal(u1, u2));
    REQUIRE(tt::bitwise_equal(plain.v(), general.v()));
    REQUIRE(tt::bitwise_equal(plain.uc(), general.uc()));
    REQUIRE(tt::bitwise_equal(plain.ua(), general.ua()));
    REQUIRE(tt::bitwise_equal(plain.u_command(), general.u_command()));
    REQUIRE(tt::bitwise_equal(plain.theta_c(), general.theta_c()));
    REQUIRE(tt::bitwise_equal(plain.S(), general.S()));
    REQUIRE(tt::bitwise_equal(plain.hedge(), general.hedge()));
    REQUIRE(tt::bitwise_equal(plain.eta(), general.eta()));
    REQUIRE(tt::bitwise_equal(plain.theta(), general.theta()));
    REQUIRE(tt::bitwise_equal(plain.reference_input(0.25), general.reference_input(0.25)));
    plain.template advance_as<true>();
    general.template advance_as<false>();
    REQUIRE(tt::bitwise_equal(plain.law().theta_i(), general.law().theta_i()));
    REQUIRE(tt::bitwise_equal(plain.correction().value(), general.correction().value()));
    if (plain.correction().value() == plain.correction().edge()) ++projected;
  }
  CHECK(projected > 0);  // the run reached the projection's edge
}

template <int N>
void compare_controllers(const tt::Case& plain_case) {
  tt::Case general_case = plain_case;
  general_case.p.u_max = 1e300;  // never reached, but not the plain configuration
  general_case.p.hedge = false;
  const tmrac::ReferenceModel ref(plain_case.A_r, plain_case.b_r);
  tmrac::StateFeedbackTMRAC<N> plain(ref, plain_case.p), general(ref, general_case.p);
  tmrac::LinearPlant<N> p1(plain_case.A, plain_case.b, plain_case.p.dt), p2(p1);
  for (int k = 0; k < 5000; ++k) {
    const double r = tt::reference(k * plain_case.p.dt, 1.5);
    const double u1 = plain.step(p1.state(), r), u2 = general.step(p2.state(), r);
    REQUIRE(plain.status() == tmrac::StepStatus::ok);
    REQUIRE(tt::bitwise_equal(u1, u2));
    REQUIRE(tt::bitwise_equal(plain.xr(), general.xr()));
    REQUIRE(tt::bitwise_equal(plain.e(), general.e()));
    REQUIRE(tt::bitwise_equal(plain.omega(), general.omega()));
    REQUIRE(tt::bitwise_equal(plain.theta(), general.theta()));
    REQUIRE(tt::bitwise_equal(plain.uc(), general.uc()));
    REQUIRE(tt::bitwise_equal(plain.xr_state(), general.xr_state()));
    p1.advance(u1);
    p2.advance(u2);
  }
}

template <int N, int NR>
void compare_output_feedback() {
  const tt::OutputFeedbackCase c = tt::output_feedback2();
  const auto& ref = c.reference;
  const auto& pl = c.plant;
  const double h = c.p.dt;
  const tmrac::OutputFeedbackParameters& p = c.p;
  tmrac::OutputFeedbackParameters q = p;
  q.u_max = 1e300;
  q.hedge = false;
  const tmrac::ReferenceModel model(ref.A, ref.b, ref.c);
  tmrac::OutputFeedbackTMRAC<N, NR> plain(model, 2, p), general(model, 2, q);
  tmrac::LinearPlant<> p1(pl.A, pl.b, h, Eigen::VectorXd(), pl.c), p2(p1);
  for (int k = 0; k < 5000; ++k) {
    const double r = tt::reference(k * h, 1.0);
    const double u1 = plain.step(p1.output(), r), u2 = general.step(p2.output(), r);
    REQUIRE(plain.status() == tmrac::StepStatus::ok);
    REQUIRE(tt::bitwise_equal(u1, u2));
    REQUIRE(tt::bitwise_equal(plain.omega(), general.omega()));
    REQUIRE(tt::bitwise_equal(plain.theta_i_state(), general.theta_i_state()));
    REQUIRE(tt::bitwise_equal(plain.theta_c_state(), general.theta_c_state()));
    p1.advance(u1);
    p2.advance(u2);
  }
}

}  // namespace

TEST_CASE("plain path: chosen only for the default configuration") {
  const tmrac::AdaptationParameters base = plain_parameters(3, 1);
  CHECK(tmrac::TubeAdaptation<3>(3, base).plain());
  auto off = [&](auto change) {
    tmrac::AdaptationParameters p = base;
    change(p);
    return !tmrac::TubeAdaptation<3>(3, p).plain();
  };
  using P = tmrac::AdaptationParameters;
  CHECK(off([](P& p) { p.tube = false; }));
  CHECK(off([](P& p) { p.parametrization = 2; }));
  CHECK(off([](P& p) { p.u_max = 10.0; }));
  CHECK(off([](P& p) { p.u_max = 10.0, p.hedge = false; }));
  CHECK(off([](P& p) { p.robust.dead_zone = 0.1; }));
  CHECK(off([](P& p) { p.robust.sigma = 0.1; }));
  CHECK(off([](P& p) { p.robust.nu = 0.1; }));
  CHECK(off([](P& p) { p.robust.sigma0 = 0.1, p.robust.M0 = 10.0; }));
  CHECK(off([](P& p) { p.robust.ball_radius = 100.0; }));
  CHECK(off([](P& p) {
    p.robust.box_lower = Eigen::VectorXd::Constant(3, -100.0);
    p.robust.box_upper = Eigen::VectorXd::Constant(3, 100.0);
  }));
  CHECK(off([](P& p) { p.gamma_i(0, 1) = p.gamma_i(1, 0) = 0.1; }));
  CHECK(off([](P& p) { p.gamma_p(1, 2) = p.gamma_p(2, 1) = 0.01; }));
}

TEST_CASE("plain path: equals the general path bit for bit") {
  for (int sign : {1, -1}) {
    CAPTURE(sign);
    compare_paths<2>(2, sign);
    compare_paths<5>(5, sign);
    compare_paths<Eigen::Dynamic>(4, sign);
  }
}

TEST_CASE("plain path: state-feedback controllers equal the general path bit for bit") {
  compare_controllers<1>(tt::example1());
  compare_controllers<Eigen::Dynamic>(tt::example1());
  tt::Case c = tt::three_state();  // diagonal gains, so the default is plain
  c.p.gamma_i = 2.0 * Eigen::MatrixXd::Identity(4, 4);
  c.p.gamma_p = 0.1 * Eigen::MatrixXd::Identity(4, 4);
  compare_controllers<3>(c);
  compare_controllers<Eigen::Dynamic>(c);
}

TEST_CASE("plain path: output-feedback controllers equal the general path bit for bit") {
  compare_output_feedback<Eigen::Dynamic, Eigen::Dynamic>();
  compare_output_feedback<2, 1>();
}

TEST_CASE("plain path: signed zeros of the reference state as on the general path") {
  // r = -0 and u_c = -0 (v = +0): r + u_c is -0 and the hedge's + 0.0 makes it +0.
  tt::Case c = tt::example1();
  c.p.xr0 = Eigen::VectorXd::Constant(1, -0.0);
  tt::Case g = c;
  g.p.u_max = 1e300;
  g.p.hedge = false;
  const tmrac::ReferenceModel ref(c.A_r, c.b_r);
  tmrac::StateFeedbackTMRAC<1> plain(ref, c.p), general(ref, g.p);
  const Eigen::Matrix<double, 1, 1> x = Eigen::Matrix<double, 1, 1>::Zero();
  for (int k = 0; k < 3; ++k) {
    REQUIRE(tt::bitwise_equal(plain.step(x, -0.0), general.step(x, -0.0)));
    REQUIRE(tt::bitwise_equal(plain.xr_state(), general.xr_state()));
    REQUIRE(tt::bitwise_equal(plain.xr(), general.xr()));
    REQUIRE(tt::bitwise_equal(plain.e(), general.e()));
  }
}
