// Fixed-size and dynamic instantiations must compute the same closed loop.
//
// Compared bitwise (exact equality). Both instantiations get their matrices
// from the same dynamic-size setup code (zoh, solve_lyapunov, the gain
// products) and the per-step arithmetic is a handful of dot products and
// matrix-vector products of length <= 4, which Eigen evaluates in the same
// order for either storage at these sizes. If a compiler or Eigen version
// ever reassociates them differently, this test is where that shows, and
// the right fix is a stated tolerance (1e-13 relative), not silence.
#include <doctest/doctest.h>

#include <vector>

#include "test_support.hpp"

namespace {

struct Trace {
  std::vector<double> u, uc, theta_c, theta, x;
};

template <int N>
Trace run(const tt::Case& c, int steps, double amplitude) {
  tmrac::StateFeedbackTMRAC<N> ctrl(tmrac::ReferenceModel(c.A_r, c.b_r), c.p);
  tmrac::LinearPlant<N> plant(c.A, c.b, c.p.dt);
  Trace t;
  for (int k = 0; k < steps; ++k) {
    const double u = ctrl.step(plant.state(), tt::reference(k * c.p.dt, amplitude));
    REQUIRE(ctrl.status() == tmrac::StepStatus::ok);
    t.u.push_back(u);
    t.uc.push_back(ctrl.uc());
    t.theta_c.push_back(ctrl.theta_c());
    for (Eigen::Index i = 0; i < ctrl.theta().size(); ++i) t.theta.push_back(ctrl.theta()(i));
    for (Eigen::Index i = 0; i < plant.state().size(); ++i) t.x.push_back(plant.state()(i));
    plant.advance(u);
  }
  return t;
}

//! Index of the first entry that differs bitwise, or -1.
long first_difference(const std::vector<double>& a, const std::vector<double>& b) {
  if (a.size() != b.size()) return 0;
  for (std::size_t i = 0; i < a.size(); ++i)
    if (!tt::bitwise_equal(a[i], b[i])) return static_cast<long>(i);
  return -1;
}

template <int N>
void compare(const tt::Case& c, double amplitude) {
  constexpr int steps = 5000;
  const Trace fixed = run<N>(c, steps, amplitude);
  const Trace dyn = run<Eigen::Dynamic>(c, steps, amplitude);
  CHECK(fixed.u.size() == static_cast<std::size_t>(steps));
  CHECK(first_difference(fixed.u, dyn.u) == -1);
  CHECK(first_difference(fixed.uc, dyn.uc) == -1);
  CHECK(first_difference(fixed.theta_c, dyn.theta_c) == -1);
  CHECK(first_difference(fixed.theta, dyn.theta) == -1);
  CHECK(first_difference(fixed.x, dyn.x) == -1);
  // The run must exercise the tube (u_c both clamped and interior) and move
  // theta_c, or the comparison proves little.
  int clamped = 0, interior = 0;
  for (double uc : dyn.uc) (std::abs(uc) == 1.0 ? clamped : interior)++;
  CHECK(clamped > 0);
  CHECK(interior > 0);
  CHECK(dyn.theta_c.back() != dyn.theta_c.front());
}

}  // namespace

TEST_CASE("fixed vs dynamic: Example 1, StateFeedbackTMRAC<1> + LinearPlant<1>") {
  compare<1>(tt::example1(), 3.0);
  tt::Case classical = tt::example1();
  classical.p.tube = false;
  const Trace a = run<1>(classical, 2000, 3.0), b = run<Eigen::Dynamic>(classical, 2000, 3.0);
  CHECK(first_difference(a.u, b.u) == -1);
  CHECK(first_difference(a.theta, b.theta) == -1);
}

TEST_CASE("fixed vs dynamic: 3-state plant, full SPD gamma_i, StateFeedbackTMRAC<3>") {
  compare<3>(tt::three_state(), 1.0);
}
