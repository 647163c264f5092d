// Closed-loop simulation of a linear plant with a controller, entirely in
// C++, into storage the caller owns.
#pragma once

#include <Eigen/Core>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>

#include "tmrac/errors.hpp"
#include "tmrac/output_feedback.hpp"
#include "tmrac/plant.hpp"
#include "tmrac/records.hpp"
#include "tmrac/state_feedback.hpp"

namespace tmrac {

//! The loop produced a non-finite sample; `step()` tells where.
class SimulationError : public std::runtime_error {
 public:
  SimulationError(Eigen::Index step, const std::string& reason)
      : std::runtime_error("step " + std::to_string(step) + ": " + reason),
        step_(step),
        reason_(reason) {}
  Eigen::Index step() const noexcept { return step_; }
  const std::string& reason() const noexcept { return reason_; }

 private:
  Eigen::Index step_;
  std::string reason_;
};

//! A run's metrics over every step, for a run that records only every k-th: the largest |u|
//! (of any input), the sums of u^T u over the first `steps_1s` steps and over all (times dt:
//! the efforts), and the norm of e after the last step.
struct RunTotals {
  Eigen::Index steps_1s{0};  //!< set by the caller
  double peak_abs_u{0.0}, sum_u2_1s{0.0}, sum_u2{0.0};
  double final_abs_e{std::numeric_limits<double>::quiet_NaN()};

  void add(Eigen::Index k, double u) noexcept { add(k, std::abs(u), u * u); }
  template <class U>
  void add(Eigen::Index k, const Eigen::MatrixBase<U>& u) noexcept {
    add(k, u.cwiseAbs().maxCoeff(), u.squaredNorm());
  }
  void finish(double e) noexcept { final_abs_e = std::abs(e); }
  template <class E>
  void finish(const Eigen::MatrixBase<E>& e) noexcept {
    final_abs_e = e.norm();
  }

 private:
  void add(Eigen::Index k, double abs_u, double u2) noexcept {
    peak_abs_u = std::max(peak_abs_u, abs_u);
    sum_u2 += u2;
    if (k < steps_1s) sum_u2_1s += u2;
  }
};

//! Runs steps = r.size() steps from the initial states of plant and
//! controller (both are reset first). lower/upper: per-step band (empty:
//! the controller's band); d: per-step input disturbance (empty: none).
//! Throws InvalidParameter for bad inputs before the loop, SimulationError
//! if the loop stops producing finite values.
struct SimulationOptions {
  //! Stop with SimulationError once |u| or any |x| exceeds this (a diverging loop).
  double max_abs{std::numeric_limits<double>::infinity()};
  //! Record every k-th step only (rows = ceil(steps / record_every)).
  Eigen::Index record_every{1};
  //! If set, the number of steps done so far, updated every 1024 steps (and at the
  //! end), for another thread to show progress.
  std::atomic<long long>* progress{nullptr};
  //! If set, called every 65536 steps with stop_data and the step; true stops the run with
  //! Interrupted after that many whole steps (the controller is left as after the last one).
  bool (*stop)(void* stop_data, Eigen::Index step){nullptr};
  void* stop_data{nullptr};
  //! Steps to run; -1: r.size(). Given, each per-step input (r, the band, d, u_pref) holds
  //! one value (constant over the run, no per-step storage) or one per step.
  Eigen::Index steps{-1};
  //! If set (with steps), each per-step input holds one value or `window` values, not one per
  //! step, so that inputs computed on the fly cost `window` values whatever the horizon: at
  //! step 0 and every window-th step k, refill(refill_data, k, count) rewrites their first
  //! count = min(window, steps - k) values for steps k .. k + count - 1 (checked as the
  //! run's inputs are). false stops the run with Interrupted(k) (the caller's reason).
  bool (*refill)(void* refill_data, Eigen::Index first, Eigen::Index count){nullptr};
  void* refill_data{nullptr};
  Eigen::Index window{0};
  //! If set, filled with the run's metrics over every step (whatever record_every keeps).
  RunTotals* totals{nullptr};
};

//! A run stopped by SimulationOptions::stop (e.g. Ctrl-C); `step()` steps were done.
class Interrupted : public SimulationError {
 public:
  explicit Interrupted(Eigen::Index step) : SimulationError(step, "interrupted") {}
};

//! Rows a record needs for a run of `steps` steps.
inline Eigen::Index recorded_rows(Eigen::Index steps, const SimulationOptions& o) {
  return o.record_every > 0 ? (steps + o.record_every - 1) / o.record_every : 0;
}

namespace detail {

void check_options(const SimulationOptions& o);

//! Steps of a run: options.steps, or r's length.
inline Eigen::Index run_steps(const Eigen::Ref<const Eigen::VectorXd>& r,
                              const SimulationOptions& o) noexcept {
  return o.steps >= 0 ? o.steps : r.size();
}

//! Where step k's entries of the per-step inputs are: k itself, or for windowed inputs
//! (SimulationOptions::refill) k less the current window's first step. `check(first)`
//! checks a window once refilled; `restore()` runs before an exception leaves the loop.
class InputWindow {
 public:
  InputWindow(const SimulationOptions& o, Eigen::Index steps)
      : o_(o), steps_(steps), next_(o.refill ? 0 : steps) {}

  //! Entries each per-step input holds (1 for a constant aside).
  Eigen::Index span() const noexcept { return o_.refill ? std::min(o_.window, steps_) : steps_; }

  //! Fills the first window (nothing unless windowed); before the inputs are checked.
  void start() {
    if (next_ == 0 && steps_ > 0) fill(0);
  }

  //! One compare per step; the refill is out of the loop's way.
  template <class Check, class Restore>
  Eigen::Index index(Eigen::Index k, Check&& check, Restore&& restore) {
    if (k == next_) refill(k, check, restore);
    return k - first_;
  }

 private:
  template <class Check, class Restore>
  void refill(Eigen::Index k, Check& check, Restore& restore) {
    try {
      fill(k);
      check(k);
    } catch (...) {
      restore();
      throw;
    }
  }
  //! The window from step k; the next refill at the window after it.
  void fill(Eigen::Index k);

  const SimulationOptions& o_;
  const Eigen::Index steps_;
  Eigen::Index first_{0};
  Eigen::Index next_;  // the step of the next refill (steps: none)
};

//! Entry k of a per-step input of one (constant) or `steps` entries.
inline double at(const Eigen::Ref<const Eigen::VectorXd>& v, Eigen::Index k) noexcept {
  return v(v.size() == 1 ? 0 : k);
}

[[noreturn]] void throw_diverged(Eigen::Index k, StepStatus status, const SimulationOptions& o);
[[noreturn]] void throw_bad_sample(Eigen::Index k, bool finite, const char* what, double max_abs);

template <class Vector>
void check_sample(Eigen::Index k, const Vector& x, double u_or_y, const SimulationOptions& o,
                  const char* what) {
  if (!detail::all_finite(x) || !std::isfinite(u_or_y)) throw_bad_sample(k, false, what, o.max_abs);
  if (x.cwiseAbs().maxCoeff() > o.max_abs || std::abs(u_or_y) > o.max_abs) {
    throw_bad_sample(k, true, what, o.max_abs);
  }
}

//! That a preferred u_c acts on this controller: a tube, Preference::value and W > 0
//! (`weighted`); else InvalidParameter("u_pref", why).
void check_prefers(bool tube, Objective::Preference preference, bool weighted);
inline void check_prefers(bool tube, const Objective& o) {
  check_prefers(tube, o.preference, o.W != 0.0);
}

//! Checks a per-step preferred point (empty: none) against the band of each step
//! (lower/upper empty: `band`) and the objective (Preference::value). `first`: the run's
//! step of entry 0 (a window's first step), for the messages.
void check_u_pref(const Eigen::Ref<const Eigen::VectorXd>& u_pref, Eigen::Index steps,
                  const Objective& objective, bool tube,
                  const Eigen::Ref<const Eigen::VectorXd>& lower,
                  const Eigen::Ref<const Eigen::VectorXd>& upper, const Band& band,
                  Eigen::Index first = 0);

//! Checks the per-step inputs of a run; true when a per-step band is given. `first` as for
//! check_u_pref.
bool check_run_inputs(bool tube_enabled, Eigen::Index steps,
                      const Eigen::Ref<const Eigen::VectorXd>& r,
                      const Eigen::Ref<const Eigen::VectorXd>& lower,
                      const Eigen::Ref<const Eigen::VectorXd>& upper,
                      const Eigen::Ref<const Eigen::VectorXd>& d, Eigen::Index first = 0);

//! check_run_inputs and check_u_pref of a single-input run (`own`: the controller's band;
//! `first`: the window's first step); true when a per-step band is given.
template <class Ctrl>
bool check_inputs(const Ctrl& ctrl, Eigen::Index span, const Eigen::Ref<const Eigen::VectorXd>& r,
                  const Eigen::Ref<const Eigen::VectorXd>& lower,
                  const Eigen::Ref<const Eigen::VectorXd>& upper,
                  const Eigen::Ref<const Eigen::VectorXd>& d,
                  const Eigen::Ref<const Eigen::VectorXd>& u_pref, const Band& own,
                  Eigen::Index first) {
  const bool banded = check_run_inputs(ctrl.tube_enabled(), span, r, lower, upper, d, first);
  check_u_pref(u_pref, span, ctrl.objective(), ctrl.tube_enabled(), lower, upper, own, first);
  return banded;
}

//! A record field is either empty (not recorded) or rows x cols.
template <class Record>
void check_record(const Record& m, Eigen::Index rows, Eigen::Index cols, const char* name) {
  if (m.size() != 0) check::shape(m, rows, cols, name);
}

//! Row j of a recorded signal, written at v's compile-time size.
template <class Vector>
void put_row(Eigen::Map<RowMatrix>& m, Eigen::Index j, const Vector& v) noexcept {
  using Row = Eigen::Matrix<double, 1, Vector::SizeAtCompileTime>;
  Eigen::Map<Row>(m.data() + j * m.cols(), v.size()) = v.transpose();
}

//! The measured state: the first n plant states (the rest, if any, are
//! unmodelled dynamics the controller does not see).
template <int N, int NP>
decltype(auto) measured_state(const LinearPlant<NP>& plant, Eigen::Index n) {
  if constexpr (NP == N && N != Eigen::Dynamic) {
    return (plant.state());
  } else {
    return plant.state().head(n);
  }
}

//! The tube edges one step on: the reference model driven by r + u_c^- and
//! r + u_c^+ (by r alone for classical MRAC).
template <class Zoh>
void advance_edges(Zoh& lo, Zoh& hi, bool tube, double r, const Band& band) noexcept {
  lo.advance(tube ? r + band.lower : r);
  hi.advance(tube ? r + band.upper : r);
}

//! What both simulate() loops do around the step: the divergence check,
//! the tube edges (the reference model driven by r + u_c^- and r + u_c^+),
//! progress, and restoring the band at the end. Built after ctrl.reset().
template <class Ctrl, class Edge>
struct LoopSupport {
  Ctrl& ctrl;
  const SimulationOptions& options;
  const Band band;  // the controller's own, restored at the end
  Edge lo, hi;
  const bool edges;

  LoopSupport(Ctrl& c, const SimulationOptions& o, bool record_edges)
      : ctrl(c),
        options(o),
        band(c.band()),
        lo(c.reference_discrete()),
        hi(lo),
        edges(record_edges) {}

  void check(Eigen::Index k, double u) {
    if (ctrl.status() != StepStatus::ok || !(std::abs(u) <= options.max_abs)) {
      ctrl.set_band(band.lower, band.upper);
      throw_diverged(k, ctrl.status(), options);
    }
    if (options.totals) options.totals->add(k, u);
  }

  void advance(Eigen::Index k, double r) {
    if (options.progress && (k & 1023) == 0) options.progress->store(k, std::memory_order_relaxed);
    if (options.stop && (k & 0xFFFF) == 0xFFFF && options.stop(options.stop_data, k + 1)) {
      ctrl.set_band(band.lower, band.upper);
      throw Interrupted(k + 1);
    }
    // two more reference-model steps: only when recorded
    if (edges) advance_edges(lo, hi, ctrl.tube_enabled(), r, ctrl.band());
  }

  void finish(Eigen::Index steps) {
    ctrl.set_band(band.lower, band.upper);
    if (options.totals && steps > 0) options.totals->finish(ctrl.e());
    if (options.progress) options.progress->store(steps, std::memory_order_relaxed);
  }
};

}  // namespace detail

//! The plant may have more states than the controller (unmodelled
//! dynamics appended after the modelled ones); the controller measures the
//! first n.
template <int NP, int N>
void simulate(LinearPlant<NP>& plant, StateFeedbackTMRAC<N>& ctrl,
              const Eigen::Ref<const Eigen::VectorXd>& r,
              const Eigen::Ref<const Eigen::VectorXd>& lower,
              const Eigen::Ref<const Eigen::VectorXd>& upper,
              const Eigen::Ref<const Eigen::VectorXd>& d, StateFeedbackRecord& out,
              const SimulationOptions& options = {},
              const Eigen::Ref<const Eigen::VectorXd>& u_pref = Eigen::VectorXd()) {
  detail::check_options(options);
  const Eigen::Index steps = detail::run_steps(r, options), every = options.record_every;
  const Eigen::Index rows_needed = recorded_rows(steps, options);
  const Eigen::Index n = ctrl.order();
  if (plant.order() < n) {
    throw InvalidParameter("plant", "has order " + std::to_string(plant.order()) +
                                        " but the controller has order " + std::to_string(n));
  }
  detail::InputWindow window(options, steps);
  window.start();
  const Band own = ctrl.band();
  auto check_inputs = [&, span = window.span()](Eigen::Index first = 0) {
    return detail::check_inputs(ctrl, span, r, lower, upper, d, u_pref, own, first);
  };
  const bool banded = check_inputs();
  auto rows = [&](const auto& m, Eigen::Index cols, const char* name) {
    detail::check_record(m, rows_needed, cols, name);
  };
  rows(out.x, n, "x"), rows(out.xr, n, "xr"), rows(out.e, n, "e");
  rows(out.xr_lower, n, "xr_lower"), rows(out.xr_upper, n, "xr_upper");
  rows(out.omega, n + 1, "omega"), rows(out.theta, n + 1, "theta");
  rows(out.u, 1, "u"), rows(out.ua, 1, "ua"), rows(out.uc, 1, "uc"), rows(out.S, 1, "S");
  rows(out.theta_c, 1, "theta_c");

  const bool limited = std::isfinite(options.max_abs);
  plant.reset();
  ctrl.reset();
  detail::LoopSupport<StateFeedbackTMRAC<N>, ZohSystem<N>> loop(ctrl, options,
                                                                out.xr_lower.size() ||
                                                                    out.xr_upper.size());
  for (Eigen::Index k = 0; k < steps; ++k) {
    decltype(auto) x = detail::measured_state<N>(plant, n);
    // Without a limit a non-finite x is caught by the step's own input check.
    if (limited) detail::check_sample(k, x, 0.0, options, "x");
    const Eigen::Index i = window.index(k, check_inputs,
                                        [&] { ctrl.set_band(own.lower, own.upper); });
    if (banded) ctrl.set_band(detail::at(lower, i), detail::at(upper, i));
    if (u_pref.size() != 0) ctrl.set_u_pref(detail::at(u_pref, i));
    const double rk = detail::at(r, i);
    const double u = ctrl.step(x, rk);
    loop.check(k, u);
    if (k % every == 0) {
      const Eigen::Index j = k / every;
      if (out.x.size()) detail::put_row(out.x, j, x);
      if (out.xr.size()) detail::put_row(out.xr, j, ctrl.xr());
      if (out.e.size()) detail::put_row(out.e, j, ctrl.e());
      if (out.xr_lower.size()) detail::put_row(out.xr_lower, j, loop.lo.state());
      if (out.xr_upper.size()) detail::put_row(out.xr_upper, j, loop.hi.state());
      if (out.omega.size()) detail::put_row(out.omega, j, ctrl.omega());
      if (out.theta.size()) detail::put_row(out.theta, j, ctrl.theta());
      if (out.u.size()) out.u(j) = u;
      if (out.ua.size()) out.ua(j) = ctrl.ua();
      if (out.uc.size()) out.uc(j) = ctrl.uc();
      if (out.S.size()) out.S(j) = ctrl.S();
      if (out.theta_c.size()) out.theta_c(j) = ctrl.theta_c();
    }
    loop.advance(k, rk);
    plant.advance(u, d.size() != 0 ? detail::at(d, i) : 0.0);
  }
  loop.finish(steps);
}

//! The tube edges xr_lower and xr_upper of a state-feedback run exactly as
//! simulate() records them, without running the loop: the reference model
//! from ctrl's x_r(0), driven by r + lower and r + upper (per-step band; by r
//! alone for classical MRAC), every record_every-th state into lo and hi
//! (ceil(steps / record_every) x n each). Throws InvalidParameter on sizes.
template <int N>
void tube_edges(const StateFeedbackTMRAC<N>& ctrl, const Eigen::Ref<const Eigen::VectorXd>& r,
                const Eigen::Ref<const Eigen::VectorXd>& lower,
                const Eigen::Ref<const Eigen::VectorXd>& upper, Eigen::Map<RowMatrix>& lo,
                Eigen::Map<RowMatrix>& hi, Eigen::Index record_every = 1, Eigen::Index steps = -1) {
  SimulationOptions options;
  options.record_every = record_every;
  options.steps = steps;
  detail::check_options(options);
  steps = detail::run_steps(r, options);
  const Eigen::Index rows = recorded_rows(steps, options);
  detail::check_run_inputs(true, steps, r, lower, upper, Eigen::VectorXd());
  check::shape(lo, rows, ctrl.order(), "xr_lower");
  check::shape(hi, rows, ctrl.order(), "xr_upper");
  ZohSystem<N> edge_lo(ctrl.reference_discrete()), edge_hi(edge_lo);
  edge_lo.set_state(ctrl.xr0());
  edge_hi.set_state(ctrl.xr0());
  for (Eigen::Index k = 0; k < steps; ++k) {
    if (k % record_every == 0) {
      detail::put_row(lo, k / record_every, edge_lo.state());
      detail::put_row(hi, k / record_every, edge_hi.state());
    }
    detail::advance_edges(edge_lo, edge_hi, ctrl.tube_enabled(), detail::at(r, k),
                          Band{detail::at(lower, k), detail::at(upper, k)});
  }
}

//! As simulate() for state feedback; the plant must have an output c and
//! pass check_output_plant() (relative degree one, minimum phase unless
//! allow_nonminimum_phase, high-frequency gain of the controller's sign).
//! `modelled`, when given, is the plant the controller is designed for
//! (its order and the checks above apply to it) while `plant` is what is
//! simulated, e.g. the modelled part times unmodelled dynamics (1 + Delta_m).
template <int NP, int N, int NR>
void simulate(LinearPlant<NP>& plant, OutputFeedbackTMRAC<N, NR>& ctrl,
              const Eigen::Ref<const Eigen::VectorXd>& r,
              const Eigen::Ref<const Eigen::VectorXd>& lower,
              const Eigen::Ref<const Eigen::VectorXd>& upper,
              const Eigen::Ref<const Eigen::VectorXd>& d, OutputFeedbackRecord& out,
              bool allow_nonminimum_phase = false, const SimulationOptions& options = {},
              const StateSpace* modelled = nullptr,
              const Eigen::Ref<const Eigen::VectorXd>& u_pref = Eigen::VectorXd()) {
  detail::check_options(options);
  const Eigen::Index steps = detail::run_steps(r, options), every = options.record_every;
  const Eigen::Index rows_needed = recorded_rows(steps, options);
  const Eigen::Index n = ctrl.order();
  if (!plant.has_output())
    throw InvalidParameter("plant", "output feedback needs the plant's output c");
  const StateSpace ss = modelled ? *modelled
                                 : StateSpace{plant.A(), plant.b(), Eigen::VectorXd(plant.c())};
  if (ss.A.rows() != n) {
    throw InvalidParameter("plant", std::string(modelled ? "modelled part " : "") + "has order " +
                                        std::to_string(ss.A.rows()) +
                                        " but the controller has order " + std::to_string(n));
  }
  check_output_plant(ss, ctrl.reference(), ctrl.sign(), allow_nonminimum_phase);
  detail::InputWindow window(options, steps);
  window.start();
  const Band own = ctrl.band();
  auto check_inputs = [&, span = window.span()](Eigen::Index first = 0) {
    return detail::check_inputs(ctrl, span, r, lower, upper, d, u_pref, own, first);
  };
  const bool banded = check_inputs();
  auto rows = [&](const auto& m, Eigen::Index cols, const char* name) {
    detail::check_record(m, rows_needed, cols, name);
  };
  rows(out.x, plant.order(), "x"), rows(out.omega, 2 * n, "omega"), rows(out.theta, 2 * n, "theta");
  rows(out.y, 1, "y"), rows(out.yr, 1, "yr"), rows(out.e, 1, "e");
  rows(out.yr_lower, 1, "yr_lower"), rows(out.yr_upper, 1, "yr_upper");
  rows(out.u, 1, "u"), rows(out.ua, 1, "ua"), rows(out.uc, 1, "uc");
  rows(out.theta_c, 1, "theta_c");

  const bool limited = std::isfinite(options.max_abs);
  plant.reset();
  ctrl.reset();
  detail::LoopSupport<OutputFeedbackTMRAC<N, NR>, ZohSystem<NR>> loop(ctrl, options,
                                                                      out.yr_lower.size() ||
                                                                          out.yr_upper.size());
  const auto& c_r = ctrl.c_r();
  for (Eigen::Index k = 0; k < steps; ++k) {
    const double y = plant.output();
    if (limited) detail::check_sample(k, plant.state(), y, options, "y");
    const Eigen::Index i = window.index(k, check_inputs,
                                        [&] { ctrl.set_band(own.lower, own.upper); });
    if (banded) ctrl.set_band(detail::at(lower, i), detail::at(upper, i));
    if (u_pref.size() != 0) ctrl.set_u_pref(detail::at(u_pref, i));
    const double rk = detail::at(r, i);
    const double u = ctrl.step(y, rk);
    loop.check(k, u);
    if (k % every == 0) {
      const Eigen::Index j = k / every;
      if (out.x.size()) out.x.row(j) = plant.state().transpose();
      if (out.omega.size()) out.omega.row(j) = ctrl.omega().transpose();
      if (out.theta.size()) out.theta.row(j) = ctrl.theta().transpose();
      if (out.y.size()) out.y(j) = y;
      if (out.yr.size()) out.yr(j) = ctrl.yr();
      if (out.e.size()) out.e(j) = ctrl.e();
      if (out.yr_lower.size()) out.yr_lower(j) = c_r.dot(loop.lo.state());
      if (out.yr_upper.size()) out.yr_upper(j) = c_r.dot(loop.hi.state());
      if (out.u.size()) out.u(j) = u;
      if (out.ua.size()) out.ua(j) = ctrl.ua();
      if (out.uc.size()) out.uc(j) = ctrl.uc();
      if (out.theta_c.size()) out.theta_c(j) = ctrl.theta_c();
    }
    loop.advance(k, rk);
    plant.advance(u, d.size() != 0 ? detail::at(d, i) : 0.0);
  }
  loop.finish(steps);
}

}  // namespace tmrac
