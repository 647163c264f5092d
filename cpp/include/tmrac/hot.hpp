// TMRAC_HOT: the per-step functions of the default configuration. Forced inline
// so that the options' branches (dead zone, leakage, projections, limit) do not
// push the step past the compiler's inlining budget: out of line, the step at
// n = 8 cost about a third more (bench/step_bench).
#pragma once

#include <Eigen/Core>

#if defined(__GNUC__) || defined(__clang__)
#define TMRAC_HOT inline __attribute__((always_inline))
#elif defined(_MSC_VER)
#define TMRAC_HOT __forceinline
#else
#define TMRAC_HOT inline
#endif

namespace tmrac::detail {

//! True when every entry is finite: x * 0 is 0 for a finite entry and NaN otherwise, and
//! a vectorised sum of those is 0 only if all are. Eigen's allFinite compares entry by
//! entry; the overflow guard runs this on every update (bench/README, run 4).
template <class Derived>
TMRAC_HOT bool all_finite(const Eigen::DenseBase<Derived>& x) noexcept {
#if defined(__FAST_MATH__)
  return x.allFinite();  // x * 0 may be folded to 0 without IEEE semantics
#else
  return (x.derived().array() * 0.0).sum() == 0.0;
#endif
}

}  // namespace tmrac::detail
