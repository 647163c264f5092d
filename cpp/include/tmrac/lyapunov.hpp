// Continuous Lyapunov equation A^T P + P A + Q = 0.
#pragma once

#include <Eigen/Core>

#include "tmrac/errors.hpp"

namespace tmrac {

//! Solves `A^T P + P A + Q = 0` for `P` through its Kronecker form
//! `(I ⊗ A^T + A^T ⊗ I) vec(P) = -vec(Q)`. With `A` Hurwitz and `Q > 0` the
//! solution is unique and positive definite. O(n^6): meant for controller
//! orders up to a few tens, at setup only.
Eigen::MatrixXd solve_lyapunov(const Eigen::MatrixXd& A, const Eigen::MatrixXd& Q);

}  // namespace tmrac
