// The SISO step alone, state and output feedback, default and robust options, fixed and
// dynamic sizes: the rows to compare one tree's step with another's (issue #13: "m = 1 keeps
// today's step cost within 10 %"). Uses only the controllers' public API of both trees, so
// the same file builds against an older checkout (bench/siso_compare.py does that and runs
// the two builds alternately).
//
// Method as step_bench's: a repetition is a batch of 1000 closed-loop steps timed as a whole;
// step = batch / 1000 - median(plant-only batch / 1000); runs of 10^4 steps (reset untimed).
// Prints one line per row: name, p50 and min of the step over repetitions [ns], and a
// checksum of every u (so two builds can be seen to compute the same run).
#include "bench_common.hpp"

#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>
#include <vector>

namespace {

using Clock = std::chrono::steady_clock;
using Eigen::MatrixXd;
using Eigen::VectorXd;
constexpr int kDyn = Eigen::Dynamic;

double ns_since(Clock::time_point t0) {
  return std::chrono::duration<double, std::nano>(Clock::now() - t0).count();
}

//! SPEC §4's robust options together: leakage, dead zone, ball projection, an actuator
//! limit (with hedging, the default) that the runs do not reach.
void robust(tmrac::AdaptationParameters& p) {
  p.robust.sigma = 0.05;
  p.robust.dead_zone = 1e-3;
  p.robust.ball_radius = 100.0;
  p.u_max = 50.0;
}

struct Row {
  double p50, min, checksum;
  bool ok;  // every step's status ok
};

//! `input(plant)` is what the controller reads: the state (state feedback) or the output.
template <class Ctrl, class Plant, class Input>
Row measure(Ctrl ctrl, Plant plant, Input input, double r, int reps) {
  const int batch = 1000, per_run = 10;
  std::vector<double> u(batch), t_loop, t_plant;
  double checksum = 0.0;
  bool ok = true;
  for (int rep = -2 * per_run; rep < reps; ++rep) {
    if (rep % per_run == 0) ctrl.reset(), plant.reset();
    Plant shadow(plant);
    auto t0 = Clock::now();
    for (int k = 0; k < batch; ++k) {
      const double uk = ctrl.step(input(plant), r);
      u[k] = uk;
      plant.advance(uk);
      ok = ok && ctrl.status() == tmrac::StepStatus::ok;
    }
    const double loop_ns = ns_since(t0);
    t0 = Clock::now();
    for (int k = 0; k < batch; ++k) shadow.advance(u[k]);
    const double plant_ns = ns_since(t0);
    if (rep < 0) continue;
    if (rep < per_run)
      for (double x : u) checksum += x;
    t_loop.push_back(loop_ns / batch);
    t_plant.push_back(plant_ns / batch);
  }
  const double plant_p50 = bench::stats(t_plant).p50;
  for (double& t : t_loop) t -= plant_p50;
  const bench::Stats s = bench::stats(t_loop);
  return {s.p50, s.min, checksum, ok};
}

void print(const std::string& name, const Row& r) {
  std::printf("%-26s %8.2f %8.2f %.17g%s\n", name.c_str(), r.p50, r.min, r.checksum,
              r.ok ? "" : "_BAD_STATUS");
  std::fflush(stdout);
}

template <int N>
void state_feedback(int n, const char* size, bool rob, int reps) {
  bench::Problem pr = bench::problem(n);
  if (rob) robust(pr.p);
  const tmrac::ReferenceModel ref(pr.Ar, pr.br);
  tmrac::StateFeedbackTMRAC<N> ctrl(ref, pr.p);
  tmrac::LinearPlant<N> plant(pr.A, pr.b, pr.p.dt);
  const auto state = [](const tmrac::LinearPlant<N>& p) -> decltype(auto) { return p.state(); };
  print(std::string("sf n=") + std::to_string(n) + " " + size + (rob ? " robust" : " default"),
        measure(ctrl, plant, state, pr.r, reps));
}

//! Output feedback: n = 1 is Example 1 read through y = x (W_r = 2/(s + 5)); n = 2 the C++
//! tests' case, W_r = 1/(s + 1), plant (s + 3)/(s^2 + 3s - 10), lambda = s + 2.
template <int N, int NR>
void output_feedback(int n, const char* size, bool rob, int reps) {
  tmrac::OutputFeedbackParameters p;
  p.dt = 1e-3;
  p.band = {-1.0, 1.0};
  MatrixXd Ar, A;
  VectorXd br, cr, b, c;
  if (n == 1) {
    Ar = MatrixXd::Constant(1, 1, -5.0), br = VectorXd::Constant(1, 2.0);
    cr = VectorXd::Constant(1, 1.0);
    A = MatrixXd::Constant(1, 1, 1.0), b = VectorXd::Constant(1, 0.5), c = cr;
    p.gamma_i = 9.0 * MatrixXd::Identity(2, 2);
    p.gamma_p = 0.6 * MatrixXd::Identity(2, 2);
  } else {
    const tmrac::StateSpace rf = tmrac::realize(VectorXd::Constant(1, 1.0),
                                                (VectorXd(2) << 1.0, 1.0).finished());
    const tmrac::StateSpace pl = tmrac::realize((VectorXd(2) << 1.0, 3.0).finished(),
                                                (VectorXd(3) << 1.0, 3.0, -10.0).finished());
    Ar = rf.A, br = rf.b, cr = rf.c, A = pl.A, b = pl.b, c = pl.c;
    p.gamma_i = 5.0 * MatrixXd::Identity(4, 4);
    p.gamma_p = 0.5 * MatrixXd::Identity(4, 4);
    p.lambda = (VectorXd(2) << 1.0, 2.0).finished();
  }
  if (rob) robust(p);
  const tmrac::ReferenceModel ref(Ar, br, cr);
  tmrac::OutputFeedbackTMRAC<N, NR> ctrl(ref, n, p);
  tmrac::LinearPlant<N> plant(A, b, p.dt, VectorXd(), c);
  const auto output = [](const tmrac::LinearPlant<N>& q) { return q.output(); };
  print(std::string("of n=") + std::to_string(n) + " " + size + (rob ? " robust" : " default"),
        measure(ctrl, plant, output, 1.0, reps));
}

}  // namespace

int main(int argc, char** argv) {
  const int reps = argc > 1 ? std::atoi(argv[1]) : 1000;
  for (bool rob : {false, true}) {
    state_feedback<1>(1, "fixed", rob, reps);
    state_feedback<kDyn>(1, "dynamic", rob, reps);
    state_feedback<2>(2, "fixed", rob, reps);
    state_feedback<kDyn>(2, "dynamic", rob, reps);
    state_feedback<4>(4, "fixed", rob, reps);
    state_feedback<kDyn>(4, "dynamic", rob, reps);
    state_feedback<8>(8, "fixed", rob, reps);
    state_feedback<kDyn>(8, "dynamic", rob, reps);
    output_feedback<1, 1>(1, "fixed", rob, reps);
    output_feedback<1, kDyn>(1, "<1,Dyn>", rob, reps);
    output_feedback<kDyn, kDyn>(1, "dynamic", rob, reps);
    output_feedback<2, 1>(2, "fixed", rob, reps);
    output_feedback<2, kDyn>(2, "<2,Dyn>", rob, reps);
    output_feedback<kDyn, kDyn>(2, "dynamic", rob, reps);
  }
  return 0;
}
