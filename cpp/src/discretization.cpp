#include "tmrac/discretization.hpp"

#include <unsupported/Eigen/MatrixFunctions>

namespace tmrac {

void zoh(const Eigen::MatrixXd& A, const Eigen::VectorXd& b, double h, Eigen::MatrixXd& Phi,
         Eigen::VectorXd& Gamma) {
  check::square(A, "A");
  check::shape(b, A.rows(), 1, "b");
  check::finite(A, "A");
  check::finite(b, "b");
  check::positive(h, "dt");
  const Eigen::Index n = A.rows();
  // Scaling and squaring loses about |A|_1 h ulps (measured: 6e-11 relative at 1e6, 1e-7 at
  // 1e9, Gamma = 0 at 1e20): beyond the bound the result is not the exact ZOH it claims to be.
  const double norm_h = A.cwiseAbs().colwise().sum().maxCoeff() * h;
  if (!(norm_h <= zoh_max_norm_step)) {
    throw InvalidParameter("dt", "|A|_1 dt = " + check::num(norm_h) + " exceeds " +
                                     check::num(zoh_max_norm_step) +
                                     ", beyond which the ZOH exponential loses accuracy");
  }
  Eigen::MatrixXd M = Eigen::MatrixXd::Zero(n + 1, n + 1);
  M.topLeftCorner(n, n) = A * h;
  M.topRightCorner(n, 1) = b * h;
  const Eigen::MatrixXd E = M.exp();
  if (!E.allFinite()) {
    throw InvalidParameter("A", "e^{A dt} overflows (not finite) at dt = " + check::num(h));
  }
  Phi = E.topLeftCorner(n, n);
  Gamma = E.topRightCorner(n, 1);
}

}  // namespace tmrac
