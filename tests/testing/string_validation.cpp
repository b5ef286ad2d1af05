// The measurements of testing/string_validation.hpp, compiled once for the
// string validations.

#include "testing/string_validation.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>
#include <vector>

namespace liebeam::testing {

double cross_mode_shift(const TestString& s, int j, int count, double A) {
  const double c = s.EA() / s.tension() * std::pow(std::numbers::pi * A / s.length(), 2);
  double shift = 3.0 / 32.0 * c * j * j;
  for (int k = 1; k <= count; ++k)
    if (k != j) shift += c * k * k / 16.0;
  return shift;
}

std::vector<Partial> measure_partials(const TestString& s, double dt, int count, double A,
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

ModeOneRun run_mode_one(const TestString& s, double dt, double A, double periods,
                        bool axial_fit, bool energy, const Damping& damping) {
  StringRunOptions o;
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

Glide measure_glide(const TestString& s, double dt, double f0, double A, double periods,
                    bool energy) {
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

double phantom_2f1(const TestString& s, double A, double x_over_L, double omega1) {
  const double c = (s.EA() - s.tension()) / 2, k = std::numbers::pi / s.length();
  const double dyn = 1 / (1 - std::pow(2 * omega1 / s.axial_omega(2), 2));
  return c / s.EA() * k / 8 * A * A * std::abs(std::sin(2 * std::numbers::pi * x_over_L)) * dyn;
}

double phantom_sum(const TestString& s, double A1, double A2, double x_over_L, double Omega) {
  const double c = (s.EA() - s.tension()) / 2, k = std::numbers::pi / s.length();
  const double d1 = 1 / (1 - std::pow(Omega / s.axial_omega(1), 2));
  const double d3 = 1 / (1 - std::pow(Omega / s.axial_omega(3), 2));
  const double x = std::numbers::pi * x_over_L;
  return c / s.EA() * k * A1 * A2 * std::abs(std::sin(x) * d1 + std::sin(3 * x) / 3 * d3);
}

Phantom measure_phantom_2f1(const TestString& s, double dt, double A, double periods) {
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

PhantomSum measure_phantom_sum(const TestString& s, double dt, double A, double periods) {
  StringRunOptions o;
  o.dt = dt;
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

EnergyCheck energy_check(const StringRecord& r, double final_dissipated) {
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
