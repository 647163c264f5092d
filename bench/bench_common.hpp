// Shared by the C++ benchmarks: the benchmark problem, statistics, machine info.
#pragma once

#include <tmrac/tmrac.hpp>

#include <algorithm>
#include <cstdio>
#include <fstream>
#include <numeric>
#include <string>
#include <vector>

#ifndef TMRAC_BENCH_FLAGS
#define TMRAC_BENCH_FLAGS "(unknown)"
#endif

namespace bench {

//! Example 1 of SPEC §6 generalised to n states (n = 1 is Example 1 exactly):
//!   A_r = -5 I + superdiagonal(1)   (Hurwitz, all eigenvalues -5)
//!   b_r = 2 * ones(n)
//!   plant A = A_r + b_r c^T, c = (3/n) ones (unstable), b = b_r / 4
//! so the matching conditions hold with theta_x* = -4 c, theta_r* = 4.
//! Q = 5 I (n = 1: P b_r = 1, S = e), Gamma_I = 9 I, Gamma_p = 0.6 I, band [-1, 1],
//! gamma_c = 1, eps = 0.5, h = 1e-3, r = 3.
struct Problem {
  Eigen::MatrixXd Ar, A;
  Eigen::VectorXd br, b;
  tmrac::StateFeedbackParameters p;
  double r = 3.0;
};

inline Problem problem(int n) {
  Problem pr;
  pr.Ar = -5.0 * Eigen::MatrixXd::Identity(n, n);
  for (int i = 0; i + 1 < n; ++i) pr.Ar(i, i + 1) = 1.0;
  pr.br = Eigen::VectorXd::Constant(n, 2.0);
  pr.A = pr.Ar + pr.br * Eigen::VectorXd::Constant(n, 3.0 / n).transpose();
  pr.b = pr.br / 4.0;
  const int m = n + 1;
  pr.p.dt = 1e-3;
  pr.p.Q = 5.0 * Eigen::MatrixXd::Identity(n, n);
  pr.p.gamma_i = 9.0 * Eigen::MatrixXd::Identity(m, m);
  pr.p.gamma_p = 0.6 * Eigen::MatrixXd::Identity(m, m);
  pr.p.band = {-1.0, 1.0};
  pr.p.gamma_c = 1.0;
  pr.p.eps = 0.5;
  return pr;
}

struct Stats {
  double mean = 0, min = 0, p50 = 0, p99 = 0, p999 = 0, max = 0;
  std::size_t count = 0;
};

//! Nearest-rank percentiles.
inline Stats stats(std::vector<double> v) {
  Stats s;
  s.count = v.size();
  if (v.empty()) return s;
  std::sort(v.begin(), v.end());
  auto q = [&](double f) {
    std::size_t k = static_cast<std::size_t>(f * static_cast<double>(v.size()));
    if (k >= v.size()) k = v.size() - 1;
    return v[k];
  };
  s.mean = std::accumulate(v.begin(), v.end(), 0.0) / static_cast<double>(v.size());
  s.min = v.front();
  s.p50 = q(0.50);
  s.p99 = q(0.99);
  s.p999 = q(0.999);
  s.max = v.back();
  return s;
}

inline std::string cpu_model() {
  std::ifstream f("/proc/cpuinfo");
  std::string line;
  while (std::getline(f, line)) {
    if (line.rfind("model name", 0) == 0) {
      const auto c = line.find(':');
      return c == std::string::npos ? line : line.substr(c + 2);
    }
  }
  return "(unknown)";
}

inline void print_machine(const char* program) {
  std::printf("%s: CPU %s; compiler %s; flags %s", program, cpu_model().c_str(),
#if defined(__clang__)
              "clang " __clang_version__,
#elif defined(__GNUC__)
              "g++ " __VERSION__,
#else
              "(unknown)",
#endif
              TMRAC_BENCH_FLAGS);
  std::printf("; ISA used: %s%s%s; Eigen %d.%d.%d\n",
#if defined(__AVX512F__)
              "AVX-512",
#elif defined(__AVX2__)
              "AVX2",
#elif defined(__AVX__)
              "AVX",
#else
              "SSE2",
#endif
#if defined(__FMA__)
              "+FMA",
#else
              " (no FMA)",
#endif
              "", EIGEN_WORLD_VERSION, EIGEN_MAJOR_VERSION, EIGEN_MINOR_VERSION);
}

}  // namespace bench
