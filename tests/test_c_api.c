/* Checks of the C API (tmrac.h), in C99: errors as codes with messages naming the parameter,
 * the step's statuses, the band, reset, the saved state (bit-for-bit continuation, refusal of
 * a state that does not fit), the three controller kinds on the examples' setups, tmrac_zoh;
 * basis functions (SPEC §11): their fields' errors, sizes, the first step's u = Theta_0^T
 * [x; phi(x); r] against phi written out here, the saved state, the wing-rock closed loop. */
#include <math.h>
#include <stdio.h>
#include <string.h>
#include <tmrac/tmrac.h>

static int failures = 0;

#define CHECK(cond)                                                            \
  do {                                                                         \
    if (!(cond)) {                                                             \
      fprintf(stderr, "%s:%d: CHECK(%s) failed\n", __FILE__, __LINE__, #cond); \
      ++failures;                                                              \
    }                                                                          \
  } while (0)

/* The last error names `what`. */
static int names(const char* what) { return strstr(tmrac_last_error(), what) != NULL; }

static const double A_r1[1] = {-5.0}, b_r1[1] = {2.0}, Q1[1] = {5.0};
static const double gi1[4] = {9.0, 0.0, 0.0, 9.0}, gp1[4] = {0.6, 0.0, 0.0, 0.6};

/* Example 1 (SPEC §6). */
static void example1(tmrac_parameters* p) {
  tmrac_parameters_init(p);
  p->kind = TMRAC_STATE_FEEDBACK;
  p->n = p->nr = 1;
  p->A_r = A_r1, p->B_r = b_r1, p->Q = Q1;
  p->gamma_i = gi1, p->gamma_p = gp1;
}

static void test_errors(void) {
  tmrac_parameters p;
  tmrac_controller* c = (tmrac_controller*)1;
  const double unstable[1] = {1.0}, not_spd[4] = {1.0, 0.0, 0.0, -1.0};

  CHECK(tmrac_create(NULL, &c) == TMRAC_ERROR_INVALID_ARGUMENT && c == NULL);
  CHECK(tmrac_create(&p, NULL) == TMRAC_ERROR_INVALID_ARGUMENT);

  example1(&p);
  p.kind = 7;
  CHECK(tmrac_create(&p, &c) == TMRAC_ERROR_INVALID_PARAMETER && c == NULL && names("kind"));
  example1(&p);
  p.n = 0;
  CHECK(tmrac_create(&p, &c) == TMRAC_ERROR_INVALID_PARAMETER && names("n:"));
  example1(&p);
  p.A_r = NULL;
  CHECK(tmrac_create(&p, &c) == TMRAC_ERROR_INVALID_PARAMETER && names("A_r"));
  example1(&p);
  p.A_r = unstable;
  CHECK(tmrac_create(&p, &c) == TMRAC_ERROR_INVALID_PARAMETER && names("A_r"));
  example1(&p);
  p.gamma_i = not_spd;
  CHECK(tmrac_create(&p, &c) == TMRAC_ERROR_INVALID_PARAMETER && names("gamma_i"));
  example1(&p);
  p.eps = 0.0;
  CHECK(tmrac_create(&p, &c) == TMRAC_ERROR_INVALID_PARAMETER && names("eps"));
  example1(&p);
  p.dt = -1.0;
  CHECK(tmrac_create(&p, &c) == TMRAC_ERROR_INVALID_PARAMETER && names("dt"));
  example1(&p);
  p.m = 2;
  CHECK(tmrac_create(&p, &c) == TMRAC_ERROR_INVALID_PARAMETER && names("m:"));
  example1(&p);
  p.theta_box_lower = gi1; /* one corner only */
  CHECK(tmrac_create(&p, &c) == TMRAC_ERROR_INVALID_PARAMETER && names("theta_box"));

  /* NULL handles: codes, never a crash. */
  CHECK(tmrac_step(NULL, gi1, gi1, (double*)gi1, NULL) == TMRAC_ERROR_INVALID_ARGUMENT);
  CHECK(tmrac_status(NULL) == -1);
  CHECK(tmrac_state_size(NULL) == 0);
  CHECK(tmrac_reset(NULL) == TMRAC_ERROR_INVALID_ARGUMENT);
  tmrac_destroy(NULL);
}

static void test_step_band_reset(void) {
  tmrac_parameters p;
  tmrac_controller *c = NULL, *fresh = NULL;
  double x[1] = {0.0}, r[1] = {3.0}, u[1] = {0.0}, uc[1], u_fresh[1];
  const double lo[1] = {-0.5}, hi[1] = {0.5}, bad_lo[1] = {1.0}, bad_hi[1] = {0.0};
  int status = -1, k, n, m, nr, np, kind;

  example1(&p);
  CHECK(tmrac_create(&p, &c) == TMRAC_OK && c != NULL);
  CHECK(tmrac_dimensions(c, &kind, &n, &m, &nr, &np) == TMRAC_OK);
  CHECK(kind == TMRAC_STATE_FEEDBACK && n == 1 && m == 1 && nr == 1 && np == 2);
  CHECK(tmrac_status(c) == TMRAC_STEP_OK);

  CHECK(tmrac_step(c, x, r, u, &status) == TMRAC_OK && status == TMRAC_STEP_OK);
  /* First step from zero states: v = 0, u_c = clamp(0) = 0, u = 0. */
  CHECK(u[0] == 0.0);
  x[0] = 2.0; /* far enough from x_r that u_c cannot cancel v: u != 0 */
  CHECK(tmrac_step(c, x, r, u, &status) == TMRAC_OK && status == TMRAC_STEP_OK);
  CHECK(u[0] != 0.0);
  {
    const double held = u[0];
    x[0] = NAN;
    CHECK(tmrac_step(c, x, r, u, &status) == TMRAC_OK && status == TMRAC_STEP_INVALID_INPUT);
    CHECK(u[0] == held && tmrac_status(c) == TMRAC_STEP_INVALID_INPUT);
    x[0] = 0.1;
  }

  /* The band: an invalid one refused and the old one kept; a valid one bounds u_c. */
  CHECK(tmrac_set_band(c, bad_lo, bad_hi) == TMRAC_ERROR_INVALID_ARGUMENT && names("band"));
  CHECK(tmrac_set_band(c, lo, hi) == TMRAC_OK);
  for (k = 0; k < 100; ++k) tmrac_step(c, x, r, u, NULL);
  CHECK(tmrac_last_uc(c, uc) == TMRAC_OK && fabs(uc[0]) <= 0.5);

  /* reset: the adapted state as built (the band stays as set), step for step. */
  CHECK(tmrac_reset(c) == TMRAC_OK);
  CHECK(tmrac_create(&p, &fresh) == TMRAC_OK && tmrac_set_band(fresh, lo, hi) == TMRAC_OK);
  for (k = 0; k < 50; ++k) {
    x[0] = 0.01 * k;
    tmrac_step(c, x, r, u, NULL);
    tmrac_step(fresh, x, r, u_fresh, NULL);
    CHECK(u[0] == u_fresh[0]);
  }
  tmrac_destroy(fresh);
  tmrac_destroy(c);

  /* Classical MRAC has no band to move. */
  example1(&p);
  p.tube = 0;
  CHECK(tmrac_create(&p, &c) == TMRAC_OK);
  CHECK(tmrac_set_band(c, lo, hi) == TMRAC_ERROR_INVALID_ARGUMENT && names("classical"));
  tmrac_step(c, x, r, u, NULL);
  CHECK(tmrac_last_uc(c, uc) == TMRAC_OK && uc[0] == 0.0);
  tmrac_destroy(c);
}

/* Saves a running controller's state, restores it into a second one built alike, and checks
 * that both continue bit for bit; then a misfit state is refused and changes nothing. */
static void check_state_roundtrip(const tmrac_parameters* p, int nx, int m, size_t expected) {
  tmrac_controller *a = NULL, *b = NULL;
  double x[8] = {0}, r[4] = {0}, ua[4], ub[4], state[256], again[256];
  size_t size, i;
  int k, j;

  CHECK(tmrac_create(p, &a) == TMRAC_OK && tmrac_create(p, &b) == TMRAC_OK);
  if (a == NULL || b == NULL) return;
  size = tmrac_state_size(a);
  CHECK(size == expected && size <= 256);
  for (k = 0; k < 300; ++k) {
    for (j = 0; j < nx; ++j) x[j] = 0.3 * sin(0.01 * k + j);
    for (j = 0; j < m; ++j) r[j] = j % 2 ? -1.0 : 1.0;
    tmrac_step(a, x, r, ua, NULL);
  }
  CHECK(tmrac_get_state(a, state, size) == TMRAC_OK);
  CHECK(tmrac_get_state(a, state, size + 1) == TMRAC_ERROR_INVALID_ARGUMENT);
  CHECK(tmrac_set_state(b, state, size) == TMRAC_OK);
  CHECK(tmrac_get_state(b, again, size) == TMRAC_OK);
  CHECK(memcmp(state, again, size * sizeof(double)) == 0);
  for (k = 300; k < 600; ++k) {
    for (j = 0; j < nx; ++j) x[j] = 0.3 * sin(0.01 * k + j);
    tmrac_step(a, x, r, ua, NULL);
    tmrac_step(b, x, r, ub, NULL);
    for (j = 0; j < m; ++j) CHECK(ua[j] == ub[j]);
  }
  /* A non-finite entry: refused by name, b unchanged (still in step with a). */
  CHECK(tmrac_get_state(a, state, size) == TMRAC_OK);
  for (i = 0; i < size; ++i) again[i] = state[i];
  again[0] = NAN;
  CHECK(tmrac_set_state(b, again, size) == TMRAC_ERROR_INVALID_PARAMETER && names("state.xr"));
  CHECK(tmrac_set_state(b, state, size - 1) == TMRAC_ERROR_INVALID_ARGUMENT);
  tmrac_step(a, x, r, ua, NULL);
  tmrac_step(b, x, r, ub, NULL);
  for (j = 0; j < m; ++j) CHECK(ua[j] == ub[j]);
  tmrac_destroy(a);
  tmrac_destroy(b);
}

static void test_state(void) {
  tmrac_parameters p;
  tmrac_controller* c = NULL;
  double state[8];
  /* Example 2's reference 1/(s + 1) and lambda = s + 2 (SPEC §7). */
  const double A_r2[1] = {-1.0}, b_r2[1] = {1.0}, c_r2[1] = {1.0}, lambda[2] = {1.0, 2.0};
  double gi2[16] = {0}, gp2[16] = {0};
  /* Example 3 (SPEC §9). */
  const double A_r3[16] = {0, 1, 0, 0, -4, -3.2, 0, 0, 0, 0, 0, 1, 0, 0, -4, -3.2};
  const double B3[8] = {0, 0, 1, 0, 0, 0, 0, 1}, B_r3[8] = {0, 0, 4, 0, 0, 0, 0, 4};
  const double lo3[2] = {-0.5, -0.5}, hi3[2] = {0.5, 0.5};
  double gi3[36] = {0}, gp3[36] = {0};
  int i;

  example1(&p);
  check_state_roundtrip(&p, 1, 1, 1 + 2 + 1 + 1 + 2);

  /* theta_c outside the projection set s (1 + theta_c) >= eps. */
  CHECK(tmrac_create(&p, &c) == TMRAC_OK);
  CHECK(tmrac_get_state(c, state, 7) == TMRAC_OK);
  state[3] = -0.9; /* 1 + theta_c = 0.1 < eps = 0.5 */
  CHECK(tmrac_set_state(c, state, 7) == TMRAC_ERROR_INVALID_PARAMETER && names("state.theta_c"));
  tmrac_destroy(c);

  for (i = 0; i < 4; ++i) gi2[5 * i] = 5.0, gp2[5 * i] = 0.5;
  tmrac_parameters_init(&p);
  p.kind = TMRAC_OUTPUT_FEEDBACK;
  p.n = 2, p.nr = 1;
  p.A_r = A_r2, p.B_r = b_r2, p.c_r = c_r2, p.lambda = lambda;
  p.gamma_i = gi2, p.gamma_p = gp2;
  check_state_roundtrip(&p, 1, 1, 1 + 4 + 1 + 1 + 1 + 1 + 2);
  p.c_r = NULL;
  CHECK(tmrac_create(&p, &c) == TMRAC_ERROR_INVALID_PARAMETER && names("c_r"));

  for (i = 0; i < 6; ++i) gi3[7 * i] = 10.0, gp3[7 * i] = 1.0;
  tmrac_parameters_init(&p);
  p.kind = TMRAC_MIMO_STATE_FEEDBACK;
  p.n = p.nr = 4, p.m = 2;
  p.A_r = A_r3, p.B_r = B_r3, p.B = B3;
  p.gamma_i = gi3, p.gamma_p = gp3;
  p.tube_lower = lo3, p.tube_upper = hi3;
  check_state_roundtrip(&p, 4, 2, 4 + 12 + 4 + 2 + 2 + 2);
  p.theta_c0 = 0.1;
  CHECK(tmrac_create(&p, &c) == TMRAC_ERROR_INVALID_PARAMETER && names("theta_c0"));
}

/* The closed loops of Examples 2 and 3 (plants by tmrac_zoh) track their reference models. */
static void test_closed_loops(void) {
  tmrac_parameters p;
  tmrac_controller* c = NULL;
  double state[64];
  int k, i, j;
  {
    /* Example 2: y = (s + 3)/(s^2 + 3 s - 10) u, controllable canonical form. */
    const double A[4] = {-3.0, 10.0, 1.0, 0.0}, b[2] = {1.0, 0.0}, cy[2] = {1.0, 3.0};
    const double A_r[1] = {-1.0}, b_r[1] = {1.0}, c_r[1] = {1.0}, lambda[2] = {1.0, 2.0};
    double gi[16] = {0}, gp[16] = {0}, Phi[4], Gamma[2], x[2] = {0, 0}, y, r = -2.0, u, nx[2];
    for (i = 0; i < 4; ++i) gi[5 * i] = 5.0, gp[5 * i] = 0.5;
    tmrac_parameters_init(&p);
    p.kind = TMRAC_OUTPUT_FEEDBACK;
    p.n = 2, p.nr = 1;
    p.A_r = A_r, p.B_r = b_r, p.c_r = c_r, p.lambda = lambda;
    p.gamma_i = gi, p.gamma_p = gp;
    CHECK(tmrac_create(&p, &c) == TMRAC_OK);
    CHECK(tmrac_zoh(2, 1, A, b, 1e-3, Phi, Gamma) == TMRAC_OK);
    for (k = 0; k < 20000; ++k) {
      y = cy[0] * x[0] + cy[1] * x[1];
      tmrac_step(c, &y, &r, &u, NULL);
      for (i = 0; i < 2; ++i) nx[i] = Phi[2 * i] * x[0] + Phi[2 * i + 1] * x[1] + Gamma[i] * u;
      x[0] = nx[0], x[1] = nx[1];
    }
    y = cy[0] * x[0] + cy[1] * x[1];
    CHECK(tmrac_get_state(c, state, tmrac_state_size(c)) == TMRAC_OK);
    CHECK(fabs(y - state[0]) < 1e-3); /* y - y_r, c_r = 1 */
    tmrac_destroy(c);
  }
  {
    /* Example 3, r = [1, -1]: plant x' = A x + B diag(0.6, 0.8) u. */
    const double A[16] = {0, 1, 0, 0, 1, -0.2, 0.5, 0, 0, 0, 0, 1, 0.5, 0, -2, -0.1};
    const double BL[8] = {0, 0, 0.6, 0, 0, 0, 0, 0.8};
    const double A_r[16] = {0, 1, 0, 0, -4, -3.2, 0, 0, 0, 0, 0, 1, 0, 0, -4, -3.2};
    const double B[8] = {0, 0, 1, 0, 0, 0, 0, 1}, B_r[8] = {0, 0, 4, 0, 0, 0, 0, 4};
    const double lo[2] = {-0.5, -0.5}, hi[2] = {0.5, 0.5};
    double gi[36] = {0}, gp[36] = {0}, Phi[16], Gamma[8], x[4] = {0}, nx[4], r[2] = {1, -1}, u[2];
    double err = 0.0;
    for (i = 0; i < 6; ++i) gi[7 * i] = 10.0, gp[7 * i] = 1.0;
    tmrac_parameters_init(&p);
    p.kind = TMRAC_MIMO_STATE_FEEDBACK;
    p.n = p.nr = 4, p.m = 2;
    p.A_r = A_r, p.B_r = B_r, p.B = B;
    p.gamma_i = gi, p.gamma_p = gp;
    p.tube_lower = lo, p.tube_upper = hi;
    CHECK(tmrac_create(&p, &c) == TMRAC_OK);
    CHECK(tmrac_zoh(4, 2, A, BL, 1e-3, Phi, Gamma) == TMRAC_OK);
    for (k = 0; k < 20000; ++k) {
      tmrac_step(c, x, r, u, NULL);
      CHECK(tmrac_status(c) == TMRAC_STEP_OK);
      for (i = 0; i < 4; ++i) {
        nx[i] = Gamma[2 * i] * u[0] + Gamma[2 * i + 1] * u[1];
        for (j = 0; j < 4; ++j) nx[i] += Phi[4 * i + j] * x[j];
      }
      for (i = 0; i < 4; ++i) x[i] = nx[i];
    }
    CHECK(tmrac_get_state(c, state, tmrac_state_size(c)) == TMRAC_OK);
    for (i = 0; i < 4; ++i) err = fmax(err, fabs(x[i] - state[i]));
    CHECK(err < 1e-2);
    tmrac_destroy(c);
  }
}

/* Example 4's basis phi(x) = [1, x1, x2, |x1| x2, |x2| x2, x1^3] (SPEC §11). */
static const int wr_powers[10] = {1, 0, 0, 1, 0, 1, 0, 1, 3, 0};
static const int wr_abs_powers[10] = {0, 0, 0, 0, 1, 0, 0, 1, 0, 0};

/* Example 4's controller (tmrac.examples): A_r = [[0, 1], [-4, -2]], B_r = [0; 4], B = [0; 1],
 * Q = I, Gamma_I = 10 I, Gamma_p = 0.5 I (9 x 9), band +-0.3; gi, gp: 81 entries. */
static void example4(tmrac_parameters* p, double* gi, double* gp, int basis) {
  static const double A_r[4] = {0.0, 1.0, -4.0, -2.0}, B_r[2] = {0.0, 4.0}, B[2] = {0.0, 1.0};
  static const double lo[1] = {-0.3}, hi[1] = {0.3};
  const int np = basis ? 9 : 3;
  int i;
  for (i = 0; i < np * np; ++i) gi[i] = gp[i] = 0.0;
  for (i = 0; i < np; ++i) gi[(np + 1) * i] = 10.0, gp[(np + 1) * i] = 0.5;
  tmrac_parameters_init(p);
  p->kind = TMRAC_MIMO_STATE_FEEDBACK;
  p->n = p->nr = 2, p->m = 1;
  p->A_r = A_r, p->B_r = B_r, p->B = B;
  p->gamma_i = gi, p->gamma_p = gp;
  p->tube_lower = lo, p->tube_upper = hi;
  if (basis) {
    p->basis.constant = 1;
    p->basis.monomials = 5;
    p->basis.powers = wr_powers, p->basis.abs_powers = wr_abs_powers;
  }
}

static void test_basis_errors(void) {
  tmrac_parameters p;
  tmrac_controller* c = (tmrac_controller*)1;
  double gi[81], gp[81];
  const int negative[10] = {1, 0, 0, 1, 0, 1, 0, 1, -3, 0}, huge[10] = {65, 0};
  const double centers[2] = {0.0, 0.0}, sigma_bad[1] = {-1.0}, sigma[1] = {1.0};

  example4(&p, gi, gp, 1);
  p.kind = TMRAC_STATE_FEEDBACK;
  CHECK(tmrac_create(&p, &c) == TMRAC_ERROR_INVALID_PARAMETER && c == NULL &&
        names("basis: needs kind"));
  example4(&p, gi, gp, 1);
  p.basis.monomials = -1;
  CHECK(tmrac_create(&p, &c) == TMRAC_ERROR_INVALID_PARAMETER && names("basis.monomials"));
  example4(&p, gi, gp, 1);
  p.basis.powers = NULL;
  CHECK(tmrac_create(&p, &c) == TMRAC_ERROR_INVALID_PARAMETER && names("basis.powers"));
  example4(&p, gi, gp, 1);
  p.basis.monomials = 0; /* arrays without their count */
  CHECK(tmrac_create(&p, &c) == TMRAC_ERROR_INVALID_PARAMETER && names("basis.powers"));
  example4(&p, gi, gp, 1);
  p.basis.monomials = 0, p.basis.powers = NULL;
  CHECK(tmrac_create(&p, &c) == TMRAC_ERROR_INVALID_PARAMETER && names("basis.abs_powers"));
  example4(&p, gi, gp, 1);
  p.basis.powers = negative;
  CHECK(tmrac_create(&p, &c) == TMRAC_ERROR_INVALID_PARAMETER && names("basis.monomials"));
  example4(&p, gi, gp, 1);
  p.basis.monomials = 1, p.basis.constant = 0, p.basis.powers = huge, p.basis.abs_powers = NULL;
  CHECK(tmrac_create(&p, &c) == TMRAC_ERROR_INVALID_PARAMETER && names("basis.monomials"));
  example4(&p, gi, gp, 1);
  p.basis.rbfs = -2;
  CHECK(tmrac_create(&p, &c) == TMRAC_ERROR_INVALID_PARAMETER && names("basis.rbfs"));
  p.basis.rbfs = 2000000; /* past 10^6: refused before any array is read */
  CHECK(tmrac_create(&p, &c) == TMRAC_ERROR_INVALID_PARAMETER && names("basis.rbfs"));
  example4(&p, gi, gp, 1);
  p.basis.rbfs = 1, p.basis.sigmas = sigma;
  CHECK(tmrac_create(&p, &c) == TMRAC_ERROR_INVALID_PARAMETER && names("basis.centers"));
  p.basis.centers = centers, p.basis.sigmas = NULL;
  CHECK(tmrac_create(&p, &c) == TMRAC_ERROR_INVALID_PARAMETER && names("basis.sigmas"));
  p.basis.sigmas = sigma_bad;
  CHECK(tmrac_create(&p, &c) == TMRAC_ERROR_INVALID_PARAMETER && names("basis.rbf"));
  example4(&p, gi, gp, 1);
  p.basis.sigmas = sigma; /* widths without their count */
  CHECK(tmrac_create(&p, &c) == TMRAC_ERROR_INVALID_PARAMETER && names("basis.sigmas"));
  /* Output feedback takes no basis. */
  tmrac_parameters_init(&p);
  p.kind = TMRAC_OUTPUT_FEEDBACK;
  p.basis.constant = 1;
  p.n = 1, p.nr = 1;
  CHECK(tmrac_create(&p, &c) == TMRAC_ERROR_INVALID_PARAMETER && names("basis: needs kind"));
}

/* phi(x) for Example 4's monomials and two Gaussians, from its formula. */
static int mixed_phi(const double* x, double* phi) {
  static const double cx[2][2] = {{0.5, -0.2}, {-1.0, 0.3}}, sg[2] = {0.7, 1.3};
  int k = 0, j;
  phi[k++] = 1.0;
  phi[k++] = x[0];
  phi[k++] = x[1];
  phi[k++] = fabs(x[0]) * x[1];
  phi[k++] = fabs(x[1]) * x[1];
  phi[k++] = x[0] * x[0] * x[0];
  for (j = 0; j < 2; ++j) {
    const double d0 = x[0] - cx[j][0], d1 = x[1] - cx[j][1];
    phi[k++] = exp(-(d0 * d0 + d1 * d1) / (2.0 * sg[j] * sg[j]));
  }
  return k;
}

static void test_basis(void) {
  static const double centers[4] = {0.5, -0.2, -1.0, 0.3}, sigmas[2] = {0.7, 1.3};
  tmrac_parameters p;
  tmrac_controller *c = NULL, *d = NULL;
  double gi[144], gp[144], theta0[11], x[2], r[1], u[1], ud[1], phi[8], omega[11], want;
  int kind, n, m, nr, np, k, i, j;

  example4(&p, gi, gp, 1);
  CHECK(tmrac_create(&p, &c) == TMRAC_OK && c != NULL);
  CHECK(tmrac_dimensions(c, &kind, &n, &m, &nr, &np) == TMRAC_OK);
  CHECK(kind == TMRAC_MIMO_STATE_FEEDBACK && n == 2 && m == 1 && nr == 2 && np == 2 + 6 + 1);
  CHECK(tmrac_state_size(c) == 2 + 9 + 1 + 3);
  tmrac_destroy(c);
  check_state_roundtrip(&p, 2, 1, 2 + 9 + 1 + 3);

  /* Classical MRAC, Gamma_p = 0: the first step's u is Theta_0^T omega, omega = [x; phi(x);
   * r], at any x after a reset. Monomials with |x| powers and two Gaussians (p = 8). */
  example4(&p, gi, gp, 1);
  for (i = 0; i < 121; ++i) gi[i] = gp[i] = 0.0;
  for (i = 0; i < 11; ++i) gi[12 * i] = 1.0, theta0[i] = 0.3 * cos(1.7 * i + 0.2);
  p.tube = 0;
  p.gamma_p = NULL, p.theta0 = theta0;
  p.basis.rbfs = 2, p.basis.centers = centers, p.basis.sigmas = sigmas;
  CHECK(tmrac_create(&p, &c) == TMRAC_OK);
  CHECK(tmrac_dimensions(c, NULL, NULL, NULL, NULL, &np) == TMRAC_OK && np == 11);
  for (k = 0; k < 50; ++k) {
    x[0] = 1.5 * sin(0.37 * k), x[1] = -1.2 * cos(0.23 * k + 1.0), r[0] = 0.1 * k - 2.0;
    CHECK(tmrac_reset(c) == TMRAC_OK);
    CHECK(tmrac_step(c, x, r, u, NULL) == TMRAC_OK && tmrac_status(c) == TMRAC_STEP_OK);
    omega[0] = x[0], omega[1] = x[1];
    CHECK(mixed_phi(x, phi) == 8);
    for (j = 0; j < 8; ++j) omega[2 + j] = phi[j];
    omega[10] = r[0];
    want = 0.0;
    for (j = 0; j < 11; ++j) want += theta0[j] * omega[j];
    CHECK(fabs(u[0] - want) <= 1e-13 * (1.0 + fabs(want)));
  }
  tmrac_destroy(c);

  /* Two inputs: the same basis, Theta_0 ((2 + 8 + 2) x 2, row-major), the first step's u. */
  {
    static const double A_r[4] = {-2.0, 0.5, 0.0, -3.0}, B_r[4] = {2.0, 0.0, 0.0, 3.0};
    double th2[24], u2[2], r2[2];
    tmrac_parameters_init(&p);
    p.kind = TMRAC_MIMO_STATE_FEEDBACK;
    p.n = p.nr = 2, p.m = 2;
    p.A_r = A_r, p.B_r = B_r;
    for (i = 0; i < 144; ++i) gi[i] = 0.0;
    for (i = 0; i < 12; ++i) gi[13 * i] = 1.0;
    p.gamma_i = gi;
    p.tube = 0;
    for (i = 0; i < 24; ++i) th2[i] = 0.2 * sin(0.9 * i + 0.4);
    p.theta0 = th2;
    p.basis.constant = 1, p.basis.monomials = 5;
    p.basis.powers = wr_powers, p.basis.abs_powers = wr_abs_powers;
    p.basis.rbfs = 2, p.basis.centers = centers, p.basis.sigmas = sigmas;
    CHECK(tmrac_create(&p, &c) == TMRAC_OK);
    CHECK(tmrac_dimensions(c, NULL, NULL, NULL, NULL, &np) == TMRAC_OK && np == 2 + 8 + 2);
    x[0] = 0.8, x[1] = -0.6, r2[0] = 1.0, r2[1] = -0.5;
    CHECK(tmrac_step(c, x, r2, u2, NULL) == TMRAC_OK);
    mixed_phi(x, phi);
    for (j = 0; j < 2; ++j) {
      double w = th2[0 * 2 + j] * x[0] + th2[1 * 2 + j] * x[1];
      for (i = 0; i < 8; ++i) w += th2[(2 + i) * 2 + j] * phi[i];
      w += th2[10 * 2 + j] * r2[0] + th2[11 * 2 + j] * r2[1];
      CHECK(fabs(u2[j] - w) <= 1e-13 * (1.0 + fabs(w)));
    }
    tmrac_destroy(c);
  }

  /* Example 4's closed loop (the wing-rock plant by RK4, 10 substeps): the basis tracks x_r
   * closer than the linear regressor, and two controllers built alike step bit for bit. */
  {
    const double W[6] = {0.8, 0.2314, 0.6918, -0.6245, 0.0095, 0.0214}; /* L_delta W* */
    double err[2] = {0.0, 0.0}, state[32];
    int basis;
    for (basis = 1; basis >= 0; --basis) {
      double xp[2] = {0.5, 0.0};
      example4(&p, gi, gp, basis);
      CHECK(tmrac_create(&p, &c) == TMRAC_OK && tmrac_create(&p, &d) == TMRAC_OK);
      for (k = 0; k < 30000; ++k) {
        const double h = 1e-4;
        int s;
        r[0] = k < 5000 ? 0.0 : (k < 15000 ? 1.0 : (k < 25000 ? -1.0 : 0.0));
        tmrac_step(c, xp, r, u, NULL);
        tmrac_step(d, xp, r, ud, NULL);
        CHECK(u[0] == ud[0] && tmrac_status(c) == TMRAC_STEP_OK);
        for (s = 0; s < 10; ++s) { /* x1' = x2, x2' = W^T phi(x) + 3 u */
          double k1[2], k2[2], k3[2], k4[2], y[2], ph[8];
          double* ks[4] = {k1, k2, k3, k4};
          const double a[4] = {0.0, 0.5 * h, 0.5 * h, h};
          int st, e;
          for (st = 0; st < 4; ++st) {
            for (e = 0; e < 2; ++e) y[e] = xp[e] + (st ? a[st] * ks[st - 1][e] : 0.0);
            mixed_phi(y, ph);
            ks[st][0] = y[1];
            ks[st][1] = 3.0 * u[0];
            for (e = 0; e < 6; ++e) ks[st][1] += W[e] * ph[e];
          }
          for (e = 0; e < 2; ++e) xp[e] += h / 6.0 * (k1[e] + 2.0 * k2[e] + 2.0 * k3[e] + k4[e]);
        }
        if (k >= 5000) {
          CHECK(tmrac_get_state(c, state, tmrac_state_size(c)) == TMRAC_OK);
          err[basis] = fmax(err[basis], fabs(xp[0] - state[0])); /* x_1 - x_r,1 */
        }
      }
      tmrac_destroy(c);
      tmrac_destroy(d);
    }
    CHECK(err[1] < 0.15 && err[1] < 0.5 * err[0]);
    printf("wing rock: max |x_1 - x_r,1| from 5 s: %.3g with the basis, %.3g without\n", err[1],
           err[0]);
  }
}

static void test_zoh(void) {
  const double a[1] = {1.0}, b[1] = {0.5}, h = 1e-3;
  double Phi[1], Gamma[1];
  CHECK(tmrac_zoh(1, 1, a, b, h, Phi, Gamma) == TMRAC_OK);
  CHECK(fabs(Phi[0] - exp(h)) < 1e-15);
  CHECK(fabs(Gamma[0] - 0.5 * expm1(h)) < 1e-15);
  CHECK(tmrac_zoh(0, 1, a, b, h, Phi, Gamma) == TMRAC_ERROR_INVALID_ARGUMENT);
  CHECK(tmrac_zoh(1, 1, a, b, -h, Phi, Gamma) == TMRAC_ERROR_INVALID_PARAMETER && names("dt"));
}

int main(void) {
  CHECK(strlen(tmrac_version()) > 0);
  test_errors();
  test_step_band_reset();
  test_state();
  test_closed_loops();
  test_basis_errors();
  test_basis();
  test_zoh();
  if (failures) {
    fprintf(stderr, "%d check(s) failed\n", failures);
    return 1;
  }
  printf("C API: all checks passed\n");
  return 0;
}
