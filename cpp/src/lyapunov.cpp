#include "tmrac/lyapunov.hpp"

#include <Eigen/Eigenvalues>

#include <complex>

namespace tmrac {

// Bartels-Stewart on the complex Schur form A = U T U^H (A real, so A^T = U T^H U^H):
// with P = U X U^H the equation becomes T^H X + X T = -U^H Q U, solved one column
// of X at a time by forward substitution, the lower-triangular system
// (T^H + t_jj I) x_j = c_j - sum_{k<j} t_kj x_k. Its diagonal conj(t_ii) + t_jj has
// real part < 0 for a Hurwitz A, so every system is nonsingular.
Eigen::MatrixXd solve_lyapunov(const Eigen::MatrixXd& A, const Eigen::MatrixXd& Q,
                               const char* a_name) {
  check::hurwitz(A, a_name);
  check::shape(Q, A.rows(), A.cols(), "Q");
  check::positive_definite(Q, "Q");
  const Eigen::Index n = A.rows();
  using Complex = std::complex<double>;
  const Eigen::ComplexSchur<Eigen::MatrixXd> schur(A);
  const Eigen::MatrixXcd& U = schur.matrixU();
  const Eigen::MatrixXcd& T = schur.matrixT();
  Eigen::MatrixXcd X = -(U.adjoint() * Q.cast<Complex>() * U);  // right-hand side, then X
  Eigen::MatrixXcd L = T.adjoint();                              // lower triangular
  const Eigen::VectorXcd diag = L.diagonal();
  for (Eigen::Index j = 0; j < n; ++j) {
    if (j > 0) X.col(j).noalias() -= X.leftCols(j) * T.col(j).head(j);
    L.diagonal() = diag.array() + T(j, j);
    L.triangularView<Eigen::Lower>().solveInPlace(X.col(j));
  }
  const Eigen::MatrixXd P = (U * X * U.adjoint()).real();
  return 0.5 * (P + P.transpose());
}

}  // namespace tmrac
