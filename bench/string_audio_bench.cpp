/// @file string_audio_bench.cpp
/// Real-time factor (seconds of sound per second of CPU time) of the
/// nonlinear piano C4 string (the built-in piano-c4 example: strike, T60
/// losses, one velocity pickup, its tolerance) at 44.1 kHz, N = 25 (the
/// example), 32, 50, 100, 200 elements, on the energy–momentum scheme
/// (oversampling 1: Δt = 1/44100 s) with the native Newton and with the Ceres
/// reference solver (the baseline of the native one, same binary, same run),
/// and on the implicit scheme. The implicit scheme is unstable on this stiff string above
/// Δt ≈ 2√(ρJ₂/T) = 1.56 µs (implicit_scheme.hpp), so it runs at oversampling
/// 16 (Δt = 1.417 µs), where it is stable: its factor includes the 16 steps
/// per sample.
///
/// One benchmark iteration = one output sample (`oversampling` steps, the
/// StringDriver and the AudioRecorder included), after 3 ms of warm-up (the
/// hammer's contact lasts 2.1 ms), so that the free vibration that makes up
/// the sound is timed.
/// Counters: real_time_factor (audio seconds per wall second), steps_per_sample.
///
///   build/bench/string_audio_bench --benchmark_out=sa.json --benchmark_out_format=json
///   python3 bench/report.py sa.json

#include <cmath>
#include <memory>
#include <string>

#include "bench_common.hpp"
#include "liebeam/config.hpp"
#include "liebeam/excitation.hpp"

namespace {

using liebeam::Scheme;

void BM_StringAudio(benchmark::State& state, Scheme scheme, int oversampling,
                    liebeam::NonlinearSolver solver) {
  const int N = static_cast<int>(state.range(0));
  const liebeam::SimulationConfig cfg = liebeam::parse_config(
      liebeam::example_config("piano-c4"), "<piano-c4>",
      {"string.elements=" + std::to_string(N), "audio.oversampling=" + std::to_string(oversampling),
       std::string("integrator.scheme=") + liebeam::to_string(scheme),
       std::string("integrator.solver=") + liebeam::to_string(solver)});
  const liebeam::NonlinearString string = liebeam::make_nonlinear_string(cfg);
  std::unique_ptr<liebeam::Integrator> integrator =
      liebeam::make_integrator(string.model, string.initial, cfg.integrator);
  liebeam::StringDriver driver(*integrator, string);
  liebeam::AudioRecorder recorder(string, *cfg.audio);
  const long planned = cfg.audio->samples() * oversampling;
  driver.begin(*integrator, planned);
  recorder.begin(*integrator, planned);
  const long warm_up = std::lround(3e-3 * cfg.audio->sample_rate) * oversampling;
  for (long k = 0; k < warm_up; ++k) {
    integrator->step();
    driver.observe(*integrator);
    recorder.observe(*integrator);
  }
  long samples = 0;
  for (auto _ : state) {
    try {
      for (int k = 0; k < oversampling; ++k) {
        integrator->step();
        driver.observe(*integrator);
        recorder.observe(*integrator);
      }
    } catch (const liebeam::StepFailure& f) {
      state.SkipWithError(f.what());
      break;
    }
    ++samples;
  }
  const double seconds_of_sound = static_cast<double>(samples) / cfg.audio->sample_rate;
  state.counters["real_time_factor"] = benchmark::Counter(seconds_of_sound, benchmark::Counter::kIsRate);
  state.counters["steps_per_sample"] = oversampling;
  state.counters["nodes"] = N + 1;
  state.counters["dt"] = cfg.integrator.dt;
}

using liebeam::NonlinearSolver;

BENCHMARK_CAPTURE(BM_StringAudio, energy_momentum, Scheme::kEnergyMomentum, 1,
                  NonlinearSolver::kNewton)
    ->ArgName("N")->Arg(25)->Arg(32)->Arg(50)->Arg(100)->Arg(200)->Unit(benchmark::kMicrosecond)
    ->MinTime(1.0);
BENCHMARK_CAPTURE(BM_StringAudio, energy_momentum_ceres, Scheme::kEnergyMomentum, 1,
                  NonlinearSolver::kCeres)
    ->ArgName("N")->Arg(25)->Arg(50)->Arg(100)->Unit(benchmark::kMicrosecond)->MinTime(1.0);
BENCHMARK_CAPTURE(BM_StringAudio, implicit, Scheme::kImplicit, 16, NonlinearSolver::kNewton)
    ->ArgName("N")->Arg(25)->Arg(50)->Arg(100)->Unit(benchmark::kMicrosecond)->MinTime(1.0);

}  // namespace

BENCHMARK_MAIN();
