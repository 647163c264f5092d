// MIMO state feedback (SPEC §9), MimoStateFeedbackTMRAC<N, M>:
//  * with one input (B = B_r = b_r) it is StateFeedbackTMRAC step for step, bit for bit, in
//    every configuration, at fixed size (<N, 1> against <N>) and dynamic size;
//  * fixed <4, 2> against Eigen::Dynamic on Example 3: the same closed loop to rounding, and
//    (states made equal at the start of each step) every signal bit for bit except v, whose
//    two dot products of size n + m = 6 Eigen sums in another order at fixed size;
//  * every bad parameter throws InvalidParameter naming it;
//  * state() / set_state() continue bit for bit; a refused state changes nothing.
#include <doctest/doctest.h>

#include <algorithm>
#include <cmath>
#include <functional>
#include <limits>
#include <map>
#include <sstream>
#include <string>
#include <type_traits>
#include <vector>

#include "test_support.hpp"

namespace {

using Eigen::MatrixXd;
using Eigen::VectorXd;
using Eigen::VectorXi;
constexpr double kInf = std::numeric_limits<double>::infinity();
constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

// ---- m = 1: the single-input controller, bit for bit --------------------------------------

//! The MIMO parameters of a single-input case: B = b_r and every field of the SISO ones.
tmrac::MimoParameters mimo_of(const tt::Case& c) {
  const tmrac::StateFeedbackParameters& p = c.p;
  tmrac::MimoParameters q;
  q.dt = p.dt;
  q.gamma_i = p.gamma_i;
  q.gamma_p = p.gamma_p;
  q.tube = p.tube;
  q.lower = VectorXd::Constant(1, p.band.lower);
  q.upper = VectorXd::Constant(1, p.band.upper);
  q.gamma_c = p.gamma_c;
  q.eps = p.eps;
  q.sign = VectorXi::Constant(1, p.sign);
  if (p.theta0.size() != 0) q.theta0 = MatrixXd(p.theta0);
  q.parametrization = p.parametrization;
  q.robust = p.robust;
  q.robust.box_lower.resize(0);
  q.robust.box_upper.resize(0);
  if (p.robust.box_lower.size() != 0) {
    q.box_lower = MatrixXd(p.robust.box_lower);
    q.box_upper = MatrixXd(p.robust.box_upper);
  }
  q.u_max = VectorXd::Constant(1, p.u_max);
  q.hedge = p.hedge;
  q.Q = p.Q;
  q.B = MatrixXd(c.b_r);
  q.xr0 = p.xr0;
  const tmrac::Objective& o = p.objective;  // SPEC §10: R is the MIMO R, the rest objective
  q.R = MatrixXd::Constant(1, 1, o.R);
  q.objective.R_rate = MatrixXd::Constant(1, 1, o.R_rate);
  q.objective.W = MatrixXd::Constant(1, 1, o.W);
  q.objective.preference = o.preference;
  q.objective.u_pref = VectorXd::Constant(1, o.u_pref);
  q.objective.u_bound = o.u_bound;
  return q;
}

//! One configuration: a name and the change from the case's parameters (m: regressor size).
struct Option {
  const char* name;
  void (*apply)(tmrac::StateFeedbackParameters& p, Eigen::Index m);
};

//! Every option that changes what a step runs (test_no_malloc.cpp's list).
const Option kOptions[] = {
    {"default", [](tmrac::StateFeedbackParameters&, Eigen::Index) {}},
    {"sigma", [](tmrac::StateFeedbackParameters& p, Eigen::Index) { p.robust.sigma = 0.1; }},
    {"switching sigma",
     [](tmrac::StateFeedbackParameters& p, Eigen::Index) {
       p.robust.sigma0 = 0.5;
       p.robust.M0 = 0.5;  // small: active in the run
     }},
    {"e-modification", [](tmrac::StateFeedbackParameters& p, Eigen::Index) { p.robust.nu = 0.2; }},
    {"dead zone",
     [](tmrac::StateFeedbackParameters& p, Eigen::Index) { p.robust.dead_zone = 0.02; }},
    {"ball",
     [](tmrac::StateFeedbackParameters& p, Eigen::Index) {
       p.theta0.resize(0);
       p.robust.ball_radius = 1.5;
     }},
    {"box",
     [](tmrac::StateFeedbackParameters& p, Eigen::Index m) {
       p.theta0.resize(0);
       p.robust.box_lower = VectorXd::Constant(m, -1.0);
       p.robust.box_upper = VectorXd::Constant(m, 1.0);
     }},
    {"u_max with hedging",
     [](tmrac::StateFeedbackParameters& p, Eigen::Index) {
       p.u_max = 1.0;
       p.hedge = true;
     }},
    {"u_max without hedging",
     [](tmrac::StateFeedbackParameters& p, Eigen::Index) {
       p.u_max = 1.0;
       p.hedge = false;
     }},
    {"parametrization 2",
     [](tmrac::StateFeedbackParameters& p, Eigen::Index) { p.parametrization = 2; }},
    {"classical (tube off)",
     [](tmrac::StateFeedbackParameters& p, Eigen::Index) { p.tube = false; }},
    {"all robust options and a limit",
     [](tmrac::StateFeedbackParameters& p, Eigen::Index m) {
       p.theta0.resize(0);
       p.robust.sigma = 0.05;
       p.robust.sigma0 = 0.5;
       p.robust.M0 = 0.5;
       p.robust.nu = 0.1;
       p.robust.dead_zone = 0.01;
       p.robust.ball_radius = 3.0;
       p.robust.box_lower = VectorXd::Constant(m, -2.0);
       p.robust.box_upper = VectorXd::Constant(m, 2.0);
       p.u_max = 1.5;
     }},
    {"objective R, R_rate, W, u_pref",
     [](tmrac::StateFeedbackParameters& p, Eigen::Index) {
       p.objective.R = 2.0;
       p.objective.R_rate = 0.5;
       p.objective.W = 0.3;
       p.objective.u_pref = 0.2;
     }},
    {"objective nearest_zero",
     [](tmrac::StateFeedbackParameters& p, Eigen::Index) {
       p.objective.W = 1.0;
       p.objective.preference = tmrac::Objective::Preference::nearest_zero;
     }},
    {"objective u_bound",
     [](tmrac::StateFeedbackParameters& p, Eigen::Index) { p.objective.u_bound = 2.0; }},
    {"theta0 and xr0 given",
     [](tmrac::StateFeedbackParameters& p, Eigen::Index m) {
       p.theta0 = VectorXd::LinSpaced(m, -0.3, 0.4);
       p.xr0 = VectorXd::LinSpaced(m - 1, 0.2, -0.1);
     }},
};

//! Per signal: steps that differed (bitwise), the first one and the largest difference.
class Differences {
 public:
  void add(const char* name, double a, double b, int k) {
    if (tt::bitwise_equal(a, b)) return;
    Entry& e = entries_[name];
    if (e.count++ == 0) e.first = k;
    e.max = std::max(e.max, std::abs(a - b));  // 0 for zeros of opposite sign
  }
  template <class A, class B>
  void add(const char* name, const Eigen::MatrixBase<A>& a, const Eigen::MatrixBase<B>& b, int k) {
    if (a.rows() != b.rows() || a.cols() != b.cols()) {
      add(name, 0.0, kNaN, k);
      return;
    }
    for (Eigen::Index j = 0; j < a.cols(); ++j) {
      for (Eigen::Index i = 0; i < a.rows(); ++i) {
        if (!tt::bitwise_equal(double(a(i, j)), double(b(i, j)))) {
          add(name, double(a(i, j)), double(b(i, j)), k);
          return;
        }
      }
    }
  }
  bool none() const { return entries_.empty(); }
  bool has(const std::string& name) const { return entries_.count(name) != 0; }
  std::string report() const {
    std::ostringstream s;
    for (const auto& [name, e] : entries_) {
      s << name << ": " << e.count << " steps, first " << e.first << ", max |diff| " << e.max
        << "; ";
    }
    return s.str();
  }

 private:
  struct Entry {
    int count = 0, first = -1;
    double max = 0.0;
  };
  std::map<std::string, Entry> entries_;
};

//! StateFeedbackTMRAC<N> against MimoStateFeedbackTMRAC<NM, MM> (MM = 1 or Dynamic) on the
//! same samples (the SISO plant's), every signal and state after every step, plus the two
//! plants (LinearPlant<N>, MimoLinearPlant<NM, MM>) driven by their controller's u.
template <int N, int NM, int MM>
void same_as_siso(const tt::Case& c, const Option& option, int steps = 3000) {
  tt::Case cc = c;
  const Eigen::Index n = c.A_r.rows();
  option.apply(cc.p, n + 1);
  tmrac::StateFeedbackTMRAC<N> siso(tmrac::ReferenceModel(cc.A_r, cc.b_r), cc.p);
  tmrac::MimoStateFeedbackTMRAC<NM, MM> mimo(cc.A_r, MatrixXd(cc.b_r), mimo_of(cc));
  REQUIRE(mimo.inputs() == 1);
  REQUIRE(mimo.order() == n);
  tmrac::LinearPlant<N> plant(cc.A, cc.b, cc.p.dt);
  tmrac::MimoLinearPlant<NM, MM> mplant(cc.A, MatrixXd(cc.b), cc.p.dt);
  using In = Eigen::Matrix<double, MM, 1>;
  In r1 = In::Zero(1), d1 = In::Constant(1, 0.01), lo = In::Zero(1), hi = In::Zero(1);
  Differences d;
  int clamped = 0, interior = 0, limited = 0, hedged = 0;
  for (int k = 0; k < steps; ++k) {
    if (k == 2 * steps / 3) {
      siso.reset(), mimo.reset(), plant.reset(), mplant.reset();
    }
    if (k % 50 == 0) {
      lo(0) = -1.0 + 0.001 * (k % 200), hi(0) = 0.5 + 0.002 * (k % 100);
      const bool a = siso.set_band(lo(0), hi(0)), b = mimo.set_band(lo, hi);
      d.add("set_band", a, b, k);
    }
    const double r = tt::reference(k * cc.p.dt, n == 1 ? 3.0 : 1.0);
    r1(0) = r;
    const double u = siso.step(plant.state(), r);
    const In um = mimo.step(plant.state(), r1);
    d.add("status", static_cast<int>(siso.status()), static_cast<int>(mimo.status()), k);
    d.add("u", u, um(0), k);
    d.add("e", siso.e(), mimo.e(), k);
    d.add("xr", siso.xr(), mimo.xr(), k);
    d.add("S = s", siso.S(), mimo.s()(0), k);
    d.add("omega", siso.omega(), mimo.omega(), k);
    d.add("eta", siso.eta(), mimo.eta(), k);
    d.add("theta", siso.theta(), mimo.theta(), k);
    d.add("theta_c", siso.theta_c(), mimo.theta_c()(0, 0), k);
    d.add("v", siso.v(), mimo.v()(0), k);
    d.add("uc", siso.uc(), mimo.uc()(0), k);
    d.add("ua", siso.ua(), mimo.ua()(0), k);
    d.add("u_command", siso.u_command(), mimo.u_command()(0), k);
    d.add("hedge", siso.hedge(), mimo.hedge()(0), k);
    d.add("control_lost", siso.control_lost(), mimo.control_lost(), k);
    d.add("xr_state", siso.xr_state(), mimo.xr_state(), k);
    d.add("theta_i_state", siso.theta_i_state(), mimo.theta_i_state(), k);
    d.add("theta_c_state", siso.theta_c_state(), mimo.theta_c_state()(0, 0), k);
    (siso.uc() == lo(0) || siso.uc() == hi(0) ? clamped : interior)++;
    limited += siso.u() != siso.u_command();
    hedged += siso.hedge() != 0.0;
    plant.advance(u, 0.01);
    mplant.advance(um, d1);
    d.add("plant state", plant.state(), mplant.state(), k);
  }
  INFO("option: " << std::string(option.name) << ", n = " << n);
  CHECK_MESSAGE(d.none(), d.report());
  CHECK(std::isfinite(siso.u()));
  const std::string name = option.name;
  if (name == "default") {  // the run exercises the tube both ways
    CHECK(clamped > 0);
    CHECK(interior > 0);
  }
  if (name == "u_max without hedging") CHECK(hedged == 0);
  if (n == 1 && name.rfind("u_max", 0) == 0) CHECK(limited > 0);  // r = ±3 saturates u_max = 1
  if (n == 1 && name == "u_max with hedging") CHECK(hedged > 0);
}

//! Example 1 with a negative input gain: b = -0.5, sign -1.
tt::Case example1_negative() {
  tt::Case c = tt::example1();
  c.b = -c.b;
  c.p.sign = -1;
  return c;
}

//! The 3-state case with b_r dense, so that P b_r sums three non-zero products (the
//! tt:: cases have one non-zero entry in b_r, where any order of the sum gives one result).
tt::Case dense_input() {
  tt::Case c = tt::three_state();
  c.b_r = (VectorXd(3) << 0.5, -1.5, 6.0).finished();
  c.A = c.A_r + c.b_r * (VectorXd(3) << 0.3, 0.2, 0.1).finished().transpose();
  c.b = c.b_r / 2.0;
  return c;
}

}  // namespace

TEST_CASE("mimo m = 1: MimoStateFeedbackTMRAC<N, 1> is StateFeedbackTMRAC<N> bit for bit") {
  const tt::Case c1 = tt::example1(), c1n = example1_negative(), c3 = tt::three_state(),
                 c3d = dense_input();
  for (const Option& option : kOptions) {
    same_as_siso<1, 1, 1>(c1, option);
    same_as_siso<1, 1, 1>(c1n, option);
    same_as_siso<3, 3, 1>(c3, option);
    same_as_siso<3, 3, 1>(c3d, option);
  }
}

TEST_CASE("mimo m = 1: MimoStateFeedbackTMRAC<Dynamic, Dynamic> is StateFeedbackTMRAC<Dynamic>") {
  const tt::Case c1 = tt::example1(), c1n = example1_negative(), c3 = tt::three_state(),
                 c3d = dense_input();
  constexpr int D = Eigen::Dynamic;
  for (const Option& option : kOptions) {
    same_as_siso<D, D, D>(c1, option);
    same_as_siso<D, D, D>(c1n, option);
    same_as_siso<D, D, D>(c3, option);
    same_as_siso<D, D, D>(c3d, option);
  }
}

TEST_CASE("mimo m = 1: B omitted (B = B_r) is the same controller as B = b_r given") {
  tt::Case c = tt::three_state();
  tmrac::MimoParameters with_b = mimo_of(c), without_b = with_b;
  without_b.B.resize(0, 0);
  tmrac::MimoStateFeedbackTMRAC<> a(c.A_r, MatrixXd(c.b_r), with_b),
      b(c.A_r, MatrixXd(c.b_r), without_b);
  tmrac::LinearPlant<> plant(c.A, c.b, c.p.dt);
  VectorXd r(1);
  for (int k = 0; k < 1000; ++k) {
    r(0) = tt::reference(k * c.p.dt, 1.0);
    const double ua = a.step(plant.state(), r)(0), ub = b.step(plant.state(), r)(0);
    REQUIRE(tt::bitwise_equal(ua, ub));
    plant.advance(ua);
  }
}

// ---- fixed <4, 2> against Eigen::Dynamic: Example 3 -----------------------------------------

namespace {

using tt::Example3;
using tt::example3;

//! r of Example 3: [1, -1] for t < 10 s, then [-1, 0.5].
Eigen::Vector2d example3_r(int k, double dt) {
  return k * dt < 10.0 ? Eigen::Vector2d(1.0, -1.0) : Eigen::Vector2d(-1.0, 0.5);
}

//! Example 3 with a non-identity R (the H = Gᵀ(RG), f = Gᵀ(Rv) path).
Example3 example3_weighted() {
  Example3 c = example3();
  c.p.R = (MatrixXd(2, 2) << 2.0, 0.5, 0.5, 1.0).finished();
  return c;
}

struct Trace3 {
  std::vector<double> u, uc, theta, theta_c, x;
};

template <int N, int M>
Trace3 run3(const Example3& c, int steps) {
  tmrac::MimoStateFeedbackTMRAC<N, M> ctrl(c.A_r, c.B_r, c.p);
  tmrac::MimoLinearPlant<N, M> plant(c.A, c.B_true, c.p.dt);
  Trace3 t;
  auto put = [](std::vector<double>& v, const auto& a) {
    for (Eigen::Index j = 0; j < a.cols(); ++j)
      for (Eigen::Index i = 0; i < a.rows(); ++i) v.push_back(a(i, j));
  };
  for (int k = 0; k < steps; ++k) {
    const auto& u = ctrl.step(plant.state(), example3_r(k, c.p.dt));
    REQUIRE(ctrl.status() == tmrac::StepStatus::ok);
    put(t.u, u), put(t.uc, ctrl.uc()), put(t.theta, ctrl.theta());
    put(t.theta_c, ctrl.theta_c()), put(t.x, plant.state());
    plant.advance(u);
  }
  return t;
}

//! max |a - b| / max |b| (as test_fixed_vs_dynamic.cpp).
double peak_relative_difference(const std::vector<double>& a, const std::vector<double>& b,
                                double* max_abs = nullptr) {
  REQUIRE(a.size() == b.size());
  double diff = 0.0, peak = 0.0;
  for (std::size_t i = 0; i < a.size(); ++i) {
    REQUIRE(std::isfinite(a[i]));
    diff = std::max(diff, std::abs(a[i] - b[i]));
    peak = std::max(peak, std::abs(b[i]));
  }
  if (max_abs) *max_abs = diff;
  return peak > 0.0 ? diff / peak : diff;
}

}  // namespace

TEST_CASE("mimo fixed <4, 2> vs dynamic: Example 3, the same closed loop to rounding") {
  // Not bit for bit: PIAdaptiveLaw::response's dot products θ_I·ω and (Γ_p ω)·ω have n + m = 6
  // terms, which Eigen sums in another order at fixed size (unrolled, pairwise) than at
  // dynamic size (two packet accumulators); sizes up to 5 sum alike. The next test case
  // pins that as the only source. Measured: max |Δu| 4.4e-15 (first at step 241), |Δx| 8e-16.
  for (const Example3& c : {example3(), example3_weighted()}) {
    const int steps = 20000;  // T = 20 s
    const Trace3 f = run3<4, 2>(c, steps), d = run3<Eigen::Dynamic, Eigen::Dynamic>(c, steps);
    double du = 0.0;
    const double rel_u = peak_relative_difference(f.u, d.u, &du);
    MESSAGE("Example 3" << std::string(c.p.R.size() ? " (R weighted)" : "")
                        << ", fixed <4, 2> vs dynamic: max |du| = " << du << ", peak-relative "
                        << rel_u);
    CHECK(rel_u <= 1e-13);
    CHECK(peak_relative_difference(f.uc, d.uc) <= 1e-13);
    CHECK(peak_relative_difference(f.theta, d.theta) <= 1e-13);
    CHECK(peak_relative_difference(f.theta_c, d.theta_c) <= 1e-13);
    CHECK(peak_relative_difference(f.x, d.x) <= 1e-13);
    // The run exercises the box (u_c clamped and interior) and moves Θ_c off its diagonal.
    int clamped = 0, interior = 0;
    for (double uc : d.uc) (std::abs(uc) == 0.5 ? clamped : interior)++;
    CHECK(clamped > 0);
    CHECK(interior > 0);
    CHECK(d.theta_c[1] == 0.0);                     // Θ_c(1, 0) at step 0, and ...
    CHECK(d.theta_c[d.theta_c.size() - 3] != 0.0);  // ... at the last step
  }
}

TEST_CASE("mimo fixed <4, 2> vs dynamic: from equal states, only v's dot products differ") {
  // Both controllers take the same x (the dynamic plant's) and, after each step, the fixed
  // one is given the dynamic one's state: a difference in a step is then that step's own.
  // In order of evaluation: e, s, ω, η, Θ bitwise equal always; v differs in ~40 % of the
  // steps by an ulp or two (the dot products above); wherever v is equal, u_c (the QP: its
  // H, f, LDLT and substitutions), u_a, u, the hedge and every next state are equal too.
  // (With Eigen's triangular solvers in the QP, u_c at step 0, v = 0, was (-0, +0) at fixed
  // and (+0, -0) at dynamic size: the fixed-size solver updates a zero right-hand side,
  // -0 - 0·(-0) = +0, the dynamic one skips it. The QP's own loops sum alike at both sizes.)
  for (const Example3& c : {example3(), example3_weighted()}) {
    tmrac::MimoStateFeedbackTMRAC<4, 2> f(c.A_r, c.B_r, c.p);
    tmrac::MimoStateFeedbackTMRAC<> d(c.A_r, c.B_r, c.p);
    tmrac::MimoLinearPlant<> plant(c.A, c.B_true, c.p.dt);
    Differences always, where_v_equal;
    int v_differs = 0;
    double v_max = 0.0, v_peak = 0.0;
    const int steps = 20000;
    for (int k = 0; k < steps; ++k) {
      const VectorXd x = plant.state();
      const Eigen::Vector2d r = example3_r(k, c.p.dt);
      f.step(x, r);
      d.step(x, r);
      always.add("e", f.e(), d.e(), k);
      always.add("xr", f.xr(), d.xr(), k);
      always.add("s", f.s(), d.s(), k);
      always.add("omega", f.omega(), d.omega(), k);
      always.add("eta", f.eta(), d.eta(), k);
      always.add("theta", f.theta(), d.theta(), k);
      always.add("theta_c", f.theta_c(), d.theta_c(), k);
      always.add("qp candidates", f.qp_candidates(), d.qp_candidates(), k);
      v_peak = std::max(v_peak, d.v().cwiseAbs().maxCoeff());
      if (!tt::bitwise_equal(f.v(), d.v())) {
        ++v_differs;
        v_max = std::max(v_max, (f.v() - d.v()).cwiseAbs().maxCoeff());
      } else {
        where_v_equal.add("uc", f.uc(), d.uc(), k);
        where_v_equal.add("ua", f.ua(), d.ua(), k);
        where_v_equal.add("u", f.u(), d.u(), k);
        where_v_equal.add("u_command", f.u_command(), d.u_command(), k);
        where_v_equal.add("hedge", f.hedge(), d.hedge(), k);
        where_v_equal.add("xr_state", f.xr_state(), d.xr_state(), k);
        where_v_equal.add("theta_i_state", f.theta_i_state(), d.theta_i_state(), k);
        where_v_equal.add("theta_c_state", f.theta_c_state(), d.theta_c_state(), k);
      }
      f.set_state(d.state());
      plant.advance(d.u());
    }
    INFO("R weighted: " << (c.p.R.size() != 0));
    CHECK_MESSAGE(always.none(), always.report());
    CHECK_MESSAGE(where_v_equal.none(), where_v_equal.report());
    CHECK(v_max <= 1e-14 * std::max(v_peak, 1.0));  // a few ulps of the largest |v|
    MESSAGE("v differs (fixed vs dynamic, equal states) in " << v_differs << " of " << steps
                                                             << " steps, max |dv| " << v_max);
  }
}

TEST_CASE("mimo fixed vs dynamic: the adaptive law's response alone (the source of the above)") {
  // PIAdaptiveLaw<6> against PIAdaptiveLaw<Dynamic> on the same θ_I, ω and S: documents that
  // the response (θ_I·ω − S (Γ_p ω)·ω) itself differs; at 5 terms or fewer it does not.
  std::mt19937_64 rng(7);
  auto count = [&](auto fixed_tag, Eigen::Index m) {
    constexpr int R = decltype(fixed_tag)::value;
    const MatrixXd gi = MatrixXd::Identity(m, m), gp = 0.7 * MatrixXd::Identity(m, m);
    int differ = 0;
    for (int t = 0; t < 2000; ++t) {
      const VectorXd theta0 = tt::random_matrix(rng, m, 1), omega = tt::random_matrix(rng, m, 1);
      tmrac::PIAdaptiveLaw<R> a(m, gi, gp, theta0, 1e-3, 1);
      tmrac::PIAdaptiveLaw<> b(m, gi, gp, theta0, 1e-3, 1);
      const Eigen::Matrix<double, R, 1> w = omega;
      differ += !tt::bitwise_equal(a.response(w, 0.37), b.response(omega, 0.37));
    }
    return differ;
  };
  CHECK(count(std::integral_constant<int, 3>{}, 3) == 0);
  CHECK(count(std::integral_constant<int, 5>{}, 5) == 0);
  const int six = count(std::integral_constant<int, 6>{}, 6);
  MESSAGE("PIAdaptiveLaw<6> vs <Dynamic>: response differs in " << six << " of 2000 cases");
}

// ---- validation ---------------------------------------------------------------------------

namespace {

template <int N = Eigen::Dynamic, int M = Eigen::Dynamic>
std::string rejected(const Example3& c) {
  return tt::thrown_parameter([c] { tmrac::MimoStateFeedbackTMRAC<N, M>(c.A_r, c.B_r, c.p); });
}

//! Example 3 with one change: the parameter named, at dynamic and at fixed <4, 2> size.
void expect_rejected(const char* parameter, const std::function<void(Example3&)>& edit) {
  Example3 c = example3();
  edit(c);
  INFO("expected parameter " << std::string(parameter));
  CHECK(rejected(c) == std::string(parameter));
  if (c.A_r.rows() == 4 && c.B_r.cols() == 2) CHECK(rejected<4, 2>(c) == std::string(parameter));
}

}  // namespace

TEST_CASE("mimo validation: good configurations do not throw") {
  Example3 c = example3();
  CHECK(rejected(c) == "<no throw>");
  CHECK(rejected<4, 2>(c) == "<no throw>");
  CHECK(rejected<4, Eigen::Dynamic>(c) == "<no throw>");
  Example3 minimal = c;  // B, Q, gamma_p, sign, R defaulted; classical
  minimal.p.B.resize(0, 0);
  minimal.p.Q.resize(0, 0);
  minimal.p.gamma_p.resize(0, 0);
  minimal.p.tube = false;
  minimal.p.lower.resize(0);
  minimal.p.upper.resize(0);
  CHECK(rejected(minimal) == "<no throw>");
  Example3 other = c;  // B ≠ B_r/4 but B_r in its range; signs -1; a degenerate band
  other.p.B = c.B * Eigen::Vector2d(-2.0, 0.5).asDiagonal();
  other.p.sign = (VectorXi(2) << -1, 1).finished();
  other.p.lower(1) = other.p.upper(1) = 0.25;
  other.p.u_max = (VectorXd(2) << 3.0, kInf).finished();
  CHECK(rejected(other) == "<no throw>");
  Example3 square = c;  // m = n
  square.B_r = 2.0 * MatrixXd::Identity(4, 4);
  square.p.B = MatrixXd::Identity(4, 4);
  square.p.gamma_i = MatrixXd::Identity(8, 8);
  square.p.gamma_p = MatrixXd::Identity(8, 8);
  square.p.lower = -VectorXd::Ones(4);
  square.p.upper = VectorXd::Ones(4);
  CHECK(rejected(square) == "<no throw>");
  CHECK(rejected<4, 4>(square) == "<no throw>");
}

TEST_CASE("mimo validation: each bad parameter is named") {
  // B, B_r
  expect_rejected("B", [](Example3& c) { c.p.B.col(1) = c.p.B.col(0); });  // rank 1
  expect_rejected("B", [](Example3& c) { c.p.B.col(1) = 1e-12 * c.p.B.col(1); });  // nearly
  expect_rejected("B", [](Example3& c) { c.p.B = MatrixXd::Ones(3, 2); });
  expect_rejected("B", [](Example3& c) { c.p.B(0, 0) = kNaN; });
  expect_rejected("B_r", [](Example3& c) { c.B_r(0, 0) = 1.0; });  // outside range(B)
  expect_rejected("B_r", [](Example3& c) { c.B_r.col(1).setZero(); });
  expect_rejected("B_r", [](Example3& c) { c.B_r(2, 1) = kInf; });
  expect_rejected("B_r", [](Example3& c) { c.B_r = MatrixXd::Ones(3, 2); });
  // m > n
  expect_rejected("B_r", [](Example3& c) {
    c.A_r = -MatrixXd::Identity(1, 1);
    c.B_r = MatrixXd::Ones(1, 2);
    c.p.B.resize(0, 0);
  });
  // m > 8 (n = m = 9)
  expect_rejected("B_r", [](Example3& c) {
    c.A_r = -MatrixXd::Identity(9, 9);
    c.B_r = MatrixXd::Identity(9, 9);
    c.p.B.resize(0, 0);
    c.p.Q.resize(0, 0);
    c.p.gamma_i = MatrixXd::Identity(18, 18);
    c.p.gamma_p.resize(0, 0);
    c.p.lower = -VectorXd::Ones(9);
    c.p.upper = VectorXd::Ones(9);
  });
  // A_r
  expect_rejected("A_r", [](Example3& c) { c.A_r(1, 0) = 4.0; });  // not Hurwitz
  expect_rejected("A_r", [](Example3& c) { c.A_r = MatrixXd::Identity(4, 3); });
  // tube sizes and order
  expect_rejected("tube lower", [](Example3& c) { c.p.lower = VectorXd::Constant(3, -0.5); });
  expect_rejected("tube upper", [](Example3& c) { c.p.upper = VectorXd::Constant(1, 0.5); });
  expect_rejected("tube lower", [](Example3& c) { c.p.lower.resize(0); });
  expect_rejected("tube", [](Example3& c) { c.p.lower(1) = 0.6; });  // lower > upper
  expect_rejected("tube", [](Example3& c) { c.p.upper(0) = kNaN; });
  expect_rejected("tube", [](Example3& c) { c.p.upper(0) = kInf; });
  // sign
  expect_rejected("sign", [](Example3& c) { c.p.sign = (VectorXi(2) << 1, 0).finished(); });
  expect_rejected("sign", [](Example3& c) { c.p.sign = (VectorXi(2) << 2, 1).finished(); });
  expect_rejected("sign", [](Example3& c) { c.p.sign = VectorXi::Ones(3); });
  // theta0
  expect_rejected("theta0", [](Example3& c) { c.p.theta0 = MatrixXd::Zero(6, 1); });
  expect_rejected("theta0", [](Example3& c) { c.p.theta0 = MatrixXd::Zero(5, 2); });
  expect_rejected("theta0", [](Example3& c) {
    c.p.theta0 = MatrixXd::Zero(6, 2);
    c.p.theta0(3, 1) = kNaN;
  });
  // R
  expect_rejected("R", [](Example3& c) { c.p.R = (MatrixXd(2, 2) << 1, 2, 2, 1).finished(); });
  expect_rejected("R", [](Example3& c) { c.p.R = MatrixXd::Zero(2, 2); });
  expect_rejected("R", [](Example3& c) { c.p.R = -MatrixXd::Identity(2, 2); });
  expect_rejected("R", [](Example3& c) { c.p.R = MatrixXd::Identity(3, 3); });
  expect_rejected("R", [](Example3& c) { c.p.R = (MatrixXd(2, 2) << 1, 0.5, 0, 1).finished(); });
  expect_rejected("R", [](Example3& c) { c.p.R = MatrixXd::Constant(2, 2, kNaN); });
  // u_max
  expect_rejected("u_max", [](Example3& c) { c.p.u_max = (VectorXd(2) << 1.0, 0.0).finished(); });
  expect_rejected("u_max", [](Example3& c) { c.p.u_max = (VectorXd(2) << -1.0, 1.0).finished(); });
  expect_rejected("u_max", [](Example3& c) { c.p.u_max = (VectorXd(2) << kNaN, 1.0).finished(); });
  expect_rejected("u_max", [](Example3& c) { c.p.u_max = VectorXd::Ones(3); });
  // the rest
  expect_rejected("Q", [](Example3& c) { c.p.Q = MatrixXd::Identity(3, 3); });
  expect_rejected("gamma_i", [](Example3& c) { c.p.gamma_i = MatrixXd::Identity(5, 5); });
  expect_rejected("gamma_i", [](Example3& c) { c.p.gamma_i(0, 0) = -1.0; });
  expect_rejected("gamma_p", [](Example3& c) { c.p.gamma_p = MatrixXd::Identity(5, 5); });
  expect_rejected("gamma_p", [](Example3& c) { c.p.gamma_p(2, 2) = -1.0; });
  expect_rejected("gamma_c", [](Example3& c) { c.p.gamma_c = 0.0; });
  expect_rejected("eps", [](Example3& c) { c.p.eps = -0.5; });
  expect_rejected("dt", [](Example3& c) { c.p.dt = 0.0; });
  expect_rejected("parametrization", [](Example3& c) { c.p.parametrization = 3; });
  expect_rejected("xr0", [](Example3& c) { c.p.xr0 = VectorXd::Zero(3); });
  expect_rejected("xr0", [](Example3& c) { c.p.xr0 = VectorXd::Constant(4, kNaN); });
  // The SISO place of the box is refused, not ignored: several inputs take it as a matrix.
  expect_rejected("robust.box_lower", [](Example3& c) {
    c.p.robust.box_lower = VectorXd::Constant(6, -1.0);
    c.p.robust.box_upper = VectorXd::Constant(6, 1.0);
  });
  expect_rejected("theta_box lower", [](Example3& c) {
    c.p.box_lower = MatrixXd::Constant(6, 1, -1.0);
    c.p.box_upper = MatrixXd::Constant(6, 2, 1.0);
  });
  expect_rejected("theta_box upper", [](Example3& c) {
    c.p.box_lower = MatrixXd::Constant(6, 2, -1.0);
    c.p.box_upper.resize(0, 0);
  });
  expect_rejected("theta_box", [](Example3& c) {
    c.p.box_lower = MatrixXd::Constant(6, 2, -1.0);
    c.p.box_upper = MatrixXd::Constant(6, 2, 1.0);
    c.p.box_upper(4, 1) = -2.0;
  });
  expect_rejected("theta0", [](Example3& c) {  // outside the box
    c.p.box_lower = MatrixXd::Constant(6, 2, -1.0);
    c.p.box_upper = MatrixXd::Constant(6, 2, 1.0);
    c.p.theta0 = MatrixXd::Constant(6, 2, 2.0);
  });
  expect_rejected("theta_max", [](Example3& c) { c.p.robust.ball_radius = 0.0; });
  expect_rejected("sigma", [](Example3& c) { c.p.robust.sigma = -1.0; });
  expect_rejected("dead_zone", [](Example3& c) { c.p.robust.dead_zone = kNaN; });
}

TEST_CASE("mimo validation: a fixed-size instantiation given another order or inputs") {
  // <4, 2> given 3 states, or 3 inputs: the parameter named is the reference model's, as
  // StateFeedbackTMRAC<N> names "A_r" and as the constructor's own check::order<N>(n, "A_r") /
  // check::order<M>(m, "B_r") would. (Fails on the tree this was written on: the member
  // MimoZoh<N, M> ref_(A_r, B_r, dt), constructed before that check, throws first, naming its
  // own arguments "A" and "B" — "B" being another parameter of this controller.)
  Example3 n3 = example3();
  n3.A_r = n3.A_r.topLeftCorner(3, 3).eval();
  n3.A_r(2, 2) = -1.0;
  n3.B_r = n3.B_r.topRows(3).eval();
  n3.B_r(2, 1) = 1.0;
  n3.p.B.resize(0, 0);
  n3.p.Q.resize(0, 0);
  n3.p.gamma_i = MatrixXd::Identity(5, 5);
  n3.p.gamma_p.resize(0, 0);
  REQUIRE(rejected(n3) == "<no throw>");
  CHECK(rejected<4, 2>(n3) == "A_r");
  CHECK(rejected<4, Eigen::Dynamic>(n3) == "A_r");
  Example3 m3 = example3();
  m3.B_r = (MatrixXd(4, 3) << 0, 0, 1, 4, 0, 0, 0, 0, 0, 0, 4, 0).finished();
  m3.p.B.resize(0, 0);
  m3.p.gamma_i = MatrixXd::Identity(7, 7);
  m3.p.gamma_p.resize(0, 0);
  m3.p.lower = -VectorXd::Ones(3);
  m3.p.upper = VectorXd::Ones(3);
  REQUIRE(rejected(m3) == "<no throw>");
  CHECK(rejected<4, 2>(m3) == "B_r");
  CHECK(rejected<Eigen::Dynamic, 2>(m3) == "B_r");
  // Plants: the matrix named.
  CHECK(tt::thrown_parameter(
            [&] { tmrac::MimoLinearPlant<3, 2>(example3().A, example3().B, 1e-3); }) == "A");
  CHECK(tt::thrown_parameter(
            [&] { tmrac::MimoLinearPlant<4, 3>(example3().A, example3().B, 1e-3); }) == "B");
  CHECK(tt::thrown_parameter([&] {
          tmrac::MimoLinearPlant<>(example3().A, example3().B, 1e-3, VectorXd::Zero(3));
        }) == "x0");
}

// ---- state() / set_state() ----------------------------------------------------------------

namespace {

template <int N, int M>
void continues_bit_for_bit(const Example3& c) {
  using Ctrl = tmrac::MimoStateFeedbackTMRAC<N, M>;
  Ctrl a(c.A_r, c.B_r, c.p);
  tmrac::MimoLinearPlant<N, M> plant(c.A, c.B_true, c.p.dt);
  for (int k = 0; k < 3000; ++k) {
    const auto& u = a.step(plant.state(), example3_r(k, c.p.dt));
    plant.advance(u);
  }
  const tmrac::MimoState saved = a.state();
  const VectorXd x_saved = plant.state();
  std::vector<VectorXd> us;
  for (int k = 3000; k < 4000; ++k) {
    us.push_back(a.step(plant.state(), example3_r(k, c.p.dt)));
    plant.advance(us.back());
  }
  // A fresh controller (and one of the other size) continued from the saved state.
  Ctrl b(c.A_r, c.B_r, c.p);
  tmrac::MimoStateFeedbackTMRAC<> dyn(c.A_r, c.B_r, c.p);
  b.set_state(saved);
  dyn.set_state(saved);
  CHECK(tt::bitwise_equal(b.state().xr, saved.xr));
  CHECK(tt::bitwise_equal(b.state().theta_i, saved.theta_i));
  CHECK(tt::bitwise_equal(b.state().theta_c, saved.theta_c));
  CHECK(tt::bitwise_equal(b.state().u, saved.u));
  CHECK(tt::bitwise_equal(b.state().lower, saved.lower));
  CHECK(tt::bitwise_equal(b.u(), saved.u));  // returned for a bad sample
  tmrac::MimoLinearPlant<N, M> replant(c.A, c.B_true, c.p.dt, x_saved);
  int differ = 0;
  for (int k = 3000; k < 4000; ++k) {
    const auto& u = b.step(replant.state(), example3_r(k, c.p.dt));
    differ += !tt::bitwise_equal(u, us[static_cast<std::size_t>(k - 3000)]);
    replant.advance(u);
  }
  CHECK(differ == 0);
  // The state carries the band.
  Ctrl banded(c.A_r, c.B_r, c.p);
  REQUIRE(banded.set_band(Eigen::Vector2d(-0.2, -0.1), Eigen::Vector2d(0.3, 0.1)));
  b.set_state(banded.state());
  CHECK(b.lower()(0) == -0.2);
  CHECK(b.upper()(1) == 0.1);
}

template <int N, int M>
void refuses_bad_states(const Example3& c) {
  using Ctrl = tmrac::MimoStateFeedbackTMRAC<N, M>;
  Ctrl a(c.A_r, c.B_r, c.p), twin(c.A_r, c.B_r, c.p);
  tmrac::MimoLinearPlant<N, M> plant(c.A, c.B_true, c.p.dt);
  for (int k = 0; k < 500; ++k) {
    const auto& u = a.step(plant.state(), example3_r(k, c.p.dt));
    twin.step(plant.state(), example3_r(k, c.p.dt));
    plant.advance(u);
  }
  const tmrac::MimoState before = a.state();
  const Eigen::Index m = a.inputs();
  auto expect = [&](const char* name, const std::function<void(tmrac::MimoState&)>& edit) {
    tmrac::MimoState s = a.state();
    edit(s);
    INFO("expected " << std::string(name));
    CHECK(tt::thrown_parameter([&] { a.set_state(s); }) == name);
    const tmrac::MimoState after = a.state();
    CHECK(tt::bitwise_equal(after.xr, before.xr));
    CHECK(tt::bitwise_equal(after.theta_i, before.theta_i));
    CHECK(tt::bitwise_equal(after.theta_c, before.theta_c));
    CHECK(tt::bitwise_equal(after.u, before.u));
    CHECK(tt::bitwise_equal(after.lower, before.lower));
    CHECK(tt::bitwise_equal(after.upper, before.upper));
  };
  // Θ_c's diagonal outside S_Λ,jj (1 + Θ_c,jj) >= ε, for each input and either sign.
  for (Eigen::Index j = 0; j < m; ++j) {
    const int s = a.sign()(j);
    const double edge = s > 0 ? c.p.eps - 1.0 : -1.0 - c.p.eps;
    expect("state.theta_c", [&](tmrac::MimoState& st) { st.theta_c(j, j) = edge - s * 1e-9; });
    expect("state.theta_c", [&](tmrac::MimoState& st) { st.theta_c(j, j) = -s * 10.0; });
  }
  expect("state.theta_c", [&](tmrac::MimoState& st) { st.theta_c(0, 1) = kNaN; });
  expect("state.theta_c", [&](tmrac::MimoState& st) { st.theta_c = MatrixXd::Zero(m + 1, m); });
  expect("state.xr", [&](tmrac::MimoState& st) { st.xr = VectorXd::Zero(3); });
  expect("state.xr", [&](tmrac::MimoState& st) { st.xr(1) = kInf; });
  expect("state.theta_i", [&](tmrac::MimoState& st) { st.theta_i = MatrixXd::Zero(6, 1); });
  expect("state.theta_i", [&](tmrac::MimoState& st) { st.theta_i(5, 1) = kNaN; });
  expect("state.u", [&](tmrac::MimoState& st) { st.u = VectorXd::Zero(3); });
  expect("state.tube lower", [&](tmrac::MimoState& st) { st.lower = VectorXd::Zero(1); });
  expect("state.tube", [&](tmrac::MimoState& st) { st.lower(0) = st.upper(0) + 1.0; });
  // Nothing changed: the refused controller still steps as its twin.
  int differ = 0;
  for (int k = 500; k < 1500; ++k) {
    const auto& u = a.step(plant.state(), example3_r(k, c.p.dt));
    differ += !tt::bitwise_equal(u, twin.step(plant.state(), example3_r(k, c.p.dt)));
    plant.advance(u);
  }
  CHECK(differ == 0);
  // Off-diagonal entries of Θ_c adapt freely; the diagonal's edge itself is inside.
  tmrac::MimoState ok = a.state();
  for (Eigen::Index j = 0; j < m; ++j) {
    const int s = a.sign()(j);
    ok.theta_c(j, j) = s > 0 ? c.p.eps - 1.0 : -1.0 - c.p.eps;
  }
  ok.theta_c(1, 0) = 123.0;
  CHECK(tt::thrown_parameter([&] { a.set_state(ok); }) == "<no throw>");
  CHECK(a.state().theta_c(1, 0) == 123.0);
}

}  // namespace

TEST_CASE("mimo state: get/set_state continues bit for bit, fixed and dynamic") {
  continues_bit_for_bit<4, 2>(example3());
  continues_bit_for_bit<Eigen::Dynamic, Eigen::Dynamic>(example3());
  continues_bit_for_bit<4, 2>(example3_weighted());
}

TEST_CASE("mimo state: a state outside the projection set is refused and changes nothing") {
  Example3 c = example3();
  refuses_bad_states<4, 2>(c);
  refuses_bad_states<Eigen::Dynamic, Eigen::Dynamic>(c);
  Example3 neg = example3();  // input 1 of negative sign: B and its true gain negated
  neg.p.B.col(1) *= -1.0;  // the plant unchanged: B_true = B diag(0.6, -0.8)
  neg.p.sign = (VectorXi(2) << 1, -1).finished();
  refuses_bad_states<4, 2>(neg);
}
