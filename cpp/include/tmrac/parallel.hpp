// Many independent runs across threads: for parameter sweeps, Monte-Carlo
// studies over uncertain plants, tuning the tube and the gains.
#pragma once

#include <Eigen/Core>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstddef>
#include <exception>
#include <string>
#include <thread>
#include <vector>

#include "tmrac/errors.hpp"
#include "tmrac/simulate.hpp"

namespace tmrac {

//! Runs fn(i) for every i in [0, n) on up to n_threads threads (0: all
//! hardware threads). Each case must touch only its own data. If cases
//! fail, the failure of the lowest case is rethrown once all have stopped,
//! with "case i" added to its message (InvalidParameter, SimulationError).
template <class F>
void parallel_for(std::size_t n, unsigned n_threads, F&& fn) {
  if (n_threads == 0) n_threads = std::max(1u, std::thread::hardware_concurrency());
  n_threads = static_cast<unsigned>(std::min<std::size_t>(n_threads, std::max<std::size_t>(n, 1)));
  std::vector<std::exception_ptr> errors(n);
  std::atomic<std::size_t> next{0};
  auto worker = [&]() {
    for (std::size_t i = next++; i < n; i = next++) {
      try {
        fn(i);
      } catch (...) {
        errors[i] = std::current_exception();
      }
    }
  };
  if (n_threads <= 1) {
    worker();
  } else {
    std::vector<std::thread> pool;
    pool.reserve(n_threads);
    for (unsigned t = 0; t < n_threads; ++t) pool.emplace_back(worker);
    for (auto& t : pool) t.join();
  }
  for (std::size_t i = 0; i < n; ++i) {
    if (!errors[i]) continue;
    const std::string where = "(case " + std::to_string(i) + ") ";
    try {
      std::rethrow_exception(errors[i]);
    } catch (const InvalidParameter& e) {
      throw InvalidParameter(e.parameter(), where + e.reason());
    } catch (const Interrupted&) {
      throw;  // stopped on request: no case failed
    } catch (const SimulationError& e) {
      throw SimulationError(e.step(), where + e.reason());
    }
  }
}

//! Summary of one run, from its per-step control u and error e (rows).
struct RunMetrics {
  double effort{0.0};       //!< ∫ u² dt (u held on each step: the sum is exact)
  double peak_abs_u{0.0};   //!< max |u|
  double final_abs_e{0.0};  //!< ‖e‖ at the last step
  double rms_e{0.0};        //!< sqrt(mean over steps of ‖e‖²)
};

template <class DerivedU, class DerivedE>
RunMetrics run_metrics(const Eigen::MatrixBase<DerivedU>& u, const Eigen::MatrixBase<DerivedE>& e,
                       double dt) {
  RunMetrics m;
  if (u.size() == 0) return m;
  m.effort = u.squaredNorm() * dt;
  m.peak_abs_u = u.cwiseAbs().maxCoeff();
  m.final_abs_e = e.row(e.rows() - 1).norm();
  m.rms_e = std::sqrt(e.squaredNorm() / static_cast<double>(e.rows()));
  return m;
}

}  // namespace tmrac
