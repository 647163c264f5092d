// The whole adapted state of a controller, to save and restore it: a
// restored controller continues bit for bit as if it had never stopped.
#pragma once

#include <Eigen/Core>

#include <cmath>

#include "tmrac/errors.hpp"
#include "tmrac/robust.hpp"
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

//! Throws InvalidParameter naming the first field that does not fit; theta_i
//! must lie in the projection set of `robust`, as theta0 must at construction.
void check_state(const ControllerState& s, Eigen::Index nr, Eigen::Index m, Eigen::Index nf,
                 bool tube, int sign, double edge, const RobustModification& robust);

}  // namespace detail
}  // namespace tmrac
