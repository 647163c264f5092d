#include "tmrac/controller_state.hpp"

namespace tmrac {
namespace detail {

void check_state(const ControllerState& s, Eigen::Index nr, Eigen::Index m, Eigen::Index nf,
                 bool tube, int sign, double edge, const RobustModification& robust) {
  check::shape(s.xr, nr, 1, "state.xr");
  check::finite(s.xr, "state.xr");
  check::shape(s.theta_i, m, 1, "state.theta_i");
  check::finite(s.theta_i, "state.theta_i");
  // A few ulps over the ball's radius: the norm of a state the projection scaled onto it.
  robust::check_in_set(robust, s.theta_i, "state.theta_i", 1e-12);
  check::shape(s.x1, nf, 1, "state.x1");
  check::finite(s.x1, "state.x1");
  check::shape(s.x2, nf, 1, "state.x2");
  check::finite(s.x2, "state.x2");
  check::finite(s.theta_c, "state.theta_c");
  check::finite(s.u, "state.u");
  if (sign * s.theta_c < sign * edge) {
    throw InvalidParameter("state.theta_c",
                           "lies outside the projection set s (1 + theta_c) >= eps");
  }
  if (tube) check::band(s.band.lower, s.band.upper, "state.band");
}

}  // namespace detail
}  // namespace tmrac
