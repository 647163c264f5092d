#include "tmrac/mimo.hpp"
#include "tmrac/mimo_simulate.hpp"

#include <Eigen/SVD>
#include <unsupported/Eigen/MatrixFunctions>

#include <cmath>
#include <string>

#include "tmrac/discretization.hpp"
#include "tmrac/lyapunov.hpp"

namespace tmrac {

namespace {

//! sigma_min / sigma_max of B at or below this counts as rank deficient: B^T P e would then
//! not see some input's error (relative, as B's scale is the user's units).
constexpr double rank_tolerance = 1e-10;
//! B_r outside range(B) by more than this (relative to |B_r|) cannot be matched.
constexpr double range_tolerance = 1e-9;

std::string shape_str(Eigen::Index r, Eigen::Index c) {
  return "(" + std::to_string(r) + ", " + std::to_string(c) + ")";
}

}  // namespace

void zoh_inputs(const Eigen::MatrixXd& A, const Eigen::MatrixXd& B, double h, Eigen::MatrixXd& Phi,
                Eigen::MatrixXd& Gamma) {
  check::square(A, "A");
  if (B.rows() != A.rows() || B.cols() < 1) {
    throw InvalidParameter("B", "expected shape (" + std::to_string(A.rows()) + ", m), got " +
                                    shape_str(B.rows(), B.cols()));
  }
  check::finite(A, "A");
  check::finite(B, "B");
  check::positive(h, "dt");
  const double norm_h = A.cwiseAbs().colwise().sum().maxCoeff() * h;
  if (!(norm_h <= zoh_max_norm_step)) {
    throw InvalidParameter("dt", "|A|_1 dt = " + check::num(norm_h) + " exceeds " +
                                     check::num(zoh_max_norm_step) +
                                     ", beyond which the ZOH exponential loses accuracy");
  }
  const Eigen::Index n = A.rows(), m = B.cols();
  Eigen::MatrixXd M = Eigen::MatrixXd::Zero(n + m, n + m);
  M.topLeftCorner(n, n) = A * h;
  M.topRightCorner(n, m) = B * h;
  const Eigen::MatrixXd E = M.exp();
  if (!E.allFinite()) {
    throw InvalidParameter("A", "e^{A dt} overflows (not finite) at dt = " + check::num(h));
  }
  Phi = E.topLeftCorner(n, n);
  Gamma = E.topRightCorner(n, m);
}

namespace detail {

MimoSetup mimo_setup(const Eigen::MatrixXd& A_r, const Eigen::MatrixXd& B_r,
                     const MimoParameters& p, Eigen::Index p_basis) {
  MimoSetup s;
  check::square(A_r, "A_r");
  const Eigen::Index n = A_r.rows(), m = B_r.cols();
  if (n > max_order) {
    throw InvalidParameter("A_r", "has order " + std::to_string(n) + "; supported orders are 1.." +
                                      std::to_string(max_order));
  }
  check::finite(A_r, "A_r");
  check::hurwitz(A_r, "A_r");
  if (B_r.rows() != n || m < 1 || m > n) {
    throw InvalidParameter("B_r", "expected shape (" + std::to_string(n) +
                                      ", m) with 1 <= m <= " + std::to_string(n) + ", got " +
                                      shape_str(B_r.rows(), B_r.cols()));
  }
  if (m > box_qp_max_size) {
    throw InvalidParameter("B_r", "has " + std::to_string(m) + " inputs; supported are 1.." +
                                      std::to_string(box_qp_max_size));
  }
  check::finite(B_r, "B_r");
  for (Eigen::Index j = 0; j < m; ++j) {
    if (B_r.col(j).isZero(0.0)) {
      throw InvalidParameter("B_r", "column " + std::to_string(j) +
                                        " is zero (that input's reference would not act)");
    }
  }
  s.A_r = A_r, s.B_r = B_r;
  s.B = p.B.size() == 0 ? B_r : p.B;
  check::shape(s.B, n, m, "B");
  check::finite(s.B, "B");
  const Eigen::JacobiSVD<Eigen::MatrixXd> svd(s.B, Eigen::ComputeThinU | Eigen::ComputeThinV);
  const Eigen::VectorXd sv = svd.singularValues();
  if (!(sv(m - 1) > rank_tolerance * sv(0))) {
    throw InvalidParameter("B", "must have full column rank (smallest/largest singular value " +
                                    check::num(sv(0) > 0 ? sv(m - 1) / sv(0) : 0.0) + ")");
  }
  const Eigen::MatrixXd residual = B_r - svd.matrixU() * (svd.matrixU().transpose() * B_r);
  if (!(residual.norm() <= range_tolerance * B_r.norm())) {
    throw InvalidParameter("B_r", "must lie in the range of B (matching B Λ K_r*^T = B_r); "
                                  "its part outside is " +
                                      check::num(residual.norm() / B_r.norm()) + " of |B_r|");
  }
  const Eigen::MatrixXd Q = p.Q.size() == 0 ? Eigen::MatrixXd::Identity(n, n) : p.Q;
  check::shape(Q, n, n, "Q");
  s.P = solve_lyapunov(A_r, Q);
  s.PB = s.P * s.B;
  s.R = p.R.size() == 0 ? Eigen::MatrixXd::Identity(m, m) : p.R;
  check::shape(s.R, m, m, "R");
  check::finite(s.R, "R");
  check::positive_definite(s.R, "R");
  s.R = 0.5 * (s.R + s.R.transpose());
  s.identity_R = s.R.isIdentity(0.0);
  s.gamma_p = p.gamma_p;
  if (p.tube) {
    check::shape(p.lower, m, 1, "tube lower");
    check::shape(p.upper, m, 1, "tube upper");
    for (Eigen::Index j = 0; j < m; ++j)
      check::band(p.lower(j), p.upper(j), "tube", -1, m > 1 ? j : -1);
    s.lower = p.lower, s.upper = p.upper;
  } else {
    s.lower = s.upper = Eigen::VectorXd::Zero(m);
  }
  s.sign = p.sign.size() == 0 ? Eigen::VectorXi::Ones(m) : p.sign;
  check::shape(s.sign, m, 1, "sign");
  for (Eigen::Index j = 0; j < m; ++j) check::sign(s.sign(j), "sign");
  const Eigen::Index nr = n + p_basis + m;
  s.theta0 = p.theta0.size() == 0 ? Eigen::MatrixXd::Zero(nr, m) : p.theta0;
  check::shape(s.theta0, nr, m, "theta0");
  check::finite(s.theta0, "theta0");
  if (p.robust.box_lower.size() != 0 || p.robust.box_upper.size() != 0) {
    throw InvalidParameter("robust.box_lower", "several inputs take the box of Theta_I as "
                                               "MimoParameters::box_lower/box_upper ((n + p + m) "
                                               "x m each), not robust.box_*");
  }
  if (p.box_lower.size() != 0 || p.box_upper.size() != 0) {
    check::shape(p.box_lower, nr, m, "theta_box lower");
    check::shape(p.box_upper, nr, m, "theta_box upper");
    s.box_lower = p.box_lower, s.box_upper = p.box_upper;
  }
  if (p.parametrization != 1 && p.parametrization != 2) {
    throw InvalidParameter("parametrization",
                           "must be 1 or 2, got " + std::to_string(p.parametrization));
  }
  s.u_max = p.u_max.size() == 0
                ? Eigen::VectorXd::Constant(m, std::numeric_limits<double>::infinity())
                : p.u_max;
  check::shape(s.u_max, m, 1, "u_max");
  for (Eigen::Index j = 0; j < m; ++j) {
    if (std::isnan(s.u_max(j)) || !(s.u_max(j) > 0.0)) {
      throw InvalidParameter("u_max", "must be > 0 (inf: no limit), got " + check::num(s.u_max(j)) +
                                          " for input " + std::to_string(j));
    }
  }
  s.xr0 = p.xr0.size() == 0 ? Eigen::VectorXd::Zero(n) : p.xr0;
  check::shape(s.xr0, n, 1, "xr0");
  check::finite(s.xr0, "xr0");
  check::positive(p.dt, "dt");
  check_mimo_objective(p.objective, m, p.tube, s.lower, s.upper, s);
  return s;
}

void check_mimo_objective(const MimoObjective& o, Eigen::Index m, bool tube,
                          const Eigen::VectorXd& lower, const Eigen::VectorXd& upper,
                          MimoSetup& s) {
  auto weight = [&](const Eigen::MatrixXd& w, const char* name) {
    const Eigen::MatrixXd out = w.size() == 0 ? Eigen::MatrixXd::Zero(m, m) : w;
    check::shape(out, m, m, name);
    check::finite(out, name);
    check::positive_semidefinite(out, name);
    return Eigen::MatrixXd(0.5 * (out + out.transpose()));
  };
  s.R_rate = weight(o.R_rate, "objective.R_rate");
  s.W = weight(o.W, "objective.W");
  s.u_pref = o.u_pref.size() == 0 ? Eigen::VectorXd::Zero(m) : o.u_pref;
  check::shape(s.u_pref, m, 1, "objective.u_pref");
  check::finite(s.u_pref, "objective.u_pref");
  if (tube && !s.W.isZero(0.0) && o.preference == Objective::Preference::value) {
    for (Eigen::Index j = 0; j < m; ++j) {
      if (!(s.u_pref(j) >= lower(j) && s.u_pref(j) <= upper(j))) {
        throw InvalidParameter("objective.u_pref",
                               "entry " + std::to_string(j) + " (" + check::num(s.u_pref(j)) +
                                   ") lies outside its band [" + check::num(lower(j)) + ", " +
                                   check::num(upper(j)) + "]");
      }
    }
  }
  if (std::isnan(o.u_bound) || !(o.u_bound > 0.0)) {
    throw InvalidParameter("objective.u_bound",
                           "must be > 0 (inf: none), got " + check::num(o.u_bound));
  }
  if (m > 1 && std::isfinite(o.u_bound)) {
    throw InvalidParameter("objective.u_bound", "applies to a single input only (SPEC §10)");
  }
  s.effort_only = s.R_rate.isZero(0.0) && s.W.isZero(0.0);
}

void check_mimo_state(const MimoState& s, Eigen::Index n, Eigen::Index p, Eigen::Index m, bool tube,
                      const Eigen::VectorXi& sign, double eps,
                      const std::vector<RobustModification>& robust) {
  check::shape(s.xr, n, 1, "state.xr");
  check::finite(s.xr, "state.xr");
  check::shape(s.theta_i, n + p + m, m, "state.theta_i");
  check::finite(s.theta_i, "state.theta_i");
  for (Eigen::Index j = 0; j < m; ++j) {
    robust::check_in_set(robust[static_cast<std::size_t>(j)], s.theta_i.col(j), "state.theta_i",
                         1e-12);
  }
  check::shape(s.theta_c, m, m, "state.theta_c");
  check::finite(s.theta_c, "state.theta_c");
  for (Eigen::Index j = 0; j < m; ++j) {
    const CorrectionGain g(1.0, eps, sign(j), 0.0, 1.0);
    if (sign(j) * s.theta_c(j, j) < sign(j) * g.edge()) {
      throw InvalidParameter("state.theta_c", "diagonal entry " + std::to_string(j) +
                                                  " lies outside S_Λ,jj (1 + theta_c,jj) >= eps");
    }
  }
  check::shape(s.u, m, 1, "state.u");
  check::finite(s.u, "state.u");
  if (tube) {
    check::shape(s.lower, m, 1, "state.tube lower");
    check::shape(s.upper, m, 1, "state.tube upper");
    for (Eigen::Index j = 0; j < m; ++j)
      check::band(s.lower(j), s.upper(j), "state.tube", -1, m > 1 ? j : -1);
  }
}

void check_box_qp(const Eigen::MatrixXd& H, const Eigen::VectorXd& f, const Eigen::VectorXd& lower,
                  const Eigen::VectorXd& upper) {
  check::square(H, "H");
  const Eigen::Index m = H.rows();
  if (m > box_qp_max_size) {
    throw InvalidParameter("H", "is " + std::to_string(m) + " x " + std::to_string(m) +
                                    "; supported sizes are 1.." + std::to_string(box_qp_max_size));
  }
  check::finite(H, "H");
  check::symmetric(H, "H");
  check::positive_semidefinite(H, "H");
  check::shape(f, m, 1, "f");
  check::finite(f, "f");
  check::shape(lower, m, 1, "lower");
  check::shape(upper, m, 1, "upper");
  for (Eigen::Index i = 0; i < m; ++i) {
    if (std::isnan(lower(i)) || lower(i) == std::numeric_limits<double>::infinity()) {
      throw InvalidParameter("lower", "entry " + std::to_string(i) + " must be < inf, got " +
                                          check::num(lower(i)));
    }
    if (std::isnan(upper(i)) || upper(i) == -std::numeric_limits<double>::infinity()) {
      throw InvalidParameter("upper", "entry " + std::to_string(i) + " must be > -inf, got " +
                                          check::num(upper(i)));
    }
    if (lower(i) > upper(i)) {
      throw InvalidParameter("lower", "entry " + std::to_string(i) + " exceeds upper (" +
                                          check::num(lower(i)) + " > " + check::num(upper(i)) +
                                          ")");
    }
  }
}

bool check_mimo_inputs(bool tube_enabled, Eigen::Index steps, Eigen::Index m,
                       const Eigen::Ref<const RowMatrix>& r,
                       const Eigen::Ref<const RowMatrix>& lower,
                       const Eigen::Ref<const RowMatrix>& upper,
                       const Eigen::Ref<const RowMatrix>& d, Eigen::Index first) {
  if (steps < 0) throw InvalidParameter("steps", "must be >= 0, got " + std::to_string(steps));
  auto rows = [&](const Eigen::Ref<const RowMatrix>& s, const char* name, bool optional) {
    const bool ok = (s.rows() == 1 || s.rows() == steps || (optional && s.rows() == 0)) &&
                    (s.rows() == 0 || s.cols() == m);
    if (!ok) {
      throw InvalidParameter(name, std::string("expected ") + (optional ? "0, " : "") + "1 or " +
                                       std::to_string(steps) + " rows of " + std::to_string(m) +
                                       ", got " + shape_str(s.rows(), s.cols()));
    }
    check::finite(s, name);
  };
  rows(r, "r", false);
  rows(d, "d", true);
  rows(lower, "tube lower", true);
  rows(upper, "tube upper", true);
  const bool banded = lower.rows() != 0 || upper.rows() != 0;
  if (banded) {
    if (!tube_enabled) {
      throw InvalidParameter("tube", "a per-step band was given to a classical controller");
    }
    if (lower.rows() != upper.rows()) {
      throw InvalidParameter("tube", "lower and upper need the same number of rows");
    }
    for (Eigen::Index k = 0; k < lower.rows(); ++k) {
      for (Eigen::Index j = 0; j < m; ++j) {
        check::band(lower(k, j), upper(k, j), "tube", lower.rows() > 1 ? first + k : -1,
                    m > 1 ? j : -1);
      }
    }
  }
  return banded;
}

}  // namespace detail
}  // namespace tmrac
