#include "liebeam/integrator.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <sstream>

#include "integrators/energy_momentum_scheme.hpp"
#include "integrators/explicit_scheme.hpp"
#include "integrators/implicit_scheme.hpp"

namespace liebeam {

const char* to_string(Scheme s) {
  switch (s) {
    case Scheme::kExplicit: return "explicit";
    case Scheme::kImplicit: return "implicit";
    case Scheme::kEnergyMomentum: return "energy-momentum";
  }
  return "?";
}

bool parse_scheme(const std::string& s, Scheme* out) {
  for (Scheme k : {Scheme::kExplicit, Scheme::kImplicit, Scheme::kEnergyMomentum})
    if (s == to_string(k)) {
      *out = k;
      return true;
    }
  return false;
}

const char* to_string(NonlinearSolver s) {
  return s == NonlinearSolver::kCeres ? "ceres" : "newton";
}

bool parse_solver(const std::string& s, NonlinearSolver* out) {
  for (NonlinearSolver k : {NonlinearSolver::kNewton, NonlinearSolver::kCeres})
    if (s == to_string(k)) {
      *out = k;
      return true;
    }
  return false;
}

void IntegratorOptions::validate() const {
  auto fail = [](const std::string& m) { throw std::invalid_argument(m); };
  std::ostringstream os;
  if (!(std::isfinite(dt) && dt > 0)) {
    os << "dt = " << dt << " violates dt > 0";
    fail(os.str());
  }
  if (!(std::isfinite(tolerance) && tolerance > 0 && tolerance < 1)) {
    os << "tolerance = " << tolerance << " violates 0 < tolerance < 1";
    fail(os.str());
  }
  if (max_iterations < 1) {
    os << "max_iterations = " << max_iterations << " violates max_iterations >= 1";
    fail(os.str());
  }
  if (max_subdivisions < 0 || max_subdivisions > 30) {
    os << "max_subdivisions = " << max_subdivisions << " violates 0 <= max_subdivisions <= 30";
    fail(os.str());
  }
  if (threads < 1) {
    os << "threads = " << threads << " violates threads >= 1";
    fail(os.str());
  }
}

namespace {
std::string failure_message(long step, const StepStatus& s) {
  std::ostringstream os;
  os.precision(3);
  os << "step " << step << (s.non_finite ? " left a non-finite state" : " did not converge");
  if (!s.message.empty()) os << ": " << s.message;
  return os.str();
}
}  // namespace

StepFailure::StepFailure(long step, StepStatus status)
    : std::runtime_error(failure_message(step, status)), step_(step), status_(std::move(status)) {}

Integrator::Integrator(Discretisation disc, IntegratorOptions options)
    : disc_(std::move(disc)), options_(options) {}

namespace {
/// Folds the status of a sub-step into that of the whole step.
void merge(StepStatus* total, const StepStatus& s) {
  total->max_iterations = std::max(total->max_iterations, s.max_iterations);
  total->iterations += s.iterations;
  total->subdivisions += s.subdivisions;
  total->jacobian_evaluations += s.jacobian_evaluations;
  total->solve_seconds += s.solve_seconds;
  if (!(s.max_residual <= total->max_residual)) {
    total->max_residual = s.max_residual;
    total->worst_node = s.worst_node;
  }
}
}  // namespace

StepStatus Integrator::subdivide(double h, int depth) {
  StepStatus total;
  total.subdivisions = 1;
  const double half = 0.5 * h;
  for (int k = 0; k < 2; ++k) {
    StepStatus s = do_step(half);
    if (!s.converged && depth > 1) {
      s = subdivide(half, depth - 1);  // its message is complete
    } else if (!s.converged) {
      std::ostringstream os;
      os.precision(4);
      os << s.message << "; subdivided down to dt = " << half << " s at t = " << time()
         << " s (max_subdivisions = " << options_.max_subdivisions << ") without convergence";
      s.message = os.str();
    }
    if (!s.converged) {
      merge(&total, s);
      total.converged = false;
      total.message = s.message;
      return total;
    }
    sub_time_ += half;
    merge(&total, s);
  }
  return total;
}

void Integrator::check_state(StepStatus* s) const {
  // x·0 is 0 for finite x and NaN otherwise: one pass without branches; the
  // culprit is looked for only when the sum says there is one.
  const std::vector<Se3>& g = poses();
  const std::vector<Vector6>& xi = twists();
  double probe = 0;
  for (std::size_t a = 0; a < g.size(); ++a)
    probe += (g[a].R.sum() + g[a].r.sum() + xi[a].sum()) * 0.0;
  if (probe == 0) return;
  for (std::size_t a = 0; a < g.size(); ++a) {
    const char* what = !g[a].r.allFinite()   ? "position r"
                       : !g[a].R.allFinite() ? "rotation R"
                       : !xi[a].allFinite()  ? "twist ξ"
                                             : nullptr;
    if (!what) continue;
    std::ostringstream os;
    os.precision(4);
    os << "the " << what << " of node " << a << " is not finite after the step to t = "
       << time() + options_.dt << " s (the state is left as the step made it)";
    s->converged = false;
    s->non_finite = true;
    s->worst_node = static_cast<int>(a);
    s->message = os.str();
    throw StepFailure(steps_, std::move(*s));
  }
}

const StepStatus& Integrator::step() {
  StepStatus s = do_step(options_.dt);
  if (!s.converged && options_.max_subdivisions > 0 && supports_subdivision()) {
    save_state();
    StepStatus sub = subdivide(options_.dt, options_.max_subdivisions);
    sub_time_ = 0;
    if (!sub.converged) {
      restore_state();
      std::ostringstream os;
      os.precision(4);
      os << sub.message << "; try integrator.dt below " << options_.dt * std::ldexp(1.0, -options_.max_subdivisions)
         << " s or a larger max_subdivisions";
      sub.message = os.str();
      throw StepFailure(steps_, std::move(sub));
    }
    s = std::move(sub);
  }
  if (!s.converged) throw StepFailure(steps_, std::move(s));
  check_state(&s);
  ++steps_;
  last_status_ = std::move(s);
  return last_status_;
}

namespace {
constexpr const char* kCheckpointMagic = "liebeam-integrator-state-1";

/// "energy-momentum/cayley": whose state a checkpoint is.
std::string state_tag(const IntegratorOptions& o) {
  return std::string(to_string(o.scheme)) + "/" + to_string(o.map);
}
}  // namespace

std::string Integrator::checkpoint() {
  detail::ByteWriter out;
  out.put(std::string(kCheckpointMagic));
  out.put(state_tag(options_));
  out.put(static_cast<std::int64_t>(disc_.nodes()));
  out.put(static_cast<std::int64_t>(steps_));
  std::vector<Vector3> loads;
  for (const Load& l : disc_.model().loads) loads.push_back(l.vector);
  out.put(loads);
  write_state(out);
  forget_solver_state();  // as a resumed run starts: without a kept Jacobian
  return out.bytes();
}

void Integrator::resume(std::string_view bytes) {
  detail::ByteReader in(bytes);
  std::string magic, scheme;
  in.get(&magic);
  if (magic != kCheckpointMagic) throw std::runtime_error("checkpoint: not an integrator state");
  in.get(&scheme);
  const std::string mine = state_tag(options_);
  if (scheme != mine)
    throw std::runtime_error("checkpoint: a state of the " + scheme + " scheme, not of " + mine);
  std::int64_t nodes = 0, steps = 0;
  in.get(&nodes);
  in.get(&steps);
  if (nodes != disc_.nodes())
    throw std::runtime_error("checkpoint: " + std::to_string(nodes) + " nodes, the model has " +
                             std::to_string(disc_.nodes()));
  std::vector<Vector3> loads;
  in.get(&loads);
  if (loads.size() != disc_.model().loads.size())
    throw std::runtime_error("checkpoint: " + std::to_string(loads.size()) + " loads, the model has " +
                             std::to_string(disc_.model().loads.size()));
  for (std::size_t i = 0; i < loads.size(); ++i) disc_.set_load_vector(static_cast<int>(i), loads[i]);
  steps_ = steps;
  sub_time_ = 0;
  read_state(in);
  if (!in.done()) throw std::runtime_error("checkpoint: bytes left after the integrator state");
}

void Integrator::set_load_vector(int index, const Vector3& vector) {
  disc_.set_load_vector(index, vector);
  refresh_loads();
}

void Integrator::set_load_vectors(int first, std::span<const Vector3> vectors) {
  for (std::size_t i = 0; i < vectors.size(); ++i)
    disc_.set_load_vector(first + static_cast<int>(i), vectors[i]);
  refresh_loads();
}

namespace {
struct StableEstimate {
  double dt;
  const char* branch;
};

StableEstimate explicit_stable_estimate(const BeamModel& model) {
  double ell = model.reference.element_lengths.front();
  for (double l : model.reference.element_lengths) ell = std::min(ell, l);
  const Vector6& c = model.properties.stiffness;  // GJ, EI2, EI3, EA, GA2, GA3
  const Vector6& m = model.properties.inertia;    // ρJ1, ρJ2, ρJ3, ρA, ρA, ρA
  const double l2 = ell * ell;
  struct Branch {
    const char* name;
    double omega2;
    double tau;
  };
  // Kelvin–Voigt retardation time of each branch (the largest of its components).
  const Vector6& tau = model.damping.kelvin_voigt;
  const Branch branches[] = {
      {"axial", 4 * c[3] / (m[3] * l2), tau[3]},
      {"torsion", 4 * c[0] / (m[0] * l2), tau[0]},
      // rotation about E2 couples with shear along E3 (GA3), and vice versa
      {"shear-rotation (E2)", 4 * c[5] / (m[3] * l2) + 4 * c[1] / (m[1] * l2) + c[5] / m[1],
       std::max(tau[5], tau[1])},
      {"shear-rotation (E3)", 4 * c[4] / (m[3] * l2) + 4 * c[2] / (m[2] * l2) + c[4] / m[2],
       std::max(tau[4], tau[2])},
  };
  // Undamped: Δt ≤ 2/ω. With the explicit viscous stress (2.3 of
  // explicit_scheme.hpp) a mode obeys z² − (2 − ω²Δt² − τω²Δt)z + 1 − τω²Δt = 0,
  // stable for ω²Δt² + 2τω²Δt ≤ 4: Δt ≤ √(τ² + 4/ω²) − τ. (Mass-proportional
  // damping is taken at the midpoint: no limit.)
  StableEstimate best{std::numeric_limits<double>::infinity(), branches[0].name};
  for (const Branch& b : branches) {
    const double h2 = 4 / b.omega2;  // (2/ω)²; the root without cancellation
    const double dt = h2 / (std::sqrt(b.tau * b.tau + h2) + b.tau);
    if (dt < best.dt) best = {dt, b.name};
  }
  return best;
}
}  // namespace

double stable_time_step(const BeamModel& model) {
  model.validate();
  return explicit_stable_estimate(model).dt;
}

std::unique_ptr<Integrator> make_integrator(const BeamModel& model,
                                            const InitialConditions& initial,
                                            const IntegratorOptions& options) {
  options.validate();
  Discretisation disc(model, options.map);  // validates the model
  if (options.scheme == Scheme::kExplicit && !options.allow_unstable_time_step) {
    const StableEstimate est = explicit_stable_estimate(model);
    if (options.dt > est.dt) {
      std::ostringstream os;
      os.precision(4);
      os << "dt = " << options.dt << " s exceeds the explicit scheme's stable estimate "
         << est.dt << " s (" << est.branch
         << " branch); lower dt or set integrator.allow_unstable_time_step = true";
      throw std::invalid_argument(os.str());
    }
  }
  switch (options.scheme) {
    case Scheme::kImplicit:
      return make_implicit_scheme(std::move(disc), initial, options);
    case Scheme::kEnergyMomentum:
      return make_energy_momentum_scheme(std::move(disc), initial, options);
    case Scheme::kExplicit:
      break;
  }
  return with_retraction(options.map, [&](auto m) -> std::unique_ptr<Integrator> {
    using Map = decltype(m);
    return std::make_unique<ExplicitScheme<Map>>(std::move(disc), initial, options);
  });
}

}  // namespace liebeam
