// The reference model x_r' = A_r x_r + b_r u_r (2), A_r Hurwitz, with an
// optional output y_r = c_r^T x_r for output feedback (21).
#pragma once

#include <Eigen/Core>

#include "tmrac/errors.hpp"

namespace tmrac {

//! Continuous-time reference model, validated once; controllers discretise
//! it at their own step.
struct ReferenceModel {
  Eigen::MatrixXd A;  //!< A_r, Hurwitz
  Eigen::VectorXd b;  //!< b_r
  Eigen::VectorXd c;  //!< c_r (output feedback); empty when the whole state is the output

  //! Throws InvalidParameter unless A_r is Hurwitz, b_r non-zero and all finite.
  ReferenceModel(const Eigen::MatrixXd& A_r, const Eigen::VectorXd& b_r,
                 const Eigen::VectorXd& c_r = Eigen::VectorXd());

  Eigen::Index order() const noexcept { return A.rows(); }
  bool has_output() const noexcept { return c.size() != 0; }
};

}  // namespace tmrac
