// The reference model x_r' = A_r x_r + b_r u_r (2), A_r Hurwitz, with an
// optional output y_r = c_r^T x_r for output feedback (21).
#pragma once

#include <Eigen/Dense>

#include "tmrac/errors.hpp"

namespace tmrac {

//! Continuous-time reference model, validated once; controllers discretise
//! it at their own step.
struct ReferenceModel {
  Eigen::MatrixXd A;  //!< A_r, Hurwitz
  Eigen::VectorXd b;  //!< b_r
  Eigen::VectorXd c;  //!< c_r (output feedback); empty when the whole state is the output

  ReferenceModel(const Eigen::MatrixXd& A_r, const Eigen::VectorXd& b_r,
                 const Eigen::VectorXd& c_r = Eigen::VectorXd())
      : A(A_r), b(b_r), c(c_r) {
    check::hurwitz(A, "A_r");
    check::shape(b, A.rows(), 1, "b_r");
    check::finite(b, "b_r");
    if (b.isZero(0.0)) throw InvalidParameter("b_r", "must not be zero (u_r would not act)");
    if (c.size() != 0) {
      check::shape(c, A.rows(), 1, "c_r");
      check::finite(c, "c_r");
    }
  }

  Eigen::Index order() const noexcept { return A.rows(); }
  bool has_output() const noexcept { return c.size() != 0; }
};

}  // namespace tmrac
