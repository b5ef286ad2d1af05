// Beam model: section and material closed forms, reference shapes and their
// strains, energies of simple states, and input validation messages.

#include <gtest/gtest.h>

#include <cmath>
#include <numbers>

#include "liebeam/discretisation.hpp"
#include "testing/beams.hpp"

namespace liebeam {
namespace {

constexpr double kPi = std::numbers::pi;
constexpr double kTol = 1e-14;

TEST(Section, CircleClosedForms) {
  const double r = 0.3;
  const Section s = Section::circle(r);
  EXPECT_NEAR(s.area, kPi * r * r, kTol);
  EXPECT_NEAR(s.I2, kPi * std::pow(r, 4) / 4, kTol);
  EXPECT_NEAR(s.I3, s.I2, kTol);
  EXPECT_NEAR(s.polar_moment, kPi * std::pow(r, 4) / 2, kTol);
  EXPECT_NEAR(s.torsion_constant, s.polar_moment, kTol);  // exact for a circle
}

TEST(Section, RectangleClosedForms) {
  const Section s = Section::rectangle(2.0, 0.5);  // width along E2, height along E3
  EXPECT_NEAR(s.area, 1.0, kTol);
  EXPECT_NEAR(s.I2, 2.0 * 0.125 / 12, kTol);  // ∫ x₃² = b h³/12
  EXPECT_NEAR(s.I3, 0.5 * 8.0 / 12, kTol);    // ∫ x₂² = h b³/12
  EXPECT_NEAR(s.polar_moment, s.I2 + s.I3, kTol);
  // Saint-Venant torsion of a square: J = 0.140577 a⁴ (series solution);
  // Roark's approximation is within 0.2 %.
  EXPECT_NEAR(Section::rectangle(1, 1).torsion_constant / 0.140577, 1.0, 2e-3);
  // Thin strip: J → a c³/3.
  EXPECT_NEAR(Section::rectangle(1, 1e-3).torsion_constant / (1e-9 / 3), 1.0, 1e-3);
}

TEST(Material, ShearModulusFromPoisson) {
  const Material m = Material::from_poisson(7850, 2e11, 0.3, 0.8864);
  EXPECT_NEAR(m.shear, 2e11 / 2.6, 1e-3);
  EXPECT_EQ(m.shear_coefficient, 0.8864);
  // ν = 0.5 (incompressible: PyElastica's default) gives G = E/3; above it, or
  // at −1, no material.
  EXPECT_NEAR(Material::from_poisson(7850, 3e6, 0.5).shear, 1e6, 1e-9);
  EXPECT_THROW(Material::from_poisson(7850, 2e11, std::nextafter(0.5, 1.0)), std::invalid_argument);
  EXPECT_THROW(Material::from_poisson(7850, 2e11, -1.0), std::invalid_argument);
}

TEST(BeamProperties, StiffnessAndInertiaFromSection) {
  const Section s = Section::rectangle(0.2, 0.1);
  const Material m{1000, 1e9, 4e8, 5.0 / 6};
  const BeamProperties p = BeamProperties::from_section(s, m);
  // ℂ = diag(G I_t, E I₂, E I₃, E A, κ G A, κ G A)    [Bensoam & Roze eq. (12)]
  EXPECT_NEAR(p.stiffness[0], m.shear * s.torsion_constant, 1e-6);
  EXPECT_NEAR(p.stiffness[1], m.young * s.I2, 1e-6);
  EXPECT_NEAR(p.stiffness[2], m.young * s.I3, 1e-6);
  EXPECT_NEAR(p.stiffness[3], m.young * s.area, 1e-6);
  EXPECT_NEAR(p.stiffness[4], 5.0 / 6 * m.shear * s.area, 1e-6);
  // 𝕁 = diag(ρ(I₂+I₃), ρI₂, ρI₃, ρA, ρA, ρA)      (J = ∫ ŵ₀ᵀŵ₀ dS)
  EXPECT_NEAR(p.inertia[0], m.density * (s.I2 + s.I3), 1e-12);
  EXPECT_NEAR(p.inertia[1], m.density * s.I2, 1e-12);
  EXPECT_NEAR(p.inertia[3], m.density * s.area, 1e-12);
}

TEST(BeamProperties, RejectsNonPositiveConstantsByName) {
  try {
    BeamProperties::from_constants(-1, 1, 1, 1, 1, 1, 1, Vector3(1, 1, 1));
    FAIL();
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("EA = -1 violates EA > 0"), std::string::npos) << e.what();
  }
  EXPECT_THROW(BeamProperties::from_constants(1, 1, 1, 1, 1, 1, std::nan(""), Vector3(1, 1, 1)),
               std::invalid_argument);
}

TEST(ReferenceShape, StraightFrameTakesE1ToTheDirection) {
  for (const Vector3& d : {Vector3(1, 0, 0), Vector3(0, 1, 1), Vector3(-1, 0, 0), Vector3(-1, 1e-9, 0)}) {
    const ReferenceShape s = ReferenceShape::straight(Vector3(1, 2, 3), d, 4.0, 8);
    ASSERT_EQ(s.poses.size(), 9u);
    EXPECT_NEAR(s.length(), 4.0, kTol);
    for (const Se3& g : s.poses) {
      EXPECT_LT((g.R.col(0) - d.normalized()).norm(), 1e-12);
      EXPECT_LT(orthonormality_error(g.R), 1e-14);
      EXPECT_NEAR(g.R.determinant(), 1.0, 1e-14);
    }
    EXPECT_LT((s.poses.back().r - (Vector3(1, 2, 3) + 4.0 * d.normalized())).norm(), 1e-14);
  }
}

// The 45° bend of Bathe–Bolourchi: radius 100, tangent +y at the origin,
// centre at (100, 0, 0): the free end is at (29.29, 70.71, 0).
TEST(ReferenceShape, ArcOfTheFortyFiveDegreeBend) {
  const ReferenceShape s = ReferenceShape::arc(Vector3::Zero(), Vector3::UnitY(), Vector3::UnitX(),
                                               100, kPi / 4, 8);
  const Vector3 end = s.poses.back().r;
  EXPECT_NEAR(end.x(), 100 * (1 - std::cos(kPi / 4)), 1e-11);
  EXPECT_NEAR(end.y(), 100 * std::sin(kPi / 4), 1e-11);
  EXPECT_NEAR(end.z(), 0, 1e-14);
  EXPECT_NEAR(s.length(), 100 * kPi / 4, 1e-12);
  for (const Se3& g : s.poses) {
    EXPECT_NEAR((g.r - Vector3(100, 0, 0)).norm(), 100, 1e-11);
    EXPECT_NEAR(g.R.col(0).dot(g.r - Vector3(100, 0, 0)), 0, 1e-11);  // tangent ⟂ radius
    EXPECT_LT((g.R.col(1) - (Vector3(100, 0, 0) - g.r) / 100).norm(), 1e-12);  // E₂ to centre
  }
}

// Reference strain of an arc: curvature 1/ρ about E₃, unit stretch. Exact
// with exp (constant strain is exact); Cayley gives 2 tan(φ/2)/ℓ, second order.
TEST(Discretisation, ArcReferenceStrain) {
  const double rho = 2.0, angle = 1.0;
  BeamModel m;
  m.properties = testing::spaghetti_properties();
  for (const int N : {4, 8}) {
    m.reference = ReferenceShape::arc(Vector3::Zero(), Vector3::UnitX(), Vector3::UnitY(), rho, angle, N);
    const Discretisation exp_disc(m, RetractionKind::kExp), cay_disc(m, RetractionKind::kCayley);
    const double phi = angle / N, ell = rho * phi;
    for (int e = 0; e < N; ++e) {
      Vector6 exact;
      exact << 0, 0, 1 / rho, 1, 0, 0;
      EXPECT_LT((exp_disc.reference_strain(e) - exact).norm(), 1e-14);
      const Vector6 cay = cay_disc.reference_strain(e);
      EXPECT_NEAR(cay[2], 2 * std::tan(phi / 2) / ell, 1e-14);
      // Cayley's translation (I − ω^/2) t of the chord t: (2ρ tan(φ/2), 0, 0)
      EXPECT_NEAR(cay[3], 2 * rho * std::tan(phi / 2) / ell, 1e-14);
      EXPECT_NEAR(cay[4], 0, 1e-14);
    }
    EXPECT_LT(exp_disc.stored_energy(m.reference.poses), 1e-24);
    EXPECT_LT(cay_disc.stored_energy(m.reference.poses), 1e-24);
  }
}

TEST(Discretisation, LumpedMassAndKineticEnergyOfATranslation) {
  BeamModel m;
  m.reference = ReferenceShape::straight(Vector3::Zero(), Vector3::UnitZ(), 3.0, 6);
  m.properties = testing::spaghetti_properties();
  const Discretisation d(m, RetractionKind::kCayley);
  double total = 0;
  for (int a = 0; a < d.nodes(); ++a) total += d.node_length(a);
  EXPECT_NEAR(total, 3.0, kTol);
  EXPECT_NEAR(d.node_length(0), 0.25, kTol);
  EXPECT_NEAR(d.node_length(3), 0.5, kTol);
  InitialConditions ic;
  ic.velocity = Vector3(1, 2, 2);
  ic.angular_velocity = Vector3(0, 0, 0.5);  // spin about the beam axis
  const auto xi = ic.twists(m.reference.poses);
  // ½ M v² + ½ (ρJ₁ L) ω² (spin about E₁ = z).
  EXPECT_NEAR(d.kinetic_energy(xi), 0.5 * 3.0 * 9.0 + 0.5 * 20 * 3.0 * 0.25, 1e-12);
}

template <typename F>
void expect_message(F f, const std::string& needle) {
  try {
    f();
    FAIL() << "accepted: " << needle;
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find(needle), std::string::npos) << e.what();
  }
}

TEST(BeamModel, ValidationNamesTheCulprit) {
  expect_message([] { ReferenceShape::straight(Vector3::Zero(), Vector3::UnitX(), -1, 4); },
                 "length = -1 violates length > 0");
  expect_message([] { ReferenceShape::straight(Vector3::Zero(), Vector3::UnitX(), 1, 0); },
                 "elements = 0 violates elements >= 1");
  expect_message([] { ReferenceShape::straight(Vector3::Zero(), Vector3::Zero(), 1, 2); },
                 "direction");
  expect_message([] { ReferenceShape::arc(Vector3::Zero(), Vector3::UnitX(), Vector3::UnitX(), 1, 1, 2); },
                 "toward_center");
  expect_message([] { ReferenceShape::from_poses({Se3(), Se3()}); }, "element 0 has length 0");
  BeamModel m;
  m.reference = ReferenceShape::straight(Vector3::Zero(), Vector3::UnitX(), 1, 4);
  m.loads.push_back(Load{Load::Kind::kForce, 9, Vector3::UnitX(), TimeProfile::constant()});
  expect_message([&] { m.validate(); }, "loads[0].node = 9 violates 0 <= node <= 4");
  m.loads[0] = Load{Load::Kind::kForce, 1, Vector3::UnitX(), TimeProfile::ramp(2, 1)};
  expect_message([&] { m.validate(); }, "loads[0]: ramp profile");
  IntegratorOptions o;
  o.dt = -1;
  expect_message([&] { o.validate(); }, "dt = -1 violates dt > 0");
}

TEST(TimeProfile, RampAndTableArePiecewiseLinear) {
  const TimeProfile ramp = TimeProfile::ramp(1, 3);
  EXPECT_EQ(ramp(0.5), 0);
  EXPECT_NEAR(ramp(2), 0.5, kTol);
  EXPECT_EQ(ramp(4), 1);
  const TimeProfile table = TimeProfile::table({0, 1, 2}, {0, 10, -10});
  EXPECT_NEAR(table(0.25), 2.5, kTol);
  EXPECT_NEAR(table(1.5), 0, kTol);
  EXPECT_EQ(table(5), -10);
  EXPECT_EQ(table(-1), 0);
}

TEST(Loads, DistributedLoadsLumpToTheirResultant) {
  // Uneven elements: the lumped node loads m_a q must still sum to q·L.
  BeamModel m;
  m.reference = ReferenceShape::from_poses(
      {Se3(), Se3(Matrix3::Identity(), Vector3(0.3, 0, 0)), Se3(Matrix3::Identity(), Vector3(1.0, 0, 0)),
       Se3(Matrix3::Identity(), Vector3(2.5, 0, 0))});
  const Vector3 q(0.5, -2, 3), mu(1, 0, -4);
  m.loads.push_back(Load{Load::Kind::kDistributedForce, 0, q, TimeProfile::ramp(0, 2)});
  m.loads.push_back(Load{Load::Kind::kDistributedMoment, 0, mu, TimeProfile::constant()});
  const Discretisation d(m, RetractionKind::kCayley);
  Vector6 sum = Vector6::Zero();
  for (int a = 0; a < d.nodes(); ++a) sum += d.spatial_load(a, 1.0);
  EXPECT_NEAR((sum.tail<3>() - 0.5 * 2.5 * q).norm(), 0, kTol);
  EXPECT_NEAR((sum.head<3>() - 2.5 * mu).norm(), 0, kTol);
}

TEST(Damping, RejectsNegativeCoefficientsByName) {
  BeamModel m;
  m.reference = ReferenceShape::straight(Vector3::Zero(), Vector3::UnitX(), 1, 4);
  m.damping.kelvin_voigt[3] = -1e-6;
  expect_message([&] { m.validate(); }, "damping.kelvin_voigt[3] (axial)");
  m.damping.kelvin_voigt[3] = 0;
  m.damping.mass_proportional = std::nan("");
  expect_message([&] { m.validate(); }, "damping.mass_proportional");
}

TEST(EndMotion, PoseFollowsProfilesAndNeedsASupport) {
  EndMotion mo;
  mo.displacement = Vector3(0, 0.1, 0);
  mo.displacement_profile = TimeProfile::ramp(0, 1);
  mo.rotation = Vector3(0, 0, kPi / 2);
  mo.rotation_profile = TimeProfile::ramp(0, 2);
  const Se3 g0(so3_exp<double>(Vector3(0.3, 0, 0)), Vector3(1, 2, 3));
  const Se3 g = mo.pose(g0, 1.0);  // displacement ramp done, rotation half-way
  EXPECT_NEAR((g.r - Vector3(1, 2.1, 3)).norm(), 0, kTol);
  EXPECT_NEAR((g.R - so3_exp<double>(Vector3(0, 0, kPi / 4)) * g0.R).norm(), 0, kTol);
  BeamModel m;
  m.reference = ReferenceShape::straight(Vector3::Zero(), Vector3::UnitX(), 1, 4);
  m.end_motion = mo;
  expect_message([&] { m.validate(); }, "prescribed motion of the end needs it pinned or clamped");
  m.end = Support::kPinned;
  expect_message([&] { m.validate(); }, "a pinned end cannot have a prescribed rotation");
  m.end = Support::kClamped;
  m.validate();
  EXPECT_NE(m.motion(4), nullptr);
  EXPECT_EQ(m.motion(0), nullptr);
}

}  // namespace
}  // namespace liebeam
