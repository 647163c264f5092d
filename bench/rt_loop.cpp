// A real-time loop: controller + simulated plant released at a fixed period (1 kHz, 10 kHz)
// by clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME) on an absolute schedule
// (release k at t_start + k * period; a late step does not shift later releases).
//
// Per release k, with CLOCK_MONOTONIC read right after the wake-up (t0), after
// ctrl.step (t1) and after plant.advance (t2):
//   wake-up jitter  = t0 - release_k            (how late the thread got the CPU)
//   step latency    = t1 - t0                   (includes one clock read, see "clock read")
//   step+plant      = t2 - t0
//   missed deadline = t2 > release_{k+1}        (the work of step k ran into the next period)
//   stall episode   = a run of consecutive wake-ups each later than one period; after a stall
//                     the releases it skipped run back to back (absolute schedule), so one
//                     stall of d ms counts about d * rate missed deadlines
// The controller runs continuously (no resets), as a real controller would.
// SCHED_FIFO (priority 80) and mlockall are tried and reported; nothing asserts on timing.
#include "bench_common.hpp"

#include <sched.h>
#include <sys/mman.h>
#include <sys/resource.h>
#include <time.h>
#include <unistd.h>

#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <vector>

namespace {

inline long long now_ns() {
  timespec ts;
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return static_cast<long long>(ts.tv_sec) * 1000000000LL + ts.tv_nsec;
}

inline timespec to_timespec(long long ns) {
  timespec ts;
  ts.tv_sec = static_cast<time_t>(ns / 1000000000LL);
  ts.tv_nsec = static_cast<long>(ns % 1000000000LL);
  return ts;
}

struct RtResult {
  bench::Stats step, step_plant, jitter;
  long missed = 0, late_by_period = 0, stalls = 0, bad = 0, releases = 0;
  double steal_ms = NAN;      // hypervisor steal time of the whole VM during the run
  long invol_switches = 0;    // involuntary context switches of this thread during the run
};

//! Steal time of all CPUs so far [ms] (the 8th field of the "cpu" line of /proc/stat).
double steal_ms_now() {
  std::FILE* f = std::fopen("/proc/stat", "r");
  if (!f) return NAN;
  unsigned long long v[8] = {};
  const int got = std::fscanf(f, "cpu %llu %llu %llu %llu %llu %llu %llu %llu", &v[0], &v[1], &v[2],
                              &v[3], &v[4], &v[5], &v[6], &v[7]);
  std::fclose(f);
  if (got != 8) return NAN;
  return 1000.0 * static_cast<double>(v[7]) / static_cast<double>(sysconf(_SC_CLK_TCK));
}

long invol_switches_now() {
  rusage ru{};
#ifdef RUSAGE_THREAD
  getrusage(RUSAGE_THREAD, &ru);
#else
  getrusage(RUSAGE_SELF, &ru);
#endif
  return ru.ru_nivcsw;
}

template <int N>
RtResult rt_run(int n, double rate_hz, double seconds) {
  bench::Problem pr = bench::problem(n);
  pr.p.dt = 1.0 / rate_hz;  // the controller (and plant) step is the loop's period
  const tmrac::ReferenceModel ref(pr.Ar, pr.br);
  tmrac::StateFeedbackTMRAC<N> ctrl(ref, pr.p);
  tmrac::LinearPlant<N> plant(pr.A, pr.b, pr.p.dt);
  const long steps = static_cast<long>(std::llround(rate_hz * seconds));
  const long long period = static_cast<long long>(std::llround(1e9 / rate_hz));
  // Preallocated and touched before the loop: nothing allocates or faults inside it.
  std::vector<double> step_ns(steps, 0.0), both_ns(steps, 0.0), jitter_ns(steps, 0.0);
  RtResult res;
  const double r = pr.r;
  // A short untimed warm-up, then the schedule starts 2 ms from now.
  for (int k = 0; k < 100; ++k) plant.advance(ctrl.step(plant.state(), r));
  ctrl.reset();
  plant.reset();
  const double steal0 = steal_ms_now();
  const long invol0 = invol_switches_now();
  long long release = now_ns() + 2000000LL;
  bool late = false;
  for (long k = 0; k < steps; ++k) {
    const timespec ts = to_timespec(release);
    while (clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &ts, nullptr) == EINTR) {
    }
    const long long t0 = now_ns();
    const double u = ctrl.step(plant.state(), r);
    const long long t1 = now_ns();
    plant.advance(u);
    const long long t2 = now_ns();
    if (ctrl.status() != tmrac::StepStatus::ok) ++res.bad;
    jitter_ns[k] = static_cast<double>(t0 - release);
    step_ns[k] = static_cast<double>(t1 - t0);
    both_ns[k] = static_cast<double>(t2 - t0);
    if (t2 > release + period) ++res.missed;
    if (t0 - release > period) {
      ++res.late_by_period;
      if (!late) ++res.stalls;  // a new episode; the releases it skipped then run back to back
      late = true;
    } else {
      late = false;
    }
    release += period;
  }
  res.releases = steps;
  res.steal_ms = steal_ms_now() - steal0;
  res.invol_switches = invol_switches_now() - invol0;
  res.step = bench::stats(step_ns);
  res.step_plant = bench::stats(both_ns);
  res.jitter = bench::stats(jitter_ns);
  return res;
}

void print_stats_row(const char* label, const char* what, const bench::Stats& s) {
  std::printf("  %-22s %-11s %9.0f %9.0f %9.0f %9.0f %10.0f\n", label, what, s.mean, s.p50, s.p99,
              s.p999, s.max);
}

void report(const char* label, const RtResult& r) {
  print_stats_row(label, "step", r.step);
  print_stats_row("", "step+plant", r.step_plant);
  print_stats_row("", "wake jitter", r.jitter);
  std::printf("  %-22s releases %ld, missed deadlines %ld (%.3f%%), wake-ups later than a period "
              "%ld in %ld stall episodes, bad steps %ld\n",
              "", r.releases, r.missed,
              100.0 * static_cast<double>(r.missed) / static_cast<double>(r.releases),
              r.late_by_period, r.stalls, r.bad);
  std::printf("  %-22s during the run: VM steal time %.0f ms (all vCPUs), involuntary context "
              "switches of this thread %ld\n",
              "", r.steal_ms, r.invol_switches);
}

}  // namespace

int main(int argc, char** argv) {
  double seconds = 3.0;
  for (int i = 1; i < argc; ++i) {
    if (!std::strcmp(argv[i], "--seconds") && i + 1 < argc) seconds = std::atof(argv[++i]);
  }
  if (seconds > 5.0) seconds = 5.0;  // each run stays short
  bench::print_machine("rt_loop");

  sched_param sp{};
  sp.sched_priority = 80;
  const bool fifo = sched_setscheduler(0, SCHED_FIFO, &sp) == 0;
  const int fifo_errno = fifo ? 0 : errno;
  const bool locked = mlockall(MCL_CURRENT | MCL_FUTURE) == 0;
  const int lock_errno = locked ? 0 : errno;
  std::printf("SCHED_FIFO priority 80: %s; mlockall: %s\n",
              fifo ? "USED"
                   : (std::string("not permitted (") + std::strerror(fifo_errno) +
                      "), running SCHED_OTHER")
                         .c_str(),
              locked ? "yes" : (std::string("no (") + std::strerror(lock_errno) + ")").c_str());

  // Cost of one CLOCK_MONOTONIC read (every latency below includes one).
  std::vector<double> clk(20000);
  for (auto& c : clk) {
    const long long a = now_ns();
    const long long b = now_ns();
    c = static_cast<double>(b - a);
  }
  const bench::Stats cs = bench::stats(clk);
  timespec res_ts;
  clock_getres(CLOCK_MONOTONIC, &res_ts);
  std::printf("clock read (back-to-back CLOCK_MONOTONIC): p50 %.0f ns, min %.0f ns; resolution "
              "%ld ns\n",
              cs.p50, cs.min, res_ts.tv_nsec);
  std::printf("%.1f s per run; all times in ns\n\n", seconds);
  std::printf("  %-22s %-11s %9s %9s %9s %9s %10s\n", "run", "", "mean", "p50", "p99", "p99.9",
              "max");
  report("n=1 (Example 1) 1 kHz", rt_run<1>(1, 1e3, seconds));
  report("n=1 (Example 1) 10 kHz", rt_run<1>(1, 1e4, seconds));
  report("n=4 fixed 1 kHz", rt_run<4>(4, 1e3, seconds));
  report("n=4 fixed 10 kHz", rt_run<4>(4, 1e4, seconds));
  if (fifo) {
    sched_param other{};
    sched_setscheduler(0, SCHED_OTHER, &other);
  }
  return 0;
}
