// The private module tmrac._core: the controllers held at fixed orders (dynamic above), bound thinly.
// Python converts arguments and checks their shapes (tmrac/_params.py); C++ judges their values.
#include <pybind11/eigen.h>
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <algorithm>
#include <array>
#include <atomic>
#include <cstdint>
#include <limits>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <type_traits>
#include <utility>
#include <variant>
#include <vector>

#include "tmrac/tmrac.hpp"

namespace py = pybind11;
using Eigen::MatrixXd;
using Eigen::VectorXd;
using CRefV = Eigen::Ref<const VectorXd>;
using CRefRM = Eigen::Ref<const tmrac::RowMatrix>;
constexpr int kDyn = Eigen::Dynamic;

namespace {

template <int N>
using SFN = tmrac::StateFeedbackTMRAC<N>;
template <int N>
using OFN = tmrac::OutputFeedbackTMRAC<N, kDyn>;

//! A controller held at its fixed order when it is one of Orders, else at
//! Eigen::Dynamic, so every call from Python (step, simulate) runs fixed-size code.
template <template <int> class C, int... Orders>
struct Held {
  std::variant<C<kDyn>, C<Orders>...> v;

  explicit Held(C<kDyn>&& dyn) : v(std::move(dyn)) {
    const Eigen::Index n = std::get<0>(v).order();
    ((n == Orders ? (void)(v = C<Orders>(std::get<0>(v))) : (void)0), ...);
  }
  template <class F>
  decltype(auto) visit(F&& f) { return std::visit(std::forward<F>(f), v); }
  template <class F>
  decltype(auto) visit(F&& f) const { return std::visit(std::forward<F>(f), v); }
  Eigen::Index order() const { return visit([](const auto& c) { return c.order(); }); }
  double dt() const { return visit([](const auto& c) { return c.dt(); }); }
};
// Orders 1..4 cover the benchmark's problems; above them the step's cost is the
// arithmetic, which fixed sizes do not shorten much (bench/README), and each order
// bound costs wheel build time.
using HSF = Held<SFN, 1, 2, 3, 4>;
using HOF = Held<OFN, 1, 2, 3, 4>;
template <class H>
constexpr bool kSF = std::is_same_v<H, HSF>;

//! A getter for a property: f(controller) on whichever order is held.
template <class H, class F>
auto get(F f) {
  return [f](const H& h) { return h.visit([&](const auto& c) { return f(c); }); };
}

// ---- result arrays ----------------------------------------------------------------------------

//! Keeps the memory of dropped result arrays for the next ones: a fresh array's pages
//! fault in on first touch (the kernel zeroing each), which costs more than recording
//! into it. Holds at most kMaxBytes; larger blocks go straight back to the allocator.
class ArrayPool {
 public:
  static constexpr std::size_t kMaxBytes = std::size_t{256} << 20;
  static ArrayPool& instance() {
    static ArrayPool* pool = new ArrayPool;  // never destroyed: capsules may outlive the module
    return *pool;
  }
  double* take(std::size_t count) {
    std::lock_guard<std::mutex> lock(mutex_);
    for (auto it = free_.begin(); it != free_.end(); ++it) {
      if (it->second == count) {
        double* p = it->first;
        cached_ -= count;
        free_.erase(it);
        return p;
      }
    }
    return new double[count];  // every entry is written before the array is returned
  }
  void give(double* data, std::size_t count) {
    std::vector<double*> drop;
    {
      std::lock_guard<std::mutex> lock(mutex_);
      free_.emplace_back(data, count);
      cached_ += count;
      while (cached_ * sizeof(double) > kMaxBytes) {  // oldest first
        drop.push_back(free_.front().first);
        cached_ -= free_.front().second;
        free_.erase(free_.begin());
      }
    }
    for (double* p : drop) delete[] p;
  }

 private:
  std::mutex mutex_;
  std::vector<std::pair<double*, std::size_t>> free_;
  std::size_t cached_ = 0;  // doubles
};

//! An uninitialised C-contiguous float64 array of `shape` from the pool; its
//! memory returns to the pool when the last view of it is dropped.
py::array_t<double> pooled(std::vector<py::ssize_t> shape) {
  std::size_t count = 1;
  for (auto d : shape) count *= static_cast<std::size_t>(d);
  auto* owned = new std::pair<double*, std::size_t>(nullptr, std::max<std::size_t>(count, 1));
  owned->first = ArrayPool::instance().take(owned->second);
  py::capsule owner(owned, [](void* p) {
    auto* o = static_cast<std::pair<double*, std::size_t>*>(p);
    ArrayPool::instance().give(o->first, o->second);
    delete o;
  });
  return py::array_t<double>(std::move(shape), owned->first, owner);
}

//! Marks a result array read-only once C++ has filled it: a result is the record of its run.
py::array read_only(py::array a) {
  a.attr("setflags")(false);  // numpy's public call (pybind11 has none)
  return a;
}

//! The data of x if it is already a native, aligned, contiguous float64 vector
//! of length n (no conversion, no allocation), else nullptr.
const double* float64_vector(py::handle x, Eigen::Index n) {
  using Native = py::array_t<double, py::array::c_style>;  // dtype equal to native float64
  if (!Native::check_(x)) return nullptr;
  const auto a = py::reinterpret_borrow<py::array>(x);
  const auto* data = static_cast<const double*>(a.data());
  const bool aligned = reinterpret_cast<std::uintptr_t>(data) % alignof(double) == 0;
  return a.ndim() == 1 && a.shape(0) == n && aligned ? data : nullptr;
}

// ---- the signal table -------------------------------------------------------------------------

//! Width of a recorded signal: one column, n, n + 1, 2n or the plant's order.
enum Width { kOne, kN, kN1, k2N, kPlant };
struct Signal {
  const char* name;
  Width width;
};
//! The signals each record holds, in the order of its fields: the one table from which
//! the records are built and that Python reads (STATE_FEEDBACK_SIGNALS, ...).
template <class Rec>
struct Signals;
template <>
struct Signals<tmrac::StateFeedbackRecord> {
  static constexpr std::array<Signal, 12> table{{{"x", kN}, {"xr", kN}, {"e", kN},
      {"xr_lower", kN}, {"xr_upper", kN}, {"omega", kN1}, {"theta", kN1}, {"u", kOne},
      {"ua", kOne}, {"uc", kOne}, {"S", kOne}, {"theta_c", kOne}}};
};
template <>
struct Signals<tmrac::OutputFeedbackRecord> {
  static constexpr std::array<Signal, 12> table{{{"x", kPlant}, {"omega", k2N}, {"theta", k2N},
      {"y", kOne}, {"yr", kOne}, {"e", kOne}, {"yr_lower", kOne}, {"yr_upper", kOne},
      {"u", kOne}, {"ua", kOne}, {"uc", kOne}, {"theta_c", kOne}}};
};
template <class H>
using RecordOf = std::conditional_t<kSF<H>, tmrac::StateFeedbackRecord, tmrac::OutputFeedbackRecord>;

Eigen::Index width(Width w, Eigen::Index n, Eigen::Index n_plant) {
  return w == kOne ? 1 : w == kN ? n : w == kN1 ? n + 1 : w == k2N ? 2 * n : n_plant;
}

template <class Rec>
py::tuple signal_names() {
  py::tuple out(Signals<Rec>::table.size());
  for (std::size_t k = 0; k < out.size(); ++k) out[k] = Signals<Rec>::table[k].name;
  return out;
}

template <class Rec>
std::size_t signal_index(const std::string& name) {
  const auto& t = Signals<Rec>::table;
  const auto it = std::find_if(t.begin(), t.end(), [&](const Signal& s) { return name == s.name; });
  if (it == t.end()) throw tmrac::InvalidParameter("signals", "unknown signal '" + name + "'");
  return static_cast<std::size_t>(it - t.begin());
}

//! A record whose field k maps ptr[k] (rows x its width), or is empty (not recorded) for nullptr.
template <class Rec, std::size_t... K>
Rec make_record(const std::array<double*, 12>& ptr, Eigen::Index rows, Eigen::Index n,
                Eigen::Index n_plant, std::index_sequence<K...>) {
  constexpr auto& t = Signals<Rec>::table;
  auto field = [&](auto k) {
    double* p = ptr[k];
    const Eigen::Index r = p ? rows : 0;
    if constexpr (t[k].width == kOne) {
      return Eigen::Map<VectorXd>(p, r);
    } else {
      return Eigen::Map<tmrac::RowMatrix>(p, r, width(t[k].width, n, n_plant));
    }
  };
  return Rec{field(std::integral_constant<std::size_t, K>{})...};
}
template <class Rec>
Rec make_record(const std::array<double*, 12>& ptr, Eigen::Index rows, Eigen::Index n,
                Eigen::Index n_plant) {
  return make_record<Rec>(ptr, rows, n, n_plant, std::make_index_sequence<12>{});
}

// ---- simulation -------------------------------------------------------------------------------

template <class>
struct order_of;
template <int N>
struct order_of<SFN<N>> : std::integral_constant<int, N> {};
template <int N>
struct order_of<OFN<N>> : std::integral_constant<int, N> {};

//! Runs simulate() on a controller, with the plant at the same fixed order
//! when it has one (a plant with unmodelled dynamics stays dynamic).
template <class Ctrl, class... Args>
void run_on(Ctrl& ctrl, tmrac::LinearPlant<kDyn>& plant, Args&&... args) {
  constexpr int N = order_of<Ctrl>::value;
  if constexpr (N != kDyn) {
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

//! What a run needs besides the controller and its signals.
struct Run {
  const MatrixXd& A;
  const VectorXd &b, &c, &x0;
  bool allow_nonminimum_phase;
  tmrac::SimulationOptions opt;
  const tmrac::StateSpace* modelled;
};

tmrac::SimulationOptions options(Eigen::Index record_every, double max_abs, Progress* progress) {
  tmrac::SimulationOptions o;
  if (progress) o.progress = &progress->steps;
  o.record_every = record_every;
  o.max_abs = max_abs;
  tmrac::detail::check_options(o);
  return o;
}

template <class H>
void run_held(H& held, const Run& p, const CRefV& r, const CRefV& lo, const CRefV& hi,
              const CRefV& d, RecordOf<H>& rec) {
  held.visit([&](auto& ctrl) {
    if constexpr (kSF<H>) {
      tmrac::LinearPlant<kDyn> plant(p.A, p.b, ctrl.dt(), p.x0);
      run_on(ctrl, plant, r, lo, hi, d, rec, p.opt);
    } else {
      tmrac::LinearPlant<kDyn> plant(p.A, p.b, ctrl.dt(), p.x0, p.c);
      run_on(ctrl, plant, r, lo, hi, d, rec, p.allow_nonminimum_phase, p.opt, p.modelled);
    }
  });
}

//! One run; returns the signals named (read-only pooled arrays).
template <class H>
py::dict simulate_one(H& held, Run p, const CRefV& r, const CRefV& lo, const CRefV& hi,
                      const CRefV& d, const std::vector<std::string>& signals) {
  using Rec = RecordOf<H>;
  const Eigen::Index rows = tmrac::recorded_rows(r.size(), p.opt), n = held.order();
  std::array<double*, 12> ptr{};
  py::dict out;
  for (const auto& name : signals) {
    const std::size_t k = signal_index<Rec>(name);
    if (ptr[k]) continue;
    const Width w = Signals<Rec>::table[k].width;
    auto a = w == kOne ? pooled({rows}) : pooled({rows, width(w, n, p.A.rows())});
    ptr[k] = a.mutable_data();
    out[Signals<Rec>::table[k].name] = read_only(std::move(a));
  }
  auto rec = make_record<Rec>(ptr, rows, n, p.A.rows());
  py::gil_scoped_release release;
  run_held(held, p, r, lo, hi, d, rec);
  return out;
}

//! Many runs across threads; adds the per-case metrics to the signals named.
template <class H>
py::dict simulate_many(const std::vector<H*>& ctrls, const std::vector<MatrixXd>& A,
                       const std::vector<VectorXd>& b, const std::vector<VectorXd>& c,
                       const std::vector<VectorXd>& x0, const CRefRM& r, const CRefRM& lower,
                       const CRefRM& upper, const CRefRM& d,
                       const std::vector<std::string>& signals, unsigned n_threads,
                       bool allow_nonminimum_phase, double max_abs) {
  using Rec = RecordOf<H>;
  constexpr auto& table = Signals<Rec>::table;
  const std::size_t cases = ctrls.size();
  if (A.size() != cases || b.size() != cases || x0.size() != cases || (!kSF<H> && c.size() != cases)) {
    throw tmrac::InvalidParameter("plants", "need one plant per controller");
  }
  // A signal is one row shared by all cases, or one row per case.
  for (auto [m, name] : {std::pair{&r, "r"}, {&lower, "tube lower"}, {&upper, "tube upper"}, {&d, "d"}}) {
    if (m->rows() > 1 && static_cast<std::size_t>(m->rows()) != cases) {
      throw tmrac::InvalidParameter(name, "needs 1 or " + std::to_string(cases) + " rows");
    }
  }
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
  const py::ssize_t steps = r.cols(), n = cases ? ctrls[0]->order() : 0, nc = cases;
  const auto opt = options(1, max_abs, nullptr);
  // u and e feed the metrics, so they are recorded (into scratch) even when not kept.
  const std::size_t k_u = signal_index<Rec>("u"), k_e = signal_index<Rec>("e");
  std::array<double*, 12> base{};
  py::dict out;
  for (const auto& name : signals) {
    const std::size_t k = signal_index<Rec>(name);
    if (base[k]) continue;
    auto a = table[k].width == kOne ? pooled({nc, steps}) : pooled({nc, steps, width(table[k].width, n, n)});
    base[k] = a.mutable_data();
    out[table[k].name] = a;
  }
  std::array<py::array_t<double>, 4> metrics{pooled({nc}), pooled({nc}), pooled({nc}), pooled({nc})};
  std::array<double*, 4> m_out{};
  for (std::size_t j = 0; j < 4; ++j) m_out[j] = metrics[j].mutable_data();
  {
    py::gil_scoped_release release;
    tmrac::parallel_for(cases, n_threads, [&](std::size_t i) {
      std::vector<std::unique_ptr<double[]>> scratch;
      std::array<double*, 12> ptr{};
      for (std::size_t k = 0; k < table.size(); ++k) {
        const Eigen::Index w = width(table[k].width, n, n);
        if (base[k]) {
          ptr[k] = base[k] + static_cast<Eigen::Index>(i) * steps * w;
        } else if (k == k_u || k == k_e) {
          scratch.emplace_back(new double[static_cast<std::size_t>(steps * w)]);  // no zero-fill
          ptr[k] = scratch.back().get();
        }
      }
      auto rec = make_record<Rec>(ptr, steps, n, n);
      auto row = [&](const CRefRM& m) {
        return m.rows() == 0 ? VectorXd() : VectorXd(m.row(m.rows() == 1 ? 0 : i).transpose());
      };
      static const VectorXd none;
      const Run p{A[i], b[i], kSF<H> ? none : c[i], x0[i], allow_nonminimum_phase, opt, nullptr};
      run_held(*ctrls[i], p, row(r), row(lower), row(upper), row(d), rec);
      const auto m = tmrac::run_metrics(rec.u, rec.e, ctrls[i]->dt());
      m_out[0][i] = m.effort, m_out[1][i] = m.peak_abs_u, m_out[2][i] = m.final_abs_e, m_out[3][i] = m.rms_e;
    });
  }
  const char* names[] = {"effort", "peak_abs_u", "final_abs_e", "rms_e"};
  for (std::size_t j = 0; j < 4; ++j) out[names[j]] = metrics[j];
  return out;
}

//! tmrac::tube_edges into two pooled arrays.
py::tuple reference_edges(const HSF& held, const CRefV& r, const CRefV& lower,
                          const CRefV& upper, Eigen::Index record_every) {
  const auto opt = options(record_every, std::numeric_limits<double>::infinity(), nullptr);
  const py::ssize_t rows = tmrac::recorded_rows(r.size(), opt), n = held.order();
  auto lo_out = pooled({rows, n}), hi_out = pooled({rows, n});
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

// ---- the classes ------------------------------------------------------------------------------

//! What both controllers bind alike: reset, band, configuration, the last
//! step's shared signals, the carried state and its save/restore.
template <class Class>
void bind_common(Class& cls) {
  using H = typename Class::type;
  auto vec = [](const auto& v) { return VectorXd(v); };
  // A bound call that does nothing: the binding floor the benchmarks compare step() with.
  cls.def("_noop", [](const H&) {})
      .def("reset", [](H& h) { h.visit([](auto& c) { c.reset(); }); },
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
      .def_property_readonly("Phi_r", get<H>([](const auto& c) { return MatrixXd(c.reference_discrete().Phi()); }))
      .def_property_readonly("Gamma_r", get<H>([vec](const auto& c) { return vec(c.reference_discrete().Gamma()); }))
      .def_property_readonly("status", get<H>([](const auto& c) { return c.status(); }))
      .def_property_readonly("parametrization", get<H>([](const auto& c) { return c.parametrization(); }))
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
      .def_property_readonly("theta_i_state", get<H>([vec](const auto& c) { return vec(c.theta_i_state()); }))
      .def_property_readonly("theta_c_state", get<H>([](const auto& c) { return c.theta_c_state(); }))
      .def("_get_state", get<H>([](const auto& c) {
             const tmrac::ControllerState s = c.state();
             return py::make_tuple(s.xr, s.theta_i, s.theta_c, s.x1, s.x2, s.u, s.band.lower, s.band.upper);
           }))
      .def(
          "_set_state",
          [](H& h, const VectorXd& xr, const VectorXd& theta_i, double theta_c, const VectorXd& x1,
             const VectorXd& x2, double u, double lower, double upper) {
            const tmrac::ControllerState s{xr, theta_i, theta_c, x1, x2, u, {lower, upper}};
            h.visit([&](auto& c) { c.set_state(s); });
          },
          py::arg("xr"), py::arg("theta_i"), py::arg("theta_c"), py::arg("x1"), py::arg("x2"),
          py::arg("u"), py::arg("lower"), py::arg("upper"));
}

//! A controller's parameter struct, settable field by field (tmrac/_params.py names the fields).
template <class P>
py::class_<P> bind_parameters(py::module_& m, const char* name) {
  using Tube = std::optional<std::pair<double, double>>;
  py::class_<P> cls(m, name, "The C++ parameter struct (filled by tmrac._params).");
  cls.def(py::init<>())
      .def_readwrite("dt", &P::dt)
      .def_property(
          "tube", [](const P& p) { return p.tube ? Tube({p.band.lower, p.band.upper}) : Tube(); },
          [](P& p, const Tube& t) { p.tube = t.has_value(), p.band = t ? tmrac::Band{t->first, t->second} : p.band; })
      .def_readwrite("gamma_i", &P::gamma_i)
      .def_readwrite("gamma_p", &P::gamma_p)
      .def_readwrite("gamma_c", &P::gamma_c)
      .def_readwrite("eps", &P::eps)
      .def_readwrite("sign", &P::sign)
      .def_readwrite("theta0", &P::theta0)
      .def_readwrite("theta_c0", &P::theta_c0)
      .def_readwrite("xr0", &P::xr0)
      .def_readwrite("parametrization", &P::parametrization)
      .def_readwrite("robust", &P::robust)
      .def_readwrite("u_max", &P::u_max)
      .def_readwrite("hedge", &P::hedge);
  return cls;
}

template <class H>
double step_state(H& h, py::handle x, double r) {
  if (x.is_none()) {
    throw tmrac::InvalidParameter("x", "expected " + std::to_string(h.order()) + " floats, got None");
  }
  return h.visit([&](auto& c) {
    using State = typename std::decay_t<decltype(c)>::State;
    const Eigen::Index n = c.order();
    // A native float64 vector is read in place (pybind11's array and Eigen casters cost
    // more than the step); anything else goes through numpy's conversion.
    if (const double* data = float64_vector(x, n)) return c.step(Eigen::Map<const State>(data, n), r);
    const auto a = py::array_t<double, py::array::c_style | py::array::forcecast>::ensure(x);
    if (!a) {
      PyErr_Clear();
      throw tmrac::InvalidParameter("x", "expected " + std::to_string(n) + " floats, got " +
                                             py::str(py::type::handle_of(x).attr("__name__")).cast<std::string>());
    }
    if (a.ndim() != 1 || a.shape(0) != n) {
      std::string shape = "(";
      for (py::ssize_t i = 0; i < a.ndim(); ++i) shape += (i ? ", " : "") + std::to_string(a.shape(i));
      throw tmrac::InvalidParameter("x", "expected shape (" + std::to_string(n) + ",), got " + shape +
                                             (a.ndim() == 1 ? ",)" : ")"));
    }
    return c.step(Eigen::Map<const State>(a.data(), n), r);
  });
}

}  // namespace

PYBIND11_MODULE(_core, m) {
  m.doc() = "tmrac C++ core (private; use the tmrac package)";

  // InvalidParameterError is tmrac._errors' class, raised with tmrac::InvalidParameter's fields.
  static py::handle invalid =
      py::object(py::module_::import("tmrac._errors").attr("InvalidParameterError")).release();
  m.attr("InvalidParameterError") = invalid;
  py::register_exception_translator([](std::exception_ptr p) {
    try {
      if (p) std::rethrow_exception(p);
    } catch (const tmrac::InvalidParameter& e) {
      PyErr_SetObject(invalid.ptr(), invalid(e.parameter(), e.reason()).ptr());
    }
  });
  py::register_exception<tmrac::SimulationError>(m, "SimulationError", PyExc_RuntimeError);
  m.attr("STATE_FEEDBACK_SIGNALS") = signal_names<tmrac::StateFeedbackRecord>();
  m.attr("OUTPUT_FEEDBACK_SIGNALS") = signal_names<tmrac::OutputFeedbackRecord>();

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
      [](const MatrixXd& A, const VectorXd& b, const VectorXd& c, const HOF& ctrl, bool allow_nmp) {
        ctrl.visit([&](const auto& o) {
          tmrac::check_output_plant({A, b, c}, o.reference(), o.sign(), allow_nmp);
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

  using R = tmrac::RobustModification;
  py::class_<R>(m, "RobustModification", "The C++ robust-modification settings.")
      .def(py::init<>())
      .def_readwrite("sigma", &R::sigma)
      .def_readwrite("sigma0", &R::sigma0)
      .def_readwrite("M0", &R::M0)
      .def_readwrite("nu", &R::nu)
      .def_readwrite("dead_zone", &R::dead_zone)
      .def_readwrite("ball_radius", &R::ball_radius)
      .def_readwrite("box_lower", &R::box_lower)
      .def_readwrite("box_upper", &R::box_upper);
  using SFP = tmrac::StateFeedbackParameters;
  using OFP = tmrac::OutputFeedbackParameters;
  bind_parameters<SFP>(m, "StateFeedbackParameters").def_readwrite("Q", &SFP::Q);
  bind_parameters<OFP>(m, "OutputFeedbackParameters").def_readwrite("lam", &OFP::lambda);

  py::class_<HSF> sf(m, "StateFeedbackTMRAC");
  bind_common(sf);
  sf.def(py::init([](const MatrixXd& A_r, const VectorXd& b_r, const SFP& p) {
           return HSF(SFN<kDyn>(tmrac::ReferenceModel(A_r, b_r), p));
         }),
         py::arg("A_r"), py::arg("b_r"), py::arg("params"))
      .def("step", &step_state<HSF>, py::arg("x"), py::arg("r"),
           "u for the measured state x and reference r; advances the controller (SPEC §5).")
      .def_property_readonly("P", get<HSF>([](const auto& c) { return c.P(); }))
      .def_property_readonly("e", get<HSF>([](const auto& c) { return VectorXd(c.e()); }))
      .def_property_readonly("xr", get<HSF>([](const auto& c) { return VectorXd(c.xr()); }))
      .def_property_readonly("S", get<HSF>([](const auto& c) { return c.S(); }));

  py::class_<HOF> of(m, "OutputFeedbackTMRAC");
  bind_common(of);
  of.def(py::init([](const MatrixXd& A_r, const VectorXd& b_r, const VectorXd& c_r,
                     Eigen::Index order, const OFP& p) {
           return HOF(OFN<kDyn>(tmrac::ReferenceModel(A_r, b_r, c_r), order, p));
         }),
         py::arg("A_r"), py::arg("b_r"), py::arg("c_r"), py::arg("order"), py::arg("params"))
      .def("step", [](HOF& h, double y, double r) { return h.visit([&](auto& c) { return c.step(y, r); }); },
           py::arg("y"), py::arg("r"),
           "u for the measured output y and reference r; advances the controller (SPEC §5).")
      .def_property_readonly("lam", get<HOF>([](const auto& c) { return c.lambda(); }))
      .def_property_readonly("c_r", get<HOF>([](const auto& c) { return c.reference().c; }))
      .def_property_readonly("Phi_f", get<HOF>([](const auto& c) { return MatrixXd(c.filter_discrete().Phi()); }))
      .def_property_readonly("Gamma_f", get<HOF>([](const auto& c) { return VectorXd(c.filter_discrete().Gamma()); }))
      .def_property_readonly("e", get<HOF>([](const auto& c) { return c.e(); }))
      .def_property_readonly("yr", get<HOF>([](const auto& c) { return c.yr(); }))
      .def_property_readonly("x1_state", get<HOF>([](const auto& c) { return VectorXd(c.x1_state()); }))
      .def_property_readonly("x2_state", get<HOF>([](const auto& c) { return VectorXd(c.x2_state()); }));

  m.def(
      "simulate_state_feedback",
      [](HSF& ctrl, const MatrixXd& A, const VectorXd& b, const VectorXd& x0, const CRefV& r,
         const CRefV& lower, const CRefV& upper, const CRefV& d, Eigen::Index record_every,
         double max_abs, const std::vector<std::string>& signals, Progress* progress) {
        static const VectorXd none;
        const Run p{A, b, none, x0, false, options(record_every, max_abs, progress), nullptr};
        return simulate_one(ctrl, p, r, lower, upper, d, signals);
      },
      py::arg("ctrl"), py::arg("A"), py::arg("b"), py::arg("x0"), py::arg("r"), py::arg("lower"),
      py::arg("upper"), py::arg("d"), py::arg("record_every"), py::arg("max_abs"),
      py::arg("signals"), py::arg("progress") = nullptr);
  m.def(
      "simulate_output_feedback",
      [](HOF& ctrl, const MatrixXd& A, const VectorXd& b, const VectorXd& c, const VectorXd& x0,
         const CRefV& r, const CRefV& lower, const CRefV& upper, const CRefV& d,
         bool allow_nonminimum_phase, Eigen::Index record_every, double max_abs,
         const std::vector<std::string>& signals, const MatrixXd& A_m, const VectorXd& b_m,
         const VectorXd& c_m, Progress* progress) {
        const tmrac::StateSpace modelled{A_m, b_m, c_m};
        const Run p{A, b, c, x0, allow_nonminimum_phase, options(record_every, max_abs, progress),
                    A_m.size() ? &modelled : nullptr};
        return simulate_one(ctrl, p, r, lower, upper, d, signals);
      },
      py::arg("ctrl"), py::arg("A"), py::arg("b"), py::arg("c"), py::arg("x0"), py::arg("r"),
      py::arg("lower"), py::arg("upper"), py::arg("d"), py::arg("allow_nonminimum_phase"),
      py::arg("record_every"), py::arg("max_abs"), py::arg("signals"), py::arg("A_m"),
      py::arg("b_m"), py::arg("c_m"), py::arg("progress") = nullptr);
  auto def_many = [&m](const char* name, auto fn) {
    m.def(name, fn, py::arg("ctrls"), py::arg("A"), py::arg("b"), py::arg("c"), py::arg("x0"),
          py::arg("r"), py::arg("lower"), py::arg("upper"), py::arg("d"), py::arg("signals"),
          py::arg("n_threads"), py::arg("allow_nonminimum_phase"), py::arg("max_abs"));
  };
  def_many("simulate_many_state_feedback", &simulate_many<HSF>);
  def_many("simulate_many_output_feedback", &simulate_many<HOF>);
  m.def("_empty", &pooled, py::arg("shape"), "An uninitialised float64 array from the pool of result memory.");
  m.def("reference_edges", &reference_edges, py::arg("ctrl"), py::arg("r"), py::arg("lower"),
        py::arg("upper"), py::arg("record_every"),
        "(xr_lower, xr_upper) of a state-feedback run, as simulate_state_feedback records them.");
}
