#include "tmrac/output_feedback.hpp"

namespace tmrac {

StateSpace filter_realization(const Eigen::VectorXd& lambda) {
  const Eigen::Index m = lambda.size() - 1;
  StateSpace ss;
  ss.A = Eigen::MatrixXd::Zero(m, m);
  ss.A.row(0) = -lambda.tail(m).transpose();
  if (m > 1) ss.A.bottomLeftCorner(m - 1, m - 1).setIdentity();
  ss.b = Eigen::VectorXd::Zero(m);
  ss.b(0) = 1.0;
  return ss;
}

void check_output_reference(const ReferenceModel& reference) {
  if (!reference.has_output()) {
    throw InvalidParameter("c_r", "output feedback needs the reference model's output c_r");
  }
  Eigen::VectorXd num, den;
  transfer_function(reference.A, reference.b, reference.c, num, den);
  std::string why;
  if (!strictly_positive_real(num, den, &why)) {
    throw InvalidParameter("reference", "W_r(s) must be strictly positive real of relative "
                                        "degree one: " +
                                            why);
  }
}

void check_output_plant(const StateSpace& plant, const ReferenceModel& reference, int sign,
                        bool allow_nonminimum_phase) {
  Eigen::VectorXd num, den;
  transfer_function(plant.A, plant.b, plant.c, num, den);
  if (num.size() == 1 && num(0) == 0.0)
    throw InvalidParameter("plant", "transfer function is zero");
  const Eigen::Index rel = den.size() - num.size();
  if (rel != 1) {
    throw InvalidParameter("plant", "must have relative degree one, has " + std::to_string(rel));
  }
  if (!allow_nonminimum_phase && !poly::hurwitz(num)) {
    throw InvalidParameter("plant", "is not minimum phase (a zero has Re >= 0); pass "
                                    "allow_nonminimum_phase to run it anyway");
  }
  const double kp = plant.c.dot(plant.b);
  const double kr = reference.c.dot(reference.b);
  if ((kp / kr > 0.0 ? 1 : -1) != sign) {
    throw InvalidParameter("sign", "is " + std::to_string(sign) +
                                       " but sign(k_p / k_r) of this "
                                       "plant is " +
                                       std::to_string(-sign));
  }
}

namespace detail {

Eigen::VectorXd checked_lambda(const Eigen::VectorXd& lambda, Eigen::Index n) {
  if (n == 1) {
    if (lambda.size() == 0 || (lambda.size() == 1 && lambda(0) == 1.0)) {
      return Eigen::VectorXd::Ones(1);
    }
    throw InvalidParameter("lam", "must be empty or [1] for a first-order plant (no filters)");
  }
  check::finite(lambda, "lam");
  if (lambda.size() != n) {
    throw InvalidParameter("lam", "must have degree n - 1 = " + std::to_string(n - 1) + " (" +
                                      std::to_string(n) + " coefficients), got " +
                                      std::to_string(lambda.size()) +
                                      (lambda.size() == 1 ? " coefficient" : " coefficients"));
  }
  if (lambda(0) != 1.0) throw InvalidParameter("lam", "must be monic (leading coefficient 1)");
  if (!poly::hurwitz(lambda)) throw InvalidParameter("lam", "must be Hurwitz");
  return lambda;
}

Eigen::Index checked_output_order(Eigen::Index order) {
  if (order < 1 || order > max_order) {
    throw InvalidParameter("order", "must be in 1.." + std::to_string(max_order) + ", got " +
                                        std::to_string(order));
  }
  return order;
}

}  // namespace detail
}  // namespace tmrac
