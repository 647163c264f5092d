#include "tmrac/robust.hpp"

namespace tmrac {
namespace robust {

void check(const RobustModification& r, Eigen::Index m, const Eigen::VectorXd& theta0) {
  auto nonneg = [](double v, const char* name) {
    check::finite(v, name);
    if (v < 0.0) throw InvalidParameter(name, "must be >= 0, got " + check::num(v));
  };
  nonneg(r.sigma, "sigma");
  nonneg(r.sigma0, "sigma0");
  nonneg(r.nu, "nu");
  nonneg(r.dead_zone, "dead_zone");
  nonneg(r.M0, "M0");  // inert with sigma0 = 0, judged all the same
  if (r.sigma0 > 0.0) check::positive(r.M0, "M0");
  if (std::isnan(r.ball_radius) || !(r.ball_radius > 0.0)) {
    throw InvalidParameter("theta_max",
                           "must be > 0 (inf: no ball), got " + check::num(r.ball_radius));
  }
  const bool box = r.box_lower.size() != 0 || r.box_upper.size() != 0;
  if (box) {
    check::shape(r.box_lower, m, 1, "theta_box lower");
    check::shape(r.box_upper, m, 1, "theta_box upper");
    if (r.box_lower.array().isNaN().any() || r.box_upper.array().isNaN().any() ||
        (r.box_lower.array() > r.box_upper.array()).any()) {
      throw InvalidParameter("theta_box", "needs lower <= upper in every entry, no NaN");
    }
  }
  check_in_set(r, theta0, "theta0", 0.0);
}

void check_in_set(const RobustModification& r, const Eigen::VectorXd& theta_i, const char* name,
                  double rel_tol) {
  if (theta_i.norm() > r.ball_radius * (1.0 + rel_tol)) {
    throw InvalidParameter(name, "lies outside the ball |theta_I| <= theta_max");
  }
  const bool box = r.box_lower.size() != 0 || r.box_upper.size() != 0;
  if (box && ((theta_i.array() < r.box_lower.array()).any() ||
              (theta_i.array() > r.box_upper.array()).any())) {
    throw InvalidParameter(name, "lies outside the box theta_box");
  }
}

}  // namespace robust
}  // namespace tmrac
