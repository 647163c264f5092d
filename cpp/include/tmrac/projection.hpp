// The correction gain theta_c with its projection (11): theta_c is kept in
// the closed set s (1 + theta_c) >= eps, so 1 + theta_c never reaches the
// singularity of the tube argmin.
#pragma once

#include <algorithm>
#include <cmath>
#include <limits>

#include "tmrac/errors.hpp"

namespace tmrac {

class CorrectionGain {
 public:
  CorrectionGain() = default;

  //! theta_c0 is clipped into the feasible set, as SPEC §5 prescribes.
  CorrectionGain(double gamma_c, double eps, int sign, double theta_c0, double h);

  double value() const noexcept { return theta_c_; }
  double initial() const noexcept { return theta_c0_; }
  double eps() const noexcept { return eps_; }
  //! The boundary value of theta_c: s (1 + edge) >= eps exactly in floating point.
  double edge() const noexcept { return edge_; }
  int sign() const noexcept { return sign_; }

  //! Clip onto s (1 + theta_c) >= eps.
  double project(double theta_c) const noexcept {
    return sign_ > 0 ? std::max(theta_c, edge_) : std::min(theta_c, edge_);
  }

  //! theta_c <- Pi(theta_c - h s gamma_c S u_c).
  void advance(double S, double uc) noexcept { theta_c_ = next(S, uc); }
  //! The value advance(S, uc) would take.
  double next(double S, double uc) const noexcept {
    return project(theta_c_ - step_gain_ * S * uc);
  }
  //! Takes a value next() returned.
  void take(double theta_c) noexcept { theta_c_ = theta_c; }

  void set_value(double theta_c) noexcept { theta_c_ = project(theta_c); }
  void reset() noexcept { theta_c_ = theta_c0_; }

 private:
  int sign_ = 1;
  double eps_ = 0.5;
  double edge_ = -0.5;      // boundary value of theta_c
  double step_gain_ = 0.0;  // h s gamma_c
  double theta_c0_ = 0.0;
  double theta_c_ = 0.0;
};

}  // namespace tmrac
