// The generic tmrac FMU (FMI 2.0 co-simulation): one binary for every exported controller. It
// reads the controller's configuration from resources/tmrac_fmu.txt (written by
// tmrac.fmu.export; the format is described there) and runs the controller through the C API
// of tmrac.h.
//
// Semantics (SPEC §5): the master sets the inputs at t_k and calls doStep(t_k, H); the outputs
// then hold u_k, the control computed from those inputs, to be applied on [t_k, t_k + h). A
// step H = K h steps the controller K times with the inputs held (the outputs: the last one's
// u); any other H is fmi2Error with the reason logged. Before the first doStep (after
// initialisation) the outputs are u = 0, u_c = 0, status = 0: no sample has been taken yet.
//
// Value references (fixed, the same in modelDescription.xml): Real inputs x_i / y at 10000 + i,
// r_j at 20000 + j, tube_lower_j at 30000 + j, tube_upper_j at 40000 + j; Real outputs u_j at
// 50000 + j, u_c_j at 60000 + j; Integer output status at 1 (i, j from 0). Parameters: listed
// in the configuration with their value references (100000 + k).
#include <charconv>
#include <cmath>
#include <cstring>
#include <fstream>
#include <map>
#include <memory>
#include <sstream>
#include <string>
#include <system_error>
#include <tuple>
#include <vector>

#include "fmi2_abi.h"
#include "tmrac/tmrac.h"

namespace {

// 2 added the basis (version 1 files, without one, read the same).
constexpr int kFormatVersion = 2;
constexpr const char* kConfigFile = "tmrac_fmu.txt";

constexpr fmi2ValueReference kStatusVr = 1;
constexpr fmi2ValueReference kInputX = 10000, kInputR = 20000, kInputLower = 30000,
                             kInputUpper = 40000, kOutputU = 50000, kOutputUc = 60000,
                             kBlock = 10000;

// A saved FMU state: a flat array of doubles (serialised as its bytes).
constexpr double kStateMagic = 7.0e7 + 2.0;  // "tmrac FMU state, format 2"

enum class Mode { instantiated, initialization, stepping, terminated };

//! The configuration: named arrays of numbers and the parameters that expose their entries.
struct Config {
  std::string guid;
  int kind = -1, n = 0, m = 0, nr = 0;
  std::map<std::string, std::vector<double>> arrays;
  struct Param {
    char type;  // 'r' Real, 'i' Integer, 'b' Boolean
    std::string array;
    std::size_t index;
  };
  std::map<fmi2ValueReference, Param> params;

  const std::vector<double>* find(const std::string& key) const {
    const auto it = arrays.find(key);
    return it == arrays.end() ? nullptr : &it->second;
  }
};

//! The shortest text that reads back as v (std::to_string has six fixed decimals).
std::string num(double v) {
  char buf[32];
  const auto r = std::to_chars(buf, buf + sizeof buf, v);
  return std::string(buf, r.ptr);
}

bool parse_double(const std::string& s, double& v) {
  const char* end = s.data() + s.size();
  const auto [ptr, ec] = std::from_chars(s.data(), end, v);  // locale-independent
  return ec == std::errc() && ptr == end;
}

//! Parses the configuration; "" on success, else what is wrong (with the line).
std::string parse_config(std::istream& in, Config& cfg) {
  std::string line;
  int no = 0;
  bool header = false;
  while (std::getline(in, line)) {
    ++no;
    const auto hash = line.find('#');
    if (hash != std::string::npos) line.erase(hash);
    std::istringstream ls(line);
    std::string word;
    if (!(ls >> word)) continue;
    const std::string where = std::string(kConfigFile) + " line " + std::to_string(no) + ": ";
    if (!header) {
      int version = 0;
      if (word != "tmrac-fmu" || !(ls >> version)) {
        return where + "not a tmrac FMU configuration (expected 'tmrac-fmu <version>')";
      }
      if (version < 1 || version > kFormatVersion) {
        return where + "format version " + std::to_string(version) +
               ", this FMU binary reads 1 to " + std::to_string(kFormatVersion) +
               " (export it again with this tmrac)";
      }
      header = true;
      continue;
    }
    if (word == "guid") {
      if (!(ls >> cfg.guid)) return where + "guid without a value";
    } else if (word == "kind") {
      std::string k;
      ls >> k;
      cfg.kind = k == "state"    ? TMRAC_STATE_FEEDBACK
                 : k == "output" ? TMRAC_OUTPUT_FEEDBACK
                 : k == "mimo"   ? TMRAC_MIMO_STATE_FEEDBACK
                                 : -1;
      if (cfg.kind < 0) return where + "unknown kind '" + k + "'";
    } else if (word == "sizes") {
      if (!(ls >> cfg.n >> cfg.m >> cfg.nr) || cfg.n < 1 || cfg.m < 1 || cfg.nr < 1) {
        return where + "expected 'sizes <n> <m> <nr>' of positive integers";
      }
    } else if (word == "array") {
      std::string name;
      std::size_t count = 0;
      if (!(ls >> name >> count)) return where + "expected 'array <name> <count> <values>'";
      std::vector<double> values(count);
      std::string tok;
      for (std::size_t i = 0; i < count; ++i) {
        if (!(ls >> tok) || !parse_double(tok, values[i])) {
          return where + "array " + name + ": entry " + std::to_string(i) +
                 " missing or not a number";
        }
      }
      if (ls >> tok)
        return where + "array " + name + ": more than " + std::to_string(count) + " values";
      cfg.arrays[name] = std::move(values);
    } else if (word == "param") {
      std::string type, name;
      fmi2ValueReference vr = 0;
      std::size_t index = 0;
      if (!(ls >> type >> vr >> name >> index) ||
          (type != "real" && type != "integer" && type != "boolean")) {
        return where + "expected 'param <real|integer|boolean> <vr> <array> <index>'";
      }
      cfg.params[vr] = Config::Param{type[0], name, index};
    } else {
      return where + "unknown entry '" + word + "'";
    }
  }
  if (!header) return std::string(kConfigFile) + ": empty";
  if (cfg.kind < 0) return std::string(kConfigFile) + ": no 'kind'";
  if (cfg.n < 1) return std::string(kConfigFile) + ": no 'sizes'";
  for (const auto& [vr, p] : cfg.params) {
    const auto* a = cfg.find(p.array);
    if (a == nullptr || p.index >= a->size()) {
      return std::string(kConfigFile) + ": parameter " + std::to_string(vr) + " refers to " +
             p.array + "[" + std::to_string(p.index) + "], which does not exist";
    }
  }
  return "";
}

//! The local path of a file:// URI (percent-decoded); "" if it is not one.
std::string uri_to_path(const char* uri) {
  if (uri == nullptr) return "";
  std::string s(uri);
  if (s.rfind("file:", 0) != 0) return s.find("://") == std::string::npos ? s : "";
  s.erase(0, 5);
  if (s.rfind("///", 0) == 0) {
    s.erase(0, 2);
  } else if (s.rfind("//localhost/", 0) == 0) {
    s.erase(0, 11);
  } else if (s.rfind("//", 0) == 0) {
    return "";  // a remote host
  }
  std::string out;
  for (std::size_t i = 0; i < s.size(); ++i) {
    if (s[i] == '%' && i + 2 < s.size()) {
      int v = 0;
      const auto r = std::from_chars(s.data() + i + 1, s.data() + i + 3, v, 16);
      if (r.ec == std::errc() && r.ptr == s.data() + i + 3) {
        out += static_cast<char>(v);
        i += 2;
        continue;
      }
    }
    out += s[i];
  }
  return out;
}

struct Instance {
  std::string name;
  fmi2CallbackLogger logger = nullptr;
  fmi2ComponentEnvironment env = nullptr;
  bool logging = false;
  Config start, cfg;  // as read (fmi2Reset returns to it), and with the parameters set
  Mode mode = Mode::instantiated;
  double t0 = 0.0, h = 0.0, time = 0.0;
  long long steps = 0;
  int nx = 0, m = 0;
  bool tube = false;
  std::vector<double> x, r, lower, upper;  // the inputs
  std::vector<double> u, uc;               // the outputs
  int status = 0;
  tmrac_controller* ctrl = nullptr;

  ~Instance() { tmrac_destroy(ctrl); }

  void log(fmi2Status s, const char* category, const std::string& message) const {
    if (logger == nullptr || (s == fmi2OK && !logging)) return;
    std::string text;  // the logger takes a format string: a literal % is %%
    for (char ch : message) text += ch == '%' ? std::string("%%") : std::string(1, ch);
    logger(env, name.c_str(), s, category, text.c_str());
  }
  fmi2Status error(const std::string& message) const {
    log(fmi2Error, "logStatusError", message);
    return fmi2Error;
  }
  fmi2Status warning(const std::string& message) const {
    log(fmi2Warning, "logStatusWarning", message);
    return fmi2Warning;
  }

  //! The inputs and outputs at their start values (instantiation and fmi2Reset).
  void start_values() {
    cfg = start;
    const auto get = [&](const char* key, int count, double fill) {
      const auto* a = cfg.find(key);
      return a && a->size() == static_cast<std::size_t>(count) ? *a
                                                               : std::vector<double>(count, fill);
    };
    x = get("start_x", nx, 0.0);
    r = get("start_r", m, 0.0);
    lower = get("tube_lower", m, -1.0);
    upper = get("tube_upper", m, 1.0);
    u.assign(m, 0.0);
    uc.assign(m, 0.0);
    status = 0;
    steps = 0;
    time = t0 = 0.0;
    tmrac_destroy(ctrl);
    ctrl = nullptr;
    mode = Mode::instantiated;
  }

  //! The input or output behind vr, or nullptr.
  double* signal(fmi2ValueReference vr) {
    const fmi2ValueReference block = vr / kBlock * kBlock, i = vr - block;
    const auto at = [&](std::vector<double>& v) -> double* {
      return i < v.size() ? &v[i] : nullptr;
    };
    switch (block) {
      case kInputX: return at(x);
      case kInputR: return at(r);
      case kInputLower: return tube ? at(lower) : nullptr;
      case kInputUpper: return tube ? at(upper) : nullptr;
      case kOutputU: return at(u);
      case kOutputUc: return at(uc);
      default: return nullptr;
    }
  }

  const Config::Param* param(fmi2ValueReference vr, char type) const {
    const auto it = cfg.params.find(vr);
    return it != cfg.params.end() && it->second.type == type ? &it->second : nullptr;
  }
  double& param_value(const Config::Param& p) { return cfg.arrays[p.array][p.index]; }

  fmi2Status set_param(fmi2ValueReference vr, char type, double v) {
    const Config::Param* p = param(vr, type);
    if (p == nullptr)
      return error("no parameter of this type with value reference " + std::to_string(vr));
    if (mode != Mode::instantiated && mode != Mode::initialization) {
      return error("parameter " + p->array + "[" + std::to_string(p->index) +
                   "] is fixed: it can be set only before fmi2ExitInitializationMode");
    }
    param_value(*p) = v;
    return fmi2OK;
  }

  //! Builds the controller from the configuration, the parameters and the band inputs.
  fmi2Status build() {
    tmrac_parameters p;
    tmrac_parameters_init(&p);
    p.kind = cfg.kind, p.n = cfg.n, p.m = cfg.m, p.nr = cfg.nr;
    const auto ptr = [&](const char* key) -> const double* {
      const auto* a = cfg.find(key);
      return a ? a->data() : nullptr;
    };
    const auto num = [&](const char* key, double fallback) {
      const auto* a = cfg.find(key);
      return a && !a->empty() ? (*a)[0] : fallback;
    };
    const auto integer = [&](const char* key, int fallback) {
      return static_cast<int>(std::lround(num(key, fallback)));
    };
    p.A_r = ptr("A_r"), p.B_r = ptr("B_r"), p.c_r = ptr("c_r"), p.lambda = ptr("lambda");
    p.dt = num("dt", 0.0);
    p.gamma_i = ptr("gamma_i"), p.gamma_p = ptr("gamma_p");
    p.tube = tube ? 1 : 0;
    p.tube_lower = lower.data(), p.tube_upper = upper.data();
    p.gamma_c = num("gamma_c", p.gamma_c), p.eps = num("eps", p.eps);
    std::vector<int> sign;
    if (const auto* s = cfg.find("sign")) {
      for (double v : *s) sign.push_back(static_cast<int>(std::lround(v)));
      p.sign = sign.data();
    }
    p.theta0 = ptr("theta0");
    p.theta_c0 = num("theta_c0", 0.0);
    p.parametrization = integer("parametrization", 1);
    p.sigma = num("sigma", 0.0), p.sigma0 = num("sigma0", 0.0), p.M0 = num("M0", 0.0);
    p.nu = num("nu", 0.0), p.dead_zone = num("dead_zone", 0.0);
    p.theta_max = num("theta_max", p.theta_max);
    p.theta_box_lower = ptr("theta_box_lower"), p.theta_box_upper = ptr("theta_box_upper");
    p.u_max = ptr("u_max");
    p.hedge = integer("hedge", 1);
    p.Q = ptr("Q"), p.B = ptr("B"), p.xr0 = ptr("xr0");
    p.R = ptr("R"), p.R_rate = ptr("R_rate"), p.W = ptr("W");
    p.u_pref_nearest_zero = integer("u_pref_nearest_zero", 0);
    p.u_pref = ptr("u_pref");
    p.u_bound = num("u_bound", p.u_bound);
    // The basis: "basis" holds (constant, monomials, rbfs), the exponents are integers.
    std::vector<int> powers, abs_powers;
    if (const auto* b = cfg.find("basis")) {
      if (b->size() != 3) {
        return error(std::string(kConfigFile) + ": array basis has " + std::to_string(b->size()) +
                     " entries, expected 3 (constant, monomials, rbfs)");
      }
      for (double v : *b) {
        if (!(v >= 0.0 && v <= 1e6 && v == std::floor(v))) {
          return error(std::string(kConfigFile) +
                       ": array basis: counts must be integers in "
                       "0..10^6, got " +
                       ::num(v));
        }
      }
      p.basis.constant = static_cast<int>((*b)[0]);
      p.basis.monomials = static_cast<int>((*b)[1]);
      p.basis.rbfs = static_cast<int>((*b)[2]);
      for (const auto& [key, out, field] :
           {std::tuple{"basis_powers", &powers, &p.basis.powers},
            std::tuple{"basis_abs_powers", &abs_powers, &p.basis.abs_powers}}) {
        const auto* a = cfg.find(key);
        if (a == nullptr) continue;
        for (double v : *a) {
          if (!(std::abs(v) <= 1e6 && v == std::floor(v))) {
            return error(std::string(kConfigFile) + ": array " + key +
                         ": exponents must be integers, got " + ::num(v));
          }
          out->push_back(static_cast<int>(v));
        }
        *field = out->data();
      }
      p.basis.centers = ptr("basis_centers"), p.basis.sigmas = ptr("basis_sigmas");
    }
    const int q = (p.basis.constant ? 1 : 0) + p.basis.monomials + p.basis.rbfs;
    // Sizes the C API reads blindly: checked here, by name.
    const int np = cfg.kind == TMRAC_OUTPUT_FEEDBACK
                       ? 2 * cfg.n
                       : (cfg.kind == TMRAC_STATE_FEEDBACK ? cfg.n + 1 : cfg.n + q + cfg.m);
    const int n = cfg.n, m = cfg.m, nr = cfg.nr;
    const struct {
      const char* key;
      long size;
    } sizes[] = {{"A_r", nr * nr},
                 {"B_r", nr * m},
                 {"c_r", nr},
                 {"lambda", n},
                 {"gamma_i", np * np},
                 {"gamma_p", np * np},
                 {"sign", m},
                 {"theta0", np * m},
                 {"theta_box_lower", np * m},
                 {"theta_box_upper", np * m},
                 {"u_max", m},
                 {"Q", n * n},
                 {"B", n * m},
                 {"xr0", nr},
                 {"R", m * m},
                 {"R_rate", m * m},
                 {"W", m * m},
                 {"u_pref", m},
                 {"basis_powers", static_cast<long>(p.basis.monomials) * n},
                 {"basis_abs_powers", static_cast<long>(p.basis.monomials) * n},
                 {"basis_centers", static_cast<long>(p.basis.rbfs) * n},
                 {"basis_sigmas", p.basis.rbfs}};
    for (const auto& s : sizes) {
      const auto* a = cfg.find(s.key);
      if (a && static_cast<long>(a->size()) != s.size) {
        return error(std::string(kConfigFile) + ": array " + s.key + " has " +
                     std::to_string(a->size()) + " entries, expected " + std::to_string(s.size));
      }
    }
    tmrac_controller* c = nullptr;
    if (tmrac_create(&p, &c) != TMRAC_OK) {
      return error(std::string("the controller cannot be built: ") + tmrac_last_error());
    }
    tmrac_destroy(ctrl);
    ctrl = c;
    h = p.dt;
    return fmi2OK;
  }

  //! [magic, kind, n, m, nr, state size, time, steps, status, u, u_c, x, r, lower, upper,
  //! controller state]
  std::vector<double> snapshot() const {
    const std::size_t ns = tmrac_state_size(ctrl);
    std::vector<double> s = {kStateMagic,
                             static_cast<double>(cfg.kind),
                             static_cast<double>(cfg.n),
                             static_cast<double>(cfg.m),
                             static_cast<double>(cfg.nr),
                             static_cast<double>(ns),
                             time,
                             static_cast<double>(steps),
                             static_cast<double>(status)};
    for (const auto* v : {&u, &uc, &x, &r, &lower, &upper}) s.insert(s.end(), v->begin(), v->end());
    const std::size_t at = s.size();
    s.resize(at + ns);
    tmrac_get_state(ctrl, s.data() + at, ns);
    return s;
  }

  fmi2Status restore(const std::vector<double>& s) {
    const std::size_t ns = tmrac_state_size(ctrl);
    const std::size_t want = 9 + 2 * static_cast<std::size_t>(m) + static_cast<std::size_t>(nx) +
                             3 * static_cast<std::size_t>(m) + ns;
    if (s.size() != want || s[0] != kStateMagic || s[1] != cfg.kind || s[2] != cfg.n ||
        s[3] != cfg.m || s[4] != cfg.nr || s[5] != static_cast<double>(ns)) {
      return error("fmi2SetFMUstate: the state was saved from an FMU of another kind or size");
    }
    const double* p = s.data() + 9 + 2 * m + nx + 3 * m;
    if (tmrac_set_state(ctrl, p, ns) != TMRAC_OK) {
      return error(std::string("fmi2SetFMUstate: ") + tmrac_last_error());
    }
    time = s[6];
    steps = static_cast<long long>(s[7]);
    status = static_cast<int>(s[8]);
    const double* q = s.data() + 9;
    for (auto* v : {&u, &uc, &x, &r, &lower, &upper}) {
      std::copy(q, q + v->size(), v->begin());
      q += v->size();
    }
    mode = Mode::stepping;
    return fmi2OK;
  }
};

Instance* as_instance(fmi2Component c) { return static_cast<Instance*>(c); }

struct Snapshot {
  std::vector<double> data;
};

//! Runs f on the instance, catching every exception (none may cross the FMI boundary).
template <class F>
fmi2Status guarded(fmi2Component c, const char* where, F&& f) noexcept {
  if (c == nullptr) return fmi2Error;
  Instance* inst = as_instance(c);
  try {
    return f(*inst);
  } catch (const std::exception& e) {
    try {
      return inst->error(std::string(where) + ": " + e.what());
    } catch (...) {
      return fmi2Error;
    }
  } catch (...) {
    return fmi2Error;
  }
}

}  // namespace

extern "C" {

TMRAC_FMI2_EXPORT const char* fmi2GetTypesPlatform(void) { return "default"; }
TMRAC_FMI2_EXPORT const char* fmi2GetVersion(void) { return "2.0"; }

TMRAC_FMI2_EXPORT fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn, size_t,
                                                 const fmi2String[]) {
  return guarded(c, "fmi2SetDebugLogging", [&](Instance& inst) {
    inst.logging = loggingOn != fmi2False;
    return fmi2OK;
  });
}

TMRAC_FMI2_EXPORT fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType,
                                                fmi2String fmuGUID, fmi2String fmuResourceLocation,
                                                const fmi2CallbackFunctions* functions, fmi2Boolean,
                                                fmi2Boolean loggingOn) {
  try {
    auto inst = std::make_unique<Instance>();
    inst->name = instanceName ? instanceName : "tmrac";
    if (functions) inst->logger = functions->logger, inst->env = functions->componentEnvironment;
    inst->logging = loggingOn != fmi2False;
    if (fmuType != fmi2CoSimulation) {
      inst->error("this FMU supports co-simulation only");
      return nullptr;
    }
    const std::string dir = uri_to_path(fmuResourceLocation);
    if (dir.empty()) {
      inst->error(std::string("fmuResourceLocation is not a local file URI: ") +
                  (fmuResourceLocation ? fmuResourceLocation : "(null)"));
      return nullptr;
    }
    const std::string path = dir + (dir.back() == '/' ? "" : "/") + kConfigFile;
    std::ifstream in(path);
    if (!in) {
      inst->error("cannot read " + path);
      return nullptr;
    }
    const std::string why = parse_config(in, inst->start);
    if (!why.empty()) {
      inst->error(why);
      return nullptr;
    }
    if (fmuGUID == nullptr || inst->start.guid != fmuGUID) {
      inst->error("GUID " + std::string(fmuGUID ? fmuGUID : "(null)") +
                  " does not match the configuration's " + inst->start.guid);
      return nullptr;
    }
    const Config& cfg = inst->start;
    inst->nx = cfg.kind == TMRAC_OUTPUT_FEEDBACK ? 1 : cfg.n;
    inst->m = cfg.m;
    const auto* tube = cfg.find("tube");
    inst->tube = tube && !tube->empty() && (*tube)[0] != 0.0;
    inst->start_values();
    inst->log(fmi2OK, "logAll", "instantiated from " + path);
    return inst.release();
  } catch (...) {
    return nullptr;
  }
}

TMRAC_FMI2_EXPORT void fmi2FreeInstance(fmi2Component c) { delete as_instance(c); }

TMRAC_FMI2_EXPORT fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean, fmi2Real,
                                                 fmi2Real startTime, fmi2Boolean, fmi2Real) {
  return guarded(c, "fmi2SetupExperiment", [&](Instance& inst) {
    if (inst.mode != Mode::instantiated)
      return inst.error("fmi2SetupExperiment: only after fmi2Instantiate");
    inst.t0 = inst.time = startTime;
    return fmi2OK;
  });
}

TMRAC_FMI2_EXPORT fmi2Status fmi2EnterInitializationMode(fmi2Component c) {
  return guarded(c, "fmi2EnterInitializationMode", [&](Instance& inst) {
    if (inst.mode != Mode::instantiated) {
      return inst.error("fmi2EnterInitializationMode: only after fmi2Instantiate or fmi2Reset");
    }
    inst.mode = Mode::initialization;
    return fmi2OK;
  });
}

TMRAC_FMI2_EXPORT fmi2Status fmi2ExitInitializationMode(fmi2Component c) {
  return guarded(c, "fmi2ExitInitializationMode", [&](Instance& inst) {
    if (inst.mode != Mode::initialization) {
      return inst.error("fmi2ExitInitializationMode: not in initialization mode");
    }
    const fmi2Status s = inst.build();
    if (s != fmi2OK) return s;
    inst.mode = Mode::stepping;
    inst.steps = 0;
    inst.time = inst.t0;
    std::fill(inst.u.begin(), inst.u.end(), 0.0);
    std::fill(inst.uc.begin(), inst.uc.end(), 0.0);
    inst.status = 0;
    return fmi2OK;
  });
}

TMRAC_FMI2_EXPORT fmi2Status fmi2Terminate(fmi2Component c) {
  return guarded(c, "fmi2Terminate", [&](Instance& inst) {
    inst.mode = Mode::terminated;
    return fmi2OK;
  });
}

TMRAC_FMI2_EXPORT fmi2Status fmi2Reset(fmi2Component c) {
  return guarded(c, "fmi2Reset", [&](Instance& inst) {
    inst.start_values();
    return fmi2OK;
  });
}

TMRAC_FMI2_EXPORT fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                         fmi2Real value[]) {
  return guarded(c, "fmi2GetReal", [&](Instance& inst) {
    for (size_t k = 0; k < nvr; ++k) {
      if (const double* v = inst.signal(vr[k])) {
        value[k] = *v;
      } else if (const auto* p = inst.param(vr[k], 'r')) {
        value[k] = inst.param_value(*p);
      } else {
        return inst.error("fmi2GetReal: no Real variable with value reference " +
                          std::to_string(vr[k]));
      }
    }
    return fmi2OK;
  });
}

TMRAC_FMI2_EXPORT fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[],
                                            size_t nvr, fmi2Integer value[]) {
  return guarded(c, "fmi2GetInteger", [&](Instance& inst) {
    for (size_t k = 0; k < nvr; ++k) {
      if (vr[k] == kStatusVr) {
        value[k] = inst.status;
      } else if (const auto* p = inst.param(vr[k], 'i')) {
        value[k] = static_cast<fmi2Integer>(std::lround(inst.param_value(*p)));
      } else {
        return inst.error("fmi2GetInteger: no Integer variable with value reference " +
                          std::to_string(vr[k]));
      }
    }
    return fmi2OK;
  });
}

TMRAC_FMI2_EXPORT fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[],
                                            size_t nvr, fmi2Boolean value[]) {
  return guarded(c, "fmi2GetBoolean", [&](Instance& inst) {
    for (size_t k = 0; k < nvr; ++k) {
      const auto* p = inst.param(vr[k], 'b');
      if (p == nullptr) {
        return inst.error("fmi2GetBoolean: no Boolean variable with value reference " +
                          std::to_string(vr[k]));
      }
      value[k] = inst.param_value(*p) != 0.0 ? fmi2True : fmi2False;
    }
    return fmi2OK;
  });
}

TMRAC_FMI2_EXPORT fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference[], size_t nvr,
                                           fmi2String[]) {
  return guarded(c, "fmi2GetString", [&](Instance& inst) {
    return nvr == 0 ? fmi2OK : inst.error("fmi2GetString: this FMU has no String variables");
  });
}

TMRAC_FMI2_EXPORT fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                         const fmi2Real value[]) {
  return guarded(c, "fmi2SetReal", [&](Instance& inst) {
    for (size_t k = 0; k < nvr; ++k) {
      const fmi2ValueReference block = vr[k] / kBlock * kBlock;
      double* v = inst.signal(vr[k]);
      if (v != nullptr && block != kOutputU && block != kOutputUc) {
        *v = value[k];
        continue;
      }
      if (v != nullptr)
        return inst.error("fmi2SetReal: value reference " + std::to_string(vr[k]) +
                          " is an output");
      const fmi2Status s = inst.set_param(vr[k], 'r', value[k]);
      if (s != fmi2OK) return s;
    }
    return fmi2OK;
  });
}

TMRAC_FMI2_EXPORT fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[],
                                            size_t nvr, const fmi2Integer value[]) {
  return guarded(c, "fmi2SetInteger", [&](Instance& inst) {
    for (size_t k = 0; k < nvr; ++k) {
      if (vr[k] == kStatusVr) return inst.error("fmi2SetInteger: status is an output");
      const fmi2Status s = inst.set_param(vr[k], 'i', value[k]);
      if (s != fmi2OK) return s;
    }
    return fmi2OK;
  });
}

TMRAC_FMI2_EXPORT fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[],
                                            size_t nvr, const fmi2Boolean value[]) {
  return guarded(c, "fmi2SetBoolean", [&](Instance& inst) {
    for (size_t k = 0; k < nvr; ++k) {
      const fmi2Status s = inst.set_param(vr[k], 'b', value[k] != fmi2False ? 1.0 : 0.0);
      if (s != fmi2OK) return s;
    }
    return fmi2OK;
  });
}

TMRAC_FMI2_EXPORT fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference[], size_t nvr,
                                           const fmi2String[]) {
  return guarded(c, "fmi2SetString", [&](Instance& inst) {
    return nvr == 0 ? fmi2OK : inst.error("fmi2SetString: this FMU has no String variables");
  });
}

TMRAC_FMI2_EXPORT fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate* FMUstate) {
  return guarded(c, "fmi2GetFMUstate", [&](Instance& inst) {
    if (FMUstate == nullptr) return inst.error("fmi2GetFMUstate: FMUstate is NULL");
    if (inst.ctrl == nullptr) {
      return inst.error("fmi2GetFMUstate: the state exists from fmi2ExitInitializationMode on");
    }
    auto* snap = static_cast<Snapshot*>(*FMUstate);
    if (snap == nullptr) {
      snap = new Snapshot;
      *FMUstate = snap;
    }
    snap->data = inst.snapshot();
    return fmi2OK;
  });
}

TMRAC_FMI2_EXPORT fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate FMUstate) {
  return guarded(c, "fmi2SetFMUstate", [&](Instance& inst) {
    if (FMUstate == nullptr) return inst.error("fmi2SetFMUstate: FMUstate is NULL");
    if (inst.ctrl == nullptr) {
      return inst.error("fmi2SetFMUstate: only after fmi2ExitInitializationMode");
    }
    return inst.restore(static_cast<const Snapshot*>(FMUstate)->data);
  });
}

TMRAC_FMI2_EXPORT fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate* FMUstate) {
  return guarded(c, "fmi2FreeFMUstate", [&](Instance&) {
    if (FMUstate != nullptr) {
      delete static_cast<Snapshot*>(*FMUstate);
      *FMUstate = nullptr;
    }
    return fmi2OK;
  });
}

TMRAC_FMI2_EXPORT fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate FMUstate,
                                                        size_t* size) {
  return guarded(c, "fmi2SerializedFMUstateSize", [&](Instance& inst) {
    if (FMUstate == nullptr || size == nullptr)
      return inst.error("fmi2SerializedFMUstateSize: NULL argument");
    *size = static_cast<const Snapshot*>(FMUstate)->data.size() * sizeof(double);
    return fmi2OK;
  });
}

TMRAC_FMI2_EXPORT fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate FMUstate,
                                                   fmi2Byte serializedState[], size_t size) {
  return guarded(c, "fmi2SerializeFMUstate", [&](Instance& inst) {
    if (FMUstate == nullptr || serializedState == nullptr)
      return inst.error("fmi2SerializeFMUstate: NULL argument");
    const auto& data = static_cast<const Snapshot*>(FMUstate)->data;
    if (size != data.size() * sizeof(double)) {
      return inst.error("fmi2SerializeFMUstate: size " + std::to_string(size) +
                        ", the state needs " + std::to_string(data.size() * sizeof(double)) +
                        " bytes");
    }
    std::memcpy(serializedState, data.data(), size);
    return fmi2OK;
  });
}

TMRAC_FMI2_EXPORT fmi2Status fmi2DeSerializeFMUstate(fmi2Component c,
                                                     const fmi2Byte serializedState[], size_t size,
                                                     fmi2FMUstate* FMUstate) {
  return guarded(c, "fmi2DeSerializeFMUstate", [&](Instance& inst) {
    if (serializedState == nullptr || FMUstate == nullptr)
      return inst.error("fmi2DeSerializeFMUstate: NULL argument");
    double magic = 0.0;
    if (size % sizeof(double) != 0 || size < sizeof(double) ||
        (std::memcpy(&magic, serializedState, sizeof(double)), magic != kStateMagic)) {
      return inst.error("fmi2DeSerializeFMUstate: not a state serialised by this FMU");
    }
    auto snap = std::make_unique<Snapshot>();
    snap->data.resize(size / sizeof(double));
    std::memcpy(snap->data.data(), serializedState, size);
    delete static_cast<Snapshot*>(*FMUstate);
    *FMUstate = snap.release();
    return fmi2OK;
  });
}

TMRAC_FMI2_EXPORT fmi2Status fmi2GetDirectionalDerivative(fmi2Component c,
                                                          const fmi2ValueReference[], size_t,
                                                          const fmi2ValueReference[], size_t,
                                                          const fmi2Real[], fmi2Real[]) {
  return guarded(c, "fmi2GetDirectionalDerivative", [&](Instance& inst) {
    return inst.error(
        "fmi2GetDirectionalDerivative: not provided (providesDirectionalDerivative = false)");
  });
}

TMRAC_FMI2_EXPORT fmi2Status fmi2SetRealInputDerivatives(fmi2Component c,
                                                         const fmi2ValueReference[], size_t,
                                                         const fmi2Integer[], const fmi2Real[]) {
  return guarded(c, "fmi2SetRealInputDerivatives", [&](Instance& inst) {
    return inst.error("fmi2SetRealInputDerivatives: the inputs are held over a step "
                      "(canInterpolateInputs = false)");
  });
}

TMRAC_FMI2_EXPORT fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c,
                                                          const fmi2ValueReference[], size_t,
                                                          const fmi2Integer[], fmi2Real[]) {
  return guarded(c, "fmi2GetRealOutputDerivatives", [&](Instance& inst) {
    return inst.error("fmi2GetRealOutputDerivatives: not provided (maxOutputDerivativeOrder = 0)");
  });
}

TMRAC_FMI2_EXPORT fmi2Status fmi2DoStep(fmi2Component c, fmi2Real currentCommunicationPoint,
                                        fmi2Real communicationStepSize, fmi2Boolean) {
  return guarded(c, "fmi2DoStep", [&](Instance& inst) {
    if (inst.mode != Mode::stepping) {
      return inst.error(
          "fmi2DoStep: only after fmi2ExitInitializationMode and before fmi2Terminate");
    }
    const double h = inst.h, H = communicationStepSize;
    const double steps = std::round(H / h);
    // A step of K h up to the rounding of the master's time arithmetic (1e-6 h: 1 ns at 1 ms).
    if (!(steps >= 1.0) || !(std::abs(H - steps * h) <= 1e-6 * h) || steps > 1e9) {
      return inst.error(
          "fmi2DoStep: communication step " + num(H) +
          " s is not a positive integer multiple of the controller step h = " + num(h) + " s");
    }
    // A skipped or repeated step is off by h; a master's accumulated rounding, by far less.
    if (!(std::abs(currentCommunicationPoint - inst.time) <= 0.25 * h)) {
      return inst.error("fmi2DoStep: at t = " + num(currentCommunicationPoint) +
                        " s, but the controller is at t = " + num(inst.time) +
                        " s (a step was skipped or repeated)");
    }
    fmi2Status result = fmi2OK;
    if (inst.tube && tmrac_set_band(inst.ctrl, inst.lower.data(), inst.upper.data()) != TMRAC_OK) {
      result = inst.warning(std::string("fmi2DoStep: band refused (") + tmrac_last_error() +
                            "); the previous band is used");
    }
    const long long K = static_cast<long long>(steps);
    int worst = 0;
    for (long long k = 0; k < K; ++k) {
      int s = 0;
      tmrac_step(inst.ctrl, inst.x.data(), inst.r.data(), inst.u.data(), &s);
      if (worst == 0) worst = s;  // the first sample that was not ok, if any
    }
    tmrac_last_uc(inst.ctrl, inst.uc.data());
    inst.status = worst;
    inst.steps += K;
    inst.time = inst.t0 + static_cast<double>(inst.steps) * h;
    if (worst == TMRAC_STEP_INVALID_INPUT || worst == TMRAC_STEP_INVALID_OUTPUT) {
      result = inst.warning(
          "fmi2DoStep at t = " + num(currentCommunicationPoint) + " s: sample refused (" +
          (worst == TMRAC_STEP_INVALID_INPUT ? "non-finite input" : "non-finite control") +
          "); u holds the last good value, the controller's state is untouched");
    } else if (worst == TMRAC_STEP_CONTROL_LOST) {
      result = inst.warning("fmi2DoStep at t = " + num(currentCommunicationPoint) +
                            " s: control lost (the command exceeds the actuator limit by more "
                            "than 50 u_max)");
    }
    return result;
  });
}

TMRAC_FMI2_EXPORT fmi2Status fmi2CancelStep(fmi2Component c) {
  return guarded(c, "fmi2CancelStep", [&](Instance& inst) {
    return inst.error("fmi2CancelStep: doStep never returns fmi2Pending");
  });
}

TMRAC_FMI2_EXPORT fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s,
                                           fmi2Status* value) {
  return guarded(c, "fmi2GetStatus", [&](Instance& inst) {
    if (s != fmi2DoStepStatus || value == nullptr) return fmi2Discard;
    *value = fmi2OK;
    return inst.mode == Mode::stepping ? fmi2OK : fmi2Discard;
  });
}

TMRAC_FMI2_EXPORT fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s,
                                               fmi2Real* value) {
  return guarded(c, "fmi2GetRealStatus", [&](Instance& inst) {
    if (s != fmi2LastSuccessfulTime || value == nullptr) return fmi2Discard;
    *value = inst.time;
    return fmi2OK;
  });
}

TMRAC_FMI2_EXPORT fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind,
                                                  fmi2Integer*) {
  return guarded(c, "fmi2GetIntegerStatus", [&](Instance&) { return fmi2Discard; });
}

TMRAC_FMI2_EXPORT fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s,
                                                  fmi2Boolean* value) {
  return guarded(c, "fmi2GetBooleanStatus", [&](Instance&) {
    if (s != fmi2Terminated || value == nullptr) return fmi2Discard;
    *value = fmi2False;
    return fmi2OK;
  });
}

TMRAC_FMI2_EXPORT fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind,
                                                 fmi2String*) {
  return guarded(c, "fmi2GetStringStatus", [&](Instance&) { return fmi2Discard; });
}

}  // extern "C"
