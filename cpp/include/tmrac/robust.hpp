// Robust modifications of the integral law (Ioannou & Sun 1996, ch. 8-9),
// all off by default. In SPEC §5 form, with S~ = dz(S) and eta = S~ omega:
//   sigma_k   = sigma + sigma_s(|theta_I,k|) + nu |S_k|
//   theta_I,k+1 = Pi(theta_I,k - h s Gamma_I eta_k - h sigma_k Gamma_I theta_I,k)
// sigma_s: switching sigma, 0 below M0, sigma0 (|theta_I|/M0 - 1) up to 2 M0,
// sigma0 beyond; Pi: projection onto the ball |theta_I| <= M and/or a box.
#pragma once

#include <Eigen/Core>

#include <cmath>
#include <limits>

#include "tmrac/errors.hpp"

namespace tmrac {

struct RobustModification {
  double sigma{0.0};        //!< fixed sigma-modification (leakage), >= 0
  double sigma0{0.0};       //!< switching sigma: its ceiling sigma0 >= 0 (0: off)
  double M0{0.0};           //!< switching sigma: threshold on |theta_I|, > 0 when sigma0 > 0
  double nu{0.0};           //!< e-modification: leakage nu |S|, >= 0
  double dead_zone{0.0};  //!< g0 >= 0: adaptation sees dz(S) = S -/+ g0 outside |S| <= g0, else 0
  double ball_radius{std::numeric_limits<double>::infinity()};  //!< projection |theta_I| <= M
  Eigen::VectorXd box_lower;  //!< projection onto a box (empty: off), m entries
  Eigen::VectorXd box_upper;  //!< upper corner, m entries

  bool leaks() const noexcept { return sigma > 0.0 || sigma0 > 0.0 || nu > 0.0; }
};

namespace robust {

inline double dead_zone(double S, double g0) noexcept {
  return S > g0 ? S - g0 : (S < -g0 ? S + g0 : 0.0);
}

inline double switching_sigma(double norm, double sigma0, double M0) noexcept {
  if (sigma0 <= 0.0 || norm <= M0) return 0.0;
  return norm <= 2.0 * M0 ? sigma0 * (norm / M0 - 1.0) : sigma0;
}

//! Validates the settings for regressor size m and the initial theta0.
void check(const RobustModification& r, Eigen::Index m, const Eigen::VectorXd& theta0);

//! Throws InvalidParameter(name) if theta_i lies outside the projection set
//! (ball, box); the ball's radius is widened by rel_tol (a projected state's
//! norm can exceed it by rounding).
void check_in_set(const RobustModification& r, const Eigen::VectorXd& theta_i, const char* name,
                  double rel_tol);

}  // namespace robust
}  // namespace tmrac
