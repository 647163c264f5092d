// The real-time path with basis functions (SPEC §11) must not allocate: StandardBasis::evaluate,
// MimoStateFeedbackTMRAC<N, M, Basis>::step / reset / set_band (fixed-size user bases and
// StandardBasis, monomials and RBFs, one and two inputs), NonlinearPlant::advance (RK4), and a
// step refused for a non-finite phi(x).
// Built with EIGEN_RUNTIME_NO_MALLOC as its own program.
#include "no_malloc_guard.hpp"  // first: it configures Eigen

#define DOCTEST_CONFIG_IMPLEMENT_WITH_MAIN
#include <doctest/doctest.h>

#include <cmath>
#include <limits>
#include <string>

#include "test_support.hpp"

namespace {

using Eigen::MatrixXd;
using Eigen::VectorXd;
constexpr int D = Eigen::Dynamic;
constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

double sink = 0.0;

//! phi(x) = [1, x1, x2, |x1| x2, |x2| x2, x1^3] (Example 4), fixed size.
struct WingRock {
  static constexpr int Size = 6;
  Eigen::Index size() const noexcept { return Size; }
  template <class X, class Out>
  void evaluate(const X& x, Out& out) const noexcept {
    out(0) = 1.0;
    out(1) = x(0);
    out(2) = x(1);
    out(3) = std::abs(x(0)) * x(1);
    out(4) = x(1) * std::abs(x(1));
    out(5) = x(0) * x(0) * x(0);
  }
};

//! 25 Gaussians on a 5 x 5 grid of [-2, 2]^2, fixed size.
struct Grid25 {
  static constexpr int Size = 25;
  Eigen::Matrix<double, 25, 2> centers;
  Grid25() {
    for (int j = 0; j < 25; ++j) centers(j, 0) = -2.0 + (j / 5), centers(j, 1) = -2.0 + (j % 5);
  }
  Eigen::Index size() const noexcept { return Size; }
  template <class X, class Out>
  void evaluate(const X& x, Out& out) const noexcept {
    for (int j = 0; j < 25; ++j) {
      out(j) = std::exp(-(x - centers.row(j).transpose()).squaredNorm() * 2.0);
    }
  }
};

//! StandardBasis with every kind of term, for n states: the constant, monomials with |x|
//! powers, RBFs.
tmrac::BasisSpec mixed_spec(Eigen::Index n) {
  tmrac::BasisSpec s;
  s.constant = true;
  s.powers = Eigen::MatrixXi::Zero(3, n);
  s.abs_powers = Eigen::MatrixXi::Zero(3, n);
  s.powers(0, 0) = 1;
  s.powers(1, n - 1) = 1, s.abs_powers(1, 0) = 1;
  s.powers(2, 0) = 3, s.abs_powers(2, n - 1) = 2;
  s.centers = MatrixXd::Zero(4, n);
  for (Eigen::Index j = 0; j < 4; ++j) s.centers(j, j % n) = 0.5 * static_cast<double>(j) - 0.7;
  s.sigmas = VectorXd::LinSpaced(4, 0.5, 1.5);
  return s;
}

struct Setup {
  MatrixXd A, BL, A_r, B_r, W;
  VectorXd x0;
  tmrac::MimoParameters p;
};

//! n states (pairs of a double integrator each), m = n / 2 inputs, p basis functions.
Setup setup(Eigen::Index n, Eigen::Index p_basis, bool tube) {
  Setup s;
  const Eigen::Index m = n / 2;
  s.A = MatrixXd::Zero(n, n);
  s.A_r = MatrixXd::Zero(n, n);
  MatrixXd B = MatrixXd::Zero(n, m);
  for (Eigen::Index i = 0; i < m; ++i) {
    s.A(2 * i, 2 * i + 1) = 1.0;
    s.A_r(2 * i, 2 * i + 1) = 1.0;
    s.A_r(2 * i + 1, 2 * i) = -4.0;
    s.A_r(2 * i + 1, 2 * i + 1) = -2.0;
    B(2 * i + 1, i) = 1.0;
  }
  s.BL = 3.0 * B;
  s.B_r = 4.0 * B;
  s.W = MatrixXd::Zero(p_basis, m);
  for (Eigen::Index j = 0; j < p_basis; ++j) {
    for (Eigen::Index i = 0; i < m; ++i) s.W(j, i) = 0.1 * std::sin(1.3 * (j + 2 * i));
  }
  s.x0 = VectorXd::Constant(n, 0.4);
  const Eigen::Index nr = n + p_basis + m;
  s.p.dt = 1e-3;
  s.p.gamma_i = 10.0 * MatrixXd::Identity(nr, nr);
  s.p.gamma_p = 0.5 * MatrixXd::Identity(nr, nr);
  s.p.tube = tube;
  s.p.lower = VectorXd::Constant(m, -0.3);
  s.p.upper = VectorXd::Constant(m, 0.3);
  s.p.B = B;
  return s;
}

//! 3000 closed-loop steps (step, advance, a reset every 1000, set_band every 50, refused
//! bands, the caller's state as a dynamic Map), none of which may allocate.
template <int N, int M, class Basis>
void exercise(const char* label, const Setup& s, const Basis& basis, bool nan_phi_check) {
  INFO(std::string(label));
  tmrac::MimoStateFeedbackTMRAC<N, M, Basis> ctrl(s.A_r, s.B_r, s.p, basis);
  tmrac::NonlinearPlant<N, M, Basis> plant(s.A, s.BL, basis, s.W, s.p.dt, s.x0);
  const Eigen::Index n = ctrl.order(), m = ctrl.inputs();
  using Input = typename tmrac::MimoStateFeedbackTMRAC<N, M, Basis>::Input;
  using State = typename tmrac::MimoStateFeedbackTMRAC<N, M, Basis>::State;
  Input r = Input::Zero(m), lo = Input::Zero(m), hi = Input::Zero(m), d = Input::Zero(m);
  State huge = State::Constant(n, 1e120);
  double sum = 0.0;
  int not_ok = 0, refused_accepted = 0, huge_not_refused = 0;

  nm::begin();
  for (int k = 0; k < 3000; ++k) {
    if (k % 1000 == 999) {
      ctrl.reset();
      plant.reset();
    }
    if (k % 50 == 0 && ctrl.tube_enabled()) {
      lo.setConstant(-0.3 + 0.001 * (k % 200)), hi = lo.array() + 0.5;
      ctrl.set_band(lo, hi);
      lo(0) = kNaN;
      refused_accepted += ctrl.set_band(hi, lo) + ctrl.set_band(lo, hi);
      lo(0) = hi(0) - 0.5;
    }
    r.setConstant(k < 1500 ? 0.5 : -0.5);
    const Input* u;
    if (k % 2 == 0) {
      u = &ctrl.step(plant.state(), r);
    } else {  // the caller's vector as a dynamic Map (as from Python)
      u = &ctrl.step(Eigen::Map<const VectorXd>(plant.state().data(), n), r);
    }
    not_ok += ctrl.status() != tmrac::StepStatus::ok;
    sum += u->sum() + ctrl.theta().sum() + ctrl.omega().sum() + ctrl.phi().sum();
    if (nan_phi_check && k % 100 == 7) {  // x1^3 (or the Gaussians' distance) overflows
      ctrl.step(huge, r);
      huge_not_refused += ctrl.status() == tmrac::StepStatus::ok;
    }
    d.setConstant(0.01);
    if (k % 3 == 0) {
      plant.advance(*u);
    } else {
      plant.advance(*u, d);
    }
    sum += plant.state().sum();
  }
  nm::end();

  CHECK_NO_ALLOCATION();
  CHECK(not_ok == 0);
  CHECK(refused_accepted == 0);
  CHECK(huge_not_refused == 0);
  CHECK(std::isfinite(sum));
  sink += sum;
}

}  // namespace

TEST_CASE("basis no-malloc: the detector itself catches an allocation") {
  nm::begin();
  {
    VectorXd v(64);
    v.setOnes();
    sink += v.sum();
    int* p = new int(3);
    sink += *p;
    delete p;
  }
  nm::end();
  CHECK(nm::eigen_failures >= 1);
  CHECK(nm::last_failure.find("heap allocation is forbidden") != std::string::npos);
  CHECK(nm::new_calls >= 1);
}

TEST_CASE("basis no-malloc: StandardBasis::evaluate, monomials, |x| powers and RBFs") {
  for (Eigen::Index n : {1, 2, 4}) {
    const tmrac::StandardBasis basis(mixed_spec(n), n);
    VectorXd out(basis.size()), x = VectorXd::LinSpaced(n, -1.2, 0.9);
    Eigen::Matrix<double, 8, 1> fixed_out;
    nm::begin();
    for (int k = 0; k < 1000; ++k) {
      x(0) += 1e-3;
      basis.evaluate(x, out);
      sink += out.sum();
      basis.evaluate(x, fixed_out);
      auto segment = fixed_out.segment(0, basis.size());
      basis.evaluate(x, segment);
      sink += fixed_out.sum();
    }
    nm::end();
    INFO("n = " << n);
    CHECK_NO_ALLOCATION();
  }
}

TEST_CASE("basis no-malloc: step, reset, set_band and the RK4 plant, every kind of basis") {
  for (bool tube : {true, false}) {
    INFO("tube = " << tube);
    // Example 4's size (n = 2, m = 1): fixed-size user bases and StandardBasis
    exercise<2, 1, WingRock>("<2, 1, WingRock>", setup(2, 6, tube), WingRock(), true);
    exercise<D, D, WingRock>("<D, D, WingRock>", setup(2, 6, tube), WingRock(), true);
    exercise<2, 1, Grid25>("<2, 1, Grid25>", setup(2, 25, tube), Grid25(), false);
    const tmrac::StandardBasis mixed2(mixed_spec(2), 2);
    exercise<D, D, tmrac::StandardBasis>("<D, D, StandardBasis> n = 2",
                                         setup(2, mixed2.size(), tube), mixed2, true);
    exercise<2, 1, tmrac::StandardBasis>("<2, 1, tmrac::StandardBasis>",
                                         setup(2, mixed2.size(), tube), mixed2, true);
    // two inputs (the box QP) with StandardBasis, fixed and dynamic sizes
    const tmrac::StandardBasis mixed4(mixed_spec(4), 4);
    exercise<D, D, tmrac::StandardBasis>("<D, D, StandardBasis> n = 4",
                                         setup(4, mixed4.size(), tube), mixed4, true);
    exercise<4, 2, tmrac::StandardBasis>("<4, 2, tmrac::StandardBasis>",
                                         setup(4, mixed4.size(), tube), mixed4, true);
    // no basis on the nonlinear plant (NoBasis has p = 0: the plant's W is 0 x m)
    exercise<2, 1, tmrac::NoBasis>("<2, 1, tmrac::NoBasis>", setup(2, 0, tube), tmrac::NoBasis(),
                                   false);
  }
}
