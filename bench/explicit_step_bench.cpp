/// @file explicit_step_bench.cpp
/// Cost per node-step of the explicit variational scheme [DESIGN.md §2],
/// swept over N = 16 … 1024 elements, for both retractions.
///
/// Problem: a free steel arc (quarter circle, radius 1 m, 5 mm round
/// section), thrown with a uniform velocity and spun about an axis off its
/// plane, so that every node's 6×6 Newton solve does real work; Δt is half
/// the stable estimate. The integrator is built outside the timed loop; one
/// benchmark iteration is one time step, and items_processed = steps × nodes,
/// so Google Benchmark's items_per_second is node-steps per second.
///
/// Baselines measured in the same binary so that figures can be quoted as
/// ratios that do not depend much on the machine:
///   BM_Baseline_Lu6     one fixed-size 6×6 partial-pivoting LU solve
///   BM_Baseline_Cayley  one evaluation of cay(ξ) ∈ SE(3)
/// bench/report.py turns the JSON output into the figures table.

#include <benchmark/benchmark.h>

#include <Eigen/LU>
#include <cmath>
#include <exception>
#include <memory>
#include <numbers>
#include <string>

#include "liebeam/beam_model.hpp"
#include "liebeam/integrator.hpp"
#include "liebeam/retraction.hpp"

namespace {

using liebeam::RetractionKind;

liebeam::BeamModel free_arc(int elements) {
  liebeam::BeamModel model;
  model.reference = liebeam::ReferenceShape::arc(
      liebeam::Vector3::Zero(), liebeam::Vector3::UnitX(), liebeam::Vector3::UnitY(),
      /*radius=*/1.0, /*angle=*/std::numbers::pi / 2, elements);
  model.properties = liebeam::BeamProperties::from_section(
      liebeam::Section::circle(0.005),
      liebeam::Material::from_poisson(/*density=*/7850, /*young=*/2.0e11, /*poisson=*/0.3));
  model.start = liebeam::Support::kFree;
  model.end = liebeam::Support::kFree;
  return model;
}

liebeam::InitialConditions thrown_and_spun() {
  liebeam::InitialConditions initial;
  initial.velocity = liebeam::Vector3(1.0, -0.5, 2.0);          // m/s
  initial.angular_velocity = liebeam::Vector3(3.0, -2.0, 5.0);  // rad/s
  return initial;
}

/// One iteration = one step of the whole beam; Arg(0) = N elements.
void BM_ExplicitStep(benchmark::State& state, RetractionKind map) {
  const int elements = static_cast<int>(state.range(0));
  const liebeam::BeamModel model = free_arc(elements);
  liebeam::IntegratorOptions options;
  options.scheme = liebeam::Scheme::kExplicit;
  options.map = map;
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

BENCHMARK_CAPTURE(BM_ExplicitStep, cayley, RetractionKind::kCayley)->Apply(ElementCounts);
BENCHMARK_CAPTURE(BM_ExplicitStep, exp, RetractionKind::kExp)->Apply(ElementCounts);

/// Baseline: solve A x = b with a fixed-size 6×6 partial-pivoting LU.
void BM_Baseline_Lu6(benchmark::State& state) {
  Eigen::Matrix<double, 6, 6> a = Eigen::Matrix<double, 6, 6>::Random();
  a.diagonal().array() += 6.0;
  Eigen::Matrix<double, 6, 1> b = Eigen::Matrix<double, 6, 1>::Random();
  for (auto _ : state) {
    benchmark::DoNotOptimize(a);
    benchmark::DoNotOptimize(b);
    Eigen::Matrix<double, 6, 1> x = a.partialPivLu().solve(b);
    benchmark::DoNotOptimize(x);
  }
  state.SetItemsProcessed(static_cast<int64_t>(state.iterations()));
}
BENCHMARK(BM_Baseline_Lu6);

/// Baseline: one Cayley map evaluation cay(ξ) = (cay(ω), (I − ω^/2)⁻¹ v).
void BM_Baseline_Cayley(benchmark::State& state) {
  liebeam::Vector6 xi;
  xi << 0.3, -0.2, 0.1, 1.0, 0.5, -0.25;
  for (auto _ : state) {
    benchmark::DoNotOptimize(xi);
    liebeam::Se3 g = liebeam::CayleyMap::tau<double>(xi);
    benchmark::DoNotOptimize(g);
  }
  state.SetItemsProcessed(static_cast<int64_t>(state.iterations()));
}
BENCHMARK(BM_Baseline_Cayley);

}  // namespace

BENCHMARK_MAIN();
