// Continuous Lyapunov equation A^T P + P A + Q = 0.
#pragma once

#include <Eigen/Dense>

#include "tmrac/errors.hpp"

namespace tmrac {

//! Solves `A^T P + P A + Q = 0` for `P` through its Kronecker form
//! `(I ⊗ A^T + A^T ⊗ I) vec(P) = -vec(Q)`. With `A` Hurwitz and `Q > 0` the
//! solution is unique and positive definite. O(n^6): meant for controller
//! orders up to a few tens, at setup only.
inline Eigen::MatrixXd solve_lyapunov(const Eigen::MatrixXd& A, const Eigen::MatrixXd& Q) {
  check::hurwitz(A, "A_r");
  check::shape(Q, A.rows(), A.cols(), "Q");
  check::positive_definite(Q, "Q");
  const Eigen::Index n = A.rows();
  const Eigen::MatrixXd I = Eigen::MatrixXd::Identity(n, n);
  const Eigen::MatrixXd At = A.transpose();
  Eigen::MatrixXd K(n * n, n * n);
  for (Eigen::Index i = 0; i < n; ++i) {
    for (Eigen::Index j = 0; j < n; ++j) {
      // Block (i, j) of I ⊗ A^T + A^T ⊗ I.
      K.block(i * n, j * n, n, n) = I(i, j) * At + At(i, j) * I;
    }
  }
  const Eigen::VectorXd q = Eigen::Map<const Eigen::VectorXd>(Q.data(), n * n);
  const Eigen::VectorXd p = K.fullPivLu().solve(-q);
  Eigen::MatrixXd P = Eigen::Map<const Eigen::MatrixXd>(p.data(), n, n);
  return 0.5 * (P + P.transpose());
}

}  // namespace tmrac
