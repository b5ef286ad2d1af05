// Static equilibrium against closed forms and published values: the roll-up
// of a cantilever by an end moment (exact with exp, second order with
// Cayley), the 45° bend under an out-of-plane tip force (Bathe–Bolourchi,
// Simo–Vu-Quoc), the prestressed string of Bensoam & Roze eq. 19, an
// independent finite-difference check of the discrete potential's
// stationarity, and the refusals (unbalanced free beam, failing increment).

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <limits>

#include "liebeam/discretisation.hpp"
#include "liebeam/statics.hpp"

namespace liebeam {
namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr double kEps = std::numeric_limits<double>::epsilon();

/// Cantilever along E1 from the origin, clamped at the start: L = 10, EI = 2,
/// GJ = 2, EA = GA = 1e4 (Simo & Vu-Quoc 1986; EI = GJ = 500 is the
/// Kinon–Betsch–Eugster set), end moment M about E3.
BeamModel rollup_model(int elements, double M, double EI = 2) {
  BeamModel m;
  m.reference = ReferenceShape::straight(Vector3::Zero(), Vector3::UnitX(), 10.0, elements);
  m.properties = BeamProperties::from_constants(1e4, 1e4, 1e4, EI, EI, EI, 1, Vector3(1, 1, 1));
  m.start = Support::kClamped;
  m.loads.push_back(Load{Load::Kind::kMoment, -1, Vector3(0, 0, M), TimeProfile::constant()});
  return m;
}

StaticOptions options(RetractionKind map, int steps = 10) {
  StaticOptions o;
  o.map = map;
  o.load_steps = steps;
  return o;
}

// M = 2πEI/L closes a full circle of radius ρ = EI/M: with exp, every node on
// the circle (centre (0, ρ, 0)) and the tip back at the root to round-off,
// for any mesh; pure bending: λ_e = (0, 0, M, 0, 0, 0), the clamp reacts −M.
TEST(Statics, ExpRollUpIsAFullCircleForAnyMesh) {
  struct Case {
    int N;
    double EI;
  };
  for (const Case& c : {Case{4, 2}, Case{10, 2}, Case{32, 2}, Case{10, 500}}) {
    const int N = c.N;
    const double L = 10, EI = c.EI, M = 2 * kPi * EI / L, rho = EI / M;
    const StaticResult res = solve_static(rollup_model(N, M, EI), options(RetractionKind::kExp));
    ASSERT_TRUE(res.converged) << res.message;
    const Vector3 centre(0, rho, 0);
    double on_circle = 0;
    for (const Se3& g : res.poses) on_circle = std::max(on_circle, std::abs((g.r - centre).norm() - rho));
    const Vector3 tip = res.poses.back().r;
    std::printf("exp roll-up N=%d EI=%g: |tip| = %.3e, max circle error = %.3e, steps %zu, "
                "iterations:", N, EI, tip.norm(), on_circle, res.load_factors.size());
    for (int it : res.iterations_per_step) std::printf(" %d", it);
    std::printf("\n");
    EXPECT_LE(tip.norm(), 1000 * kEps * L) << "N = " << N;
    EXPECT_LE(on_circle, 1000 * kEps * L) << "N = " << N;
    // The tip section turned by 2π: back to the identity.
    EXPECT_LE((res.poses.back().R - Matrix3::Identity()).cwiseAbs().maxCoeff(), 1000 * kEps);
    const Vector6 bending = (Vector6() << 0, 0, M, 0, 0, 0).finished();
    for (const Vector6& lambda : res.stresses)
      EXPECT_LE((lambda - bending).cwiseAbs().maxCoeff(), 1e-9 * M) << lambda.transpose();
    EXPECT_LE((res.reaction_start + bending).cwiseAbs().maxCoeff(), 1e-9 * M)
        << res.reaction_start.transpose();
    EXPECT_EQ(res.load_factors.back(), 1.0);
    EXPECT_LE(res.max_residual, 1e-12);
  }
}

// Half the moment: tip at (ρ sin(L/ρ), ρ(1 − cos(L/ρ)), 0) exactly; the
// same with the end clamped instead of the start (chain built from the end).
TEST(Statics, ExpHalfRollUpTipIsExactFromEitherEnd) {
  const double L = 10, EI = 2, M = kPi * EI / L, rho = EI / M;
  for (int N : {4, 10}) {
    const StaticResult res = solve_static(rollup_model(N, M), options(RetractionKind::kExp, 5));
    ASSERT_TRUE(res.converged) << res.message;
    const Vector3 expected(rho * std::sin(L / rho), rho * (1 - std::cos(L / rho)), 0);
    const double err = (res.poses.back().r - expected).norm();
    std::printf("exp half roll-up N=%d: tip error %.3e\n", N, err);
    EXPECT_LE(err, 1000 * kEps * L);

    // Mirror image under x → L − x (a moment about E3 changes sign): clamp
    // the end, moment −M at the start.
    BeamModel m = rollup_model(N, 0);
    m.start = Support::kFree;
    m.end = Support::kClamped;
    m.loads = {Load{Load::Kind::kMoment, 0, Vector3(0, 0, -M), TimeProfile::constant()}};
    const StaticResult mirrored = solve_static(m, options(RetractionKind::kExp, 5));
    ASSERT_TRUE(mirrored.converged) << mirrored.message;
    const Vector3 start_expected(L - rho * std::sin(L / rho), rho * (1 - std::cos(L / rho)), 0);
    EXPECT_LE((mirrored.poses.front().r - start_expected).norm(), 1000 * kEps * L)
        << mirrored.poses.front().r.transpose();
  }
}

// Cayley: the tip of the full circle misses the root by O(Δs²). Observed
// order log2(e_N / e_2N) on N = 16, 32, 64, 128 tends to 2.
TEST(Statics, CayleyRollUpConvergesAtSecondOrder) {
  const double L = 10, EI = 2, M = 2 * kPi * EI / L;
  std::vector<double> err;
  const std::vector<int> meshes = {16, 32, 64, 128};
  for (int N : meshes) {
    // Two increments: the accuracy does not depend on the load path (and the
    // Jacobians of the finest mesh dominate this test's run time).
    const StaticResult res = solve_static(rollup_model(N, M), options(RetractionKind::kCayley, 2));
    ASSERT_TRUE(res.converged) << res.message;
    err.push_back(res.poses.back().r.norm());
  }
  for (std::size_t i = 0; i < meshes.size(); ++i) {
    std::printf("cayley roll-up N=%d: |tip| = %.6e", meshes[i], err[i]);
    if (i > 0) std::printf(", order %.4f", std::log2(err[i - 1] / err[i]));
    std::printf("\n");
  }
  for (std::size_t i = 1; i < meshes.size(); ++i) {
    const double order = std::log2(err[i - 1] / err[i]);
    EXPECT_GT(order, 1.8) << "N = " << meshes[i];
    EXPECT_LT(order, 2.2) << "N = " << meshes[i];
  }
  // Asymptotic regime: the last order within 1 % of 2.
  EXPECT_NEAR(std::log2(err[err.size() - 2] / err.back()), 2.0, 0.02);
}

// 45° bend, radius 100, clamped at the origin with tangent +y, centre
// (100, 0, 0), dead tip force P along +z [docs/validation.md, "Reference problems: Beams"].
BeamModel bend45(double P, int elements = 8) {
  BeamModel m;
  m.reference = ReferenceShape::arc(Vector3::Zero(), Vector3::UnitY(), Vector3::UnitX(), 100.0,
                                    kPi / 4, elements);
  const double EA = 1e7, EI = 833333.33, GA = 4.1667e6;
  m.properties = BeamProperties::from_constants(EA, GA, GA, EI, EI, EI, 1, Vector3(1, 1, 1));
  m.start = Support::kClamped;
  m.loads.push_back(Load{Load::Kind::kForce, -1, Vector3(0, 0, P), TimeProfile::constant()});
  return m;
}

class Bend45 : public ::testing::TestWithParam<RetractionKind> {};

// Tip positions at P = 300 and 600 against Simo & Vu-Quoc 1986 (4 digits)
// and Bathe & Bolourchi 1979 (3 digits), 8 elements as in both papers. The
// published values are those of other finite elements at 8 elements, not
// the continuum: the bound is the spread between the two papers (up to 0.6
// in z at P = 300), and exp at 8 elements is within 0.1 of SVQ (measured
// 0.08), within 0.7 with Cayley (second-order strains: 0.56 in z at P = 600).
TEST_P(Bend45, TipMatchesPublishedValues) {
  struct Case {
    double P;
    Vector3 svq, bb;
  };
  for (const Case& c : {Case{300, Vector3(22.33, 58.84, 40.08), Vector3(22.5, 59.2, 39.5)},
                        Case{600, Vector3(15.79, 47.23, 53.37), Vector3(15.9, 47.2, 53.4)}}) {
    const BeamModel m = bend45(c.P);
    ASSERT_NEAR(m.reference.poses.back().r.x(), 29.29, 0.01);
    ASSERT_NEAR(m.reference.poses.back().r.y(), 70.71, 0.01);
    const StaticResult res = solve_static(m, options(GetParam(), 10));
    ASSERT_TRUE(res.converged) << res.message;
    const Vector3 tip = res.poses.back().r;
    std::printf("bend45 %s P=%g: tip (%.4f, %.4f, %.4f), |tip - SVQ| = %.3f, |tip - BB| = %.3f, "
                "steps %zu, residual %.2e\n",
                to_string(GetParam()), c.P, tip.x(), tip.y(), tip.z(), (tip - c.svq).norm(),
                (tip - c.bb).norm(), res.load_factors.size(), res.max_residual);
    EXPECT_EQ(res.stability, "stable");
    const double tol_svq = GetParam() == RetractionKind::kExp ? 0.1 : 0.7;
    for (int i = 0; i < 3; ++i) {
      EXPECT_NEAR(tip[i], c.svq[i], tol_svq) << "P = " << c.P << ", i = " << i;
      EXPECT_NEAR(tip[i], c.bb[i], 1.0) << "P = " << c.P << ", i = " << i;
    }
    // The clamp carries the whole load: force −P E3, moment −(r_tip − 0) × P E3.
    const Vector3 F(0, 0, c.P);
    EXPECT_LE((res.reaction_start.tail<3>() + F).norm(), 1e-8 * c.P);
    EXPECT_LE((res.reaction_start.head<3>() + tip.cross(F)).norm(), 1e-8 * c.P * 100);
  }
}

// Equilibrium checked independently of the solver's residual (2): (a) the
// node balance (1) at every free node, and (b) a central finite difference
// of the discrete potential V(g) − F·r_tip (dead force: conservative) in
// every direction ζ of every free node, g_a → g_a τ(hζ).
TEST_P(Bend45, EquilibriumIsAStationaryPointOfThePotential) {
  const double P = 600;
  const BeamModel m = bend45(P);
  const StaticResult res = solve_static(m, options(GetParam(), 10));
  ASSERT_TRUE(res.converged) << res.message;
  const std::vector<Vector6> balance = static_residuals(m, GetParam(), res.poses);
  // Scale: the stress terms, ~ P × lever arm for moments, P for forces.
  double worst_balance = 0;
  for (int a = 1; a < m.nodes(); ++a) {
    const Vector6& r = balance[a];
    worst_balance = std::max({worst_balance, r.head<3>().norm() / (P * 100), r.tail<3>().norm() / P});
  }
  const Discretisation d(m, GetParam());
  const Vector3 F(0, 0, P);
  const auto potential = [&](const std::vector<Se3>& g) { return d.stored_energy(g) - F.dot(g.back().r); };
  double worst_fd = 0;
  const double h = 1e-5;
  with_retraction(GetParam(), [&](auto map) {
    using Map = decltype(map);
    for (int a = 1; a < m.nodes(); ++a)
      for (int i = 0; i < 6; ++i) {
        Vector6 z = Vector6::Zero();
        z[i] = h;
        std::vector<Se3> gp = res.poses, gm = res.poses;
        gp[a] = gp[a] * Map::tau(z);
        gm[a] = gm[a] * Map::tau(Vector6(-z));
        const double dV = (potential(gp) - potential(gm)) / (2 * h);
        // Per unit rotation: P × 100 (lever); per unit translation: P.
        worst_fd = std::max(worst_fd, std::abs(dV) / (i < 3 ? P * 100 : P));
      }
  });
  std::printf("bend45 %s: max node balance %.2e, max finite-difference gradient %.2e "
              "(relative)\n", to_string(GetParam()), worst_balance, worst_fd);
  EXPECT_LE(worst_balance, 1e-10);
  // Central difference: O(h²) truncation of a potential with curvature EA/ℓ
  // plus round-off ε V / h; both ≲ 1e-6 of the scale here.
  EXPECT_LE(worst_fd, 1e-6);
  // And the FD gradient is not blind: the reference shape is far from equilibrium.
  std::vector<Se3> gp = m.reference.poses, gm = m.reference.poses;
  Vector6 z = Vector6::Zero();
  z[5] = h;
  gp.back().r += gp.back().R * z.tail<3>();
  gm.back().r -= gm.back().R * z.tail<3>();
  EXPECT_GT(std::abs(potential(gp) - potential(gm)) / (2 * h) / P, 0.5);
}

// Mesh convergence of the 45° bend (P = 600, exp): successive tip changes
// shrink by 4 per halving of ℓ (second order: the strain varies along the
// beam), and the Richardson limit is where the published 8-element values
// of SVQ and BB sit within 0.2 (measured limit ≈ (15.685, 47.150, 53.476)).
TEST(Statics, Bend45ConvergesAtSecondOrderInTheMesh) {
  std::vector<Vector3> tip;
  for (int N : {8, 16, 32, 64}) {
    const StaticResult res = solve_static(bend45(600, N), options(RetractionKind::kExp, 2));
    ASSERT_TRUE(res.converged) << res.message;
    tip.push_back(res.poses.back().r);
  }
  std::vector<double> change;
  for (std::size_t i = 1; i < tip.size(); ++i) change.push_back((tip[i] - tip[i - 1]).norm());
  const Vector3 limit = tip.back() + (tip.back() - tip[tip.size() - 2]) / 3;
  std::printf("bend45 exp tip changes 8→16→32→64: %.4e %.4e %.4e, ratios %.3f %.3f; "
              "Richardson limit (%.4f, %.4f, %.4f)\n",
              change[0], change[1], change[2], change[0] / change[1], change[1] / change[2],
              limit.x(), limit.y(), limit.z());
  for (std::size_t i = 1; i < change.size(); ++i) {
    EXPECT_GT(change[i - 1] / change[i], 3.6);
    EXPECT_LT(change[i - 1] / change[i], 4.4);
  }
  EXPECT_LE((limit - Vector3(15.79, 47.23, 53.37)).norm(), 0.2);
}

INSTANTIATE_TEST_SUITE_P(Maps, Bend45, ::testing::Values(RetractionKind::kCayley, RetractionKind::kExp),
                         [](const auto& info) { return std::string(to_string(info.param)); });

/// Straight string along E1, L = 10, EA = 1e4, 6 elements.
BeamModel string_model(Support start, Support end) {
  BeamModel m;
  m.reference = ReferenceShape::straight(Vector3::Zero(), Vector3::UnitX(), 10, 6);
  m.properties = BeamProperties::from_constants(1e4, 1e4, 1e4, 2, 2, 2, 1, Vector3(1, 1, 1));
  m.start = start;
  m.end = end;
  return m;
}

// Prestressed equilibrium (paper eq. 19): start pinned, end pulled by αEA E1
// → r_a = (1 + α) X_a E1, R_a = I exactly, tension λ_e[3] = αEA in every
// element, the pin reacts −αEA E1, for both maps.
TEST(Statics, PrestressedStringIsPaperEquation19) {
  const double alpha = 4e-3, EA = 1e4, L = 10;
  for (RetractionKind map : {RetractionKind::kCayley, RetractionKind::kExp}) {
    BeamModel m = string_model(Support::kPinned, Support::kFree);
    m.loads.push_back(Load{Load::Kind::kForce, -1, Vector3(alpha * EA, 0, 0), TimeProfile::constant()});
    const StaticResult res = solve_static(m, options(map, 1));
    ASSERT_TRUE(res.converged) << res.message;
    for (int a = 0; a < m.nodes(); ++a) {
      const Vector3 X = m.reference.poses[a].r;
      EXPECT_LE((res.poses[a].r - (1 + alpha) * X).norm(), 100 * kEps * L) << to_string(map) << " node " << a;
      EXPECT_LE((res.poses[a].R - Matrix3::Identity()).cwiseAbs().maxCoeff(), 100 * kEps);
    }
    for (const Vector6& lambda : res.stresses) EXPECT_NEAR(lambda[3], alpha * EA, 1e-9 * EA);
    EXPECT_NEAR(res.reaction_start[3], -alpha * EA, 1e-9 * EA);
    EXPECT_EQ(res.stability, "stable");
    EXPECT_LE(res.reaction_start.head<3>().norm() + res.reaction_start.tail<2>().norm(), 1e-9 * EA);
  }
}

// The same state held by both pins (the end pin's reaction an unknown): start at 0,
// end displaced to (1 + α)L, interior nodes starting unstretched → uniform
// stretch, tension αEA, reactions ∓αEA E1.
TEST(Statics, PinnedPinnedStretchedStringIsUniform) {
  const double alpha = 4e-3, EA = 1e4, L = 10;
  for (RetractionKind map : {RetractionKind::kCayley, RetractionKind::kExp}) {
    const BeamModel m = string_model(Support::kPinned, Support::kPinned);
    std::vector<Se3> initial = m.reference.poses;
    initial.back().r.x() = (1 + alpha) * L;
    const StaticResult res = solve_static(m, options(map, 1), initial);
    ASSERT_TRUE(res.converged) << res.message;
    for (int a = 0; a < m.nodes(); ++a)
      EXPECT_LE((res.poses[a].r - (1 + alpha) * m.reference.poses[a].r).norm(), 1e-12 * L)
          << to_string(map) << " node " << a;
    for (const Vector6& lambda : res.stresses) EXPECT_NEAR(lambda[3], alpha * EA, 1e-8 * EA);
    EXPECT_NEAR(res.reaction_start[3], -alpha * EA, 1e-8 * EA);
    EXPECT_NEAR(res.reaction_end[3], alpha * EA, 1e-8 * EA);
  }
}

// A pinned rod under gravity hangs straight down from a start tilted 30°
// below the horizontal: the lumped weights stretch it by
// Σ_e ℓ T_e/EA = ρA g L²/(2EA) exactly (T_e = g Σ_{b>e} m_b is linear in the
// element midpoints, so the midpoint sum is exact), the pin carries the
// weight, and the equilibrium is stable. From 30° above the horizontal
// Newton finds the inverted one, compressed by the same amount, and says
// it is unstable.
TEST(Statics, PinnedRodHangsUnderItsWeight) {
  const double L = 1, EA = 1e4, rhoA = 1, g = 9.81, stretch = rhoA * g * L * L / (2 * EA);
  for (RetractionKind map : {RetractionKind::kCayley, RetractionKind::kExp}) {
    BeamModel m;
    m.reference = ReferenceShape::straight(Vector3::Zero(), Vector3::UnitX(), L, 10);
    m.properties = BeamProperties::from_constants(EA, EA, EA, 10, 10, 10, rhoA, Vector3(1, 1, 1));
    m.start = Support::kPinned;
    m.loads = {Load{Load::Kind::kGravity, 0, Vector3(0, 0, -g), TimeProfile::constant()}};
    for (double tilt : {-kPi / 6, kPi / 6}) {
      const Se3 turn(so3_exp<double>(Vector3(0, -tilt, 0)), Vector3::Zero());
      std::vector<Se3> initial;
      for (const Se3& G : m.reference.poses) initial.push_back(turn * G);
      const StaticResult res = solve_static(m, options(map, 10), initial);
      ASSERT_TRUE(res.converged) << res.message;
      const Vector3 tip = res.poses.back().r;
      std::printf("pinned rod %s, start tilted %+.0f°: tip (%.3g, %.3g, %.12f), %s (ratio %.3g)\n",
                  to_string(map), tilt * 180 / kPi, tip.x(), tip.y(), tip.z(), res.stability.c_str(),
                  res.stiffness_ratio);
      const bool hanging = tilt < 0;
      EXPECT_LE(std::abs(tip.z() - (hanging ? -(L + stretch) : L - stretch)), 100 * kEps) << tip.transpose();
      EXPECT_LE(std::abs(tip.x()) + std::abs(tip.y()), 100 * kEps) << tip.transpose();
      EXPECT_NEAR(res.reaction_start[5], rhoA * g * L, 1e-12 * rhoA * g * L);
      EXPECT_EQ(res.stability, hanging ? "stable" : "unstable") << res.message;
      if (!hanging) {
        EXPECT_NE(res.message.find("unstable equilibrium"), std::string::npos) << res.message;
      }
    }
  }
}

// Euler buckling: a straight cantilever column under a dead compressive tip
// force P stays straight (no lateral perturbation), an equilibrium either
// way; it is stable below P_cr = π²EI/(4L²) and unstable above (slender:
// EA = GA = 1e6 EI/L², so the shear and extension corrections are ~1e-6,
// the mesh error of 20 elements ~1e-3, both far inside ±10 %).
TEST(Statics, ColumnIsStableBelowTheEulerLoadOnly) {
  const double L = 1, EI = 1, Pcr = kPi * kPi * EI / (4 * L * L);
  for (double factor : {0.9, 1.1}) {
    BeamModel m;
    m.reference = ReferenceShape::straight(Vector3::Zero(), Vector3::UnitZ(), L, 20);
    m.properties = BeamProperties::from_constants(1e6, 1e6, 1e6, 1, EI, EI, 1, Vector3(1, 1, 1));
    m.start = Support::kClamped;
    m.loads = {Load{Load::Kind::kForce, -1, Vector3(0, 0, -factor * Pcr), TimeProfile::constant()}};
    const StaticResult res = solve_static(m, options(RetractionKind::kExp, 1));
    ASSERT_TRUE(res.converged) << res.message;
    std::printf("column at %.1f P_cr: %s (ratio %.3g)\n", factor, res.stability.c_str(), res.stiffness_ratio);
    EXPECT_EQ(res.stability, factor < 1 ? "stable" : "unstable");
    EXPECT_NEAR(res.poses.back().r.z(), L * (1 - factor * Pcr / 1e6), 1e-12);
  }
}

// Both ends supported (the far support's reaction an unknown of the chain):
// a small central force P on a beam clamped–clamped or pinned–pinned,
// midspan deflection against Timoshenko's PL³/(192EI) (clamped) or
// PL³/(48EI) (pinned) + PL/(4κGA). P = 1e-6 keeps the membrane tension
// ~EA(δ/L)² negligible (N L²/EI ~ 1e-7). The discrete error is second
// order (measured −4/N² clamped, −1/N² pinned).
TEST(Statics, SupportedBothEndsMatchesTimoshenkoAtSecondOrder) {
  const double L = 10, EI = 2, GA = 1e4, P = 1e-6;
  for (Support sup : {Support::kClamped, Support::kPinned}) {
    const double exact = P * L * L * L / ((sup == Support::kClamped ? 192 : 48) * EI) + P * L / (4 * GA);
    std::vector<double> err;
    for (int N : {10, 20, 40}) {
      BeamModel m = rollup_model(N, 0);
      m.start = m.end = sup;
      m.loads = {Load{Load::Kind::kForce, N / 2, Vector3(0, P, 0), TimeProfile::constant()}};
      const StaticResult res = solve_static(m, options(RetractionKind::kExp, 1));
      ASSERT_TRUE(res.converged) << res.message;
      err.push_back(res.poses[N / 2].r.y() / exact - 1);
      // The two supports share the load.
      EXPECT_NEAR(res.reaction_start[4] + res.reaction_end[4], -P, 1e-6 * P);
      EXPECT_EQ(res.stability, "stable");
    }
    std::printf("%s-%s, central force: relative midspan error N=10,20,40: %.4e %.4e %.4e\n",
                to_string(sup), to_string(sup), err[0], err[1], err[2]);
    for (std::size_t i = 1; i < err.size(); ++i) {
      EXPECT_GT(err[i - 1] / err[i], 3.9);
      EXPECT_LT(err[i - 1] / err[i], 4.1);
    }
    EXPECT_LT(std::abs(err.back()), 3e-3);
  }
}

// A beam with no supports under a net force (or a net pure moment) has no
// equilibrium: refused before any Newton iteration, nothing else changed.
TEST(Statics, FreeFreeBeamWithNetLoadIsRejected) {
  BeamModel m = string_model(Support::kFree, Support::kFree);
  m.loads = {Load{Load::Kind::kForce, -1, Vector3(0, 1, 0), TimeProfile::constant()}};
  StaticResult res = solve_static(m, options(RetractionKind::kExp));
  EXPECT_FALSE(res.converged);
  EXPECT_NE(res.message.find("net force (0, 1, 0)"), std::string::npos) << res.message;
  EXPECT_NE(res.message.find("no static equilibrium"), std::string::npos) << res.message;
  EXPECT_TRUE(res.iterations_per_step.empty());
  EXPECT_EQ(res.poses.size(), m.reference.poses.size());

  m.loads = {Load{Load::Kind::kMoment, 2, Vector3(0, 0, 1), TimeProfile::constant()}};
  res = solve_static(m, options(RetractionKind::kExp));
  EXPECT_FALSE(res.converged);
  EXPECT_NE(res.message.find("net moment"), std::string::npos) << res.message;
}

// A free–free beam under a balanced pull (±αEA E1 at its ends) stretches
// uniformly: held by the gauge pin at its start, whose rotation about E1 is
// a null direction (minimum-norm Newton step).
TEST(Statics, FreeFreeBalancedPullStretchesUniformly) {
  const double alpha = 1e-3, EA = 1e4, L = 10;
  BeamModel m = string_model(Support::kFree, Support::kFree);
  m.loads = {Load{Load::Kind::kForce, 0, Vector3(-alpha * EA, 0, 0), TimeProfile::constant()},
             Load{Load::Kind::kForce, -1, Vector3(alpha * EA, 0, 0), TimeProfile::constant()}};
  const StaticResult res = solve_static(m, options(RetractionKind::kExp, 1));
  ASSERT_TRUE(res.converged) << res.message;
  EXPECT_NEAR((res.poses.back().r - res.poses.front().r).norm(), (1 + alpha) * L, 1e-10 * L);
  for (const Vector6& lambda : res.stresses) EXPECT_NEAR(lambda[3], alpha * EA, 1e-7 * EA);
}

// An increment that cannot converge is reported with its step, load factor,
// residual and iterations, and the result holds the last converged poses
// (here the initial ones), never a partially solved step.
TEST(Statics, NonConvergedIncrementIsReported) {
  StaticOptions o = options(RetractionKind::kExp, 1);
  o.max_iterations = 1;
  o.max_bisections = 2;
  const BeamModel m = bend45(600);
  const StaticResult res = solve_static(m, o);
  EXPECT_FALSE(res.converged);
  for (const char* part : {"load step 1 ", "load factor 0 -> 0.25", "did not converge",
                           "relative residual", "1 iterations", "max_bisections"})
    EXPECT_NE(res.message.find(part), std::string::npos) << part << " in: " << res.message;
  EXPECT_TRUE(res.load_factors.empty());
  EXPECT_EQ(res.rejected_steps, 2);
  EXPECT_EQ(res.failed_load_factor, 0.25);
  EXPECT_EQ(res.failed_iterations, 1);
  EXPECT_GT(res.failed_residual, o.tolerance);
  for (int a = 0; a < m.nodes(); ++a)
    EXPECT_EQ((res.poses[a].r - m.reference.poses[a].r).norm(), 0.0) << a;
}

// Adaptive load stepping: the 45° bend at P = 600 in one nominal increment
// with max_iterations = 4 does not converge from the unloaded arc; the
// increment is halved, and the halved path reaches the same equilibrium as
// ten nominal increments with the default iteration limit.
TEST(Statics, HalvedIncrementsReachTheSameEquilibrium) {
  StaticOptions one = options(RetractionKind::kExp, 1);
  one.max_iterations = 4;
  const StaticResult a = solve_static(bend45(600), one);
  const StaticResult b = solve_static(bend45(600), options(RetractionKind::kExp, 10));
  ASSERT_TRUE(a.converged) << a.message;
  ASSERT_TRUE(b.converged) << b.message;
  std::printf("bend45 P=600, 1 nominal step, max_iterations 4: %zu steps used, %d halved:",
              a.load_factors.size(), a.rejected_steps);
  for (double f : a.load_factors) std::printf(" %g", f);
  std::printf("\n");
  EXPECT_GT(a.rejected_steps, 0);
  EXPECT_GT(a.load_factors.size(), 1u);
  EXPECT_EQ(a.load_factors.size(), a.iterations_per_step.size());
  EXPECT_EQ(a.load_factors.back(), 1.0);
  for (std::size_t k = 1; k < a.load_factors.size(); ++k) EXPECT_GT(a.load_factors[k], a.load_factors[k - 1]);
  for (int it : a.iterations_per_step) EXPECT_LE(it, 4);
  for (int n = 0; n < 9; ++n) EXPECT_LE((a.poses[n].r - b.poses[n].r).norm(), 1e-9 * 100) << n;
}

TEST(Statics, OptionsAndModelAreValidated) {
  const auto message = [](const StaticOptions& o) {
    try {
      o.validate();
    } catch (const std::invalid_argument& e) {
      return std::string(e.what());
    }
    return std::string("no throw");
  };
  StaticOptions o;
  o.load_steps = 0;
  EXPECT_EQ(message(o), "static load_steps = 0 violates load_steps >= 1");
  o = StaticOptions{};
  o.tolerance = -1;
  EXPECT_EQ(message(o), "static tolerance = -1 violates 0 < tolerance < 1");
  o = StaticOptions{};
  o.max_iterations = 0;
  EXPECT_EQ(message(o), "static max_iterations = 0 violates max_iterations >= 1");
  o = StaticOptions{};
  o.max_bisections = 31;
  EXPECT_EQ(message(o), "static max_bisections = 31 violates 0 <= max_bisections <= 30");

  BeamModel m = rollup_model(4, 1);
  m.start_motion = EndMotion{};
  EXPECT_THROW(solve_static(m, StaticOptions{}), std::invalid_argument);
  m = rollup_model(4, 1);
  EXPECT_THROW(solve_static(m, StaticOptions{}, std::vector<Se3>(3)), std::invalid_argument);
}

}  // namespace
}  // namespace liebeam
