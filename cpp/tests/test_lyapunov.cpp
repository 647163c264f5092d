#include <doctest/doctest.h>

#include <cmath>

#include "test_support.hpp"

using Eigen::MatrixXd;

TEST_CASE("solve_lyapunov: residual and definiteness on random Hurwitz A, sizes 1..6") {
  std::mt19937_64 rng(20130401);
  for (Eigen::Index n = 1; n <= 6; ++n) {
    for (int trial = 0; trial < 25; ++trial) {
      const MatrixXd A = tt::random_hurwitz(rng, n);
      const MatrixXd Q = tt::random_spd(rng, n);
      const MatrixXd P = tmrac::solve_lyapunov(A, Q);
      INFO("n = " << n << ", trial " << trial);
      REQUIRE(P.rows() == n);
      REQUIRE(P.cols() == n);
      const double residual = (A.transpose() * P + P * A + Q).norm() / Q.norm();
      CHECK(residual < 1e-10);
      CHECK((P - P.transpose()).norm() <= 1e-12 * P.norm());
      CHECK(tmrac::check::min_eigenvalue(P) > 0.0);
    }
  }
}

TEST_CASE("solve_lyapunov: scalar case matches P = q / (-2 a)") {
  // Example 1: a_r = -5, Q = 5 gives P = 1/2, so P b_r = 1 (S = e, SPEC §6).
  const MatrixXd P = tmrac::solve_lyapunov(MatrixXd::Constant(1, 1, -5.0),
                                           MatrixXd::Constant(1, 1, 5.0));
  CHECK(std::abs(P(0, 0) - 0.5) <= 1e-15);
  for (double a : {-0.01, -1.0, -7.5, -300.0}) {
    for (double q : {1e-3, 1.0, 42.0}) {
      const MatrixXd Pa = tmrac::solve_lyapunov(MatrixXd::Constant(1, 1, a),
                                                MatrixXd::Constant(1, 1, q));
      const double expected = q / (-2.0 * a);
      CHECK(std::abs(Pa(0, 0) - expected) <= 1e-14 * expected);
    }
  }
}

TEST_CASE("solve_lyapunov: rejects non-Hurwitz A and non-SPD Q") {
  const MatrixXd I = MatrixXd::Identity(2, 2);
  MatrixXd marginal(2, 2);  // eigenvalues +-i: not Hurwitz
  marginal << 0, 1, -1, 0;
  auto parameter_of = [](auto&& f) -> std::string {
    try {
      f();
    } catch (const tmrac::InvalidParameter& e) {
      return e.parameter();
    }
    return "<no throw>";
  };
  CHECK(parameter_of([&] { tmrac::solve_lyapunov(marginal, I); }) == "A_r");
  CHECK(parameter_of([&] { tmrac::solve_lyapunov(I, I); }) == "A_r");
  CHECK(parameter_of([&] { tmrac::solve_lyapunov(-I, -I); }) == "Q");
  CHECK(parameter_of([&] { tmrac::solve_lyapunov(-I, MatrixXd::Identity(3, 3)); }) == "Q");
}

TEST_CASE("large order: solve_lyapunov residual and definiteness up to order 200 (O(n^3) "
          "Bartels-Stewart)") {
  // Order 200 was out of reach of the former n^2 x n^2 Kronecker solve (22 GB).
  std::mt19937_64 rng(18);
  for (Eigen::Index n : {20, 60, 200}) {
    const MatrixXd A = tt::random_hurwitz(rng, n) / std::sqrt(double(n));
    const MatrixXd Q = tt::random_spd(rng, n);
    const MatrixXd P = tmrac::solve_lyapunov(A, Q);
    INFO("n = " << n);
    const double residual = (A.transpose() * P + P * A + Q).norm() / Q.norm();
    CHECK(residual < 1e-10);
    CHECK((P - P.transpose()).norm() == 0.0);
    CHECK(tmrac::check::min_eigenvalue(P) > 0.0);
  }
}

TEST_CASE(
    "large order: a state-feedback controller of order 200 builds (issue #18: OOM-killed before)") {
  const Eigen::Index n = 200;
  MatrixXd A = -2.0 * MatrixXd::Identity(n, n);
  A.diagonal(1).setConstant(1.0);  // a chain of first-order lags, Hurwitz
  Eigen::VectorXd b = Eigen::VectorXd::Zero(n);
  b(n - 1) = 1.0;
  tmrac::StateFeedbackParameters p;
  p.gamma_i = MatrixXd::Identity(n + 1, n + 1);
  const tmrac::StateFeedbackTMRAC<> ctrl(tmrac::ReferenceModel(A, b), p);
  const MatrixXd& P = ctrl.P();
  CHECK((A.transpose() * P + P * A + MatrixXd::Identity(n, n)).norm() <
        1e-10 * std::sqrt(double(n)));
}
