// A simulated linear plant x' = A x + b (u + d), y = c^T x, advanced by exact ZOH.
#pragma once

#include <Eigen/Core>

#include "tmrac/discretization.hpp"
#include "tmrac/errors.hpp"

namespace tmrac {

template <int N = Eigen::Dynamic>
class LinearPlant {
 public:
  using Vector = typename ZohSystem<N>::Vector;

  //! x0 empty means zero; c empty means no output (state feedback).
  //! Allocates; advance() does not.
  LinearPlant(const Eigen::MatrixXd& A, const Eigen::VectorXd& b, double h,
              const Eigen::VectorXd& x0 = Eigen::VectorXd(),
              const Eigen::VectorXd& c = Eigen::VectorXd())
      : zoh_(A, b, h), A_(A), b_(b), c_(checked_output(c, A.rows())), has_output_(c.size() != 0) {
    if (x0.size() != 0) {
      check::shape(x0, A.rows(), 1, "x0");
      check::finite(x0, "x0");
      x0_ = x0;
    } else {
      x0_ = Vector::Zero(A.rows());
    }
    zoh_.set_state(x0_);
  }

  //! The same plant at another compile-time order (fixed <-> dynamic).
  template <int N2>
  explicit LinearPlant(const LinearPlant<N2>& o)
      : zoh_((check::order<N>(o.order(), "plant"), o.discrete())),
        A_(o.A()),
        b_(o.b()),
        c_(o.c()),
        has_output_(o.has_output()),
        x0_(o.initial_state()) {}

  Eigen::Index order() const noexcept { return zoh_.order(); }
  const Vector& initial_state() const noexcept { return x0_; }
  const Vector& state() const noexcept { return zoh_.state(); }
  const ZohSystem<N>& discrete() const noexcept { return zoh_; }
  const Eigen::MatrixXd& A() const noexcept { return A_; }
  const Eigen::VectorXd& b() const noexcept { return b_; }
  bool has_output() const noexcept { return has_output_; }
  const Vector& c() const noexcept { return c_; }
  //! y = c^T x.
  double output() const noexcept { return c_.dot(zoh_.state()); }

  //! Input u held over one step, plus an input disturbance d.
  void advance(double u, double d = 0.0) noexcept { zoh_.advance(u + d); }
  void reset() noexcept { zoh_.set_state(x0_); }

 private:
  static Eigen::VectorXd checked_output(const Eigen::VectorXd& c, Eigen::Index n) {
    if (c.size() == 0) return Eigen::VectorXd::Zero(n);
    check::shape(c, n, 1, "c");
    check::finite(c, "c");
    return c;
  }

  ZohSystem<N> zoh_;
  Eigen::MatrixXd A_;
  Eigen::VectorXd b_;
  Vector c_;
  bool has_output_;
  Vector x0_;
};

}  // namespace tmrac
