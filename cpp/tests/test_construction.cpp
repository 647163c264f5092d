#include <doctest/doctest.h>

#include <functional>
#include <limits>
#include <string>

#include "test_support.hpp"

using Eigen::MatrixXd;
using Eigen::VectorXd;
using tmrac::StateFeedbackParameters;

namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
constexpr double kInf = std::numeric_limits<double>::infinity();

template <int N = Eigen::Dynamic>
std::function<void()> build(const tt::Case& c) {
  return [c] { tmrac::StateFeedbackTMRAC<N>(tmrac::ReferenceModel(c.A_r, c.b_r), c.p); };
}

//! Example 1 and the 3-state case with one parameter changed by edit.
void expect_rejected(const char* parameter, const std::function<void(tt::Case&)>& edit) {
  for (tt::Case c : {tt::example1(), tt::three_state()}) {
    edit(c);
    INFO("n = " << c.A_r.rows() << ", expected parameter " << parameter);
    CHECK(tt::thrown_parameter(build(c)) == parameter);
    if (c.A_r.rows() == 1) {
      CHECK(tt::thrown_parameter(build<1>(c)) == parameter);
    } else {
      CHECK(tt::thrown_parameter(build<3>(c)) == parameter);
    }
  }
}

}  // namespace

TEST_CASE("construction: good configurations do not throw") {
  for (tt::Case c : {tt::example1(), tt::three_state()}) {
    CHECK(tt::thrown_parameter(build(c)) == "<no throw>");
    tt::Case minimal = c;  // empty Q (identity) and gamma_p (zero), classical, s = -1
    minimal.p.Q.resize(0, 0);
    minimal.p.gamma_p.resize(0, 0);
    minimal.p.tube = false;
    minimal.p.sign = -1;
    CHECK(tt::thrown_parameter(build(minimal)) == "<no throw>");
    tt::Case zero_gp = c;  // Gamma_p = 0 is PSD
    zero_gp.p.gamma_p.setZero();
    zero_gp.p.band = {0.5, 0.5};  // a degenerate band is still a band
    CHECK(tt::thrown_parameter(build(zero_gp)) == "<no throw>");
    CHECK(tt::thrown_parameter([c] { tmrac::LinearPlant<>(c.A, c.b, c.p.dt); }) == "<no throw>");
  }
  const tt::Case c1 = tt::example1();
  const tt::Case c3 = tt::three_state();
  CHECK(tt::thrown_parameter(build<1>(c1)) == "<no throw>");
  CHECK(tt::thrown_parameter(build<3>(c3)) == "<no throw>");
  CHECK(tt::thrown_parameter([&] { tmrac::LinearPlant<3>(c3.A, c3.b, 1e-3); }) == "<no throw>");
}

TEST_CASE("construction: non-Hurwitz A_r") {
  CHECK(tt::thrown_parameter([] {
          tmrac::ReferenceModel(MatrixXd::Constant(1, 1, 0.1), VectorXd::Ones(1));
        }) == "A_r");
  CHECK(tt::thrown_parameter(
            [] { tmrac::ReferenceModel(MatrixXd::Zero(1, 1), VectorXd::Ones(1)); }) == "A_r");
  MatrixXd A(3, 3);  // eigenvalues -1 and +-i: marginal
  A << -1, 0, 0, 0, 0, 1, 0, -1, 0;
  CHECK(tt::thrown_parameter([&] { tmrac::ReferenceModel(A, VectorXd::Ones(3)); }) == "A_r");
  MatrixXd A_nan = MatrixXd::Constant(1, 1, kNaN);
  CHECK(tt::thrown_parameter([&] { tmrac::ReferenceModel(A_nan, VectorXd::Ones(1)); }) == "A_r");
  const MatrixXd I23 = -MatrixXd::Identity(2, 3), I22 = -MatrixXd::Identity(2, 2);
  CHECK(tt::thrown_parameter([&] { tmrac::ReferenceModel(I23, VectorXd::Ones(2)); }) == "A_r");
  CHECK(tt::thrown_parameter([&] { tmrac::ReferenceModel(I22, VectorXd::Ones(3)); }) == "b_r");
}

TEST_CASE("construction: Q") {
  expect_rejected("Q", [](tt::Case& c) { c.p.Q = -c.p.Q; });
  expect_rejected("Q", [](tt::Case& c) { c.p.Q.setZero(); });
  expect_rejected("Q", [](tt::Case& c) {  // indefinite
    const auto n = c.A_r.rows();
    c.p.Q = MatrixXd::Identity(n, n);
    c.p.Q(n - 1, n - 1) = -1.0;
  });
  expect_rejected("Q", [](tt::Case& c) {  // wrong shape
    c.p.Q = MatrixXd::Identity(c.A_r.rows() + 1, c.A_r.rows() + 1);
  });
  expect_rejected("Q", [](tt::Case& c) { c.p.Q(0, 0) = kNaN; });
  // Not symmetric (its symmetric part is positive definite); n = 1 cannot be.
  tt::Case c = tt::three_state();
  c.p.Q(0, 1) += 0.3;
  CHECK(tt::thrown_parameter(build(c)) == "Q");
  CHECK(tt::thrown_parameter(build<3>(c)) == "Q");
}

TEST_CASE("construction: gamma_i and gamma_p") {
  expect_rejected("gamma_i", [](tt::Case& c) { c.p.gamma_i = -c.p.gamma_i; });
  expect_rejected("gamma_i", [](tt::Case& c) { c.p.gamma_i.setZero(); });  // PSD is not enough
  expect_rejected("gamma_i", [](tt::Case& c) { c.p.gamma_i(0, 1) += 0.5; });  // not symmetric
  expect_rejected("gamma_i", [](tt::Case& c) {  // n x n instead of (n+1) x (n+1)
    const auto n = c.A_r.rows();
    c.p.gamma_i = MatrixXd::Identity(n, n);
  });
  expect_rejected("gamma_i", [](tt::Case& c) {
    c.p.gamma_i = MatrixXd::Identity(c.A_r.rows() + 1, c.A_r.rows());
  });
  expect_rejected("gamma_i", [](tt::Case& c) { c.p.gamma_i.resize(0, 0); });
  expect_rejected("gamma_i", [](tt::Case& c) { c.p.gamma_i(1, 1) = kInf; });
  expect_rejected("gamma_p", [](tt::Case& c) { c.p.gamma_p = -c.p.gamma_p; });
  expect_rejected("gamma_p", [](tt::Case& c) {  // indefinite
    const auto m = c.A_r.rows() + 1;
    c.p.gamma_p = MatrixXd::Identity(m, m);
    c.p.gamma_p(0, 0) = -1e-3;
  });
  expect_rejected("gamma_p", [](tt::Case& c) { c.p.gamma_p(0, 1) += 0.5; });
  expect_rejected("gamma_p", [](tt::Case& c) {
    c.p.gamma_p = MatrixXd::Identity(c.A_r.rows() + 2, c.A_r.rows() + 2);
  });
}

TEST_CASE("construction: band, eps, gamma_c, dt, theta0, theta_c0, xr0, sign") {
  expect_rejected("tube", [](tt::Case& c) { c.p.band = {1.0, -1.0}; });
  expect_rejected("tube", [](tt::Case& c) { c.p.band = {-1.0, kNaN}; });
  expect_rejected("tube", [](tt::Case& c) { c.p.band = {-kInf, 1.0}; });
  for (double bad : {0.0, -0.5, kNaN, kInf}) {
    INFO("value " << bad);
    expect_rejected("eps", [bad](tt::Case& c) { c.p.eps = bad; });
    expect_rejected("gamma_c", [bad](tt::Case& c) { c.p.gamma_c = bad; });
    expect_rejected("dt", [bad](tt::Case& c) { c.p.dt = bad; });
    CHECK(tt::thrown_parameter([bad] {
            const tt::Case c = tt::example1();
            tmrac::LinearPlant<>(c.A, c.b, bad);
          }) == "dt");
  }
  expect_rejected("theta0", [](tt::Case& c) {
    c.p.theta0 = VectorXd::Zero(c.A_r.rows() + 1);
    c.p.theta0(0) = kNaN;
  });
  expect_rejected("theta0", [](tt::Case& c) { c.p.theta0 = VectorXd::Zero(c.A_r.rows()); });
  expect_rejected("theta_c0", [](tt::Case& c) { c.p.theta_c0 = kNaN; });
  expect_rejected("xr0", [](tt::Case& c) { c.p.xr0 = VectorXd::Constant(c.A_r.rows(), kNaN); });
  expect_rejected("xr0", [](tt::Case& c) { c.p.xr0 = VectorXd::Zero(c.A_r.rows() + 1); });
  for (int bad : {0, 2, -2}) {
    INFO("sign " << bad);
    expect_rejected("sign", [bad](tt::Case& c) { c.p.sign = bad; });
  }
}

TEST_CASE("construction: fixed-size instantiation given a wrong order") {
  const tt::Case c1 = tt::example1();
  const tt::Case c3 = tt::three_state();
  for (const std::string& p :
       {tt::thrown_parameter(build<3>(c1)), tt::thrown_parameter(build<1>(c3)),
        tt::thrown_parameter(build<2>(c3))}) {
    // The reference model's order is what is wrong.
    CHECK(p == "A_r");
  }
  // Output feedback at a fixed reference order NR: also A_r (its ZOH, fixed at NR, would say A).
  const tt::OutputFeedbackCase of = tt::output_feedback2();
  const tmrac::ReferenceModel of_ref(of.reference.A, of.reference.b, of.reference.c);
  CHECK(tt::thrown_parameter([&] { tmrac::OutputFeedbackTMRAC<2, 2>(of_ref, 2, of.p); }) == "A_r");
  CHECK(tt::thrown_parameter([&] { tmrac::LinearPlant<1>(c3.A, c3.b, 1e-3); }) == "A");
  CHECK(tt::thrown_parameter([&] { tmrac::LinearPlant<3>(c1.A, c1.b, 1e-3); }) == "A");
  CHECK(tt::thrown_parameter([&] { tmrac::LinearPlant<3>(c3.A, c1.b, 1e-3); }) == "b");
  CHECK(tt::thrown_parameter([&] { tmrac::LinearPlant<3>(c3.A, c3.b, 1e-3, VectorXd::Ones(2)); }) ==
        "x0");
}
