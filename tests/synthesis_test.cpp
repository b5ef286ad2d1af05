// Modal synthesis (synthesis.hpp) and the sound foundation (audio.hpp):
// exact oscillator update, the plucked ideal string (period, Fourier
// series), partial frequencies and decays, the hammer contact (energy,
// impulse, the rigid-obstacle closed form), the bridge force, WAV files and
// errors.

#include "liebeam/synthesis.hpp"

#include <gtest/gtest.h>
#include <unistd.h>

#include <cmath>
#include <complex>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iomanip>
#include <numbers>
#include <random>
#include <string>
#include <vector>

#include "liebeam/audio.hpp"
#include "liebeam/config.hpp"

namespace liebeam {
namespace {

constexpr double kPi = std::numbers::pi;

// ------------------------------------------------------------ oscillator

/// q(h) and q̇(h) of q̈ + 2σq̇ + ω²q = a + b t from (q0, v0), in long double:
/// particular (a + b t)/ω² − 2σb/ω⁴ plus the damped homogeneous solution.
std::pair<long double, long double> exact_forced(long double w, long double s, long double q0,
                                                 long double v0, long double a, long double b,
                                                 long double t) {
  const long double wd = std::sqrt(w * w - s * s);
  const long double qp0 = a / (w * w) - 2 * s * b / (w * w * w * w), vp = b / (w * w);
  const long double A = q0 - qp0, B = (v0 - vp + s * A) / wd;
  const long double e = std::exp(-s * t), c = std::cos(wd * t), sn = std::sin(wd * t);
  const long double q = qp0 + vp * t + e * (A * c + B * sn);
  const long double v = vp + e * (-s * (A * c + B * sn) + wd * (-A * sn + B * c));
  return {q, v};
}

TEST(OscillatorStep, MatchesTheClosedFormDampedOscillatorFreeAndForced) {
  struct Case {
    double omega, sigma, h;
  };
  // ωh from 0.01 to 2.0, light to heavy damping.
  const Case cases[] = {{2 * kPi * 262, 3.0, 1.0 / 44100},  {2 * kPi * 262, 0.0, 1.0 / 44100},
                        {2 * kPi * 10000, 80.0, 1.0 / 44100}, {1.0, 0.4, 2.0},
                        {2 * kPi * 70, 1.0, 1.0 / 44100},   {50.0, 49.0, 0.01}};
  for (const Case& c : cases) {
    const OscillatorStep st = OscillatorStep::make(c.omega, c.sigma, c.h);
    const double q0 = 1e-3, v0 = -0.7;
    for (const auto& [a, b] : {std::pair{0.0, 0.0}, {2.5, 0.0}, {2.5, -4000.0}, {0.0, 1e5}}) {
      const double f0 = a, f1 = a + b * c.h;
      const double q = st.phi[0][0] * q0 + st.phi[0][1] * v0 + st.gamma0[0] * f0 + st.gamma1[0] * f1;
      const double v = st.phi[1][0] * q0 + st.phi[1][1] * v0 + st.gamma0[1] * f0 + st.gamma1[1] * f1;
      const auto [qe, ve] = exact_forced(c.omega, c.sigma, q0, v0, a, b, c.h);
      // Scales: |q| ~ q0 + |v0| h + |f| h², |q̇| ~ ω q-scale + |v0| + |f| h.
      const double fs = std::abs(f0) + std::abs(f1);
      const double qs = q0 + std::abs(v0) * c.h + fs * c.h * c.h;
      const double vs = c.omega * q0 + std::abs(v0) + fs * c.h;
      EXPECT_NEAR(q, static_cast<double>(qe), 1e-12 * qs)
          << "omega " << c.omega << " sigma " << c.sigma << " h " << c.h << " a " << a << " b " << b;
      EXPECT_NEAR(v, static_cast<double>(ve), 1e-12 * vs)
          << "omega " << c.omega << " sigma " << c.sigma << " h " << c.h << " a " << a << " b " << b;
    }
  }
}

TEST(OscillatorStep, ManyStepsOfConstantForceReachTheStaticDeflection) {
  // ωh = 4e-5 (20 Hz at 64× 44.1 kHz): the small-step regime the closed form
  // of (A₁)₀ would lose to cancellation.
  const double w = 2 * kPi * 20, s = 30, h = 1.0 / (44100.0 * 64);
  const OscillatorStep st = OscillatorStep::make(w, s, h);
  double q = 0, v = 0;
  const double f = 3.0;
  for (int i = 0; i < 2'000'000; ++i) {  // 0.71 s = 21 decay times
    const double qn = st.phi[0][0] * q + st.phi[0][1] * v + (st.gamma0[0] + st.gamma1[0]) * f;
    v = st.phi[1][0] * q + st.phi[1][1] * v + (st.gamma0[1] + st.gamma1[1]) * f;
    q = qn;
  }
  const auto [qe, ve] = exact_forced(w, s, 0, 0, f, 0, 2'000'000 * static_cast<long double>(h));
  EXPECT_NEAR(q, static_cast<double>(qe), 1e-9 * f / (w * w));
  EXPECT_NEAR(q, f / (w * w), 1e-8 * f / (w * w));
}

TEST(OscillatorStep, RejectsOverdampedAndBadArguments) {
  EXPECT_THROW(OscillatorStep::make(10, 10, 1e-3), std::invalid_argument);
  EXPECT_THROW(OscillatorStep::make(-1, 0, 1e-3), std::invalid_argument);
  EXPECT_THROW(OscillatorStep::make(1, 0, 0), std::invalid_argument);
  try {
    OscillatorStep::make(10, 20, 1e-3);
    FAIL();
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("sigma"), std::string::npos) << e.what();
  }
}

// ------------------------------------------------------------ strings

/// A [string] config for synth. Defaults: the C4 string
/// [docs/validation.md, "Reference problems: Strings"].
struct StringSpec {
  double length = 0.62, diameter = 0.0010139588492895472, density = 7882.56746257119;
  std::string tension_line = "tension = 670.0";
  int elements = 50;
  std::string excitation = "type = \"strike\"\nposition = 0.12";
  std::string losses;  // empty: lossless
  std::string audio = "sample_rate = 44100\noversampling = 1\nduration = 0.05";
};

SimulationConfig config_of(const StringSpec& s) {
  char buf[512];
  std::snprintf(buf, sizeof buf,
                "[string]\nlength = %.17g\nelements = %d\ndiameter = %.17g\ndensity = %.17g\n"
                "young = 2.0e11\npoisson = 0.3\nshear_coefficient = 0.8864\n",
                s.length, s.elements, s.diameter, s.density);
  std::string text = buf + s.tension_line + "\n[excitation]\n" + s.excitation + "\n";
  if (!s.losses.empty()) text += "[losses]\n" + s.losses + "\n";
  text += "[audio]\n" + s.audio + "\n";
  return parse_config(text, "<synthesis_test>", {}, ConfigUse::kSynth);
}

/// A thin "ideal-like" string (B = π²EI/(TL²) ≈ 3e-6): d = 0.3 mm, stretch
/// 1 %, density chosen for f1 = c/2L = 240 Hz (400 samples per period at 96 kHz).
StringSpec ideal_string() {
  StringSpec s;
  s.diameter = 3e-4;
  const double A = kPi * s.diameter * s.diameter / 4, alpha = 0.01, EA = 2e11 * A;
  const double T = alpha * EA, c = 2 * s.length * 240.0;
  s.density = T * (1 + alpha) / (A * c * c);  // μ = ρA/(1+α) = T/c²
  s.tension_line = "stretch = " + std::to_string(alpha);
  s.elements = 200;
  return s;
}

TEST(Synthesis, PluckReleaseOfAnIdealStringIsPeriodicAndFollowsTheTriangleSeries) {
  StringSpec spec = ideal_string();
  spec.excitation = "type = \"pluck\"\npluck = \"release\"\nposition = 0.3\namplitude = 1e-3";
  spec.audio = "sample_rate = 96000\noversampling = 1\nduration = 0.0125\nmodes = 10\n"
               "pickups = [0.45, 0.8]\nquantity = \"displacement\"";
  const SimulationConfig cfg = config_of(spec);
  const ModalBasis basis = modal_basis(cfg);
  ASSERT_EQ(basis.size(), 10);
  const double L = basis.length, x0 = 0.3 * L, h = 1e-3;
  // Modal amplitudes at a pickup: q_n(0) φ_n(x_p) = b_n sin(nπx_p/L), the
  // triangle's sine series b_n = 2hL²/(π²n²x0(L−x0)) sin(nπx0/L).
  // Tolerance 0.8 %: the discrete static deflection under a point force
  // falls short of the triangle by a local dip at the loaded node (the
  // element's rotation/shear mechanism, ≈ 1/N, and the bending boundary
  // layer √(EI/T)/L ≈ 1.2e-3), so with d·u(x0) = amplitude the triangle part
  // is a uniform 0.65 % higher at N = 200 (1.2 % at N = 100, 0.41 % at N = 400).
  for (int p = 0; p < 2; ++p) {
    const double xp = cfg.audio->pickups[p] * L;
    for (int i = 0; i < basis.size(); ++i) {
      const int n = basis.n[i];
      ASSERT_EQ(n, i + 1);
      const double bn = 2 * h * L * L / (kPi * kPi * n * n * x0 * (L - x0)) * std::sin(n * kPi * x0 / L);
      const double expected = bn * std::sin(n * kPi * xp / L);
      EXPECT_NEAR(basis.initial[i] * basis.pickup[p][i], expected, 8e-3 * std::abs(expected) + 1e-9 * h)
          << "n = " << n << ", pickup " << p;
    }
  }
  // Period 2L/c = 400 samples: u(t + P) = u(t) to the discrete dispersion
  // of the 10 modes, Σ (nπ/N)²/24 · 2πn |c_n| ≈ 2.5e-3 of the peak at N = 200.
  ModalSynthesizer synth(basis, *cfg.excitation, *cfg.audio);
  const SynthesisResult r = synth.run();
  ASSERT_EQ(r.channels.size(), 2u);
  ASSERT_EQ(r.channels[0].size(), 1200u);
  for (int p = 0; p < 2; ++p) {
    const auto& u = r.channels[p];
    double peak = 0, dev = 0;
    for (int i = 0; i < 800; ++i) {
      peak = std::max(peak, std::abs(u[i]));
      dev = std::max(dev, std::abs(u[i + 400] - u[i]));
    }
    EXPECT_LT(dev, 4e-3 * peak) << "pickup " << p;
  }
  // Lossless: the modal energy is constant (exact update).
  synth.reset();
  const double E0 = synth.string_energy();
  for (int i = 0; i < 1000; ++i) synth.step();
  EXPECT_NEAR(synth.string_energy(), E0, 1e-12 * E0);
}

TEST(Synthesis, PluckReleaseWithAllTransverseModesStartsAtTheAmplitudeAtRest) {
  // N = 20: all 19 transverse modes of the plane are below Nyquist, so the
  // synthesised u(x0, 0) is the whole static deflection, = amplitude.
  StringSpec spec;
  spec.elements = 20;
  spec.excitation = "type = \"pluck\"\nposition = 0.3\namplitude = 2e-3";
  spec.audio = "sample_rate = 96000\nduration = 0.001\npickups = [0.3, 0.65]\nquantity = \"displacement\"";
  const SimulationConfig cfg = config_of(spec);
  ModalSynthesizer synth(modal_basis(cfg), *cfg.excitation, *cfg.audio);
  ASSERT_EQ(synth.basis().size(), 19);
  EXPECT_NEAR(synth.output(0), 2e-3, 1e-14);
  // Elsewhere the triangle h (L − x)/(L − x0), higher by the dip at the
  // loaded node (≈ 1.3/N = 6.5 % here; see the Fourier-series test).
  EXPECT_NEAR(synth.output(1), 2e-3 * 0.35 / 0.7, 0.1 * 1e-3);
  AudioOptions v = *cfg.audio;
  v.quantity = AudioOptions::Quantity::kVelocity;
  ModalSynthesizer at_rest(synth.basis(), *cfg.excitation, v);
  EXPECT_EQ(at_rest.output(0), 0.0);
}

TEST(Synthesis, BridgeForceOfEachModeIsTheTensionTimesTheEndSlope) {
  // Continuum limit of (3): −T φ′(L) = T A_n k_n (−1)^{n+1}, φ_n = A_n sin(k_n x).
  StringSpec spec = ideal_string();
  spec.excitation = "type = \"pluck\"\nposition = 0.3";
  spec.audio = "modes = 8\npickups = [0.5, 0.3]\nquantity = \"bridge-force\"";
  const SimulationConfig cfg = config_of(spec);
  const ModalBasis b = modal_basis(cfg);
  const double T = cfg.string->tension, L = b.length;
  for (int i = 0; i < b.size(); ++i) {
    const int n = b.n[i];
    const double xp = n % 2 ? 0.5 : 0.3;  // a pickup away from the nodes of the mode
    const double A = b.pickup[n % 2 ? 0 : 1][i] / std::sin(n * kPi * xp);
    const double expected = T * A * n * kPi / L * (n % 2 ? 1 : -1);
    // Discretisation O((nπ/N)²): measured ≈ 0.14 (nπ/N)².
    const double theta = n * kPi / cfg.model.elements();
    EXPECT_NEAR(b.bridge[i] / expected, 1.0, 0.25 * theta * theta) << "n = " << n;
  }
}

TEST(Synthesis, ExcitationAndPickupDirectionsSelectThePlanes) {
  // A round section: the planes E₂ and E₃ are degenerate. Plucked along a
  // direction d and heard along d, the sound does not depend on d; heard
  // across it, it is silent; a diagonal d excites both planes (one mode per
  // plane and n), heard along E₂ at cos 45° of the amplitude.
  auto run = [](const std::string& d_exc, const std::string& d_out, int* modes) {
    StringSpec spec;
    spec.excitation = "type = \"pluck\"\nposition = 0.3\namplitude = 1e-3\ndirection = " + d_exc;
    spec.audio = "duration = 0.01\nmodes = 30\nquantity = \"displacement\"\ndirection = " + d_out;
    const SimulationConfig cfg = config_of(spec);
    ModalSynthesizer synth(modal_basis(cfg), *cfg.excitation, *cfg.audio);
    *modes = synth.basis().size();
    return synth.run().channels[0];
  };
  int m2 = 0, m3 = 0, m23 = 0, m0 = 0;
  const auto u22 = run("[0.0, 1.0, 0.0]", "[0.0, 1.0, 0.0]", &m2);
  const auto u33 = run("[0.0, 0.0, 1.0]", "[0.0, 0.0, 1.0]", &m3);
  const auto u32 = run("[0.0, 0.0, 1.0]", "[0.0, 1.0, 0.0]", &m0);
  const auto ud2 = run("[0.0, 0.7071067811865476, 0.7071067811865476]", "[0.0, 1.0, 0.0]", &m23);
  EXPECT_EQ(m2, 30);
  EXPECT_EQ(m3, 30);
  EXPECT_EQ(m23, 30);  // 15 per plane: the lowest 30 of both
  double peak = 0, d33 = 0, d32 = 0;
  for (size_t i = 0; i < u22.size(); ++i) {
    peak = std::max(peak, std::abs(u22[i]));
    d33 = std::max(d33, std::abs(u33[i] - u22[i]));
    d32 = std::max(d32, std::abs(u32[i]));
  }
  EXPECT_GT(peak, 1e-4);
  EXPECT_LT(d33, 1e-9 * peak);
  EXPECT_LT(d32, 1e-12 * peak);
  // The diagonal pluck with 15 modes per plane vs E₂ with 15 modes.
  int m15 = 0;
  StringSpec spec;
  spec.excitation = "type = \"pluck\"\nposition = 0.3\namplitude = 1e-3";
  spec.audio = "duration = 0.01\nmodes = 15\nquantity = \"displacement\"";
  const SimulationConfig cfg = config_of(spec);
  ModalSynthesizer s15(modal_basis(cfg), *cfg.excitation, *cfg.audio);
  m15 = s15.basis().size();
  const auto u15 = s15.run().channels[0];
  ASSERT_EQ(m15, 15);
  double dd = 0;
  for (size_t i = 0; i < u15.size(); ++i) dd = std::max(dd, std::abs(ud2[i] - std::sqrt(0.5) * u15[i]));
  EXPECT_LT(dd, 1e-9 * peak);
}

/// |Σ w_i x_i e^{−iωt_i}| with a Hann window w over [i0, i0 + n).
double dtft(const std::vector<double>& x, long i0, long n, double rate, double f) {
  std::complex<double> s = 0;
  const std::complex<double> step = std::polar(1.0, -2 * kPi * f / rate);
  std::complex<double> z = std::polar(1.0, -2 * kPi * f * static_cast<double>(i0) / rate);
  for (long i = 0; i < n; ++i, z *= step) {
    const double w = 0.5 * (1 - std::cos(2 * kPi * (static_cast<double>(i) + 0.5) / static_cast<double>(n)));
    s += w * x[static_cast<size_t>(i0 + i)] * z;
  }
  return std::abs(s);
}

/// The peak of |DTFT| near f (golden section on [f − df, f + df]).
double peak_frequency(const std::vector<double>& x, double rate, double f, double df) {
  double a = f - df, b = f + df;
  const double g = (std::sqrt(5.0) - 1) / 2;
  const long n = static_cast<long>(x.size());
  for (int it = 0; it < 60; ++it) {
    const double c = b - g * (b - a), d = a + g * (b - a);
    if (dtft(x, 0, n, rate, c) > dtft(x, 0, n, rate, d))
      b = d;
    else
      a = c;
  }
  return 0.5 * (a + b);
}

TEST(Synthesis, PartialFrequenciesAreTheModesAndDecaysFollowT60) {
  StringSpec spec;  // the C4 string, struck, T60 losses
  spec.losses = "model = \"t60\"\nt60_frequencies = [262.0, 2000.0]\nt60 = [6.0, 1.5]";
  spec.audio = "sample_rate = 44100\noversampling = 2\nduration = 1.5\nmodes = 12\n"
               "pickups = [0.8]\nquantity = \"velocity\"";
  const SimulationConfig cfg = config_of(spec);
  const ModalBasis basis = modal_basis(cfg);
  ModalSynthesizer synth(basis, *cfg.excitation, *cfg.audio);
  const SynthesisResult r = synth.run();
  const std::vector<double>& x = r.channels[0];
  const double rate = 44100, c3 = 3 * std::log(10.0);

  // T60 fit: σ(k(f)) reproduces both given T60s (decay_coefficients + decay_rate).
  const BeamProperties& P = cfg.model.properties;
  StringLossParameters lp{cfg.string->tension, P.inertia[3] / (1 + cfg.string->stretch), P.stiffness[2], 1e-3};
  for (const auto& [f, t60] : {std::pair{262.0, 6.0}, {2000.0, 1.5}}) {
    const double k = std::sqrt(lp.wavenumber_squared(2 * kPi * f));
    EXPECT_NEAR(c3 / decay_rate(cfg.losses, lp, 2 * kPi * f, k), t60, 1e-12 * t60) << f << " Hz";
  }

  for (int i : {0, 2}) {  // partials n = 1 and 3
    const double f = basis.omega[i] / (2 * kPi);
    // Frequency: the windowed DTFT peak of the whole signal equals the mode's
    // (damped) frequency √(ω² − σ²)/2π; resolution ≪ 1e-5 f (1.5 s, Hann).
    const double fd = std::sqrt(basis.omega[i] * basis.omega[i] - basis.sigma[i] * basis.sigma[i]) / (2 * kPi);
    EXPECT_NEAR(peak_frequency(x, rate, f, 2.0), fd, 1e-5 * f) << "n = " << basis.n[i];
    // Decay: log |DTFT| over 4096-sample windows, least-squares slope = −σ.
    double st = 0, sy = 0, stt = 0, sty = 0;
    int m = 0;
    for (long i0 = 4410; i0 + 4096 <= static_cast<long>(x.size()); i0 += 2048, ++m) {
      const double t = (static_cast<double>(i0) + 2048) / rate, y = std::log(dtft(x, i0, 4096, rate, fd));
      st += t, sy += y, stt += t * t, sty += t * y;
    }
    const double slope = (m * sty - st * sy) / (m * stt - st * st);
    const double t60_measured = c3 / -slope, t60_expected = c3 / basis.sigma[i];
    EXPECT_NEAR(t60_measured, t60_expected, 5e-3 * t60_expected) << "n = " << basis.n[i];
  }
  EXPECT_NEAR(c3 / basis.sigma[0], 6.0, 0.05);  // f1 = 262.24 Hz, next to the 262 Hz point
}

TEST(Synthesis, StrikeConservesHammerPlusStringEnergyToSecondOrderAndBalancesTheImpulse) {
  // Lossless C4 string (49 modes at N = 50), the Chaigne–Askenfelt hammer.
  std::vector<double> errors;
  for (int os : {1, 2, 4, 8}) {
    StringSpec spec;
    spec.excitation = "type = \"strike\"\nposition = 0.12\nhammer_velocity = 2.0";
    spec.audio = "sample_rate = 44100\noversampling = " + std::to_string(os) + "\nduration = 0.004";
    const SimulationConfig cfg = config_of(spec);
    ModalSynthesizer synth(modal_basis(cfg), *cfg.excitation, *cfg.audio);
    const double E0 = synth.string_energy() + synth.hammer_energy();
    double err = 0;
    const long steps = 4 * 44 * os * 4;  // 4 ms
    std::vector<double> F{synth.force()};
    for (long j = 0; j < steps; ++j) {
      synth.step();
      F.push_back(synth.force());
      err = std::max(err, std::abs(synth.string_energy() + synth.hammer_energy() - E0) / E0);
    }
    errors.push_back(err);
    const ContactReport& c = synth.contact();
    ASSERT_TRUE(c.ended) << "oversampling " << os;
    EXPECT_EQ(c.contacts, 1);
    // The hammer leaves: impulse = M_H (v0 − v_after), the trapezoid of the
    // recorded force (the force is linear over each step).
    double impulse = 0;
    for (size_t j = 1; j < F.size(); ++j) impulse += 0.5 * synth.time_step() * (F[j - 1] + F[j]);
    const double M = cfg.excitation->hammer_mass;
    EXPECT_NEAR(impulse, M * (2.0 - c.release_velocity), 1e-12 * M * 2.0);
    EXPECT_NEAR(c.impulse, impulse, 1e-12 * impulse);
    EXPECT_LT(c.release_velocity, 0) << "the hammer is thrown back by the string";
    EXPECT_GT(c.duration, 0.5e-3);
    EXPECT_LT(c.duration, 3e-3);
    if (os == 8)
      std::printf("C4 strike (v0 = 2 m/s): contact %.4g ms, max force %.4g N, max compression %.4g mm, "
                  "v after %.4g m/s, energy errors %.3g %.3g %.3g %.3g\n",
                  c.duration * 1e3, c.max_force, c.max_compression * 1e3, c.release_velocity,
                  errors[0], errors[1], errors[2], errors[3]);
  }
  // Second order: each halving of h divides the error by ~4.
  for (size_t i = 1; i < errors.size(); ++i) {
    EXPECT_GT(errors[i - 1] / errors[i], 3.2) << "oversampling " << (1 << i);
    EXPECT_LT(errors[i - 1] / errors[i], 5.0) << "oversampling " << (1 << i);
  }
  EXPECT_LT(errors.back(), 1e-3);
}

TEST(Synthesis, HammerOnAHeavyStringMatchesTheRigidObstacleClosedForm) {
  // μ × 1e8: the string impedance 2√(Tμ) makes it a rigid obstacle (string
  // motion during contact ~ M_H/(2√(Tμ) t_c) ≈ 1e-4). Against a rigid wall,
  // M ÿ = −K y^p: δ_max = ((p+1) M v0² / 2K)^{1/(p+1)},
  // t_c = 2 δ_max/v0 · Γ(1 + 1/q) √π / Γ(1/2 + 1/q), q = p + 1; v_after = −v0.
  for (double p : {1.0, 2.5}) {
    StringSpec spec;
    spec.density *= 1e8;
    spec.tension_line = "tension = 670.0";
    const double M = 2.97e-3, v0 = 2.0, K = p == 1.0 ? 4.5e5 : 4.5e9;
    char ex[256];
    std::snprintf(ex, sizeof ex,
                  "type = \"strike\"\nposition = 0.12\nhammer_mass = %.17g\nhammer_velocity = %.17g\n"
                  "felt_stiffness = %.17g\nfelt_exponent = %.17g",
                  M, v0, K, p);
    spec.excitation = ex;
    spec.audio = "sample_rate = 96000\noversampling = 4\nduration = 0.003";
    const SimulationConfig cfg = config_of(spec);
    ModalSynthesizer synth(modal_basis(cfg), *cfg.excitation, *cfg.audio);
    const SynthesisResult r = synth.run();
    const double q = p + 1;
    const double dmax = std::pow(q * M * v0 * v0 / (2 * K), 1 / q);
    const double tc = 2 * dmax / v0 * std::tgamma(1 + 1 / q) * std::sqrt(kPi) / std::tgamma(0.5 + 1 / q);
    ASSERT_TRUE(r.contact.ended) << "p = " << p;
    std::printf("rigid obstacle p = %g: t_c %.6g ms (closed form %.6g), rel. errors t_c %.2e, "
                "delta_max %.2e, v_after %.2e\n",
                p, r.contact.duration * 1e3, tc * 1e3, r.contact.duration / tc - 1,
                r.contact.max_compression / dmax - 1, -r.contact.release_velocity / v0 - 1);
    EXPECT_NEAR(r.contact.duration, tc, 2e-4 * tc) << "p = " << p;
    EXPECT_NEAR(r.contact.max_compression, dmax, 2e-4 * dmax) << "p = " << p;
    EXPECT_NEAR(r.contact.max_force, K * std::pow(dmax, p), 3e-3 * K * std::pow(dmax, p)) << "p = " << p;
    EXPECT_NEAR(r.contact.release_velocity, -v0, 1e-4 * v0) << "p = " << p;
  }
}

TEST(Synthesis, ForcePulseAndForceFileAgree) {
  // The raised-cosine pulse and the same pulse read from a file (sampled at
  // the internal steps) drive the modes identically.
  const std::string path = "/tmp/liebeam-synthesis-test-" + std::to_string(::getpid()) + ".csv";
  const double Fp = 0.5, Tp = 2e-3, rate = 44100.0 * 2;
  {
    std::ofstream f(path);
    f << "time,force\n";
    for (int i = 0; i <= 176; ++i) {
      const double t = i / rate;
      f << std::setprecision(17) << t << "," << (t < Tp ? Fp * 0.5 * (1 - std::cos(2 * kPi * t / Tp)) : 0.0) << "\n";
    }
  }
  std::vector<std::vector<double>> out;
  for (const std::string& ex :
       {std::string("type = \"pluck\"\npluck = \"pulse\"\nposition = 0.3\npulse_force = 0.5\npulse_duration = 2e-3"),
        "type = \"force-file\"\nposition = 0.3\nfile = \"" + path + "\""}) {
    StringSpec spec;
    spec.excitation = ex;
    spec.audio = "oversampling = 2\nduration = 0.02\nquantity = \"displacement\"";
    const SimulationConfig cfg = config_of(spec);
    ModalSynthesizer synth(modal_basis(cfg), *cfg.excitation, *cfg.audio);
    out.push_back(synth.run().channels[0]);
  }
  std::filesystem::remove(path);
  double peak = 0, diff = 0;
  for (size_t i = 0; i < out[0].size(); ++i) {
    peak = std::max(peak, std::abs(out[0][i]));
    diff = std::max(diff, std::abs(out[0][i] - out[1][i]));
  }
  EXPECT_GT(peak, 0);
  EXPECT_LT(diff, 1e-12 * peak);
}

// ------------------------------------------------------------ WAV, files, errors

std::string temp_path(const std::string& name) {
  return (std::filesystem::temp_directory_path() /
          ("liebeam-synthesis-" + std::to_string(::getpid()) + "-" + name))
      .string();
}

TEST(Wav, RoundTripNormalisationAndClipping) {
  std::mt19937 rng(4);
  std::uniform_real_distribution<double> u(-3e-4, 3e-4);
  std::vector<std::vector<double>> ch(2, std::vector<double>(1000));
  for (auto& c : ch)
    for (double& x : c) x = u(rng);
  ch[1][17] = 5e-4;  // the peak
  AudioOptions a;
  const double scale = wav_scale(ch, a);
  EXPECT_NEAR(peak_of(ch) * scale, std::pow(10.0, -1.0 / 20), 1e-15);  // −1 dBFS
  for (auto fmt : {AudioOptions::SampleFormat::kFloat, AudioOptions::SampleFormat::kPcm24}) {
    const std::string path = temp_path(std::string(to_string(fmt)) + ".wav");
    write_wav(path, ch, 48000, fmt, scale);
    const WavData w = read_wav(path);
    std::filesystem::remove(path);
    ASSERT_EQ(w.sample_rate, 48000);
    ASSERT_EQ(w.channels.size(), 2u);
    ASSERT_EQ(w.channels[0].size(), 1000u);
    for (int c = 0; c < 2; ++c)
      for (size_t i = 0; i < 1000; ++i) {
        const double x = ch[c][i] * scale;
        if (fmt == AudioOptions::SampleFormat::kFloat)
          ASSERT_NEAR(w.channels[c][i], x, 1e-7 * std::abs(x)) << i;
        else
          // One LSB, plus libsndfile's scale asymmetry (writes × (2²³ − 1), reads / 2²³).
          ASSERT_NEAR(w.channels[c][i], x, std::ldexp(1.0, -23) * (1 + std::abs(x))) << i;
      }
  }
  // 24-bit without normalisation: a peak above full scale is an error, not clipping.
  a.normalize = false;
  a.gain = 3000;
  a.format = AudioOptions::SampleFormat::kPcm24;
  try {
    wav_scale(ch, a);
    FAIL() << "no error for a clipping 24-bit file";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("clip"), std::string::npos) << e.what();
  }
  a.format = AudioOptions::SampleFormat::kFloat;  // float keeps values above 1
  EXPECT_EQ(wav_scale(ch, a), 3000);
}

TEST(ForceFile, ErrorsNameTheFileAndLine) {
  const std::string path = temp_path("force.csv");
  {
    std::ofstream f(path);
    f << "# a force\ntime,force\n0,0\n0.001,oops\n";
  }
  try {
    read_force_file(path);
    FAIL();
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find(path + ":4:"), std::string::npos) << e.what();
  }
  {
    std::ofstream f(path);
    f << "0,0\n0.002,1\n0.001,2\n";
  }
  try {
    read_force_file(path);
    FAIL();
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find(path + ":3:"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("does not increase"), std::string::npos) << e.what();
  }
  std::filesystem::remove(path);
  // A missing file at construction of the synthesizer.
  StringSpec spec;
  spec.excitation = "type = \"force-file\"\nposition = 0.3\nfile = \"/nonexistent/f.csv\"";
  const SimulationConfig cfg = config_of(spec);
  try {
    ModalSynthesizer s(modal_basis(cfg), *cfg.excitation, *cfg.audio);
    FAIL();
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("/nonexistent/f.csv"), std::string::npos) << e.what();
  }
}

template <typename F>
void expect_invalid(F&& f, const std::string& needle) {
  try {
    f();
    ADD_FAILURE() << "no std::invalid_argument (expected one naming " << needle << ")";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find(needle), std::string::npos) << e.what();
  }
}

TEST(Synthesis, BadInputNamesTheField) {
  const SimulationConfig cfg = config_of(StringSpec{});
  const ModalBasis b = modal_basis(cfg);
  expect_invalid([&] {
    AudioOptions a = *cfg.audio;
    a.pickups = {0.5, 0.7};
    ModalSynthesizer s(b, *cfg.excitation, a);
  }, "pickup");
  expect_invalid([&] {
    Excitation e = *cfg.excitation;
    e.position = 1.5;
    modal_basis(cfg.model, *cfg.string, e, cfg.losses, *cfg.audio);
  }, "excitation.position");
  expect_invalid([&] {
    Excitation e = *cfg.excitation;
    e.hammer_mass = 0;
    ModalSynthesizer s(b, e, *cfg.audio);
  }, "excitation.hammer_mass");
  expect_invalid([&] {
    AudioOptions a = *cfg.audio;
    a.modes = -2;
    modal_basis(cfg.model, *cfg.string, *cfg.excitation, cfg.losses, a);
  }, "audio.modes");
  expect_invalid([&] {
    ModalBasis bad = b;
    bad.sigma[3] = 2 * bad.omega[3];
    ModalSynthesizer s(bad, *cfg.excitation, *cfg.audio);
  }, "sigma[3]");
  expect_invalid([&] {
    ModalBasis bad = b;
    bad.bridge.pop_back();
    bad.validate();
  }, "bridge");
  // The config reader names the key.
  StringSpec spec;
  spec.audio = "modes = -1";
  try {
    config_of(spec);
    FAIL();
  } catch (const ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("audio.modes"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace liebeam
