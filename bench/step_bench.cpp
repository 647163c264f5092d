// Cost of one C++ controller step, ctrl.step(x, r), of tmrac::StateFeedbackTMRAC<N>
// for orders 1, 2, 4, 8, fixed size against Eigen::Dynamic, next to a flop-count floor.
//
// Method. One repetition = one batch of B consecutive closed-loop steps, timed with
// std::chrono::steady_clock around the whole batch (never per step):
//   loop   : u = ctrl.step(plant.state(), r); plant.advance(u)        (B times)
//   plant  : the same B plant advances on a copy of the plant from the same start state,
//            with the u sequence of `loop`                              (B times)
//   step   = loop / B - median(plant / B)  <- the reported step cost (plant subtracted; the
//            plant's median, so that a preemption during a plant pass cannot make it negative)
//   replay : a copy of the controller from the batch's start state stepped over the B
//            recorded plant states (no plant in that loop): a cross-check of `step`; it
//            must return bit-identical u (checked, printed as "same u").
// Runs of 10^4 steps (Example 1's length) from the initial state: controller and plant are
// reset (untimed) every 10^4 / B batches, so every batch is a realistic part of a run.
// Statistics are over repetitions (per-step ns of each batch).
//
// Floor. Flops the step must do per SPEC §5 (m = n + 1):
//   e = x - x_r: n; S = e.Pb: 2n; omega, eta = S omega: n + 1; theta = theta_I - Gp eta: 2m^2;
//   v = theta.omega: 2m; argmin: 4 (1 + theta_c, -v/g, clamp); u_a, u: 3;
//   x_r advance Phi x_r + Gamma (r + u_c): 2n^2 + 2n + 1; theta_I update: 2m^2; theta_c update: 4
// converted to ns at the measured peak scalar double FMA throughput of this machine
// (2 flops per FMA; independent chains of vfmadd231sd in inline asm, best of many runs).
//
// No timing asserts: this prints numbers and ratios only.
#include "bench_common.hpp"

#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <vector>

namespace {

using Clock = std::chrono::steady_clock;

double ns_since(Clock::time_point t0) {
  return std::chrono::duration<double, std::nano>(Clock::now() - t0).count();
}

// ---- calibration: scalar FMA throughput and latency ---------------------------------

bool have_fma() {
#if defined(__x86_64__) || defined(__i386__)
  __builtin_cpu_init();
  return __builtin_cpu_supports("fma");
#else
  return false;
#endif
}

#if defined(__x86_64__)
#define FMA1(a) asm("vfmadd231sd %2, %1, %0" : "+x"(a) : "x"(x), "x"(y))
#define MUL1(a) asm("mulsd %1, %0" : "+x"(a) : "x"(x))
#define ADD1(a) asm("addsd %1, %0" : "+x"(a) : "x"(y))
#endif

//! ns per FMA with 12 independent chains (throughput-bound).
double fma_independent_ns(long iters) {
#if defined(__x86_64__)
  double a0 = 1, a1 = 2, a2 = 3, a3 = 4, a4 = 5, a5 = 6, a6 = 7, a7 = 8, a8 = 9, a9 = 10, a10 = 11,
         a11 = 12;
  const double x = 1.0000001, y = 1e-9;
  const auto t0 = Clock::now();
  for (long i = 0; i < iters; ++i) {
    FMA1(a0);
    FMA1(a1);
    FMA1(a2);
    FMA1(a3);
    FMA1(a4);
    FMA1(a5);
    FMA1(a6);
    FMA1(a7);
    FMA1(a8);
    FMA1(a9);
    FMA1(a10);
    FMA1(a11);
  }
  const double t = ns_since(t0);
  volatile double sink = a0 + a1 + a2 + a3 + a4 + a5 + a6 + a7 + a8 + a9 + a10 + a11;
  (void)sink;
  return t / (12.0 * static_cast<double>(iters));
#else
  (void)iters;
  return NAN;
#endif
}

//! ns per instruction along one dependent chain (latency-bound) of `op`, 4 per iteration.
#if defined(__x86_64__)
#define DEP_CHAIN(name, insn, x0, xv)              \
  double name(long iters) {                        \
    double a0 = x0;                                \
    const double x = xv;                           \
    const auto t0 = Clock::now();                  \
    for (long i = 0; i < iters; ++i) {             \
      asm(insn " %1, %0" : "+x"(a0) : "x"(x));     \
      asm(insn " %1, %0" : "+x"(a0) : "x"(x));     \
      asm(insn " %1, %0" : "+x"(a0) : "x"(x));     \
      asm(insn " %1, %0" : "+x"(a0) : "x"(x));     \
    }                                              \
    const double t = ns_since(t0);                 \
    volatile double sink = a0;                     \
    (void)sink;                                    \
    return t / (4.0 * static_cast<double>(iters)); \
  }
DEP_CHAIN(add_dependent_ns, "addsd", 1.0, 1e-9)
DEP_CHAIN(mul_dependent_ns, "mulsd", 1.0, 1.0)
DEP_CHAIN(div_dependent_ns, "divsd", 1.0, 1.0)
DEP_CHAIN(max_dependent_ns, "maxsd", 1.0, 0.5)
#endif

double fma_dependent_ns(long iters) {
#if defined(__x86_64__)
  double a0 = 1;
  const double x = 1.0000001, y = 1e-9;
  const auto t0 = Clock::now();
  for (long i = 0; i < iters; ++i) {
    FMA1(a0);
    FMA1(a0);
    FMA1(a0);
    FMA1(a0);
  }
  const double t = ns_since(t0);
  volatile double sink = a0;
  (void)sink;
  return t / (4.0 * static_cast<double>(iters));
#else
  (void)iters;
  return NAN;
#endif
}

//! ns per scalar SSE2 mul + add pair, 6 + 6 independent chains (what portable code issues).
double muladd_independent_ns(long iters) {
#if defined(__x86_64__)
  double m0 = 1, m1 = 1, m2 = 1, m3 = 1, m4 = 1, m5 = 1;
  double a0 = 1, a1 = 2, a2 = 3, a3 = 4, a4 = 5, a5 = 6;
  const double x = 1.0, y = 1e-9;
  const auto t0 = Clock::now();
  for (long i = 0; i < iters; ++i) {
    MUL1(m0);
    ADD1(a0);
    MUL1(m1);
    ADD1(a1);
    MUL1(m2);
    ADD1(a2);
    MUL1(m3);
    ADD1(a3);
    MUL1(m4);
    ADD1(a4);
    MUL1(m5);
    ADD1(a5);
  }
  const double t = ns_since(t0);
  volatile double sink = m0 + m1 + m2 + m3 + m4 + m5 + a0 + a1 + a2 + a3 + a4 + a5;
  (void)sink;
  return t / (6.0 * static_cast<double>(iters));
#else
  (void)iters;
  return NAN;
#endif
}

struct Calibration {
  double fma_ns = NAN;      // per FMA, independent chains (best)
  double fma_lat_ns = NAN;  // per FMA, dependent chain (best)
  double muladd_ns = NAN;   // per mul+add pair, independent (best)
  double add_lat_ns = NAN, mul_lat_ns = NAN, div_lat_ns = NAN, max_lat_ns = NAN;  // dependent
  double peak_flops_per_ns() const { return 2.0 / fma_ns; }
};

Calibration calibrate() {
  Calibration c;
  if (!have_fma()) return c;
  const long iters = 200000;
  c.fma_ns = c.fma_lat_ns = c.muladd_ns = 1e9;
  c.add_lat_ns = c.mul_lat_ns = c.div_lat_ns = c.max_lat_ns = 1e9;
  for (int i = 0; i < 60; ++i) {
    c.fma_ns = std::min(c.fma_ns, fma_independent_ns(iters));
    c.fma_lat_ns = std::min(c.fma_lat_ns, fma_dependent_ns(iters));
    c.muladd_ns = std::min(c.muladd_ns, muladd_independent_ns(iters));
    c.add_lat_ns = std::min(c.add_lat_ns, add_dependent_ns(iters));
    c.mul_lat_ns = std::min(c.mul_lat_ns, mul_dependent_ns(iters));
    c.div_lat_ns = std::min(c.div_lat_ns, div_dependent_ns(iters / 4));
    c.max_lat_ns = std::min(c.max_lat_ns, max_dependent_ns(iters));
  }
  return c;
}

// ---- the flop count of SPEC §5 -------------------------------------------------------

//! What SPEC §5 requires per step for the benchmark problem, whose gains Gamma_I and
//! Gamma_p are diagonal (gamma I): m products each, not m^2 (the library detects this).
long step_flops(long n) {
  const long m = n + 1;
  return n              // e = x - x_r
         + 2 * n        // S = e . P b_r
         + m            // omega, eta = S omega
         + 2 * m        // theta = theta_I - Gamma_p eta (diagonal)
         + 2 * m        // v = theta . omega
         + 4            // argmin: 1 + theta_c, -v / g, clamp
         + 3            // u_a = v + theta_c u_c, u = u_a + u_c
         + 2 * n * n + 2 * n + 1  // x_r <- Phi x_r + Gamma (r + u_c)
         + 2 * m        // theta_I <- theta_I - h s Gamma_I eta (diagonal)
         + 4;           // theta_c <- Pi(theta_c - h s gamma_c S u_c)
}

//! A second floor: the controller's own recurrences, which consecutive steps cannot
//! overlap whatever the flop count. There are two; the longer one bounds a single loop.
//! (a) x_r,k -> u_c,k -> x_r,k+1, as the library evaluates it (v = theta_I.omega -
//!     S omega.Gp omega, u_c = -v (1/g), the omega products and 1/g computed off it):
//!     e = x - x_r (add), S = e.Pb (mul + ceil(log2 n) adds), v = a - S b (mul + sub),
//!     -v (1/g) (mul), clamp (max, min), r + u_c (add), Phi x_r + Gamma (r + u_c) (mul + add).
//! (b) theta_c,k -> u_c,k -> theta_c,k+1: g = 1 + theta_c (add), 1/g (div), -v (1/g)
//!     (mul), clamp (max, min), (h s gamma_c S) u_c (mul), theta_c - that (sub), the
//!     projection (max). The division makes (b) the longer one for small n.
//! Reductions as balanced trees, at the measured dependent latency of each instruction;
//! the store and reload of the state between calls are not counted. (Evaluated literally
//! in SPEC's order, eta -> theta -> v -> -v/g, chain (a) also holds eta's mul, theta's
//! mul, adds and sub, v's adds and the division: 13-18 ns here.)
int clog2(long v) {
  int k = 0;
  while ((1L << k) < v) ++k;
  return k;
}

double reference_chain_ns(long n, const Calibration& c) {
  const int adds = 1 + clog2(n) + 1 + 1 + 1;
  const int muls = 4;
  return adds * c.add_lat_ns + muls * c.mul_lat_ns + 2 * c.max_lat_ns;
}

double correction_chain_ns(const Calibration& c) {
  return 2 * c.add_lat_ns + c.div_lat_ns + 2 * c.mul_lat_ns + 3 * c.max_lat_ns;
}

double latency_floor_ns(long n, const Calibration& c) {
  return std::max(reference_chain_ns(n, c), correction_chain_ns(c));
}

// ---- the benchmark ------------------------------------------------------------------

struct Result {
  bench::Stats step, loop, plant, replay;
  bool same_u = true, finite = true;
};

template <int N>
Result run(int n, int reps, int batch, int run_len) {
  const bench::Problem pr = bench::problem(n);
  const tmrac::ReferenceModel ref(pr.Ar, pr.br);
  tmrac::StateFeedbackTMRAC<N> ctrl(ref, pr.p);
  tmrac::StateFeedbackTMRAC<N> snap(ctrl), replay(ctrl);
  tmrac::LinearPlant<N> plant(pr.A, pr.b, pr.p.dt);
  tmrac::LinearPlant<N> shadow(plant);
  using State = typename tmrac::StateFeedbackTMRAC<N>::State;
  std::vector<State> xs(static_cast<std::size_t>(batch), State::Zero(n));
  std::vector<double> u(batch), u2(batch);
  std::vector<double> t_step, t_loop, t_plant, t_replay;
  t_step.reserve(reps), t_loop.reserve(reps), t_plant.reserve(reps), t_replay.reserve(reps);
  const int per_run = std::max(1, run_len / batch);
  const int warm = 2 * per_run;
  const double r = pr.r;
  Result res;
  for (int rep = -warm; rep < reps; ++rep) {
    if ((rep + warm) % per_run == 0) {
      ctrl.reset();
      plant.reset();
    }
    snap = ctrl;
    shadow = plant;

    auto t0 = Clock::now();
    for (int k = 0; k < batch; ++k) {
      const double uk = ctrl.step(plant.state(), r);
      u[k] = uk;
      plant.advance(uk);
    }
    const double loop_ns = ns_since(t0);

    tmrac::LinearPlant<N> base(shadow);  // untimed: start state for the plant-only pass
    t0 = Clock::now();
    for (int k = 0; k < batch; ++k) shadow.advance(u[k]);
    const double plant_ns = ns_since(t0);

    for (int k = 0; k < batch; ++k) {  // untimed: the states the controller saw
      xs[k] = base.state();
      base.advance(u[k]);
    }
    replay = snap;
    t0 = Clock::now();
    for (int k = 0; k < batch; ++k) u2[k] = replay.step(xs[k], r);
    const double replay_ns = ns_since(t0);

    for (int k = 0; k < batch; ++k) {
      if (u2[k] != u[k]) res.same_u = false;
      if (!std::isfinite(u[k])) res.finite = false;
    }
    if (ctrl.status() != tmrac::StepStatus::ok) res.finite = false;
    if (rep < 0) continue;
    t_loop.push_back(loop_ns / batch);
    t_plant.push_back(plant_ns / batch);
    t_replay.push_back(replay_ns / batch);
  }
  res.loop = bench::stats(t_loop);
  res.plant = bench::stats(t_plant);
  // step = loop - plant, subtracting the plant's median per-step cost from every batch: the
  // plant pass is short and stable, and a preemption in it must not leak into the step.
  for (double t : t_loop) t_step.push_back(t - res.plant.p50);
  res.step = bench::stats(t_step);
  res.replay = bench::stats(t_replay);
  return res;
}

//! Throughput rather than latency: K independent closed loops (controller + plant each)
//! stepped round-robin in one thread, as simulate_many's cases or a multi-axis machine
//! could be. Their recurrences are independent, so the core can overlap them, and the cost
//! per step approaches the work of a step instead of its dependency chain.
//! Returns p50 ns per step of (loops - plants), as run() does.
template <int N, int K = 4>
double interleaved(int n, int reps, int batch) {
  const bench::Problem pr = bench::problem(n);
  const tmrac::ReferenceModel ref(pr.Ar, pr.br);
  std::vector<tmrac::StateFeedbackTMRAC<N>> ctrl(K, tmrac::StateFeedbackTMRAC<N>(ref, pr.p));
  std::vector<tmrac::LinearPlant<N>> plant(K, tmrac::LinearPlant<N>(pr.A, pr.b, pr.p.dt));
  std::vector<double> u(static_cast<std::size_t>(K) * batch);
  std::vector<double> t_loop, t_plant;
  const double r = pr.r;
  for (int rep = -20; rep < reps; ++rep) {
    if (rep % 10 == 0) {  // 10 batches of 1000 steps: an Example-1-length run
      for (auto& c : ctrl) c.reset();
      for (auto& p : plant) p.reset();
    }
    std::vector<tmrac::LinearPlant<N>> shadow(plant);
    auto t0 = Clock::now();
    for (int k = 0; k < batch; ++k) {
      for (int i = 0; i < K; ++i) {
        const double uk = ctrl[i].step(plant[i].state(), r);
        u[static_cast<std::size_t>(k) * K + i] = uk;
        plant[i].advance(uk);
      }
    }
    const double loop_ns = ns_since(t0);
    t0 = Clock::now();
    for (int k = 0; k < batch; ++k) {
      for (int i = 0; i < K; ++i) shadow[i].advance(u[static_cast<std::size_t>(k) * K + i]);
    }
    const double plant_ns = ns_since(t0);
    if (rep < 0) continue;
    t_loop.push_back(loop_ns / (K * batch));
    t_plant.push_back(plant_ns / (K * batch));
  }
  return bench::stats(t_loop).p50 - bench::stats(t_plant).p50;
}

void print_interleaved(int n, double ns, const Calibration& cal) {
  const double floor_ns = static_cast<double>(step_flops(n)) / cal.peak_flops_per_ns();
  std::printf("%3d  fixed   %6.1f  %6.2f %6.1f\n", n, ns, floor_ns, ns / floor_ns);
}

void print_row(int n, const char* kind, const Result& r, const Calibration& cal) {
  const long flops = step_flops(n);
  const double floor_ns = static_cast<double>(flops) / cal.peak_flops_per_ns();
  const double lat_ns = latency_floor_ns(n, cal);
  std::printf("%3d  %-7s %6.1f %6.1f %6.1f %6.1f %7.1f  %7.1f %6.1f %7.1f  %5ld %6.2f %6.1f  %6.1f "
              "%5.2f  %s\n",
              n, kind, r.step.mean, r.step.min, r.step.p50, r.step.p99, r.step.max, r.loop.p50,
              r.plant.p50, r.replay.p50, flops, floor_ns, r.step.p50 / floor_ns, lat_ns,
              r.step.p50 / lat_ns, !r.finite ? "NON-FINITE/BAD STATUS" : (r.same_u ? "yes" : "NO"));
}

}  // namespace

int main(int argc, char** argv) {
  int reps = 3000, batch = 1000;
  const int run_len = 10000;
  for (int i = 1; i < argc; ++i) {
    if (!std::strcmp(argv[i], "--reps") && i + 1 < argc) reps = std::atoi(argv[++i]);
    else if (!std::strcmp(argv[i], "--batch") && i + 1 < argc) batch = std::atoi(argv[++i]);
  }
  bench::print_machine("step_bench");
  const Calibration cal = calibrate();
  if (!std::isfinite(cal.fma_ns)) {
    std::printf("no FMA on this CPU: no floor\n");
    return 0;
  }
  std::printf("calibration (best of 60): scalar FMA %.4f ns/FMA on independent chains = %.2f "
              "flop/ns peak; dependent latency FMA %.3f ns (%.2f GHz if 4 cycles), addsd %.3f, "
              "mulsd %.3f, divsd %.3f, maxsd %.3f ns; scalar SSE2 mul+add pair %.4f ns "
              "(independent)\n",
              cal.fma_ns, cal.peak_flops_per_ns(), cal.fma_lat_ns, 4.0 / cal.fma_lat_ns,
              cal.add_lat_ns, cal.mul_lat_ns, cal.div_lat_ns, cal.max_lat_ns, cal.muladd_ns);
  std::printf("recurrence floors (lat): x_r -> u_c -> x_r %.1f / %.1f / %.1f / %.1f ns (n = 1 / "
              "2 / 4 / 8), theta_c -> 1/(1 + theta_c) -> u_c -> theta_c %.1f ns\n",
              reference_chain_ns(1, cal), reference_chain_ns(2, cal), reference_chain_ns(4, cal),
              reference_chain_ns(8, cal), correction_chain_ns(cal));
  std::printf("batch %d steps, %d repetitions per row (+%d warm-up), reset every %d steps; "
              "ns per step; stats over repetitions\n",
              batch, reps, 2 * std::max(1, run_len / batch), run_len);
  std::printf("\n                ---- step = loop - plant, ns ----  step+plnt plant  replay  "
              "flops  flop   step/  lat    step/\n");
  std::printf("  n  size      mean    min    p50    p99     max      p50    p50     p50  "
              "       floor  floor  floor  lat    same u\n");
  print_row(1, "fixed", run<1>(1, reps, batch, run_len), cal);
  print_row(1, "dynamic", run<Eigen::Dynamic>(1, reps, batch, run_len), cal);
  print_row(2, "fixed", run<2>(2, reps, batch, run_len), cal);
  print_row(2, "dynamic", run<Eigen::Dynamic>(2, reps, batch, run_len), cal);
  print_row(4, "fixed", run<4>(4, reps, batch, run_len), cal);
  print_row(4, "dynamic", run<Eigen::Dynamic>(4, reps, batch, run_len), cal);
  print_row(8, "fixed", run<8>(8, reps, batch, run_len), cal);
  print_row(8, "dynamic", run<Eigen::Dynamic>(8, reps, batch, run_len), cal);
  std::printf("\nthroughput: 4 independent closed loops stepped round-robin in one thread, "
              "%d x 4 steps per repetition, p50 of (loops - plants) per step\n",
              batch);
  std::printf("  n  size     step   flop   step/\n");
  std::printf("              ns     floor  floor\n");
  print_interleaved(1, interleaved<1>(1, reps / 4, batch), cal);
  print_interleaved(2, interleaved<2>(2, reps / 4, batch), cal);
  print_interleaved(4, interleaved<4>(4, reps / 4, batch), cal);
  print_interleaved(8, interleaved<8>(8, reps / 4, batch), cal);
  return 0;
}
