// The piano C4 string of testing/nonlinear_string.hpp: its config, modes and
// run loop, compiled once for the string validations.

#include "testing/nonlinear_string.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <numbers>
#include <stdexcept>
#include <string>
#include <vector>

namespace liebeam::testing {

std::string piano_c4_toml(int elements, double tension) {
  const double mu = 6.3387e-3, rho = 7850, T = 670, E = 2e11;
  const double A = mu / rho, alpha = T / (E * A);
  char buf[512];
  std::snprintf(buf, sizeof buf,
                "[string]\nlength = 0.62\nelements = %d\ndiameter = %.17g\ndensity = %.17g\n"
                "young = 2.0e11\npoisson = 0.3\nshear_coefficient = 0.8864\ntension = %.17g\n",
                elements, 2 * std::sqrt(A / std::numbers::pi), rho * (1 + alpha), tension);
  return buf;
}

std::vector<Vector6> TestString::twists(const std::vector<double>& amplitudes) const {
  std::vector<Vector6> xi(config.model.nodes(), Vector6::Zero());
  for (std::size_t i = 0; i < amplitudes.size(); ++i) {
    const Mode& m = transverse.at(i);
    double peak = 0;
    for (const Vector6& s : m.shape) peak = std::max(peak, std::abs(s[4]));
    for (std::size_t a = 0; a < xi.size(); ++a)
      xi[a] += amplitudes[i] * m.omega / peak * m.shape[a];
  }
  return xi;
}

TestString piano_c4(int elements, RetractionKind map, int transverse_count) {
  TestString s;
  s.map = map;
  s.config = parse_config(piano_c4_toml(elements), "<piano-c4>", {}, ConfigUse::kStatic);
  // Both planes' transverse modes lie below the first torsional and axial ones
  // (≈ 2.5 and 4.1 kHz) for the first 5 partials; ask for generously many.
  s.modes = compute_modes(s.config.model, map, s.config.initial.poses, 4 * transverse_count + 8);
  for (const Mode& m : s.modes.modes)
    if (m.kind == ModeKind::kTransverse && m.plane == 2) s.transverse.push_back(m);
  std::sort(s.transverse.begin(), s.transverse.end(),
            [](const Mode& a, const Mode& b) { return a.n < b.n; });
  if (static_cast<int>(s.transverse.size()) < transverse_count)
    throw std::runtime_error("piano_c4: found " + std::to_string(s.transverse.size()) +
                             " plane-2 transverse modes");
  s.transverse.resize(transverse_count);
  for (int n = 1; n <= transverse_count; ++n)
    if (s.transverse[n - 1].n != n)
      throw std::runtime_error("piano_c4: plane-2 transverse mode " + std::to_string(n) +
                               " has index " + std::to_string(s.transverse[n - 1].n));
  return s;
}

StringRecord run_string(const TestString& s, const StringRunOptions& o) {
  BeamModel model = s.config.model;
  model.damping = o.damping;
  InitialConditions init;
  init.poses = s.config.initial.poses;
  init.body_twists = s.twists(o.amplitudes);
  IntegratorOptions io;
  io.scheme = o.scheme;
  io.map = s.map;
  io.dt = o.dt;
  io.tolerance = o.tolerance;
  auto integ = make_integrator(model, init, io);
  StringRecord r;
  r.dt = o.dt;
  const double x_eq = init.poses[o.axial_node].r.x();
  const auto sample = [&] {
    const auto& g = integ->poses();
    r.transverse.push_back(g[o.transverse_node].r.y());
    r.axial.push_back(g[o.axial_node].r.x() - x_eq);
    r.peak_transverse = std::max(r.peak_transverse, std::abs(r.transverse.back()));
    if (o.record_energy) r.energy.push_back(integ->diagnostics().total());
  };
  r.initial_kinetic = integ->diagnostics().kinetic;
  sample();
  long iterations = 0;
  for (long j = 0; j < o.steps; ++j) {
    const StepStatus& st = integ->step();
    iterations += st.max_iterations;
    r.max_iterations = std::max(r.max_iterations, st.max_iterations);
    r.max_residual = std::max(r.max_residual, st.max_residual);
    r.wall_seconds += st.solve_seconds;
    sample();
  }
  r.mean_iterations = o.steps ? static_cast<double>(iterations) / o.steps : 0;
  r.final_diagnostics = integ->diagnostics();
  return r;
}

double max_energy_error(const std::vector<double>& energy, double scale) {
  double m = 0;
  for (double e : energy) m = std::max(m, std::abs(e - energy.front()));
  return m / scale;
}

double midpoint_frequency(double omega, double dt) {
  return 2 / dt * std::atan(0.5 * omega * dt);
}

double kirchhoff_carrier_ratio(double EA, double T0, double L, double A) {
  const double eps = EA * std::numbers::pi * std::numbers::pi * A * A / (4 * T0 * L * L);
  const double m = eps / (2 * (1 + eps));
  return std::numbers::pi * std::sqrt(1 + eps) / (2 * std::comp_ellint_1(std::sqrt(m)));
}

double kirchhoff_carrier_shift(double EA, double T0, double L, double A) {
  const double k = std::numbers::pi * A / L;
  return 3.0 / 32.0 * EA / T0 * k * k;
}

}  // namespace liebeam::testing
