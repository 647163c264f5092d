// Long soak: 1e8 closed-loop steps per controller (TMRAC_SOAK_STEPS overrides),
// checking that nothing drifts to non-finite values and memory does not grow.
#include <doctest/doctest.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <string>

#include "test_support.hpp"

namespace {

long soak_steps() {
  const char* env = std::getenv("TMRAC_SOAK_STEPS");
  return env ? std::atol(env) : 100000000L;
}

//! Resident set size in KiB (Linux), 0 where unknown.
long rss_kib() {
  std::ifstream status("/proc/self/status");
  std::string key;
  long value = 0;
  while (status >> key) {
    if (key == "VmRSS:") {
      status >> value;
      return value;
    }
    status.ignore(256, '\n');
  }
  return 0;
}

// Square wave of period 4 s: persistently exciting, so the gains keep moving.
double square(long k, double h) { return std::fmod(k * h, 4.0) < 2.0 ? 2.0 : -2.0; }

}  // namespace

TEST_CASE("soak: state feedback, 1e8 steps, finite and bounded, no memory growth") {
  using Eigen::MatrixXd;
  using Eigen::VectorXd;
  const double h = 1e-3;
  tmrac::StateFeedbackParameters p;
  p.dt = h;
  p.Q = MatrixXd::Constant(1, 1, 5.0);
  p.gamma_i = 9.0 * MatrixXd::Identity(2, 2);
  p.gamma_p = 0.6 * MatrixXd::Identity(2, 2);
  tmrac::StateFeedbackTMRAC<> ctrl(tmrac::ReferenceModel(MatrixXd::Constant(1, 1, -5.0),
                                                         VectorXd::Constant(1, 2.0)),
                                   p);
  tmrac::LinearPlant<> plant(MatrixXd::Constant(1, 1, 1.0), VectorXd::Constant(1, 0.5), h);
  const long steps = soak_steps();
  const long rss0 = rss_kib();
  double worst_e = 0.0, worst_u = 0.0;
  bool finite = true;
  for (long k = 0; k < steps; ++k) {
    const double u = ctrl.step(plant.state(), square(k, h));
    plant.advance(u);
    if (k % 1000 == 0) {
      finite = finite && ctrl.status() == tmrac::StepStatus::ok && std::isfinite(u) &&
               ctrl.theta_i_state().allFinite() && std::isfinite(ctrl.theta_c_state());
      if (k > steps / 2) worst_e = std::fmax(worst_e, std::fabs(ctrl.e()(0)));
      worst_u = std::fmax(worst_u, std::fabs(u));
    }
  }
  const long rss1 = rss_kib();
  std::printf("soak state feedback: %ld steps, max |e| (second half) %.3g, max |u| %.3g, "
              "RSS %ld -> %ld KiB\n",
              steps, worst_e, worst_u, rss0, rss1);
  CHECK(finite);
  CHECK(worst_e < 1e-3);  // tracking holds to the end (it converges within seconds)
  CHECK(worst_u < 100.0);
  CHECK(rss1 - rss0 < 1024);
}

TEST_CASE("soak: output feedback, 1e8 steps, finite and bounded, no memory growth") {
  const tt::OutputFeedbackCase c = tt::output_feedback2();
  const auto& ref = c.reference;
  const auto& pl = c.plant;
  const double h = c.p.dt;
  tmrac::OutputFeedbackTMRAC<> ctrl(tmrac::ReferenceModel(ref.A, ref.b, ref.c), 2, c.p);
  tmrac::LinearPlant<> plant(pl.A, pl.b, h, Eigen::VectorXd(), pl.c);
  const long steps = soak_steps();
  const long rss0 = rss_kib();
  double worst_e = 0.0, worst_u = 0.0;
  bool finite = true;
  for (long k = 0; k < steps; ++k) {
    const double u = ctrl.step(plant.output(), square(k, h));
    plant.advance(u);
    if (k % 1000 == 0) {
      finite = finite && ctrl.status() == tmrac::StepStatus::ok && std::isfinite(u) &&
               ctrl.theta_i_state().allFinite() && ctrl.x1_state().allFinite();
      if (k > steps / 2) worst_e = std::fmax(worst_e, std::fabs(ctrl.e()));
      worst_u = std::fmax(worst_u, std::fabs(u));
    }
  }
  const long rss1 = rss_kib();
  std::printf("soak output feedback: %ld steps, max |e| (second half) %.3g, max |u| %.3g, "
              "RSS %ld -> %ld KiB\n",
              steps, worst_e, worst_u, rss0, rss1);
  CHECK(finite);
  CHECK(worst_e < 2e-2);  // transients after each switch of r; about 7e-3 seen
  CHECK(worst_u < 1000.0);
  CHECK(rss1 - rss0 < 1024);
}
