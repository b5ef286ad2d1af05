/// @file synth_bench.cpp
/// Real-time factor of modal synthesis (synthesis.hpp) at 44.1 kHz
/// [docs/benchmarks.md, "Modal synthesis"]:
/// a struck string with 100 and 400 modes, oversampling 1 and 4, one pickup
/// (velocity). Counters: `rtf` = seconds of sound per second of CPU time,
/// `ns_per_mode_step` = CPU time per mode and internal step. The baseline
/// BM_Baseline_Rotation2x2 applies the same number of 2×2 rotations (one
/// per mode and internal step, the arithmetic core of the exact update,
/// structure of arrays) plus a dot product for the output, so that the
/// modal figures can be quoted as ratios to it (bench/report.py).
///
/// The basis is explicit (no eigen-solve in the benchmark): a bass string,
/// f1 = 27.5 Hz, L = 2 m, μ = 0.05 kg/m, f_n = n f1 √(1 + B n²) with B = 1e-5
/// (400 modes up to 17.7 kHz, below Nyquist), M-normalised shapes
/// φ_n = √(2/(μL)) sin(nπx/L), σ_n = 0.5 + 2e-4 k_n²; a 10 g hammer at 1/8.

#include <benchmark/benchmark.h>

#include <cmath>
#include <cstdio>
#include <numbers>
#include <vector>

#include "bench_common.hpp"
#include "liebeam/config.hpp"
#include "liebeam/synthesis.hpp"

namespace {

using liebeam::AudioOptions;
using liebeam::Excitation;
using liebeam::ModalBasis;

constexpr double kPi = std::numbers::pi;
constexpr double kDuration = 0.25;  // [s] of sound per iteration

ModalBasis bass_string(int modes) {
  const double f1 = 27.5, L = 2.0, mu = 0.05, B = 1e-5, x0 = L / 8, xp = 0.77 * L;
  ModalBasis b;
  b.length = L;
  b.pickup.assign(1, {});
  const double a = std::sqrt(2 / (mu * L));
  for (int n = 1; n <= modes; ++n) {
    const double k = n * kPi / L;
    b.omega.push_back(2 * kPi * n * f1 * std::sqrt(1 + B * n * n));
    b.sigma.push_back(0.5 + 2e-4 * k * k);
    b.n.push_back(n);
    b.plane.push_back(2);
    b.excitation.push_back(a * std::sin(k * x0));
    b.pickup[0].push_back(a * std::sin(k * xp));
    b.bridge.push_back(0);
    b.initial.push_back(0);
  }
  b.available = modes;
  b.plane_modes = modes;
  return b;
}

AudioOptions audio(int oversampling) {
  AudioOptions a;
  a.sample_rate = 44100;
  a.oversampling = oversampling;
  a.duration = kDuration;
  a.pickups = {0.77};
  a.quantity = AudioOptions::Quantity::kVelocity;
  return a;
}

Excitation hammer() {
  Excitation e;
  e.type = Excitation::Type::kStrike;
  e.position = 1.0 / 8;
  e.hammer_mass = 10e-3;
  e.hammer_velocity = 3.0;
  e.felt_stiffness = 1e10;
  e.felt_exponent = 2.5;
  return e;
}

void set_counters(benchmark::State& state, long mode_steps) {
  const double it = static_cast<double>(state.iterations());
  state.counters["rtf"] = benchmark::Counter(kDuration * it, benchmark::Counter::kIsRate);
  state.counters["ns_per_mode_step"] =
      benchmark::Counter(static_cast<double>(mode_steps) * it * 1e-9,
                         benchmark::Counter::kIsRate | benchmark::Counter::kInvert);
  state.SetItemsProcessed(static_cast<int64_t>(static_cast<double>(mode_steps) * it));
}

/// The timed loop: whole runs; returns the internal steps of one.
long run_all(benchmark::State& state, liebeam::ModalSynthesizer& synth) {
  long steps = 0;
  for (auto _ : state) {
    liebeam::SynthesisResult r = synth.run();
    benchmark::DoNotOptimize(r.channels[0].data());
    steps = r.internal_steps;
  }
  return steps;
}

/// Args: modes, oversampling.
void BM_ModalSynth(benchmark::State& state) {
  const int modes = static_cast<int>(state.range(0)), os = static_cast<int>(state.range(1));
  liebeam::ModalSynthesizer synth(bass_string(modes), hammer(), audio(os));
  set_counters(state, run_all(state, synth) * modes);
}
BENCHMARK(BM_ModalSynth)
    ->ArgNames({"modes", "os"})
    ->Args({100, 1})
    ->Args({100, 4})
    ->Args({400, 1})
    ->Args({400, 4})
    ->Unit(benchmark::kMillisecond);

/// The same count of 2×2 rotations (x, y) ← (c x − s y, s x + c y), one per mode
/// and internal step, and one output dot product per output sample.
void BM_Baseline_Rotation2x2(benchmark::State& state) {
  const int modes = static_cast<int>(state.range(0)), os = static_cast<int>(state.range(1));
  const long samples = audio(os).samples();
  std::vector<double> x(modes, 1e-3), y(modes, 0), c(modes), s(modes), w(modes, 0.1);
  for (int i = 0; i < modes; ++i) {
    c[i] = std::cos(0.01 * (i + 1));
    s[i] = std::sin(0.01 * (i + 1));
  }
  std::vector<double> out(static_cast<size_t>(samples));
  for (auto _ : state) {
    for (long j = 0; j < samples; ++j) {
      double acc = 0;
      for (int i = 0; i < modes; ++i) acc += w[i] * y[i];
      out[static_cast<size_t>(j)] = acc;
      for (int k = 0; k < os; ++k)
        for (int i = 0; i < modes; ++i) {
          const double xi = x[i];
          x[i] = c[i] * xi - s[i] * y[i];
          y[i] = s[i] * xi + c[i] * y[i];
        }
    }
    benchmark::DoNotOptimize(out.data());
    benchmark::ClobberMemory();
  }
  set_counters(state, (samples - 1) * os * modes);
}
BENCHMARK(BM_Baseline_Rotation2x2)
    ->ArgNames({"modes", "os"})
    ->Args({100, 1})
    ->Args({100, 4})
    ->Args({400, 1})
    ->Args({400, 4})
    ->Unit(benchmark::kMillisecond);

/// The piano-c4 example as it is (its own elements), 0.25 s.
void BM_ModalSynthPianoC4(benchmark::State& state) {
  liebeam::SimulationConfig cfg = liebeam::parse_config(
      liebeam::example_config("piano-c4"), "<piano-c4>", {"audio.duration=0.25"},
      liebeam::ConfigUse::kSynth);
  liebeam::ModalSynthesizer synth(liebeam::modal_basis(cfg), *cfg.excitation, *cfg.audio);
  set_counters(state, run_all(state, synth) * synth.basis().size());
  state.counters["modes"] = synth.basis().size();
}
BENCHMARK(BM_ModalSynthPianoC4)->Unit(benchmark::kMillisecond);

/// Order 1 against order 2 (Volterra, synthesis.hpp) on piano-c4 at
/// `liebeam synth`'s default 200 elements (or the example's own 25), strike,
/// 0.25 s, the lowest `modes` transverse modes (0: all below Nyquist: 54 at
/// 200 elements). Order 1 records the velocity at 0.8 L, order 2 the axial
/// bridge force (its own output). Counters: `rtf`, `modes` (order 1),
/// `terms` (quadratic source terms per internal step), `modes2` (order-2
/// modes). The basis (eigen-solve and coefficients) is built outside the
/// timed loop. Args: order, modes, oversampling, elements.
void BM_VolterraPianoC4(benchmark::State& state) {
  const int order = static_cast<int>(state.range(0)), modes = static_cast<int>(state.range(1)),
            os = static_cast<int>(state.range(2)), elements = static_cast<int>(state.range(3));
  liebeam::SimulationConfig cfg = liebeam::parse_config(
      liebeam::example_config("piano-c4"), "<piano-c4>",
      {"string.elements=" + std::to_string(elements), "audio.duration=0.25", "synth.order=" + std::to_string(order),
       "audio.modes=" + std::to_string(modes), "audio.oversampling=" + std::to_string(os),
       order == 2 ? "audio.quantity=\"axial-bridge-force\"" : "audio.quantity=\"velocity\""},
      liebeam::ConfigUse::kSynth);
  liebeam::ModalSynthesizer synth(liebeam::modal_basis(cfg), *cfg.excitation, *cfg.audio);
  set_counters(state, run_all(state, synth) * synth.basis().size());
  state.counters["modes"] = synth.basis().size();
  state.counters["terms"] = static_cast<double>(synth.basis().second.source_terms());
  state.counters["modes2"] = synth.basis().second.size();
}
BENCHMARK(BM_VolterraPianoC4)
    ->ArgNames({"order", "modes", "os", "N"})
    ->ArgsProduct({{1, 2}, {10, 20, 30, 40, 0}, {1}, {200}})
    ->ArgsProduct({{1, 2}, {0}, {2}, {200}})
    ->ArgsProduct({{1, 2}, {0}, {1}, {25}})
    ->Unit(benchmark::kMillisecond);

/// The string of tests/volterra_long_test.cpp: the C4 string's wire at 4800 N
/// (stretch 3 %, f1 = 712 Hz), 20 elements, 20 periods (28 ms) at
/// Δt = 1/(44100·8) s, started with transverse mode velocities. Arg: 1 =
/// order-1 synthesis, 2 = order 2, 0 = the full string (energy–momentum).
/// With the errors of that test (docs/validation.md) this is the table of
/// the README's "Sound": the cost of each model in one run.
void BM_VolterraValidationString(benchmark::State& state) {
  const int model = static_cast<int>(state.range(0));
  const double mu = 6.3387e-3, rho = 7850, E = 2e11, A = mu / rho, alpha = 670 / (E * A);
  char text[1024];
  std::snprintf(text, sizeof text,
                "[string]\nlength = 0.62\nelements = 20\ndiameter = %.17g\ndensity = %.17g\n"
                "young = 2.0e11\npoisson = 0.3\nshear_coefficient = 0.8864\ntension = 4800.0\n"
                "[excitation]\ntype = \"pluck\"\nposition = 0.25\namplitude = 1e-5\n"
                "[audio]\nsample_rate = 44100\noversampling = 8\nduration = 0.0281\n"
                "quantity = \"axial-bridge-force\"\nnormalize = false\n[synth]\norder = %d\n",
                2 * std::sqrt(A / kPi), rho * (1 + alpha), model == 0 ? 1 : model);
  const liebeam::SimulationConfig cfg =
      liebeam::parse_config(text, "<volterra-string>", {}, liebeam::ConfigUse::kSynth);
  const double duration = cfg.audio->duration;
  if (model > 0) {
    liebeam::ModalSynthesizer synth(liebeam::modal_basis(cfg), *cfg.excitation, *cfg.audio);
    run_all(state, synth);
  } else {
    liebeam::InitialConditions init = cfg.initial;
    init.body_twists.assign(cfg.model.nodes(), liebeam::Vector6::Zero());
    for (int a = 1; a < cfg.model.nodes() - 1; ++a)  // mode 1's velocity shape, 1e-5 m peak
      init.body_twists[a][4] = 1e-5 * 2 * kPi * 712 * std::sin(kPi * a / cfg.model.elements());
    liebeam::IntegratorOptions io;
    io.scheme = liebeam::Scheme::kEnergyMomentum;
    io.dt = cfg.audio->time_step();
    const long steps = std::lround(duration / io.dt);
    for (auto _ : state) {
      auto integ = liebeam::make_integrator(cfg.model, init, io);
      for (long j = 0; j < steps; ++j) integ->step();
      benchmark::DoNotOptimize(integ->poses().data());
    }
  }
  state.counters["rtf"] =
      benchmark::Counter(duration * static_cast<double>(state.iterations()), benchmark::Counter::kIsRate);
}
BENCHMARK(BM_VolterraValidationString)->ArgName("model")->Arg(1)->Arg(2)->Arg(0)->Unit(benchmark::kMillisecond);

}  // namespace

BENCHMARK_MAIN();
