// The Python module `liebeam` (pybind11): configs, integrators and their
// state as NumPy arrays, and the static, modes and synth computations as
// dicts with the content of their JSON files. The README's "From Python"
// says how to use it; python/tests/ tests it.
//
// Data flow as in the CLI: a Config keeps its TOML text, source and
// overrides, and every computation reads it for its own use (make_integrator
// as `liebeam simulate`, static and modes as `liebeam static`/`modes`, synth
// as `liebeam synth`), so that the same input gives the same validation and
// the same messages. Bad input raises ValueError with the CLI's text; a step
// that does not converge raises liebeam.StepFailure (the state is that of
// the last converged step, as in C++).

#include <pybind11/functional.h>
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <cmath>
#include <ctime>
#include <filesystem>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "liebeam/config.hpp"
#include "liebeam/excitation.hpp"
#include "liebeam/integrator.hpp"
#include "liebeam/observer.hpp"
#include "liebeam/reports.hpp"
#include "liebeam/se3.hpp"
#include "liebeam/writers.hpp"

namespace py = pybind11;

namespace {

using liebeam::ConfigUse;
using liebeam::SimulationConfig;

/// The TOML text of one override value: Python bool, int, float, str, or a
/// list of them.
std::string toml_value(const py::handle& v) {
  if (py::isinstance<py::bool_>(v)) return v.cast<bool>() ? "true" : "false";
  if (py::isinstance<py::int_>(v)) return py::str(v).cast<std::string>();
  if (py::isinstance<py::float_>(v)) {
    const double x = v.cast<double>();
    if (!std::isfinite(x)) return std::isnan(x) ? "nan" : (x > 0 ? "inf" : "-inf");
    return py::repr(v).cast<std::string>();
  }
  if (py::isinstance<py::str>(v)) {
    std::string out = "\"";
    for (char c : v.cast<std::string>()) {
      if (c == '"' || c == '\\') out += '\\';
      if (c == '\n') {
        out += "\\n";
        continue;
      }
      out += c;
    }
    return out + "\"";
  }
  if (py::isinstance<py::sequence>(v)) {
    std::string out = "[";
    bool first = true;
    for (const py::handle& x : v.cast<py::sequence>()) {
      if (!first) out += ", ";
      out += toml_value(x);
      first = false;
    }
    return out + "]";
  }
  throw py::value_error("overrides: a value must be a bool, number, string or list, not " +
                        py::str(py::type::of(v)).cast<std::string>());
}

/// A config as the user gave it; read() validates it for one use.
struct Config {
  std::string text, source;
  std::vector<std::string> overrides;
  /// Replaced reference node poses (set_nodes), or none.
  std::optional<liebeam::ReferenceShape> nodes;

  SimulationConfig read(ConfigUse use) const {
    SimulationConfig cfg;
    try {
      cfg = liebeam::parse_config(text, source, overrides, use);
    } catch (const liebeam::ConfigError& e) {
      throw py::value_error(e.what());
    }
    if (nodes) {
      if (cfg.string) throw py::value_error(source + ": set_nodes: a [string] config has its own shape");
      cfg.model.reference = *nodes;
      cfg.initial.poses.clear();  // the reference, as when [initial] gives no poses
      try {
        cfg.model.validate();
      } catch (const std::invalid_argument& e) {
        throw py::value_error(source + ": " + e.what());
      }
    }
    return cfg;
  }
};

Config load_config(const std::string& path_or_text, const std::optional<py::dict>& overrides) {
  Config c;
  namespace fs = std::filesystem;
  std::error_code ec;
  const bool is_text = path_or_text.find('\n') != std::string::npos ||
                       path_or_text.find('=') != std::string::npos;
  if (!is_text || fs::is_regular_file(path_or_text, ec)) {
    try {
      c.text = liebeam::read_config_file(path_or_text);
    } catch (const liebeam::ConfigError& e) {
      throw py::value_error(e.what());
    }
    c.source = path_or_text;
  } else {
    c.text = path_or_text;
    c.source = "<config>";
  }
  if (overrides)
    for (const auto& [k, v] : *overrides) c.overrides.push_back(py::str(k).cast<std::string>() + "=" + toml_value(v));
  // Validated once here (as `liebeam static` reads it: no duration needed),
  // so that a bad key fails at load time.
  c.read(ConfigUse::kStatic);
  return c;
}

// ---------------------------------------------------------------- arrays

py::array_t<double> vectors(const std::vector<liebeam::Vector6>& v) {
  py::array_t<double> out({static_cast<py::ssize_t>(v.size()), py::ssize_t(6)});
  auto m = out.mutable_unchecked<2>();
  for (std::size_t a = 0; a < v.size(); ++a)
    for (int i = 0; i < 6; ++i) m(a, i) = v[a][i];
  return out;
}

py::array_t<double> vector6(const liebeam::Vector6& v) {
  py::array_t<double> out(6);
  for (int i = 0; i < 6; ++i) out.mutable_at(i) = v[i];
  return out;
}

/// JSON text → Python objects (json.loads), lists of numbers → NumPy arrays.
py::object from_json(const std::string& json) {
  py::object value = py::module_::import("json").attr("loads")(json);
  py::object np = py::module_::import("numpy");
  std::function<py::object(py::object)> convert = [&](py::object x) -> py::object {
    if (py::isinstance<py::dict>(x)) {
      py::dict out;
      for (const auto& [k, v] : x.cast<py::dict>()) out[k] = convert(py::reinterpret_borrow<py::object>(v));
      return out;
    }
    if (py::isinstance<py::list>(x)) {
      py::list l = x.cast<py::list>();
      bool numeric = l.size() > 0;
      for (const py::handle& e : l)
        if (!(py::isinstance<py::float_>(e) || (py::isinstance<py::int_>(e) && !py::isinstance<py::bool_>(e)) ||
              e.is_none() || py::isinstance<py::list>(e)))
          numeric = false;
      if (numeric) {
        try {
          py::object a = np.attr("array")(l, py::arg("dtype") = "float64");
          return a;
        } catch (const py::error_already_set&) {  // ragged: keep the list
        }
      }
      py::list out;
      for (const py::handle& e : l) out.append(convert(py::reinterpret_borrow<py::object>(e)));
      return out;
    }
    return x;
  };
  return convert(value);
}

// ---------------------------------------------------------------- integrator

py::object step_failure_type;  ///< liebeam.StepFailure

[[noreturn]] void raise_step_failure(const liebeam::StepFailure& f, double t) {
  py::object e = step_failure_type(f.what());
  e.attr("step") = f.step();
  e.attr("node") = f.status().worst_node;
  e.attr("residual") = f.status().max_residual;
  e.attr("t") = t;
  PyErr_SetObject(step_failure_type.ptr(), e.ptr());
  throw py::error_already_set();
}

/// An integrator of a config, with a [string] config's excitation (the
/// hammer, the driven force, the losses' loads) applied after every step as
/// `liebeam simulate` does.
class PyIntegrator {
 public:
  explicit PyIntegrator(const Config& config) : cfg_(config.read(ConfigUse::kSimulate)) {
    try {
      if (cfg_.audio) {
        string_ = std::make_unique<liebeam::NonlinearString>(liebeam::make_nonlinear_string(cfg_));
        cfg_.model = string_->model;
        cfg_.initial = string_->initial;
      }
      integrator_ = liebeam::make_integrator(cfg_.model, cfg_.initial, cfg_.integrator);
      if (string_) {
        driver_ = std::make_unique<liebeam::StringDriver>(*integrator_, *string_);
        driver_->begin(*integrator_, 0);
      }
    } catch (const std::invalid_argument& e) {
      throw py::value_error(config.source + ": " + e.what());
    } catch (const std::runtime_error& e) {  // an unreadable force file
      throw py::value_error(config.source + ": " + e.what());
    }
  }

  /// n steps in C++ (the GIL released).
  void step(long n) {
    if (n < 0) throw py::value_error("step: n = " + std::to_string(n) + " violates n >= 0");
    std::optional<liebeam::StepFailure> failure;
    {
      py::gil_scoped_release release;
      try {
        advance(n);
      } catch (const liebeam::StepFailure& f) {
        failure = f;
      }
    }
    if (failure) raise_step_failure(*failure, integrator_->time());
  }

  /// round(duration/dt) steps; observer(self) after every `every` steps.
  void run(double duration, const std::optional<py::function>& observer, long every, py::object self) {
    if (every < 1) throw py::value_error("run: every = " + std::to_string(every) + " violates every >= 1");
    long n = 0;
    try {
      n = liebeam::planned_steps(duration, cfg_.integrator.dt);
    } catch (const std::invalid_argument& e) {
      throw py::value_error(std::string("run: duration: ") + e.what());
    }
    for (long done = 0; done < n;) {
      const long chunk = observer ? std::min(every, n - done) : n - done;
      step(chunk);
      done += chunk;
      if (observer) (*observer)(self);
    }
  }

  /// n steps, the string's excitation after each (throws StepFailure).
  void advance(long n) {
    for (long k = 0; k < n; ++k) {
      integrator_->step();
      if (driver_) driver_->observe(*integrator_);
    }
  }

  liebeam::Integrator& integrator() { return *integrator_; }
  const SimulationConfig& config() const { return cfg_; }

  /// Integrator::checkpoint() and the string driver's state, as bytes.
  py::bytes checkpoint() {
    liebeam::detail::ByteWriter w, driver;
    w.put(integrator_->checkpoint());
    if (driver_) driver_->save_state(driver);
    w.put(driver.bytes());
    return py::bytes(w.bytes());
  }
  void resume(const std::string& bytes) {
    try {
      liebeam::detail::ByteReader in(bytes);
      std::string state, driver;
      in.get(&state);
      in.get(&driver);
      if (!in.done()) throw std::runtime_error("checkpoint: bytes after its end");
      integrator_->resume(state);
      if (driver_) {
        liebeam::detail::ByteReader d(driver);
        driver_->load_state(d);
      }
    } catch (const std::runtime_error& e) {
      throw py::value_error(std::string("resume: ") + e.what());
    }
  }

  py::array_t<double> positions() const {
    const auto& g = integrator_->poses();
    py::array_t<double> out({static_cast<py::ssize_t>(g.size()), py::ssize_t(3)});
    auto m = out.mutable_unchecked<2>();
    for (std::size_t a = 0; a < g.size(); ++a)
      for (int i = 0; i < 3; ++i) m(a, i) = g[a].r[i];
    return out;
  }
  py::array_t<double> rotations() const {
    const auto& g = integrator_->poses();
    py::array_t<double> out({static_cast<py::ssize_t>(g.size()), py::ssize_t(3), py::ssize_t(3)});
    auto m = out.mutable_unchecked<3>();
    for (std::size_t a = 0; a < g.size(); ++a)
      for (int i = 0; i < 3; ++i)
        for (int j = 0; j < 3; ++j) m(a, i, j) = g[a].R(i, j);
    return out;
  }
  /// Body momenta μ_a = m_a 𝕁 ξ_a (angular, linear).
  std::vector<liebeam::Vector6> momenta_vector() const {
    const liebeam::Discretisation& d = integrator_->discretisation();
    std::vector<liebeam::Vector6> mu = integrator_->twists();
    for (int a = 0; a < d.nodes(); ++a) mu[a] = d.node_length(a) * d.inertia().cwiseProduct(mu[a]);
    return mu;
  }
  std::vector<liebeam::Vector6> strains_vector() const {
    std::vector<liebeam::Vector6> eta;
    integrator_->discretisation().strains(integrator_->poses(), &eta);
    return eta;
  }
  std::vector<liebeam::Vector6> stresses_vector() const {
    const liebeam::Discretisation& d = integrator_->discretisation();
    std::vector<liebeam::Vector6> eta = strains_vector();
    for (int e = 0; e < d.elements(); ++e) eta[e] = d.stress(e, eta[e]);
    return eta;
  }

 private:
  SimulationConfig cfg_;
  std::unique_ptr<liebeam::NonlinearString> string_;
  std::unique_ptr<liebeam::Integrator> integrator_;
  std::unique_ptr<liebeam::StringDriver> driver_;
};

/// CPU seconds of n steps of a fresh integrator of `config` in a plain C++
/// loop (the baseline of bench/python_step_bench.py).
double cpp_loop_seconds(const Config& config, long n) {
  PyIntegrator integ(config);
  py::gil_scoped_release release;
  const std::clock_t start = std::clock();
  integ.advance(n);
  return static_cast<double>(std::clock() - start) / CLOCKS_PER_SEC;
}

// ---------------------------------------------------------------- computations

py::object static_equilibrium(const Config& config) {
  const SimulationConfig cfg = config.read(ConfigUse::kStatic);
  liebeam::StaticResult result;
  const std::clock_t start = std::clock();
  try {
    result = liebeam::solve_static(cfg.model, cfg.statics, cfg.initial.poses);
  } catch (const std::invalid_argument& e) {
    throw py::value_error(config.source + ": " + e.what());
  }
  const double seconds = static_cast<double>(std::clock() - start) / CLOCKS_PER_SEC;
  return from_json(liebeam::static_json(cfg.model, cfg.statics, result, seconds));
}

py::object modes(const Config& config, int count) {
  const SimulationConfig cfg = config.read(ConfigUse::kStatic);
  liebeam::ModesResult result;
  try {
    result = liebeam::config_modes(cfg, count);
  } catch (const std::invalid_argument& e) {
    throw py::value_error(config.source + ": " + e.what());
  }
  return from_json(liebeam::modes_json(cfg.model, cfg.integrator.map, result,
                                       cfg.string ? &*cfg.string : nullptr));
}

py::object synth(const Config& config) {
  const SimulationConfig cfg = config.read(ConfigUse::kSynth);
  liebeam::SynthesisResult r;
  liebeam::ModalBasis basis;
  double scale = 1;
  try {
    basis = liebeam::modal_basis(cfg);
    liebeam::ModalSynthesizer synthesizer(basis, *cfg.excitation, *cfg.audio);
    py::gil_scoped_release release;
    r = synthesizer.run();
  } catch (const std::invalid_argument& e) {
    throw py::value_error(config.source + ": " + e.what());
  } catch (const std::runtime_error& e) {  // force file, unstable equilibrium
    throw py::value_error(config.source + ": " + e.what());
  }
  for (const auto& c : r.channels)
    for (double x : c)
      if (!std::isfinite(x)) throw std::runtime_error("synthesis produced a non-finite sample");
  try {
    scale = liebeam::wav_scale(r.channels, *cfg.audio);
  } catch (const std::runtime_error&) {  // a 24-bit file would clip: no file here
  }
  py::dict out = from_json(liebeam::synth_json(basis, r, *cfg.excitation, cfg.losses, *cfg.audio,
                                               cfg.model.elements(), cfg.integrator.map, scale));
  const py::ssize_t channels = static_cast<py::ssize_t>(r.channels.size());
  const py::ssize_t samples = channels ? static_cast<py::ssize_t>(r.channels[0].size()) : 0;
  py::array_t<double> sound({channels, samples});
  auto m = sound.mutable_unchecked<2>();
  for (py::ssize_t c = 0; c < channels; ++c)
    for (py::ssize_t k = 0; k < samples; ++k) m(c, k) = r.channels[c][k];
  out["channels_data"] = sound;
  return out;
}

}  // namespace

PYBIND11_MODULE(liebeam, m) {
  m.doc() = "liebeam: geometrically exact beams and strings on SE(3) (C++ library bindings)";

  step_failure_type = py::reinterpret_borrow<py::object>(
      PyErr_NewExceptionWithDoc("liebeam.StepFailure",
                                "A time step that did not converge: attributes step, node, "
                                "residual, t. The integrator keeps its last converged state.",
                                PyExc_RuntimeError, nullptr));
  m.attr("StepFailure") = step_failure_type;
  py::register_exception_translator([](std::exception_ptr p) {
    try {
      if (p) std::rethrow_exception(p);
    } catch (const liebeam::ConfigError& e) {
      PyErr_SetString(PyExc_ValueError, e.what());
    }
  });

  m.def("examples", &liebeam::example_names, "Names of the built-in example configs.");
  m.def(
      "example",
      [](const std::string& name) {
        try {
          return liebeam::example_config(name);
        } catch (const liebeam::ConfigError& e) {
          throw py::value_error(e.what());
        }
      },
      py::arg("name"), "The TOML text of a built-in example (as `liebeam example NAME`).");

  py::class_<Config>(m, "Config", "A config: TOML text (or file) with overrides, validated as the CLI does.")
      .def_readonly("source", &Config::source)
      .def_readonly("text", &Config::text)
      .def_readonly("overrides", &Config::overrides)
      .def(
          "set_nodes",
          [](Config& c, py::array_t<double, py::array::c_style | py::array::forcecast> positions,
             std::optional<py::array_t<double, py::array::c_style | py::array::forcecast>> rotations) {
            if (positions.ndim() != 2 || positions.shape(1) != 3)
              throw py::value_error("set_nodes: positions must be (N+1) x 3");
            const py::ssize_t n = positions.shape(0);
            if (rotations && (rotations->ndim() != 3 || rotations->shape(0) != n ||
                              rotations->shape(1) != 3 || rotations->shape(2) != 3))
              throw py::value_error("set_nodes: rotations must be (N+1) x 3 x 3 like positions");
            std::vector<liebeam::Se3> poses(n);
            auto p = positions.unchecked<2>();
            for (py::ssize_t a = 0; a < n; ++a) {
              liebeam::Matrix3 R = liebeam::Matrix3::Identity();
              if (rotations) {
                auto q = rotations->unchecked<3>();
                for (int i = 0; i < 3; ++i)
                  for (int j = 0; j < 3; ++j) R(i, j) = q(a, i, j);
              }
              poses[a] = liebeam::Se3(R, liebeam::Vector3(p(a, 0), p(a, 1), p(a, 2)));
            }
            liebeam::ReferenceShape shape = liebeam::ReferenceShape::from_poses(std::move(poses));
            try {
              shape.validate();
            } catch (const std::invalid_argument& e) {
              throw py::value_error(std::string("set_nodes: ") + e.what());
            }
            c.nodes = std::move(shape);
            c.read(ConfigUse::kStatic);
          },
          py::arg("positions"), py::arg("rotations") = py::none(),
          "Replaces the reference shape by these node poses (positions (N+1)x3, frames "
          "(N+1)x3x3, identity if None); the beam starts from them at rest unless [initial] "
          "sets velocities.")
      .def_property_readonly("dt", [](const Config& c) { return c.read(ConfigUse::kSimulate).integrator.dt; })
      .def_property_readonly("duration", [](const Config& c) { return c.read(ConfigUse::kSimulate).duration; })
      .def_property_readonly("elements", [](const Config& c) { return c.read(ConfigUse::kStatic).model.elements(); })
      .def("__repr__", [](const Config& c) {
        return "<liebeam.Config " + c.source + (c.overrides.empty() ? "" : " with " + std::to_string(c.overrides.size()) + " overrides") + ">";
      });

  m.def("load_config", &load_config, py::arg("path_or_toml"), py::arg("overrides") = py::none(),
        "A config from a file path or TOML text, with overrides {\"key.path\": value} applied "
        "on top (as `--set key.path=value`). Raises ValueError with the CLI's message.");

  py::class_<PyIntegrator>(m, "Integrator", "A time integrator of a config (make_integrator).")
      .def("step", &PyIntegrator::step, py::arg("n") = 1,
           "Advances n steps (in C++, without the GIL). Raises StepFailure.")
      .def(
          "run",
          [](py::object self, double duration, std::optional<py::function> observer, long every) {
            self.cast<PyIntegrator&>().run(duration, observer, every, self);
          },
          py::arg("duration"), py::arg("observer") = py::none(), py::arg("every") = 1,
          "round(duration/dt) steps; observer(integrator) after every `every` steps.")
      .def_property_readonly("time", [](PyIntegrator& i) { return i.integrator().time(); })
      .def_property_readonly("steps", [](PyIntegrator& i) { return i.integrator().steps(); })
      .def_property_readonly("dt", [](PyIntegrator& i) { return i.integrator().options().dt; })
      .def_property_readonly("scheme", [](PyIntegrator& i) { return std::string(liebeam::to_string(i.integrator().options().scheme)); })
      .def_property_readonly("nodes", [](PyIntegrator& i) { return i.integrator().discretisation().nodes(); })
      .def("checkpoint", &PyIntegrator::checkpoint,
           "The whole state as bytes (the scheme's and the string's excitation): resume() of "
           "them continues bit for bit as this integrator does from here.")
      .def("resume", &PyIntegrator::resume, py::arg("state"),
           "Continues from checkpoint() bytes of an integrator of the same config. Raises "
           "ValueError for another config's or cut bytes.")
      .def("positions", &PyIntegrator::positions, "Node positions r_a, (N+1) x 3 [m].")
      .def("rotations", &PyIntegrator::rotations, "Node frames R_a, (N+1) x 3 x 3.")
      .def("twists", [](PyIntegrator& i) { return vectors(i.integrator().twists()); },
           "Body velocities ξ_a = (ω, v), (N+1) x 6.")
      .def("momenta", [](PyIntegrator& i) { return vectors(i.momenta_vector()); },
           "Body momenta μ_a = m_a 𝕁 ξ_a (angular, linear), (N+1) x 6.")
      .def("strains", [](PyIntegrator& i) { return vectors(i.strains_vector()); },
           "Discrete strains η_e (curvature-torsion, then axial-shear), N x 6.")
      .def("stresses", [](PyIntegrator& i) { return vectors(i.stresses_vector()); },
           "Stresses λ_e = ℂ(η_e − η0_e) (moments, then forces; body frame), N x 6.")
      .def(
          "write_vtp",
          [](PyIntegrator& i, const std::string& path) {
            try {
              liebeam::write_text_file(path, liebeam::vtp_frame(i.integrator()));
            } catch (const std::runtime_error& e) {
              throw py::value_error(e.what());
            }
          },
          py::arg("path"),
          "Writes the current state as one ParaView/VTK frame (.vtp: node frames and velocities, "
          "element strains and stresses), as simulate's [output] vtk does.")
      .def("momentum", [](PyIntegrator& i) { return vector6(i.integrator().diagnostics().momentum); },
           "Spatial momentum map (angular about the origin, linear), 6.")
      .def(
          "energy",
          [](PyIntegrator& i) {
            const liebeam::Diagnostics d = i.integrator().diagnostics();
            py::dict out;
            out["kinetic"] = d.kinetic;
            out["potential"] = d.potential;
            out["external_work"] = d.external_work;
            out["dissipated"] = d.dissipated;
            out["total"] = d.total();
            return out;
          },
          "Energies [J]: kinetic, potential, external_work, dissipated, and total = kinetic + "
          "potential + dissipated − external_work (conserved).");

  m.def(
      "make_integrator", [](const Config& c) { return std::make_unique<PyIntegrator>(c); },
      py::arg("config"), "The integrator of a config, read as `liebeam simulate` reads it.");
  m.def("static", &static_equilibrium, py::arg("config"),
        "The static equilibrium (`liebeam static`): a dict with static.json's content.");
  m.def("modes", &modes, py::arg("config"), py::arg("count") = 20,
        "The lowest `count` modes (all if <= 0) about the equilibrium (`liebeam modes`): modes.json's content.");
  m.def("synth", &synth, py::arg("config"),
        "Modal synthesis (`liebeam synth`): synth.json's content and channels_data, channels x samples.");
  m.def("_cpp_loop_seconds", &cpp_loop_seconds, py::arg("config"), py::arg("n"),
        "CPU seconds of n steps in a C++ loop (the baseline of the overhead bench).");
}
