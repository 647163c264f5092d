// The private module tmrac._core: the controllers at fixed sizes 1..8 (dynamic above), bound thinly.
#include <pybind11/eigen.h>
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <algorithm>
#include <atomic>
#include <limits>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <vector>
#include <type_traits>
#include <utility>
#include <variant>

#include "tmrac/tmrac.hpp"

namespace py = pybind11;
using Eigen::MatrixXd;
using Eigen::VectorXd;
using CRefV = Eigen::Ref<const VectorXd>;

namespace {

template <int N>
using SFN = tmrac::StateFeedbackTMRAC<N>;
template <int N>
using OFN = tmrac::OutputFeedbackTMRAC<N, Eigen::Dynamic>;
using SF = SFN<Eigen::Dynamic>;
using OF = OFN<Eigen::Dynamic>;

//! Calls f with std::integral_constant<int, N>: the fixed order for 1..8, else Eigen::Dynamic.
template <class F>
decltype(auto) with_order(Eigen::Index n, F&& f) {
  switch (n) {
    case 1: return f(std::integral_constant<int, 1>{});
    case 2: return f(std::integral_constant<int, 2>{});
    case 3: return f(std::integral_constant<int, 3>{});
    case 4: return f(std::integral_constant<int, 4>{});
    case 5: return f(std::integral_constant<int, 5>{});
    case 6: return f(std::integral_constant<int, 6>{});
    case 7: return f(std::integral_constant<int, 7>{});
    case 8: return f(std::integral_constant<int, 8>{});
    default: return f(std::integral_constant<int, Eigen::Dynamic>{});
  }
}

//! The compile-time order of a controller type.
template <class>
struct order_of;
template <int N>
struct order_of<SFN<N>> : std::integral_constant<int, N> {};
template <int N, int NR>
struct order_of<tmrac::OutputFeedbackTMRAC<N, NR>> : std::integral_constant<int, N> {};

//! A controller held at its fixed order (1..8), or at Eigen::Dynamic above
//! that, so every call from Python (step, simulate) runs fixed-size code.
template <template <int> class C>
struct Held {
  using Variant = std::variant<C<1>, C<2>, C<3>, C<4>, C<5>, C<6>, C<7>, C<8>, C<Eigen::Dynamic>>;
  Variant v;

  explicit Held(C<Eigen::Dynamic>&& dyn) : v(fixed(std::move(dyn))) {}

  template <class F>
  decltype(auto) visit(F&& f) { return std::visit(std::forward<F>(f), v); }
  template <class F>
  decltype(auto) visit(F&& f) const { return std::visit(std::forward<F>(f), v); }
  Eigen::Index order() const { return visit([](const auto& c) { return c.order(); }); }
  double dt() const { return visit([](const auto& c) { return c.dt(); }); }

 private:
  static Variant fixed(C<Eigen::Dynamic>&& dyn) {
    return with_order(dyn.order(), [&](auto order) {
      constexpr int N = decltype(order)::value;
      if constexpr (N == Eigen::Dynamic) {
        return Variant(std::in_place_index<8>, std::move(dyn));
      } else {
        return Variant(std::in_place_index<N - 1>, dyn);
      }
    });
  }
};
using HSF = Held<SFN>;
using HOF = Held<OFN>;

//! A getter for a property: f(controller) on whichever order is held.
template <class H, class F>
auto get(F f) {
  return [f](const H& h) { return h.visit([&](const auto& c) { return f(c); }); };
}

// ---- result arrays ----------------------------------------------------------------------------

//! Keeps the memory of dropped result arrays for the next ones. A fresh
//! array's pages fault in on first touch (with the kernel zeroing each), which
//! costs more than recording into it; recycled memory is already mapped.
//! Holds at most kMaxBytes; larger blocks go straight back to the allocator.
class ArrayPool {
 public:
  static constexpr std::size_t kMaxBytes = std::size_t{256} << 20;

  static ArrayPool& instance() {
    static ArrayPool* pool = new ArrayPool;  // never destroyed: capsules may outlive the module
    return *pool;
  }

  double* take(std::size_t count) {
    {
      std::lock_guard<std::mutex> lock(mutex_);
      for (auto it = free_.begin(); it != free_.end(); ++it) {
        if (it->count == count) {
          double* p = it->data;
          cached_ -= count;
          free_.erase(it);
          return p;
        }
      }
    }
    return new double[count];  // every entry is written before the array is returned
  }

  void give(double* data, std::size_t count) {
    std::vector<double*> drop;
    {
      std::lock_guard<std::mutex> lock(mutex_);
      if (count * sizeof(double) > kMaxBytes) {
        drop.push_back(data);
      } else {
        free_.push_back({data, count});
        cached_ += count;
        while (cached_ * sizeof(double) > kMaxBytes) {  // oldest first
          drop.push_back(free_.front().data);
          cached_ -= free_.front().count;
          free_.erase(free_.begin());
        }
      }
    }
    for (double* p : drop) delete[] p;
  }

 private:
  struct Block {
    double* data;
    std::size_t count;
  };
  std::mutex mutex_;
  std::vector<Block> free_;
  std::size_t cached_ = 0;  // doubles
};

//! An uninitialised C-contiguous float64 array of `shape` from the pool; its
//! memory returns to the pool when the last view of it is dropped.
py::array_t<double> pooled(std::vector<py::ssize_t> shape) {
  std::size_t count = 1;
  for (auto d : shape) count *= static_cast<std::size_t>(d);
  count = std::max<std::size_t>(count, 1);
  struct Owned {
    double* data;
    std::size_t count;
  };
  auto* owned = new Owned{ArrayPool::instance().take(count), count};
  py::capsule owner(owned, [](void* p) {
    auto* o = static_cast<Owned*>(p);
    ArrayPool::instance().give(o->data, o->count);
    delete o;
  });
  return py::array_t<double>(std::move(shape), owned->data, owner);
}

//! Marks a result array read-only once C++ has filled it: a result is the record of its run.
py::array_t<double> read_only(py::array_t<double> a) {
  py::detail::array_proxy(a.ptr())->flags &= ~py::detail::npy_api::NPY_ARRAY_WRITEABLE_;
  return a;
}

//! The data of x if it is already a native, aligned, contiguous float64
//! vector of length n (no conversion, no allocation), else nullptr.
const double* float64_vector(py::handle x, Eigen::Index n) {
  constexpr int kNotSwapped = 0x0200;  // NPY_ARRAY_NOTSWAPPED
  constexpr int kFlags = py::detail::npy_api::NPY_ARRAY_C_CONTIGUOUS_ |
                         py::detail::npy_api::NPY_ARRAY_ALIGNED_ | kNotSwapped;
  if (!py::detail::npy_api::get().PyArray_Check_(x.ptr())) return nullptr;
  const auto* a = py::detail::array_proxy(x.ptr());
  if (a->nd != 1 || a->dimensions[0] != n || (a->flags & kFlags) != kFlags) return nullptr;
  if (py::detail::array_descriptor_proxy(a->descr)->type_num != py::detail::npy_api::NPY_DOUBLE_) {
    return nullptr;
  }
  return reinterpret_cast<const double*>(a->data);
}

[[noreturn]] void bad_shape(const py::array& x, Eigen::Index n) {
  std::string shape = "(";
  for (py::ssize_t i = 0; i < x.ndim(); ++i) shape += (i ? ", " : "") + std::to_string(x.shape(i));
  shape += x.ndim() == 1 ? ",)" : ")";
  throw tmrac::InvalidParameter("x", "expected shape (" + std::to_string(n) + ",), got " + shape);
}

//! Runs simulate() on the held controller, with the plant at the same fixed
//! order when it has one (a plant with unmodelled dynamics stays dynamic).
template <class Ctrl, class... Args>
void run_on(Ctrl& ctrl, tmrac::LinearPlant<Eigen::Dynamic>& plant, Args&&... args) {
  constexpr int N = order_of<Ctrl>::value;
  if constexpr (N != Eigen::Dynamic) {
    if (plant.order() == N) {
      tmrac::LinearPlant<N> fixed(plant);
      tmrac::simulate(fixed, ctrl, std::forward<Args>(args)...);
      return;
    }
  }
  tmrac::simulate(plant, ctrl, std::forward<Args>(args)...);
}

//! A step counter another Python thread can read while simulate() runs.
struct Progress {
  std::atomic<long long> steps{0};
};

tmrac::SimulationOptions options(Eigen::Index record_every, double max_abs,
                                 Progress* progress = nullptr) {
  tmrac::SimulationOptions o;
  if (progress) o.progress = &progress->steps;
  o.record_every = record_every;
  o.max_abs = max_abs;
  tmrac::detail::check_options(o);
  return o;
}

// ---- many runs across threads -------------------------------------------------

using CRefRM = Eigen::Ref<const tmrac::RowMatrix>;

//! The signals a record holds, in the order of its fields, with their widths.
struct SignalSpec {
  const char* name;
  int width;  // 0: one column; 1: n; 2: n + 1; 3: 2n
};
const std::vector<SignalSpec> kStateFeedbackSignals = {
    {"x", 1},  {"xr", 1}, {"e", 1},  {"xr_lower", 1}, {"xr_upper", 1}, {"omega", 2},
    {"theta", 2}, {"u", 0}, {"ua", 0}, {"uc", 0}, {"S", 0}, {"theta_c", 0}};
const std::vector<SignalSpec> kOutputFeedbackSignals = {
    {"x", 1},  {"omega", 3}, {"theta", 3}, {"y", 0},  {"yr", 0}, {"e", 0},
    {"yr_lower", 0}, {"yr_upper", 0}, {"u", 0}, {"ua", 0}, {"uc", 0}, {"theta_c", 0}};

Eigen::Index width(int kind, Eigen::Index n) {
  switch (kind) {
    case 0: return 1;
    case 1: return n;
    case 2: return n + 1;
    default: return 2 * n;
  }
}

template <class H>
py::dict simulate_many(const std::vector<H*>& ctrls, const std::vector<MatrixXd>& A,
                       const std::vector<VectorXd>& b, const std::vector<VectorXd>& c,
                       const std::vector<VectorXd>& x0, const CRefRM& r, const CRefRM& lower,
                       const CRefRM& upper, const CRefRM& d,
                       const std::vector<std::string>& signals, unsigned n_threads,
                       bool allow_nonminimum_phase, double max_abs) {
  constexpr bool sf = std::is_same_v<H, HSF>;
  const auto& specs = sf ? kStateFeedbackSignals : kOutputFeedbackSignals;
  const std::size_t cases = ctrls.size();
  if (A.size() != cases || b.size() != cases || x0.size() != cases || (!sf && c.size() != cases)) {
    throw tmrac::InvalidParameter("plants", "need one plant per controller");
  }
  // A signal is one row shared by all cases, or one row per case.
  auto per_case = [&](const CRefRM& m, const char* name) {
    if (m.rows() > 1 && static_cast<std::size_t>(m.rows()) != cases) {
      throw tmrac::InvalidParameter(name, "needs 1 or " + std::to_string(cases) + " rows");
    }
  };
  per_case(r, "r"), per_case(lower, "tube lower"), per_case(upper, "tube upper"), per_case(d, "d");
  for (std::size_t i = 0; i < cases; ++i) {
    for (std::size_t j = 0; j < i; ++j) {
      if (ctrls[i] == ctrls[j]) {
        throw tmrac::InvalidParameter("controllers", "cases " + std::to_string(j) + " and " +
                                                         std::to_string(i) + " share one controller");
      }
    }
    if (ctrls[i]->order() != ctrls[0]->order()) {
      throw tmrac::InvalidParameter("controllers", "all must have the same order");
    }
  }
  const Eigen::Index steps = r.cols(), n = cases ? ctrls[0]->order() : 0;
  const auto opt = options(1, max_abs);
  auto index_of = [&](const char* name) {
    return static_cast<std::size_t>(
        std::find_if(specs.begin(), specs.end(),
                     [&](const SignalSpec& sp) { return std::string(sp.name) == name; }) -
        specs.begin());
  };
  // u and e feed the metrics, so they are recorded (into scratch) even when not kept.
  const std::size_t k_u = index_of("u"), k_e = index_of("e");
  std::vector<bool> wanted(specs.size(), false);
  py::dict out;
  std::vector<double*> base(specs.size(), nullptr);
  for (const auto& name : signals) {
    auto it = std::find_if(specs.begin(), specs.end(), [&](const SignalSpec& s) { return name == s.name; });
    if (it == specs.end()) throw tmrac::InvalidParameter("signals", "unknown signal '" + name + "'");
    const std::size_t k = it - specs.begin();
    if (wanted[k]) continue;
    wanted[k] = true;
    const Eigen::Index w = width(it->width, n);
    py::array_t<double> a = it->width == 0
        ? pooled({static_cast<py::ssize_t>(cases), static_cast<py::ssize_t>(steps)})
        : pooled({static_cast<py::ssize_t>(cases), static_cast<py::ssize_t>(steps),
                  static_cast<py::ssize_t>(w)});
    base[k] = a.mutable_data();
    out[it->name] = a;
  }
  py::array_t<double> effort(cases), peak(cases), final_e(cases), rms_e(cases);
  double* m_effort = effort.mutable_data();
  double* m_peak = peak.mutable_data();
  double* m_final = final_e.mutable_data();
  double* m_rms = rms_e.mutable_data();
  {
    py::gil_scoped_release release;
    tmrac::parallel_for(cases, n_threads, [&](std::size_t i) {
      std::vector<std::unique_ptr<double[]>> scratch;
      std::vector<double*> ptr(specs.size(), nullptr);
      for (std::size_t k = 0; k < specs.size(); ++k) {
        const Eigen::Index w = width(specs[k].width, n);
        if (wanted[k]) {
          ptr[k] = base[k] + static_cast<Eigen::Index>(i) * steps * w;
        } else if (k == k_u || k == k_e) {
          scratch.emplace_back(new double[static_cast<std::size_t>(steps * w)]);  // no zero-fill
          ptr[k] = scratch.back().get();
        }
      }
      auto M = [&](std::size_t k) {
        const Eigen::Index w = width(specs[k].width, n);
        return Eigen::Map<tmrac::RowMatrix>(ptr[k], ptr[k] ? steps : 0, w);
      };
      auto V = [&](std::size_t k) { return Eigen::Map<VectorXd>(ptr[k], ptr[k] ? steps : 0); };
      auto row = [&](const CRefRM& m) {
        return m.rows() == 0 ? VectorXd() : VectorXd(m.row(m.rows() == 1 ? 0 : i).transpose());
      };
      const VectorXd ri = row(r), lo = row(lower), hi = row(upper), di = row(d);
      ctrls[i]->visit([&](auto& ctrl) {
        if constexpr (sf) {
          tmrac::LinearPlant<Eigen::Dynamic> plant(A[i], b[i], ctrl.dt(), x0[i]);
          tmrac::StateFeedbackRecord rec{M(0), M(1), M(2), M(3), M(4), M(5), M(6),
                                         V(7), V(8), V(9), V(10), V(11)};
          run_on(ctrl, plant, ri, lo, hi, di, rec, opt);
          const auto m = tmrac::run_metrics(rec.u, rec.e, ctrl.dt());
          m_effort[i] = m.effort, m_peak[i] = m.peak_abs_u, m_final[i] = m.final_abs_e, m_rms[i] = m.rms_e;
        } else {
          tmrac::LinearPlant<Eigen::Dynamic> plant(A[i], b[i], ctrl.dt(), x0[i], c[i]);
          tmrac::OutputFeedbackRecord rec{M(0), M(1), M(2), V(3), V(4),  V(5),
                                          V(6), V(7), V(8), V(9), V(10), V(11)};
          run_on(ctrl, plant, ri, lo, hi, di, rec, allow_nonminimum_phase, opt);
          const auto m = tmrac::run_metrics(rec.u, rec.e, ctrl.dt());
          m_effort[i] = m.effort, m_peak[i] = m.peak_abs_u, m_final[i] = m.final_abs_e, m_rms[i] = m.rms_e;
        }
      });
    });
  }
  out["effort"] = effort;
  out["peak_abs_u"] = peak;
  out["final_abs_e"] = final_e;
  out["rms_e"] = rms_e;
  return out;
}

//! Pooled numpy arrays for the signals named, and empty Maps, which
//! simulate() skips, for the rest.
struct Outputs {
  py::dict arrays;
  std::vector<std::string> wanted;
  Eigen::Index rows;

  bool wants(const char* name) const {
    return std::find(wanted.begin(), wanted.end(), name) != wanted.end();
  }
  Eigen::Map<tmrac::RowMatrix> mat(const char* name, Eigen::Index cols) {
    if (!wants(name)) return {nullptr, 0, cols};
    auto a = pooled({static_cast<py::ssize_t>(rows), static_cast<py::ssize_t>(cols)});
    double* data = a.mutable_data();
    arrays[name] = read_only(std::move(a));
    return {data, rows, cols};
  }
  Eigen::Map<VectorXd> vec(const char* name) {
    if (!wants(name)) return {nullptr, 0};
    auto a = pooled({static_cast<py::ssize_t>(rows)});
    double* data = a.mutable_data();
    arrays[name] = read_only(std::move(a));
    return {data, rows};
  }
};

void check_signal_names(const std::vector<std::string>& signals,
                        const std::vector<SignalSpec>& specs) {
  for (const auto& name : signals) {
    if (std::none_of(specs.begin(), specs.end(),
                     [&](const SignalSpec& s) { return name == s.name; })) {
      throw tmrac::InvalidParameter("signals", "unknown signal '" + name + "'");
    }
  }
}

py::dict simulate_state_feedback(HSF& held, const MatrixXd& A, const VectorXd& b,
                                 const VectorXd& x0, const CRefV& r, const CRefV& lower,
                                 const CRefV& upper, const CRefV& d, Eigen::Index record_every,
                                 double max_abs, const std::vector<std::string>& signals,
                                 Progress* progress) {
  check_signal_names(signals, kStateFeedbackSignals);
  tmrac::LinearPlant<Eigen::Dynamic> plant(A, b, held.dt(), x0);
  const auto opt = options(record_every, max_abs, progress);
  const Eigen::Index n = held.order();
  Outputs o{py::dict(), signals, tmrac::recorded_rows(r.size(), opt)};
  tmrac::StateFeedbackRecord rec{
      o.mat("x", n),         o.mat("xr", n),         o.mat("e", n),     o.mat("xr_lower", n),
      o.mat("xr_upper", n),  o.mat("omega", n + 1),  o.mat("theta", n + 1), o.vec("u"),
      o.vec("ua"),           o.vec("uc"),            o.vec("S"),        o.vec("theta_c")};
  {
    py::gil_scoped_release release;
    held.visit([&](auto& ctrl) { run_on(ctrl, plant, r, lower, upper, d, rec, opt); });
  }
  return o.arrays;
}

//! tmrac::tube_edges into two pooled arrays.
py::tuple reference_edges(const HSF& held, const CRefV& r, const CRefV& lower,
                          const CRefV& upper, Eigen::Index record_every) {
  const auto opt = options(record_every, std::numeric_limits<double>::infinity());
  const Eigen::Index rows = tmrac::recorded_rows(r.size(), opt), n = held.order();
  auto lo_out = pooled({static_cast<py::ssize_t>(rows), static_cast<py::ssize_t>(n)});
  auto hi_out = pooled({static_cast<py::ssize_t>(rows), static_cast<py::ssize_t>(n)});
  Eigen::Map<tmrac::RowMatrix> lo_rec(lo_out.mutable_data(), rows, n);
  Eigen::Map<tmrac::RowMatrix> hi_rec(hi_out.mutable_data(), rows, n);
  {
    py::gil_scoped_release release;
    held.visit([&](const auto& ctrl) {
      tmrac::tube_edges(ctrl, r, lower, upper, lo_rec, hi_rec, record_every);
    });
  }
  return py::make_tuple(read_only(std::move(lo_out)), read_only(std::move(hi_out)));
}

py::dict simulate_output_feedback(HOF& held, const MatrixXd& A, const VectorXd& b,
                                  const VectorXd& c, const VectorXd& x0, const CRefV& r,
                                  const CRefV& lower, const CRefV& upper, const CRefV& d,
                                  bool allow_nonminimum_phase, Eigen::Index record_every,
                                  double max_abs, const std::vector<std::string>& signals,
                                  const MatrixXd& A_m, const VectorXd& b_m, const VectorXd& c_m,
                                  Progress* progress) {
  check_signal_names(signals, kOutputFeedbackSignals);
  tmrac::LinearPlant<Eigen::Dynamic> plant(A, b, held.dt(), x0, c);
  const auto opt = options(record_every, max_abs, progress);
  const Eigen::Index n = held.order();
  const tmrac::StateSpace modelled{A_m, b_m, c_m};
  const tmrac::StateSpace* m = A_m.size() ? &modelled : nullptr;
  Outputs o{py::dict(), signals, tmrac::recorded_rows(r.size(), opt)};
  tmrac::OutputFeedbackRecord rec{
      o.mat("x", plant.order()),      o.mat("omega", 2 * n), o.mat("theta", 2 * n), o.vec("y"),
      o.vec("yr"),        o.vec("e"),            o.vec("yr_lower"),     o.vec("yr_upper"),
      o.vec("u"),         o.vec("ua"),           o.vec("uc"),           o.vec("theta_c")};
  {
    py::gil_scoped_release release;
    held.visit([&](auto& ctrl) {
      run_on(ctrl, plant, r, lower, upper, d, rec, allow_nonminimum_phase, opt, m);
    });
  }
  return o.arrays;
}

py::tuple get_state(const tmrac::ControllerState& s) {
  return py::make_tuple(s.xr, s.theta_i, s.theta_c, s.x1, s.x2, s.u, s.band.lower, s.band.upper);
}

tmrac::ControllerState make_state(const VectorXd& xr, const VectorXd& theta_i, double theta_c,
                                  const VectorXd& x1, const VectorXd& x2, double u, double lower,
                                  double upper) {
  tmrac::ControllerState s;
  s.xr = xr;
  s.theta_i = theta_i;
  s.theta_c = theta_c;
  s.x1 = x1;
  s.x2 = x2;
  s.u = u;
  s.band = {lower, upper};
  return s;
}

//! What both controllers bind alike: reset, band, configuration, the last
//! step's shared signals, the carried state and its save/restore.
template <class Class>
void bind_common(Class& cls) {
  using H = typename Class::type;
  auto vec = [](const auto& v) { return VectorXd(v); };
  // A bound call that does nothing: the binding floor the benchmarks compare step() with.
  cls.def("_noop", [](const H&) {});
  cls.def("reset", [](H& h) { h.visit([](auto& c) { c.reset(); }); },
          "Back to the initial state given at construction.")
      .def("_set_band",
           [](H& h, double lower, double upper) {
             return h.visit([&](auto& c) { return c.set_band(lower, upper); });
           },
           py::arg("lower"), py::arg("upper"))
      .def_property_readonly("order", get<H>([](const auto& c) { return c.order(); }))
      .def_property_readonly("dt", get<H>([](const auto& c) { return c.dt(); }))
      .def_property_readonly("tube_enabled", get<H>([](const auto& c) { return c.tube_enabled(); }))
      .def_property_readonly("_band", get<H>([](const auto& c) {
                               return std::make_pair(c.band().lower, c.band().upper);
                             }))
      .def_property_readonly("sign", get<H>([](const auto& c) { return c.sign(); }))
      .def_property_readonly("eps", get<H>([](const auto& c) { return c.eps(); }))
      .def_property_readonly("A_r", get<H>([](const auto& c) { return c.reference().A; }))
      .def_property_readonly("b_r", get<H>([](const auto& c) { return c.reference().b; }))
      .def_property_readonly("Phi_r", get<H>([](const auto& c) {
                               return MatrixXd(c.reference_discrete().Phi());
                             }))
      .def_property_readonly("Gamma_r", get<H>([vec](const auto& c) {
                               return vec(c.reference_discrete().Gamma());
                             }))
      .def_property_readonly("status", get<H>([](const auto& c) { return c.status(); }))
      .def_property_readonly("parametrization",
                             get<H>([](const auto& c) { return c.parametrization(); }))
      .def_property_readonly("u_max", get<H>([](const auto& c) { return c.u_max(); }))
      .def_property_readonly("u_command", get<H>([](const auto& c) { return c.u_command(); }))
      .def_property_readonly("hedge", get<H>([](const auto& c) { return c.hedge(); }))
      .def_property_readonly("omega", get<H>([vec](const auto& c) { return vec(c.omega()); }))
      .def_property_readonly("eta", get<H>([vec](const auto& c) { return vec(c.eta()); }))
      .def_property_readonly("theta", get<H>([vec](const auto& c) { return vec(c.theta()); }))
      .def_property_readonly("theta_c", get<H>([](const auto& c) { return c.theta_c(); }))
      .def_property_readonly("v", get<H>([](const auto& c) { return c.v(); }))
      .def_property_readonly("ua", get<H>([](const auto& c) { return c.ua(); }))
      .def_property_readonly("uc", get<H>([](const auto& c) { return c.uc(); }))
      .def_property_readonly("u", get<H>([](const auto& c) { return c.u(); }))
      .def_property_readonly("xr_state", get<H>([vec](const auto& c) { return vec(c.xr_state()); }))
      .def_property_readonly("theta_i_state",
                             get<H>([vec](const auto& c) { return vec(c.theta_i_state()); }))
      .def_property_readonly("theta_c_state",
                             get<H>([](const auto& c) { return c.theta_c_state(); }));
  cls.def("_get_state", get<H>([](const auto& c) { return get_state(c.state()); }))
      .def(
          "_set_state",
          [](H& h, const VectorXd& xr, const VectorXd& theta_i, double theta_c, const VectorXd& x1,
             const VectorXd& x2, double u, double lower, double upper) {
            const auto s = make_state(xr, theta_i, theta_c, x1, x2, u, lower, upper);
            h.visit([&](auto& c) { c.set_state(s); });
          },
          py::arg("xr"), py::arg("theta_i"), py::arg("theta_c"), py::arg("x1"), py::arg("x2"),
          py::arg("u"), py::arg("lower"), py::arg("upper"));
}

//! Robust terms, parametrization and actuator limit from a dict the Python layer checked.
void fill_options(tmrac::AdaptationParameters& p, const py::dict& o) {
  for (auto item : o) {
    const auto key = item.first.cast<std::string>();
    const auto value = item.second;
    if (key == "parametrization") p.parametrization = value.cast<int>();
    else if (key == "sigma") p.robust.sigma = value.cast<double>();
    else if (key == "sigma0") p.robust.sigma0 = value.cast<double>();
    else if (key == "M0") p.robust.M0 = value.cast<double>();
    else if (key == "nu") p.robust.nu = value.cast<double>();
    else if (key == "dead_zone") p.robust.dead_zone = value.cast<double>();
    else if (key == "theta_max") p.robust.ball_radius = value.cast<double>();
    else if (key == "box_lower") p.robust.box_lower = value.cast<VectorXd>();
    else if (key == "box_upper") p.robust.box_upper = value.cast<VectorXd>();
    else if (key == "u_max") p.u_max = value.cast<double>();
    else if (key == "hedge") p.hedge = value.cast<bool>();
    else throw tmrac::InvalidParameter(key, "unknown option");
  }
}

template <class Params>
void fill_adaptation(Params& p, double dt, const std::optional<std::pair<double, double>>& tube,
                     const MatrixXd& gamma_i, const MatrixXd& gamma_p, double gamma_c,
                     double eps, int sign, const VectorXd& theta0, double theta_c0) {
  p.dt = dt;
  p.tube = tube.has_value();
  if (tube) p.band = {tube->first, tube->second};
  p.gamma_i = gamma_i;
  p.gamma_p = gamma_p;
  p.gamma_c = gamma_c;
  p.eps = eps;
  p.sign = sign;
  p.theta0 = theta0;
  p.theta_c0 = theta_c0;
}

}  // namespace

PYBIND11_MODULE(_core, m) {
  m.doc() = "tmrac C++ core (private; use the tmrac package)";

  auto invalid = py::register_exception<tmrac::InvalidParameter>(m, "InvalidParameterError",
                                                                  PyExc_ValueError);
  (void)invalid;
  py::register_exception<tmrac::SimulationError>(m, "SimulationError", PyExc_RuntimeError);

  m.def("solve_lyapunov", &tmrac::solve_lyapunov, py::arg("A"), py::arg("Q"),
        "P solving A^T P + P A + Q = 0.");
  m.def(
      "zoh",
      [](const MatrixXd& A, const VectorXd& b, double dt) {
        tmrac::check::square(A, "A");
        tmrac::check::shape(b, A.rows(), 1, "b");
        tmrac::check::positive(dt, "dt");
        MatrixXd Phi;
        VectorXd Gamma;
        tmrac::zoh(A, b, dt, Phi, Gamma);
        return py::make_tuple(Phi, Gamma);
      },
      py::arg("A"), py::arg("b"), py::arg("dt"), "(Phi, Gamma) of the exact ZOH discretisation.");
  m.def(
      "check_reference_model",
      [](const MatrixXd& A, const VectorXd& b, const VectorXd& c) { tmrac::ReferenceModel(A, b, c); },
      py::arg("A"), py::arg("b"), py::arg("c"));
  m.def(
      "realize",
      [](const VectorXd& num, const VectorXd& den) {
        const auto ss = tmrac::realize(num, den, "num/den");
        return py::make_tuple(ss.A, ss.b, ss.c);
      },
      py::arg("num"), py::arg("den"),
      "(A, b, c) of the controllable canonical realisation of num/den (highest power first).");
  m.def(
      "transfer_function",
      [](const MatrixXd& A, const VectorXd& b, const VectorXd& c) {
        tmrac::check::square(A, "A");
        tmrac::check::shape(b, A.rows(), 1, "b");
        tmrac::check::shape(c, A.rows(), 1, "c");
        VectorXd num, den;
        tmrac::transfer_function(A, b, c, num, den);
        return py::make_tuple(num, den);
      },
      py::arg("A"), py::arg("b"), py::arg("c"), "(num, den) of c^T (sI - A)^-1 b, den monic.");
  m.def(
      "strictly_positive_real",
      [](const VectorXd& num, const VectorXd& den) {
        std::string why;
        const bool ok = tmrac::strictly_positive_real(num, den, &why);
        return py::make_tuple(ok, why);
      },
      py::arg("num"), py::arg("den"), "(is SPR, reason if not) for num/den.");
  m.def(
      "check_output_plant",
      [](const MatrixXd& A, const VectorXd& b, const VectorXd& c, const HOF& ctrl,
         bool allow_nonminimum_phase) {
        ctrl.visit([&](const auto& o) {
          tmrac::check_output_plant({A, b, c}, o.reference(), o.sign(), allow_nonminimum_phase);
        });
      },
      py::arg("A"), py::arg("b"), py::arg("c"), py::arg("ctrl"),
      py::arg("allow_nonminimum_phase") = false);

  py::class_<Progress>(m, "Progress", "Steps done by a running simulate (read from another thread).")
      .def(py::init<>())
      .def_property_readonly("steps", [](const Progress& p) { return p.steps.load(); });

  py::enum_<tmrac::StepStatus>(m, "StepStatus")
      .value("ok", tmrac::StepStatus::ok)
      .value("invalid_input", tmrac::StepStatus::invalid_input)
      .value("invalid_output", tmrac::StepStatus::invalid_output);

  py::class_<HSF> sf(m, "StateFeedbackTMRAC");
  bind_common(sf);
  sf
      .def(py::init([](const MatrixXd& A_r, const VectorXd& b_r, double dt,
                       std::optional<std::pair<double, double>> tube, const MatrixXd& Q,
                       const MatrixXd& gamma_i, const MatrixXd& gamma_p, double gamma_c,
                       double eps, int sign, const VectorXd& theta0, double theta_c0,
                       const VectorXd& xr0, const py::dict& options) {
             tmrac::StateFeedbackParameters p;
             fill_adaptation(p, dt, tube, gamma_i, gamma_p, gamma_c, eps, sign, theta0, theta_c0);
             fill_options(p, options);
             p.Q = Q;
             p.xr0 = xr0;
             return HSF(SF(tmrac::ReferenceModel(A_r, b_r), p));
           }),
           py::arg("A_r"), py::arg("b_r"), py::arg("dt"), py::arg("tube"), py::arg("Q"),
           py::arg("gamma_i"), py::arg("gamma_p"), py::arg("gamma_c"), py::arg("eps"),
           py::arg("sign"), py::arg("theta0"), py::arg("theta_c0"), py::arg("xr0"),
           py::arg("options") = py::dict())
      .def(
          "step",
          // x is taken as a handle: a native float64 vector is read in place
          // (pybind11's array and Eigen casters cost more than the step);
          // anything else goes through numpy's conversion.
          [](HSF& h, py::handle x, double r) {
            if (x.is_none()) {
              throw tmrac::InvalidParameter(
                  "x", "expected " + std::to_string(h.order()) + " floats, got None");
            }
            return h.visit([&](auto& c) {
              using State = typename std::decay_t<decltype(c)>::State;
              const Eigen::Index n = c.order();
              if (const double* data = float64_vector(x, n)) {
                return c.step(Eigen::Map<const State>(data, n), r);
              }
              const auto a = py::array_t<double, py::array::c_style | py::array::forcecast>::ensure(x);
              if (!a) {
                throw tmrac::InvalidParameter(
                    "x", "expected " + std::to_string(n) + " floats, got " +
                             py::str(py::type::handle_of(x).attr("__name__")).cast<std::string>());
              }
              if (a.ndim() != 1 || a.shape(0) != n) bad_shape(a, n);
              return c.step(Eigen::Map<const State>(a.data(), n), r);
            });
          },
          py::arg("x"), py::arg("r"),
          "u for the measured state x and reference r; advances the controller (SPEC §5).")
      .def_property_readonly("P", get<HSF>([](const auto& c) { return c.P(); }))
      .def_property_readonly("e", get<HSF>([](const auto& c) { return VectorXd(c.e()); }))
      .def_property_readonly("xr", get<HSF>([](const auto& c) { return VectorXd(c.xr()); }))
      .def_property_readonly("S", get<HSF>([](const auto& c) { return c.S(); }));

  py::class_<HOF> of(m, "OutputFeedbackTMRAC");
  bind_common(of);
  of
      .def(py::init([](const MatrixXd& A_r, const VectorXd& b_r, const VectorXd& c_r,
                       Eigen::Index order, const VectorXd& lam, double dt,
                       std::optional<std::pair<double, double>> tube, const MatrixXd& gamma_i,
                       const MatrixXd& gamma_p, double gamma_c, double eps, int sign,
                       const VectorXd& theta0, double theta_c0, const VectorXd& xr0,
                       const py::dict& options) {
             tmrac::OutputFeedbackParameters p;
             fill_adaptation(p, dt, tube, gamma_i, gamma_p, gamma_c, eps, sign, theta0, theta_c0);
             fill_options(p, options);
             p.lambda = lam;
             p.xr0 = xr0;
             return HOF(OF(tmrac::ReferenceModel(A_r, b_r, c_r), order, p));
           }),
           py::arg("A_r"), py::arg("b_r"), py::arg("c_r"), py::arg("order"), py::arg("lam"),
           py::arg("dt"), py::arg("tube"), py::arg("gamma_i"), py::arg("gamma_p"),
           py::arg("gamma_c"), py::arg("eps"), py::arg("sign"), py::arg("theta0"),
           py::arg("theta_c0"), py::arg("xr0"), py::arg("options") = py::dict())
      .def("step",
           [](HOF& h, double y, double r) { return h.visit([&](auto& c) { return c.step(y, r); }); },
           py::arg("y"), py::arg("r"),
           "u for the measured output y and reference r; advances the controller (SPEC §5).")
      .def_property_readonly("lam", get<HOF>([](const auto& c) { return c.lambda(); }))
      .def_property_readonly("c_r", get<HOF>([](const auto& c) { return c.reference().c; }))
      .def_property_readonly("Phi_f", get<HOF>([](const auto& c) {
                               return MatrixXd(c.filter_discrete().Phi());
                             }))
      .def_property_readonly("Gamma_f", get<HOF>([](const auto& c) {
                               return VectorXd(c.filter_discrete().Gamma());
                             }))
      .def_property_readonly("e", get<HOF>([](const auto& c) { return c.e(); }))
      .def_property_readonly("yr", get<HOF>([](const auto& c) { return c.yr(); }))
      .def_property_readonly("x1_state", get<HOF>([](const auto& c) { return VectorXd(c.x1_state()); }))
      .def_property_readonly("x2_state", get<HOF>([](const auto& c) { return VectorXd(c.x2_state()); }));

  m.def("simulate_output_feedback", &simulate_output_feedback, py::arg("ctrl"), py::arg("A"),
        py::arg("b"), py::arg("c"), py::arg("x0"), py::arg("r"), py::arg("lower"),
        py::arg("upper"), py::arg("d"), py::arg("allow_nonminimum_phase"),
        py::arg("record_every"), py::arg("max_abs"), py::arg("signals"), py::arg("A_m"),
        py::arg("b_m"), py::arg("c_m"), py::arg("progress") = nullptr);

  m.def("simulate_many_state_feedback", &simulate_many<HSF>, py::arg("ctrls"), py::arg("A"),
        py::arg("b"), py::arg("c"), py::arg("x0"), py::arg("r"), py::arg("lower"),
        py::arg("upper"), py::arg("d"), py::arg("signals"), py::arg("n_threads"),
        py::arg("allow_nonminimum_phase"), py::arg("max_abs"));
  m.def("simulate_many_output_feedback", &simulate_many<HOF>, py::arg("ctrls"), py::arg("A"),
        py::arg("b"), py::arg("c"), py::arg("x0"), py::arg("r"), py::arg("lower"),
        py::arg("upper"), py::arg("d"), py::arg("signals"), py::arg("n_threads"),
        py::arg("allow_nonminimum_phase"), py::arg("max_abs"));

  m.def("simulate_state_feedback", &simulate_state_feedback, py::arg("ctrl"), py::arg("A"),
        py::arg("b"), py::arg("x0"), py::arg("r"), py::arg("lower"), py::arg("upper"),
        py::arg("d"), py::arg("record_every"), py::arg("max_abs"), py::arg("signals"),
        py::arg("progress") = nullptr);
  m.def(
      "_empty",
      [](const std::vector<py::ssize_t>& shape) { return pooled(shape); }, py::arg("shape"),
      "An uninitialised float64 array from the pool of result memory.");
  m.def("reference_edges", &reference_edges, py::arg("ctrl"), py::arg("r"), py::arg("lower"),
        py::arg("upper"), py::arg("record_every"),
        "(xr_lower, xr_upper) of a state-feedback run, as simulate_state_feedback records them.");
}
