#include "tmrac/errors.hpp"

#include <Eigen/Eigenvalues>

#include <algorithm>
#include <charconv>
#include <cmath>
#include <sstream>

namespace tmrac {
namespace check {

std::string num(double v) {
  // The shortest text that reads back as v: -1 and -0.9999999999999999 never print alike.
  char buf[32];
  const auto end = std::to_chars(buf, buf + sizeof buf, v).ptr;
  return std::string(buf, end);
}

void fail_non_finite(const char* name) {
  throw InvalidParameter(name, "has non-finite entries (NaN or Inf)");
}

void fail_shape(Eigen::Index rows, Eigen::Index cols, Eigen::Index want_rows,
                Eigen::Index want_cols, const char* name) {
  std::ostringstream s;
  s << "expected shape (" << want_rows << ", " << want_cols << "), got (" << rows << ", " << cols
    << ")";
  throw InvalidParameter(name, s.str());
}

void fail_square(Eigen::Index rows, Eigen::Index cols, const char* name) {
  std::ostringstream s;
  s << "must be a non-empty square matrix, got shape (" << rows << ", " << cols << ")";
  throw InvalidParameter(name, s.str());
}

void fail_order(Eigen::Index n, int fixed, const char* name) {
  throw InvalidParameter(name, "has order " + std::to_string(n) +
                                   " but this instantiation is fixed to order " +
                                   std::to_string(fixed));
}

void finite(double value, const char* name) {
  if (!std::isfinite(value)) {
    throw InvalidParameter(name, "must be finite, got " + num(value));
  }
}

namespace {
[[noreturn]] void fail_unchecked(const char* name) {
  throw InvalidParameter(name, "has entries too large to check (its eigenvalues overflow to "
                               "non-finite values)");
}

double scale_of(const Eigen::MatrixXd& m) { return std::max(1.0, m.cwiseAbs().maxCoeff()); }
}  // namespace

void symmetric(const Eigen::MatrixXd& m, const char* name) {
  if ((m - m.transpose()).cwiseAbs().maxCoeff() > symmetry_tolerance * scale_of(m)) {
    throw InvalidParameter(name, "must be symmetric");
  }
}

double min_eigenvalue(const Eigen::MatrixXd& m) {
  const Eigen::MatrixXd sym = 0.5 * (m + m.transpose());
  return Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd>(sym, Eigen::EigenvaluesOnly)
      .eigenvalues()
      .minCoeff();
}

void positive_definite(const Eigen::MatrixXd& m, const char* name) {
  square(m, name);
  finite(m, name);
  symmetric(m, name);
  const double lo = min_eigenvalue(m);
  if (!std::isfinite(lo)) fail_unchecked(name);
  if (!(lo > 0.0)) {
    throw InvalidParameter(name, "must be positive definite, smallest eigenvalue is " + num(lo));
  }
}

void positive_semidefinite(const Eigen::MatrixXd& m, const char* name) {
  square(m, name);
  finite(m, name);
  symmetric(m, name);
  const double lo = min_eigenvalue(m);
  if (!std::isfinite(lo)) fail_unchecked(name);
  if (lo < -semidefinite_tolerance * scale_of(m)) {
    throw InvalidParameter(name,
                           "must be positive semidefinite, smallest eigenvalue is " + num(lo));
  }
}

Eigen::VectorXcd eigenvalues(const Eigen::MatrixXd& m) {
  return Eigen::EigenSolver<Eigen::MatrixXd>(m, false).eigenvalues();
}

double spectral_abscissa(const Eigen::MatrixXd& m) { return eigenvalues(m).real().maxCoeff(); }

void hurwitz(const Eigen::MatrixXd& m, const char* name) {
  square(m, name);
  finite(m, name);
  const double abscissa = spectral_abscissa(m);
  if (!std::isfinite(abscissa)) fail_unchecked(name);
  if (!(abscissa < 0.0)) {
    throw InvalidParameter(name, "must be Hurwitz (all eigenvalues with negative real part), "
                                 "largest real part is " +
                                     num(abscissa));
  }
}

void positive(double value, const char* name) {
  finite(value, name);
  if (!(value > 0.0)) throw InvalidParameter(name, "must be > 0, got " + num(value));
}

void sign(int s, const char* name) {
  if (s != 1 && s != -1) throw InvalidParameter(name, "must be +1 or -1, got " + std::to_string(s));
}

void band(double lower, double upper, const char* name, Eigen::Index step, Eigen::Index input) {
  if (std::isfinite(lower) && std::isfinite(upper) && lower <= upper) return;
  std::string where;
  if (step >= 0) where = " at step " + std::to_string(step);
  if (input >= 0) where += (step >= 0 ? ", input " : " at input ") + std::to_string(input);
  if (!std::isfinite(lower) || !std::isfinite(upper)) {
    throw InvalidParameter(name, "bounds must be finite" + where);
  }
  throw InvalidParameter(name, "lower bound " + num(lower) + " exceeds upper bound " + num(upper) +
                                   where);
}

}  // namespace check
}  // namespace tmrac
