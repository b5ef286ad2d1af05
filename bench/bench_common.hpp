#pragma once
/// @file bench_common.hpp
/// Problems and baselines shared by the benchmark binaries.
///
/// Baselines are measured in every binary so that figures can be quoted as
/// ratios that do not depend much on the (noisy) machine:
///   BM_Baseline_Lu6     one fixed-size 6×6 partial-pivoting LU solve
///   BM_Baseline_Cayley  one evaluation of cay(ξ) ∈ SE(3)

#include <benchmark/benchmark.h>
#include <malloc.h>

#include <Eigen/LU>
#include <cmath>
#include <exception>
#include <memory>
#include <numbers>
#include <vector>

#include "liebeam/beam_model.hpp"
#include "liebeam/integrator.hpp"
#include "liebeam/retraction.hpp"

namespace liebeam::bench {

/// As the CLI's main: keep glibc from returning the Ceres solver's per-solve
/// work arrays to the system, so that Ceres-path figures are not inflated
/// by mmap/trim (the native solvers do not allocate in a step).
inline const bool kMallocTuned = [] {
  mallopt(M_MMAP_THRESHOLD, 32 * 1024 * 1024);
  mallopt(M_TRIM_THRESHOLD, 128 * 1024 * 1024);
  return true;
}();

/// A free steel arc (quarter circle, radius 1 m, 5 mm round section).
inline BeamModel free_arc(int elements) {
  BeamModel model;
  model.reference = ReferenceShape::arc(Vector3::Zero(), Vector3::UnitX(), Vector3::UnitY(),
                                        /*radius=*/1.0, /*angle=*/std::numbers::pi / 2, elements);
  model.properties = BeamProperties::from_section(
      Section::circle(0.005), Material::from_poisson(/*density=*/7850, /*young=*/2.0e11, /*poisson=*/0.3));
  return model;
}

/// Thrown with a uniform velocity and spun about an axis off its plane, so
/// that every solve does real work.
inline InitialConditions thrown_and_spun() {
  InitialConditions initial;
  initial.velocity = Vector3(1.0, -0.5, 2.0);          // m/s
  initial.angular_velocity = Vector3(3.0, -2.0, 5.0);  // rad/s
  return initial;
}

/// The stiff steel wire at audio rate
/// [docs/validation.md, "Reference problems: Steel wire"]: ρ = 7850, E = 2e11,
/// ν = 0.3, radius 0.5 mm, length 0.6 m, pinned–pinned, stretched by α = 4e-3
/// (T = αEA ≈ 628 N).
struct SteelWire {
  static constexpr double kLength = 0.6, kRadius = 0.5e-3, kStretch = 4e-3;
  BeamModel model;
  InitialConditions initial;

  /// Reference = the unstretched straight wire along E₁; initial poses
  /// r = (1+α)X, R = I; initial velocity v(s) = amplitude·sin(πs/L) E₂.
  explicit SteelWire(int elements, double amplitude = 0.1) {
    model.reference = ReferenceShape::straight(Vector3::Zero(), Vector3::UnitX(), kLength, elements);
    model.properties = BeamProperties::from_section(
        Section::circle(kRadius), Material::from_poisson(7850, 2.0e11, 0.3));
    model.start = Support::kPinned;
    model.end = Support::kPinned;
    for (int a = 0; a <= elements; ++a) {
      const Se3& G = model.reference.poses[a];
      initial.poses.emplace_back(G.R, (1 + kStretch) * G.r);
      const double s = kLength * a / elements;
      Vector6 xi = Vector6::Zero();
      if (a > 0 && a < elements)
        xi.tail<3>() = amplitude * std::sin(std::numbers::pi * s / kLength) * Vector3::UnitY();
      initial.body_twists.push_back(xi);
    }
  }
};

}  // namespace liebeam::bench

/// Baselines, one copy per binary (include this header in exactly one .cpp
/// per benchmark executable).
namespace {

/// Solve A x = b with a fixed-size 6×6 partial-pivoting LU.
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

/// One Cayley map evaluation cay(ξ) = (cay(ω), (I − ω^/2)⁻¹ v).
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
