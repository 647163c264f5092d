// Fixed-size and dynamic instantiations must compute the same closed loop.
//
// Criterion: per recorded signal, max_k |fixed_k - dynamic_k| <= 1e-13 *
// max_k |dynamic_k| (relative to the signal's peak over the run; entry-wise
// relative error is meaningless where u, u_c or theta cross zero).
// Not exact: Eigen evaluates small matrix-vector products (Phi x, Gamma_p eta)
// with a coefficient-wise kernel for fixed sizes and with GEMV for dynamic
// ones, which round differently (measured: 3x3 products differ in ~30% of
// random cases). The stable closed loop keeps that at ~1e-14 over 5000 steps.
#include <doctest/doctest.h>

#include <algorithm>
#include <cmath>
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

constexpr double tol = 1e-13;

//! max |a - b| / max |b|: the error relative to the signal's peak.
double peak_relative_difference(const std::vector<double>& a, const std::vector<double>& b) {
  REQUIRE(a.size() == b.size());
  double diff = 0.0, peak = 0.0;
  for (std::size_t i = 0; i < a.size(); ++i) {
    REQUIRE(std::isfinite(a[i]));
    REQUIRE(std::isfinite(b[i]));
    diff = std::max(diff, std::abs(a[i] - b[i]));
    peak = std::max(peak, std::abs(b[i]));
  }
  return peak > 0.0 ? diff / peak : diff;
}

template <int N>
void compare(const tt::Case& c, double amplitude) {
  constexpr int steps = 5000;
  const Trace fixed = run<N>(c, steps, amplitude);
  const Trace dyn = run<Eigen::Dynamic>(c, steps, amplitude);
  CHECK(fixed.u.size() == static_cast<std::size_t>(steps));
  CHECK(peak_relative_difference(fixed.u, dyn.u) <= tol);
  CHECK(peak_relative_difference(fixed.uc, dyn.uc) <= tol);
  CHECK(peak_relative_difference(fixed.theta_c, dyn.theta_c) <= tol);
  CHECK(peak_relative_difference(fixed.theta, dyn.theta) <= tol);
  CHECK(peak_relative_difference(fixed.x, dyn.x) <= tol);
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
  CHECK(peak_relative_difference(a.u, b.u) <= tol);
  CHECK(peak_relative_difference(a.theta, b.theta) <= tol);
}

TEST_CASE("fixed vs dynamic: 3-state plant, full SPD gamma_i, StateFeedbackTMRAC<3>") {
  compare<3>(tt::three_state(), 1.0);
}

namespace {

//! step(x, r) with x one of the controller's own recorded signals must read x as it
//! was at the call, as a copy of it would be read.
template <int N>
void aliased_input(const tt::Case& c) {
  const tmrac::ReferenceModel ref(c.A_r, c.b_r);
  tt::Case moved = c;
  moved.p.xr0 = Eigen::VectorXd::LinSpaced(c.A_r.rows(), 0.5, 1.5);
  tmrac::StateFeedbackTMRAC<N> own(ref, moved.p), copied(own);
  using State = typename tmrac::StateFeedbackTMRAC<N>::State;
  for (int k = 0; k < 50; ++k) {
    const double r = tt::reference(k * c.p.dt, 1.0);
    const bool use_xr = k % 2 == 0;
    const State x = use_xr ? copied.xr() : copied.e();
    const double u1 = own.step(use_xr ? own.xr() : own.e(), r);
    const double u2 = copied.step(x, r);
    REQUIRE(tt::bitwise_equal(u1, u2));
    REQUIRE(tt::bitwise_equal(own.e(), copied.e()));
    REQUIRE(tt::bitwise_equal(own.omega(), copied.omega()));
    REQUIRE(tt::bitwise_equal(own.xr_state(), copied.xr_state()));
  }
}

}  // namespace

TEST_CASE("fixed vs dynamic: an input aliasing the controller's own signals is read first") {
  aliased_input<1>(tt::example1());
  aliased_input<Eigen::Dynamic>(tt::example1());
  aliased_input<3>(tt::three_state());
  aliased_input<Eigen::Dynamic>(tt::three_state());
}
