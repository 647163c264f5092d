#include "tmrac/discretization.hpp"

#include <unsupported/Eigen/MatrixFunctions>

namespace tmrac {

void zoh(const Eigen::MatrixXd& A, const Eigen::VectorXd& b, double h, Eigen::MatrixXd& Phi,
         Eigen::VectorXd& Gamma) {
  const Eigen::Index n = A.rows();
  Eigen::MatrixXd M = Eigen::MatrixXd::Zero(n + 1, n + 1);
  M.topLeftCorner(n, n) = A * h;
  M.topRightCorner(n, 1) = b * h;
  const Eigen::MatrixXd E = M.exp();
  Phi = E.topLeftCorner(n, n);
  Gamma = E.topRightCorner(n, 1);
}

}  // namespace tmrac
