#pragma once
// Test fixtures: beams with known physics (dimensionless benchmark constants
// of Simo & Vu-Quoc, a steel wire) and random curved free beams.

#include <random>
#include <vector>

#include "liebeam/beam_model.hpp"
#include "liebeam/integrator.hpp"
#include "liebeam/observer.hpp"
#include "liebeam/retraction.hpp"

namespace liebeam::testing {

/// EA = GA = 1e4, EI = GJ = 100, ρA = 1, ρJ = (20, 10, 10): the flying
/// spaghetti constants of Simo & Vu-Quoc (1988), shared by many benchmarks.
inline BeamProperties spaghetti_properties() {
  return BeamProperties::from_constants(1e4, 1e4, 1e4, 100, 100, 100, 1, Vector3(20, 10, 10));
}

/// A free beam whose stress-free shape is a random space curve (each
/// element a random screw of length ~1.25 with curvature ~0.3 and small
/// shear), with random body twists of size `twist_scale` at every node.
struct RandomBeam {
  BeamModel model;
  InitialConditions initial;
};

inline RandomBeam random_curved_beam(unsigned seed, int elements, double twist_scale = 0.5) {
  std::mt19937 rng(seed);
  std::normal_distribution<double> n(0, 1);
  std::vector<Se3> poses;
  Se3 g;
  for (int a = 0; a <= elements; ++a) {
    poses.push_back(g);
    Vector6 x;
    x << 0.3 * n(rng), 0.3 * n(rng), 0.3 * n(rng), 1.25, 0.02 * n(rng), 0.02 * n(rng);
    g = g * ExpMap::tau<double>(x);
  }
  RandomBeam b;
  b.model.reference = ReferenceShape::from_poses(poses);
  b.model.properties = spaghetti_properties();
  for (int a = 0; a <= elements; ++a) {
    Vector6 t;
    for (int i = 0; i < 6; ++i) t[i] = twist_scale * n(rng);
    b.initial.body_twists.push_back(t);
  }
  return b;
}

/// Runs `steps` steps and returns the energy/momentum monitor; fails the
/// calling test (via the returned flag) if a step did not converge.
struct RunOutcome {
  EnergyMonitor monitor;
  RunResult result;
};

inline RunOutcome run_steps(Integrator& integrator, long steps) {
  RunOutcome out;
  RunOptions ro;
  ro.duration = static_cast<double>(steps) * integrator.options().dt;
  out.result = run(integrator, ro, {&out.monitor});
  return out;
}

}  // namespace liebeam::testing
