// TMRAC_HOT: the per-step functions of the default configuration. Forced inline
// so that the options' branches (dead zone, leakage, projections, limit) do not
// push the step past the compiler's inlining budget: out of line, the step at
// n = 8 cost about a third more (bench/step_bench).
#pragma once

#if defined(__GNUC__) || defined(__clang__)
#define TMRAC_HOT inline __attribute__((always_inline))
#elif defined(_MSC_VER)
#define TMRAC_HOT __forceinline
#else
#define TMRAC_HOT inline
#endif
