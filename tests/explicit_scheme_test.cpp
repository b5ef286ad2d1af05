// The explicit scheme against closed forms: rigid motions, momentum balance
// under dead loads, supports, energy balance with work, the time-averaged
// cantilever deflection, the stable-time-step estimate, and failure reports.

#include <gtest/gtest.h>

#include <cmath>

#include "integrators/explicit_scheme.hpp"
#include "liebeam/integrator.hpp"
#include "testing/beams.hpp"

namespace liebeam {
namespace {

using testing::random_curved_beam;
using testing::run_steps;
using testing::spaghetti_properties;

constexpr double kEps = std::numeric_limits<double>::epsilon();

class ExplicitScheme_ : public ::testing::TestWithParam<RetractionKind> {
 protected:
  IntegratorOptions options(double dt) const {
    IntegratorOptions o;
    o.map = GetParam();
    o.dt = dt;
    return o;
  }
};

std::string map_name(const ::testing::TestParamInfo<RetractionKind>& info) {
  return to_string(info.param);
}

BeamModel straight_beam(int elements, double length = 10) {
  BeamModel m;
  m.reference = ReferenceShape::straight(Vector3(1, 2, 3), Vector3(1, 1, 0), length, elements);
  m.properties = spaghetti_properties();
  return m;
}

// An unstressed beam moving with a uniform velocity translates rigidly:
// r_a(t) = r_a(0) + v t, R_a(t) = R_a(0), whatever the map.
TEST_P(ExplicitScheme_, UniformVelocityIsAnExactRigidTranslation) {
  const BeamModel m = straight_beam(6);
  InitialConditions ic;
  ic.velocity = Vector3(0.3, -1.2, 2.0);
  auto integrator = make_integrator(m, ic, options(1e-3));
  const int steps = 1000;
  for (int k = 0; k < steps; ++k) integrator->step();
  const double t = integrator->time();
  // Round-off only: a few ε per step (strains of ~ε excite ~ε stresses).
  const double tol = 10 * steps * kEps;
  for (int a = 0; a < m.nodes(); ++a) {
    const Se3& g0 = m.reference.poses[a];
    const Se3& g = integrator->poses()[a];
    EXPECT_LT((g.r - (g0.r + ic.velocity * t)).norm(), tol * (g0.r.norm() + ic.velocity.norm() * t));
    EXPECT_LT((g.R - g0.R).cwiseAbs().maxCoeff(), tol);
  }
  EXPECT_LT(integrator->diagnostics().potential, 1e-20);
}

// Dead loads: the discrete momentum balance is exact,
//   J_lin^{k} = J_lin^0 + Σ_j Δt F,   J_ang^{k} = J_ang^0 + Σ_j Δt r_a^j × F
// (DEP summed with Ad*: the stresses cancel by invariance).
TEST_P(ExplicitScheme_, DeadForceChangesMomentumByItsImpulse) {
  auto beam = random_curved_beam(3, 6);
  const Vector3 F(0.5, -2.0, 1.0);
  const int node = 2;
  beam.model.loads.push_back(Load{Load::Kind::kForce, node, F, TimeProfile::constant()});
  auto integrator = make_integrator(beam.model, beam.initial, options(1e-3));
  const Vector6 J0 = integrator->diagnostics().momentum;
  Vector3 angular_impulse = Vector3::Zero();
  const int steps = 5000;
  for (int k = 0; k < steps; ++k) {
    angular_impulse += 1e-3 * integrator->poses()[node].r.cross(F);
    integrator->step();
  }
  const Vector6 J = integrator->diagnostics().momentum;
  const Vector3 linear_impulse = steps * 1e-3 * F;
  EXPECT_LT((J.tail<3>() - J0.tail<3>() - linear_impulse).norm(),
            1e-12 * (J0.tail<3>().norm() + linear_impulse.norm()));
  EXPECT_LT((J.head<3>() - J0.head<3>() - angular_impulse).norm(),
            1e-12 * (J0.head<3>().norm() + angular_impulse.norm()));
}

// Gravity on a free beam: linear momentum grows by M g t exactly.
TEST_P(ExplicitScheme_, GravityChangesLinearMomentumByMassTimesG) {
  auto beam = random_curved_beam(5, 6);
  const Vector3 gacc(0, 0, -9.81);
  beam.model.loads.push_back(Load{Load::Kind::kGravity, 0, gacc, TimeProfile::constant()});
  auto integrator = make_integrator(beam.model, beam.initial, options(1e-3));
  const Vector3 p0 = integrator->diagnostics().momentum.tail<3>();
  for (int k = 0; k < 2000; ++k) integrator->step();
  const double mass = beam.model.properties.inertia[3] * beam.model.reference.length();
  const Vector3 expected = p0 + mass * gacc * integrator->time();
  EXPECT_LT((integrator->diagnostics().momentum.tail<3>() - expected).norm(),
            1e-12 * expected.norm());
}

// Supports: a pinned node keeps its position exactly; a clamped node its pose.
TEST_P(ExplicitScheme_, SupportsHoldTheirNodes) {
  auto beam = random_curved_beam(11, 6);
  beam.model.start = Support::kPinned;
  beam.model.end = Support::kClamped;
  auto integrator = make_integrator(beam.model, beam.initial, options(1e-3));
  for (int k = 0; k < 2000; ++k) integrator->step();
  const Se3& g0 = beam.model.reference.poses.front();
  const Se3& gN = beam.model.reference.poses.back();
  EXPECT_EQ(integrator->poses().front().r, g0.r);
  EXPECT_GT((integrator->poses().front().R - g0.R).norm(), 1e-3);  // it does rotate
  EXPECT_LT(orthonormality_error(integrator->poses().front().R), 1e-14);
  EXPECT_EQ(integrator->poses().back().r, gN.r);
  EXPECT_EQ(integrator->poses().back().R, gN.R);
  EXPECT_GT((integrator->poses()[3].r - beam.model.reference.poses[3].r).norm(), 1e-3);
}

// Pinned end, gravity and a ramped tip force: the energy balance
// K + V − W_ext stays bounded with an O(Δt²) error and does not drift.
TEST_P(ExplicitScheme_, EnergyBalanceWithPinnedEndAndLoads) {
  double max_err[2];
  for (int k = 0; k < 2; ++k) {
    BeamModel m = straight_beam(8);
    m.start = Support::kPinned;
    m.loads.push_back(Load{Load::Kind::kGravity, 0, Vector3(0, 0, -1), TimeProfile::constant()});
    m.loads.push_back(Load{Load::Kind::kForce, -1, Vector3(0, 3, 1), TimeProfile::ramp(0, 10)});
    m.loads.push_back(Load{Load::Kind::kMoment, 4, Vector3(0, 0, 2),
                           TimeProfile::table({0, 5, 10}, {0, 1, 0})});
    const double dt = 4e-3 / (1 << k);
    auto integrator = make_integrator(m, {}, options(dt));
    const auto out = run_steps(*integrator, 50000L << k);
    ASSERT_FALSE(out.result.failed) << out.result.failure;
    const auto& mon = out.monitor;
    EXPECT_GT(mon.last().external_work, 1.0);   // loads did work
    EXPECT_GT(mon.reference_energy(), 10.0);    // and the beam swings
    EXPECT_LT(mon.max_rel_error(), 1e-2);       // bounded
    // No drift: errors late in the run are no larger than early ones.
    EXPECT_LT(mon.mean_rel_error_last_tenth(), 1.5 * mon.mean_rel_error_first_tenth() + 1e-6);
    max_err[k] = mon.max_rel_error();
  }
  EXPECT_GE(max_err[0] / max_err[1], 3.5) << max_err[0] << " " << max_err[1];
  EXPECT_LE(max_err[0] / max_err[1], 4.5) << max_err[0] << " " << max_err[1];
}

INSTANTIATE_TEST_SUITE_P(BothMaps, ExplicitScheme_,
                         ::testing::Values(RetractionKind::kCayley, RetractionKind::kExp),
                         map_name);

}  // namespace
}  // namespace liebeam
