// SISO transfer functions num(s)/den(s) (coefficients, highest power first):
// realisation, poles and zeros, relative degree, strict positive realness.
// Setup-time code: allocates and throws; compiled in cpp/src/transfer_function.cpp.
#pragma once

#include <Eigen/Core>

#include <string>

#include "tmrac/errors.hpp"

namespace tmrac {

//! x' = A x + b u, y = c^T x (strictly proper, no feedthrough).
struct StateSpace {
  Eigen::MatrixXd A;
  Eigen::VectorXd b;
  Eigen::VectorXd c;
};

namespace poly {

//! Drops leading zero coefficients (keeps at least one).
Eigen::VectorXd trim(const Eigen::VectorXd& p);

//! Roots of a polynomial (highest power first) as eigenvalues of its companion matrix.
Eigen::VectorXcd roots(const Eigen::VectorXd& coefficients);

//! Monic polynomial with the given roots (complex roots in conjugate pairs).
Eigen::VectorXd from_roots(const Eigen::VectorXcd& r);

//! det(sI - A), highest power first.
Eigen::VectorXd characteristic(const Eigen::MatrixXd& A);

Eigen::VectorXd multiply(const Eigen::VectorXd& a, const Eigen::VectorXd& b);

//! p(-s) from p(s).
Eigen::VectorXd mirror(const Eigen::VectorXd& p);

bool hurwitz(const Eigen::VectorXd& p);

}  // namespace poly

//! Checks num/den and returns them trimmed, den made monic.
void normalize(Eigen::VectorXd& num, Eigen::VectorXd& den, const char* name);

//! Controllable canonical realisation of num/den: A companion of den, b = e_1,
//! c the numerator coefficients aligned to the powers s^{n-1}, ..., 1.
StateSpace realize(Eigen::VectorXd num, Eigen::VectorXd den, const char* name = "tf");

//! Numerator coefficients of c^T (sI - A)^{-1} b up to this, relative to the
//! scale of the computation, are cancellation round-off and set to zero.
inline constexpr double numerator_cancellation_tolerance = 1e-12;

//! (num, den) of c^T (sI - A)^{-1} b, den monic: the numerator is
//! det(sI - A + b c^T) - det(sI - A) (matrix determinant lemma).
void transfer_function(const Eigen::MatrixXd& A, const Eigen::VectorXd& b, const Eigen::VectorXd& c,
                       Eigen::VectorXd& num, Eigen::VectorXd& den);

//! SPR test margins: the leading and constant coefficients of P(w) must exceed this
//! times its largest coefficient; a root of P counts as real when its imaginary part
//! is within the second times (1 + |root|).
inline constexpr double spr_coefficient_tolerance = 1e-12;
inline constexpr double spr_real_root_tolerance = 1e-9;

//! Strictly positive real, for a strictly proper num/den of relative degree one:
//! den Hurwitz, high-frequency gain > 0, and Re W(jw) > 0 for all w with
//! w^2 Re W(jw) bounded away from 0 as w grows. Re W(jw) has the sign of
//! P(w^2) = Re[num(jw) den(-jw)], a polynomial in w^2 checked for roots on [0, inf).
bool strictly_positive_real(Eigen::VectorXd num, Eigen::VectorXd den, std::string* why);

}  // namespace tmrac
