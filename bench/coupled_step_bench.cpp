/// @file coupled_step_bench.cpp
/// Cost per step of the coupled schemes [DESIGN.md §3] — the implicit
/// variational and the energy–momentum schemes, whose step is one
/// block-tridiagonal nonlinear solve over all nodes — swept over
/// N = 16 … 1024 elements, for both retractions.
///
/// Problem: the free steel arc of explicit_step_bench.cpp, thrown and spun,
/// at Δt = 10 × the explicit scheme's stable estimate for that N (the regime
/// these schemes exist for). One benchmark iteration is one time step;
/// items_processed = steps × nodes, so items_per_second is node-steps per
/// second, comparable with BM_ExplicitStep. Counter `newton_max_iters` is the
/// mean solver (Levenberg–Marquardt) iteration count per step. Both schemes
/// run at the default tolerance 1e-13 (at this Δt the energy–momentum
/// residual stalls at 2e-13 … 2e-12, growing with N; those steps are accepted
/// by its round-off test (3.14)).
///
/// bench/report.py prints one table per scheme, as ratios to the baseline
/// (bench_common.hpp) measured in the same binary.

#include "bench_common.hpp"

namespace {

using liebeam::RetractionKind;
using liebeam::Scheme;

void BM_CoupledStep(benchmark::State& state, Scheme scheme, RetractionKind map) {
  const int elements = static_cast<int>(state.range(0));
  const liebeam::BeamModel model = liebeam::bench::free_arc(elements);
  liebeam::IntegratorOptions options;
  options.scheme = scheme;
  options.map = map;
  options.dt = 10 * liebeam::stable_time_step(model);

  std::unique_ptr<liebeam::Integrator> integrator;
  try {
    integrator = liebeam::make_integrator(model, liebeam::bench::thrown_and_spun(), options);
  } catch (const std::exception& e) {
    state.SkipWithError(e.what());
    return;
  }
  double iterations = 0, solve_seconds = 0;
  for (auto _ : state) {
    try {
      const liebeam::StepStatus& status = integrator->step();
      iterations += status.max_iterations;
      solve_seconds += status.solve_seconds;
    } catch (const std::exception& e) {
      state.SkipWithError(e.what());
      break;
    }
  }
  const auto nodes = static_cast<int64_t>(model.nodes());
  const double steps = static_cast<double>(state.iterations());
  state.SetItemsProcessed(static_cast<int64_t>(state.iterations()) * nodes);
  state.counters["nodes"] = static_cast<double>(nodes);
  state.counters["dt"] = options.dt;
  state.counters["newton_max_iters"] = steps > 0 ? iterations / steps : 0.0;
  state.counters["solver_s_per_step"] = steps > 0 ? solve_seconds / steps : 0.0;
}

void ElementCounts(benchmark::internal::Benchmark* b) {
  for (int n : {16, 32, 64, 128, 256, 512, 1024}) b->Arg(n);
  b->ArgName("N")->Unit(benchmark::kMicrosecond);
}

void BM_ImplicitStep(benchmark::State& state, RetractionKind map) {
  BM_CoupledStep(state, Scheme::kImplicit, map);
}
void BM_EnergyMomentumStep(benchmark::State& state, RetractionKind map) {
  BM_CoupledStep(state, Scheme::kEnergyMomentum, map);
}

BENCHMARK_CAPTURE(BM_ImplicitStep, cayley, RetractionKind::kCayley)->Apply(ElementCounts);
BENCHMARK_CAPTURE(BM_ImplicitStep, exp, RetractionKind::kExp)->Apply(ElementCounts);
BENCHMARK_CAPTURE(BM_EnergyMomentumStep, cayley, RetractionKind::kCayley)->Apply(ElementCounts);
BENCHMARK_CAPTURE(BM_EnergyMomentumStep, exp, RetractionKind::kExp)->Apply(ElementCounts);

}  // namespace

BENCHMARK_MAIN();
