// The diagonal-gain path of PIAdaptiveLaw must give what the dense products
// give, bit for bit: the off-diagonal terms it skips are exact zeros.
#include <doctest/doctest.h>

#include <Eigen/Dense>

#include <random>

#include "tmrac/adaptive_law.hpp"

namespace {

template <int M>
void check_against_dense(Eigen::Index m, const tmrac::RobustModification& robust, int sign) {
  std::mt19937 rng(1234 + static_cast<unsigned>(m));
  std::uniform_real_distribution<double> uni(-2.0, 2.0), pos(0.1, 10.0);
  Eigen::MatrixXd gi = Eigen::MatrixXd::Zero(m, m), gp = Eigen::MatrixXd::Zero(m, m);
  Eigen::VectorXd theta0(m);
  for (Eigen::Index i = 0; i < m; ++i) {
    gi(i, i) = pos(rng);
    gp(i, i) = i == 0 ? 0.0 : pos(rng);  // a zero entry: Gamma_p is only semidefinite
    theta0(i) = uni(rng);
  }
  const double h = 1e-3;
  tmrac::PIAdaptiveLaw<M> law(m, gi, gp, theta0, h, sign, robust);
  // The dense law, as the general path writes it.
  const Eigen::MatrixXd sgp = (sign * 0.5) * (gp + gp.transpose());
  const Eigen::MatrixXd step = (h * sign * 0.5) * (gi + gi.transpose());
  const Eigen::MatrixXd leak = (h * 0.5) * (gi + gi.transpose());
  Eigen::VectorXd theta_i = theta0;
  Eigen::Matrix<double, M, 1> theta(m);
  for (int k = 0; k < 200; ++k) {
    Eigen::VectorXd eta(m);
    for (Eigen::Index i = 0; i < m; ++i) eta(i) = uni(rng);
    law.gains(eta, theta);
    const Eigen::VectorXd dense_theta = theta_i - sgp * eta;
    for (Eigen::Index i = 0; i < m; ++i) REQUIRE(theta(i) == dense_theta(i));
    const double S = uni(rng);
    Eigen::VectorXd omega(m);
    for (Eigen::Index i = 0; i < m; ++i) omega(i) = uni(rng);
    const Eigen::VectorXd sgp_omega = sgp * omega;
    double quad = 0.0, lin = 0.0;  // in index order, as the dot products of size <= 2 sum
    for (Eigen::Index i = 0; i < m; ++i) quad += sgp_omega(i) * omega(i);
    for (Eigen::Index i = 0; i < m; ++i) lin += theta_i(i) * omega(i);
    const double v = law.response(Eigen::Matrix<double, M, 1>(omega), S);
    if (m <= 2) REQUIRE(v == lin - S * quad);
    REQUIRE(v == doctest::Approx(lin - S * quad).epsilon(1e-14));
    law.advance(eta, S);
    const double sigma = robust.sigma + robust.nu * std::abs(S) +
                         tmrac::robust::switching_sigma(theta_i.norm(), robust.sigma0, robust.M0);
    const Eigen::VectorXd leaked = leak * theta_i;
    theta_i -= step * eta;
    if (robust.leaks()) theta_i -= sigma * leaked;
    for (Eigen::Index i = 0; i < m; ++i) REQUIRE(law.theta_i()(i) == theta_i(i));
  }
}

}  // namespace

TEST_CASE("adaptive law: diagonal gains equal the dense products bit for bit") {
  tmrac::RobustModification none, leaky;
  leaky.sigma = 0.3;
  leaky.nu = 0.1;
  for (int sign : {1, -1}) {
    CAPTURE(sign);
    check_against_dense<2>(2, none, sign);
    check_against_dense<5>(5, leaky, sign);
    check_against_dense<Eigen::Dynamic>(3, none, sign);
    check_against_dense<Eigen::Dynamic>(7, leaky, sign);
  }
}
