// The reference model x_r' = A_r x_r + b_r u_r (2), A_r Hurwitz.
#pragma once

#include <Eigen/Dense>

#include "tmrac/errors.hpp"

namespace tmrac {

//! Continuous-time reference model, validated once; controllers discretise
//! it at their own step.
struct ReferenceModel {
  Eigen::MatrixXd A;  //!< A_r, Hurwitz
  Eigen::VectorXd b;  //!< b_r

  ReferenceModel(const Eigen::MatrixXd& A_r, const Eigen::VectorXd& b_r) : A(A_r), b(b_r) {
    check::hurwitz(A, "A_r");
    check::shape(b, A.rows(), 1, "b_r");
    check::finite(b, "b_r");
  }

  Eigen::Index order() const noexcept { return A.rows(); }
};

}  // namespace tmrac
