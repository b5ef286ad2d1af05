#pragma once
// The measurements that validate the nonlinear string (docs/validation.md,
// "Validation of the nonlinear string"; string_validation_test.cpp, fast sizes;
// string_validation_long_test.cpp, full sizes): each runs the string from
// its equilibrium (testing/nonlinear_string.hpp), analyses the pickup
// signals with the matrix pencil (testing/signal.hpp) and returns measured
// and predicted values side by side; the tests assert and print them.
// Pickups: transverse partials at 0.15 L (no partial 1..5 has a node there),
// mode 1 at the midpoint, axial motion at L/4 (N a multiple of 20).

#include <cmath>
#include <numbers>
#include <vector>

#include "testing/nonlinear_string.hpp"
#include "testing/signal.hpp"

namespace liebeam::testing {

/// The energy–momentum solve's scaled residual (3.10) stalls near 1e-12 on
/// the first steps at millimetre amplitudes, higher for larger N and A, and
/// not at a fixed floor (README "Known limitation: the solver tolerance").
/// Measured: step 0 at A = 2 mm, 1.06e-12 (N = 20) and 1.2e-11 (N = 100);
/// N = 100 at 5e-11: 7 mm fails at step 311 (7.1e-11); at 1e-10: 5 mm fails
/// at step 645 (2.25e-10). The runs at finite amplitude stop at this
/// tolerance (everything here converges with it). Their energy error does
/// not depend on it (the same from 3e-12 to 1e-10 at N = 20, 2 and 5 mm).
/// Since (3.14) counts the rounding of (3.8)'s rank-one term (the prestress
/// over |Qz|), N = 20 (this file's fast runs) converges at the default 1e-13
/// (the energy errors unchanged: 1.2e-13, 4.7e-12, 7.2e-12 at 0.5, 2, 5 mm);
/// N = 50 … 200 (long runs) were not re-measured and keep their tolerance.
inline double nonlinear_tolerance(int elements) {
  return elements <= 20 ? 1e-13 : elements <= 50 ? 1e-11 : 5e-11;
}

/// Kirchhoff–Carrier shift of partial j when partials 1..count all have peak
/// amplitude A [docs/validation.md, "Reference problems: Nonlinear string"]: its own
/// (3/32)(EA/T0)(jπA/L)² plus Σ_{k≠j} (1/16)(EA/T0)(kπA/L)².
inline double cross_mode_shift(const TestString& s, int j, int count, double A) {
  const double c = s.EA() / s.tension() * std::pow(std::numbers::pi * A / s.length(), 2);
  double shift = 3.0 / 32.0 * c * j * j;
  for (int k = 1; k <= count; ++k)
    if (k != j) shift += c * k * k / 16.0;
  return shift;
}

/// One partial: f_modes from compute_modes, f measured, error f/f_modes − 1,
/// predicted = midpoint rule at ω(1 + KC shift), dispersion = midpoint alone.
struct Partial {
  int n = 0;
  double f_modes = 0, f = 0, error = 0, predicted = 0, dispersion = 0, kc_shift = 0;
};

/// Partials 1..count, each started at peak amplitude A, over `periods`
/// fundamental periods at time step dt.
inline std::vector<Partial> measure_partials(const TestString& s, double dt, int count, double A,
                                             double periods) {
  StringRunOptions o;
  o.dt = dt;
  o.steps = std::lround(periods / (s.transverse[0].frequency_hz * dt));
  o.amplitudes.assign(count, A);
  o.transverse_node = o.axial_node = (3 * s.elements()) / 20;
  const StringRecord r = run_string(s, o);
  // ≥ 8 samples per period of the highest partial.
  const int k = std::max(1, static_cast<int>(1 / (8 * s.transverse[count - 1].frequency_hz * dt)));
  const auto fit = matrix_pencil(decimate(r.transverse, k), k * dt, 2 * count + 2);
  std::vector<Partial> out;
  for (int n = 1; n <= count; ++n) {
    Partial p;
    p.n = n;
    const double omega = s.transverse[n - 1].omega;
    p.f_modes = omega / (2 * std::numbers::pi);
    p.f = nearest(fit, p.f_modes).frequency_hz;
    p.error = p.f / p.f_modes - 1;
    p.kc_shift = cross_mode_shift(s, n, count, A);
    p.predicted = midpoint_frequency(omega * (1 + p.kc_shift), dt) / omega - 1;
    p.dispersion = midpoint_frequency(omega, dt) / omega - 1;
    out.push_back(p);
  }
  return out;
}

/// Mode 1 alone: the fundamental measured at the midpoint, the peak
/// displacement there, the axial fit at L/4 (when asked), the record.
struct ModeOneRun {
  double frequency = 0, fundamental_amplitude = 0, peak = 0;
  StringRecord record;
  std::vector<Sinusoid> axial;
};

inline ModeOneRun run_mode_one(const TestString& s, double dt, double A, double periods,
                               bool axial_fit = false, bool energy = false,
                               const Damping& damping = {}) {
  StringRunOptions o;
  o.tolerance = nonlinear_tolerance(s.elements());
  o.dt = dt;
  o.steps = std::lround(periods / (s.transverse[0].frequency_hz * dt));
  o.amplitudes = {A};
  o.transverse_node = s.elements() / 2;
  o.axial_node = s.elements() / 4;
  o.record_energy = energy;
  o.damping = damping;
  ModeOneRun m;
  m.record = run_string(s, o);
  m.peak = m.record.peak_transverse;
  // 32 samples per period: up to the 15th harmonic below the Nyquist rate.
  const double f1 = s.transverse[0].frequency_hz;
  const int k = std::max(1, static_cast<int>(1 / (32 * f1 * dt)));
  const auto fit = matrix_pencil(decimate(m.record.transverse, k), k * dt, 16);
  const Sinusoid c =
      nearest(fit, f1 * (1 + kirchhoff_carrier_shift(s.EA(), s.tension(), s.length(), A)));
  m.frequency = c.frequency_hz;
  m.fundamental_amplitude = c.amplitude;
  if (axial_fit) {
    // Axial content: DC, 2f1, 4f1 and the free axial modes (4.1 kHz × n), at 44.1 kHz.
    const int ka = std::max(1, static_cast<int>(1 / (44100 * dt)));
    m.axial = matrix_pencil(decimate(m.record.axial, ka), ka * dt, 40);
  }
  return m;
}

/// Pitch glide of mode 1: measured ω(A)/ω0 − 1 against the Kirchhoff–Carrier
/// backbone at A = the measured peak, both forms × (1 − 2T0/(3EA)).
struct Glide {
  double A = 0, peak = 0, f = 0, f0 = 0, shift = 0, cents = 0, elliptic = 0, first_order = 0;
  ModeOneRun run;
};

inline Glide measure_glide(const TestString& s, double dt, double f0, double A, double periods,
                           bool energy = false) {
  Glide g;
  g.A = A;
  g.run = run_mode_one(s, dt, A, periods, false, energy);
  g.peak = g.run.peak;
  g.f = g.run.frequency;
  g.f0 = f0;
  g.shift = g.f / f0 - 1;
  g.cents = 1200 * std::log2(g.f / f0);
  const double inertia = 1 - 2 * s.tension() / (3 * s.EA());
  g.elliptic = (kirchhoff_carrier_ratio(s.EA(), s.tension(), s.length(), g.peak) - 1) * inertia;
  g.first_order = kirchhoff_carrier_shift(s.EA(), s.tension(), s.length(), g.peak) * inertia;
  return g;
}

/// Quasi-static axial response, with each axial mode's dynamic factor
/// 1/(1 − (Ω/ω_n)²), of ρA v_tt = EA v_xx + ((EA − T0)/2) ∂x(u_x²)
/// [docs/validation.md, "Reference problems: Nonlinear string"], pinned ends:
/// v = (c/EA)(x·mean(u_x²) − ∫₀ˣ u_x²), c = (EA − T0)/2, k = π/L. For
/// u = a₁ sin kx + a₂ sin 2kx:
/// <pre>
///   2f₁ (a₁ = A cos ω₁t):  |v| = (c/EA) (k/8) A² |sin 2kx|             (axial mode 2)
///   f₁+f₂:                 |v| = (c/EA) k A₁A₂ |sin kx + sin(3kx)/3|    (axial modes 1, 3)
/// </pre>
/// x is read as the reference coordinate (X/L0 = x/L on the equilibrium;
/// the O(α) = 0.4 % difference between Lagrangian and Eulerian forms is not modelled).
inline double phantom_2f1(const TestString& s, double A, double x_over_L, double omega1) {
  const double c = (s.EA() - s.tension()) / 2, k = std::numbers::pi / s.length();
  const double dyn = 1 / (1 - std::pow(2 * omega1 / s.axial_omega(2), 2));
  return c / s.EA() * k / 8 * A * A * std::abs(std::sin(2 * std::numbers::pi * x_over_L)) * dyn;
}
inline double phantom_sum(const TestString& s, double A1, double A2, double x_over_L, double Omega) {
  const double c = (s.EA() - s.tension()) / 2, k = std::numbers::pi / s.length();
  const double d1 = 1 / (1 - std::pow(Omega / s.axial_omega(1), 2));
  const double d3 = 1 / (1 - std::pow(Omega / s.axial_omega(3), 2));
  const double x = std::numbers::pi * x_over_L;
  return c / s.EA() * k * A1 * A2 * std::abs(std::sin(x) * d1 + std::sin(3 * x) / 3 * d3);
}

/// The axial component at 2f1 (mode 1 alone): frequency and amplitude at L/4.
struct Phantom {
  double A = 0, f1 = 0, transverse = 0, f = 0, amplitude = 0, predicted = 0;
};

inline Phantom measure_phantom_2f1(const TestString& s, double dt, double A, double periods) {
  const ModeOneRun m = run_mode_one(s, dt, A, periods, true);
  const Sinusoid p = nearest(m.axial, 2 * m.frequency);
  Phantom out;
  out.A = A;
  out.f1 = m.frequency;
  out.transverse = m.fundamental_amplitude;
  out.f = p.frequency_hz;
  out.amplitude = p.amplitude;
  out.predicted = phantom_2f1(s, m.fundamental_amplitude, 0.25, 2 * std::numbers::pi * m.frequency);
  return out;
}

/// Modes 1 and 2 at peak amplitude A each: f1, f2, A1, A2 from the
/// transverse signal at 0.15 L, the axial component at f1 + f2 at L/4.
struct PhantomSum {
  double f1 = 0, f2 = 0, A1 = 0, A2 = 0, f = 0, amplitude = 0, predicted = 0;
};

inline PhantomSum measure_phantom_sum(const TestString& s, double dt, double A, double periods) {
  StringRunOptions o;
  o.dt = dt;
  o.tolerance = nonlinear_tolerance(s.elements());
  o.steps = std::lround(periods / (s.transverse[0].frequency_hz * dt));
  o.amplitudes = {A, A};
  o.transverse_node = (3 * s.elements()) / 20;
  o.axial_node = s.elements() / 4;
  const StringRecord r = run_string(s, o);
  const double f1 = s.transverse[0].frequency_hz, f2 = s.transverse[1].frequency_hz;
  const int k = std::max(1, static_cast<int>(1 / (32 * f1 * dt)));
  const auto tf = matrix_pencil(decimate(r.transverse, k), k * dt, 20);
  const Sinusoid p1 = nearest(tf, f1), p2 = nearest(tf, f2);
  const int ka = std::max(1, static_cast<int>(1 / (44100 * dt)));
  const auto af = matrix_pencil(decimate(r.axial, ka), ka * dt, 40);
  const Sinusoid sum = nearest(af, p1.frequency_hz + p2.frequency_hz);
  PhantomSum out;
  const double x = std::numbers::pi * s.fraction(o.transverse_node);
  out.f1 = p1.frequency_hz;
  out.f2 = p2.frequency_hz;
  out.A1 = p1.amplitude / std::sin(x);  // the discrete pinned string's shapes are sines at the nodes
  out.A2 = p2.amplitude / std::sin(2 * x);
  out.f = sum.frequency_hz;
  out.amplitude = sum.amplitude;
  out.predicted = phantom_sum(s, out.A1, out.A2, 0.25, 2 * std::numbers::pi * (out.f1 + out.f2));
  return out;
}

/// Energy of a mode-1 run: max |E − E0| relative to the vibration energy
/// K(0) and to K + V (which includes the prestress energy, ~80× K(0) at 5 mm).
struct EnergyCheck {
  double vs_vibration = 0, vs_total = 0, first_half = 0, second_half = 0;
  long steps = 0;
  double dissipated_share = 0;  ///< D at the end / K(0) (damped runs)
};

inline EnergyCheck energy_check(const StringRecord& r, double final_dissipated = 0) {
  EnergyCheck e;
  e.steps = static_cast<long>(r.energy.size()) - 1;
  e.vs_vibration = max_energy_error(r.energy, r.initial_kinetic);
  e.vs_total = max_energy_error(r.energy, r.energy.front());
  const std::size_t half = r.energy.size() / 2;
  for (std::size_t i = 0; i < r.energy.size(); ++i) {
    const double d = std::abs(r.energy[i] - r.energy.front()) / r.initial_kinetic;
    (i < half ? e.first_half : e.second_half) = std::max(i < half ? e.first_half : e.second_half, d);
  }
  e.dissipated_share = final_dissipated / r.initial_kinetic;
  return e;
}

}  // namespace liebeam::testing
