// Construction-time validation. Everything here may allocate and throw; the
// real-time step never calls it. The checks are compiled once into the tmrac
// library (cpp/src/errors.cpp); the templates here only test a size or
// finiteness and call a compiled function to throw.
#pragma once

#include <Eigen/Core>

#include <stdexcept>
#include <string>

namespace tmrac {

//! Thrown at construction when a parameter is unusable; `parameter()` names it.
class InvalidParameter : public std::invalid_argument {
 public:
  InvalidParameter(const std::string& parameter, const std::string& reason)
      : std::invalid_argument(parameter + ": " + reason), parameter_(parameter), reason_(reason) {}
  const std::string& parameter() const noexcept { return parameter_; }
  const std::string& reason() const noexcept { return reason_; }

 private:
  std::string parameter_;
  std::string reason_;
};

//! The largest plant order a controller is built for. Construction is O(n^3) (order 200:
//! 0.2 s, order 1000: about 30 s) and the output-feedback gains are (2n)^2: an order past
//! this is refused by name rather than left to exhaust memory.
inline constexpr long max_order = 1000;

namespace check {

//! Tolerances of the matrix checks, relative to max(1, max |m_ij|).
//! |m - m^T| up to this still counts as symmetric (round-off of a computed matrix).
inline constexpr double symmetry_tolerance = 1e-10;
//! A smallest eigenvalue down to minus this still counts as positive semidefinite.
inline constexpr double semidefinite_tolerance = 1e-12;

//! Shortest readable form of a number for messages (std::to_string pads).
std::string num(double v);

[[noreturn]] void fail_non_finite(const char* name);
[[noreturn]] void fail_shape(Eigen::Index rows, Eigen::Index cols, Eigen::Index want_rows,
                             Eigen::Index want_cols, const char* name);
[[noreturn]] void fail_square(Eigen::Index rows, Eigen::Index cols, const char* name);
[[noreturn]] void fail_order(Eigen::Index n, int fixed, const char* name);

void finite(double value, const char* name);

template <class Derived>
void finite(const Eigen::MatrixBase<Derived>& m, const char* name) {
  if (!m.allFinite()) fail_non_finite(name);
}

template <class Derived>
void shape(const Eigen::EigenBase<Derived>& m, Eigen::Index rows, Eigen::Index cols,
           const char* name) {
  if (m.rows() != rows || m.cols() != cols) fail_shape(m.rows(), m.cols(), rows, cols, name);
}

//! Non-empty and square.
template <class Derived>
void square(const Eigen::EigenBase<Derived>& m, const char* name) {
  if (m.rows() != m.cols() || m.rows() == 0) fail_square(m.rows(), m.cols(), name);
}

void symmetric(const Eigen::MatrixXd& m, const char* name);

//! Smallest eigenvalue of the symmetric part.
double min_eigenvalue(const Eigen::MatrixXd& m);

void positive_definite(const Eigen::MatrixXd& m, const char* name);
void positive_semidefinite(const Eigen::MatrixXd& m, const char* name);

//! Eigenvalues of a real square matrix (the one place EigenSolver is instantiated).
Eigen::VectorXcd eigenvalues(const Eigen::MatrixXd& m);

//! Largest real part of the eigenvalues.
double spectral_abscissa(const Eigen::MatrixXd& m);

void hurwitz(const Eigen::MatrixXd& m, const char* name);

void positive(double value, const char* name);
void sign(int s, const char* name);
//! lower <= upper, both finite; a step and an input of a band (where >= 0) are named in the error.
void band(double lower, double upper, const char* name, Eigen::Index step = -1,
          Eigen::Index input = -1);

//! Fixed-size instantiations accept only their own size.
template <int Fixed>
void order(Eigen::Index n, const char* name) {
  if (Fixed != Eigen::Dynamic && n != Fixed) fail_order(n, Fixed, name);
}

}  // namespace check
}  // namespace tmrac
