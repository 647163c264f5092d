// A simulated linear plant x' = A x + b (u + d), advanced by exact ZOH.
#pragma once

#include <Eigen/Dense>

#include "tmrac/discretization.hpp"
#include "tmrac/errors.hpp"

namespace tmrac {

template <int N = Eigen::Dynamic>
class LinearPlant {
 public:
  using Vector = typename ZohSystem<N>::Vector;

  //! x0 empty means zero. Allocates; the step does not.
  LinearPlant(const Eigen::MatrixXd& A, const Eigen::VectorXd& b, double h,
              const Eigen::VectorXd& x0 = Eigen::VectorXd())
      : zoh_(A, b, h) {
    if (x0.size() != 0) {
      check::shape(x0, A.rows(), 1, "x0");
      check::finite(x0, "x0");
      x0_ = x0;
    } else {
      x0_ = Vector::Zero(A.rows());
    }
    zoh_.set_state(x0_);
  }

  Eigen::Index order() const noexcept { return zoh_.order(); }
  const Vector& state() const noexcept { return zoh_.state(); }
  const ZohSystem<N>& discrete() const noexcept { return zoh_; }

  //! Input u held over one step, plus an input disturbance d.
  void advance(double u, double d = 0.0) noexcept { zoh_.advance(u + d); }
  void reset() noexcept { zoh_.set_state(x0_); }

 private:
  ZohSystem<N> zoh_;
  Vector x0_;
};

}  // namespace tmrac
