// The C API's real-time calls allocate nothing (tmrac.h): tmrac_step, tmrac_status,
// tmrac_last_uc, tmrac_set_band, tmrac_reset and tmrac_dimensions, for every kind of
// controller: state and output feedback, MIMO, and MIMO with a basis (monomials, |x| powers
// and RBFs; one input and two); a refused (non-finite) sample and refused calls (a band for
// classical MRAC, lower > upper, a NULL argument: their messages) included.
//
// c_api.cpp is compiled into this translation unit, with EIGEN_RUNTIME_NO_MALLOC and the
// recording eigen_assert of no_malloc_guard.hpp (as the no-malloc programs of cpp/tests are built), so every
// Eigen allocation the controllers' templates make through the C API is caught; operator new
// is counted for allocations that bypass Eigen.
#include "../cpp/tests/no_malloc_guard.hpp"  // first: it configures Eigen

#include <cmath>
#include <cstdio>
#include <vector>

#include "../cpp/src/c_api.cpp"  // NOLINT: the C API itself, under the guard

namespace {

int failures = 0;

#define CHECK(cond)                                                                            \
  do {                                                                                         \
    if (!(cond)) {                                                                             \
      std::fprintf(stderr, "%s:%d: CHECK(%s) failed (%s)\n", __FILE__, __LINE__, #cond, what); \
      ++failures;                                                                              \
    }                                                                                          \
  } while (0)

std::vector<double> identity(int n, double d) {
  std::vector<double> a(static_cast<std::size_t>(n) * n, 0.0);
  for (int i = 0; i < n; ++i) a[static_cast<std::size_t>(i) * n + i] = d;
  return a;
}

//! Creates c from p (outside the no-malloc region), then steps it, moves its band, resets it
//! and reads its signals inside it; no allocation may happen there.
void check_real_time(const char* what, const tmrac_parameters& p, int nx, int m) {
  tmrac_controller* c = nullptr;
  CHECK(tmrac_create(&p, &c) == TMRAC_OK);
  if (c == nullptr) {
    std::fprintf(stderr, "%s: %s\n", what, tmrac_last_error());
    return;
  }
  double x[8] = {0}, r[4] = {0}, u[4] = {0}, uc[4] = {0}, lo[4], hi[4];
  int status = 0, kind = 0, np = 0;
  double sink = 0.0;
  nm::begin();
  for (int k = 0; k < 2000; ++k) {
    for (int i = 0; i < nx; ++i) x[i] = 0.6 * std::sin(0.003 * k + i);
    for (int j = 0; j < m; ++j) r[j] = (k / 500) % 2 ? 1.0 - 0.2 * j : -0.5;
    if (k == 700) x[0] = std::nan("");  // refused: the last good u held
    tmrac_step(c, x, r, u, &status);
    tmrac_last_uc(c, uc);
    sink += u[0] + uc[0] + tmrac_status(c);
    if (k == 1000) {
      for (int j = 0; j < m; ++j) lo[j] = -0.2, hi[j] = 0.25;
      tmrac_set_band(c, lo, hi);  // refused for classical MRAC, without allocating
    }
    if (k == 1200) {  // refused calls: lower > upper, a NULL argument (messages, no allocation)
      sink += tmrac_set_band(c, hi, lo) == TMRAC_ERROR_INVALID_ARGUMENT;
      sink += tmrac_step(c, nullptr, r, u, nullptr) == TMRAC_ERROR_INVALID_ARGUMENT;
    }
    if (k == 1500) tmrac_reset(c);
  }
  tmrac_dimensions(c, &kind, nullptr, nullptr, nullptr, &np);
  nm::end();
  CHECK(nm::eigen_failures == 0);
  CHECK(nm::new_calls == 0);
  CHECK(std::isfinite(sink) && np > 0 && tmrac_last_error()[0] != '\0');
  tmrac_destroy(c);
}

}  // namespace

int main() {
  {
    const char* what = "the guard";  // live: an Eigen allocation and a new are both seen
    nm::begin();
    Eigen::VectorXd v(16);
    int* q = new int(3);
    nm::end();
    CHECK(nm::eigen_failures > 0 && nm::new_calls == 1 && v.size() == 16);
    delete q;
  }
  tmrac_parameters p;
  {  // Example 1, a tube and robust terms
    const double A_r[1] = {-5.0}, b_r[1] = {2.0};
    const std::vector<double> gi = identity(2, 9.0), gp = identity(2, 0.6);
    tmrac_parameters_init(&p);
    p.n = p.nr = 1;
    p.A_r = A_r, p.B_r = b_r, p.gamma_i = gi.data(), p.gamma_p = gp.data();
    p.sigma = 0.01, p.theta_max = 50.0;
    check_real_time("state feedback", p, 1, 1);
    p.tube = 0;
    check_real_time("state feedback, classical", p, 1, 1);
  }
  {  // Example 2
    const double A_r[1] = {-1.0}, b_r[1] = {1.0}, c_r[1] = {1.0}, lambda[2] = {1.0, 2.0};
    const std::vector<double> gi = identity(4, 5.0), gp = identity(4, 0.5);
    tmrac_parameters_init(&p);
    p.kind = TMRAC_OUTPUT_FEEDBACK;
    p.n = 2, p.nr = 1;
    p.A_r = A_r, p.B_r = b_r, p.c_r = c_r, p.lambda = lambda;
    p.gamma_i = gi.data(), p.gamma_p = gp.data();
    check_real_time("output feedback", p, 1, 1);
  }
  // The wing rock's reference and basis phi = [1, x1, x2, |x1| x2, |x2| x2, x1^3], and two
  // Gaussians.
  const double A_r4[4] = {0.0, 1.0, -4.0, -2.0}, B_r4[2] = {0.0, 4.0}, B4[2] = {0.0, 1.0};
  const int powers[10] = {1, 0, 0, 1, 0, 1, 0, 1, 3, 0};
  const int abs_powers[10] = {0, 0, 0, 0, 1, 0, 0, 1, 0, 0};
  const double centers[4] = {0.5, -0.2, -1.0, 0.3}, sigmas[2] = {0.7, 1.3}, u_max4[1] = {4.0};
  for (int basis = 0; basis < 3; ++basis) {  // none, monomials, monomials and RBFs
    const int q = basis == 0 ? 0 : (basis == 1 ? 6 : 8);
    const std::vector<double> gi = identity(2 + q + 1, 10.0), gp = identity(2 + q + 1, 0.5);
    tmrac_parameters_init(&p);
    p.kind = TMRAC_MIMO_STATE_FEEDBACK;
    p.n = p.nr = 2, p.m = 1;
    p.A_r = A_r4, p.B_r = B_r4, p.B = B4;
    p.gamma_i = gi.data(), p.gamma_p = gp.data();
    p.u_max = u_max4, p.dead_zone = 1e-3;  // hedged
    if (basis > 0) {
      p.basis.constant = 1, p.basis.monomials = 5;
      p.basis.powers = powers, p.basis.abs_powers = abs_powers;
    }
    if (basis > 1) p.basis.rbfs = 2, p.basis.centers = centers, p.basis.sigmas = sigmas;
    const char* names[3] = {"MIMO m = 1", "basis, m = 1", "basis with RBFs, m = 1"};
    check_real_time(names[basis], p, 2, 1);
    p.tube = 0;
    check_real_time(names[basis], p, 2, 1);
  }
  {  // two inputs with the basis, an objective with R_rate
    const double A_r[4] = {-2.0, 0.5, 0.0, -3.0}, B_r[4] = {2.0, 0.0, 0.0, 3.0};
    const double R_rate[4] = {0.2, 0.0, 0.0, 0.2};
    const std::vector<double> gi = identity(12, 5.0), gp = identity(12, 0.2);
    tmrac_parameters_init(&p);
    p.kind = TMRAC_MIMO_STATE_FEEDBACK;
    p.n = p.nr = 2, p.m = 2;
    p.A_r = A_r, p.B_r = B_r, p.gamma_i = gi.data(), p.gamma_p = gp.data();
    p.R_rate = R_rate;
    p.basis.constant = 1, p.basis.monomials = 5;
    p.basis.powers = powers, p.basis.abs_powers = abs_powers;
    p.basis.rbfs = 2, p.basis.centers = centers, p.basis.sigmas = sigmas;
    check_real_time("basis with RBFs, m = 2", p, 2, 2);
  }
  if (failures) {
    std::fprintf(stderr, "%d check(s) failed\n", failures);
    return 1;
  }
  std::printf("C API no-malloc: all checks passed\n");
  return 0;
}
