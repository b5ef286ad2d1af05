// What only the explicit scheme has: its native node solver against Ceres's
// TinySolver, its stable-time-step estimate (with Kelvin–Voigt damping too),
// the relative equilibrium of a spun bar from its second-order start, the
// time-averaged cantilever deflection, and failure reports. What every
// scheme promises (momentum maps, energy, supports, driven ends, damping,
// loads' work) is in scheme_conformance_test.cpp.

#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <iostream>
#include <numbers>
#include <utility>
#include <vector>

#include "integrators/explicit_scheme.hpp"
#include "liebeam/integrator.hpp"
#include "testing/beams.hpp"
#include "testing/scheme_fixtures.hpp"

namespace liebeam {
namespace {

using testing::AxialChain;
using testing::map_name;
using testing::random_curved_beam;
using testing::run_steps;
using testing::spaghetti_properties;

class ExplicitScheme_ : public testing::SchemeTest<Scheme::kExplicit> {};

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

// A bar clamped at the origin and spun about E₃ by its clamp at constant rate
// Ω, started in the rigidly rotating, centrifugally stretched state, stays in
// it (relative equilibrium). The state is the discrete chain's equilibrium
//   (EA/ℓ)(r_{a+1} − 2r_a + r_{a−1}) + m_a ρA Ω² r_a = 0,   EA ε_{N−1} = m_N ρA Ω² r_N,
// close to the continuous r(s) = sin(ks)/(k cos kL), k = Ω√(ρA/EA).
TEST_P(ExplicitScheme_, SpunBarStaysInItsRelativeEquilibrium) {
  const int N = 10;
  const double L = 10, Omega = 3;
  BeamModel m;
  m.reference = ReferenceShape::straight(Vector3::Zero(), Vector3::UnitX(), L, N);
  m.properties = spaghetti_properties();
  m.start = Support::kClamped;
  const double EA = m.properties.stiffness[3], rhoA = m.properties.inertia[3], ell = L / N;
  Eigen::MatrixXd K = Eigen::MatrixXd::Zero(N, N);
  Eigen::VectorXd rhs = Eigen::VectorXd::Zero(N);
  for (int i = 0; i < N; ++i) {  // unknown r_{i+1}
    const double mass = (i == N - 1 ? 0.5 : 1.0) * ell * rhoA;
    K(i, i) = (i == N - 1 ? -1.0 : -2.0) * EA / ell + mass * Omega * Omega;
    if (i > 0) K(i, i - 1) = EA / ell;
    if (i < N - 1) K(i, i + 1) = EA / ell;
  }
  rhs[N - 1] = -EA;  // the −1 of ε_{N−1} = (r_N − r_{N−1})/ℓ − 1
  const Eigen::VectorXd r = K.partialPivLu().solve(rhs);
  const double k = Omega * std::sqrt(rhoA / EA);
  EXPECT_NEAR(r[N - 1], std::tan(k * L) / k, 1e-3 * L);  // 3 % stretch, O(ℓ²) close

  // Rigid rotation by Q = exp(ΩΔt E₃^) per step: ξ_a = τ⁻¹(g_a⁻¹ Q g_a)/Δt at
  // every step; the scheme's start π⁻ = 𝕁ξ(0) is given the matching left
  // momentum, ξ(0) = 𝕁⁻¹ dτ⁻¹_{−Δtξ_a}ᵀ 𝕁ξ_a (π⁻ = 𝕁ξ(0) alone is a first-order
  // start, which would launch an O(Δt) oscillation about the steady state).
  const double dt = 1e-3;
  const Se3 Q(so3_exp<double>(Vector3(0, 0, Omega * dt)), Vector3::Zero());
  const Vector6& J = m.properties.inertia;
  InitialConditions ic;
  for (int a = 0; a <= N; ++a) {
    const double ra = a == 0 ? 0 : r[a - 1];
    const Se3 g(Matrix3::Identity(), Vector3(ra, 0, 0));
    ic.poses.push_back(g);
    ic.body_twists.push_back(with_retraction(GetParam(), [&](auto map) -> Vector6 {
      using Map = decltype(map);
      const Vector6 x = Map::tau_inv(Se3(g.inverse() * Q * g));
      return Map::dtau_inv_transpose_times(Vector6(-x), Vector6(J.cwiseProduct(x) / dt))
          .cwiseQuotient(J);
    }));
  }
  const double T = 2 * std::numbers::pi / Omega;  // one revolution
  EndMotion spin;
  spin.rotation = Vector3(0, 0, 2 * Omega * T);  // ramp beyond the run: constant rate
  spin.rotation_profile = TimeProfile::ramp(0, 2 * T);
  m.start_motion = spin;
  auto integrator = make_integrator(m, ic, options(dt));
  double worst_radius = 0, worst_angle = 0;
  while (integrator->time() < T - 1e-9) {
    integrator->step();
    const double t = integrator->time();
    for (int a = 1; a <= N; ++a) {
      const Vector3& p = integrator->poses()[a].r;
      worst_radius = std::max(worst_radius, std::abs(p.head<2>().norm() - r[a - 1]));
      const double angle = std::remainder(std::atan2(p.y(), p.x()) - Omega * t, 2 * std::numbers::pi);
      worst_angle = std::max(worst_angle, std::abs(angle) + std::abs(p.z()));
    }
  }
  // Only the O((ΩΔt)²) mismatch of the discrete centripetal term remains
  // (measured 9e-7 with Cayley; exp is exact on rigid rotations: 3e-12).
  EXPECT_LT(worst_radius, 1e-5) << worst_radius;
  EXPECT_LT(worst_angle, 1e-6) << worst_angle;
  EXPECT_LT(std::abs(integrator->diagnostics().external_work), 1e-3);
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

// Kelvin–Voigt tightens the explicit step to Δt ≤ √(τ² + 4/ω²) − τ, and
// that estimate is the real limit: an axial chain with a rough velocity
// (mostly its highest mode) stays bounded just below it and blows up above.
TEST(StableTimeStep, KelvinVoigtEstimateIsTheLinearStabilityLimit) {
  Damping damping;
  damping.kelvin_voigt[3] = 0.02;  // axial only: makes the axial branch the binding one
  const BeamModel m = AxialChain::model(damping);
  const double undamped = stable_time_step(AxialChain::model(Damping{}));
  const double est = stable_time_step(m);
  EXPECT_LT(est, 0.3 * undamped);
  InitialConditions ic;
  for (int a = 0; a <= AxialChain::kElements; ++a)
    ic.body_twists.push_back(twist<double>(Vector3::Zero(), Vector3(a % 2 ? 1e-3 : -1e-3, 0, 0)));
  for (const double factor : {0.9, 1.2}) {
    IntegratorOptions o;
    o.dt = factor * est;
    o.allow_unstable_time_step = true;
    auto integrator = make_integrator(m, ic, o);
    const auto out = run_steps(*integrator, 2000);
    const double v = integrator->twists()[AxialChain::kElements / 2].tail<3>().norm();
    if (factor < 1) {
      ASSERT_FALSE(out.result.failed) << out.result.failure;
      EXPECT_LT(v, 1e-3);
    } else {
      EXPECT_TRUE(out.result.failed || !(v < 1.0)) << v;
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
