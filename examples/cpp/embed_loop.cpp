// Embedding StateFeedbackTMRAC in a fixed-step loop: the paper's Example 1.
// Everything that allocates or throws happens before the loop.
#include <tmrac/tmrac.hpp>

#include <cmath>
#include <cstdio>

int main() {
  constexpr double h = 1e-3;  // controller step [s]
  const tmrac::ReferenceModel reference((Eigen::MatrixXd(1, 1) << -5.0).finished(),
                                        (Eigen::VectorXd(1) << 2.0).finished());
  tmrac::StateFeedbackParameters p;
  p.dt = h;
  p.Q = Eigen::MatrixXd::Constant(1, 1, 5.0);
  p.gamma_i = 9.0 * Eigen::MatrixXd::Identity(2, 2);
  p.gamma_p = 0.6 * Eigen::MatrixXd::Identity(2, 2);
  p.band = {-1.0, 1.0};
  tmrac::StateFeedbackTMRAC<1> ctrl(reference, p);  // fixed order 1; <Eigen::Dynamic> also works

  // Stand-in for the real plant y' = y + 0.5 u.
  tmrac::LinearPlant<1> plant((Eigen::MatrixXd(1, 1) << 1.0).finished(),
                              (Eigen::VectorXd(1) << 0.5).finished(), h);

  double peak = 0.0;
  for (int k = 0; k < 10000; ++k) {
    const double u = ctrl.step(plant.state(), 3.0);  // never throws, never allocates
    // A bad sample (status() != ok) returns the last good u: it is applied all the same.
    peak = std::fmax(peak, std::fabs(u));
    plant.advance(u);
  }
  std::printf("final |e| = %.3g, peak |u| = %.4f, u_c = %.4f\n", std::fabs(ctrl.e()(0)), peak,
              ctrl.uc());
  return std::fabs(ctrl.e()(0)) < 1e-4 ? 0 : 1;
}
