/// @file coupled_step_bench.cpp
/// Cost per step of the coupled schemes [docs/design.md §3] — the implicit
/// variational and the energy–momentum schemes, whose step is one
/// block-tridiagonal nonlinear solve over all nodes — swept over
/// N = 16 … 1024 elements, for both retractions and both solvers (the
/// native block-tridiagonal Newton; Ceres, the reference, as its baseline).
///
/// Problem: the free steel arc of explicit_step_bench.cpp, thrown and spun,
/// at Δt = 10 × the explicit scheme's stable estimate for that N (the regime
/// these schemes exist for). One benchmark iteration is one time step;
/// items_processed = steps × nodes, so items_per_second is node-steps per
/// second, comparable with BM_ExplicitStep. Counter `newton_iters` is the
/// mean number of solver iterations per step (simplified-Newton iterations
/// for the native solver, Levenberg–Marquardt ones for Ceres). Both schemes
/// run at the default tolerance 1e-13 (steps whose residual stalls at its
/// round-off floor above it are accepted by the schemes' round-off test).
///
/// bench/report.py prints one table per scheme, as ratios to the baseline
/// (bench_common.hpp) measured in the same binary.

#include "bench_common.hpp"

namespace {

using liebeam::RetractionKind;
using liebeam::Scheme;

void BM_CoupledStep(benchmark::State& state, Scheme scheme, RetractionKind map,
                    liebeam::NonlinearSolver solver, int threads = 1) {
  const int elements = static_cast<int>(state.range(0));
  const liebeam::BeamModel model = liebeam::bench::free_arc(elements);
  liebeam::IntegratorOptions options;
  options.scheme = scheme;
  options.map = map;
  options.solver = solver;
  options.threads = threads;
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
      iterations += status.iterations;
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
  state.counters["newton_iters"] = steps > 0 ? iterations / steps : 0.0;
  state.counters["solver_s_per_step"] = steps > 0 ? solve_seconds / steps : 0.0;
}

void ElementCounts(benchmark::internal::Benchmark* b) {
  for (int n : {16, 32, 64, 128, 256, 512, 1024}) b->Arg(n);
  b->ArgName("N")->Unit(benchmark::kMicrosecond);
}

using liebeam::NonlinearSolver;

void BM_ImplicitStep(benchmark::State& state, RetractionKind map, NonlinearSolver solver) {
  BM_CoupledStep(state, Scheme::kImplicit, map, solver);
}
void BM_EnergyMomentumStep(benchmark::State& state, RetractionKind map, NonlinearSolver solver) {
  BM_CoupledStep(state, Scheme::kEnergyMomentum, map, solver);
}

BENCHMARK_CAPTURE(BM_ImplicitStep, cayley, RetractionKind::kCayley, NonlinearSolver::kNewton)
    ->Apply(ElementCounts);
BENCHMARK_CAPTURE(BM_ImplicitStep, exp, RetractionKind::kExp, NonlinearSolver::kNewton)
    ->Apply(ElementCounts);
BENCHMARK_CAPTURE(BM_EnergyMomentumStep, cayley, RetractionKind::kCayley, NonlinearSolver::kNewton)
    ->Apply(ElementCounts);
BENCHMARK_CAPTURE(BM_EnergyMomentumStep, exp, RetractionKind::kExp, NonlinearSolver::kNewton)
    ->Apply(ElementCounts);
// Threads: the element loops on 1 and 2 threads at N = 200 and 1000, timed
// by wall clock (CPU time would count one thread); Arg(1) = threads.
void BM_EnergyMomentumThreads(benchmark::State& state) {
  BM_CoupledStep(state, Scheme::kEnergyMomentum, RetractionKind::kCayley, NonlinearSolver::kNewton,
                 static_cast<int>(state.range(1)));
  state.counters["threads"] = static_cast<double>(state.range(1));
}
BENCHMARK(BM_EnergyMomentumThreads)
    ->ArgNames({"N", "threads"})
    ->Args({200, 1})->Args({200, 2})->Args({1000, 1})->Args({1000, 2})
    ->Unit(benchmark::kMicrosecond)->UseRealTime();

BENCHMARK_CAPTURE(BM_ImplicitStep, cayley_ceres, RetractionKind::kCayley, NonlinearSolver::kCeres)
    ->Apply(ElementCounts);
BENCHMARK_CAPTURE(BM_EnergyMomentumStep, cayley_ceres, RetractionKind::kCayley,
                  NonlinearSolver::kCeres)
    ->Apply(ElementCounts);

}  // namespace

BENCHMARK_MAIN();
