// Closed-loop simulation of a MIMO plant with the MIMO controller (SPEC §9), in C++, into
// storage the caller owns. Each input signal is one row (constant over the run) or one row
// per step, so a constant costs no per-step storage.
#pragma once

#include <Eigen/Core>

#include <cmath>
#include <string>

#include "tmrac/errors.hpp"
#include "tmrac/mimo.hpp"
#include "tmrac/records.hpp"
#include "tmrac/simulate.hpp"

namespace tmrac {

namespace detail {

//! check_prefers of several inputs: W > 0 is W not zero.
inline void check_prefers(bool tube, const MimoObjective& o) {
  check_prefers(tube, o.preference, o.W.size() != 0 && !o.W.isZero(0.0));
}

//! Checks a run's inputs (rows: 1 or steps, r required; lower/upper/d also 0) and
//! returns whether a per-run band is given. `first`: the run's step of row 0 (a window's
//! first step), for the messages.
bool check_mimo_inputs(bool tube_enabled, Eigen::Index steps, Eigen::Index m,
                       const Eigen::Ref<const RowMatrix>& r,
                       const Eigen::Ref<const RowMatrix>& lower,
                       const Eigen::Ref<const RowMatrix>& upper,
                       const Eigen::Ref<const RowMatrix>& d, Eigen::Index first = 0);

//! Row k of a signal of 1 or `steps` rows, as a column vector.
inline auto at(const Eigen::Ref<const RowMatrix>& s, Eigen::Index k) noexcept {
  return s.row(s.rows() == 1 ? 0 : k).transpose();
}

//! Row j of a recorded matrix signal (row-major), from a column-major matrix.
template <class Matrix>
void put_matrix(Eigen::Map<RowMatrix>& rec, Eigen::Index j, const Matrix& a) noexcept {
  using RowMajor =
      Eigen::Matrix<double, Matrix::RowsAtCompileTime, Matrix::ColsAtCompileTime,
                    Matrix::ColsAtCompileTime == 1 ? Eigen::ColMajor : Eigen::RowMajor>;
  Eigen::Map<RowMajor>(rec.data() + j * rec.cols(), a.rows(), a.cols()) = a;
}

}  // namespace detail

//! Runs `steps` steps from the initial states of plant and controller (both reset first).
//! r: 1 or steps rows of m; lower, upper: 0 rows (the controller's band), 1 or steps; d: 0
//! rows (none), 1 or steps (or window rows, SimulationOptions::refill). Throws InvalidParameter for
//! bad inputs before the loop, SimulationError if the loop stops producing finite values,
//! Interrupted if stopped. Plant: MimoLinearPlant or NonlinearPlant (anything with order(),
//! inputs(), state(), reset(), advance(u) and advance(u, d)).
template <class Plant, int N, int M, class Basis>
void simulate(Plant& plant, MimoStateFeedbackTMRAC<N, M, Basis>& ctrl, Eigen::Index steps,
              const Eigen::Ref<const RowMatrix>& r, const Eigen::Ref<const RowMatrix>& lower,
              const Eigen::Ref<const RowMatrix>& upper, const Eigen::Ref<const RowMatrix>& d,
              MimoRecord& out, const SimulationOptions& options = {},
              const Eigen::Ref<const RowMatrix>& u_pref = RowMatrix()) {
  detail::check_options(options);
  const Eigen::Index every = options.record_every, rows_needed = recorded_rows(steps, options);
  const Eigen::Index n = ctrl.order(), m = ctrl.inputs(), p = ctrl.basis_size();
  if (plant.order() != n || plant.inputs() != m) {
    auto count = [](Eigen::Index k, const char* what) {
      return std::to_string(k) + " " + what + (k == 1 ? "" : "s");
    };
    throw InvalidParameter("plant", "has " + count(plant.order(), "state") + " and " +
                                        count(plant.inputs(), "input") +
                                        " but the controller has " + count(n, "state") + " and " +
                                        count(m, "input"));
  }
  if (u_pref.rows() != 0) {
    detail::check_prefers(ctrl.tube_enabled(), ctrl.objective());
  }
  detail::InputWindow window(options, steps);
  window.start();
  auto check_inputs = [&, span = window.span()](Eigen::Index first = 0) {
    const bool banded = detail::check_mimo_inputs(ctrl.tube_enabled(), span, m, r, lower, upper, d,
                                                  first);
    if (u_pref.rows() != 0) {
      detail::check_mimo_inputs(true, span, m, u_pref, lower, upper, RowMatrix(0, m), first);
    }
    return banded;
  };
  const bool banded = check_inputs();
  auto rows = [&](const auto& a, Eigen::Index cols, const char* name) {
    detail::check_record(a, rows_needed, cols, name);
  };
  rows(out.x, n, "x"), rows(out.xr, n, "xr"), rows(out.e, n, "e");
  rows(out.xr_lower, n, "xr_lower"), rows(out.xr_upper, n, "xr_upper");
  rows(out.omega, n + p + m, "omega"), rows(out.theta, (n + p + m) * m, "theta");
  rows(out.phi, p, "phi");
  rows(out.u, m, "u"), rows(out.ua, m, "ua"), rows(out.uc, m, "uc"), rows(out.s, m, "s");
  rows(out.theta_c, m * m, "theta_c");

  using Input = typename MimoStateFeedbackTMRAC<N, M, Basis>::Input;
  const Input band_lo = ctrl.lower(), band_hi = ctrl.upper();  // restored at the end
  auto restore = [&] { ctrl.set_band(band_lo, band_hi); };
  const bool limited = std::isfinite(options.max_abs);
  const bool edges = out.xr_lower.size() || out.xr_upper.size();
  plant.reset();
  ctrl.reset();
  MimoZoh<N, M> lo(ctrl.reference_discrete()), hi(lo);
  Input in_lo = Input::Zero(m), in_hi = Input::Zero(m);
  for (Eigen::Index k = 0; k < steps; ++k) {
    const auto& x = plant.state();
    if (limited) detail::check_sample(k, x, 0.0, options, "x");
    const Eigen::Index i = window.index(k, check_inputs, restore);
    if (banded) ctrl.set_band(detail::at(lower, i), detail::at(upper, i));
    if (u_pref.rows() != 0 && !ctrl.set_u_pref(detail::at(u_pref, i))) {
      restore();
      throw InvalidParameter("u_pref", "at step " + std::to_string(k) + " lies outside the band");
    }
    const auto rk = detail::at(r, i);
    const Input& u = ctrl.step(x, rk);
    if (ctrl.status() != StepStatus::ok || !(u.cwiseAbs().maxCoeff() <= options.max_abs)) {
      restore();
      detail::throw_diverged(k, ctrl.status(), options);
    }
    if (options.totals) options.totals->add(k, u);
    if (k % every == 0) {
      const Eigen::Index j = k / every;
      if (out.x.size()) detail::put_row(out.x, j, x);
      if (out.xr.size()) detail::put_row(out.xr, j, ctrl.xr());
      if (out.e.size()) detail::put_row(out.e, j, ctrl.e());
      if (out.xr_lower.size()) detail::put_row(out.xr_lower, j, lo.state());
      if (out.xr_upper.size()) detail::put_row(out.xr_upper, j, hi.state());
      if (out.omega.size()) detail::put_row(out.omega, j, ctrl.omega());
      if (out.theta.size()) detail::put_matrix(out.theta, j, ctrl.theta());
      if (out.u.size()) detail::put_row(out.u, j, u);
      if (out.ua.size()) detail::put_row(out.ua, j, ctrl.ua());
      if (out.uc.size()) detail::put_row(out.uc, j, ctrl.uc());
      if (out.s.size()) detail::put_row(out.s, j, ctrl.s());
      if (out.theta_c.size()) detail::put_matrix(out.theta_c, j, ctrl.theta_c());
      if (out.phi.size()) detail::put_row(out.phi, j, ctrl.phi());
    }
    if (options.progress && (k & 1023) == 0) options.progress->store(k, std::memory_order_relaxed);
    if (options.stop && (k & 0xFFFF) == 0xFFFF && options.stop(options.stop_data, k + 1)) {
      restore();
      throw Interrupted(k + 1);
    }
    if (edges) {  // the reference model driven by r + u_c^- and r + u_c^+ (r alone if classical)
      in_lo = rk, in_hi = rk;
      if (ctrl.tube_enabled()) in_lo += ctrl.lower(), in_hi += ctrl.upper();
      lo.advance(in_lo);
      hi.advance(in_hi);
    }
    if (d.rows() != 0) {
      plant.advance(u, detail::at(d, i));
    } else {
      plant.advance(u);
    }
  }
  restore();
  if (options.totals && steps > 0) options.totals->finish(ctrl.e());
  if (options.progress) options.progress->store(steps, std::memory_order_relaxed);
}

}  // namespace tmrac
