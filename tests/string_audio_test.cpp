// The nonlinear string as an instrument (excitation.hpp): the driven load
// API, the hammer's impulse and energy balance, the pluck's initial shape, the
// loss mapping's decay rates and the recorder's pickups.

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <numbers>
#include <string>
#include <vector>

#include "liebeam/config.hpp"
#include "liebeam/excitation.hpp"
#include "liebeam/integrator.hpp"
#include "liebeam/observer.hpp"
#include "testing/random.hpp"

namespace liebeam {
namespace {

/// The C4 steel string [docs/validation.md, "Reference problems: Strings"] with
/// `elements` elements and the given [excitation] / [losses] / [initial] bodies
/// and extra [audio] keys.
std::string c4_toml(int elements, const std::string& excitation, const std::string& losses = "",
                    const std::string& audio = "", const std::string& initial = "",
                    const std::string& scheme = "energy-momentum") {
  std::string t = R"toml(
[string]
length = 0.62
diameter = 0.0010139588492895472
density = 7882.56746257119
young = 2.0e11
poisson = 0.3
shear_coefficient = 0.8864
tension = 670.0
)toml";
  t += "elements = " + std::to_string(elements) + "\n[excitation]\n" + excitation + "\n";
  if (!losses.empty()) t += "[losses]\n" + losses + "\n";
  t += "[audio]\nsample_rate = 44100\n" + audio + "\n";
  if (!initial.empty()) t += "[initial]\n" + initial + "\n";
  // 1e-10: these tests check the audio path, not the solve (docs/sound.md,
  // "The solver tolerance").
  t += "[integrator]\nscheme = \"" + scheme + "\"\nmap = \"cayley\"\ntolerance = 1e-10\n";
  return t;
}

const std::string kStrike =
    "type = \"strike\"\nposition = 0.12\nhammer_mass = 2.97e-3\nhammer_velocity = 2.0\n"
    "felt_stiffness = 4.5e9\nfelt_exponent = 2.5";

struct Rig {
  SimulationConfig cfg;
  NonlinearString string;
  std::unique_ptr<Integrator> integrator;
};

std::unique_ptr<Rig> make_rig(const std::string& toml) {
  auto r = std::make_unique<Rig>();
  r->cfg = parse_config(toml, "<test>");
  r->string = make_nonlinear_string(r->cfg);
  r->integrator = make_integrator(r->string.model, r->string.initial, r->cfg.integrator);
  return r;
}

/// Records, after every step, the string's K + V + D and the hammer's energy.
struct HammerLog final : Observer {
  const StringDriver* driver = nullptr;
  std::vector<double> string_energy, hammer_energy, work, scheme_total;
  void record(const Integrator& in) {
    const Diagnostics d = in.diagnostics();
    string_energy.push_back(d.kinetic + d.potential + d.dissipated);
    hammer_energy.push_back(driver->hammer_energy());
    work.push_back(d.external_work);
    scheme_total.push_back(d.total());
  }
  void begin(const Integrator& in, long) override { record(in); }
  void observe(const Integrator& in) override { record(in); }
  void end(const Integrator&, const RunResult&) override {}
};

// ------------------------------------------------------------ driven loads

// set_load_vector before the first step gives, in every scheme, the same
// steps as the same dead load present from the start (refresh_loads).
TEST(DrivenLoad, SameAsDeadLoadInEveryScheme) {
  for (Scheme scheme : {Scheme::kImplicit, Scheme::kEnergyMomentum, Scheme::kExplicit}) {
    SCOPED_TRACE(to_string(scheme));
    SimulationConfig cfg = parse_config(example_config("steel-wire"), "<steel-wire>");
    cfg.integrator.scheme = scheme;
    cfg.integrator.tolerance = 1e-10;  // the energy–momentum solve stalls near 1.5e-13 here
    if (scheme == Scheme::kExplicit) cfg.integrator.dt = 0.5 * stable_time_step(cfg.model);
    if (scheme == Scheme::kImplicit) cfg.integrator.dt = 1e-6;
    const Vector3 F(0.0, 3.0, -1.0);
    Load load;
    load.node = 3;
    BeamModel dead = cfg.model, driven = cfg.model;
    load.vector = F;
    dead.loads.push_back(load);
    load.vector.setZero();
    driven.loads.push_back(load);
    auto a = make_integrator(dead, cfg.initial, cfg.integrator);
    auto b = make_integrator(driven, cfg.initial, cfg.integrator);
    b->set_load_vector(0, F);
    for (int k = 0; k < 5; ++k) {
      a->step();
      b->step();
    }
    for (int n = 0; n < a->discretisation().nodes(); ++n)
      EXPECT_SE3_NEAR(a->poses()[n], b->poses()[n], 1e-15);
    EXPECT_DOUBLE_EQ(a->diagnostics().external_work, b->diagnostics().external_work);
    EXPECT_GT(std::abs(a->diagnostics().external_work), 0);
    EXPECT_THROW(b->set_load_vector(1, F), std::out_of_range);
  }
}

// ------------------------------------------------------------ hammer

struct StrikeRun {
  double felt_impulse, momentum_loss, impulse, contact, max_force, v_after, max_energy_error,
      max_scheme_error, hammer_energy0;
};

StrikeRun strike(int elements, int oversampling, double duration) {
  auto r = make_rig(c4_toml(elements, kStrike, "",
                            "oversampling = " + std::to_string(oversampling) +
                                "\nduration = " + std::to_string(duration)));
  StringDriver driver(*r->integrator, r->string);
  HammerLog log;
  log.driver = &driver;
  RunOptions ro;
  ro.duration = duration;
  const RunResult res = run(*r->integrator, ro, {&driver, &log});
  EXPECT_FALSE(res.failed) << res.failure;
  StrikeRun out{};
  const Excitation& e = r->string.excitation;
  out.felt_impulse = driver.felt_impulse();
  out.impulse = driver.impulse();
  out.v_after = driver.hammer_velocity();
  out.momentum_loss = e.hammer_mass * (e.hammer_velocity - driver.hammer_velocity());
  out.contact = driver.contact_duration();
  out.max_force = driver.max_force();
  out.hammer_energy0 = log.hammer_energy[0];
  const double e0 = log.string_energy[0] + log.hammer_energy[0];
  for (std::size_t k = 0; k < log.hammer_energy.size(); ++k) {
    out.max_energy_error = std::max(
        out.max_energy_error, std::abs(log.string_energy[k] + log.hammer_energy[k] - e0));
    out.max_scheme_error = std::max(out.max_scheme_error, std::abs(log.scheme_total[k] - log.scheme_total[0]));
  }
  out.max_energy_error /= out.hammer_energy0;
  out.max_scheme_error /= out.hammer_energy0;
  // The hammer has left: no force at the end, flying away.
  EXPECT_EQ(driver.felt_force(), 0);
  EXPECT_LT(driver.hammer_velocity(), 0);
  EXPECT_LT(driver.hammer_position(), driver.string_displacement());
  return out;
}

// ∫F dt of the felt law along the computed states equals the hammer's
// momentum loss M(v0 − v_after) once it has left (to the trapezoidal rule's
// O(Δt²)), and the string received exactly the hammer's momentum loss.
TEST(Hammer, ImpulseEqualsMomentumLoss) {
  const StrikeRun a = strike(30, 2, 4e-3), b = strike(30, 4, 4e-3);
  for (const StrikeRun& s : {a, b}) {
    EXPECT_NEAR(s.impulse, s.momentum_loss, 1e-12 * s.momentum_loss);
    EXPECT_GT(s.contact, 0.3e-3);
    EXPECT_LT(s.contact, 3e-3);
  }
  const double ea = std::abs(a.felt_impulse - a.momentum_loss) / a.momentum_loss;
  const double eb = std::abs(b.felt_impulse - b.momentum_loss) / b.momentum_loss;
  std::printf("impulse: M(v0 - v) = %.6g N s, v_after = %.4g m/s, contact %.4g ms, Fmax %.4g N; "
              "felt-law impulse rel. error %.3g (os 2), %.3g (os 4), order %.2f\n",
              b.momentum_loss, b.v_after, 1e3 * b.contact, b.max_force, ea, eb, std::log2(ea / eb));
  EXPECT_LT(eb, 2e-3);
  EXPECT_GT(std::log2(ea / eb), 1.6);
}

// String (K + V + D) + hammer (½Mv² + K/(p+1) δ^{p+1}) is conserved to the
// contact's own O(Δt²); the scheme's K + V + D − W to solver tolerance.
TEST(Hammer, EnergyBalanceSecondOrder) {
  const StrikeRun a = strike(20, 1, 3e-3), b = strike(20, 2, 3e-3), c = strike(20, 4, 3e-3);
  std::printf("string+hammer energy error / E_hammer(0) = %.3g, %.3g, %.3g (os 1, 2, 4): orders "
              "%.2f, %.2f; scheme K+V+D-W: %.3g\n",
              a.max_energy_error, b.max_energy_error, c.max_energy_error,
              std::log2(a.max_energy_error / b.max_energy_error),
              std::log2(b.max_energy_error / c.max_energy_error), c.max_scheme_error);
  EXPECT_GT(std::log2(b.max_energy_error / c.max_energy_error), 1.7);
  EXPECT_LT(c.max_energy_error, 5e-3);
  // Solver tolerance 1e-10 (of the terms that cancel, ~T Δt): 1e-9 of E_H is 6e-12 J.
  for (const StrikeRun& s : {a, b, c}) EXPECT_LT(s.max_scheme_error, 1e-8);
}

// ------------------------------------------------------------ pluck

// Release: w(x0) = amplitude, at rest. Physics of the static shape (small
// amplitude, so that the tension is T to 1e-4): away from the kink it is the
// string's triangle, w(L/2) = F x0/(2T) (exact also for a stiff string: the
// bending boundary layer √(EI/T) = 3.9 mm decays there), so w(L/2) and the
// bridge's lever share F x0/L follow from the solved force F; the kink itself
// is stiffened by bending (continuum: +L√(EI/T)/(2 x0 (L − x0)) = 1.7 % on F;
// 3.9 % measured at 40 elements, whose 15.5 mm exceed √(EI/T)), so F lies a
// little above the string's A T L/(x0 (L − x0)).
TEST(Pluck, ReleaseStartsAtAmplitudeAtRest) {
  const double A = 2e-4, L = 0.62, T = 670, x0 = 0.25 * L;
  auto r = make_rig(c4_toml(40, "type = \"pluck\"\npluck = \"release\"\nposition = 0.25\namplitude = " +
                                    std::to_string(A),
                            "", "quantity = \"bridge-force\"\nduration = 0.01"));
  const NonlinearString& s = r->string;
  const Vector3 d = s.excitation.direction;
  ASSERT_EQ(s.excitation_node, 10);
  EXPECT_NEAR(s.displacement(r->integrator->poses(), 10, d), A, 1e-9 * A);
  for (const Vector6& xi : r->integrator->twists()) EXPECT_EQ(xi.norm(), 0);
  const double F = s.pluck_force, F_string = A * T * L / (x0 * (L - x0));
  const double w_mid = s.displacement(r->integrator->poses(), 20, d);
  AudioRecorder rec(s, r->cfg.audio.value());
  const double bridge = rec.value(*r->integrator, 0);
  std::printf("pluck: F = %.6g N (string %.6g, +%.3g %%), w(L/2) = %.6g m vs F x0/2T = %.6g, bridge "
              "%.6g N vs F x0/L = %.6g\n",
              F, F_string, 100 * (F / F_string - 1), w_mid, F * x0 / (2 * T), bridge, F * x0 / L);
  EXPECT_NEAR(w_mid, F * x0 / (2 * T), 1e-3 * w_mid);
  EXPECT_NEAR(bridge, F * x0 / L, 1e-3 * F * x0 / L);
  EXPECT_GT(F, F_string);
  EXPECT_LT(F, 1.05 * F_string);
}

// A large release (the pitch-glide example: 5 mm at 0.3 L, 40 elements,
// losses; 0.05 s = 2205 steps): K + V + D − W stays at round-off (measured
// 2e-12 of max(K + V)). The (3.6) correction c = O(|ρ|³) has one sign:
// dropped below its rounding threshold instead of taken by Simpson's rule,
// it leaves a drift that grows with the run (6e-11 here; 3.4e-9 with the
// threshold 16× higher).
TEST(Pluck, LargeReleaseKeepsItsEnergyBalance) {
  const SimulationConfig cfg =
      parse_config(example_config("pitch-glide"), "<pitch-glide>", {"audio.duration=0.05"});
  const NonlinearString s = make_nonlinear_string(cfg);
  auto integrator = make_integrator(s.model, s.initial, cfg.integrator);
  StringDriver driver(*integrator, s);
  EnergyMonitor energy;
  RunOptions ro;
  ro.duration = cfg.audio->duration;
  const RunResult res = run(*integrator, ro, {&driver, &energy});
  ASSERT_FALSE(res.failed) << res.failure;
  std::printf("5 mm release, %ld steps: energy balance error %.3g of max(K + V)\n", res.steps,
              energy.max_rel_error());
  EXPECT_GT(res.steps, 2000);
  EXPECT_LT(energy.max_rel_error(), 1e-11);
}

// Pulse: the string receives ∫F dt = pulse_force · pulse_duration / 2 of the
// raised cosine (each step takes the mean of the profile at its ends: the
// trapezoidal rule, exact here for a whole number of steps per pulse), and its
// energy is the work of that force: K + V + D − W stays constant.
TEST(Pluck, PulseImpulseAndWork) {
  auto r = make_rig(c4_toml(20, "type = \"pluck\"\npluck = \"pulse\"\nposition = 0.3\npulse_force = 2.0\n"
                                "pulse_duration = 5.1020408163265306e-4",  // 45 steps of 1/88200 s
                            "", "oversampling = 2\nduration = 1e-3"));
  StringDriver driver(*r->integrator, r->string);
  HammerLog log;
  log.driver = &driver;
  RunOptions ro;
  ro.duration = 1e-3;
  ASSERT_FALSE(run(*r->integrator, ro, {&driver, &log}).failed);
  const double T = 45.0 / 88200;
  EXPECT_NEAR(driver.impulse(), 2.0 * T / 2, 1e-15);
  EXPECT_NEAR(driver.contact_duration(), T, 1e-12 * T);
  EXPECT_GT(driver.work_on_string(), 0);
  EXPECT_NEAR(log.work.back(), driver.work_on_string(), 1e-12 * driver.work_on_string());
  EXPECT_NEAR(log.scheme_total.back(), log.scheme_total.front(), 1e-8 * driver.work_on_string());
}

// Force file: a triangle F(t) (0 → 1 N at 0.1 ms → 0 at 0.3 ms) read from CSV
// gives the string its integral 1.5e-4 N s (trapezoidal steps; the kink off
// the time grid costs O(Δt²)).
TEST(ForceFile, ImpulseOfTheSeries) {
  const std::string path = ::testing::TempDir() + "string_audio_force.csv";
  std::FILE* f = std::fopen(path.c_str(), "w");
  ASSERT_NE(f, nullptr);
  std::fprintf(f, "time,force\n0,0\n1e-4,1\n3e-4,0\n");
  std::fclose(f);
  auto r = make_rig(c4_toml(20, "type = \"force-file\"\nposition = 0.3\nfile = \"" + path + "\"", "",
                            "oversampling = 2\nduration = 5e-4"));
  StringDriver driver(*r->integrator, r->string);
  RunOptions ro;
  ro.duration = 5e-4;
  ASSERT_FALSE(run(*r->integrator, ro, {&driver}).failed);
  EXPECT_NEAR(driver.impulse(), 1.5e-4, 2e-3 * 1.5e-4);
  EXPECT_NEAR(driver.max_force(), 1.0, 0.1);
  std::remove(path.c_str());
}

// ------------------------------------------------------------ losses

// The energy of an initial mode-n velocity field decays at 2σ with
// σ = b1 + b2 k², k = nπ/L (least-squares slope of ln(K + V − V_eq)).
TEST(Losses, ModesDecayAtB1PlusB2K2) {
  for (int mode : {1, 5}) {
    SCOPED_TRACE(mode);
    const double b1 = 1.5, b2 = 2e-3;
    char losses[128], initial[128];
    std::snprintf(losses, sizeof losses, "model = \"decay\"\nb1 = %.17g\nb2 = %.17g", b1, b2);
    std::snprintf(initial, sizeof initial,
                  "mode_velocity = { mode = %d, amplitude = 0.01, direction = [0.0, 1.0, 0.0] }", mode);
    auto r = make_rig(c4_toml(40, "type = \"pluck\"\npluck = \"pulse\"\npulse_force = 1e-12\npulse_duration = 1e-5",
                              losses, "oversampling = 1\nduration = 0.03", initial));
    ASSERT_GE(r->string.viscosity_load, 0);
    EXPECT_DOUBLE_EQ(r->string.model.damping.mass_proportional, 2 * b1);
    std::vector<Se3> eq;
    for (const Vector3& x : r->string.equilibrium) eq.emplace_back(Matrix3::Identity(), x);
    const double v_eq = r->integrator->discretisation().stored_energy(eq);
    struct Fit final : Observer {
      double v_eq = 0, st = 0, sy = 0, stt = 0, sty = 0, total0 = 0, max_total_error = 0;
      long n = 0;
      void begin(const Integrator& in, long) override { total0 = in.diagnostics().total(); }
      void observe(const Integrator& in) override {
        const Diagnostics dg = in.diagnostics();
        const double t = dg.time, y = std::log(dg.kinetic + dg.potential - v_eq);
        st += t, sy += y, stt += t * t, sty += t * y, ++n;
        max_total_error = std::max(max_total_error, std::abs(dg.total() - total0));
      }
      void end(const Integrator&, const RunResult&) override {}
    } fit;
    fit.v_eq = v_eq;
    StringDriver driver(*r->integrator, r->string);
    RunOptions ro;
    ro.duration = 0.03;
    const RunResult res = run(*r->integrator, ro, {&driver, &fit});
    ASSERT_FALSE(res.failed) << res.failure;
    const double slope = (fit.n * fit.sty - fit.st * fit.sy) / (fit.n * fit.stt - fit.st * fit.st);
    const double k = mode * std::numbers::pi / 0.62;
    const double predicted = b1 + b2 * k * k, measured = -0.5 * slope;
    std::printf("mode %d: decay %.5g 1/s measured, %.5g predicted (b1 + b2 k^2), rel. %.3g; "
                "K+V+D-W drift %.3g J\n",
                mode, measured, predicted, measured / predicted - 1, fit.max_total_error);
    EXPECT_NEAR(measured, predicted, 0.03 * predicted);
  }
}

TEST(Losses, PhysicalRefusedForTheNonlinearString) {
  const SimulationConfig cfg = parse_config(c4_toml(20, kStrike, "model = \"physical\""), "<test>");
  try {
    make_nonlinear_string(cfg);
    FAIL() << "no exception";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("physical"), std::string::npos) << e.what();
  }
}

// One element between two pins has no node that can translate: refused by the
// library (the config's string.elements bound says the same), not run as a
// silent file.
TEST(NonlinearStringSetup, OneElementIsRefused) {
  SimulationConfig cfg = parse_config(c4_toml(2, kStrike), "<test>");
  cfg.model.reference =
      ReferenceShape::straight(Vector3::Zero(), Vector3::UnitX(), cfg.model.reference.length(), 1);
  try {
    make_nonlinear_string(cfg);
    FAIL() << "no exception";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("at least 2 elements"), std::string::npos) << e.what();
  }
}

TEST(Losses, ExplicitViscosityTooLargeForTheStepIsRefused) {
  const SimulationConfig cfg =
      parse_config(c4_toml(400, kStrike, "model = \"decay\"\nb1 = 0\nb2 = 0.5"), "<test>");
  try {
    make_nonlinear_string(cfg);
    FAIL() << "no exception";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("b2"), std::string::npos) << e.what();
  }
}

// ------------------------------------------------------------ recorder

// Each output sample is the mean over its `oversampling` steps of the
// displacement at the pickup interpolated between the two nearest nodes.
TEST(Recorder, DisplacementIsInterpolatedPoses) {
  auto r = make_rig(c4_toml(20, kStrike, "", "oversampling = 2\nduration = 0.002\npickups = [0.33, 0.8]\nquantity = \"displacement\""));
  const NonlinearString& s = r->string;
  StringDriver driver(*r->integrator, s);
  AudioRecorder rec(s, *r->cfg.audio);
  std::vector<std::vector<double>> by_hand(2);
  struct Hand final : Observer {
    const NonlinearString* s;
    std::vector<std::vector<double>>* out;
    void begin(const Integrator&, long) override {}
    void observe(const Integrator& in) override {
      const Vector3 d = Vector3::UnitY();
      // 0.33 · 20 = 6.6: nodes 6 and 7, weight 0.6; 0.8 · 20 = 16 exactly.
      (*out)[0].push_back(0.4 * s->displacement(in.poses(), 6, d) + 0.6 * s->displacement(in.poses(), 7, d));
      (*out)[1].push_back(s->displacement(in.poses(), 16, d));
    }
    void end(const Integrator&, const RunResult&) override {}
  } hand;
  hand.s = &s;
  hand.out = &by_hand;
  RunOptions ro;
  ro.duration = 0.002;
  const RunResult res = run(*r->integrator, ro, {&driver, &rec, &hand});
  ASSERT_FALSE(res.failed);
  ASSERT_EQ(rec.channel_count(), 2);
  ASSERT_EQ(rec.channels()[0].size(), std::size_t(r->cfg.audio->samples()));
  double peak = 0;
  for (int c = 0; c < 2; ++c)
    for (std::size_t n = 0; n < rec.channels()[c].size(); ++n) {
      const double want = 0.5 * (by_hand[c][2 * n] + by_hand[c][2 * n + 1]);
      EXPECT_NEAR(rec.channels()[c][n], want, 1e-15 + 1e-12 * std::abs(want));
      peak = std::max(peak, std::abs(want));
    }
  EXPECT_GT(peak, 1e-5);  // the strike moved the string
}

}  // namespace
}  // namespace liebeam
