// The private module tmrac._core: the controllers held at fixed orders (dynamic above), bound
// thinly. Python converts arguments and checks their shapes (tmrac/_params.py); C++ judges their
// values.
#include <pybind11/eigen.h>
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <algorithm>
#include <array>
#include <atomic>
#include <chrono>
#include <cstdint>
#include <cstring>
#include <future>
#include <limits>
#include <memory>
#include <mutex>
#include <optional>
#include <stdexcept>
#include <string>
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

//! Whether a controller of Held's dynamic alternative fits the fixed one, Fixed (by
//! order; a MIMO controller also by its inputs, and only without basis functions: phi's
//! sums over x run in another order at a fixed n).
template <class C, class Fixed>
bool fits(const C& c, Eigen::Index order, const Fixed*) {
  return c.order() == order;
}
template <int N, int M, class B>
bool fits(const tmrac::MimoStateFeedbackTMRAC<kDyn, kDyn, B>& c, Eigen::Index,
          const tmrac::MimoStateFeedbackTMRAC<N, M, B>*) {
  return c.order() == N && c.inputs() == M && c.basis_size() == 0;
}

//! A controller held at its fixed order when it is one of Orders, else at
//! Eigen::Dynamic, so every call from Python (step, simulate) runs fixed-size code.
template <template <int> class C, int... Orders>
struct Held {
  std::variant<C<kDyn>, C<Orders>...> v;
  bool ready = false;
  std::atomic<bool> busy{false};  // a changing call (step, simulate, reset, ...) is running

  explicit Held(C<kDyn>&& dyn) : v(std::move(dyn)) {
    const C<kDyn>& d = std::get<0>(v);
    const bool fit[] = {false, fits(d, Orders, static_cast<const C<Orders>*>(nullptr))...};
    std::size_t i = 1;  // after a conversion v no longer holds d: the tests come first
    ((fit[i++] ? (void)(v = C<Orders>(std::get<0>(v))) : (void)0), ...);
    ready = true;
  }
  Held(Held&& o) noexcept : v(std::move(o.v)), ready(o.ready) {}
  // pybind11 allocates the object before __init__ and hands that memory to any method called
  // on an instance whose __init__ never ran (cls.__new__(cls)): zeroed, `ready` reads false.
  static void* operator new(std::size_t size) { return std::memset(::operator new(size), 0, size); }
  static void operator delete(void* p) { ::operator delete(p); }

  void check() const {
    if (!ready) never_initialised();
  }
  [[noreturn]] static void never_initialised() {  // out of the way of the step's path
    throw py::type_error("this controller was never initialised (__init__ not called)");
  }
  //! Changing calls hold `busy` while they run: a second one on the same controller (from
  //! another thread, while simulate runs without the GIL) is refused instead of interleaving.
  template <class F>
  decltype(auto) visit(F&& f) {
    check();
    if (busy.exchange(true, std::memory_order_acquire)) in_use();
    struct Release {
      std::atomic<bool>& b;
      ~Release() { b.store(false, std::memory_order_release); }
    } release{busy};
    return std::visit(std::forward<F>(f), v);
  }
  [[noreturn]] static void in_use() {
    throw std::runtime_error(
        "controller: in use by another thread (a step or simulate on it has not returned); "
        "use one controller per thread");
  }
  template <class F>
  decltype(auto) visit(F&& f) const {
    return check(), std::visit(std::forward<F>(f), v);
  }
  Eigen::Index order() const {
    return visit([](const auto& c) { return c.order(); });
  }
  double dt() const {
    return visit([](const auto& c) { return c.dt(); });
  }
};
// State feedback at 1..8: dynamic-size simulate is 3-7x slower at n = 5..8. Output feedback
// at 1..4: above that dynamic sizes cost it about 1.5x (its plants are rarely of order > 4),
// and each bound order costs wheel build time.
using HSF = Held<SFN, 1, 2, 3, 4, 5, 6, 7, 8>;
using HOF = Held<OFN, 1, 2, 3, 4>;
// MIMO at dynamic sizes, and MSF<4> = <4, 2> (Example 3's size, the common small case):
// its reference model, box QP (m x m) and u_a/Θ_c updates at fixed size, 2.6x faster in
// simulate (bench/README.md). The regressor (n + m) stays at Eigen::Dynamic (StandardBasis)
// in both, and the other sums have at most 4 terms (2 inputs, 4 states), which Eigen adds in
// the same order at either size: a run is the dynamic controller's bit for bit (checked in
// bench/mimo_sim_bench over the options). With basis functions (p > 0) it stays dynamic:
// see fits().
template <int N>
using MSF = tmrac::MimoStateFeedbackTMRAC<N, N == kDyn ? kDyn : 2, tmrac::StandardBasis>;
using HMS = Held<MSF, 4>;
template <class H>
constexpr bool kSF = std::is_same_v<H, HSF>;

// ---- result arrays ----------------------------------------------------------------------------

//! Keeps the memory of dropped result arrays for the next ones: a fresh array's pages fault
//! in on first touch (the kernel zeroing each), which costs more than recording into it.
//! Holds at most kMaxBytes (oldest dropped first); larger blocks go back to the allocator.
class ArrayPool {
 public:
  static constexpr std::size_t kMaxBytes = std::size_t{256} << 20;
  static ArrayPool& instance() {
    static ArrayPool* pool = new ArrayPool;  // never destroyed: capsules may outlive the module
    return *pool;
  }
  double* take(std::size_t count) {
    std::lock_guard<std::mutex> lock(mutex_);
    const auto it = std::find_if(free_.begin(), free_.end(),
                                 [&](auto& b) { return b.second == count; });
    if (it == free_.end()) return new double[count];  // every entry is written before use
    double* p = it->first;
    cached_ -= count, free_.erase(it);
    return p;
  }
  void give(double* data, std::size_t count) {
    std::vector<double*> drop{data};
    if (count * sizeof(double) <= kMaxBytes) {
      std::lock_guard<std::mutex> lock(mutex_);
      drop.clear(), free_.emplace_back(data, count), cached_ += count;
      for (; cached_ * sizeof(double) > kMaxBytes; free_.erase(free_.begin())) {
        drop.push_back(free_.front().first), cached_ -= free_.front().second;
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
  using Block = std::pair<double*, std::size_t>;
  auto* owned = new Block(nullptr, std::max<std::size_t>(count, 1));
  owned->first = ArrayPool::instance().take(owned->second);
  py::capsule owner(owned, [](void* p) {
    ArrayPool::instance().give(static_cast<Block*>(p)->first, static_cast<Block*>(p)->second);
    delete static_cast<Block*>(p);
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

//! Whether v is a Python float or int (not a bool): for m inputs, every input's value.
bool python_number(py::handle v) {
  return PyFloat_Check(v.ptr()) || (PyLong_Check(v.ptr()) && !PyBool_Check(v.ptr()));
}

//! A step's scalar input: a Python or numpy real number (not a bool, string, None or complex,
//! which pybind11 would reject with a list of overloads or take silently), else
//! InvalidParameter naming it.
double real(py::handle v, const char* name) {
  if (PyFloat_Check(v.ptr())) return PyFloat_AS_DOUBLE(v.ptr());
  const bool integer = PyLong_Check(v.ptr()) && !PyBool_Check(v.ptr());
  const bool numpy_real = !integer && py::hasattr(v, "dtype") && py::hasattr(v, "ndim") &&
                          v.attr("ndim").cast<int>() == 0 &&
                          std::string("fiu").find(v.attr("dtype").attr("kind").cast<char>()) !=
                              std::string::npos;
  if (!integer && !numpy_real) {
    const auto type = py::str(py::type::handle_of(v).attr("__name__")).cast<std::string>();
    throw tmrac::InvalidParameter(name, "expected a real number, got " + type);
  }
  return v.cast<double>();
}

//! x as a C-contiguous float64 array if it holds real numbers (not strings, bools, complex
//! numbers or objects, which numpy's cast would take or garble), else InvalidParameter.
py::array_t<double, py::array::c_style> real_array(py::handle x, const char* name) {
  if (x.is_none()) throw tmrac::InvalidParameter(name, "expected real numbers, got None");
  const py::array raw = py::array::ensure(x);  // its own dtype
  if (!raw) {
    PyErr_Clear();
    const auto type = py::str(py::type::handle_of(x).attr("__name__")).cast<std::string>();
    throw tmrac::InvalidParameter(name, "expected real numbers, got " + type);
  }
  const char kind = raw.dtype().kind();
  if (kind != 'f' && kind != 'i' && kind != 'u') {
    throw tmrac::InvalidParameter(name, "expected real numbers, got an array of " +
                                            py::str(raw.dtype()).cast<std::string>());
  }
  return py::array_t<double, py::array::c_style | py::array::forcecast>::ensure(raw);
}

//! A float64 vector of n entries from x (read in place when native), or InvalidParameter.
template <class F>
decltype(auto) with_vector(py::handle x, Eigen::Index n, const char* name, F&& f) {
  if (const double* data = float64_vector(x, n)) return f(Eigen::Map<const VectorXd>(data, n));
  const auto a = real_array(x, name);
  if (a.ndim() != 1 || a.shape(0) != n) {
    throw tmrac::InvalidParameter(name, "expected " + std::to_string(n) + " number" +
                                            (n == 1 ? "" : "s"));
  }
  return f(Eigen::Map<const VectorXd>(a.data(), n));
}

// ---- the signal table (tmrac/records.hpp) -----------------------------------------------------

template <class H>
using RecordOf =
    std::conditional_t<kSF<H>, tmrac::StateFeedbackRecord, tmrac::OutputFeedbackRecord>;
template <class Rec>
using Pointers = std::array<double*, tmrac::kSignalCount<Rec>>;  // one per signal of Rec

//! What a record's widths depend on (tmrac::columns): one input and no basis for SISO.
struct Dims {
  Eigen::Index n, n_plant, m = 1, p = 0;
};
template <class Rec>
Eigen::Index width(std::size_t k, const Dims& d) {
  return tmrac::columns(tmrac::Signals<Rec>::table[k].width, d.n, d.n_plant, d.m, d.p);
}

template <class Rec>
py::tuple signal_names() {
  py::list out;
  for (const tmrac::Signal& s : tmrac::Signals<Rec>::table) out.append(s.name);
  return py::tuple(out);
}

//! Pooled arrays (shape lead + the signal's width; no last axis for a one-column signal) for
//! the signals named, in `out`; their data in ptr, by the signal's index in the table.
template <class Rec>
py::dict allocate(const std::vector<std::string>& signals, const std::vector<py::ssize_t>& lead,
                  const Dims& dims, Pointers<Rec>& ptr, bool frozen) {
  py::dict out;
  for (const auto& name : signals) {
    const std::size_t k = tmrac::signal_index<Rec>(name);
    if (ptr[k]) continue;
    auto shape = lead;
    if (tmrac::Signals<Rec>::table[k].width != tmrac::Width::one)
      shape.push_back(width<Rec>(k, dims));
    py::array a = pooled(std::move(shape));
    ptr[k] = static_cast<double*>(a.mutable_data());
    out[name.c_str()] = frozen ? read_only(a) : a;
  }
  return out;
}

template <class Rec>
Rec record(const Pointers<Rec>& ptr, Eigen::Index rows, const Dims& d) {
  return tmrac::make_record<Rec>(ptr, rows, d.n, d.n_plant, d.m, d.p);
}

// ---- simulation -------------------------------------------------------------------------------

template <class>
constexpr int kOrder = kDyn;
template <int N>
constexpr int kOrder<SFN<N>> = N;
template <int N>
constexpr int kOrder<OFN<N>> = N;

//! A step counter another Python thread can read while simulate() runs, and a request to stop.
struct Progress {
  std::atomic<long long> steps{0};
  std::atomic<bool> cancelled{false};
};

//! Polled by the loop every 65536 steps (the GIL released): a cancel from the Python layer,
//! or a pending signal (Ctrl-C; Python handles them on its main thread only) stops the run.
bool stop_requested(void* data, Eigen::Index) {
  if (data && static_cast<Progress*>(data)->cancelled.load(std::memory_order_relaxed)) return true;
  py::gil_scoped_acquire gil;
  return PyErr_CheckSignals() != 0;  // leaves the handler's exception (KeyboardInterrupt) set
}

//! A windowed run's refill (the GIL released): Python's refill(first, count) rewrites the input
//! windows in place; an exception it raises stops the run (Interrupted) and is raised.
bool refill_inputs(void* refill, Eigen::Index first, Eigen::Index count) {
  py::gil_scoped_acquire gil;
  try {
    py::handle(static_cast<PyObject*>(refill))(first, count);
    return true;
  } catch (py::error_already_set& e) {
    e.restore();
    return false;
  }
}

//! refill: None, or called as refill_inputs says for windows of `window` steps of a run of
//! `steps` (the caller keeps it alive for the run).
tmrac::SimulationOptions options(Eigen::Index record_every, double max_abs, Progress* progress,
                                 Eigen::Index steps = -1, py::handle refill = py::none(),
                                 Eigen::Index window = 0) {
  tmrac::SimulationOptions o;
  o.progress = progress ? &progress->steps : nullptr;
  o.stop = &stop_requested, o.stop_data = progress;
  o.record_every = record_every, o.max_abs = max_abs, o.steps = steps;
  if (!refill.is_none()) o.refill = &refill_inputs, o.refill_data = refill.ptr(), o.window = window;
  tmrac::detail::check_options(o);
  return o;
}

//! What a run needs besides the controller and its signals (c empty for state feedback).
struct Run {
  const MatrixXd& A;
  const VectorXd &b, &c, &x0;
  bool allow_nonminimum_phase;
  tmrac::SimulationOptions opt;
  const tmrac::StateSpace* modelled;
  const CRefV* u_pref = nullptr;  // per-step preferred u_c (SPEC §10), or none
};

//! Runs simulate() on the held controller, with the plant at the same fixed order
//! when it has one (a plant with unmodelled dynamics stays dynamic).
template <class H>
void run_held(H& held, const Run& p, const CRefV& r, const CRefV& lo, const CRefV& hi,
              const CRefV& d, RecordOf<H>& rec) {
  held.visit([&](auto& ctrl) {
    static const VectorXd none;
    const CRefV& u_pref = p.u_pref ? *p.u_pref : CRefV(none);
    auto go = [&](auto& plant) {
      if constexpr (kSF<H>) tmrac::simulate(plant, ctrl, r, lo, hi, d, rec, p.opt, u_pref);
      else
        tmrac::simulate(plant, ctrl, r, lo, hi, d, rec, p.allow_nonminimum_phase, p.opt, p.modelled,
                        u_pref);
    };
    tmrac::LinearPlant<kDyn> plant(p.A, p.b, ctrl.dt(), p.x0, p.c);
    constexpr int N = kOrder<std::decay_t<decltype(ctrl)>>;
    if constexpr (N != kDyn) {
      if (plant.order() == N) {
        tmrac::LinearPlant<N> fixed(plant);
        return go(fixed);
      }
    }
    go(plant);
  });
}

//! parallel_for over the cases in a worker thread while this (the calling, GIL-releasing)
//! thread checks Python's signals every 20 ms: Python sees Ctrl-C on its main thread only,
//! and the workers stop at their next check (a case's start, or every 65536 steps), with
//! Interrupted. `cancel` is the stop hook's data of every case's options.
template <class F>
void parallel_interruptible(std::size_t cases, unsigned n_threads, Progress& cancel, F&& fn) {
  auto job = std::async(std::launch::async, [&] {
    tmrac::parallel_for(cases, n_threads, [&](std::size_t i) {
      if (cancel.cancelled.load(std::memory_order_relaxed)) throw tmrac::Interrupted(0);
      fn(i);
    });
  });
  while (job.wait_for(std::chrono::milliseconds(20)) != std::future_status::ready) {
    py::gil_scoped_acquire gil;
    if (PyErr_CheckSignals() != 0) cancel.cancelled.store(true);  // KeyboardInterrupt stays set
  }
  job.get();  // rethrows a case's failure (or Interrupted)
}

//! A decimated run's metrics over every step (tmrac::RunTotals), in out["_totals"]:
//! (peak |u|, sum of u^2 over the first second, over the run, final |e|).
struct Totals {
  tmrac::RunTotals t;
  Totals(const Totals&) = delete;  // opt.totals points into it
  Totals(tmrac::SimulationOptions& opt, Eigen::Index steps, double dt) {
    if (opt.record_every == 1) return;
    t.steps_1s = std::min<Eigen::Index>(steps, std::llround(1.0 / dt));
    opt.totals = &t;
  }
  void put(py::dict& out, const tmrac::SimulationOptions& opt) const {
    if (opt.totals)
      out["_totals"] = py::make_tuple(t.peak_abs_u, t.sum_u2_1s, t.sum_u2, t.final_abs_e);
  }
};

//! One run; returns the signals named (read-only).
template <class H>
py::dict simulate_one(H& held, Run p, const CRefV& r, const CRefV& lo, const CRefV& hi,
                      const CRefV& d, const std::vector<std::string>& signals) {
  const Eigen::Index steps = tmrac::detail::run_steps(r, p.opt);
  const py::ssize_t rows = tmrac::recorded_rows(steps, p.opt), n = held.order();
  const Dims dims{n, p.A.rows()};
  Pointers<RecordOf<H>> ptr{};
  py::dict out = allocate<RecordOf<H>>(signals, {rows}, dims, ptr, true);
  auto rec = record<RecordOf<H>>(ptr, rows, dims);
  const Totals totals(p.opt, steps, held.dt());
  {
    py::gil_scoped_release release;
    run_held(held, p, r, lo, hi, d, rec);
  }
  totals.put(out, p.opt);
  return out;
}

//! Many runs across threads: case i by run(i, record, options) into its rows of the signals
//! named (shape (cases, steps, width)), and the per-case metrics. The controllers must be
//! distinct and alike by key (else `unlike`).
template <class Rec, class H, class Key, class RunCase>
py::dict run_many(const std::vector<H*>& ctrls, Key key, const char* unlike, py::ssize_t steps,
                  const Dims& dims, const std::vector<std::string>& signals, unsigned n_threads,
                  double max_abs, RunCase run) {
  const std::size_t cases = ctrls.size();
  for (std::size_t i = 0; i < cases; ++i) {
    for (std::size_t j = 0; j < i; ++j)
      if (ctrls[i] == ctrls[j])
        throw tmrac::InvalidParameter("controllers", "cases " + std::to_string(j) + " and " +
                                                         std::to_string(i) +
                                                         " share one controller");
    if (key(*ctrls[i]) != key(*ctrls[0])) throw tmrac::InvalidParameter("controllers", unlike);
  }
  Progress cancel;
  const auto opt = options(1, max_abs, &cancel);
  Pointers<Rec> base{};
  py::dict out = allocate<Rec>(signals, {static_cast<py::ssize_t>(cases), steps}, dims, base,
                               false);
  // u and e feed the metrics, so they are recorded (into scratch) even when not kept.
  const std::size_t k_u = tmrac::signal_index<Rec>("u"), k_e = tmrac::signal_index<Rec>("e");
  const char* metric[] = {"effort", "peak_abs_u", "final_abs_e", "rms_e"};
  double* m_out[4];
  for (int j = 0; j < 4; ++j) {
    py::array_t<double> a(static_cast<py::ssize_t>(cases));
    m_out[j] = a.mutable_data(), out[metric[j]] = a;
  }
  py::gil_scoped_release release;
  parallel_interruptible(cases, n_threads, cancel, [&](std::size_t i) {
    std::vector<std::unique_ptr<double[]>> scratch;
    Pointers<Rec> ptr{};
    for (std::size_t k = 0; k < ptr.size(); ++k) {
      const Eigen::Index w = width<Rec>(k, dims);
      if (base[k]) {
        ptr[k] = base[k] + static_cast<Eigen::Index>(i) * steps * w;
      } else if (k == k_u || k == k_e) {
        scratch.emplace_back(new double[static_cast<std::size_t>(steps * w)]);  // no zero-fill
        ptr[k] = scratch.back().get();
      }
    }
    auto rec = record<Rec>(ptr, steps, dims);
    run(i, rec, opt);
    const auto mt = tmrac::run_metrics(rec.u, rec.e, ctrls[i]->dt());
    m_out[0][i] = mt.effort, m_out[1][i] = mt.peak_abs_u, m_out[2][i] = mt.final_abs_e,
    m_out[3][i] = mt.rms_e;
  });
  return out;
}

//! Many SISO runs: a signal is one row shared by all cases, or one row per case.
template <class H>
py::dict simulate_many(const std::vector<H*>& ctrls, const std::vector<MatrixXd>& A,
                       const std::vector<VectorXd>& b, const std::vector<VectorXd>& c,
                       const std::vector<VectorXd>& x0, const CRefRM& r, const CRefRM& lower,
                       const CRefRM& upper, const CRefRM& d,
                       const std::vector<std::string>& signals, unsigned n_threads,
                       bool allow_nonminimum_phase, double max_abs) {
  const std::size_t cases = ctrls.size();
  using tmrac::InvalidParameter;
  if (A.size() != cases || b.size() != cases || x0.size() != cases ||
      (!kSF<H> && c.size() != cases))
    throw InvalidParameter("plants", "need one plant per controller");
  for (auto [m, name] :
       {std::pair{&r, "r"}, {&lower, "tube lower"}, {&upper, "tube upper"}, {&d, "d"}})
    if (m->rows() > 1 && static_cast<std::size_t>(m->rows()) != cases)
      throw InvalidParameter(name, "needs 1 or " + std::to_string(cases) + " rows");
  const Eigen::Index n = cases ? ctrls[0]->order() : 0;
  auto order = [](const H& h) { return h.order(); };
  return run_many<RecordOf<H>>(
      ctrls, order, "all must have the same order", r.cols(), {n, n}, signals, n_threads, max_abs,
      [&](std::size_t i, RecordOf<H>& rec, const tmrac::SimulationOptions& opt) {
        auto row = [&](const CRefRM& m) {
          return m.rows() == 0 ? VectorXd() : VectorXd(m.row(m.rows() == 1 ? 0 : i).transpose());
        };
        static const VectorXd none;
        const Run p{A[i], b[i], kSF<H> ? none : c[i], x0[i], allow_nonminimum_phase, opt, nullptr};
        run_held(*ctrls[i], p, row(r), row(lower), row(upper), row(d), rec);
      });
}

//! tmrac::tube_edges into two pooled arrays.
py::tuple reference_edges(const HSF& held, const CRefV& r, const CRefV& lower, const CRefV& upper,
                          Eigen::Index record_every, Eigen::Index steps) {
  auto opt = options(record_every, std::numeric_limits<double>::infinity(), nullptr);
  opt.steps = steps;
  const py::ssize_t rows = tmrac::recorded_rows(tmrac::detail::run_steps(r, opt), opt),
                    n = held.order();
  auto lo_out = pooled({rows, n}), hi_out = pooled({rows, n});
  Eigen::Map<tmrac::RowMatrix> lo(lo_out.mutable_data(), rows, n),
      hi(hi_out.mutable_data(), rows, n);
  {
    py::gil_scoped_release release;
    held.visit(
        [&](const auto& c) { tmrac::tube_edges(c, r, lower, upper, lo, hi, record_every, steps); });
  }
  return py::make_tuple(read_only(std::move(lo_out)), read_only(std::move(hi_out)));
}

// ---- the classes ------------------------------------------------------------------------------

//! The type Python receives a getter's value as: an Eigen object as a dynamic-size vector or
//! matrix (decided on the dynamic-size controller, where a vector's type says so), anything
//! else as it is. Every held size returns it, through one pybind11 caster per shape.
template <class T>
auto plain(const T& x) {
  if constexpr (std::is_base_of_v<Eigen::EigenBase<T>, T>)
    return Eigen::Matrix<typename T::Scalar, kDyn, T::ColsAtCompileTime == 1 ? 1 : kDyn>(x);
  else return x;
}

//! Read-only properties of the held controller: names and getters f(controller).
template <class H, class Class, class... F>
void properties(Class& cls, std::pair<const char*, F>... p) {
  (cls.def_property_readonly(p.first,
                             [f = p.second](const H& h) {
                               using R = decltype(plain(f(std::get<0>(h.v))));
                               return h.visit([&](const auto& c) { return R(f(c)); });
                             }),
   ...);
}
template <class F>
std::pair<const char*, F> prop(const char* name, F f) {
  return {name, f};
}
#define TMRAC_GET(name, ...) prop(name, [](const auto& c) { return __VA_ARGS__; })

//! set_u_pref(u_pref) judged: a real number, or one per input (a number: every input's); a
//! preferred u_c that would not act (classical, nearest_zero, W = 0), a non-finite one or one
//! outside the band is refused by name, as simulate(u_pref=...) refuses it.
template <class H>
void set_u_pref(H& h, py::handle value) {
  h.visit([&](auto& c) {
    using std::to_string;
    tmrac::detail::check_prefers(c.tube_enabled(), c.objective());
    if constexpr (!std::is_same_v<H, HMS>) {
      const double u = real(value, "u_pref");
      if (c.set_u_pref(u)) return;
      throw tmrac::InvalidParameter("u_pref", tmrac::check::num(u) + " lies outside the band [" +
                                                  tmrac::check::num(c.band().lower) + ", " +
                                                  tmrac::check::num(c.band().upper) + "]");
    } else {
      const Eigen::Index m = c.inputs();
      VectorXd u(m);
      if (python_number(value)) u.setConstant(value.cast<double>());
      else with_vector(value, m, "u_pref", [&](const auto& v) { return u = v, 0; });
      if (c.set_u_pref(u)) return;
      Eigen::Index j = 0;
      while (u(j) >= c.lower()(j) && u(j) <= c.upper()(j)) ++j;
      throw tmrac::InvalidParameter("u_pref", "entry " + to_string(j) + " (" +
                                                  tmrac::check::num(u(j)) +
                                                  ") lies outside the band [" +
                                                  tmrac::check::num(c.lower()(j)) + ", " +
                                                  tmrac::check::num(c.upper()(j)) + "]");
    }
  });
}

//! What every controller binds alike: its configuration, the last step's signals, the carried
//! state, and the calls that change it (Value: a band edge or u_pref, a number or m of them).
template <class Value, class Objective, class Class>
void bind_common(Class& cls) {
  using H = typename Class::type;
  properties<H>(cls, TMRAC_GET("order", c.order()), TMRAC_GET("dt", c.dt()),
                TMRAC_GET("tube_enabled", c.tube_enabled()), TMRAC_GET("sign", c.sign()),
                TMRAC_GET("eps", c.eps()), TMRAC_GET("parametrization", c.parametrization()),
                TMRAC_GET("Phi_r", c.reference_discrete().Phi()),
                TMRAC_GET("Gamma_r", c.reference_discrete().Gamma()),
                TMRAC_GET("status", c.status()), TMRAC_GET("u_max", c.u_max()),
                TMRAC_GET("u_command", c.u_command()), TMRAC_GET("hedge", c.hedge()),
                TMRAC_GET("e", c.e()), TMRAC_GET("omega", c.omega()), TMRAC_GET("eta", c.eta()),
                TMRAC_GET("theta", c.theta()), TMRAC_GET("theta_c", c.theta_c()),
                TMRAC_GET("v", c.v()), TMRAC_GET("ua", c.ua()), TMRAC_GET("uc", c.uc()),
                TMRAC_GET("u", c.u()), TMRAC_GET("xr_state", c.xr_state()),
                TMRAC_GET("theta_i_state", c.theta_i_state()),
                TMRAC_GET("theta_c_state", c.theta_c_state()));
  // _noop: a bound call that does nothing, the binding floor the benchmarks compare step() with.
  cls.def("_noop", [](const H&) {})
      .def(
          "reset", [](H& h) { h.visit([](auto& c) { c.reset(); }); },
          "Back to the initial adapted state given at construction (x_r, theta, u); the band "
          "and the objective are settings and stay as last set.")
      .def(
          "_set_band",
          [](H& h, const Value& lower, const Value& upper) {
            // Judged as at construction: InvalidParameter naming the input.
            if constexpr (std::is_same_v<Value, double>) tmrac::check::band(lower, upper, "tube");
            else
              for (Eigen::Index j = 0; j < std::min(lower.size(), upper.size()); ++j)
                tmrac::check::band(lower(j), upper(j), "tube", -1, lower.size() > 1 ? j : -1);
            if (!h.visit([&](auto& c) { return c.set_band(lower, upper); }))
              throw tmrac::InvalidParameter(
                  "tube", "refused: a classical controller, or not one entry per input");
          },
          py::arg("lower"), py::arg("upper"))
      .def(
          "_set_objective",
          [](H& h, const Objective& o) { h.visit([&](auto& c) { c.set_objective(o); }); },
          py::arg("objective"))
      .def("set_u_pref", &set_u_pref<H>, py::arg("u_pref"),
           "The preferred u_c of the next steps (SPEC §10), inside the band; InvalidParameterError "
           "(nothing changed) for a value outside it, or a controller it would not act on.");
}

//! What both SISO controllers add: the scalar band, the objective, the state's save/restore.
template <class Class>
void bind_siso(Class& cls) {
  using H = typename Class::type;
  bind_common<double, tmrac::Objective>(cls);
  properties<H>(cls, TMRAC_GET("_band", std::make_pair(c.band().lower, c.band().upper)),
                TMRAC_GET("A_r", c.reference().A), TMRAC_GET("b_r", c.reference().b),
                TMRAC_GET("_objective", c.objective()));
  cls.def("_get_state",
          [](const H& h) {
            const tmrac::ControllerState s = h.visit([](const auto& c) { return c.state(); });
            return py::make_tuple(s.xr, s.theta_i, s.theta_c, s.x1, s.x2, s.u, s.band.lower,
                                  s.band.upper);
          })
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

//! A parameter struct, settable field by field (tmrac/_params.py names the fields): the fields
//! every controller has.
template <class P>
py::class_<P> bind_parameters(py::module_& m, const char* name) {
  return py::class_<P>(m, name, "The C++ parameter struct (filled by tmrac._params).")
      .def(py::init<>())
      .def_readwrite("dt", &P::dt)
      .def_readwrite("gamma_i", &P::gamma_i)
      .def_readwrite("gamma_p", &P::gamma_p)
      .def_readwrite("gamma_c", &P::gamma_c)
      .def_readwrite("eps", &P::eps)
      .def_readwrite("sign", &P::sign)
      .def_readwrite("theta0", &P::theta0)
      .def_readwrite("xr0", &P::xr0)
      .def_readwrite("parametrization", &P::parametrization)
      .def_readwrite("robust", &P::robust)
      .def_readwrite("u_max", &P::u_max)
      .def_readwrite("hedge", &P::hedge)
      .def_readwrite("objective", &P::objective);
}

//! A SISO controller's parameters: the shared fields, the tube as None or (lower, upper).
template <class P>
py::class_<P> bind_siso_parameters(py::module_& m, const char* name) {
  using Tube = std::optional<std::pair<double, double>>;
  auto get_tube = [](const P& p) { return p.tube ? Tube({p.band.lower, p.band.upper}) : Tube(); };
  auto set_tube = [](P& p, const Tube& t) {
    p.tube = t.has_value();
    if (t) p.band = {t->first, t->second};
  };
  return bind_parameters<P>(m, name)
      .def_property("tube", get_tube, set_tube)
      .def_readwrite("theta_c0", &P::theta_c0);
}

//! An objective's terms that SISO and MIMO share (SPEC §10).
template <class O>
py::class_<O> bind_objective(py::module_& m, const char* name, const char* doc) {
  using Pref = tmrac::Objective::Preference;
  return py::class_<O>(m, name, doc)
      .def(py::init<>())
      .def_readwrite("R_rate", &O::R_rate)
      .def_readwrite("W", &O::W)
      .def_property(
          "nearest_zero", [](const O& o) { return o.preference == Pref::nearest_zero; },
          [](O& o, bool b) { o.preference = b ? Pref::nearest_zero : Pref::value; })
      .def_readwrite("u_pref", &O::u_pref)
      .def_readwrite("u_bound", &O::u_bound);
}

//! step(x, r) of state feedback: a native float64 vector is read in place (pybind11's array
//! and Eigen casters cost more than the step); anything else goes through numpy's conversion.
double step_state(HSF& h, py::handle x, py::handle r_in) {
  const double r = real(r_in, "r");
  return h.visit([&](auto& c) {
    using State = typename std::decay_t<decltype(c)>::State;
    const Eigen::Index n = c.order();
    if (const double* data = float64_vector(x, n))
      return c.step(Eigen::Map<const State>(data, n), r);
    const auto a = real_array(x, "x");
    if (a.ndim() != 1 || a.shape(0) != n) {
      std::string shape = "(";
      for (py::ssize_t i = 0; i < a.ndim(); ++i)
        shape += (i ? ", " : "") + std::to_string(a.shape(i));
      throw tmrac::InvalidParameter("x", "expected shape (" + std::to_string(n) + ",), got " +
                                             shape + (a.ndim() == 1 ? ",)" : ")"));
    }
    return c.step(Eigen::Map<const State>(a.data(), n), r);
  });
}

// ---- several inputs (SPEC §9) -----------------------------------------------------------------

//! A MIMO plant: linear (W empty) or with matched nonlinear uncertainty W^T phi(x) (SPEC §11).
struct MimoPlant {
  const MatrixXd &A, &B;
  const VectorXd& x0;
  const MatrixXd& W;
  const tmrac::BasisSpec& basis;
  int substeps;
};

//! One MIMO run into `rec` (the GIL released by the caller).
void run_mimo(HMS& held, const MimoPlant& pl, Eigen::Index steps, const CRefRM& r, const CRefRM& lo,
              const CRefRM& hi, const CRefRM& d, tmrac::MimoRecord& rec,
              const tmrac::SimulationOptions& opt, const CRefRM& u_pref) {
  held.visit([&](auto& ctrl) {
    if (pl.W.size() == 0) {
      // The plant at the controller's fixed size when it has one (the same run, bit for bit).
      using C = std::decay_t<decltype(ctrl)>;
      constexpr int N = C::State::RowsAtCompileTime, M = C::Input::RowsAtCompileTime;
      if constexpr (N != kDyn && M != kDyn) {
        if (pl.A.rows() == N && pl.B.cols() == M) {
          tmrac::MimoLinearPlant<N, M> plant(pl.A, pl.B, ctrl.dt(), pl.x0);
          return tmrac::simulate(plant, ctrl, steps, r, lo, hi, d, rec, opt, u_pref);
        }
      }
      tmrac::MimoLinearPlant<kDyn, kDyn> plant(pl.A, pl.B, ctrl.dt(), pl.x0);
      tmrac::simulate(plant, ctrl, steps, r, lo, hi, d, rec, opt, u_pref);
    } else {
      const tmrac::StandardBasis basis(pl.basis, pl.A.rows());
      tmrac::NonlinearPlant<kDyn, kDyn> plant(pl.A, pl.B, basis, pl.W, ctrl.dt(), pl.x0,
                                              pl.substeps);
      tmrac::simulate(plant, ctrl, steps, r, lo, hi, d, rec, opt, u_pref);
    }
  });
}

Eigen::Index inputs(const HMS& h) {
  return h.visit([](const auto& c) { return c.inputs(); });
}
Eigen::Index basis_size(const HMS& h) {
  return h.visit([](const auto& c) { return c.basis_size(); });
}

py::dict simulate_mimo(HMS& held, const MatrixXd& A, const MatrixXd& B, const VectorXd& x0,
                       Eigen::Index steps, const CRefRM& r, const CRefRM& lo, const CRefRM& hi,
                       const CRefRM& d, Eigen::Index every, double max_abs,
                       const std::vector<std::string>& signals, Progress* progress,
                       const CRefRM& u_pref, const MatrixXd& W, const tmrac::BasisSpec& basis,
                       int substeps, py::handle refill, Eigen::Index window) {
  auto opt = options(every, max_abs, progress, steps, refill, window);
  const py::ssize_t rows = tmrac::recorded_rows(steps, opt);
  const Eigen::Index n = held.order(), m = inputs(held), p = basis_size(held);
  const Dims dims{n, n, m, p};
  Pointers<tmrac::MimoRecord> ptr{};
  py::dict out = allocate<tmrac::MimoRecord>(signals, {rows}, dims, ptr, true);
  auto rec = record<tmrac::MimoRecord>(ptr, rows, dims);
  const Totals totals(opt, steps, held.dt());
  {
    py::gil_scoped_release release;
    run_mimo(held, {A, B, x0, W, basis, substeps}, steps, r, lo, hi, d, rec, opt, u_pref);
  }
  totals.put(out, opt);
  return out;
}

//! Many MIMO runs across threads: per-case signals one (steps or 1) x m matrix each, or one
//! shared by all; adds the per-case metrics.
py::dict simulate_many_mimo(const std::vector<HMS*>& ctrls, const std::vector<MatrixXd>& A,
                            const std::vector<MatrixXd>& B, const std::vector<VectorXd>& x0,
                            Eigen::Index steps, const std::vector<tmrac::RowMatrix>& r,
                            const std::vector<tmrac::RowMatrix>& lower,
                            const std::vector<tmrac::RowMatrix>& upper,
                            const std::vector<tmrac::RowMatrix>& d,
                            const std::vector<std::string>& signals, unsigned n_threads,
                            double max_abs, const std::vector<MatrixXd>& W,
                            const tmrac::BasisSpec& basis, int substeps) {
  using tmrac::InvalidParameter;
  const std::size_t cases = ctrls.size();
  if (A.size() != cases || B.size() != cases || x0.size() != cases)
    throw InvalidParameter("plants", "need one plant per controller");
  for (auto [v, name] :
       {std::pair{&r, "r"}, {&lower, "tube lower"}, {&upper, "tube upper"}, {&d, "d"}})
    if (v->size() != 1 && v->size() != cases)
      throw InvalidParameter(name, "needs 1 or " + std::to_string(cases) + " cases");
  const Eigen::Index n = cases ? ctrls[0]->order() : 0;
  const Eigen::Index m = cases ? inputs(*ctrls[0]) : 0, p = cases ? basis_size(*ctrls[0]) : 0;
  auto size = [](const HMS& h) { return std::array{h.order(), inputs(h), basis_size(h)}; };
  return run_many<tmrac::MimoRecord>(
      ctrls, size, "all must have the same order, inputs and basis", steps, {n, n, m, p}, signals,
      n_threads, max_abs,
      [&](std::size_t i, tmrac::MimoRecord& rec, const tmrac::SimulationOptions& opt) {
        auto pick = [&](const std::vector<tmrac::RowMatrix>& v) -> const tmrac::RowMatrix& {
          return v[v.size() == 1 ? 0 : i];
        };
        static const tmrac::RowMatrix no_pref;
        static const MatrixXd linear;
        const MimoPlant pl{A[i], B[i], x0[i], W.empty() ? linear : W[i], basis, substeps};
        run_mimo(*ctrls[i], pl, steps, pick(r), pick(lower), pick(upper), pick(d), rec, opt,
                 no_pref);
      });
}

//! step(x, r, out): u as a float for one input, else written to `out` (a float64 (m,) array,
//! returned) or to a new array.
py::object step_mimo(HMS& h, py::handle x, py::handle r, py::handle out) {
  return h.visit([&](auto& c) -> py::object {
    const Eigen::Index n = c.order(), m = c.inputs();
    double* dst = nullptr;
    py::object result;
    if (!out.is_none()) {
      using Native = py::array_t<double, py::array::c_style>;
      auto a = py::reinterpret_borrow<py::array>(out);
      if (!Native::check_(out) || a.ndim() != 1 || a.shape(0) != m || !a.writeable())
        throw tmrac::InvalidParameter("out", "expected a writeable float64 array of shape (" +
                                                 std::to_string(m) + ",)");
      dst = static_cast<double*>(a.mutable_data());
      result = py::reinterpret_borrow<py::object>(out);
    }
    const auto& u = with_vector(x, n, "x", [&](const auto& xv) -> decltype(auto) {
      if (python_number(r)) {  // every input's r (as simulate takes it)
        std::array<double, tmrac::box_qp_max_size> buf;
        buf.fill(r.cast<double>());
        return c.step(xv, Eigen::Map<const VectorXd>(buf.data(), m));
      }
      return with_vector(r, m, "r",
                         [&](const auto& rv) -> decltype(auto) { return c.step(xv, rv); });
    });
    if (dst) {
      std::copy(u.data(), u.data() + m, dst);
      return result;
    }
    if (m == 1) return py::float_(u(0));
    return py::array_t<double>(m, u.data());
  });
}

}  // namespace

PYBIND11_MODULE(_core, m) {
  m.doc() = "tmrac C++ core (private; use the tmrac package)";
  // InvalidParameterError is tmrac._errors' class, raised with tmrac::InvalidParameter's fields.
  static py::handle invalid =
      py::object(py::module_::import("tmrac._errors").attr("InvalidParameterError")).release();
  m.attr("InvalidParameterError") = invalid;
  auto simulation_error = py::register_exception<tmrac::SimulationError>(m, "SimulationError",
                                                                         PyExc_RuntimeError);
  simulation_error.doc() =
      "A run that cannot go on (a non-finite or diverging signal); says which step.";
  // After SimulationError's: translators are tried newest first, and Interrupted is one.
  py::register_exception_translator([](std::exception_ptr p) {
    try {
      if (p) std::rethrow_exception(p);
    } catch (const tmrac::InvalidParameter& e) {
      PyErr_SetObject(invalid.ptr(), invalid(e.parameter(), e.reason()).ptr());
    } catch (const tmrac::Interrupted&) {  // the signal handler's exception, or a cancel
      if (!PyErr_Occurred()) PyErr_SetNone(PyExc_KeyboardInterrupt);
    }
  });
  m.attr("MAX_ORDER") = tmrac::max_order;
  m.attr("STATE_FEEDBACK_SIGNALS") = signal_names<tmrac::StateFeedbackRecord>();
  m.attr("OUTPUT_FEEDBACK_SIGNALS") = signal_names<tmrac::OutputFeedbackRecord>();

  using tmrac::check::shape;
  m.def(
      "solve_lyapunov",
      [](const MatrixXd& A, const MatrixXd& Q) { return tmrac::solve_lyapunov(A, Q, "A"); },
      py::arg("A"), py::arg("Q"), "P solving A^T P + P A + Q = 0.");
  m.def(
      "zoh",
      [](const MatrixXd& A, const VectorXd& b, double dt) {
        tmrac::check::square(A, "A"), shape(b, A.rows(), 1, "b"), tmrac::check::positive(dt, "dt");
        MatrixXd Phi;
        VectorXd Gamma;
        tmrac::zoh(A, b, dt, Phi, Gamma);
        return py::make_tuple(Phi, Gamma);
      },
      py::arg("A"), py::arg("b"), py::arg("dt"), "(Phi, Gamma) of the exact ZOH discretisation.");
  m.def(
      "check_reference_model",
      [](const MatrixXd& A, const VectorXd& b, const VectorXd& c) {
        tmrac::ReferenceModel(A, b, c);
      },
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
        tmrac::check::square(A, "A"), shape(b, A.rows(), 1, "b"), shape(c, A.rows(), 1, "c");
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

  py::class_<Progress>(m, "Progress",
                       "Steps done by a running simulate (read from another thread).")
      .def(py::init<>())
      .def_property_readonly("steps", [](const Progress& p) { return p.steps.load(); })
      .def(
          "cancel", [](Progress& p) { p.cancelled.store(true); },
          "Stop the run at its next check (every 65536 steps): it raises KeyboardInterrupt.");
  py::enum_<tmrac::StepStatus>(m, "StepStatus")
      .value("ok", tmrac::StepStatus::ok)
      .value("invalid_input", tmrac::StepStatus::invalid_input)
      .value("invalid_output", tmrac::StepStatus::invalid_output)
      .value("control_lost", tmrac::StepStatus::control_lost);

  using Obj = tmrac::Objective;
  using MObj = tmrac::MimoObjective;
  bind_objective<Obj>(m, "Objective",
                      "The C++ objective of u_c (SPEC §10; filled by tmrac.Objective).")
      .def_readwrite("R", &Obj::R);
  bind_objective<MObj>(m, "MimoObjective", "The C++ MIMO objective terms (SPEC §10).");
  m.def(
      "check_objective",
      [](const Obj& o, double lower, double upper, bool tube) {
        tmrac::detail::check_objective(o, {lower, upper}, tube);
      },
      py::arg("objective"), py::arg("lower"), py::arg("upper"), py::arg("tube"));
  m.def(
      "check_mimo_objective",
      [](const MatrixXd& R, const MObj& o, Eigen::Index m, bool tube, const VectorXd& lower,
         const VectorXd& upper) {
        shape(R, m, m, "objective.R"), tmrac::check::finite(R, "objective.R");
        tmrac::check::positive_definite(R, "objective.R");
        tmrac::detail::MimoSetup s;
        tmrac::detail::check_mimo_objective(o, m, tube, lower, upper, s);
      },
      py::arg("R"), py::arg("objective"), py::arg("m"), py::arg("tube"), py::arg("lower"),
      py::arg("upper"));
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
  bind_siso_parameters<SFP>(m, "StateFeedbackParameters").def_readwrite("Q", &SFP::Q);
  bind_siso_parameters<OFP>(m, "OutputFeedbackParameters").def_readwrite("lam", &OFP::lambda);

  py::class_<HSF> sf(m, "StateFeedbackTMRAC");
  bind_siso(sf);
  properties<HSF>(sf, TMRAC_GET("P", c.P()), TMRAC_GET("xr", c.xr()), TMRAC_GET("S", c.S()));
  sf.def(py::init([](const MatrixXd& A_r, const VectorXd& b_r, const SFP& p) {
           return HSF(SFN<kDyn>(tmrac::ReferenceModel(A_r, b_r), p));
         }),
         py::arg("A_r"), py::arg("b_r"), py::arg("params"))
      .def("step", &step_state, py::arg("x"), py::arg("r"),
           "u for the measured state x and reference r; advances the controller (SPEC §5).");

  py::class_<HOF> of(m, "OutputFeedbackTMRAC");
  bind_siso(of);
  properties<HOF>(of, TMRAC_GET("lam", c.lambda()), TMRAC_GET("c_r", c.reference().c),
                  TMRAC_GET("Phi_f", c.filter_discrete().Phi()),
                  TMRAC_GET("Gamma_f", c.filter_discrete().Gamma()), TMRAC_GET("yr", c.yr()),
                  TMRAC_GET("x1_state", c.x1_state()), TMRAC_GET("x2_state", c.x2_state()));
  of.def(py::init([](const MatrixXd& A_r, const VectorXd& b_r, const VectorXd& c_r,
                     Eigen::Index order, const OFP& p) {
           return HOF(OFN<kDyn>(tmrac::ReferenceModel(A_r, b_r, c_r), order, p));
         }),
         py::arg("A_r"), py::arg("b_r"), py::arg("c_r"), py::arg("order"), py::arg("params"))
      .def(
          "step",
          [](HOF& h, py::handle y, py::handle r) {
            const double yv = real(y, "y"), rv = real(r, "r");
            return h.visit([&](auto& c) { return c.step(yv, rv); });
          },
          py::arg("y"), py::arg("r"),
          "u for the measured output y and reference r; advances the controller (SPEC §5).");

  m.def(
      "simulate_state_feedback",
      [](HSF& ctrl, const MatrixXd& A, const VectorXd& b, const VectorXd& x0, const CRefV& r,
         const CRefV& lower, const CRefV& upper, const CRefV& d, Eigen::Index every, double max_abs,
         const std::vector<std::string>& signals, Progress* progress, const CRefV& u_pref,
         Eigen::Index steps, py::handle refill, Eigen::Index window) {
        static const VectorXd none;
        Run p{A,       b,      none,
              x0,      false,  options(every, max_abs, progress, steps, refill, window),
              nullptr, &u_pref};
        return simulate_one(ctrl, p, r, lower, upper, d, signals);
      },
      py::arg("ctrl"), py::arg("A"), py::arg("b"), py::arg("x0"), py::arg("r"), py::arg("lower"),
      py::arg("upper"), py::arg("d"), py::arg("record_every"), py::arg("max_abs"),
      py::arg("signals"), py::arg("progress") = nullptr, py::arg("u_pref") = VectorXd(),
      py::arg("steps") = -1, py::arg("refill") = py::none(), py::arg("window") = 0);
  m.def(
      "simulate_output_feedback",
      [](HOF& ctrl, const MatrixXd& A, const VectorXd& b, const VectorXd& c, const VectorXd& x0,
         const CRefV& r, const CRefV& lower, const CRefV& upper, const CRefV& d, bool allow_nmp,
         Eigen::Index every, double max_abs, const std::vector<std::string>& signals,
         const MatrixXd& A_m, const VectorXd& b_m, const VectorXd& c_m, Progress* progress,
         const CRefV& u_pref, Eigen::Index steps, py::handle refill, Eigen::Index window) {
        const tmrac::StateSpace modelled{A_m, b_m, c_m};
        Run p{A,
              b,
              c,
              x0,
              allow_nmp,
              options(every, max_abs, progress, steps, refill, window),
              A_m.size() ? &modelled : nullptr,
              &u_pref};
        return simulate_one(ctrl, p, r, lower, upper, d, signals);
      },
      py::arg("ctrl"), py::arg("A"), py::arg("b"), py::arg("c"), py::arg("x0"), py::arg("r"),
      py::arg("lower"), py::arg("upper"), py::arg("d"), py::arg("allow_nonminimum_phase"),
      py::arg("record_every"), py::arg("max_abs"), py::arg("signals"), py::arg("A_m"),
      py::arg("b_m"), py::arg("c_m"), py::arg("progress") = nullptr, py::arg("u_pref") = VectorXd(),
      py::arg("steps") = -1, py::arg("refill") = py::none(), py::arg("window") = 0);
  auto def_many = [&m](const char* name, auto fn) {
    m.def(name, fn, py::arg("ctrls"), py::arg("A"), py::arg("b"), py::arg("c"), py::arg("x0"),
          py::arg("r"), py::arg("lower"), py::arg("upper"), py::arg("d"), py::arg("signals"),
          py::arg("n_threads"), py::arg("allow_nonminimum_phase"), py::arg("max_abs"));
  };
  def_many("simulate_many_state_feedback", &simulate_many<HSF>);
  def_many("simulate_many_output_feedback", &simulate_many<HOF>);
  m.def("_empty", &pooled, py::arg("shape"),
        "An uninitialised float64 array from the pool of result memory.");
  m.def("reference_edges", &reference_edges, py::arg("ctrl"), py::arg("r"), py::arg("lower"),
        py::arg("upper"), py::arg("record_every"), py::arg("steps") = -1,
        "(xr_lower, xr_upper) of a state-feedback run, as simulate_state_feedback records them.");

  m.attr("MIMO_SIGNALS") = signal_names<tmrac::MimoRecord>();
  m.attr("MAX_INPUTS") = tmrac::box_qp_max_size;
  m.def(
      "box_qp",
      [](const MatrixXd& H, const VectorXd& f, const VectorXd& lower, const VectorXd& upper) {
        tmrac::detail::check_box_qp(H, f, lower, upper);
        tmrac::BoxQP<kDyn> qp(H.rows());
        VectorXd z(H.rows());
        qp.solve(H, f, lower, upper, z);
        return z;
      },
      py::arg("H"), py::arg("f"), py::arg("lower"), py::arg("upper"),
      "The minimiser of 0.5 z^T H z + f^T z over lower <= z <= upper (H symmetric PSD).");
  using BS = tmrac::BasisSpec;
  py::class_<BS>(m, "BasisSpec", "The C++ basis description (filled by tmrac.Basis).")
      .def(py::init<>())
      .def_readwrite("constant", &BS::constant)
      .def_readwrite("powers", &BS::powers)
      .def_readwrite("abs_powers", &BS::abs_powers)
      .def_readwrite("centers", &BS::centers)
      .def_readwrite("sigmas", &BS::sigmas);
  m.def(
      "evaluate_basis",
      [](const BS& spec, const tmrac::RowMatrix& x) {
        const tmrac::StandardBasis phi(spec, x.cols());
        tmrac::RowMatrix out(x.rows(), phi.size());
        for (Eigen::Index k = 0; k < x.rows(); ++k) {
          const VectorXd xk = x.row(k).transpose();
          VectorXd row(phi.size());
          phi.evaluate(xk, row);
          out.row(k) = row.transpose();
        }
        return out;
      },
      py::arg("spec"), py::arg("x"),
      "phi(x) for each row of x (checks the spec against x's width).");
  using MP = tmrac::MimoParameters;
  bind_parameters<MP>(m, "MimoParameters")
      .def_readwrite("tube", &MP::tube)
      .def_readwrite("lower", &MP::lower)
      .def_readwrite("upper", &MP::upper)
      .def_readwrite("box_lower", &MP::box_lower)
      .def_readwrite("box_upper", &MP::box_upper)
      .def_readwrite("Q", &MP::Q)
      .def_readwrite("R", &MP::R)
      .def_readwrite("B", &MP::B);
  py::class_<HMS> ms(m, "MimoStateFeedbackTMRAC");
  bind_common<VectorXd, MObj>(ms);
  properties<HMS>(ms, TMRAC_GET("inputs", c.inputs()), TMRAC_GET("basis_size", c.basis_size()),
                  TMRAC_GET("phi", c.phi()),
                  TMRAC_GET("_band", std::make_pair(VectorXd(c.lower()), VectorXd(c.upper()))),
                  TMRAC_GET("A_r", c.A_r()), TMRAC_GET("B_r", c.B_r()), TMRAC_GET("B", c.B()),
                  TMRAC_GET("P", c.P()), TMRAC_GET("R", c.R_weight()),
                  TMRAC_GET("qp_candidates", c.qp_candidates()), TMRAC_GET("xr", c.xr()),
                  TMRAC_GET("s", c.s()));
  ms.def(py::init([](const MatrixXd& A_r, const MatrixXd& B_r, const MP& p,
                     const tmrac::BasisSpec& basis) {
           const tmrac::StandardBasis phi = basis.size() ? tmrac::StandardBasis(basis, A_r.rows())
                                                         : tmrac::StandardBasis();
           return HMS(MSF<kDyn>(A_r, B_r, p, phi));
         }),
         py::arg("A_r"), py::arg("B_r"), py::arg("params"), py::arg("basis") = tmrac::BasisSpec())
      .def("step", &step_mimo, py::arg("x"), py::arg("r"), py::arg("out") = py::none(),
           "u for the measured state x and reference r (m entries); advances the controller.")
      .def("_get_state",
           [](const HMS& h) {
             const tmrac::MimoState s = h.visit([](const auto& c) { return c.state(); });
             return py::make_tuple(s.xr, s.theta_i, s.theta_c, s.u, s.lower, s.upper);
           })
      .def(
          "_set_state",
          [](HMS& h, const VectorXd& xr, const MatrixXd& theta_i, const MatrixXd& theta_c,
             const VectorXd& u, const VectorXd& lower, const VectorXd& upper) {
            const tmrac::MimoState s{xr, theta_i, theta_c, u, lower, upper};
            h.visit([&](auto& c) { c.set_state(s); });
          },
          py::arg("xr"), py::arg("theta_i"), py::arg("theta_c"), py::arg("u"), py::arg("lower"),
          py::arg("upper"));
  m.def("simulate_mimo", &simulate_mimo, py::arg("ctrl"), py::arg("A"), py::arg("B"), py::arg("x0"),
        py::arg("steps"), py::arg("r"), py::arg("lower"), py::arg("upper"), py::arg("d"),
        py::arg("record_every"), py::arg("max_abs"), py::arg("signals"),
        py::arg("progress") = nullptr, py::arg("u_pref") = tmrac::RowMatrix(),
        py::arg("W") = MatrixXd(), py::arg("basis") = tmrac::BasisSpec(), py::arg("substeps") = 10,
        py::arg("refill") = py::none(), py::arg("window") = 0);
  m.def("simulate_many_mimo", &simulate_many_mimo, py::arg("ctrls"), py::arg("A"), py::arg("B"),
        py::arg("x0"), py::arg("steps"), py::arg("r"), py::arg("lower"), py::arg("upper"),
        py::arg("d"), py::arg("signals"), py::arg("n_threads"), py::arg("max_abs"),
        py::arg("W") = std::vector<MatrixXd>(), py::arg("basis") = tmrac::BasisSpec(),
        py::arg("substeps") = 10);
}
