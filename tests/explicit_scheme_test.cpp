// The explicit scheme against closed forms: rigid motions, momentum balance
// under dead loads, supports, energy balance with work, the time-averaged
// cantilever deflection, the stable-time-step estimate, and failure reports.

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <iostream>
#include <utility>
#include <vector>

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

// Distributed dead loads (lumped m_a q, m_a μ): the momentum balance is exact,
//   J_lin = J_lin⁰ + Σ_j Δt q L,   J_ang = J_ang⁰ + Σ_j Δt Σ_a m_a (r_a^j × q + μ),
// and their work closes the energy balance.
TEST_P(ExplicitScheme_, DistributedForceAndMomentChangeMomentumByTheirImpulse) {
  auto beam = random_curved_beam(13, 6);
  const Vector3 q(0.2, -0.5, 0.3), mu(0.1, 0.2, -0.3);
  beam.model.loads.push_back(Load{Load::Kind::kDistributedForce, 0, q, TimeProfile::constant()});
  beam.model.loads.push_back(Load{Load::Kind::kDistributedMoment, 0, mu, TimeProfile::constant()});
  auto integrator = make_integrator(beam.model, beam.initial, options(1e-3));
  const Diagnostics d0 = integrator->diagnostics();
  const Discretisation& disc = integrator->discretisation();
  const double L = beam.model.reference.length();
  Vector3 angular_impulse = Vector3::Zero();
  const int steps = 3000;
  for (int k = 0; k < steps; ++k) {
    for (int a = 0; a < disc.nodes(); ++a)
      angular_impulse += 1e-3 * disc.node_length(a) * (integrator->poses()[a].r.cross(q) + mu);
    integrator->step();
  }
  const Diagnostics d = integrator->diagnostics();
  const Vector3 linear_impulse = steps * 1e-3 * L * q;
  EXPECT_LT((d.momentum.tail<3>() - d0.momentum.tail<3>() - linear_impulse).norm(),
            1e-12 * (d0.momentum.tail<3>().norm() + linear_impulse.norm()));
  EXPECT_LT((d.momentum.head<3>() - d0.momentum.head<3>() - angular_impulse).norm(),
            1e-12 * (d0.momentum.head<3>().norm() + angular_impulse.norm()));
  EXPECT_GT(std::abs(d.external_work), 1.0);
  EXPECT_LT(std::abs(d.total() - d0.total()), 1e-3 * (d.kinetic + d.potential));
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

// The native node solver (kNewton: Newton on the reduced equation (2.5)–(2.9),
// 3×3 direct solves) and ceres::TinySolver (kCeres) solve the same equations
// to the same test: over 300 steps they find the same poses to 1e-12 relative
// and the same momentum-map conservation (free beam), and the same energy
// balance with a pinned end, mass damping, Kelvin–Voigt and a driven pin.
struct SolverRun {
  std::vector<Se3> poses;
  Diagnostics start, end;
  double momentum_drift = 0;  ///< max_k |J^k − J^0| / |J^0|
  int max_iterations = 0;
};

SolverRun run_with_solver(const BeamModel& m, const InitialConditions& ic, IntegratorOptions o,
                          NonlinearSolver solver, int steps) {
  o.solver = solver;
  auto integrator = make_integrator(m, ic, o);
  SolverRun out;
  out.start = integrator->diagnostics();
  for (int k = 0; k < steps; ++k) {
    out.max_iterations = std::max(out.max_iterations, integrator->step().max_iterations);
    const Vector6 J = integrator->diagnostics().momentum;
    out.momentum_drift =
        std::max(out.momentum_drift, (J - out.start.momentum).norm() / out.start.momentum.norm());
  }
  out.end = integrator->diagnostics();
  out.poses = integrator->poses();
  return out;
}

/// max over nodes of |r_N − r_C| / max|r| and ‖R_N − R_C‖_max.
std::pair<double, double> pose_difference(const std::vector<Se3>& a, const std::vector<Se3>& b) {
  double dr = 0, dR = 0, scale = 0;
  for (std::size_t i = 0; i < a.size(); ++i) {
    dr = std::max(dr, (a[i].r - b[i].r).norm());
    dR = std::max(dR, (a[i].R - b[i].R).cwiseAbs().maxCoeff());
    scale = std::max(scale, b[i].r.norm());
  }
  return {dr / scale, dR};
}

TEST_P(ExplicitScheme_, NativeNewtonAndTinySolverFindTheSameSteps) {
  {
    SCOPED_TRACE("free beam");
    auto beam = random_curved_beam(17, 8);
    const SolverRun n = run_with_solver(beam.model, beam.initial, options(1e-3),
                                        NonlinearSolver::kNewton, 300);
    const SolverRun c = run_with_solver(beam.model, beam.initial, options(1e-3),
                                        NonlinearSolver::kCeres, 300);
    const auto [dr, dR] = pose_difference(n.poses, c.poses);
    std::cout << to_string(GetParam()) << " free: poses differ by " << dr << " (r), " << dR
              << " (R); momentum drift newton " << n.momentum_drift << ", ceres "
              << c.momentum_drift << "; max iterations " << n.max_iterations << " / "
              << c.max_iterations << "\n";
    EXPECT_LE(dr, 1e-12);
    EXPECT_LE(dR, 1e-12);
    EXPECT_LE(n.momentum_drift, 1e-13);
    EXPECT_LE(c.momentum_drift, 1e-13);
    EXPECT_LE((n.end.momentum - c.end.momentum).norm(), 1e-13 * c.end.momentum.norm());
    EXPECT_GT((n.poses[4].r - beam.model.reference.poses[4].r).norm(), 1e-2);  // it moved
  }
  {
    SCOPED_TRACE("pinned end, damping, driven pin");
    auto beam = random_curved_beam(23, 8);
    beam.model.start = Support::kPinned;
    beam.model.end = Support::kPinned;
    beam.model.damping.mass_proportional = 0.05;
    beam.model.damping.kelvin_voigt.setConstant(1e-4);
    EndMotion drive;
    drive.displacement = Vector3(0, 0.2, 0.1);
    drive.displacement_profile = TimeProfile::table({0, 0.1, 0.2, 0.3}, {0, 1, -1, 0});
    beam.model.end_motion = drive;
    beam.model.loads.push_back(
        Load{Load::Kind::kGravity, 0, Vector3(0, 0, -9.81), TimeProfile::constant()});
    const SolverRun n = run_with_solver(beam.model, beam.initial, options(1e-3),
                                        NonlinearSolver::kNewton, 300);
    const SolverRun c = run_with_solver(beam.model, beam.initial, options(1e-3),
                                        NonlinearSolver::kCeres, 300);
    const auto [dr, dR] = pose_difference(n.poses, c.poses);
    const double scale = c.end.kinetic + c.end.potential;
    std::cout << to_string(GetParam()) << " pinned/damped/driven: poses differ by " << dr
              << " (r), " << dR << " (R); energy balance newton "
              << (n.end.total() - n.start.total()) / scale << ", ceres "
              << (c.end.total() - c.start.total()) / scale << "; max iterations "
              << n.max_iterations << " / " << c.max_iterations << "\n";
    EXPECT_LE(dr, 1e-12);
    EXPECT_LE(dR, 1e-12);
    EXPECT_LE(std::abs(n.end.total() - c.end.total()), 1e-12 * scale);
    EXPECT_LE(std::abs(n.end.dissipated - c.end.dissipated), 1e-12 * scale);
    EXPECT_GT(c.end.dissipated, 0);
    EXPECT_GT(std::abs(c.end.external_work), 1e-3 * scale);
  }
}

INSTANTIATE_TEST_SUITE_P(BothMaps, ExplicitScheme_,
                         ::testing::Values(RetractionKind::kCayley, RetractionKind::kExp),
                         map_name);

}  // namespace
}  // namespace liebeam

namespace liebeam {
namespace {

// A thin steel wire (radius 0.5 mm): the stable-step estimate of
// stable_time_step() is the real linear stability limit of the scheme:
// bounded energy just below it, exponential blow-up 20 % above it.
BeamModel steel_wire(int elements) {
  BeamModel m;
  m.reference = ReferenceShape::straight(Vector3::Zero(), Vector3::UnitX(), 1.0, elements);
  m.properties = BeamProperties::from_section(Section::circle(5e-4),
                                              Material::from_poisson(7850, 2e11, 0.3));
  return m;
}

InitialConditions rough_velocity(int nodes) {
  InitialConditions ic;
  for (int a = 0; a < nodes; ++a) {
    Vector6 t;
    t << 1e-2 * ((a * 7) % 5 - 2), 1e-2 * ((a * 3) % 7 - 3), 1e-2 * ((a * 5) % 3 - 1),
        1e-4 * ((a * 11) % 5 - 2), 1e-4 * ((a * 13) % 7 - 3), 1e-4 * ((a * 17) % 3 - 1);
    ic.body_twists.push_back(t);
  }
  return ic;
}

TEST(StableTimeStep, EstimateIsTheLinearStabilityLimit) {
  const BeamModel m = steel_wire(16);
  const double est = stable_time_step(m);
  // Shear–rotation branch of a 0.5 mm wire: ω ≈ √(κGA/ρJ) ~ 1e7 rad/s.
  EXPECT_GT(est, 1e-8);
  EXPECT_LT(est, 1e-6);
  for (const double factor : {0.9, 1.2}) {
    IntegratorOptions o;
    o.dt = factor * est;
    o.allow_unstable_time_step = true;
    auto integrator = make_integrator(m, rough_velocity(m.nodes()), o);
    const auto out = run_steps(*integrator, 20000);
    if (factor < 1) {
      ASSERT_FALSE(out.result.failed) << out.result.failure;
      EXPECT_LT(out.monitor.max_rel_error(), 1e-2);
    } else {
      // Unstable: the energy explodes (or a solve fails once it has).
      EXPECT_TRUE(out.result.failed || out.monitor.max_rel_error() > 1.0);
    }
  }
}

TEST(StableTimeStep, RefusesLargerStepsWithTheEstimateInTheMessage) {
  const BeamModel m = steel_wire(16);
  const double est = stable_time_step(m);
  IntegratorOptions o;
  o.dt = 1.5 * est;
  try {
    make_integrator(m, {}, o);
    FAIL() << "dt above the stable estimate was accepted";
  } catch (const std::invalid_argument& e) {
    const std::string msg = e.what();
    EXPECT_NE(msg.find("stable estimate"), std::string::npos) << msg;
    std::ostringstream est_text;
    est_text.precision(4);
    est_text << est;
    EXPECT_NE(msg.find(est_text.str()), std::string::npos) << msg;
    EXPECT_NE(msg.find("shear-rotation"), std::string::npos) << msg;
  }
  o.allow_unstable_time_step = true;
  EXPECT_NO_THROW(make_integrator(m, {}, o));
}

// A step that cannot reach the tolerance is reported with step, node and
// residual, and leaves the state untouched.
TEST(ExplicitSchemeFailure, NonConvergedSolveThrowsAndKeepsState) {
  auto beam = testing::random_curved_beam(1, 4);
  IntegratorOptions o;
  o.dt = 1e-3;
  o.max_iterations = 2;
  o.tolerance = 1e-18;  // below the round-off of the node residuals: cannot be met
  auto integrator = make_integrator(beam.model, beam.initial, o);
  const std::vector<Se3> before = integrator->poses();
  try {
    integrator->step();
    FAIL() << "a solve to 1e-18 converged";
  } catch (const StepFailure& f) {
    EXPECT_EQ(f.step(), 0);
    const std::string msg = f.what();
    EXPECT_NE(msg.find("step 0"), std::string::npos) << msg;
    EXPECT_NE(msg.find("node"), std::string::npos) << msg;
    EXPECT_NE(msg.find("residual"), std::string::npos) << msg;
    EXPECT_GT(f.status().max_residual, o.tolerance);
  }
  EXPECT_EQ(integrator->steps(), 0);
  for (std::size_t a = 0; a < before.size(); ++a) EXPECT_EQ(integrator->poses()[a].r, before[a].r);
}

// Cantilever under a slowly ramped tip force: the beam oscillates about its
// static equilibrium, so the time average of the tip deflection converges to
// the Timoshenko closed form δ = PL³/(3EI) + PL/(κGA) (small load: the
// geometric correction is O((PL²/EI)²) ≈ 1e-4 here), at second order in ℓ.
TEST(ExplicitSchemeCantilever, MeanTipDeflectionMatchesTimoshenko) {
  const double L = 10, P = 0.03;
  BeamProperties props = spaghetti_properties();
  props.stiffness[4] = props.stiffness[5] = 2e3;  // make shear visible: PL/GA = 1.5 % of δ
  const double EI = props.stiffness[1], GA = props.stiffness[4];
  const double exact = P * L * L * L / (3 * EI) + P * L / GA;
  double err[2];
  for (int k = 0; k < 2; ++k) {
    BeamModel m;
    m.reference = ReferenceShape::straight(Vector3::Zero(), Vector3::UnitX(), L, 5 << k);
    m.properties = props;
    m.start = Support::kClamped;
    m.loads.push_back(Load{Load::Kind::kForce, -1, Vector3(0, 0, -P), TimeProfile::ramp(0, 200)});
    IntegratorOptions o;
    o.dt = 0.8 * stable_time_step(m);
    auto integrator = make_integrator(m, {}, o);
    // Ramp over ~11 fundamental periods (T₁ ≈ 17.9 s), then average over 400 s.
    while (integrator->time() < 200) integrator->step();
    double sum = 0;
    long n = 0;
    while (integrator->time() < 600) {
      integrator->step();
      sum += -integrator->poses().back().r.z();
      ++n;
    }
    err[k] = std::abs(sum / n - exact) / exact;
  }
  // Measured: 1.0 % (5 elements) and 0.25 % (10 elements), ratio 4.0.
  EXPECT_LT(err[1], 5e-3) << err[0] << " " << err[1];
  EXPECT_GT(err[0] / err[1], 3.5) << err[0] << " " << err[1];
  EXPECT_LT(err[0] / err[1], 4.5) << err[0] << " " << err[1];
}

}  // namespace
}  // namespace liebeam
