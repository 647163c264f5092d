#include "tmrac/reference_model.hpp"

namespace tmrac {

ReferenceModel::ReferenceModel(const Eigen::MatrixXd& A_r, const Eigen::VectorXd& b_r,
                               const Eigen::VectorXd& c_r)
    : A(A_r), b(b_r), c(c_r) {
  check::square(A, "A_r");
  if (A.rows() > max_order) {
    throw InvalidParameter("A_r", "has order " + std::to_string(A.rows()) +
                                      "; supported orders are 1.." + std::to_string(max_order));
  }
  check::hurwitz(A, "A_r");
  check::shape(b, A.rows(), 1, "b_r");
  check::finite(b, "b_r");
  if (b.isZero(0.0)) throw InvalidParameter("b_r", "must not be zero (u_r would not act)");
  if (c.size() != 0) {
    check::shape(c, A.rows(), 1, "c_r");
    check::finite(c, "c_r");
  }
}

}  // namespace tmrac
