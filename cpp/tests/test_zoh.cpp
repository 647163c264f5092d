#include <doctest/doctest.h>

#include <algorithm>
#include <cmath>

#include "test_support.hpp"

using Eigen::MatrixXd;
using Eigen::VectorXd;

namespace {

//! x(h) of x' = A x + b u, u constant, by classical RK4 with m substeps:
//! independent of the matrix exponential used by tmrac::zoh.
VectorXd rk4(const MatrixXd& A, const VectorXd& b, double u, VectorXd x, double h, int m) {
  const double dt = h / m;
  auto f = [&](const VectorXd& z) -> VectorXd { return A * z + b * u; };
  for (int i = 0; i < m; ++i) {
    const VectorXd k1 = f(x);
    const VectorXd k2 = f(x + 0.5 * dt * k1);
    const VectorXd k3 = f(x + 0.5 * dt * k2);
    const VectorXd k4 = f(x + dt * k3);
    x += (dt / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4);
  }
  return x;
}

// Substep small enough that RK4 truncation (~(|A| dt)^5) is far below the
// 1e-11 tolerance; what is left is rounding over m substeps (~1e-13).
int substeps(const MatrixXd& A, double h) {
  const double norm = A.cwiseAbs().rowwise().sum().maxCoeff();
  return std::max(50, static_cast<int>(std::ceil(h * norm * 2000.0)));
}

constexpr double tol = 1e-11;

}  // namespace

TEST_CASE("zoh: Phi and Gamma agree with RK4 over one step") {
  std::mt19937_64 rng(7);
  for (Eigen::Index n = 1; n <= 5; ++n) {
    for (double h : {1e-3, 0.1, 0.7}) {
      for (int trial = 0; trial < 3; ++trial) {
        // Not necessarily stable: zoh must not care.
        const MatrixXd A = 1.5 * tt::random_matrix(rng, n, n);
        const VectorXd b = tt::random_matrix(rng, n, 1);
        MatrixXd Phi;
        VectorXd Gamma;
        tmrac::zoh(A, b, h, Phi, Gamma);
        INFO("n = " << n << ", h = " << h << ", trial " << trial);
        REQUIRE(Phi.rows() == n);
        REQUIRE(Phi.cols() == n);
        REQUIRE(Gamma.size() == n);
        const int m = substeps(A, h);
        const VectorXd zero = VectorXd::Zero(n);
        const VectorXd G = rk4(A, b, 1.0, zero, h, m);
        CHECK((Gamma - G).cwiseAbs().maxCoeff() <= tol * std::max(1.0, G.cwiseAbs().maxCoeff()));
        for (Eigen::Index i = 0; i < n; ++i) {
          const VectorXd col = rk4(A, b, 0.0, VectorXd::Unit(n, i), h, m);
          CHECK((Phi.col(i) - col).cwiseAbs().maxCoeff() <=
                tol * std::max(1.0, col.cwiseAbs().maxCoeff()));
        }
      }
    }
  }
}

TEST_CASE("zoh: scalar closed form and A = 0") {
  for (double a : {-5.0, -0.3, 1.0, 4.0}) {
    for (double h : {1e-4, 1e-3, 0.5}) {
      MatrixXd Phi;
      VectorXd Gamma;
      tmrac::zoh(MatrixXd::Constant(1, 1, a), VectorXd::Constant(1, 2.0), h, Phi, Gamma);
      // Phi = e^{ah}, Gamma = (e^{ah} - 1)/a b, expm1 for accuracy at small ah.
      const double phi = std::exp(a * h), gamma = std::expm1(a * h) / a * 2.0;
      CHECK(std::abs(Phi(0, 0) - phi) <= 1e-14 * phi);
      CHECK(std::abs(Gamma(0) - gamma) <= 1e-14 * std::abs(gamma));
    }
  }
  MatrixXd Phi;
  VectorXd Gamma;
  const VectorXd b = (VectorXd(3) << 1.0, -2.0, 0.5).finished();
  tmrac::zoh(MatrixXd::Zero(3, 3), b, 0.25, Phi, Gamma);
  CHECK((Phi - MatrixXd::Identity(3, 3)).cwiseAbs().maxCoeff() <= 1e-15);
  CHECK((Gamma - 0.25 * b).cwiseAbs().maxCoeff() <= 1e-15);
}

TEST_CASE("ZohSystem and LinearPlant advance agree with RK4 from a non-zero state") {
  std::mt19937_64 rng(11);
  const MatrixXd A = tt::random_matrix(rng, 3, 3);
  const VectorXd b = tt::random_matrix(rng, 3, 1);
  const VectorXd x0 = tt::random_matrix(rng, 3, 1);
  const double h = 0.05, u = 0.7, d = -0.2;
  const int m = substeps(A, h);

  tmrac::LinearPlant<> plant(A, b, h, x0);
  tmrac::LinearPlant<3> plant3(A, b, h, x0);
  CHECK(tt::bitwise_equal(plant.state(), x0));
  VectorXd expected = x0;
  for (int k = 0; k < 20; ++k) {
    expected = rk4(A, b, u + d, expected, h, m);
    plant.advance(u, d);
    plant3.advance(u, d);
  }
  CHECK((plant.state() - expected).cwiseAbs().maxCoeff() <=
        tol * std::max(1.0, expected.cwiseAbs().maxCoeff()));
  CHECK((plant3.state() - expected).cwiseAbs().maxCoeff() <=
        tol * std::max(1.0, expected.cwiseAbs().maxCoeff()));
  plant.reset();
  CHECK(tt::bitwise_equal(plant.state(), x0));
}
