/// @file steel_wire_bench.cpp
/// Time to solution for the stiff steel wire at audio rate (docs/validation.md,
/// "Reference problems: Steel wire"; bench_common.hpp: SteelWire, 8 elements,
/// pinned–pinned, α = 4e-3, first-mode velocity 0.1 m/s) over 0.1 s of
/// simulated time:
///   BM_SteelWire/explicit          explicit scheme at the largest Δt ≤ its
///                                  stable estimate that divides 1/44100 s
///   BM_SteelWire/implicit          implicit variational scheme at the largest
///                                  Δt dividing 1/44100 s below 0.9 × its
///                                  stability limit 2√(ρJ₂/T) (Cayley; docs/schemes.md, "Implicit")
///   BM_SteelWire/energy_momentum   energy–momentum scheme,    Δt = 1/44100 s
/// Each benchmark runs the whole 0.1 s once per iteration (wall time = time
/// to solution). Accuracy is measured in the same binary against a
/// reference: the explicit scheme at a quarter of its stable Δt, which for
/// these low modes is time-converged far below the figures compared. Counter
/// `rel_error` = max over the 1/44100 s samples of the mid-wire transverse
/// displacement error, divided by its maximum; `steps`, `dt` also reported.
/// All schemes share the same spatial discretisation, so the reference is
/// the same semi-discrete solution for all of them.

#include <algorithm>
#include <map>
#include <string>

#include "bench_common.hpp"

namespace {

using liebeam::RetractionKind;
using liebeam::Scheme;

constexpr int kElements = 8;
constexpr double kDuration = 0.1;
constexpr double kAudioDt = 1.0 / 44100;
const long kSamples = std::lround(kDuration / kAudioDt);

/// Steps per audio sample for the explicit scheme at `fraction` of its
/// stable estimate.
long substeps(double fraction) {
  const liebeam::bench::SteelWire w(kElements);
  return static_cast<long>(std::ceil(kAudioDt / (fraction * liebeam::stable_time_step(w.model))));
}

/// Mid-wire transverse displacement at every audio sample (size kSamples+1).
std::vector<double> run(Scheme scheme, long steps_per_sample, RetractionKind map) {
  const liebeam::bench::SteelWire w(kElements);
  liebeam::IntegratorOptions options;
  options.scheme = scheme;
  options.map = map;
  options.dt = kAudioDt / static_cast<double>(steps_per_sample);
  auto integrator = liebeam::make_integrator(w.model, w.initial, options);
  std::vector<double> y;
  y.reserve(kSamples + 1);
  y.push_back(integrator->poses()[kElements / 2].r.y());
  for (long k = 0; k < kSamples; ++k) {
    for (long i = 0; i < steps_per_sample; ++i) integrator->step();
    y.push_back(integrator->poses()[kElements / 2].r.y());
  }
  return y;
}

const std::vector<double>& reference() {
  static const std::vector<double> ref = run(Scheme::kExplicit, substeps(0.25), RetractionKind::kCayley);
  return ref;
}

/// Steps per audio sample for the implicit scheme: its measured stability
/// law Δt* = 2√(ρJ₂/T) (Cayley), with a 10 % margin.
long implicit_substeps() {
  const liebeam::bench::SteelWire w(kElements);
  const double T = liebeam::bench::SteelWire::kStretch * w.model.properties.stiffness[3];
  const double limit = 2 * std::sqrt(w.model.properties.inertia[1] / T);
  return static_cast<long>(std::ceil(kAudioDt / (0.9 * limit)));
}

void BM_SteelWire(benchmark::State& state, Scheme scheme) {
  const long per_sample = scheme == Scheme::kExplicit   ? substeps(1.0)
                          : scheme == Scheme::kImplicit ? implicit_substeps()
                                                        : 1;
  std::vector<double> y;
  try {
    reference();
    for (auto _ : state) y = run(scheme, per_sample, RetractionKind::kCayley);
  } catch (const std::exception& e) {
    state.SkipWithError(e.what());
    return;
  }
  const std::vector<double>& ref = reference();
  double err = 0, peak = 0;
  for (std::size_t k = 0; k < ref.size(); ++k) {
    err = std::max(err, std::abs(y[k] - ref[k]));
    peak = std::max(peak, std::abs(ref[k]));
  }
  state.counters["rel_error"] = err / peak;
  state.counters["steps"] = static_cast<double>(per_sample * kSamples);
  state.counters["dt"] = kAudioDt / static_cast<double>(per_sample);
}

BENCHMARK_CAPTURE(BM_SteelWire, explicit, Scheme::kExplicit)
    ->Iterations(1)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK_CAPTURE(BM_SteelWire, implicit, Scheme::kImplicit)
    ->Iterations(1)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK_CAPTURE(BM_SteelWire, energy_momentum, Scheme::kEnergyMomentum)
    ->Iterations(1)->Unit(benchmark::kMillisecond)->UseRealTime();

}  // namespace

BENCHMARK_MAIN();
