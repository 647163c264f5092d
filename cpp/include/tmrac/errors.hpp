// Construction-time validation. Everything here may allocate and throw; the
// real-time step never calls it.
#pragma once

#include <Eigen/Dense>

#include <cmath>
#include <sstream>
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

namespace check {

//! Shortest readable form of a number for messages (std::to_string pads).
inline std::string num(double v) {
  std::ostringstream s;
  s << v;
  return s.str();
}

inline void finite(double value, const char* name) {
  if (!std::isfinite(value)) {
    throw InvalidParameter(name, "must be finite, got " + num(value));
  }
}

template <class Derived>
void finite(const Eigen::MatrixBase<Derived>& m, const char* name) {
  if (!m.allFinite()) throw InvalidParameter(name, "has non-finite entries (NaN or Inf)");
}

template <class Derived>
void shape(const Eigen::MatrixBase<Derived>& m, Eigen::Index rows, Eigen::Index cols,
           const char* name) {
  if (m.rows() != rows || m.cols() != cols) {
    std::ostringstream s;
    s << "expected shape (" << rows << ", " << cols << "), got (" << m.rows() << ", "
      << m.cols() << ")";
    throw InvalidParameter(name, s.str());
  }
}

template <class Derived>
void square(const Eigen::MatrixBase<Derived>& m, const char* name) {
  if (m.rows() != m.cols() || m.rows() == 0) {
    std::ostringstream s;
    s << "must be a non-empty square matrix, got shape (" << m.rows() << ", " << m.cols() << ")";
    throw InvalidParameter(name, s.str());
  }
}

template <class Derived>
void symmetric(const Eigen::MatrixBase<Derived>& m, const char* name) {
  const double scale = std::max(1.0, m.cwiseAbs().maxCoeff());
  if ((m - m.transpose()).cwiseAbs().maxCoeff() > 1e-10 * scale) {
    throw InvalidParameter(name, "must be symmetric");
  }
}

//! Smallest eigenvalue of the symmetric part.
template <class Derived>
double min_eigenvalue(const Eigen::MatrixBase<Derived>& m) {
  const Eigen::MatrixXd sym = 0.5 * (m + m.transpose());
  return Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd>(sym, Eigen::EigenvaluesOnly)
      .eigenvalues()
      .minCoeff();
}

template <class Derived>
void positive_definite(const Eigen::MatrixBase<Derived>& m, const char* name) {
  square(m, name);
  finite(m, name);
  symmetric(m, name);
  const double lo = min_eigenvalue(m);
  if (!(lo > 0.0)) {
    throw InvalidParameter(name, "must be positive definite, smallest eigenvalue is " +
                                     num(lo));
  }
}

template <class Derived>
void positive_semidefinite(const Eigen::MatrixBase<Derived>& m, const char* name) {
  square(m, name);
  finite(m, name);
  symmetric(m, name);
  const double lo = min_eigenvalue(m);
  const double scale = std::max(1.0, m.cwiseAbs().maxCoeff());
  if (lo < -1e-12 * scale) {
    throw InvalidParameter(name, "must be positive semidefinite, smallest eigenvalue is " +
                                     num(lo));
  }
}

//! Largest real part of the eigenvalues.
template <class Derived>
double spectral_abscissa(const Eigen::MatrixBase<Derived>& m) {
  const Eigen::MatrixXd a = m;
  return Eigen::EigenSolver<Eigen::MatrixXd>(a, false).eigenvalues().real().maxCoeff();
}

template <class Derived>
void hurwitz(const Eigen::MatrixBase<Derived>& m, const char* name) {
  square(m, name);
  finite(m, name);
  const double abscissa = spectral_abscissa(m);
  if (!(abscissa < 0.0)) {
    throw InvalidParameter(name, "must be Hurwitz (all eigenvalues with negative real part), "
                                 "largest real part is " + num(abscissa));
  }
}

inline void positive(double value, const char* name) {
  finite(value, name);
  if (!(value > 0.0)) throw InvalidParameter(name, "must be > 0, got " + num(value));
}

inline void sign(int s, const char* name) {
  if (s != 1 && s != -1) throw InvalidParameter(name, "must be +1 or -1, got " + std::to_string(s));
}

inline void band(double lower, double upper, const char* name) {
  if (!std::isfinite(lower) || !std::isfinite(upper)) {
    throw InvalidParameter(name, "bounds must be finite");
  }
  if (lower > upper) {
    throw InvalidParameter(name, "lower bound " + num(lower) +
                                     " exceeds upper bound " + num(upper));
  }
}

//! Fixed-size instantiations accept only their own size.
template <int Fixed>
void order(Eigen::Index n, const char* name) {
  if (Fixed != Eigen::Dynamic && n != Fixed) {
    throw InvalidParameter(name, "has order " + std::to_string(n) +
                                     " but this instantiation is fixed to order " +
                                     std::to_string(Fixed));
  }
}

}  // namespace check
}  // namespace tmrac
