// The whole adapted state of a controller, to save and restore it: a
// restored controller continues bit for bit as if it had never stopped.
#pragma once

#include <Eigen/Dense>

#include <cmath>

#include "tmrac/errors.hpp"
#include "tmrac/tube.hpp"

namespace tmrac {

struct ControllerState {
  Eigen::VectorXd xr;       //!< reference-model state
  Eigen::VectorXd theta_i;  //!< integral state theta_I
  double theta_c{0.0};      //!< correction gain
  Eigen::VectorXd x1, x2;   //!< output feedback: filter states H_f[u], H_f[y] (else empty)
  double u{0.0};            //!< last good control, returned for a bad sample
  Band band{};              //!< current band (ignored by classical controllers)
};

namespace detail {

//! Throws InvalidParameter naming the first field that does not fit.
inline void check_state(const ControllerState& s, Eigen::Index nr, Eigen::Index m,
                        Eigen::Index nf, bool tube, int sign, double edge) {
  check::shape(s.xr, nr, 1, "state.xr");
  check::finite(s.xr, "state.xr");
  check::shape(s.theta_i, m, 1, "state.theta_i");
  check::finite(s.theta_i, "state.theta_i");
  check::shape(s.x1, nf, 1, "state.x1");
  check::finite(s.x1, "state.x1");
  check::shape(s.x2, nf, 1, "state.x2");
  check::finite(s.x2, "state.x2");
  check::finite(s.theta_c, "state.theta_c");
  check::finite(s.u, "state.u");
  if (sign * s.theta_c < sign * edge) {
    throw InvalidParameter("state.theta_c", "lies outside the projection set s (1 + theta_c) >= eps");
  }
  if (tube) check::band(s.band.lower, s.band.upper, "state.band");
}

}  // namespace detail
}  // namespace tmrac
