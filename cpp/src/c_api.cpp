// The C API of tmrac.h over the C++ controllers: every call catches every exception and turns
// it into a tmrac_error with a message; the real-time calls (step, band, status, signals) go
// straight to the controllers' noexcept members and allocate nothing.
#include "tmrac/tmrac.h"

#include <Eigen/Core>

#include <cmath>
#include <cstdio>
#include <limits>
#include <memory>
#include <new>
#include <string>

#include "tmrac/basis.hpp"
#include "tmrac/controller_state.hpp"
#include "tmrac/discretization.hpp"
#include "tmrac/errors.hpp"
#include "tmrac/mimo.hpp"
#include "tmrac/output_feedback.hpp"
#include "tmrac/reference_model.hpp"
#include "tmrac/state_feedback.hpp"

#ifndef TMRAC_VERSION_STRING
#define TMRAC_VERSION_STRING "unknown"
#endif

namespace {

constexpr int kDyn = Eigen::Dynamic;
using SF = tmrac::StateFeedbackTMRAC<kDyn>;
using OF = tmrac::OutputFeedbackTMRAC<kDyn, kDyn>;
// With StandardBasis always (empty: no basis), as the Python module builds it.
using MS = tmrac::MimoStateFeedbackTMRAC<kDyn, kDyn, tmrac::StandardBasis>;
using RowMatrix = Eigen::Matrix<double, kDyn, kDyn, Eigen::RowMajor>;
using Eigen::MatrixXd;
using Eigen::VectorXd;

// A fixed buffer, not a std::string: a real-time call that fails (a refused band, a NULL
// argument) records its message without allocating. Longer messages are cut.
thread_local char last_error[1024] = "";

tmrac_error fail(tmrac_error code, const char* message) noexcept {
  std::snprintf(last_error, sizeof last_error, "%s", message);
  return code;
}

tmrac_error fail(tmrac_error code, const std::string& message) noexcept {
  return fail(code, message.c_str());
}

//! "where: what", without allocating (also when memory ran out).
tmrac_error fail(tmrac_error code, const char* where, const char* what) noexcept {
  std::snprintf(last_error, sizeof last_error, "%s: %s", where, what);
  return code;
}

//! Runs f, turning every exception into a code and a message.
template <class F>
tmrac_error guarded(const char* where, F&& f) noexcept {
  try {
    return f();
  } catch (const tmrac::InvalidParameter& e) {
    return fail(TMRAC_ERROR_INVALID_PARAMETER, e.what());
  } catch (const std::bad_alloc&) {
    return fail(TMRAC_ERROR_OUT_OF_MEMORY, where, "out of memory");
  } catch (const std::exception& e) {
    return fail(TMRAC_ERROR_INTERNAL, where, e.what());
  } catch (...) {
    return fail(TMRAC_ERROR_INTERNAL, where, "unknown error");
  }
}

[[noreturn]] void invalid(const std::string& name, const std::string& reason) {
  throw tmrac::InvalidParameter(name, reason);
}

MatrixXd matrix(const double* a, int rows, int cols) {
  return Eigen::Map<const RowMatrix>(a, rows, cols);
}

//! A required array; throws naming it when NULL.
MatrixXd required(const double* a, int rows, int cols, const char* name) {
  if (a == nullptr) invalid(name, "required (NULL given)");
  return matrix(a, rows, cols);
}

//! An optional array: empty (the C++ default) when NULL.
MatrixXd optional(const double* a, int rows, int cols) {
  return a == nullptr ? MatrixXd() : matrix(a, rows, cols);
}

VectorXd optional_vector(const double* a, int size) {
  return a == nullptr ? VectorXd() : VectorXd(Eigen::Map<const VectorXd>(a, size));
}

int regressor_size(int kind, int n, int m, int q) {
  return kind == TMRAC_OUTPUT_FEEDBACK ? 2 * n : (kind == TMRAC_STATE_FEEDBACK ? n + 1 : n + q + m);
}

bool has_basis(const tmrac_basis& b) {
  return b.constant != 0 || b.monomials != 0 || b.powers != nullptr || b.abs_powers != nullptr ||
         b.rbfs != 0 || b.centers != nullptr || b.sigmas != nullptr;
}

//! The most rows of each kind of basis term: the regressor's size stays an int.
constexpr int kMaxBasisRows = 1000000;

//! A count of basis rows: in 0..kMaxBasisRows, its arrays given exactly when it is positive.
void check_rows(int count, const char* name, const void* a, const char* a_name, bool a_required,
                const void* b = nullptr, const char* b_name = nullptr) {
  if (count < 0 || count > kMaxBasisRows) {
    invalid(name,
            "must be in 0.." + std::to_string(kMaxBasisRows) + ", got " + std::to_string(count));
  }
  if (count == 0) {
    for (const auto& [arr, arr_name] : {std::pair{a, a_name}, std::pair{b, b_name}}) {
      if (arr != nullptr) invalid(arr_name, std::string("given, but ") + name + " is 0");
    }
  } else if (a_required && a == nullptr) {
    invalid(a_name,
            std::string("required (NULL given) with ") + name + " = " + std::to_string(count));
  }
}

//! The C fields as a BasisSpec; the values are checked by StandardBasis (detail::check_basis).
tmrac::BasisSpec basis_spec(const tmrac_parameters& p) {
  const tmrac_basis& b = p.basis;
  tmrac::BasisSpec spec;
  if (!has_basis(b)) return spec;
  if (p.kind != TMRAC_MIMO_STATE_FEEDBACK) {
    invalid("basis", "needs kind TMRAC_MIMO_STATE_FEEDBACK (state feedback, any m >= 1)");
  }
  check_rows(b.monomials, "basis.monomials", b.powers, "basis.powers", true, b.abs_powers,
             "basis.abs_powers");
  check_rows(b.rbfs, "basis.rbfs", b.centers, "basis.centers", true);
  if (b.rbfs > 0 && b.sigmas == nullptr) {
    invalid("basis.sigmas", "required (NULL given) with basis.rbfs = " + std::to_string(b.rbfs));
  }
  if (b.rbfs == 0 && b.sigmas != nullptr) invalid("basis.sigmas", "given, but basis.rbfs is 0");
  using RowInts = Eigen::Matrix<int, kDyn, kDyn, Eigen::RowMajor>;
  const int n = p.n;
  spec.constant = b.constant != 0;
  if (b.monomials > 0) {
    spec.powers = Eigen::Map<const RowInts>(b.powers, b.monomials, n);
    spec.abs_powers = b.abs_powers
                          ? Eigen::MatrixXi(Eigen::Map<const RowInts>(b.abs_powers, b.monomials, n))
                          : Eigen::MatrixXi::Zero(b.monomials, n);
  }
  if (b.rbfs > 0) {
    spec.centers = matrix(b.centers, b.rbfs, n);
    spec.sigmas = Eigen::Map<const VectorXd>(b.sigmas, b.rbfs);
  }
  return spec;
}

void check_sizes(const tmrac_parameters& p) {
  if (p.kind != TMRAC_STATE_FEEDBACK && p.kind != TMRAC_OUTPUT_FEEDBACK &&
      p.kind != TMRAC_MIMO_STATE_FEEDBACK) {
    invalid("kind", "must be TMRAC_STATE_FEEDBACK, TMRAC_OUTPUT_FEEDBACK or "
                    "TMRAC_MIMO_STATE_FEEDBACK, got " +
                        std::to_string(p.kind));
  }
  const auto in_range = [](int v, long hi) { return v >= 1 && v <= hi; };
  if (!in_range(p.n, tmrac::max_order)) {
    invalid("n",
            "must be in 1.." + std::to_string(tmrac::max_order) + ", got " + std::to_string(p.n));
  }
  if (p.kind == TMRAC_MIMO_STATE_FEEDBACK) {
    if (!in_range(p.m, p.n)) {
      invalid("m", "must be in 1..n = " + std::to_string(p.n) + ", got " + std::to_string(p.m));
    }
  } else if (p.m != 1) {
    invalid("m", "must be 1 for a single-input controller, got " + std::to_string(p.m));
  }
  if (p.kind == TMRAC_OUTPUT_FEEDBACK) {
    if (!in_range(p.nr, tmrac::max_order)) {
      invalid("nr", "must be in 1.." + std::to_string(tmrac::max_order) + ", got " +
                        std::to_string(p.nr));
    }
  } else if (p.nr != p.n) {
    invalid("nr", "must equal n for state feedback, got " + std::to_string(p.nr));
  }
}

tmrac::RobustModification robust(const tmrac_parameters& p, int rows) {
  tmrac::RobustModification r;
  r.sigma = p.sigma, r.sigma0 = p.sigma0, r.M0 = p.M0, r.nu = p.nu, r.dead_zone = p.dead_zone;
  r.ball_radius = p.theta_max;
  if ((p.theta_box_lower == nullptr) != (p.theta_box_upper == nullptr)) {
    invalid("theta_box", "give both corners or neither");
  }
  if (rows > 0) {  // the single-input controllers: the box is one column
    r.box_lower = optional_vector(p.theta_box_lower, rows);
    r.box_upper = optional_vector(p.theta_box_upper, rows);
  }
  return r;
}

//! One input's objective from its 1 x 1 weights.
tmrac::Objective scalar_objective(const tmrac_parameters& p) {
  tmrac::Objective o;
  if (p.R != nullptr) o.R = p.R[0];
  if (p.R_rate != nullptr) o.R_rate = p.R_rate[0];
  if (p.W != nullptr) o.W = p.W[0];
  o.preference = p.u_pref_nearest_zero ? tmrac::Objective::Preference::nearest_zero
                                       : tmrac::Objective::Preference::value;
  if (p.u_pref != nullptr) o.u_pref = p.u_pref[0];
  o.u_bound = p.u_bound;
  return o;
}

template <class Params>
void fill_adaptation(const tmrac_parameters& p, int np, Params& a) {
  a.dt = p.dt;
  a.gamma_i = required(p.gamma_i, np, np, "gamma_i");
  a.gamma_p = optional(p.gamma_p, np, np);
  a.tube = p.tube != 0;
  a.band = tmrac::Band{p.tube_lower ? p.tube_lower[0] : -1.0, p.tube_upper ? p.tube_upper[0] : 1.0};
  a.gamma_c = p.gamma_c;
  a.eps = p.eps;
  a.sign = p.sign ? p.sign[0] : 1;
  a.theta0 = optional_vector(p.theta0, np);
  a.theta_c0 = p.theta_c0;
  a.parametrization = p.parametrization;
  a.robust = robust(p, np);
  a.u_max = p.u_max ? p.u_max[0] : std::numeric_limits<double>::infinity();
  a.hedge = p.hedge != 0;
  a.objective = scalar_objective(p);
}

tmrac::MimoParameters mimo_parameters(const tmrac_parameters& p, int np) {
  const int n = p.n, m = p.m;
  tmrac::MimoParameters a;
  a.dt = p.dt;
  a.gamma_i = required(p.gamma_i, np, np, "gamma_i");
  a.gamma_p = optional(p.gamma_p, np, np);
  a.tube = p.tube != 0;
  a.lower = p.tube_lower ? optional_vector(p.tube_lower, m) : VectorXd::Constant(m, -1.0);
  a.upper = p.tube_upper ? optional_vector(p.tube_upper, m) : VectorXd::Constant(m, 1.0);
  a.gamma_c = p.gamma_c;
  a.eps = p.eps;
  a.sign = p.sign ? Eigen::VectorXi(Eigen::Map<const Eigen::VectorXi>(p.sign, m))
                  : Eigen::VectorXi::Ones(m);
  a.theta0 = optional(p.theta0, np, m);
  if (p.theta_c0 != 0.0) {
    invalid("theta_c0", "several inputs start from Theta_c = 0 (SPEC §9), got " +
                            tmrac::check::num(p.theta_c0));
  }
  a.parametrization = p.parametrization;
  a.robust = robust(p, 0);
  a.box_lower = optional(p.theta_box_lower, np, m);
  a.box_upper = optional(p.theta_box_upper, np, m);
  a.u_max = optional_vector(p.u_max, m);
  a.hedge = p.hedge != 0;
  a.Q = optional(p.Q, n, n);
  a.R = optional(p.R, m, m);
  a.B = optional(p.B, n, m);
  a.xr0 = optional_vector(p.xr0, n);
  a.objective.R_rate = optional(p.R_rate, m, m);
  a.objective.W = optional(p.W, m, m);
  a.objective.preference = p.u_pref_nearest_zero ? tmrac::Objective::Preference::nearest_zero
                                                 : tmrac::Objective::Preference::value;
  a.objective.u_pref = optional_vector(p.u_pref, m);
  a.objective.u_bound = p.u_bound;
  return a;
}

}  // namespace

struct tmrac_controller {
  int kind = 0, n = 0, m = 0, nr = 0, p = 0;
  std::unique_ptr<SF> sf;
  std::unique_ptr<OF> of;
  std::unique_ptr<MS> ms;
};

namespace {

tmrac::ControllerState single_state(const tmrac_controller& c, const double* s) {
  const int nf = c.kind == TMRAC_OUTPUT_FEEDBACK ? c.n - 1 : 0;
  tmrac::ControllerState st;
  st.xr = Eigen::Map<const VectorXd>(s, c.nr), s += c.nr;
  st.theta_i = Eigen::Map<const VectorXd>(s, c.p), s += c.p;
  st.theta_c = *s++;
  st.x1 = Eigen::Map<const VectorXd>(s, nf), s += nf;
  st.x2 = Eigen::Map<const VectorXd>(s, nf), s += nf;
  st.u = *s++;
  st.band.lower = *s++;
  st.band.upper = *s;
  return st;
}

}  // namespace

extern "C" {

const char* tmrac_version(void) { return TMRAC_VERSION_STRING; }

const char* tmrac_last_error(void) { return last_error; }

void tmrac_parameters_init(tmrac_parameters* p) {
  if (p == nullptr) return;
  *p = tmrac_parameters{};
  p->kind = TMRAC_STATE_FEEDBACK;
  p->m = 1;
  p->dt = 1e-3;
  p->tube = 1;
  p->gamma_c = 1.0;
  p->eps = 0.5;
  p->parametrization = 1;
  p->theta_max = std::numeric_limits<double>::infinity();
  p->hedge = 1;
  p->u_bound = std::numeric_limits<double>::infinity();
}

tmrac_error tmrac_create(const tmrac_parameters* p, tmrac_controller** out) {
  if (out == nullptr) return fail(TMRAC_ERROR_INVALID_ARGUMENT, "tmrac_create: out is NULL");
  *out = nullptr;
  if (p == nullptr) return fail(TMRAC_ERROR_INVALID_ARGUMENT, "tmrac_create: parameters NULL");
  return guarded("tmrac_create", [&] {
    check_sizes(*p);
    auto c = std::make_unique<tmrac_controller>();
    c->kind = p->kind, c->n = p->n, c->m = p->m, c->nr = p->nr;
    const tmrac::BasisSpec spec = basis_spec(*p);
    c->p = regressor_size(p->kind, p->n, p->m, static_cast<int>(spec.size()));
    const MatrixXd A_r = required(p->A_r, p->nr, p->nr, "A_r");
    const MatrixXd B_r = required(p->B_r, p->nr, p->m, "B_r");
    if (p->kind == TMRAC_STATE_FEEDBACK) {
      tmrac::StateFeedbackParameters sp;
      fill_adaptation(*p, c->p, sp);
      sp.Q = optional(p->Q, p->n, p->n);
      sp.xr0 = optional_vector(p->xr0, p->n);
      c->sf = std::make_unique<SF>(tmrac::ReferenceModel(A_r, B_r.col(0)), sp);
    } else if (p->kind == TMRAC_OUTPUT_FEEDBACK) {
      tmrac::OutputFeedbackParameters op;
      fill_adaptation(*p, c->p, op);
      op.lambda = optional_vector(p->lambda, p->n);
      op.xr0 = optional_vector(p->xr0, p->nr);
      const VectorXd c_r = required(p->c_r, p->nr, 1, "c_r");
      c->of = std::make_unique<OF>(tmrac::ReferenceModel(A_r, B_r.col(0), c_r), p->n, op);
    } else {
      // check_basis names the values' field (basis.monomials, basis.rbf) if they do not fit.
      const tmrac::StandardBasis phi = spec.size() ? tmrac::StandardBasis(spec, p->n)
                                                   : tmrac::StandardBasis();
      c->ms = std::make_unique<MS>(A_r, B_r, mimo_parameters(*p, c->p), phi);
    }
    *out = c.release();
    return TMRAC_OK;
  });
}

void tmrac_destroy(tmrac_controller* c) { delete c; }

tmrac_error tmrac_dimensions(const tmrac_controller* c, int* kind, int* n, int* m, int* nr,
                             int* p) {
  if (c == nullptr) return fail(TMRAC_ERROR_INVALID_ARGUMENT, "tmrac_dimensions: NULL handle");
  if (kind) *kind = c->kind;
  if (n) *n = c->n;
  if (m) *m = c->m;
  if (nr) *nr = c->nr;
  if (p) *p = c->p;
  return TMRAC_OK;
}

tmrac_error tmrac_step(tmrac_controller* c, const double* x, const double* r, double* u,
                       int* status) {
  if (c == nullptr || x == nullptr || r == nullptr || u == nullptr) {
    return fail(TMRAC_ERROR_INVALID_ARGUMENT, "tmrac_step: NULL argument");
  }
  if (c->sf) {
    u[0] = c->sf->step(Eigen::Map<const VectorXd>(x, c->n), r[0]);
  } else if (c->of) {
    u[0] = c->of->step(x[0], r[0]);
  } else {
    Eigen::Map<VectorXd>(u, c->m) = c->ms->step(Eigen::Map<const VectorXd>(x, c->n),
                                                Eigen::Map<const VectorXd>(r, c->m));
  }
  if (status) *status = tmrac_status(c);
  return TMRAC_OK;
}

int tmrac_status(const tmrac_controller* c) {
  if (c == nullptr) return -1;
  const tmrac::StepStatus s = c->sf ? c->sf->status() : (c->of ? c->of->status() : c->ms->status());
  return static_cast<int>(s);
}

tmrac_error tmrac_last_uc(const tmrac_controller* c, double* uc) {
  if (c == nullptr || uc == nullptr) {
    return fail(TMRAC_ERROR_INVALID_ARGUMENT, "tmrac_last_uc: NULL argument");
  }
  if (c->sf) {
    uc[0] = c->sf->uc();
  } else if (c->of) {
    uc[0] = c->of->uc();
  } else {
    Eigen::Map<VectorXd>(uc, c->m) = c->ms->uc();
  }
  return TMRAC_OK;
}

tmrac_error tmrac_set_band(tmrac_controller* c, const double* lower, const double* upper) {
  if (c == nullptr || lower == nullptr || upper == nullptr) {
    return fail(TMRAC_ERROR_INVALID_ARGUMENT, "tmrac_set_band: NULL argument");
  }
  const bool tube = c->sf ? c->sf->tube_enabled()
                          : (c->of ? c->of->tube_enabled() : c->ms->tube_enabled());
  if (!tube) {
    return fail(TMRAC_ERROR_INVALID_ARGUMENT,
                "tmrac_set_band: this controller is classical MRAC (tube = 0)");
  }
  bool ok;
  if (c->sf) {
    ok = c->sf->set_band(lower[0], upper[0]);
  } else if (c->of) {
    ok = c->of->set_band(lower[0], upper[0]);
  } else {
    ok = c->ms->set_band(Eigen::Map<const VectorXd>(lower, c->m),
                         Eigen::Map<const VectorXd>(upper, c->m));
  }
  if (!ok) {
    return fail(TMRAC_ERROR_INVALID_ARGUMENT,
                "tmrac_set_band: need finite lower <= upper for every input; band kept");
  }
  return TMRAC_OK;
}

tmrac_error tmrac_reset(tmrac_controller* c) {
  if (c == nullptr) return fail(TMRAC_ERROR_INVALID_ARGUMENT, "tmrac_reset: NULL handle");
  if (c->sf) {
    c->sf->reset();
  } else if (c->of) {
    c->of->reset();
  } else {
    c->ms->reset();
  }
  return TMRAC_OK;
}

size_t tmrac_state_size(const tmrac_controller* c) {
  if (c == nullptr) return 0;
  if (c->ms) {
    const size_t n = static_cast<size_t>(c->n), m = static_cast<size_t>(c->m);
    return n + static_cast<size_t>(c->p) * m + m * m + 3 * m;
  }
  const int nf = c->kind == TMRAC_OUTPUT_FEEDBACK ? c->n - 1 : 0;
  return static_cast<size_t>(c->nr + c->p + 1 + 2 * nf + 3);
}

tmrac_error tmrac_get_state(const tmrac_controller* c, double* state, size_t size) {
  if (c == nullptr || state == nullptr) {
    return fail(TMRAC_ERROR_INVALID_ARGUMENT, "tmrac_get_state: NULL argument");
  }
  if (size != tmrac_state_size(c)) {
    return fail(TMRAC_ERROR_INVALID_ARGUMENT, "tmrac_get_state: size " + std::to_string(size) +
                                                  ", the state has " +
                                                  std::to_string(tmrac_state_size(c)) + " entries");
  }
  return guarded("tmrac_get_state", [&] {
    double* s = state;
    const auto put = [&s](const auto& v) {
      for (Eigen::Index i = 0; i < v.size(); ++i) *s++ = v.data()[i];  // column-major
    };
    if (c->ms) {
      const tmrac::MimoState st = c->ms->state();
      put(st.xr), put(st.theta_i), put(st.theta_c), put(st.u), put(st.lower), put(st.upper);
    } else {
      const tmrac::ControllerState st = c->sf ? c->sf->state() : c->of->state();
      put(st.xr), put(st.theta_i);
      *s++ = st.theta_c;
      put(st.x1), put(st.x2);
      *s++ = st.u;
      *s++ = st.band.lower;
      *s = st.band.upper;
    }
    return TMRAC_OK;
  });
}

tmrac_error tmrac_set_state(tmrac_controller* c, const double* state, size_t size) {
  if (c == nullptr || state == nullptr) {
    return fail(TMRAC_ERROR_INVALID_ARGUMENT, "tmrac_set_state: NULL argument");
  }
  if (size != tmrac_state_size(c)) {
    return fail(TMRAC_ERROR_INVALID_ARGUMENT, "tmrac_set_state: size " + std::to_string(size) +
                                                  ", the state has " +
                                                  std::to_string(tmrac_state_size(c)) + " entries");
  }
  return guarded("tmrac_set_state", [&] {
    if (c->ms) {
      const Eigen::Index n = c->n, m = c->m, p = c->p;
      const double* s = state;
      tmrac::MimoState st;
      st.xr = Eigen::Map<const VectorXd>(s, n), s += n;
      st.theta_i = Eigen::Map<const MatrixXd>(s, p, m), s += p * m;
      st.theta_c = Eigen::Map<const MatrixXd>(s, m, m), s += m * m;
      st.u = Eigen::Map<const VectorXd>(s, m), s += m;
      st.lower = Eigen::Map<const VectorXd>(s, m), s += m;
      st.upper = Eigen::Map<const VectorXd>(s, m);
      c->ms->set_state(st);
    } else if (c->sf) {
      c->sf->set_state(single_state(*c, state));
    } else {
      c->of->set_state(single_state(*c, state));
    }
    return TMRAC_OK;
  });
}

tmrac_error tmrac_zoh(int n, int m, const double* A, const double* B, double h, double* Phi,
                      double* Gamma) {
  if (A == nullptr || B == nullptr || Phi == nullptr || Gamma == nullptr) {
    return fail(TMRAC_ERROR_INVALID_ARGUMENT, "tmrac_zoh: NULL argument");
  }
  if (n < 1 || m < 1) {
    return fail(TMRAC_ERROR_INVALID_ARGUMENT, "tmrac_zoh: need n >= 1 and m >= 1, got n = " +
                                                  std::to_string(n) + ", m = " + std::to_string(m));
  }
  return guarded("tmrac_zoh", [&] {
    const MatrixXd a = matrix(A, n, n), b = matrix(B, n, m);
    MatrixXd phi, gamma;
    if (m == 1) {  // as the single-input plants discretise (tmrac::zoh)
      VectorXd g;
      tmrac::zoh(a, b.col(0), h, phi, g);
      gamma = g;
    } else {
      tmrac::zoh_inputs(a, b, h, phi, gamma);
    }
    Eigen::Map<RowMatrix>(Phi, n, n) = phi;
    Eigen::Map<RowMatrix>(Gamma, n, m) = gamma;
    return TMRAC_OK;
  });
}

}  // extern "C"
