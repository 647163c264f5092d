/* The paper's Example 1 from C through tmrac.h: a tube controller in a fixed-step loop with
 * a simulated plant y' = y + 0.5 u (exact ZOH from tmrac_zoh). Everything that allocates
 * happens before the loop.
 *
 *   cc -std=c99 embed_loop.c -I<prefix>/include -L<prefix>/lib -ltmrac_c -lm
 */
#include <math.h>
#include <stdio.h>
#include <tmrac/tmrac.h>

int main(void) {
  const double h = 1e-3; /* controller step [s] */
  const double A_r[1] = {-5.0}, b_r[1] = {2.0}, Q[1] = {5.0};
  const double gamma_i[4] = {9.0, 0.0, 0.0, 9.0}; /* (n+1) x (n+1), row-major */
  const double gamma_p[4] = {0.6, 0.0, 0.0, 0.6};
  const double lower[1] = {-1.0}, upper[1] = {1.0};
  const double A[1] = {1.0}, b[1] = {0.5}; /* the plant, unknown to the controller */
  double Phi[1], Gamma[1], x[1] = {0.0}, r[1] = {3.0}, u[1], uc[1], peak = 0.0;
  tmrac_parameters p;
  tmrac_controller* ctrl = NULL;
  int k, status;

  tmrac_parameters_init(&p);
  p.kind = TMRAC_STATE_FEEDBACK;
  p.n = p.nr = 1;
  p.A_r = A_r, p.B_r = b_r, p.Q = Q;
  p.dt = h;
  p.gamma_i = gamma_i, p.gamma_p = gamma_p;
  p.tube_lower = lower, p.tube_upper = upper;
  if (tmrac_create(&p, &ctrl) != TMRAC_OK) {
    fprintf(stderr, "tmrac_create: %s\n", tmrac_last_error());
    return 1;
  }
  if (tmrac_zoh(1, 1, A, b, h, Phi, Gamma) != TMRAC_OK) {
    fprintf(stderr, "tmrac_zoh: %s\n", tmrac_last_error());
    tmrac_destroy(ctrl);
    return 1;
  }
  for (k = 0; k < 10000; ++k) {
    /* Never allocates; a bad sample (status != TMRAC_STEP_OK) gives the last good u, which is
       applied all the same. */
    tmrac_step(ctrl, x, r, u, &status);
    peak = fmax(peak, fabs(u[0]));
    x[0] = Phi[0] * x[0] + Gamma[0] * u[0];
  }
  tmrac_last_uc(ctrl, uc);
  {
    /* The reference state x_r is the first entry of the saved state (tmrac.h). */
    double state[16];
    const size_t size = tmrac_state_size(ctrl);
    if (size > 16 || tmrac_get_state(ctrl, state, size) != TMRAC_OK) return 1;
    printf("tmrac %s, C API: final |e| = %.3g, peak |u| = %.4f, u_c = %.4f\n", tmrac_version(),
           fabs(x[0] - state[0]), peak, uc[0]);
    tmrac_destroy(ctrl);
    return fabs(x[0] - state[0]) < 1e-4 ? 0 : 1;
  }
}
