// simulate() against the same loop driven by hand. The hand loop performs
// the identical sequence of operations, so rows are compared bitwise.
#include <doctest/doctest.h>

#include <functional>
#include <limits>
#include <string>
#include <utility>
#include <vector>

#include "test_support.hpp"

using Eigen::MatrixXd;
using Eigen::VectorXd;
using tmrac::RowMatrix;

namespace {

//! Owned storage with the documented shapes, and the Map view simulate takes.
struct Storage {
  RowMatrix x, xr, e, lo, hi, omega, theta;
  VectorXd u, ua, uc, S, theta_c;

  Storage(Eigen::Index steps, Eigen::Index n)
      : x(steps, n),
        xr(steps, n),
        e(steps, n),
        lo(steps, n),
        hi(steps, n),
        omega(steps, n + 1),
        theta(steps, n + 1),
        u(steps),
        ua(steps),
        uc(steps),
        S(steps),
        theta_c(steps) {}

  tmrac::StateFeedbackRecord record() {
    auto m = [](RowMatrix& a) { return Eigen::Map<RowMatrix>(a.data(), a.rows(), a.cols()); };
    auto v = [](VectorXd& a) { return Eigen::Map<VectorXd>(a.data(), a.size()); };
    return {m(x),     m(xr), m(e),  m(lo), m(hi), m(omega),
            m(theta), v(u),  v(ua), v(uc), v(S),  v(theta_c)};
  }
};

//! A per-step band that moves and a disturbance, on steps of h.
struct MovingBand {
  VectorXd lower, upper, d;
  MovingBand(Eigen::Index steps, double h) : lower(steps), upper(steps), d(steps) {
    for (Eigen::Index k = 0; k < steps; ++k) {
      const double t = k * h;
      lower(k) = -1.0 + 0.5 * std::sin(2.0 * t);
      upper(k) = lower(k) + 1.0 + 0.5 * std::cos(3.0 * t);
      d(k) = 0.2 * std::sin(5.0 * t);
    }
  }
};

VectorXd reference_signal(Eigen::Index steps, double h, double amplitude) {
  VectorXd r(steps);
  for (Eigen::Index k = 0; k < steps; ++k) r(k) = tt::reference(k * h, amplitude);
  return r;
}

//! simulate() vs the hand loop, with optional per-step band and disturbance.
template <int N>
void check_against_hand_loop(const tt::Case& c, const VectorXd& x0, const VectorXd& r,
                             const VectorXd& lower, const VectorXd& upper, const VectorXd& d) {
  const Eigen::Index steps = r.size(), n = c.A_r.rows();
  tmrac::StateFeedbackTMRAC<N> ctrl(tmrac::ReferenceModel(c.A_r, c.b_r), c.p);
  tmrac::LinearPlant<N> plant(c.A, c.b, c.p.dt, x0);
  // Dirty both first: simulate must reset them.
  for (int k = 0; k < 37; ++k) plant.advance(ctrl.step(plant.state(), 2.0));

  Storage out(steps, n);
  auto rec = out.record();
  tmrac::simulate(plant, ctrl, r, lower, upper, d, rec);
  CHECK(ctrl.band().lower == c.p.band.lower);  // the band is restored afterwards
  CHECK(ctrl.band().upper == c.p.band.upper);

  // Hand loop; the tube edges by a separately built reference ZOH.
  const bool banded = lower.size() != 0;
  plant.reset();
  ctrl.reset();
  tmrac::ZohSystem<N> edge_lo(c.A_r, c.b_r, c.p.dt), edge_hi(c.A_r, c.b_r, c.p.dt);
  const VectorXd xr0 = c.p.xr0.size() != 0 ? c.p.xr0 : VectorXd::Zero(n);
  edge_lo.set_state(xr0);
  edge_hi.set_state(xr0);
  int mismatched_rows = 0;
  for (Eigen::Index k = 0; k < steps; ++k) {
    const VectorXd x = plant.state();
    const double lo = banded ? lower(k) : c.p.band.lower, hi = banded ? upper(k) : c.p.band.upper;
    if (banded) REQUIRE(ctrl.set_band(lo, hi));
    const double u = ctrl.step(x, r(k));
    REQUIRE(ctrl.status() == tmrac::StepStatus::ok);
    const bool same = tt::bitwise_equal(out.x.row(k).transpose(), x) &&
                      tt::bitwise_equal(out.xr.row(k).transpose(), ctrl.xr()) &&
                      tt::bitwise_equal(out.e.row(k).transpose(), ctrl.e()) &&
                      tt::bitwise_equal(out.lo.row(k).transpose(), edge_lo.state()) &&
                      tt::bitwise_equal(out.hi.row(k).transpose(), edge_hi.state()) &&
                      tt::bitwise_equal(out.omega.row(k).transpose(), ctrl.omega()) &&
                      tt::bitwise_equal(out.theta.row(k).transpose(), ctrl.theta()) &&
                      tt::bitwise_equal(out.u(k), u) && tt::bitwise_equal(out.ua(k), ctrl.ua()) &&
                      tt::bitwise_equal(out.uc(k), ctrl.uc()) &&
                      tt::bitwise_equal(out.S(k), ctrl.S()) &&
                      tt::bitwise_equal(out.theta_c(k), ctrl.theta_c());
    if (!same && mismatched_rows++ == 0) {
      CHECK_MESSAGE(same, "first mismatching row " << k);
    }
    // SPEC §5 relations the rows must satisfy, independent of the controller.
    if (k == 0) CHECK(tt::bitwise_equal(out.x.row(0).transpose(), x0));
    if (k == 0) CHECK(tt::bitwise_equal(out.xr.row(0).transpose(), xr0));
    CHECK(out.omega(k, n) == r(k));
    CHECK(std::abs(out.u(k) - (out.ua(k) + out.uc(k))) <= 1e-14 * (1.0 + std::abs(out.u(k))));
    if (c.p.tube) {
      CHECK(out.uc(k) >= lo);
      CHECK(out.uc(k) <= hi);
    } else {
      CHECK(out.uc(k) == 0.0);
    }
    const double ek = (out.x.row(k) - out.xr.row(k)).cwiseAbs().maxCoeff();
    CHECK((out.e.row(k) - (out.x.row(k) - out.xr.row(k))).cwiseAbs().maxCoeff() <=
          1e-15 * (1.0 + ek));
    edge_lo.advance(c.p.tube ? r(k) + lo : r(k));
    edge_hi.advance(c.p.tube ? r(k) + hi : r(k));
    plant.advance(u, d.size() != 0 ? d(k) : 0.0);
  }
  CHECK(mismatched_rows == 0);

  // tube_edges() gives the recorded edges without the loop, also decimated.
  const VectorXd lo_all = banded ? lower : VectorXd::Constant(steps, c.p.band.lower);
  const VectorXd hi_all = banded ? upper : VectorXd::Constant(steps, c.p.band.upper);
  for (Eigen::Index every : {1, 7}) {
    const Eigen::Index rows = (steps + every - 1) / every;
    RowMatrix lo(rows, n), hi(rows, n);
    Eigen::Map<RowMatrix> lo_map(lo.data(), rows, n), hi_map(hi.data(), rows, n);
    tmrac::tube_edges(ctrl, r, lo_all, hi_all, lo_map, hi_map, every);
    bool same = true;
    for (Eigen::Index j = 0; j < rows; ++j) {
      same = same && tt::bitwise_equal(lo.row(j), out.lo.row(j * every)) &&
             tt::bitwise_equal(hi.row(j), out.hi.row(j * every));
    }
    CHECK_MESSAGE(same, "tube_edges, record_every = " << every);
  }
}

}  // namespace

TEST_CASE("simulate: rows equal a hand-driven loop (controller band, no disturbance)") {
  const VectorXd none;
  tt::Case c1 = tt::example1();
  const VectorXd r1 = reference_signal(3000, c1.p.dt, 3.0);
  check_against_hand_loop<Eigen::Dynamic>(c1, VectorXd::Zero(1), r1, none, none, none);
  check_against_hand_loop<1>(c1, VectorXd::Zero(1), r1, none, none, none);

  // Non-zero initial states everywhere, 3 states.
  tt::Case c3 = tt::three_state();
  c3.p.theta0 = (VectorXd(4) << 0.1, -0.2, 0.05, 0.3).finished();
  c3.p.theta_c0 = 0.2;
  c3.p.xr0 = (VectorXd(3) << 0.5, 0.0, -0.1).finished();
  const VectorXd x0 = (VectorXd(3) << -0.3, 0.2, 0.1).finished();
  const VectorXd r3 = reference_signal(3000, c3.p.dt, 1.0);
  check_against_hand_loop<Eigen::Dynamic>(c3, x0, r3, none, none, none);
  check_against_hand_loop<3>(c3, x0, r3, none, none, none);

  tt::Case classical = c1;
  classical.p.tube = false;
  check_against_hand_loop<Eigen::Dynamic>(classical, VectorXd::Zero(1), r1, none, none, none);
}

TEST_CASE("simulate: rows equal a hand-driven loop (per-step band and disturbance)") {
  for (tt::Case c : {tt::example1(), tt::three_state()}) {
    const Eigen::Index steps = 2500, n = c.A_r.rows();
    const VectorXd r = reference_signal(steps, c.p.dt, n == 1 ? 3.0 : 1.0);
    const MovingBand band(steps, c.p.dt);
    const VectorXd &lower = band.lower, &upper = band.upper, &d = band.d;
    const VectorXd x0 = VectorXd::Constant(n, 0.1);
    check_against_hand_loop<Eigen::Dynamic>(c, x0, r, lower, upper, d);
    if (n == 1) check_against_hand_loop<1>(c, x0, r, lower, upper, d);
    if (n == 3) check_against_hand_loop<3>(c, x0, r, lower, upper, d);
  }
}

TEST_CASE("simulate: InvalidParameter for mismatched records and inputs") {
  const tt::Case c = tt::three_state();
  const Eigen::Index steps = 50, n = 3;
  tmrac::StateFeedbackTMRAC<> ctrl(tmrac::ReferenceModel(c.A_r, c.b_r), c.p);
  tmrac::LinearPlant<> plant(c.A, c.b, c.p.dt);
  const VectorXd r = VectorXd::Ones(steps), none;
  auto run = [&](Storage& s, const VectorXd& lo, const VectorXd& hi, const VectorXd& d,
                 const VectorXd& rr) {
    return tt::thrown_parameter([&] {
      auto rec = s.record();
      tmrac::simulate(plant, ctrl, rr, lo, hi, d, rec);
    });
  };
  {
    Storage s(steps, n);
    CHECK(run(s, none, none, none, r) == "<no throw>");
  }
  {  // tube_edges: band and outputs sized to the run, record_every >= 1
    RowMatrix lo(steps, n), hi(steps, n), short_lo(steps - 1, n);
    Eigen::Map<RowMatrix> l(lo.data(), steps, n), h(hi.data(), steps, n);
    Eigen::Map<RowMatrix> sl(short_lo.data(), steps - 1, n);
    const VectorXd band = VectorXd::Ones(steps), short_band = VectorXd::Ones(steps - 1);
    auto edges = [&](const VectorXd& b, Eigen::Map<RowMatrix>& lo_out, Eigen::Index every) {
      return tt::thrown_parameter([&] { tmrac::tube_edges(ctrl, r, b, band, lo_out, h, every); });
    };
    CHECK(edges(band, l, 1) == "<no throw>");
    CHECK(edges(short_band, l, 1) == "tube lower");
    CHECK(edges(band, sl, 1) == "xr_lower");
    CHECK(edges(band, l, 0) == "record_every");
  }
  // Each record field one size off, in rows or columns.
  const std::function<void(Storage&)> edits[] = {
      [](Storage& s) { s.x.resize(steps, n + 1); },
      [](Storage& s) { s.xr.resize(steps - 1, n); },
      [](Storage& s) { s.e.resize(steps, n - 1); },
      [](Storage& s) { s.lo.resize(steps + 1, n); },
      [](Storage& s) { s.hi.resize(steps, n + 1); },
      [](Storage& s) { s.omega.resize(steps, n); },
      [](Storage& s) { s.theta.resize(steps, n); },
      [](Storage& s) { s.u.resize(steps - 1); },
      [](Storage& s) { s.ua.resize(steps + 1); },
      [](Storage& s) { s.uc.resize(steps + 2); },
      [](Storage& s) { s.S.resize(1); },
      [](Storage& s) { s.theta_c.resize(steps - 1); },
  };
  const char* names[] = {"x",     "xr", "e",  "xr_lower", "xr_upper", "omega",
                         "theta", "u",  "ua", "uc",       "S",        "theta_c"};
  for (int i = 0; i < 12; ++i) {
    Storage s(steps, n);
    edits[i](s);
    INFO("field " << i);
    CHECK(run(s, none, none, none, r) == names[i]);
  }
  {
    // An empty field is not recorded; the others still are, unchanged.
    Storage full(steps, n), partial(steps, n);
    partial.uc.resize(0);
    partial.theta.resize(0, n + 1);
    CHECK(run(full, none, none, none, r) == "<no throw>");
    CHECK(run(partial, none, none, none, r) == "<no throw>");
    CHECK(partial.u == full.u);
    CHECK(partial.x == full.x);
  }
  Storage s(steps, n);
  const VectorXd ones = VectorXd::Ones(steps), short_ = VectorXd::Ones(steps - 1);
  CHECK(run(s, -ones, none, none, r) == "tube upper");
  CHECK(run(s, -ones, short_, none, r) == "tube upper");
  CHECK(run(s, ones, -ones, none, r) == "tube");
  CHECK(run(s, none, none, short_, r) == "d");
  VectorXd r_nan = r;
  r_nan(7) = std::numeric_limits<double>::quiet_NaN();
  CHECK(run(s, none, none, none, r_nan) == "r");
  tmrac::LinearPlant<> wrong_plant(tt::example1().A, tt::example1().b, c.p.dt);
  CHECK(tt::thrown_parameter([&] {
          auto rec = s.record();
          tmrac::simulate(wrong_plant, ctrl, r, none, none, none, rec);
        }) == "plant");
  tt::Case cl = c;
  cl.p.tube = false;
  tmrac::StateFeedbackTMRAC<> classical(tmrac::ReferenceModel(cl.A_r, cl.b_r), cl.p);
  CHECK(tt::thrown_parameter([&] {
          auto rec = s.record();
          tmrac::simulate(plant, classical, r, -ones, ones, none, rec);
        }) == "tube");
}

TEST_CASE("simulate: SimulationError when the loop stops producing finite values") {
  // x0 = 1e100 keeps step 0 finite (u ~ -1e299) but the plant then jumps to
  // ~1e296 and eta = S omega overflows. Where exactly is found by hand.
  const tt::Case c = tt::example1();
  const Eigen::Index steps = 100;
  const VectorXd x0 = VectorXd::Constant(1, 1e100), r = VectorXd::Constant(steps, 3.0);
  tmrac::StateFeedbackTMRAC<> ctrl(tmrac::ReferenceModel(c.A_r, c.b_r), c.p);
  tmrac::LinearPlant<> plant(c.A, c.b, c.p.dt, x0);

  Eigen::Index first_bad = -1;
  for (Eigen::Index k = 0; k < steps && first_bad < 0; ++k) {
    const double u = ctrl.step(plant.state(), r(k));
    if (ctrl.status() != tmrac::StepStatus::ok) first_bad = k;
    plant.advance(u);
  }
  REQUIRE(first_bad >= 0);  // the case does diverge

  Storage s(steps, 1);
  auto rec = s.record();
  const VectorXd none;
  bool thrown = false;
  try {
    tmrac::simulate(plant, ctrl, r, none, none, none, rec);
  } catch (const tmrac::SimulationError& e) {
    thrown = true;
    CHECK(e.step() == first_bad);
  }
  CHECK(thrown);
  CHECK_THROWS_AS(tmrac::simulate(plant, ctrl, r, none, none, none, rec), tmrac::SimulationError);
}

namespace {

//! Inputs given window by window: each refill copies the whole run's arrays' slice.
struct Windowed {
  const VectorXd &r, &lower, &upper, &d;
  VectorXd wr, wlo, whi, wd;
  std::vector<std::pair<Eigen::Index, Eigen::Index>> calls;
  Eigen::Index refuse_at = -1;

  static bool refill(void* self, Eigen::Index first, Eigen::Index count) {
    auto& w = *static_cast<Windowed*>(self);
    w.calls.emplace_back(first, count);
    if (first == w.refuse_at) return false;
    w.wr.head(count) = w.r.segment(first, count);
    w.wlo.head(count) = w.lower.segment(first, count);
    w.whi.head(count) = w.upper.segment(first, count);
    w.wd.head(count) = w.d.segment(first, count);
    return true;
  }
};

}  // namespace

TEST_CASE("simulate: inputs refilled window by window give the whole run's rows bit for bit") {
  const tt::Case c = tt::three_state();
  const Eigen::Index steps = 2500, n = 3, window = 700;
  const VectorXd r = reference_signal(steps, c.p.dt, 1.0);
  MovingBand band(steps, c.p.dt);
  VectorXd &lower = band.lower, &upper = band.upper, &d = band.d;
  tmrac::StateFeedbackTMRAC<> ctrl(tmrac::ReferenceModel(c.A_r, c.b_r), c.p);
  tmrac::LinearPlant<> plant(c.A, c.b, c.p.dt, VectorXd::Constant(n, 0.1));
  Storage whole(steps, n), parts(steps, n);
  auto rec_whole = whole.record(), rec_parts = parts.record();
  tmrac::simulate(plant, ctrl, r, lower, upper, d, rec_whole);

  Windowed w{r,
             lower,
             upper,
             d,
             VectorXd::Zero(window),
             VectorXd::Zero(window),
             VectorXd::Zero(window),
             VectorXd::Zero(window),
             {}};
  tmrac::SimulationOptions o;
  o.steps = steps, o.window = window, o.refill = &Windowed::refill, o.refill_data = &w;
  tmrac::simulate(plant, ctrl, w.wr, w.wlo, w.whi, w.wd, rec_parts, o);
  using Calls = std::vector<std::pair<Eigen::Index, Eigen::Index>>;
  CHECK(w.calls == Calls{{0, 700}, {700, 700}, {1400, 700}, {2100, 400}});
  CHECK(tt::bitwise_equal(parts.x, whole.x));
  CHECK(tt::bitwise_equal(parts.lo, whole.lo));
  CHECK(tt::bitwise_equal(parts.hi, whole.hi));
  CHECK(tt::bitwise_equal(parts.theta, whole.theta));
  CHECK(tt::bitwise_equal(parts.u, whole.u));
  CHECK(tt::bitwise_equal(parts.uc, whole.uc));

  // A refill that refuses stops the run there; the controller's band is restored.
  w.calls.clear();
  w.refuse_at = 1400;
  bool stopped = false;
  try {
    tmrac::simulate(plant, ctrl, w.wr, w.wlo, w.whi, w.wd, rec_parts, o);
  } catch (const tmrac::Interrupted& e) {
    stopped = true;
    CHECK(e.step() == 1400);
  }
  CHECK(stopped);
  CHECK(ctrl.band().lower == c.p.band.lower);
  CHECK(ctrl.band().upper == c.p.band.upper);

  // A refilled window is checked as a whole run's inputs are.
  w.refuse_at = -1;
  lower(1500) = upper(1500) + 1.0;  // w's source
  CHECK_THROWS_AS(tmrac::simulate(plant, ctrl, w.wr, w.wlo, w.whi, w.wd, rec_parts, o),
                  tmrac::InvalidParameter);
  // The window's sizes are the inputs' sizes.
  tmrac::SimulationOptions bad = o;
  bad.window = 0;
  CHECK_THROWS_AS(tmrac::simulate(plant, ctrl, w.wr, w.wlo, w.whi, w.wd, rec_parts, bad),
                  tmrac::InvalidParameter);
}

TEST_CASE("simulate: RunTotals of a decimated run are run_metrics of the whole run") {
  const tt::Case c = tt::three_state();
  const Eigen::Index steps = 2500, n = 3, every = 7, rows = (steps + every - 1) / every;
  const VectorXd r = reference_signal(steps, c.p.dt, 1.0), none;
  tmrac::StateFeedbackTMRAC<> ctrl(tmrac::ReferenceModel(c.A_r, c.b_r), c.p);
  tmrac::LinearPlant<> plant(c.A, c.b, c.p.dt, VectorXd::Constant(n, 0.1));
  Storage whole(steps, n), thin(rows, n);
  auto rec_whole = whole.record(), rec_thin = thin.record();
  tmrac::simulate(plant, ctrl, r, none, none, none, rec_whole);
  tmrac::RunTotals totals;
  totals.steps_1s = 400;
  tmrac::SimulationOptions o;
  o.record_every = every, o.totals = &totals;
  tmrac::simulate(plant, ctrl, r, none, none, none, rec_thin, o);
  const tmrac::RunMetrics m = tmrac::run_metrics(whole.u, whole.e, c.p.dt);
  CHECK(totals.peak_abs_u == m.peak_abs_u);
  CHECK(totals.sum_u2 * c.p.dt == doctest::Approx(m.effort).epsilon(1e-12));
  CHECK(totals.sum_u2_1s == doctest::Approx(whole.u.head(400).squaredNorm()).epsilon(1e-12));
  CHECK(totals.final_abs_e == doctest::Approx(m.final_abs_e).epsilon(1e-12));
  CHECK(tt::bitwise_equal(thin.u(rows - 1), whole.u((rows - 1) * every)));  // rows unchanged
}
