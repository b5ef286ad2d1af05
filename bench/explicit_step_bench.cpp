/// @file explicit_step_bench.cpp
/// Cost per node-step of the explicit variational scheme [docs/design.md §2],
/// swept over N = 16 … 1024 elements, for both retractions and both node
/// solvers (native Newton; ceres::TinySolver as the baseline).
///
/// Problem: a free steel arc (quarter circle, radius 1 m, 5 mm round
/// section), thrown with a uniform velocity and spun about an axis off its
/// plane, so that every node's 6×6 Newton solve does real work; Δt is half
/// the stable estimate. The integrator is built outside the timed loop; one
/// benchmark iteration is one time step, and items_processed = steps × nodes,
/// so Google Benchmark's items_per_second is node-steps per second.
///
/// Baselines (bench_common.hpp) are measured in the same binary so that
/// figures can be quoted as ratios.
/// bench/report.py turns the JSON output into the figures table.

#include "bench_common.hpp"

namespace {

using liebeam::RetractionKind;
using liebeam::bench::free_arc;
using liebeam::bench::thrown_and_spun;

/// One iteration = one step of the whole beam; Arg(0) = N elements.
void BM_ExplicitStep(benchmark::State& state, RetractionKind map, liebeam::NonlinearSolver solver) {
  const int elements = static_cast<int>(state.range(0));
  const liebeam::BeamModel model = free_arc(elements);
  liebeam::IntegratorOptions options;
  options.scheme = liebeam::Scheme::kExplicit;
  options.map = map;
  options.solver = solver;
  options.dt = 0.5 * liebeam::stable_time_step(model);

  std::unique_ptr<liebeam::Integrator> integrator;
  try {
    integrator = liebeam::make_integrator(model, thrown_and_spun(), options);
  } catch (const std::exception& e) {
    state.SkipWithError(e.what());
    return;
  }

  double iterations = 0;  // sum over steps of the largest Newton count
  for (auto _ : state) {
    try {
      const liebeam::StepStatus& status = integrator->step();
      iterations += status.max_iterations;
    } catch (const std::exception& e) {
      state.SkipWithError(e.what());
      break;
    }
  }
  const auto nodes = static_cast<int64_t>(model.nodes());
  state.SetItemsProcessed(static_cast<int64_t>(state.iterations()) * nodes);
  state.counters["nodes"] = static_cast<double>(nodes);
  state.counters["dt"] = options.dt;
  state.counters["newton_max_iters"] =
      state.iterations() > 0 ? iterations / static_cast<double>(state.iterations()) : 0.0;
}

void ElementCounts(benchmark::internal::Benchmark* b) {
  for (int n : {16, 32, 64, 128, 256, 512, 1024}) b->Arg(n);
  b->ArgName("N")->Unit(benchmark::kMicrosecond);
}

// The native node solve (kNewton) and ceres::TinySolver (kCeres, its baseline).
BENCHMARK_CAPTURE(BM_ExplicitStep, cayley, RetractionKind::kCayley, liebeam::NonlinearSolver::kNewton)
    ->Apply(ElementCounts);
BENCHMARK_CAPTURE(BM_ExplicitStep, exp, RetractionKind::kExp, liebeam::NonlinearSolver::kNewton)
    ->Apply(ElementCounts);
BENCHMARK_CAPTURE(BM_ExplicitStep, cayley_tinysolver, RetractionKind::kCayley,
                  liebeam::NonlinearSolver::kCeres)
    ->Apply(ElementCounts);
BENCHMARK_CAPTURE(BM_ExplicitStep, exp_tinysolver, RetractionKind::kExp,
                  liebeam::NonlinearSolver::kCeres)
    ->Apply(ElementCounts);

}  // namespace

BENCHMARK_MAIN();
