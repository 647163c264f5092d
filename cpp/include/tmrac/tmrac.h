/* tmrac C API (C99): the Tube MRAC controllers behind opaque handles, for C programs and for
 * anything that speaks C (the FMU, other languages' foreign-function interfaces).
 *
 * One controller step at a time in the order of SPEC §5: tmrac_step() reads x_k (or y_k) and
 * r_k, returns u_k and advances the controller. Construction validates and allocates; the step,
 * the band, status and signal calls allocate nothing. No C++ exception leaves a call: every
 * failure is a tmrac_error code, with a message in tmrac_last_error() (per thread).
 *
 * Matrices are row-major (C order). Sizes: n the plant order, m the inputs, p the regressor
 * size: n + 1 (state feedback), 2 n (output feedback), n + q + m (MIMO state feedback with q
 * basis functions, q = 0 without a basis).
 *
 * Link with -ltmrac_c (CMake: find_package(tmrac) then tmrac::tmrac_c).
 */
#ifndef TMRAC_H
#define TMRAC_H

#include <stddef.h>

#if defined(_WIN32)
#if defined(TMRAC_C_BUILDING)
#define TMRAC_C_API __declspec(dllexport)
#else
#define TMRAC_C_API __declspec(dllimport)
#endif
#elif defined(__GNUC__)
#define TMRAC_C_API __attribute__((visibility("default")))
#else
#define TMRAC_C_API
#endif

#ifdef __cplusplus
extern "C" {
#endif

/* Bumped when a struct or a call changes incompatibly (2: tmrac_parameters.basis). */
#define TMRAC_C_API_VERSION 2

typedef struct tmrac_controller tmrac_controller;

typedef enum tmrac_error {
  TMRAC_OK = 0,
  TMRAC_ERROR_INVALID_PARAMETER = 1, /* a parameter is unusable; the message names it */
  TMRAC_ERROR_INVALID_ARGUMENT = 2, /* a NULL pointer, a wrong size or a call that does not fit */
  TMRAC_ERROR_OUT_OF_MEMORY = 3,
  TMRAC_ERROR_INTERNAL = 4 /* anything else; the message says what */
} tmrac_error;

typedef enum tmrac_kind {
  TMRAC_STATE_FEEDBACK = 0, /* Section 3, one input (StateFeedbackTMRAC) */
  TMRAC_OUTPUT_FEEDBACK = 1, /* Section 4, one input (OutputFeedbackTMRAC) */
  TMRAC_MIMO_STATE_FEEDBACK = 2 /* SPEC §9, m >= 1 inputs, optionally a basis phi(x) (§11;
                                   MimoStateFeedbackTMRAC<N, M, StandardBasis>) */
} tmrac_kind;

/* What a step did with its sample (tmrac::StepStatus). */
typedef enum tmrac_step_status {
  TMRAC_STEP_OK = 0,
  TMRAC_STEP_INVALID_INPUT = 1, /* non-finite x or r: last good u returned, state untouched */
  TMRAC_STEP_INVALID_OUTPUT = 2, /* the computed u was not finite: as above */
  TMRAC_STEP_CONTROL_LOST = 3 /* hedging: u limited and used, command far beyond u_max */
} tmrac_step_status;

/* Basis functions phi(x) of matched nonlinear uncertainty (SPEC §11, tmrac::StandardBasis):
 * the regressor becomes omega = [x; phi(x); r], of n + q + m entries, q = (constant ? 1 : 0)
 * + monomials + rbfs. The entries of phi in this order: the constant 1, the monomials
 * prod_i x_i^powers[k][i] |x_i|^abs_powers[k][i] (k < monomials), the Gaussians
 * exp(-|x - c_j|^2 / (2 sigma_j^2)) (j < rbfs, c_j row j of centers). Every field zero or NULL
 * (as tmrac_parameters_init leaves it): no basis. Only for TMRAC_MIMO_STATE_FEEDBACK (any
 * m >= 1, m = 1 included). Errors name the field: basis (another kind), basis.monomials (a
 * count outside 0..10^6, exponents outside 0..64), basis.powers, basis.abs_powers,
 * basis.centers, basis.sigmas (NULL where required, or given with a zero count), basis.rbfs
 * (a count outside 0..10^6), basis.rbf (non-finite centres, widths not > 0). */
typedef struct tmrac_basis {
  int constant; /* nonzero: phi starts with the constant 1 */
  int monomials; /* rows of powers and abs_powers, 0..10^6 */
  const int* powers; /* monomials x n exponents in 0..64 (required when monomials > 0) */
  const int* abs_powers; /* monomials x n exponents in 0..64 of |x_i|; NULL: zero */
  int rbfs; /* Gaussian radial basis functions, 0..10^6 */
  const double* centers; /* rbfs x n (required when rbfs > 0) */
  const double* sigmas; /* rbfs widths, finite and > 0 (required when rbfs > 0) */
} tmrac_basis;

/* Every setting of a controller. tmrac_parameters_init() fills the defaults (those of the
 * C++ and Python APIs); a NULL array means its default. The arrays are read by tmrac_create
 * only: they need not outlive it. */
typedef struct tmrac_parameters {
  int kind; /* a tmrac_kind */
  int n; /* state feedback: plant order; output feedback: degree of D(s) */
  int m; /* inputs: 1 unless TMRAC_MIMO_STATE_FEEDBACK */
  int nr; /* reference model order: n for state feedback; output feedback: rows of A_r */

  const double* A_r; /* nr x nr, Hurwitz (required) */
  const double* B_r; /* nr x m (required) */
  const double* c_r; /* nr: output feedback's y_r = c_r^T x_r (required there) */
  const double* lambda; /* output feedback: n coefficients of lambda(s), highest power first
                           (monic Hurwitz of degree n - 1); NULL for n = 1 */
  double dt; /* controller step h [s], > 0 */

  const double* gamma_i; /* p x p, symmetric positive definite (required) */
  const double* gamma_p; /* p x p, symmetric positive semidefinite; NULL: zero */
  int tube; /* nonzero: Tube MRAC; zero: classical MRAC (u_c = 0) */
  const double* tube_lower; /* m entries: u_c^-; NULL: -1 */
  const double* tube_upper; /* m entries: u_c^+; NULL: +1 */
  double gamma_c; /* theta_c adaptation gain, > 0; default 1 */
  double eps; /* lower bound on |theta_r*|, > 0; default 0.5 */
  const int* sign; /* m entries of +-1 (s, or the diagonal of S_Lambda); NULL: +1 */
  const double* theta0; /* p x m: theta_I(0); NULL: zero */
  double theta_c0; /* one input: initial theta_c (clipped); MIMO: must be 0 */
  int parametrization; /* 1 (default) or 2 (Section 4.8 (ii)) */

  /* Robust modifications (robust.hpp), all off by default. */
  double sigma, sigma0, M0, nu, dead_zone;
  double theta_max; /* projection |theta_I| <= theta_max; default INFINITY */
  const double* theta_box_lower; /* p x m box for theta_I; NULL (both): off */
  const double* theta_box_upper; /* p x m */
  const double* u_max; /* m actuator limits; NULL: none */
  int hedge; /* with u_max: hedge the reference model; default 1 */

  const double* Q; /* state feedback: n x n Lyapunov weight; NULL: identity */
  const double* B; /* MIMO: n x m known input matrix; NULL: B_r */
  const double* xr0; /* nr: initial reference state; NULL: zero */

  /* The objective u_c minimises (SPEC §10); the defaults are the paper's u^2. */
  const double* R; /* m x m effort weight; NULL: identity */
  const double* R_rate; /* m x m weight on u - u_prev; NULL: zero */
  const double* W; /* m x m weight on u_c - u_pref; NULL: zero */
  int u_pref_nearest_zero; /* nonzero: u_pref = clamp(-r, band) */
  const double* u_pref; /* m entries; NULL: zero */
  double u_bound; /* one input: |u| <= u_bound where the band allows; INFINITY: none */

  tmrac_basis basis; /* MIMO state feedback: phi(x) of SPEC §11; all zero: none */
} tmrac_parameters;

/* The version of the library, e.g. "0.1.0". */
TMRAC_C_API const char* tmrac_version(void);

/* The message of the last call that failed in this thread ("" if none). */
TMRAC_C_API const char* tmrac_last_error(void);

/* The defaults; kind, n, m, nr, A_r, B_r (c_r), dt and gamma_i remain to be given. */
TMRAC_C_API void tmrac_parameters_init(tmrac_parameters* p);

/* Validates p and builds a controller into *out (NULL on failure). */
TMRAC_C_API tmrac_error tmrac_create(const tmrac_parameters* p, tmrac_controller** out);

/* Frees the controller; NULL is ignored. */
TMRAC_C_API void tmrac_destroy(tmrac_controller* c);

/* Sizes of the controller: kind, n, m, nr and the regressor size p (any may be NULL); with
 * a basis of q functions p = n + q + m. */
TMRAC_C_API tmrac_error tmrac_dimensions(const tmrac_controller* c, int* kind, int* n, int* m,
                                         int* nr, int* p);

/* One step at t_k. x: n entries (state feedback) or 1 (y, output feedback); r and u: m
 * entries. u receives u_k (for a refused sample, the last good u). status (may be NULL)
 * receives the tmrac_step_status; so does tmrac_status(). Never allocates. */
TMRAC_C_API tmrac_error tmrac_step(tmrac_controller* c, const double* x, const double* r, double* u,
                                   int* status);

/* The status of the last step (a tmrac_step_status; TMRAC_STEP_OK before any), -1 for NULL. */
TMRAC_C_API int tmrac_status(const tmrac_controller* c);

/* The last step's u_c (m entries; zero before any step and for classical MRAC). */
TMRAC_C_API tmrac_error tmrac_last_uc(const tmrac_controller* c, double* uc);

/* Moves the band between steps (m entries each). An invalid band (non-finite, lower >
 * upper) is refused with TMRAC_ERROR_INVALID_ARGUMENT and the old one kept; so is any
 * band for classical MRAC. */
TMRAC_C_API tmrac_error tmrac_set_band(tmrac_controller* c, const double* lower,
                                       const double* upper);

/* The adapted state back to the initial one given at construction (the band stays as last
 * set by tmrac_set_band, as the C++ reset() keeps it). */
TMRAC_C_API tmrac_error tmrac_reset(tmrac_controller* c);

/* The adapted state as a flat array, to save and restore: a restored controller continues
 * bit for bit. Layout, for one input: x_r (nr), theta_I (p), theta_c, x_1 (n - 1, output
 * feedback only), x_2 (ditto), u, band lower, band upper. MIMO (with or without a basis):
 * x_r (n), Theta_I (p x m, column-major), Theta_c (m x m, column-major), u (m), band lower (m),
 * band upper (m). tmrac_state_size gives the count (0 for NULL). tmrac_set_state validates
 * everything and changes nothing on failure. */
TMRAC_C_API size_t tmrac_state_size(const tmrac_controller* c);
TMRAC_C_API tmrac_error tmrac_get_state(const tmrac_controller* c, double* state, size_t size);
TMRAC_C_API tmrac_error tmrac_set_state(tmrac_controller* c, const double* state, size_t size);

/* Exact zero-order-hold discretisation of x' = A x + B u over h: x_{k+1} = Phi x_k + Gamma
 * u_k (A n x n, B n x m, Phi n x n, Gamma n x m, all row-major), as tmrac's simulated plants
 * use it. For a plant in a C program's own loop. */
TMRAC_C_API tmrac_error tmrac_zoh(int n, int m, const double* A, const double* B, double h,
                                  double* Phi, double* Gamma);

#ifdef __cplusplus
}
#endif

#endif /* TMRAC_H */
