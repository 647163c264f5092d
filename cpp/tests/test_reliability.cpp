// Issue #18 items 6-8 in the C++ core: set_state inside the projection set,
// zoh beyond its accuracy, and a hedged loop on a plant past its reach.
#include <doctest/doctest.h>

#include <cmath>
#include <functional>
#include <limits>
#include <random>
#include <string>

#include "test_support.hpp"

using Eigen::MatrixXd;
using Eigen::VectorXd;

namespace {

//! Steps Example 1 (u_max = 2, r = 3: the plant cannot be held) for `steps`;
//! returns the first step reporting control_lost (-1: none) and max |x_r|.
template <int N>
std::pair<long, double> runaway(bool hedge, long steps, double& x_end) {
  tt::Case c = tt::example1();
  c.p.u_max = 2.0;
  c.p.hedge = hedge;
  tmrac::StateFeedbackTMRAC<N> ctrl(tmrac::ReferenceModel(c.A_r, c.b_r), c.p);
  tmrac::ZohSystem<N> plant(c.A, c.b, c.p.dt);
  long lost = -1;
  double peak = 0.0;
  for (long k = 0; k < steps; ++k) {
    const double u = ctrl.step(plant.state(), 3.0);
    REQUIRE(ctrl.status() != tmrac::StepStatus::invalid_input);
    REQUIRE(ctrl.status() != tmrac::StepStatus::invalid_output);
    REQUIRE(std::abs(u) <= 2.0);
    if (lost < 0 && ctrl.status() == tmrac::StepStatus::control_lost) lost = k;
    peak = std::max(peak, std::abs(ctrl.xr_state()(0)));
    plant.advance(u);
  }
  x_end = plant.state()(0);
  return {lost, peak};
}

}  // namespace

TEST_CASE("set_state refuses theta_I outside the projection set, changing nothing") {
  tt::Case c = tt::example1();
  SUBCASE("ball") { c.p.robust.ball_radius = 1.0; }
  SUBCASE("box") {
    c.p.robust.box_lower = VectorXd::Constant(2, -1.0);
    c.p.robust.box_upper = VectorXd::Constant(2, 1.0);
  }
  tmrac::StateFeedbackTMRAC<> ctrl(tmrac::ReferenceModel(c.A_r, c.b_r), c.p);
  ctrl.step(VectorXd::Constant(1, 0.2), 1.0);
  const tmrac::ControllerState before = ctrl.state();
  tmrac::ControllerState bad = before;
  bad.theta_i = VectorXd::Constant(2, 3.0);
  CHECK(tt::thrown_parameter([&] { ctrl.set_state(bad); }) == "state.theta_i");
  CHECK(ctrl.state().theta_i == before.theta_i);
  CHECK(ctrl.state().xr == before.xr);
  ctrl.set_state(before);  // inside: accepted
}

TEST_CASE("zoh refuses what it cannot compute to its accuracy") {
  MatrixXd Phi;
  VectorXd Gamma;
  const MatrixXd A = MatrixXd::Constant(1, 1, -1.0);
  const VectorXd b = VectorXd::Ones(1);
  const double nan = std::numeric_limits<double>::quiet_NaN();
  CHECK(tt::thrown_parameter(
            [&] { tmrac::zoh(MatrixXd::Constant(1, 1, nan), b, 1e-3, Phi, Gamma); }) == "A");
  CHECK(tt::thrown_parameter(
            [&] { tmrac::zoh(A, VectorXd::Constant(1, nan), 1e-3, Phi, Gamma); }) == "b");
  CHECK(tt::thrown_parameter([&] { tmrac::zoh(A, b, 0.0, Phi, Gamma); }) == "dt");
  CHECK(tt::thrown_parameter(
            [&] { tmrac::zoh(A, b, 2.0 * tmrac::zoh_max_norm_step, Phi, Gamma); }) == "dt");
  CHECK(tt::thrown_parameter([&] { tmrac::zoh(A, b, 1e300, Phi, Gamma); }) == "dt");
  CHECK(tt::thrown_parameter([&] { tmrac::zoh(-A, b, 1000.0, Phi, Gamma); }) ==
        "A");  // e^1000 overflows
  tmrac::zoh(A, b, tmrac::zoh_max_norm_step, Phi, Gamma);  // at the bound: accurate
  CHECK(std::abs(Gamma(0) - 1.0) < 1e-10);
}

TEST_CASE("huge SPD gains: a clear error, not a NaN eigenvalue") {
  tt::Case c = tt::example1();
  c.p.gamma_i = 1e308 * MatrixXd::Identity(2, 2);
  CHECK(tt::thrown_parameter([&] {
          tmrac::StateFeedbackTMRAC<>(tmrac::ReferenceModel(c.A_r, c.b_r), c.p);
        }) == "gamma_i");
}

TEST_CASE_TEMPLATE("hedging on a plant past its reach: control_lost, x_r bounded", T,
                   std::integral_constant<int, 1>, std::integral_constant<int, Eigen::Dynamic>) {
  double x_end = 0.0;
  const auto [lost, peak] = runaway<T::value>(true, 10000, x_end);
  CHECK(lost > 4000);  // the command exceeds 51 u_max at 5.57 s (x = 38)
  CHECK(lost < 5900);  // before the unbounded hedge blew up (x_r = 1e190 at 6 s)
  CHECK(x_end > 1e3);  // the plant is lost
  // |x_r| <= |b_r / a_r| (|r| + |u_c| + 50 u_max / eps) = 0.4 (3 + 1 + 200) = 81.6
  CHECK(peak < 0.4 * 204.0);
}

TEST_CASE("without a hedge a runaway is wind-up, not reported (as before)") {
  double x_end = 0.0;
  CHECK(runaway<Eigen::Dynamic>(false, 8000, x_end).first == -1);
  CHECK(x_end > 100.0);
}

TEST_CASE("a loop that holds its plant never reports control_lost") {
  double x_end = 0.0;
  tt::Case c = tt::example1();
  c.p.u_max = 3.5;
  tmrac::StateFeedbackTMRAC<> ctrl(tmrac::ReferenceModel(c.A_r, c.b_r), c.p);
  tmrac::ZohSystem<> plant(c.A, c.b, c.p.dt);
  for (int k = 0; k < 10000; ++k) {
    const double u = ctrl.step(plant.state(), 0.3 + 1.85 * std::sin(16.1 * k * c.p.dt));
    REQUIRE(ctrl.status() == tmrac::StepStatus::ok);
    plant.advance(u);
  }
  x_end = plant.state()(0);
  CHECK(std::abs(x_end) < 5.0);
}

namespace {

//! detail::all_finite against Eigen's allFinite on vectors of size n whose entries are drawn
//! from ordinary, signed-zero, subnormal, huge and non-finite values.
template <int N>
void check_all_finite(Eigen::Index n, std::mt19937& gen) {
  constexpr double inf = std::numeric_limits<double>::infinity();
  const double values[] = {1.5,      -2.0,
                           0.0,      -0.0,
                           4.9e-324, std::numeric_limits<double>::max(),
                           -1e308,   inf,
                           -inf,     std::numeric_limits<double>::quiet_NaN()};
  std::uniform_int_distribution<int> pick(0, 9), ordinary(0, 6);
  Eigen::Matrix<double, N, 1> v(n);
  for (int trial = 0; trial < 200; ++trial) {
    for (Eigen::Index i = 0; i < n; ++i) v(i) = values[trial % 2 ? pick(gen) : ordinary(gen)];
    if (trial % 3 == 0 && n > 0) v(trial % n) = values[7 + trial % 3];  // one non-finite entry
    REQUIRE(tmrac::detail::all_finite(v) == v.allFinite());
    REQUIRE(tmrac::detail::all_finite(v.array() * 2.0) == (v.array() * 2.0).allFinite());
  }
}

}  // namespace

TEST_CASE("all_finite (the step's guards) agrees with Eigen's allFinite") {
  std::mt19937 gen(7);
  check_all_finite<1>(1, gen);
  check_all_finite<2>(2, gen);
  check_all_finite<3>(3, gen);
  check_all_finite<4>(4, gen);
  check_all_finite<9>(9, gen);
  for (Eigen::Index n = 0; n <= 13; ++n) check_all_finite<Eigen::Dynamic>(n, gen);
  Eigen::Matrix2d m = Eigen::Matrix2d::Constant(1e308);
  CHECK(tmrac::detail::all_finite(m));
  CHECK_FALSE(tmrac::detail::all_finite(m * 2.0));  // 2e308 overflows in every entry
  m(1, 0) = std::numeric_limits<double>::quiet_NaN();
  CHECK_FALSE(tmrac::detail::all_finite(m));
  CHECK_FALSE(tmrac::detail::all_finite(Eigen::MatrixXd(m)));
}
