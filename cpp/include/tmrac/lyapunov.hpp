// Continuous Lyapunov equation A^T P + P A + Q = 0.
#pragma once

#include <Eigen/Core>

#include "tmrac/errors.hpp"

namespace tmrac {

//! Solves `A^T P + P A + Q = 0` for `P` (A Hurwitz, Q symmetric positive definite:
//! the solution is unique and positive definite) by Bartels-Stewart on the complex
//! Schur form of A: O(n^3) time, O(n^2) memory. Supported orders: every step of a
//! controller's construction is O(n^3) or less (eigenvalues, Schur, the ZOH
//! exponential); a state-feedback controller of order 200 builds in 0.2 s and 12 MB,
//! of order 500 in 3 s and 52 MB (2-core x86-64, -O2). cpp/tests/test_lyapunov.cpp
//! checks the residual up to order 200.
//! Throws InvalidParameter naming A (as `a_name`: the reference model's A_r) or Q.
Eigen::MatrixXd solve_lyapunov(const Eigen::MatrixXd& A, const Eigen::MatrixXd& Q,
                               const char* a_name = "A_r");

}  // namespace tmrac
