#include "tmrac/projection.hpp"

#include <cmath>
#include <limits>

namespace tmrac {

CorrectionGain::CorrectionGain(double gamma_c, double eps, int sign, double theta_c0, double h) {
  check::positive(gamma_c, "gamma_c");
  check::positive(eps, "eps");
  check::sign(sign, "sign");
  check::finite(theta_c0, "theta_c0");
  check::positive(h, "dt");
  sign_ = sign;
  eps_ = eps;
  // The edge of the feasible set, nudged so that s (1 + edge) >= eps holds
  // in floating point too, not only in exact arithmetic.
  edge_ = sign > 0 ? eps - 1.0 : -1.0 - eps;
  const double inward = sign > 0 ? std::numeric_limits<double>::infinity()
                                 : -std::numeric_limits<double>::infinity();
  while (sign * (1.0 + edge_) < eps) edge_ = std::nextafter(edge_, inward);
  step_gain_ = h * sign * gamma_c;
  theta_c0_ = project(theta_c0);
  theta_c_ = theta_c0_;
}

}  // namespace tmrac
