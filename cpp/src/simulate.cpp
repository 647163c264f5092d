#include "tmrac/simulate.hpp"

#include <algorithm>

namespace tmrac {
namespace detail {

void check_options(const SimulationOptions& o) {
  if (o.record_every < 1) {
    throw InvalidParameter("record_every", "must be >= 1, got " + std::to_string(o.record_every));
  }
  if (std::isnan(o.max_abs) || !(o.max_abs > 0.0)) {
    throw InvalidParameter("max_abs",
                           "must be > 0 (inf for no limit), got " + check::num(o.max_abs));
  }
  if (o.refill && (o.window < 1 || o.steps < 0)) {
    throw InvalidParameter("window", "refilled inputs need window >= 1 and the steps given, got " +
                                         std::to_string(o.window) + " and " +
                                         std::to_string(o.steps));
  }
}

void InputWindow::fill(Eigen::Index k) {
  if (!o_.refill(o_.refill_data, k, std::min(o_.window, steps_ - k))) throw Interrupted(k);
  first_ = k;
  next_ = k + o_.window;
}

void throw_diverged(Eigen::Index k, StepStatus status, const SimulationOptions& o) {
  if (status == StepStatus::control_lost) {
    throw SimulationError(k, "control_lost: the command exceeded the actuator limit u_max by "
                             "more than " +
                                 check::num(control_lost_factor) +
                                 " u_max, the plant is past what the limited actuator can hold");
  }
  if (status != StepStatus::ok) throw SimulationError(k, "the closed loop diverged: non-finite u");
  throw SimulationError(k, "|u| exceeded max_abs = " + check::num(o.max_abs) +
                               " (the closed loop is diverging)");
}

void throw_bad_sample(Eigen::Index k, bool finite, const char* what, double max_abs) {
  if (!finite)
    throw SimulationError(k, std::string("the closed loop diverged: non-finite ") + what);
  throw SimulationError(k, std::string("|") + what + "| exceeded max_abs = " + check::num(max_abs) +
                               " (the closed loop is diverging)");
}

bool check_run_inputs(bool tube_enabled, Eigen::Index steps,
                      const Eigen::Ref<const Eigen::VectorXd>& r,
                      const Eigen::Ref<const Eigen::VectorXd>& lower,
                      const Eigen::Ref<const Eigen::VectorXd>& upper,
                      const Eigen::Ref<const Eigen::VectorXd>& d, Eigen::Index first) {
  // One entry (a constant) or one per step; r at least one unless the run is empty.
  auto sized = [&](const Eigen::Ref<const Eigen::VectorXd>& v, const char* name) {
    if (v.size() != 1 && v.size() != steps) {
      throw InvalidParameter(name, "expected 1 value (constant) or " + std::to_string(steps) +
                                       " (one per step), got " + std::to_string(v.size()));
    }
  };
  if (steps != 0 || r.size() != 0) sized(r, "r");
  check::finite(r, "r");
  const bool banded = lower.size() != 0 || upper.size() != 0;
  if (banded) {
    if (!tube_enabled) {
      throw InvalidParameter("tube", "a per-step band was given to a classical controller");
    }
    sized(lower, "tube lower");
    sized(upper, "tube upper");
    const Eigen::Index k_max = std::max(lower.size(), upper.size());
    for (Eigen::Index k = 0; k < k_max; ++k) {
      check::band(at(lower, k), at(upper, k), "tube", k_max > 1 ? first + k : -1);
    }
  }
  if (d.size() != 0) {
    sized(d, "d");
    check::finite(d, "d");
  }
  return banded;
}

void check_prefers(bool tube, Objective::Preference preference, bool weighted) {
  if (!tube) throw InvalidParameter("u_pref", "a classical controller has no u_c to prefer");
  if (preference != Objective::Preference::value) {
    throw InvalidParameter("u_pref", "the objective prefers the nearest_zero rule, not a signal");
  }
  if (!weighted) {
    throw InvalidParameter("u_pref", "the controller's objective has W = 0, so a preferred u_c has "
                                     "no effect (give it an Objective with W > 0)");
  }
}

void check_u_pref(const Eigen::Ref<const Eigen::VectorXd>& u_pref, Eigen::Index steps,
                  const Objective& objective, bool tube,
                  const Eigen::Ref<const Eigen::VectorXd>& lower,
                  const Eigen::Ref<const Eigen::VectorXd>& upper, const Band& band,
                  Eigen::Index first) {
  if (u_pref.size() == 0) return;
  check_prefers(tube, objective);
  if (u_pref.size() != 1 && u_pref.size() != steps) {
    throw InvalidParameter("u_pref", "expected 1 value or " + std::to_string(steps) + ", got " +
                                         std::to_string(u_pref.size()));
  }
  const Eigen::Index k_max = std::max({u_pref.size(), lower.size(), upper.size()});
  for (Eigen::Index k = 0; k < k_max; ++k) {
    const double lo = lower.size() ? at(lower, k) : band.lower,
                 hi = upper.size() ? at(upper, k) : band.upper;
    if (!(at(u_pref, k) >= lo && at(u_pref, k) <= hi)) {
      throw InvalidParameter("u_pref", "at step " + std::to_string(first + k) + " (" +
                                           check::num(at(u_pref, k)) + ") lies outside the band [" +
                                           check::num(lo) + ", " + check::num(hi) + "]");
    }
  }
}

}  // namespace detail
}  // namespace tmrac
