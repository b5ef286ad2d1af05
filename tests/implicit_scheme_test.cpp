// The implicit (average-strain) variational scheme: its hand-derived residual
// and Jacobian against the generic discrete-Lagrangian path, the discrete
// Noether theorem, bounded second-order energy, second-order trajectories,
// supports and loads, the measured stability limit on a prestressed steel
// wire (with its closed form), and failure reports.

#include "integrators/implicit_scheme.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <memory>
#include <string>
#include <vector>

#include "liebeam/discrete_lagrangian.hpp"
#include "liebeam/integrator.hpp"
#include "testing/beams.hpp"

namespace liebeam {
namespace {

using testing::random_curved_beam;
using testing::run_steps;
using testing::spaghetti_properties;

template <typename Map>
class ImplicitSchemeTest : public ::testing::Test {};
struct MapNames {
  template <typename M>
  static std::string GetName(int) {
    return M::kName;
  }
};
using Maps = ::testing::Types<CayleyMap, ExpMap>;
TYPED_TEST_SUITE(ImplicitSchemeTest, Maps, MapNames);

template <typename Map>
RetractionKind kind_of() {
  return std::is_same_v<Map, CayleyMap> ? RetractionKind::kCayley : RetractionKind::kExp;
}

template <typename Map>
IntegratorOptions implicit_options(double dt) {
  IntegratorOptions o;
  o.scheme = Scheme::kImplicit;
  o.map = kind_of<Map>();
  o.dt = dt;
  return o;
}

/// Random curved beam with dead loads (end force, gravity, a ramped moment).
testing::RandomBeam loaded_beam(unsigned seed, int elements) {
  auto beam = random_curved_beam(seed, elements);
  beam.model.loads.push_back(Load{Load::Kind::kForce, -1, Vector3(0.5, -2, 1), TimeProfile::constant()});
  beam.model.loads.push_back(Load{Load::Kind::kGravity, 0, Vector3(0, 0, -1), TimeProfile::constant()});
  beam.model.loads.push_back(Load{Load::Kind::kMoment, 1, Vector3(0.3, 0, 1), TimeProfile::ramp(0, 1)});
  return beam;
}

/// (3.2) and its Jacobian equal the generic DEP of ImplicitBeamLagrangian
/// (nested Jets) at random unknowns, after a few steps (so that p carries the
/// stress terms of (3.3)); and p = F⁺L_d(g^{j−1}, g^j). Free, then pinned and
/// clamped ends (rows and columns of the constrained components compared).
TYPED_TEST(ImplicitSchemeTest, ResidualAndJacobianEqualTheGenericPath) {
  using Map = TypeParam;
  for (int variant = 0; variant < 2; ++variant) {
    auto beam = loaded_beam(17 + variant, 5);
    if (variant == 1) {
      beam.model.start = Support::kPinned;
      beam.model.end = Support::kClamped;
    }
    const double dt = 1e-2;
    const Discretisation disc(beam.model, kind_of<Map>());
    ImplicitScheme<Map> scheme(disc, beam.initial, implicit_options<Map>(dt));
    std::vector<Se3> g_prev;
    for (int k = 0; k < 3; ++k) {
      g_prev = scheme.poses();
      scheme.step();
    }
    GenericDep<ImplicitBeamLagrangian<Map>, Map> dep(ImplicitBeamLagrangian<Map>(disc, dt), dt,
                                                     body_load_forcing(disc));
    const int n = disc.nodes();
    // Discrete Legendre transform.
    const std::vector<Vector6> p_generic = dep.momenta(g_prev, scheme.poses());
    for (int a = 0; a < n; ++a) {
      const Vector6 mask = disc.support(a) == Support::kFree ? Vector6::Ones()
                           : disc.support(a) == Support::kPinned
                               ? (Vector6() << 1, 1, 1, 0, 0, 0).finished()
                               : Vector6::Zero();
      EXPECT_LT((scheme.momenta()[a] - p_generic[a].cwiseProduct(mask)).norm(),
                1e-10 * p_generic[a].norm())
          << "node " << a;
    }
    // Residual and Jacobian at random unknowns.
    std::mt19937 rng(5 + variant);
    std::normal_distribution<double> normal(0, 0.5);
    std::vector<Vector6> xi(n);
    Eigen::VectorXd mask = Eigen::VectorXd::Ones(6 * n);
    for (int a = 0; a < n; ++a) {
      for (int i = 0; i < 6; ++i) xi[a][i] = normal(rng);
      if (disc.support(a) == Support::kPinned) xi[a].tail<3>().setZero();
      if (disc.support(a) == Support::kClamped) xi[a].setZero();
      if (disc.support(a) == Support::kPinned) mask.segment<3>(6 * a + 3).setZero();
      if (disc.support(a) == Support::kClamped) mask.segment<6>(6 * a).setZero();
    }
    Eigen::MatrixXd J, J_generic;
    const Eigen::VectorXd r = scheme.residual_and_jacobian(xi, &J);
    const Eigen::VectorXd r_generic = dep.residual_and_jacobian_from_momenta(
        p_generic, scheme.poses(), xi, scheme.time(), &J_generic);
    const Eigen::VectorXd r_masked = r_generic.cwiseProduct(mask);
    const Eigen::MatrixXd J_masked = mask.asDiagonal() * J_generic * mask.asDiagonal();
    EXPECT_LT((r - r_masked).norm(), 1e-10 * r_masked.norm()) << "variant " << variant;
    EXPECT_LT((J - J_masked).norm(), 1e-10 * J_masked.norm()) << "variant " << variant;
    EXPECT_GT(r_masked.norm(), 1e-3);  // not trivially zero
  }
}

/// Discrete Noether: without loads and supports J = Σ Ad*_{g⁻¹} p is constant
/// (round-off only) over 1e4 steps.
TYPED_TEST(ImplicitSchemeTest, FreeFlightMomentumMapIsConstant) {
  using Map = TypeParam;
  auto beam = random_curved_beam(7, 4);
  auto integrator = make_integrator(beam.model, beam.initial, implicit_options<Map>(2e-3));
  const Vector6 J0 = integrator->diagnostics().momentum;
  double worst = 0;
  for (int k = 0; k < 10000; ++k) {
    integrator->step();
    worst = std::max(worst, (integrator->diagnostics().momentum - J0).norm() / J0.norm());
  }
  EXPECT_LT(worst, 1e-12);
  EXPECT_GT(integrator->diagnostics().potential, 1e-3);  // the beam deforms
}

/// Energy (3.5) bounded, no drift, error amplitude O(Δt²).
TYPED_TEST(ImplicitSchemeTest, EnergyIsBoundedSecondOrderWithoutDrift) {
  using Map = TypeParam;
  double err[2];
  for (int k = 0; k < 2; ++k) {
    auto beam = random_curved_beam(9, 4);
    const double dt = 4e-3 / (1 << k);
    auto integrator = make_integrator(beam.model, beam.initial, implicit_options<Map>(dt));
    const auto out = run_steps(*integrator, 5000L << k);
    ASSERT_FALSE(out.result.failed) << out.result.failure;
    const auto& mon = out.monitor;
    EXPECT_LT(mon.max_rel_error(), 1e-2);
    EXPECT_LT(mon.mean_rel_error_last_tenth(), 1.5 * mon.mean_rel_error_first_tenth() + 1e-9);
    err[k] = mon.max_rel_error();
  }
  EXPECT_GT(err[0] / err[1], 3.5) << err[0] << " " << err[1];
  EXPECT_LT(err[0] / err[1], 4.5) << err[0] << " " << err[1];
}

/// Poses at T = 0.25 s against a Δt/32 reference: the measured order is 2
/// (Δt = 2, 1, 0.5 ms; the fastest axial mode has ωΔt ≈ 0.3 at the largest).
TYPED_TEST(ImplicitSchemeTest, TrajectoryConvergesAtSecondOrder) {
  using Map = TypeParam;
  auto run = [](double dt) {
    auto beam = random_curved_beam(21, 4, 0.3);
    auto integrator = make_integrator(beam.model, beam.initial, implicit_options<Map>(dt));
    const long steps = std::lround(0.25 / dt);
    for (long k = 0; k < steps; ++k) integrator->step();
    return integrator->poses();
  };
  const std::vector<Se3> ref = run(2e-3 / 32);
  auto error = [&](const std::vector<Se3>& g) {
    double e = 0;
    for (std::size_t a = 0; a < g.size(); ++a)
      e = std::max(e, (g[a].r - ref[a].r).norm() +
                          so3_log<double>(Matrix3(ref[a].R.transpose() * g[a].R)).norm());
    return e;
  };
  const double e1 = error(run(2e-3)), e2 = error(run(1e-3)), e3 = error(run(5e-4));
  const double order1 = std::log2(e1 / e2), order2 = std::log2(e2 / e3);
  EXPECT_GT(order1, 1.8) << e1 << " " << e2 << " " << e3;
  EXPECT_LT(order1, 2.3) << e1 << " " << e2 << " " << e3;
  EXPECT_GT(order2, 1.8) << e1 << " " << e2 << " " << e3;
  EXPECT_LT(order2, 2.3) << e1 << " " << e2 << " " << e3;
}

/// Pinned start, clamped end: the nodes hold; gravity, a ramped tip force and
/// a moment pulse do work, and K + V − W stays bounded at O(Δt²).
TYPED_TEST(ImplicitSchemeTest, SupportsHoldAndEnergyBalancesWithWork) {
  using Map = TypeParam;
  double err[2];
  for (int k = 0; k < 2; ++k) {
    BeamModel m;
    m.reference = ReferenceShape::straight(Vector3(1, 2, 3), Vector3(1, 1, 0), 10, 8);
    m.properties = spaghetti_properties();
    m.start = Support::kPinned;
    m.loads.push_back(Load{Load::Kind::kGravity, 0, Vector3(0, 0, -1), TimeProfile::constant()});
    m.loads.push_back(Load{Load::Kind::kForce, -1, Vector3(0, 3, 1), TimeProfile::ramp(0, 10)});
    m.loads.push_back(Load{Load::Kind::kMoment, 4, Vector3(0, 0, 2),
                           TimeProfile::table({0, 5, 10}, {0, 1, 0})});
    const double dt = 2e-2 / (1 << k);
    auto integrator = make_integrator(m, {}, implicit_options<Map>(dt));
    const auto out = run_steps(*integrator, 1000L << k);
    ASSERT_FALSE(out.result.failed) << out.result.failure;
    const auto& mon = out.monitor;
    EXPECT_GT(mon.last().external_work, 1.0);
    EXPECT_LT(mon.max_rel_error(), 1e-2);
    err[k] = mon.max_rel_error();
    EXPECT_EQ(integrator->poses().front().r, m.reference.poses.front().r);
    EXPECT_GT((integrator->poses().front().R - m.reference.poses.front().R).norm(), 1e-3);
  }
  EXPECT_GT(err[0] / err[1], 3.5) << err[0] << " " << err[1];
  EXPECT_LT(err[0] / err[1], 4.5) << err[0] << " " << err[1];

  // Clamped end holds its whole pose; the beam in between moves.
  BeamModel m;
  m.reference = ReferenceShape::straight(Vector3::Zero(), Vector3::UnitX(), 10, 6);
  m.properties = spaghetti_properties();
  m.start = Support::kClamped;
  m.end = Support::kPinned;
  m.loads.push_back(Load{Load::Kind::kForce, 3, Vector3(0, 0, 5), TimeProfile::constant()});
  auto integrator = make_integrator(m, {}, implicit_options<Map>(1e-2));
  for (int k = 0; k < 500; ++k) integrator->step();
  EXPECT_EQ(integrator->poses().front().r, m.reference.poses.front().r);
  EXPECT_EQ(integrator->poses().front().R, m.reference.poses.front().R);
  EXPECT_EQ(integrator->poses().back().r, m.reference.poses.back().r);
  EXPECT_GT(integrator->poses()[3].r.z(), 1e-2);
}

/// Flying spaghetti (Simo & Vu-Quoc 1988;
/// docs/validation.md, "Reference problems: Beams"): L = 10 from (0, 8)
/// to (6, 0), force 8 along x and torque 80 about z at the end for t ≤ 2.5,
/// then free flight. The momentum map equals the loads' impulse to round-off
/// (dead loads, left-rectangle forcing: ΔJ = Δt Σ_j (M + r_N^j × F, F)) and is
/// constant once they stop; the mechanical energy is then bounded.
TYPED_TEST(ImplicitSchemeTest, FlyingSpaghettiMomentaAfterTheLoadsStop) {
  using Map = TypeParam;
  BeamModel m;
  m.reference = ReferenceShape::straight(Vector3(0, 8, 0), Vector3(6, -8, 0), 10, 10);
  m.properties = spaghetti_properties();
  const TimeProfile on = TimeProfile::table({0, 2.5, 2.5 + 1e-9}, {1, 1, 0});
  const Vector3 F(8, 0, 0), M(0, 0, 80);
  m.loads.push_back(Load{Load::Kind::kForce, -1, F, on});
  m.loads.push_back(Load{Load::Kind::kMoment, -1, M, on});
  const double dt = 5e-3;
  auto integrator = make_integrator(m, {}, implicit_options<Map>(dt));
  Vector6 impulse = Vector6::Zero();
  Vector6 J_stop = Vector6::Zero();
  double E_min = 1e300, E_max = 0;
  while (integrator->time() < 5 - dt / 2) {
    const double s = on(integrator->time());
    impulse.head<3>() += dt * s * (M + integrator->poses().back().r.cross(F));
    impulse.tail<3>() += dt * s * F;
    integrator->step();
    const Diagnostics d = integrator->diagnostics();
    if (integrator->time() > 2.5 + 1.5 * dt) {
      if (J_stop.isZero()) J_stop = d.momentum;
      EXPECT_LT((d.momentum - J_stop).norm(), 1e-12 * J_stop.norm()) << "t = " << d.time;
      E_min = std::min(E_min, d.kinetic + d.potential);
      E_max = std::max(E_max, d.kinetic + d.potential);
    }
  }
  const Vector6 J = integrator->diagnostics().momentum;
  EXPECT_LT((J - impulse).norm(), 1e-12 * impulse.norm()) << J.transpose() << " vs " << impulse.transpose();
  EXPECT_NEAR(J[5], 0, 1e-12);  // planar: no out-of-plane linear momentum
  EXPECT_NEAR(J.tail<3>().x(), 8 * 2.5 + 8 * dt, 1e-9);  // t_j = 0, Δt, ..., 2.5
  EXPECT_LT((E_max - E_min) / E_max, 2e-2) << E_min << " " << E_max;
}

// ---------------------------------------------------------------------------
// Damping (discrete Lagrange–d'Alembert, (3.6)–(3.7)).

/// Mass-proportional damping on a rigid translation: (3.6) gives
/// (1 + cΔt/2) ξ^j = (1 − cΔt/2) ξ^{j−1}, (1 + cΔt/2) ξ^0 = v(0): exactly
/// ξ^j = v(0) ρ^j/(1 + cΔt/2), ρ = (1 − cΔt/2)/(1 + cΔt/2) ≈ e^{−cΔt}; and
/// K + D stays equal to K(0) to O(Δt²).
TYPED_TEST(ImplicitSchemeTest, MassDampedTranslationDecaysAtTheDiscreteRate) {
  using Map = TypeParam;
  BeamModel m;
  m.reference = ReferenceShape::straight(Vector3(1, 2, 3), Vector3(1, 1, 0), 10, 4);
  m.properties = spaghetti_properties();
  m.damping.mass_proportional = 0.5;
  InitialConditions ic;
  ic.velocity = Vector3(0.3, -1.2, 2.0);
  const double dt = 1e-2, c = 0.5;
  auto integrator = make_integrator(m, ic, implicit_options<Map>(dt));
  const double K0 = integrator->diagnostics().kinetic;
  const double rho = (1 - 0.5 * c * dt) / (1 + 0.5 * c * dt);
  double balance = 0;
  for (int j = 0; j < 400; ++j) {
    integrator->step();
    const double expected = std::pow(rho, j) / (1 + 0.5 * c * dt);
    for (int a = 0; a < m.nodes(); ++a) {
      const Vector6& xi = integrator->twists()[a];
      const Vector3 v = integrator->poses()[a].R * Vector3(xi.template tail<3>());
      EXPECT_LT((v - expected * ic.velocity).norm(), 1e-12 * ic.velocity.norm()) << j;
    }
    const Diagnostics d = integrator->diagnostics();
    balance = std::max(balance, std::abs(d.kinetic + d.dissipated - K0) / K0);
  }
  EXPECT_GT(integrator->diagnostics().dissipated, 0.8 * K0);  // most of it gone
  EXPECT_LT(balance, 1e-4);                                   // O((cΔt)²)
}

/// First axial mode of a free–free lumped chain (x_a = cos(πa/N), discrete
/// ω² = 4 EA/(ρA ℓ²) sin²(π/2N)) with Kelvin–Voigt on the axial strain and
/// mass-proportional damping: its energy decays as e^{−2σt}, σ = ½(c + τω²).
TYPED_TEST(ImplicitSchemeTest, AxialModeDecaysAtTheKelvinVoigtRate) {
  using Map = TypeParam;
  const int N = 8;
  const double L = 10, tau = 1e-3, c = 0.2, dt = 1e-3;
  BeamModel m;
  m.reference = ReferenceShape::straight(Vector3::Zero(), Vector3::UnitX(), L, N);
  m.properties = spaghetti_properties();
  m.damping.kelvin_voigt[3] = tau;
  m.damping.mass_proportional = c;
  InitialConditions ic;
  for (int a = 0; a <= N; ++a) {
    Vector6 t = Vector6::Zero();
    t[3] = 1e-3 * std::cos(M_PI * a / N);
    ic.body_twists.push_back(t);
  }
  const double ell = L / N;
  const double omega2 = 4 * m.properties.stiffness[3] / (m.properties.inertia[3] * ell * ell) *
                        std::pow(std::sin(M_PI / (2 * N)), 2);
  const double sigma = 0.5 * (c + tau * omega2);
  const double period = 2 * M_PI / std::sqrt(omega2);
  auto integrator = make_integrator(m, ic, implicit_options<Map>(dt));
  // Mean mechanical energy over the first and the last period of [0, T].
  const double T = 3.0;
  const long per = std::lround(period / dt), total = std::lround(T / dt);
  double first = 0, last = 0;
  double balance = 0;
  const double E0 = integrator->diagnostics().total();
  for (long k = 0; k < total; ++k) {
    integrator->step();
    const Diagnostics d = integrator->diagnostics();
    if (k < per) first += d.kinetic + d.potential;
    if (k >= total - per) last += d.kinetic + d.potential;
    balance = std::max(balance, std::abs(d.total() - E0) / E0);
  }
  const double measured = std::log(first / last) / (2 * (total - per) * dt);
  // Measured: 0.58699 vs 0.58717 (3e-4).
  EXPECT_NEAR(measured / sigma, 1.0, 5e-3) << measured << " vs " << sigma;
  EXPECT_LT(balance, 1e-3);  // K + V + D bounded
  EXPECT_GT(integrator->diagnostics().dissipated, 0.8 * E0);
}

/// Kelvin–Voigt on every strain component and mass damping, with loads and a
/// pinned end: K + V + D − W stays bounded at O(Δt²); Kelvin–Voigt alone on a
/// free beam keeps the momentum map (it depends on relative poses only).
TYPED_TEST(ImplicitSchemeTest, DampedEnergyBalanceClosesAndKelvinVoigtKeepsMomentum) {
  using Map = TypeParam;
  double err[2];
  for (int k = 0; k < 2; ++k) {
    auto beam = loaded_beam(31, 5);
    beam.model.start = Support::kPinned;
    beam.model.damping.kelvin_voigt = Vector6::Constant(2e-3);
    beam.model.damping.mass_proportional = 0.05;
    const double dt = 4e-3 / (1 << k);
    auto integrator = make_integrator(beam.model, beam.initial, implicit_options<Map>(dt));
    const auto out = run_steps(*integrator, 1000L << k);
    ASSERT_FALSE(out.result.failed) << out.result.failure;
    EXPECT_GT(out.monitor.last().dissipated, 0.05 * out.monitor.reference_energy());
    err[k] = out.monitor.max_rel_error();
  }
  EXPECT_LT(err[0], 1e-2);
  EXPECT_GT(err[0] / err[1], 3.5) << err[0] << " " << err[1];
  EXPECT_LT(err[0] / err[1], 4.5) << err[0] << " " << err[1];

  auto beam = random_curved_beam(7, 4);
  beam.model.damping.kelvin_voigt = Vector6::Constant(5e-3);
  auto integrator = make_integrator(beam.model, beam.initial, implicit_options<Map>(2e-3));
  const Vector6 J0 = integrator->diagnostics().momentum;
  const double E0 = integrator->diagnostics().total();
  for (int j = 0; j < 2000; ++j) integrator->step();
  EXPECT_LT((integrator->diagnostics().momentum - J0).norm(), 1e-12 * J0.norm());
  EXPECT_GT(integrator->diagnostics().dissipated, 1e-3 * E0);
}

// ---------------------------------------------------------------------------
// Prescribed end motion.

/// A driven clamp follows EndMotion::pose exactly; a driven pin its position
/// exactly while it rotates freely.
TYPED_TEST(ImplicitSchemeTest, DrivenEndsFollowTheirMotion) {
  using Map = TypeParam;
  BeamModel m;
  m.reference = ReferenceShape::straight(Vector3(1, 0, 0), Vector3::UnitX(), 10, 6);
  m.properties = spaghetti_properties();
  m.start = Support::kClamped;
  m.start_motion = EndMotion{};
  m.start_motion->displacement = Vector3(0, 1, 0.5);
  m.start_motion->displacement_profile = TimeProfile::ramp(0, 1);
  m.start_motion->rotation = Vector3(0, 0, 0.5);
  m.start_motion->rotation_profile = TimeProfile::ramp(0, 1);
  m.end = Support::kPinned;
  m.end_motion = EndMotion{};
  m.end_motion->displacement = Vector3(-1, 0, 1);
  m.end_motion->displacement_profile = TimeProfile::table({0, 1, 2}, {0, 1, 0});
  IntegratorOptions o = implicit_options<Map>(1e-2);
  o.reuse_jacobian = false;  // plain Newton: its iteration count shows the exact Jacobian
  auto integrator = make_integrator(m, {}, o);
  const Se3 g0 = m.reference.poses.front(), gN = m.reference.poses.back();
  for (int j = 0; j < 250; ++j) {
    integrator->step();
    const double t = integrator->time();
    const Se3 start = m.start_motion->pose(g0, t), end = m.end_motion->pose(gN, t);
    EXPECT_LT((integrator->poses().front().r - start.r).norm(), 1e-14) << t;
    EXPECT_LT((integrator->poses().front().R - start.R).norm(), 1e-14) << t;
    EXPECT_LT((integrator->poses().back().r - end.r).norm(), 1e-14) << t;
    // Newton (the driven pin's manifold Jacobian is exact): few iterations.
    EXPECT_LE(integrator->last_status().max_iterations, 4) << t;
  }
  EXPECT_GT(rotation_angle(integrator->poses().back().R), 1e-2);  // the pin rotates
  EXPECT_GT((integrator->poses()[3].r - m.reference.poses[3].r).norm(), 0.1);
}

/// Energy balance with a driven clamp (shaken sideways along a piecewise-linear
/// profile): the support's work enters external_work and K + V − W stays bounded.
TYPED_TEST(ImplicitSchemeTest, DrivenClampWorkClosesTheEnergyBalance) {
  using Map = TypeParam;
  double err[2];
  for (int k = 0; k < 2; ++k) {
    BeamModel m;
    m.reference = ReferenceShape::straight(Vector3::Zero(), Vector3::UnitX(), 10, 8);
    m.properties = spaghetti_properties();
    m.start = Support::kClamped;
    m.start_motion = EndMotion{};
    m.start_motion->displacement = Vector3(0, 0.5, 0.2);
    m.start_motion->displacement_profile = TimeProfile::table({0, 1, 2, 3, 4}, {0, 1, -1, 1, 0});
    m.start_motion->rotation = Vector3(0.1, 0, 0.2);
    m.start_motion->rotation_profile = TimeProfile::table({0, 2, 4}, {0, 1, 0});
    const double dt = 4e-3 / (1 << k);
    auto integrator = make_integrator(m, {}, implicit_options<Map>(dt));
    const auto out = run_steps(*integrator, 2500L << k);
    ASSERT_FALSE(out.result.failed) << out.result.failure;
    EXPECT_GT(out.monitor.last().external_work, 0.1);
    err[k] = out.monitor.max_rel_error();
  }
  // Second order (first order would give 2): measured 2.7e-5 → 5.9e-6 (Cayley), 2.8e-5 → 7.1e-6 (exp).
  EXPECT_LT(err[0], 1e-2) << err[0] << " " << err[1];
  EXPECT_GT(err[0] / err[1], 3.0) << err[0] << " " << err[1];
  EXPECT_LT(err[0] / err[1], 5.0) << err[0] << " " << err[1];
}

// ---------------------------------------------------------------------------
// Stability on a stiff prestressed string.

/// Steel wire (ρ = 7850, E = 2e11, ν = 0.3, radius 0.5 mm, 0.6 m, 8 elements),
/// pinned–pinned, stretched by α: r = (1+α)X, R = I, reference the unstretched
/// straight beam; transverse initial velocity 1 cm/s × sin(πX/L).
struct Wire {
  BeamModel model;
  InitialConditions initial;
  double tension, rhoJ;
};
Wire steel_wire(double alpha, int elements = 8) {
  Wire w;
  const double L = 0.6;
  w.model.reference = ReferenceShape::straight(Vector3::Zero(), Vector3::UnitX(), L, elements);
  w.model.properties = BeamProperties::from_section(Section::circle(5e-4),
                                                    Material::from_poisson(7850, 2e11, 0.3));
  w.model.start = w.model.end = Support::kPinned;
  for (int a = 0; a <= elements; ++a) {
    const double X = L * a / elements;
    w.initial.poses.push_back(Se3(Matrix3::Identity(), Vector3((1 + alpha) * X, 0, 0)));
    Vector6 t = Vector6::Zero();
    t[5] = 1e-2 * std::sin(M_PI * a / elements);
    w.initial.body_twists.push_back(t);
  }
  w.tension = alpha * w.model.properties.stiffness[3];  // EA α
  w.rhoJ = w.model.properties.inertia[1];
  return w;
}

struct WireRun {
  bool failed = false;
  double w_start = 0, w_max = 0, energy_error = 0;
};
WireRun run_wire(const Wire& w, RetractionKind map, double dt, long steps) {
  IntegratorOptions o;
  o.scheme = Scheme::kImplicit;
  o.map = map;
  o.dt = dt;
  o.max_subdivisions = 0;  // a stability study: half steps would hide the instability
  auto integrator = make_integrator(w.model, w.initial, o);
  const double E0 = integrator->diagnostics().total();
  WireRun out;
  try {
    for (long k = 0; k < steps; ++k) {
      integrator->step();
      double wk = 0;
      for (const Vector6& x : integrator->twists()) wk = std::max(wk, x.head<3>().norm());
      if (k < 20) out.w_start = std::max(out.w_start, wk);
      out.w_max = std::max(out.w_max, wk);
      out.energy_error =
          std::max(out.energy_error, std::abs(integrator->diagnostics().total() - E0) / E0);
    }
  } catch (const StepFailure&) {
    out.failed = true;
  }
  return out;
}

/// Measured (bisection over 2000 steps, 8 elements, α = 4e-3): the scheme is
/// stable up to Δt* = 2√(ρJ/T) with Cayley and √3 times that with exp
/// (T = EAα, ρJ the bending rotary inertia): 1.563e-6 s and 2.707e-6 s
/// measured against 1.566e-6 s and 2.713e-6 s. The stress's dτ⁻¹ᵀ factor is
/// taken at step j, so the tension's torque on a section's rotation is
/// explicit: a CFL limit on ω_T = √(T/ρJ) (≈ 1.3e6 rad/s here), independent
/// of the mesh (16 elements: the same) and ∝ α^{−½} (α = 1e-3: 3.130e-6 s and
/// 5.422e-6 s measured, 3.132e-6 s and 5.425e-6 s predicted). Below: bounded,
/// energy to ~1e-11; above: exponential growth within ~50 steps, then StepFailure.
TEST(ImplicitStability, PrestressedWireHasTheTensionRotationLimit) {
  struct Case {
    double alpha;
    int elements;
  };
  for (const RetractionKind map : {RetractionKind::kCayley, RetractionKind::kExp}) {
    for (const Case c : {Case{4e-3, 8}, Case{4e-3, 16}, Case{1e-3, 8}}) {
      const int elements = c.elements;
      const Wire w = steel_wire(c.alpha, elements);
      const double limit =
          2 * std::sqrt(w.rhoJ / w.tension) * (map == RetractionKind::kExp ? std::sqrt(3.0) : 1.0);
      for (const double factor : {0.5, 0.95}) {
        const WireRun r = run_wire(w, map, factor * limit, 2000);
        EXPECT_FALSE(r.failed) << to_string(map) << " N=" << elements << " x" << factor;
        EXPECT_LT(r.w_max, 1.5 * r.w_start) << to_string(map) << " N=" << elements << " x" << factor;
        EXPECT_LT(r.energy_error, 1e-8) << to_string(map) << " N=" << elements << " x" << factor;
      }
      for (const double factor : {1.1, 4.0}) {
        const WireRun r = run_wire(w, map, factor * limit, 2000);
        EXPECT_TRUE(r.failed || r.w_max > 1e3 * r.w_start)
            << to_string(map) << " N=" << elements << " x" << factor << ": w " << r.w_start
            << " -> " << r.w_max;
      }
    }
  }
}

// ---------------------------------------------------------------------------

TEST(ImplicitSchemeFailure, NonConvergedSolveThrowsAndKeepsState) {
  auto beam = random_curved_beam(1, 4);
  IntegratorOptions o;
  o.scheme = Scheme::kImplicit;
  o.dt = 1e-2;
  o.max_iterations = 1;
  o.max_subdivisions = 0;  // fail at once (subdivision is tested elsewhere)
  auto integrator = make_integrator(beam.model, beam.initial, o);
  const std::vector<Se3> before = integrator->poses();
  try {
    integrator->step();
    FAIL() << "a one-iteration solve converged";
  } catch (const StepFailure& f) {
    EXPECT_EQ(f.step(), 0);
    const std::string msg = f.what();
    EXPECT_NE(msg.find("residual"), std::string::npos) << msg;
    EXPECT_NE(msg.find("1 iterations"), std::string::npos) << msg;
    EXPECT_GT(f.status().max_residual, o.tolerance);
  }
  EXPECT_EQ(integrator->steps(), 0);
  for (std::size_t a = 0; a < before.size(); ++a) EXPECT_EQ(integrator->poses()[a].r, before[a].r);
  // Reports iterations and solver time on success.
  IntegratorOptions ok = o;
  ok.max_iterations = 20;
  auto good = make_integrator(beam.model, beam.initial, ok);
  const StepStatus& s = good->step();
  EXPECT_GE(s.max_iterations, 1);
  EXPECT_LE(s.max_residual, ok.tolerance);
  EXPECT_GT(s.solve_seconds, 0);
}

}  // namespace
}  // namespace liebeam
