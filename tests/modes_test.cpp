/// @file modes_test.cpp
/// The [string] config (paper eq. 19 equilibrium, reproduced by the static
/// solver with the tension T), the linearisation (K = exact Hessian of the
/// discrete potential: second finite differences; rigid spin in its null
/// space; the string's plane decoupling; eq. 21's operator with ℍ_c, ℍ_ψ on
/// polynomial fields) and the modes against the closed forms
/// [docs/validation.md, "Reference problems: Strings"]: published values,
/// 1e-3 at N = 400, O(Δs²) on a mesh sequence, for both retractions.

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <numbers>
#include <random>
#include <string>

#include "liebeam/config.hpp"
#include "liebeam/discretisation.hpp"
#include "liebeam/modes.hpp"
#include "liebeam/statics.hpp"
#include "testing/beams.hpp"

namespace liebeam {
namespace {

/// The reference steel string [docs/validation.md, "Reference problems: Strings"]:
/// L = 0.62 m, T = 670 N, μ = 6.3387e-3 kg/m.
/// The published values are reproduced (to their 7 digits) reading ρ = 7850
/// and A = μ/ρ as the stretched state's, with the section unchanged by the
/// stretch: the unstretched reference then has density ρ(1+α) (ρA/(1+α) = μ,
/// the stretched linear density). With ρ0 = 7850 unstretched instead they
/// are √(1+α) = 1.00207 higher.
std::string steel_string(int elements, const char* map = "cayley") {
  const double mu = 6.3387e-3, rho = 7850, T = 670, E = 2e11;
  const double A = mu / rho, alpha = T / (E * A);
  const double diameter = 2 * std::sqrt(A / std::numbers::pi);
  const double density = rho * (1 + alpha);
  char buf[600];
  std::snprintf(buf, sizeof buf, R"([string]
length = 0.62
elements = %d
diameter = %.17g
density = %.17g
young = 2.0e11
poisson = 0.3
shear_coefficient = 0.8864
tension = 670.0

[integrator]
map = "%s"
)",
                elements, diameter, density, map);
  return buf;
}

SimulationConfig string_config(int elements, const char* map = "cayley") {
  return parse_config(steel_string(elements, map), "<string>", {}, ConfigUse::kStatic);
}

StringClosedForms closed_forms(const SimulationConfig& c) {
  return {c.model.properties, c.string->stretch, c.string->reference_length};
}

// ------------------------------------------------------------------ config

TEST(StringConfig, BuildsThePinnedUnstretchedReferenceAndTheEq19Poses) {
  const SimulationConfig c = string_config(10);
  ASSERT_TRUE(c.string);
  const double EA = c.model.properties.stiffness[3];
  EXPECT_DOUBLE_EQ(c.string->stretch, 670.0 / EA);
  EXPECT_NEAR(c.model.properties.inertia[3] / (1 + c.string->stretch), 6.3387e-3, 1e-15);
  EXPECT_NEAR(c.model.reference.length(), 0.62 / (1 + c.string->stretch), 1e-15);
  EXPECT_EQ(c.model.start, Support::kPinned);
  EXPECT_EQ(c.model.end, Support::kPinned);
  ASSERT_EQ(c.initial.poses.size(), 11u);
  EXPECT_NEAR(c.initial.poses.back().r.x(), 0.62, 1e-15);
}

TEST(StringConfig, StaticSolverReproducesEq19AndTheTension) {
  for (const char* map : {"exp", "cayley"}) {
    SCOPED_TRACE(map);
    SimulationConfig c = string_config(16);
    parse_retraction(map, &c.statics.map);
    const StaticResult r = solve_static(c.model, c.statics, c.initial.poses);
    ASSERT_TRUE(r.converged) << r.message;
    const double alpha = c.string->stretch;
    for (int a = 0; a < c.model.nodes(); ++a) {
      const Vector3 expected = (1 + alpha) * c.model.reference.poses[a].r;
      EXPECT_LT((r.poses[a].r - expected).norm(), 1e-15) << a;
      EXPECT_LT((r.poses[a].R - Matrix3::Identity()).norm(), 1e-15) << a;
    }
    for (const Vector6& l : r.stresses) {
      EXPECT_NEAR(l[3], 670.0, 1e-12 * 670);
      EXPECT_LT(l.head<3>().norm() + l.tail<2>().norm(), 1e-9);
    }
    EXPECT_NEAR(std::abs(r.reaction_end[3]), 670.0, 1e-9);  // the pin holds T along E₁
  }
}

TEST(StringConfig, StretchEqualsTensionOverEAAndBadInputNamesTheKey) {
  const SimulationConfig c = string_config(4);
  EXPECT_GT(c.string->stretch, 0);
  std::string text = steel_string(4);
  text.replace(text.find("tension = 670.0"), 15, "stretch = 1.0e-3");
  const SimulationConfig s = parse_config(text, "<s>", {}, ConfigUse::kStatic);
  EXPECT_NEAR(s.string->tension, 1e-3 * s.model.properties.stiffness[3], 1e-9);

  auto error_of = [](const std::string& t, std::vector<std::string> sets = {}) {
    try {
      parse_config(t, "<s>", sets, ConfigUse::kStatic);
    } catch (const ConfigError& e) {
      return std::string(e.what());
    }
    return std::string("no error");
  };
  EXPECT_NE(error_of(steel_string(4), {"string.stretch=0.001"}).find(
                "string.tension and string.stretch are mutually exclusive"),
            std::string::npos);
  EXPECT_NE(error_of(steel_string(4) + "\n[beam]\nlength = 1.0\n")
                .find("[beam] cannot be combined with [string]"),
            std::string::npos);
  EXPECT_NE(error_of(steel_string(4) + "\n[boundary]\nstart = \"free\"\n")
                .find("[boundary] cannot be combined with [string]"),
            std::string::npos);
  EXPECT_NE(error_of(steel_string(4) + "\n[initial]\nstretch = 0.1\n")
                .find("initial.stretch' cannot be combined with [string]"),
            std::string::npos);
  EXPECT_NE(error_of(steel_string(4), {"string.tension=-1"}).find("string.tension = -1 violates"),
            std::string::npos);
  EXPECT_NE(error_of(steel_string(4), {"string.section={type=\"circle\", radius=1e-3}"})
                .find("string.diameter' cannot be combined with [string.section]"),
            std::string::npos);
  EXPECT_NE(error_of(steel_string(4), {"string.lenght=1"}).find("unknown key 'string.lenght'"),
            std::string::npos);
}

// ------------------------------------------------------------------ K

/// V(g τ(ε)) for the full perturbation vector ε (6 per node).
double potential(const Discretisation& d, const std::vector<Se3>& g, const Eigen::VectorXd& eps) {
  std::vector<Se3> p(g.size());
  with_retraction(d.map(), [&](auto m) {
    using Map = decltype(m);
    for (std::size_t a = 0; a < g.size(); ++a)
      p[a] = g[a] * Map::tau(Vector6(eps.segment<6>(6 * static_cast<Eigen::Index>(a))));
  });
  return d.stored_energy(p);
}

TEST(Linearisation, IsTheHessianOfTheDiscretePotentialAnywhere) {
  // A free random curved beam away from equilibrium (all 6 dofs per node):
  // K equals the second central differences of V(g τ(ε)) (h = 1e-4: error
  // O(h²) + O(ε_mach V / h²) ~ 1e-8 of the largest entry).
  for (RetractionKind map : {RetractionKind::kCayley, RetractionKind::kExp}) {
    SCOPED_TRACE(to_string(map));
    const testing::RandomBeam b = testing::random_curved_beam(7, 3);
    std::vector<Se3> g = b.model.reference.poses;
    std::mt19937 rng(11);
    std::normal_distribution<double> n(0, 0.05);
    for (Se3& x : g) {
      Vector6 e;
      for (int i = 0; i < 6; ++i) e[i] = n(rng);
      x = x * ExpMap::tau(e);
    }
    const Linearisation lin = linearise(b.model, map, g);
    ASSERT_EQ(lin.stiffness.rows(), 24);
    const Discretisation d(b.model, map);
    const double h = 1e-4;
    Eigen::MatrixXd fd(24, 24);
    for (int i = 0; i < 24; ++i)
      for (int j = 0; j < 24; ++j) {
        Eigen::VectorXd e = Eigen::VectorXd::Zero(24);
        auto V = [&](double si, double sj) {
          Eigen::VectorXd x = e;
          x[i] += si * h;
          x[j] += sj * h;
          return potential(d, g, x);
        };
        fd(i, j) = (V(1, 1) - V(1, -1) - V(-1, 1) + V(-1, -1)) / (4 * h * h);
      }
    const double scale = lin.stiffness.cwiseAbs().maxCoeff();
    const double err = (lin.stiffness - fd).cwiseAbs().maxCoeff() / scale;
    std::printf("%s: |K - FD| / max|K| = %.2e (max |K| = %.3g)\n", to_string(map), err, scale);
    EXPECT_LT(err, 1e-6);
    EXPECT_LT((lin.stiffness - lin.stiffness.transpose()).cwiseAbs().maxCoeff(), 1e-12 * scale);
  }
}

TEST(Linearisation, StringHasTheSpinNullSpaceAndDecoupledPlanes) {
  const SimulationConfig c = string_config(20);
  const Linearisation lin = linearise(c.model, c.integrator.map, c.initial.poses);
  const Eigen::Index n = lin.mass.size();
  ASSERT_EQ(n, 6 * 21 - 6);
  const double scale = lin.stiffness.cwiseAbs().maxCoeff();
  // Uniform spin about E₁ (all ω₁ = 1) costs no energy.
  Eigen::VectorXd spin = Eigen::VectorXd::Zero(n);
  for (Eigen::Index i = 0; i < n; ++i) spin[i] = lin.dof_component[i] == 0 ? 1 : 0;
  EXPECT_LT((lin.stiffness * spin).cwiseAbs().maxCoeff(), 1e-12 * scale);
  // The straight string's groups (ω₁), (v₁), (v₂, ω₃), (v₃, ω₂) do not couple.
  auto group = [](int c) { return c == 0 ? 0 : c == 3 ? 1 : (c == 4 || c == 2) ? 2 : 3; };
  double cross = 0;
  for (Eigen::Index i = 0; i < n; ++i)
    for (Eigen::Index j = 0; j < n; ++j)
      if (group(lin.dof_component[i]) != group(lin.dof_component[j]))
        cross = std::max(cross, std::abs(lin.stiffness(i, j)));
  EXPECT_LT(cross, 1e-12 * scale);
  // Eq. 21's operator on polynomial fields at an interior node (plane 2,
  // force densities K·x / m_a): with ℍ_c = K_s Ê₁, ℍ_ψ = (α+1) ℍ_c Ê₁,
  //   ψ = 1:  v-row 0,            ψ-row (1+α) K_s
  //   ψ = X:  v-row K_s,          ψ-row (1+α) K_s X
  //   v = X²: v-row −2 κGA,       ψ-row −2 K_s X
  // (translation: κGA v'' − K_s ψ'; rotation: EI ψ'' + K_s v' − (1+α) K_s ψ).
  const double alpha = c.string->stretch;
  const Vector6& C = c.model.properties.stiffness;
  const double Ks = (1 + alpha) * C[4] - alpha * C[3];
  auto field = [&](int component, auto&& f) {
    Eigen::VectorXd x = Eigen::VectorXd::Zero(n);
    for (Eigen::Index i = 0; i < n; ++i)
      if (lin.dof_component[i] == component) x[i] = f(c.model.reference.poses[lin.dof_node[i]].r.x());
    return Eigen::VectorXd(lin.stiffness * x);
  };
  const Eigen::VectorXd psi1 = field(2, [](double) { return 1.0; });
  const Eigen::VectorXd psiX = field(2, [](double X) { return X; });
  const Eigen::VectorXd vX2 = field(4, [](double X) { return X * X; });
  const int a = 10;  // interior node
  const double X = c.model.reference.poses[a].r.x(), m = c.model.node_length(a);
  int checked = 0;
  for (Eigen::Index i = 0; i < n; ++i) {
    if (lin.dof_node[i] != a) continue;
    if (lin.dof_component[i] == 2) {  // ψ = ω₃ row
      EXPECT_NEAR(psi1[i] / m, (1 + alpha) * Ks, 1e-9 * Ks);
      EXPECT_NEAR(psiX[i] / m, (1 + alpha) * Ks * X, 1e-9 * Ks);
      EXPECT_NEAR(vX2[i] / m, -2 * Ks * X, 1e-9 * Ks);
      ++checked;
    }
    if (lin.dof_component[i] == 4) {  // v₂ row
      EXPECT_NEAR(psi1[i] / m, 0, 1e-9 * Ks);
      EXPECT_NEAR(psiX[i] / m, Ks, 1e-9 * Ks);
      EXPECT_NEAR(vX2[i] / m, -2 * C[4], 1e-9 * C[4]);
      ++checked;
    }
  }
  EXPECT_EQ(checked, 2);
}

// ------------------------------------------------------------------ modes

TEST(StringClosedForm, ReproducesThePublishedSteelStringValues) {
  const StringClosedForms cf = closed_forms(string_config(4));
  const int n[] = {1, 2, 5, 10, 20};
  const double published[] = {262.2416, 524.7959, 1317.4469, 2673.4860, 5644.4578};
  for (int i = 0; i < 5; ++i) {
    // Agreement to ~1e-6 relative (measured 5.6e-7 .. 8.4e-7; the published
    // digits are 1e-7: an input rounding we could not pin down).
    EXPECT_NEAR(cf.frequency_hz(ModeKind::kTransverse, n[i]) / published[i], 1, 1.5e-6) << n[i];
    // Shear-rigid limit: within the shear correction (≪ 1 % here).
    EXPECT_NEAR(cf.stiff_string_hz(n[i]) / published[i], 1, 1e-3) << n[i];
  }
}

struct Errors {
  double transverse = 0, axial = 0, torsional = 0, shear = 0;
};

/// Largest relative errors against the closed forms over the first `count`
/// modes of each kind, checking the kinds and planes along the way.
Errors mode_errors(int elements, const char* map, int count, bool print = false) {
  const SimulationConfig c = string_config(elements, map);
  const StringClosedForms cf = closed_forms(c);
  const ModesResult r = compute_modes(c.model, c.integrator.map, c.initial.poses, 0);
  EXPECT_EQ(r.rigid_modes, 1);  // the spin
  EXPECT_EQ(r.unstable_modes, 0);
  Errors e;
  // Each n = 1..count exactly once per kind and plane (the shear branch
  // descends in n: its low-n modes are its highest frequencies).
  int seen[4][4] = {};  // [kind][plane]
  for (const Mode& m : r.modes) {
    if (m.n < 1 || m.n > count) continue;
    const int k = static_cast<int>(m.kind);
    ++seen[k][m.plane];
    const double exact = cf.frequency_hz(m.kind, m.n, m.plane == 0 ? 2 : m.plane);
    double* worst = m.kind == ModeKind::kTransverse ? &e.transverse
                    : m.kind == ModeKind::kAxial    ? &e.axial
                    : m.kind == ModeKind::kTorsional ? &e.torsional
                                                     : &e.shear;
    *worst = std::max(*worst, std::abs(m.frequency_hz / exact - 1));
  }
  for (int p : {2, 3}) {
    EXPECT_EQ(seen[static_cast<int>(ModeKind::kTransverse)][p], count) << "transverse, plane " << p;
    EXPECT_EQ(seen[static_cast<int>(ModeKind::kShear)][p], count) << "shear, plane " << p;
  }
  EXPECT_EQ(seen[static_cast<int>(ModeKind::kAxial)][0], count);
  EXPECT_EQ(seen[static_cast<int>(ModeKind::kTorsional)][0], count);
  if (print)
    std::printf("%s N=%d (%d dofs, %.2f s): rel. errors transverse %.3e axial %.3e torsional %.3e "
                "shear %.3e\n",
                map, elements, r.dofs, r.seconds, e.transverse, e.axial, e.torsional, e.shear);
  return e;
}

TEST(StringModes, FirstTenTransverseBelow1e3AtN400) {
  const Errors e = mode_errors(400, "cayley", 10, true);
  EXPECT_LT(e.transverse, 1e-3);
  EXPECT_LT(e.axial, 1e-3);
  EXPECT_LT(e.torsional, 1e-3);
  EXPECT_LT(e.shear, 1e-3);
}

TEST(StringModes, ErrorIsSecondOrderInTheElementLength) {
  for (const char* map : {"cayley", "exp"}) {
    SCOPED_TRACE(map);
    const int meshes[] = {25, 50, 100};
    Errors e[3];
    for (int i = 0; i < 3; ++i) e[i] = mode_errors(meshes[i], map, 5, true);
    for (int i = 1; i < 3; ++i) {
      const double order_t = std::log2(e[i - 1].transverse / e[i].transverse);
      const double order_a = std::log2(e[i - 1].axial / e[i].axial);
      const double order_s = std::log2(e[i - 1].shear / e[i].shear);
      std::printf("%s N=%d: order transverse %.3f axial %.3f shear %.3f\n", map, meshes[i],
                  order_t, order_a, order_s);
      // exp: two O(Δs²) terms of opposite sign partly cancel (measured 3.4, 2.8).
      EXPECT_GT(order_t, 1.9);
      EXPECT_LT(order_t, std::string(map) == "exp" ? 3.6 : 2.1);
      EXPECT_NEAR(order_a, 2, 0.1);
      EXPECT_NEAR(order_s, 2, 0.2);
    }
  }
}

TEST(Modes, AreEigenpairsOfKAndMForACurvedCantilever) {
  // A random curved beam, clamped at the start, at rest in its stress-free
  // shape (an equilibrium): all dofs couple (one block); every mode satisfies
  // K φ = ω² M φ with φᵀ M φ = 1, ascending, and no rigid mode is left.
  testing::RandomBeam b = testing::random_curved_beam(3, 12);
  b.model.start = Support::kClamped;
  const ModesResult r = compute_modes(b.model, RetractionKind::kCayley, b.model.reference.poses, 0);
  const Linearisation lin = linearise(b.model, RetractionKind::kCayley, b.model.reference.poses);
  EXPECT_EQ(r.rigid_modes, 0);
  ASSERT_EQ(static_cast<int>(r.modes.size()), 6 * 12);
  double worst = 0, prev = 0;
  for (const Mode& m : r.modes) {
    Eigen::VectorXd phi(lin.mass.size());
    for (Eigen::Index i = 0; i < phi.size(); ++i)
      phi[i] = m.shape[lin.dof_node[i]][lin.dof_component[i]];
    EXPECT_NEAR(phi.dot(lin.mass.cwiseProduct(phi)), 1, 1e-12);
    const Eigen::VectorXd res = lin.stiffness * phi - m.omega * m.omega * lin.mass.cwiseProduct(phi);
    worst = std::max(worst, res.norm() / (m.omega * m.omega * lin.mass.cwiseProduct(phi).norm()));
    EXPECT_GE(m.omega, prev);
    prev = m.omega;
    EXPECT_NEAR(m.share_torsion + m.share_axial + m.share_plane2 + m.share_plane3, 1, 1e-12);
  }
  std::printf("curved cantilever: max |Kφ − ω²Mφ| / |ω²Mφ| = %.2e\n", worst);
  EXPECT_LT(worst, 1e-9);
  // Free–free: six rigid motions.
  b.model.start = Support::kFree;
  EXPECT_EQ(compute_modes(b.model, RetractionKind::kCayley, b.model.reference.poses, 0).rigid_modes, 6);
}

TEST(StringModes, RejectsLoadsAndUnstableEquilibria) {
  SimulationConfig c = string_config(8);
  c.model.loads.push_back(Load{});
  c.model.loads.back().kind = Load::Kind::kGravity;
  c.model.loads.back().vector = Vector3(0, 0, -9.81);
  EXPECT_THROW(linearise(c.model, c.integrator.map, c.initial.poses), std::invalid_argument);
  // A compressed string (pins closer than L0) buckles: negative eigenvalues.
  SimulationConfig k = string_config(8);
  for (Se3& g : k.initial.poses) g.r *= 0.9;
  const ModesResult r = compute_modes(k.model, k.integrator.map, k.initial.poses, 0);
  EXPECT_GT(r.unstable_modes, 0);
  EXPECT_TRUE(r.modes.empty());
}

}  // namespace
}  // namespace liebeam
