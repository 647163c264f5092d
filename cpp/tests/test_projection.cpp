#include <doctest/doctest.h>

#include <algorithm>
#include <cmath>
#include <limits>

#include "test_support.hpp"

using Eigen::VectorXd;

namespace {

bool feasible(double theta_c, int s, double eps) { return s * (1.0 + theta_c) >= eps; }

//! Edge of the feasible set in exact arithmetic.
double boundary(int s, double eps) { return s > 0 ? eps - 1.0 : -1.0 - eps; }

//! Pi of SPEC §5 up to the last bits: feasible values pass unchanged (up to
//! tol for a differently rounded input), others land on the edge, and the
//! result is feasible in floating point.
bool projected_correctly(double in, double out, int s, double eps, double tol) {
  if (!feasible(out, s, eps)) return false;
  const double target = feasible(in, s, eps) ? in : boundary(s, eps);
  return std::abs(out - target) <= tol * (1.0 + std::abs(target));
}

struct Counts {
  int steps = 0, projected = 0, interior = 0;
};

//! One step of ctrl with plant state x; checks the invariant and the
//! theta_c update against SPEC §5, and counts how often Pi was active.
template <class Ctrl>
double checked_step(Ctrl& ctrl, const VectorXd& x, double r, double h, double gamma_c, Counts& n) {
  const int s = ctrl.sign();
  const double eps = ctrl.eps();
  const double before = ctrl.theta_c_state();
  const double u = ctrl.step(x, r);
  REQUIRE(ctrl.status() == tmrac::StepStatus::ok);
  CHECK(ctrl.theta_c() == before);  // the step uses the current theta_c
  CHECK(s * (1.0 + ctrl.theta_c()) >= eps);
  CHECK(s * (1.0 + ctrl.theta_c_state()) >= eps);
  const double unprojected = before - h * s * gamma_c * ctrl.S() * ctrl.uc();
  CHECK(projected_correctly(unprojected, ctrl.theta_c_state(), s, eps, 1e-12));
  ++n.steps;
  if (!feasible(unprojected, s, eps)) ++n.projected;
  if (s * (1.0 + ctrl.theta_c_state()) > eps) ++n.interior;
  return u;
}

}  // namespace

TEST_CASE("projection: closed loop, large gamma_c, s (1 + theta_c) >= eps, s = +1 and -1") {
  for (int s : {+1, -1}) {
    tt::Case c = tt::example1();
    c.b = s * c.b;  // theta_r* = b_r / b has sign s
    c.p.sign = s;
    c.p.gamma_c = 200.0;
    tmrac::StateFeedbackTMRAC<> ctrl(tmrac::ReferenceModel(c.A_r, c.b_r), c.p);
    tmrac::LinearPlant<> plant(c.A, c.b, c.p.dt);
    Counts n;
    for (int k = 0; k < 6000; ++k) {
      const double u = checked_step(ctrl, plant.state(), tt::reference(k * c.p.dt, 3.0), c.p.dt,
                                    c.p.gamma_c, n);
      plant.advance(u);
    }
    INFO("s = " << s << ": " << n.projected << " projected, " << n.interior << " interior");
    CHECK(n.projected > 0);
    CHECK(n.interior > 0);
    CHECK(std::abs(plant.state()(0)) < 100.0);  // the loop stayed stable
  }
}

TEST_CASE("projection: sustained error drives theta_c into its bound, s = +1 and -1") {
  // Open loop: x is held far from x_r, so S and u_c keep their signs and
  // theta_c moves monotonically from inside the feasible set to its edge.
  for (int s : {+1, -1}) {
    tt::Case c = tt::example1();
    c.p.sign = s;
    c.p.gamma_c = 10.0;
    c.p.theta_c0 = s > 0 ? 0.0 : -3.0;  // feasible, away from the edge
    tmrac::StateFeedbackTMRAC<1> ctrl(tmrac::ReferenceModel(c.A_r, c.b_r), c.p);
    Counts n;
    int first_projected = -1;
    for (int k = 0; k < 2000; ++k) {
      checked_step(ctrl, VectorXd::Constant(1, 10.0), 0.5, c.p.dt, c.p.gamma_c, n);
      if (first_projected < 0 && n.projected > 0) first_projected = k;
    }
    INFO("s = " << s << ": " << n.projected << " projected, " << n.interior
                << " interior, first projected at step " << first_projected);
    CHECK(first_projected > 0);  // started inside, then reached the edge
    CHECK(n.projected > 1000);   // and is held there by the sustained push
    CHECK(std::abs(ctrl.theta_c_state() - boundary(s, c.p.eps)) <= 1e-15);
  }
}

TEST_CASE("projection: infeasible theta_c0 is clipped into the feasible set (SPEC §5)") {
  struct Row {
    int s;
    double eps, theta_c0, expected;
  };
  // expected = theta_c0 when feasible, else the edge eps - 1 or -1 - eps
  // (to within the rounding that keeps it feasible in floating point).
  const Row rows[] = {
      {+1, 0.5, 0.0, 0.0},   {+1, 0.5, 0.3, 0.3},   {+1, 0.5, -0.5, -0.5},  {+1, 0.5, -0.9, -0.5},
      {+1, 0.5, -7.0, -0.5}, {+1, 0.2, -1.0, -0.8}, {-1, 0.5, 0.0, -1.5},   {-1, 0.5, -1.2, -1.5},
      {-1, 0.5, -1.5, -1.5}, {-1, 0.5, -3.0, -3.0}, {-1, 0.25, 2.0, -1.25},
  };
  for (const Row& row : rows) {
    INFO("s = " << row.s << ", eps = " << row.eps << ", theta_c0 = " << row.theta_c0);
    tt::Case c = tt::example1();
    c.p.sign = row.s;
    c.p.eps = row.eps;
    c.p.theta_c0 = row.theta_c0;
    tmrac::StateFeedbackTMRAC<> ctrl(tmrac::ReferenceModel(c.A_r, c.b_r), c.p);
    const double clipped = ctrl.theta_c_state();
    CHECK(projected_correctly(row.theta_c0, clipped, row.s, row.eps, 1e-15));
    CHECK(std::abs(clipped - row.expected) <= 1e-15);
    if (feasible(row.theta_c0, row.s, row.eps)) CHECK(clipped == row.theta_c0);
    CHECK(ctrl.theta_c() == clipped);
    // The first step uses the clipped value: u = v + (1 + theta_c) u_c.
    const VectorXd x = VectorXd::Constant(1, 0.4);
    ctrl.step(x, 1.0);
    CHECK(ctrl.theta_c() == clipped);
    const double g = 1.0 + clipped;
    // u_c is evaluated as -v * (1/g): within one rounding of -v/g.
    const double exact = std::clamp(-ctrl.v() / g, -1.0, 1.0);
    CHECK(std::abs(ctrl.uc() - exact) <=
          2.0 * std::numeric_limits<double>::epsilon() * std::abs(exact));
    CHECK(std::abs(ctrl.u() - (ctrl.v() + g * ctrl.uc())) <= 1e-15 * (1.0 + std::abs(ctrl.v())));
    ctrl.reset();
    CHECK(ctrl.theta_c_state() == clipped);
  }
}
