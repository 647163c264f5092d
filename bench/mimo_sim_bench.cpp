// Where a step of Python's `tmrac.simulate` of Example 3 (SPEC §9, n = 4, m = 2, 2·10^4
// steps) goes, in C++: the binding's types (MimoStateFeedbackTMRAC<Dynamic, Dynamic,
// StandardBasis>, MimoLinearPlant<Dynamic, Dynamic>) and tmrac::simulate into warm
// caller-owned arrays, then its parts alone: the loop with only u and x recorded, step +
// plant, the plant alone, the u_c QP alone on the run's (H, f), and the same at the fixed
// size <4, 2>. Best and median of `repeats` runs of 2·10^4 steps, ns per step; every run's u
// checked bit for bit against the first. Timing only, no asserts.
#include "bench_common.hpp"

#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <functional>
#include <vector>

namespace {

using Clock = std::chrono::steady_clock;
using Eigen::MatrixXd;
using Eigen::VectorXd;
constexpr int kDyn = Eigen::Dynamic;
constexpr Eigen::Index kSteps = 20000;

struct Example3 {
  MatrixXd A, A_r, B_r, B_true;
  tmrac::MimoParameters p;
  tmrac::RowMatrix r;  // per step
};

Example3 example3() {
  Example3 c;
  MatrixXd B = MatrixXd::Zero(4, 2);
  B(1, 0) = B(3, 1) = 1.0;
  c.A.resize(4, 4);
  c.A << 0, 1, 0, 0, 1, -0.2, 0.5, 0, 0, 0, 0, 1, 0.5, 0, -2, -0.1;
  c.A_r.resize(4, 4);
  c.A_r << 0, 1, 0, 0, -4, -3.2, 0, 0, 0, 0, 0, 1, 0, 0, -4, -3.2;
  c.B_r = 4.0 * B;
  c.B_true = B * Eigen::Vector2d(0.6, 0.8).asDiagonal();
  c.p.dt = 1e-3;
  c.p.Q = MatrixXd::Identity(4, 4);
  c.p.B = B;
  c.p.gamma_i = 10.0 * MatrixXd::Identity(6, 6);
  c.p.gamma_p = MatrixXd::Identity(6, 6);
  c.p.lower = VectorXd::Constant(2, -0.5);
  c.p.upper = VectorXd::Constant(2, 0.5);
  c.r.resize(kSteps, 2);
  for (Eigen::Index k = 0; k < kSteps; ++k) {
    if (k < kSteps / 2) {
      c.r(k, 0) = 1.0, c.r(k, 1) = -1.0;
    } else {
      c.r(k, 0) = -1.0, c.r(k, 1) = 0.5;
    }
  }
  return c;
}

struct Timing {
  double best = 1e300, median = 0;
};

Timing timed(int repeats, const std::function<void()>& f) {
  std::vector<double> t;
  f();  // warm-up
  for (int i = 0; i < repeats; ++i) {
    const auto t0 = Clock::now();
    f();
    t.push_back(std::chrono::duration<double, std::nano>(Clock::now() - t0).count() / kSteps);
  }
  const bench::Stats s = bench::stats(t);
  return {s.min, s.p50};
}

void row(const char* name, const Timing& t) {
  std::printf("  %-58s %8.1f %8.1f\n", name, t.best, t.median);
  std::fflush(stdout);
}

//! The record of every MIMO signal (or only u and x) over `storage`.
struct Storage {
  std::vector<std::vector<double>> data;
  tmrac::MimoRecord record(bool all, Eigen::Index n, Eigen::Index m, Eigen::Index p) {
    constexpr std::size_t K = tmrac::kSignalCount<tmrac::MimoRecord>;
    std::array<double*, K> ptr{};
    data.resize(K);
    for (std::size_t k = 0; k < K; ++k) {
      const auto& s = tmrac::Signals<tmrac::MimoRecord>::table[k];
      const bool keep = all || !std::strcmp(s.name, "u") || !std::strcmp(s.name, "x");
      const Eigen::Index w = tmrac::columns(s.width, n, n, m, p);
      if (!keep || w == 0) continue;
      data[k].assign(static_cast<std::size_t>(kSteps * w), 0.0);
      ptr[k] = data[k].data();
    }
    return tmrac::make_record<tmrac::MimoRecord>(ptr, kSteps, n, n, m, p);
  }
};

//! Every recorded signal of a's run bit for bit equal to b's.
bool same_record(const Storage& a, const Storage& b) {
  for (std::size_t k = 0; k < a.data.size(); ++k) {
    if (a.data[k].size() != b.data[k].size()) return false;
    if (std::memcmp(a.data[k].data(), b.data[k].data(), sizeof(double) * a.data[k].size()) != 0)
      return false;
  }
  return true;
}

template <class Ctrl, class Plant>
void parts(const char* label, Ctrl ctrl, Plant plant, const Example3& c, int repeats,
           const Storage* reference, bool detail) {
  std::printf("%s\n", label);
  const tmrac::RowMatrix none(0, 2);
  Storage all, ux;
  tmrac::MimoRecord rec_all = all.record(true, 4, 2, ctrl.basis_size());
  tmrac::MimoRecord rec_ux = ux.record(false, 4, 2, ctrl.basis_size());
  row("simulate, all 13 signals (Python's default)", timed(repeats, [&] {
        tmrac::simulate(plant, ctrl, kSteps, c.r, none, none, none, rec_all);
      }));
  if (reference) {
    std::printf("  (every signal bit for bit the binding's: %s)\n",
                same_record(all, *reference) ? "yes" : "NO");
  }
  row("simulate, signals u and x",
      timed(repeats, [&] { tmrac::simulate(plant, ctrl, kSteps, c.r, none, none, none, rec_ux); }));
  row("step + plant (no record, no edges)", timed(repeats, [&] {
        ctrl.reset(), plant.reset();
        for (Eigen::Index k = 0; k < kSteps; ++k) {
          plant.advance(ctrl.step(plant.state(), c.r.row(k).transpose()));
        }
      }));
  if (!detail) return;
  // The plant alone on the run's u; the u_c QP alone on the run's (H, f) (as the step forms
  // them from Θ_c and v with R = I).
  std::vector<typename Ctrl::Input> us;
  std::vector<typename Ctrl::Square> Hs;
  std::vector<typename Ctrl::Input> fs;
  ctrl.reset(), plant.reset();
  for (Eigen::Index k = 0; k < kSteps; ++k) {
    const auto& u = ctrl.step(plant.state(), c.r.row(k).transpose());
    typename Ctrl::Square G = ctrl.theta_c().transpose();
    G.diagonal().array() += 1.0;
    Hs.push_back(G.transpose().lazyProduct(G));
    fs.push_back(G.transpose() * ctrl.v());
    us.push_back(u);
    plant.advance(u);
  }
  row("plant alone", timed(repeats, [&] {
        plant.reset();
        for (Eigen::Index k = 0; k < kSteps; ++k) plant.advance(us[static_cast<std::size_t>(k)]);
      }));
  tmrac::BoxQP<Ctrl::Input::RowsAtCompileTime> qp(2);
  typename Ctrl::Input z = ctrl.uc();
  double sink = 0;
  row("u_c QP alone (BoxQP::solve on the run's H, f)", timed(repeats, [&] {
        for (Eigen::Index k = 0; k < kSteps; ++k) {
          const auto i = static_cast<std::size_t>(k);
          qp.solve(Hs[i], fs[i], ctrl.lower(), ctrl.upper(), z);
          sink += z(0);
        }
      }));
  if (sink == 12345.678) std::printf(" ");
}

//! The binding's dynamic controller and the held <4, 2> one: every signal of the same run
//! bit for bit (memcmp, so signed zeros too) in the configurations of the tests' options.
void check_configurations(const Example3& c) {
  using SB = tmrac::StandardBasis;
  struct Config {
    const char* name;
    void (*apply)(tmrac::MimoParameters&, tmrac::RowMatrix&);
  };
  const Config configs[] = {
      {"Example 3", [](tmrac::MimoParameters&, tmrac::RowMatrix&) {}},
      {"r = 0 for the first 100 steps",
       [](tmrac::MimoParameters&, tmrac::RowMatrix& r) { r.topRows(100).setZero(); }},
      {"R weighted",
       [](tmrac::MimoParameters& p, tmrac::RowMatrix&) {
         p.R = (MatrixXd(2, 2) << 1.0, 0.3, 0.3, 2.0).finished();
       }},
      {"R_rate, W, u_pref",
       [](tmrac::MimoParameters& p, tmrac::RowMatrix&) {
         p.objective.R_rate = 0.5 * MatrixXd::Identity(2, 2);
         p.objective.W = (MatrixXd(2, 2) << 2.0, 0.5, 0.5, 1.0).finished();
         p.objective.u_pref = (VectorXd(2) << 0.1, -0.2).finished();
       }},
      {"nearest_zero",
       [](tmrac::MimoParameters& p, tmrac::RowMatrix&) {
         p.objective.W = MatrixXd::Identity(2, 2);
         p.objective.preference = tmrac::Objective::Preference::nearest_zero;
       }},
      {"parametrization 2",
       [](tmrac::MimoParameters& p, tmrac::RowMatrix&) { p.parametrization = 2; }},
      {"classical", [](tmrac::MimoParameters& p, tmrac::RowMatrix&) { p.tube = false; }},
      {"sigma, dead zone, ball",
       [](tmrac::MimoParameters& p, tmrac::RowMatrix&) {
         p.robust.sigma = 0.05, p.robust.dead_zone = 1e-3, p.robust.ball_radius = 3.0;
       }},
      {"switching sigma, e-modification",
       [](tmrac::MimoParameters& p, tmrac::RowMatrix&) {
         p.robust.sigma0 = 0.1, p.robust.M0 = 1.0, p.robust.nu = 0.01;
       }},
      {"u_max 4 with hedging",
       [](tmrac::MimoParameters& p, tmrac::RowMatrix&) { p.u_max = VectorXd::Constant(2, 4.0); }},
      {"sign -1 on input 2, theta0, xr0 with -0",
       [](tmrac::MimoParameters& p, tmrac::RowMatrix&) {
         p.sign = (Eigen::VectorXi(2) << 1, -1).finished();
         p.theta0 = MatrixXd::Zero(6, 2);
         p.xr0 = (VectorXd(4) << -0.0, 0.1, -0.0, -0.0).finished();
       }},
      {"Example 3, band moving every step", [](tmrac::MimoParameters&, tmrac::RowMatrix&) {}},
      {"basis (the binding holds it dynamic)",
       [](tmrac::MimoParameters& p, tmrac::RowMatrix&) {
         p.gamma_i = 10.0 * MatrixXd::Identity(9, 9);
         p.gamma_p = MatrixXd::Identity(9, 9);
       }},
      {"full Gamma_p, Gamma_I",
       [](tmrac::MimoParameters& p, tmrac::RowMatrix&) {
         MatrixXd L = MatrixXd::Identity(6, 6);
         for (int i = 1; i < 6; ++i) L(i, i - 1) = 0.3;
         p.gamma_i = 5.0 * L * L.transpose();
         p.gamma_p = 0.5 * L * L.transpose();
       }},
  };
  std::printf("bit for bit, <Dynamic, Dynamic, StandardBasis> vs <4, 2, StandardBasis> (every "
              "signal of a 2e4-step simulate, memcmp):\n");
  for (const Config& cfg : configs) {
    Example3 e = c;
    if (std::strcmp(cfg.name, "sign -1 on input 2, theta0, xr0 with -0") == 0) {
      e.B_true.col(1) *= -1.0;  // the plant's effectiveness sign as the controller's S_Λ
    }
    cfg.apply(e.p, e.r);
    const tmrac::RowMatrix no(0, 2);
    const bool moving = std::strcmp(cfg.name, "Example 3, band moving every step") == 0;
    tmrac::RowMatrix lo(moving ? kSteps : 0, 2), hi(moving ? kSteps : 0, 2);
    for (Eigen::Index k = 0; k < lo.rows(); ++k) {
      lo.row(k).setConstant(-0.5 + 0.3 * std::sin(1e-3 * k)), hi.row(k).setConstant(0.6);
    }
    tmrac::BasisSpec spec;
    if (std::strcmp(cfg.name, "basis (the binding holds it dynamic)") == 0) {
      spec.constant = true;
      spec.centers = MatrixXd::Zero(2, 4);
      spec.centers(1, 0) = 0.5;
      spec.sigmas = VectorXd::Constant(2, 0.7);
    }
    const SB basis = spec.size() ? SB(spec, 4) : SB();
    tmrac::MimoStateFeedbackTMRAC<kDyn, kDyn, SB> dyn(e.A_r, e.B_r, e.p, basis);
    tmrac::MimoStateFeedbackTMRAC<4, 2, SB> fixed(dyn);
    tmrac::MimoLinearPlant<kDyn, kDyn> plant(e.A, e.B_true, e.p.dt);
    Storage a, b;
    const Eigen::Index p = basis.size();
    tmrac::MimoRecord ra = a.record(true, 4, 2, p), rb = b.record(true, 4, 2, p);
    bool ran = true;
    try {
      tmrac::simulate(plant, dyn, kSteps, e.r, lo, hi, no, ra);
      tmrac::simulate(plant, fixed, kSteps, e.r, lo, hi, no, rb);
    } catch (const std::exception& ex) {
      ran = false;
      std::printf("  %-40s (run stopped: %s)\n", cfg.name, ex.what());
    }
    if (ran) std::printf("  %-40s %s\n", cfg.name, same_record(a, b) ? "yes" : "NO");
  }
}

}  // namespace

int main(int argc, char** argv) {
  const int repeats = argc > 1 ? std::atoi(argv[1]) : 30;
  bench::print_machine("mimo_sim_bench");
  const Example3 c = example3();
  std::printf("Example 3, %ld steps; ns per step: best and median of %d runs\n",
              static_cast<long>(kSteps), repeats);
  std::printf("  %-58s %8s %8s\n", "", "best", "median");
  if (argc > 2 && std::strcmp(argv[2], "--check") == 0) {
    check_configurations(c);
    return 0;
  }
  using SB = tmrac::StandardBasis;
  const SB none_basis;  // no basis functions, as the binding holds it
  using Dyn = tmrac::MimoStateFeedbackTMRAC<kDyn, kDyn, SB>;
  using PlantDyn = tmrac::MimoLinearPlant<kDyn, kDyn>;
  using Plant42 = tmrac::MimoLinearPlant<4, 2>;
  const Dyn dyn(c.A_r, c.B_r, c.p, none_basis);
  const PlantDyn plant(c.A, c.B_true, c.p.dt);
  Storage ref;
  {
    Dyn d(dyn);
    PlantDyn pl(plant);
    tmrac::MimoRecord rec = ref.record(true, 4, 2, 0);
    const tmrac::RowMatrix none(0, 2);
    tmrac::simulate(pl, d, kSteps, c.r, none, none, none, rec);
  }
  parts("the binding's types: <Dynamic, Dynamic, StandardBasis>, plant <Dynamic, Dynamic>", dyn,
        plant, c, repeats, nullptr, true);
  using Fixed42 = tmrac::MimoStateFeedbackTMRAC<4, 2, SB>;
  parts("<4, 2, StandardBasis> (regressor at Dynamic), plant <Dynamic, Dynamic>",
        Fixed42(c.A_r, c.B_r, c.p, none_basis), plant, c, repeats, &ref, false);
  parts("<4, 2, StandardBasis> (regressor at Dynamic), plant <4, 2>",
        Fixed42(c.A_r, c.B_r, c.p, none_basis), Plant42(c.A, c.B_true, c.p.dt), c, repeats, &ref,
        true);
  parts("<4, 2> (NoBasis: regressor at 6), plant <4, 2>",
        tmrac::MimoStateFeedbackTMRAC<4, 2>(c.A_r, c.B_r, c.p), Plant42(c.A, c.B_true, c.p.dt), c,
        repeats, &ref, false);
  check_configurations(c);
  return 0;
}
