#include "tmrac/lyapunov.hpp"

#include <Eigen/LU>

namespace tmrac {

Eigen::MatrixXd solve_lyapunov(const Eigen::MatrixXd& A, const Eigen::MatrixXd& Q) {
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
