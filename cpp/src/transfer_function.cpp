#include "tmrac/transfer_function.hpp"

#include <algorithm>
#include <cmath>
#include <complex>

namespace tmrac {
namespace poly {

Eigen::VectorXd trim(const Eigen::VectorXd& p) {
  Eigen::Index i = 0;
  while (i + 1 < p.size() && p(i) == 0.0) ++i;
  return p.tail(p.size() - i);
}

Eigen::VectorXcd roots(const Eigen::VectorXd& coefficients) {
  const Eigen::VectorXd p = trim(coefficients);
  const Eigen::Index n = p.size() - 1;
  if (n <= 0) return Eigen::VectorXcd(0);
  Eigen::MatrixXd C = Eigen::MatrixXd::Zero(n, n);
  C.row(0) = -p.tail(n).transpose() / p(0);
  C.bottomLeftCorner(n - 1, n - 1).setIdentity();
  return check::eigenvalues(C);
}

Eigen::VectorXd from_roots(const Eigen::VectorXcd& r) {
  Eigen::VectorXcd p = Eigen::VectorXcd::Zero(r.size() + 1);
  p(0) = 1.0;
  for (Eigen::Index k = 0; k < r.size(); ++k) {
    for (Eigen::Index i = k + 1; i > 0; --i) p(i) -= r(k) * p(i - 1);
  }
  return p.real();
}

Eigen::VectorXd characteristic(const Eigen::MatrixXd& A) {
  return from_roots(check::eigenvalues(A));
}

Eigen::VectorXd multiply(const Eigen::VectorXd& a, const Eigen::VectorXd& b) {
  Eigen::VectorXd out = Eigen::VectorXd::Zero(a.size() + b.size() - 1);
  for (Eigen::Index i = 0; i < a.size(); ++i) out.segment(i, b.size()) += a(i) * b;
  return out;
}

Eigen::VectorXd mirror(const Eigen::VectorXd& p) {
  Eigen::VectorXd out = p;
  const Eigen::Index n = p.size() - 1;
  for (Eigen::Index i = 0; i <= n; ++i) {
    if ((n - i) % 2 == 1) out(i) = -out(i);
  }
  return out;
}

bool hurwitz(const Eigen::VectorXd& p) {
  const Eigen::VectorXcd r = roots(p);
  return r.size() == 0 || r.real().maxCoeff() < 0.0;
}

}  // namespace poly

void normalize(Eigen::VectorXd& num, Eigen::VectorXd& den, const char* name) {
  check::finite(num, name);
  check::finite(den, name);
  if (den.size() == 0 || num.size() == 0)
    throw InvalidParameter(name, "num and den must be non-empty");
  den = poly::trim(den);
  num = poly::trim(num);
  if (den(0) == 0.0) throw InvalidParameter(name, "den must not be zero");
  if (num.size() == 1 && num(0) == 0.0) throw InvalidParameter(name, "num must not be zero");
  if (num.size() >= den.size()) {
    throw InvalidParameter(name, "must be strictly proper (deg num < deg den), got deg num = " +
                                     std::to_string(num.size() - 1) +
                                     ", deg den = " + std::to_string(den.size() - 1));
  }
  num /= den(0);
  den /= den(0);
}

StateSpace realize(Eigen::VectorXd num, Eigen::VectorXd den, const char* name) {
  normalize(num, den, name);
  const Eigen::Index n = den.size() - 1;
  if (n == 0) throw InvalidParameter(name, "den must have degree >= 1");
  StateSpace ss;
  ss.A = Eigen::MatrixXd::Zero(n, n);
  ss.A.row(0) = -den.tail(n).transpose();
  ss.A.bottomLeftCorner(n - 1, n - 1).setIdentity();
  ss.b = Eigen::VectorXd::Zero(n);
  ss.b(0) = 1.0;
  ss.c = Eigen::VectorXd::Zero(n);
  ss.c.tail(num.size()) = num;
  return ss;
}

void transfer_function(const Eigen::MatrixXd& A, const Eigen::VectorXd& b, const Eigen::VectorXd& c,
                       Eigen::VectorXd& num, Eigen::VectorXd& den) {
  den = poly::characteristic(A);
  const Eigen::VectorXd shifted = poly::characteristic(A - b * c.transpose());
  num = (shifted - den).tail(den.size() - 1);
  // Cancellation leaves round-off where exact coefficients are zero.
  const double scale = std::max(1.0, num.cwiseAbs().maxCoeff());
  for (Eigen::Index i = 0; i < num.size(); ++i) {
    if (std::abs(num(i)) <=
        numerator_cancellation_tolerance * scale * (1.0 + den.cwiseAbs().maxCoeff())) {
      num(i) = 0.0;
    }
  }
  num = poly::trim(num);
}

bool strictly_positive_real(Eigen::VectorXd num, Eigen::VectorXd den, std::string* why) {
  auto fail = [&](const char* reason) {
    if (why) *why = reason;
    return false;
  };
  num = poly::trim(num);
  den = poly::trim(den);
  if (den.size() - num.size() != 1) return fail("relative degree is not one");
  if (!poly::hurwitz(den)) return fail("the denominator is not Hurwitz");
  if (num(0) / den(0) <= 0.0) return fail("the high-frequency gain is not positive");
  const Eigen::VectorXd R = poly::multiply(num, poly::mirror(den));
  const Eigen::Index deg = R.size() - 1;
  // Coefficients of P(w), w = omega^2, highest power first.
  const Eigen::Index m = deg / 2;
  Eigen::VectorXd P(m + 1);
  for (Eigen::Index k = 0; k <= m; ++k) {
    const Eigen::Index power = 2 * (m - k);             // power of s in R
    const double coeff = R(deg - power);
    P(k) = ((m - k) % 2 == 0) ? coeff : -coeff;         // (j omega)^{2i} = (-w)^i
  }
  const double scale = P.cwiseAbs().maxCoeff();
  if (!(P(0) > spr_coefficient_tolerance * scale)) {
    return fail("Re W(jw) does not stay positive as w -> infinity");
  }
  if (!(P(m) > spr_coefficient_tolerance * scale)) return fail("Re W(0) is not positive");
  const Eigen::VectorXcd r = poly::roots(P);
  for (Eigen::Index i = 0; i < r.size(); ++i) {
    if (std::abs(r(i).imag()) <= spr_real_root_tolerance * (1.0 + std::abs(r(i))) &&
        r(i).real() >= 0.0) {
      return fail("Re W(jw) changes sign or touches zero at some frequency");
    }
  }
  return true;
}

}  // namespace tmrac
