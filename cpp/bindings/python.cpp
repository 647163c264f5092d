// The private module tmrac._core: the dynamic-size instantiations, bound thinly.
#include <pybind11/eigen.h>
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <optional>

#include "tmrac/tmrac.hpp"

namespace py = pybind11;
using Eigen::MatrixXd;
using Eigen::VectorXd;
using CRefV = Eigen::Ref<const VectorXd>;

namespace {

using SF = tmrac::StateFeedbackTMRAC<Eigen::Dynamic>;

py::array_t<double> rows(Eigen::Index steps, Eigen::Index cols) {
  return py::array_t<double>({static_cast<py::ssize_t>(steps), static_cast<py::ssize_t>(cols)});
}

Eigen::Map<tmrac::RowMatrix> map(py::array_t<double>& a) {
  return {a.mutable_data(), a.shape(0), a.shape(1)};
}

Eigen::Map<VectorXd> map_vec(py::array_t<double>& a) { return {a.mutable_data(), a.shape(0)}; }

py::dict simulate_state_feedback(SF& ctrl, const MatrixXd& A, const VectorXd& b,
                                 const VectorXd& x0, const CRefV& r, const CRefV& lower,
                                 const CRefV& upper, const CRefV& d) {
  tmrac::LinearPlant<Eigen::Dynamic> plant(A, b, ctrl.dt(), x0);
  const Eigen::Index steps = r.size(), n = ctrl.order();
  py::dict out;
  auto mat = [&](const char* name, Eigen::Index cols) {
    auto a = rows(steps, cols);
    out[name] = a;
    return a;
  };
  auto vec = [&](const char* name) {
    py::array_t<double> a(static_cast<py::ssize_t>(steps));
    out[name] = a;
    return a;
  };
  auto x = mat("x", n), xr = mat("xr", n), e = mat("e", n), lo = mat("xr_lower", n),
       hi = mat("xr_upper", n), omega = mat("omega", n + 1), theta = mat("theta", n + 1);
  auto u = vec("u"), ua = vec("ua"), uc = vec("uc"), S = vec("S"), theta_c = vec("theta_c");
  tmrac::StateFeedbackRecord rec{map(x),     map(xr),    map(e),       map(lo),
                                 map(hi),    map(omega), map(theta),   map_vec(u),
                                 map_vec(ua), map_vec(uc), map_vec(S), map_vec(theta_c)};
  {
    py::gil_scoped_release release;
    tmrac::simulate(plant, ctrl, r, lower, upper, d, rec);
  }
  return out;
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
      [](const MatrixXd& A, const VectorXd& b) { tmrac::ReferenceModel(A, b); }, py::arg("A"),
      py::arg("b"));

  py::enum_<tmrac::StepStatus>(m, "StepStatus")
      .value("ok", tmrac::StepStatus::ok)
      .value("invalid_input", tmrac::StepStatus::invalid_input)
      .value("invalid_output", tmrac::StepStatus::invalid_output);

  py::class_<SF>(m, "StateFeedbackTMRAC")
      .def(py::init([](const MatrixXd& A_r, const VectorXd& b_r, double dt,
                       std::optional<std::pair<double, double>> tube, const MatrixXd& Q,
                       const MatrixXd& gamma_i, const MatrixXd& gamma_p, double gamma_c,
                       double eps, int sign, const VectorXd& theta0, double theta_c0,
                       const VectorXd& xr0) {
             tmrac::StateFeedbackParameters p;
             p.dt = dt;
             p.tube = tube.has_value();
             if (tube) p.band = {tube->first, tube->second};
             p.Q = Q;
             p.gamma_i = gamma_i;
             p.gamma_p = gamma_p;
             p.gamma_c = gamma_c;
             p.eps = eps;
             p.sign = sign;
             p.theta0 = theta0;
             p.theta_c0 = theta_c0;
             p.xr0 = xr0;
             return SF(tmrac::ReferenceModel(A_r, b_r), p);
           }),
           py::arg("A_r"), py::arg("b_r"), py::arg("dt"), py::arg("tube"), py::arg("Q"),
           py::arg("gamma_i"), py::arg("gamma_p"), py::arg("gamma_c"), py::arg("eps"),
           py::arg("sign"), py::arg("theta0"), py::arg("theta_c0"), py::arg("xr0"))
      .def(
          "step",
          [](SF& c, const CRefV& x, double r) {
            if (x.size() != c.order()) {
              throw tmrac::InvalidParameter(
                  "x", "expected " + std::to_string(c.order()) + " entries, got " +
                           std::to_string(x.size()));
            }
            return c.step(x, r);
          },
          py::arg("x"), py::arg("r"))
      .def("reset", &SF::reset)
      .def("_set_band", &SF::set_band, py::arg("lower"), py::arg("upper"))
      .def_property_readonly("order", &SF::order)
      .def_property_readonly("dt", &SF::dt)
      .def_property_readonly("tube_enabled", &SF::tube_enabled)
      .def_property_readonly("_band",
                             [](const SF& c) { return py::make_tuple(c.band().lower, c.band().upper); })
      .def_property_readonly("sign", &SF::sign)
      .def_property_readonly("eps", &SF::eps)
      .def_property_readonly("P", &SF::P)
      .def_property_readonly("A_r", [](const SF& c) { return c.reference().A; })
      .def_property_readonly("b_r", [](const SF& c) { return c.reference().b; })
      .def_property_readonly("Phi_r", [](const SF& c) { return MatrixXd(c.reference_discrete().Phi()); })
      .def_property_readonly("Gamma_r", [](const SF& c) { return VectorXd(c.reference_discrete().Gamma()); })
      .def_property_readonly("status", &SF::status)
      .def_property_readonly("e", [](const SF& c) { return VectorXd(c.e()); })
      .def_property_readonly("xr", [](const SF& c) { return VectorXd(c.xr()); })
      .def_property_readonly("S", &SF::S)
      .def_property_readonly("omega", [](const SF& c) { return VectorXd(c.omega()); })
      .def_property_readonly("eta", [](const SF& c) { return VectorXd(c.eta()); })
      .def_property_readonly("theta", [](const SF& c) { return VectorXd(c.theta()); })
      .def_property_readonly("theta_c", &SF::theta_c)
      .def_property_readonly("v", &SF::v)
      .def_property_readonly("ua", &SF::ua)
      .def_property_readonly("uc", &SF::uc)
      .def_property_readonly("u", &SF::u)
      .def_property_readonly("xr_state", [](const SF& c) { return VectorXd(c.xr_state()); })
      .def_property_readonly("theta_i_state", [](const SF& c) { return VectorXd(c.theta_i_state()); })
      .def_property_readonly("theta_c_state", &SF::theta_c_state);

  m.def("simulate_state_feedback", &simulate_state_feedback, py::arg("ctrl"), py::arg("A"),
        py::arg("b"), py::arg("x0"), py::arg("r"), py::arg("lower"), py::arg("upper"),
        py::arg("d"));
}
