// Shared configurations and helpers for the C++ tests.
#pragma once

#include <Eigen/Core>

#include <cmath>
#include <cstring>
#include <functional>
#include <random>
#include <string>

#include "tmrac/tmrac.hpp"

namespace tt {

//! parameter() of the InvalidParameter thrown by f, or a marker naming what happened instead.
inline std::string thrown_parameter(const std::function<void()>& f) {
  try {
    f();
  } catch (const tmrac::InvalidParameter& e) {
    return e.parameter();
  } catch (const std::exception& e) {
    return std::string("<other exception: ") + e.what() + ">";
  }
  return "<no throw>";
}

using Eigen::MatrixXd;
using Eigen::VectorXd;

//! A controller configuration plus the (to the controller unknown) plant.
struct Case {
  MatrixXd A_r;
  VectorXd b_r;
  tmrac::StateFeedbackParameters p;
  MatrixXd A;  // plant
  VectorXd b;
};

//! SPEC §6, Example 1: a = 1, b = 0.5, a_r = -5, b_r = 2, Q = 5.
inline Case example1() {
  Case c;
  c.A_r = MatrixXd::Constant(1, 1, -5.0);
  c.b_r = VectorXd::Constant(1, 2.0);
  c.p.dt = 1e-3;
  c.p.Q = MatrixXd::Constant(1, 1, 5.0);
  c.p.gamma_i = 9.0 * MatrixXd::Identity(2, 2);
  c.p.gamma_p = 0.6 * MatrixXd::Identity(2, 2);
  c.p.band = {-1.0, 1.0};
  c.p.gamma_c = 1.0;
  c.p.eps = 0.5;
  c.A = MatrixXd::Constant(1, 1, 1.0);
  c.b = VectorXd::Constant(1, 0.5);
  return c;
}

//! Unstable 3-state companion plant, matched by a reference with poles
//! -1, -2, -3; full (non-diagonal) SPD Q, Gamma_I and Gamma_p.
inline Case three_state() {
  Case c;
  c.A_r.resize(3, 3);
  c.A_r << 0, 1, 0, 0, 0, 1, -6, -11, -6;
  c.b_r = (VectorXd(3) << 0, 0, 6).finished();
  c.A.resize(3, 3);
  c.A << 0, 1, 0, 0, 0, 1, 2, -1, 0.5;
  c.b = (VectorXd(3) << 0, 0, 3).finished();
  c.p.dt = 1e-3;
  c.p.Q.resize(3, 3);
  c.p.Q << 2.0, 0.3, 0.0, 0.3, 1.0, 0.2, 0.0, 0.2, 1.0;
  MatrixXd L(4, 4);
  L << 1.0, 0.0, 0.0, 0.0, 0.4, 1.2, 0.0, 0.0, -0.3, 0.5, 0.9, 0.0, 0.2, -0.6, 0.3, 1.1;
  c.p.gamma_i = 2.0 * L * L.transpose() + 0.5 * MatrixXd::Identity(4, 4);
  c.p.gamma_p = 0.05 * L * L.transpose();
  c.p.band = {-1.0, 1.0};
  c.p.gamma_c = 2.0;
  c.p.eps = 0.5;
  return c;
}

//! Output feedback, order 2: W_r = 1/(s + 1), plant (s + 3)/(s^2 + 3s - 10) (unstable),
//! lambda = s + 2, diagonal gains.
struct OutputFeedbackCase {
  tmrac::StateSpace reference, plant;
  tmrac::OutputFeedbackParameters p;
};

inline OutputFeedbackCase output_feedback2() {
  OutputFeedbackCase c;
  c.reference = tmrac::realize(VectorXd::Constant(1, 1.0), (VectorXd(2) << 1.0, 1.0).finished());
  c.plant = tmrac::realize((VectorXd(2) << 1.0, 3.0).finished(),
                           (VectorXd(3) << 1.0, 3.0, -10.0).finished());
  c.p.dt = 1e-3;
  c.p.gamma_i = 5.0 * MatrixXd::Identity(4, 4);
  c.p.gamma_p = 0.5 * MatrixXd::Identity(4, 4);
  c.p.lambda = (VectorXd(2) << 1.0, 2.0).finished();
  return c;
}

constexpr double pi = 3.14159265358979323846;

//! A bounded, exciting reference: square wave plus sines.
inline double reference(double t, double amplitude) {
  const double square = std::sin(2.0 * pi * t / 4.0) >= 0.0 ? 1.0 : -1.0;
  return amplitude * (square + 0.3 * std::sin(1.3 * t) + 0.2 * std::sin(4.1 * t));
}

inline bool bitwise_equal(double a, double b) { return std::memcmp(&a, &b, sizeof a) == 0; }

template <class A, class B>
bool bitwise_equal(const Eigen::MatrixBase<A>& a, const Eigen::MatrixBase<B>& b) {
  if (a.rows() != b.rows() || a.cols() != b.cols()) return false;
  for (Eigen::Index j = 0; j < a.cols(); ++j)
    for (Eigen::Index i = 0; i < a.rows(); ++i)
      if (!bitwise_equal(double(a(i, j)), double(b(i, j)))) return false;
  return true;
}

inline MatrixXd random_matrix(std::mt19937_64& rng, Eigen::Index rows, Eigen::Index cols) {
  std::uniform_real_distribution<double> dist(-1.0, 1.0);
  MatrixXd m(rows, cols);
  for (Eigen::Index j = 0; j < cols; ++j)
    for (Eigen::Index i = 0; i < rows; ++i) m(i, j) = dist(rng);
  return m;
}

//! Random A shifted so that its largest real eigenvalue part is -1.
inline MatrixXd random_hurwitz(std::mt19937_64& rng, Eigen::Index n) {
  const MatrixXd R = random_matrix(rng, n, n);
  const double abscissa = tmrac::check::spectral_abscissa(R);
  return R - (abscissa + 1.0) * MatrixXd::Identity(n, n);
}

inline MatrixXd random_spd(std::mt19937_64& rng, Eigen::Index n) {
  const MatrixXd B = random_matrix(rng, n, n);
  return B * B.transpose() + 0.1 * MatrixXd::Identity(n, n);
}

//! SPEC §9, Example 3: two coupled axes, Λ = diag(0.6, 0.8), B_r = 4 B, box ±0.5.
struct Example3 {
  Eigen::MatrixXd A, B, B_true, A_r, B_r;
  tmrac::MimoParameters p;
};

inline Example3 example3() {
  Example3 c;
  c.A.resize(4, 4);
  c.A << 0, 1, 0, 0, 1, -0.2, 0.5, 0, 0, 0, 0, 1, 0.5, 0, -2, -0.1;
  c.B = Eigen::MatrixXd::Zero(4, 2);
  c.B(1, 0) = 1.0;
  c.B(3, 1) = 1.0;
  c.B_true = c.B * Eigen::Vector2d(0.6, 0.8).asDiagonal();
  c.A_r.resize(4, 4);
  c.A_r << 0, 1, 0, 0, -4, -3.2, 0, 0, 0, 0, 0, 1, 0, 0, -4, -3.2;
  c.B_r = 4.0 * c.B;
  c.p.dt = 1e-3;
  c.p.Q = Eigen::MatrixXd::Identity(4, 4);
  c.p.gamma_i = 10.0 * Eigen::MatrixXd::Identity(6, 6);
  c.p.gamma_p = Eigen::MatrixXd::Identity(6, 6);
  c.p.gamma_c = 1.0;
  c.p.eps = 0.5;
  c.p.lower = Eigen::VectorXd::Constant(2, -0.5);
  c.p.upper = Eigen::VectorXd::Constant(2, 0.5);
  c.p.B = c.B;
  return c;
}

}  // namespace tt
