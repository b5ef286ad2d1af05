// The second-order model (second_order.hpp) against the full discrete model
// it expands: its quadratic potential force is the ε² term of the exact
// discrete force (order 3 of the remainder, measured), its inertial term the
// ε² term of the exact rigid-body rotation equations, the cubic energy is the
// invariant of its equations, and rigid motions give no quadratic force.

#include "liebeam/second_order.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <numbers>
#include <vector>

#include <Eigen/Dense>

#include "liebeam/config.hpp"
#include "liebeam/discretisation.hpp"
#include "testing/beams.hpp"
#include "testing/nonlinear_string.hpp"
#include "testing/random.hpp"

namespace liebeam {
namespace {

using Eigen::VectorXd;
using Jet12 = ceres::Jet<double, 12>;

struct Case {
  const char* name;
  BeamModel model;
  std::vector<Se3> equilibrium;
  double rotation_scale, translation_scale;  // of a "unit" displacement q
};

/// The prestressed piano string (pinned–pinned, eq. 19) and a stress-free
/// curved free beam (its reference poses are an equilibrium).
std::vector<Case> cases() {
  std::vector<Case> out;
  const SimulationConfig c = parse_config(testing::piano_c4_toml(8), "<piano-c4>", {},
                                          ConfigUse::kStatic);
  out.push_back({"piano-string", c.model, c.initial.poses, 2e-2, 1e-3});
  const testing::RandomBeam b = testing::random_curved_beam(7, 4);
  out.push_back({"curved-free-beam", b.model, b.model.reference.poses, 5e-2, 5e-2});
  return out;
}

/// A random displacement on the free dofs with the case's scales.
VectorXd random_q(const SecondOrderModel& m, const Case& c, test::Rng& rng) {
  VectorXd q(m.dofs());
  for (int i = 0; i < m.dofs(); ++i)
    q[i] = rng.uniform(-1, 1) *
           (m.linear().dof_component[i] < 3 ? c.rotation_scale : c.translation_scale);
  return q;
}

/// g(q) of eq. 20 for one node, written out here (not the library's).
template <typename T>
Se3T<T> displaced(const Se3& g0, const Vector6T<T>& q) {
  const Matrix3T<T> R0 = g0.R.cast<T>();
  return Se3T<T>(Matrix3T<T>(R0 * so3_exp<T>(Vector3T<T>(angular(q)))),
                 Vector3T<T>(g0.r.cast<T>() + R0 * linear(q)));
}

/// ∇_q V(g(q)) on the free dofs: the exact gradient of the full discrete
/// potential, element by element with first-order Jets.
VectorXd full_gradient(const Case& c, RetractionKind map, const SecondOrderModel& m,
                       const VectorXd& q) {
  const Discretisation d(c.model, map);
  std::vector<std::array<int, 6>> index(d.nodes(), {-1, -1, -1, -1, -1, -1});
  for (int i = 0; i < m.dofs(); ++i)
    index[m.linear().dof_node[i]][m.linear().dof_component[i]] = i;
  VectorXd out = VectorXd::Zero(m.dofs());
  with_retraction(map, [&](auto tag) {
    using Map = decltype(tag);
    for (int e = 0; e < d.elements(); ++e) {
      Vector6T<Jet12> qa, qb;
      for (int i = 0; i < 6; ++i) {
        const int Ia = index[e][i], Ib = index[e + 1][i];
        qa[i] = Jet12(Ia >= 0 ? q[Ia] : 0.0, i);
        qb[i] = Jet12(Ib >= 0 ? q[Ib] : 0.0, 6 + i);
      }
      const Jet12 E = d.element_energy<Jet12>(
          e, d.element_strain<Map, Jet12>(e, displaced(c.equilibrium[e], qa),
                                          displaced(c.equilibrium[e + 1], qb)));
      for (int i = 0; i < 12; ++i) {
        const int I = index[e + i / 6][i % 6];
        if (I >= 0) out[I] += E.v[i];
      }
    }
  });
  return out;
}

/// log₂ of successive ratios of a remainder at amplitudes ε, ε/2, ε/4, …
std::vector<double> orders(const std::vector<double>& r) {
  std::vector<double> out;
  for (std::size_t k = 0; k + 1 < r.size(); ++k) out.push_back(std::log2(r[k] / r[k + 1]));
  return out;
}

class SecondOrderTest : public ::testing::TestWithParam<RetractionKind> {};

TEST_P(SecondOrderTest, PotentialForceIsTheSecondOrderTermOfTheDiscreteForce) {
  test::Rng rng;
  for (const Case& c : cases()) {
    SCOPED_TRACE(c.name);
    const SecondOrderModel m(c.model, GetParam(), c.equilibrium);
    const VectorXd q = random_q(m, c, rng);
    const VectorXd Kq = m.linear().stiffness * q, N2 = m.potential_force(q, q);
    std::vector<double> second, third;
    for (double eps = 1; eps > 0.06; eps /= 2) {
      const VectorXd F = full_gradient(c, GetParam(), m, eps * q);
      const VectorXd r1 = F - eps * Kq;  // remainder of the linear model: O(ε²)
      second.push_back(r1.norm());
      third.push_back((r1 - eps * eps * N2).norm());  // of the second-order model: O(ε³)
    }
    for (double p : orders(second)) EXPECT_NEAR(p, 2, 0.2);
    for (double p : orders(third)) EXPECT_NEAR(p, 3, 0.2);
    // The quadratic term is what the linear model misses, not a rounding.
    EXPECT_LT(third.back(), 0.05 * second.back());
  }
}

TEST_P(SecondOrderTest, CubicTermsAreFullySymmetric) {
  test::Rng rng;
  for (const Case& c : cases()) {
    SCOPED_TRACE(c.name);
    const SecondOrderModel m(c.model, GetParam(), c.equilibrium);
    const VectorXd u = random_q(m, c, rng), v = random_q(m, c, rng), w = random_q(m, c, rng);
    const VectorXd uv = m.potential_force(u, v);
    EXPECT_LE((uv - m.potential_force(v, u)).norm(), 1e-13 * uv.norm());
    // w·N₂(u, v) is ½ D³V[w, u, v]: the same for every order of u, v, w.
    const double wuv = w.dot(uv), uwv = u.dot(m.potential_force(w, v)),
                 vuw = v.dot(m.potential_force(u, w));
    const double scale = std::abs(wuv) + std::abs(uwv) + std::abs(vuw);
    EXPECT_GT(scale, 0);
    EXPECT_NEAR(uwv, wuv, 1e-10 * scale);
    EXPECT_NEAR(vuw, wuv, 1e-10 * scale);
    // V₃ is the cubic term of V: ⅓ q·N₂(q, q) = ⅙ D³V[q, q, q].
    EXPECT_NEAR(m.cubic_potential(u), u.dot(m.potential_force(u, u)) / 3,
                1e-14 * std::abs(u.dot(m.potential_force(u, u))));
  }
}

TEST_P(SecondOrderTest, RigidMotionsGiveNoQuadraticForce) {
  test::Rng rng;
  {  // Free beam: a uniform translation c is q_a = (0, R⁰_aᵀ c), exact, so
     // every derivative of V along it vanishes: N₂(t, w) = 0 for all w.
    const Case c = cases()[1];
    const SecondOrderModel m(c.model, GetParam(), c.equilibrium);
    const Vector3 shift = rng.unit_vector();
    VectorXd t = VectorXd::Zero(m.dofs());
    for (int i = 0; i < m.dofs(); ++i) {
      const int a = m.linear().dof_node[i], k = m.linear().dof_component[i];
      if (k >= 3) t[i] = (c.equilibrium[a].R.transpose() * shift)[k - 3];
    }
    const VectorXd w = random_q(m, c, rng);
    const double scale = m.potential_force(w, w).norm() / w.norm();
    EXPECT_GT(scale, 0);
    EXPECT_LE(m.potential_force(t, w).norm(), 1e-9 * scale);
    // A rigid rotation about axis k: q(θ) = θ q₁ + θ² q₂ + O(θ³) with
    // q₁ = (R⁰ᵀk, R⁰ᵀ(k × r⁰)), q₂ = (0, ½R⁰ᵀ k × (k × r⁰)). Every q(θ) is an
    // equilibrium, so the θ² term of ∇V vanishes: N₂(q₁, q₁) + K q₂ = 0.
    const Vector3 k = rng.unit_vector();
    VectorXd q1 = VectorXd::Zero(m.dofs()), q2 = VectorXd::Zero(m.dofs());
    for (int i = 0; i < m.dofs(); ++i) {
      const int a = m.linear().dof_node[i], comp = m.linear().dof_component[i];
      const Matrix3 Rt = c.equilibrium[a].R.transpose();
      const Vector3 r0 = c.equilibrium[a].r;
      if (comp < 3) {
        q1[i] = (Rt * k)[comp];
      } else {
        q1[i] = (Rt * k.cross(r0))[comp - 3];
        q2[i] = (Rt * (0.5 * k.cross(k.cross(r0))))[comp - 3];
      }
    }
    const VectorXd N2 = m.potential_force(q1, q1), Kq2 = m.linear().stiffness * q2;
    EXPECT_GT(N2.norm(), 0);
    EXPECT_LE((N2 + Kq2).norm(), 1e-9 * N2.norm());
  }
  {  // Pinned string: the spin about its axis, ψ_a = θE₁ (R⁰ = I, nodes on
     // the axis): exact in θ, so N₂ of it vanishes.
    const Case c = cases()[0];
    const SecondOrderModel m(c.model, GetParam(), c.equilibrium);
    VectorXd spin = VectorXd::Zero(m.dofs());
    for (int i = 0; i < m.dofs(); ++i)
      if (m.linear().dof_component[i] == 0) spin[i] = 1e-2;
    const VectorXd w = random_q(m, c, rng);
    const double scale = m.potential_force(w, w).norm() / (w.norm() * w.norm());
    EXPECT_LE(m.potential_force(spin, spin).norm(), 1e-9 * scale * spin.squaredNorm());
  }
}

/// The right Jacobian of SO(3), Ω = J_r(ψ) ψ̇ for R = exp(ψ^): the textbook
/// closed form (θ = |ψ| not small here).
Matrix3 right_jacobian(const Vector3& psi) {
  const double th = psi.norm();
  const Matrix3 P = hat3<double>(psi);
  return Matrix3::Identity() - (1 - std::cos(th)) / (th * th) * P +
         (th - std::sin(th)) / (th * th * th) * P * P;
}

TEST(SecondOrder, InertialForceIsTheSecondOrderTermOfTheRotationEquations) {
  // Node rotations ψ(t) = ε(a + b t + ½ c t²). The exact generalised inertial
  // force of T = ½ℓ Ωᵀ𝕁Ω, Ω = J_r(ψ)ψ̇, is J_rᵀ(𝕁Ω̇ + Ω × 𝕁Ω) (Euler's
  // equations pulled back to ψ); its expansion in ε is ε ℓ𝕁c + ε² G₂ + O(ε³).
  test::Rng rng;
  const Case c = cases()[1];
  const SecondOrderModel m(c.model, RetractionKind::kExp, c.equilibrium);
  const Vector3 a = rng.unit_vector(), b = 3 * rng.unit_vector(), cc = 40 * rng.unit_vector();
  const int node = 2;
  const double ell = Discretisation(c.model, RetractionKind::kExp).node_length(node);
  const Vector3 J = angular(c.model.properties.inertia);
  auto place = [&](const Vector3& v) {
    VectorXd x = VectorXd::Zero(m.dofs());
    for (int i = 0; i < m.dofs(); ++i)
      if (m.linear().dof_node[i] == node && m.linear().dof_component[i] < 3)
        x[i] = v[m.linear().dof_component[i]];
    return x;
  };
  auto node_rows = [&](const VectorXd& x) {
    Vector3 v;
    for (int i = 0; i < m.dofs(); ++i)
      if (m.linear().dof_node[i] == node && m.linear().dof_component[i] < 3)
        v[m.linear().dof_component[i]] = x[i];
    return v;
  };
  // The closed form of J_r is right: Ω = vee(Rᵀ Ṙ) by a central difference.
  {
    const Vector3 psi = 0.3 * a, dpsi = b;
    const double h = 1e-6;
    const Matrix3 dR = (so3_exp<double>(Vector3(psi + h * dpsi)) -
                        so3_exp<double>(Vector3(psi - h * dpsi))) / (2 * h);
    const Vector3 omega = vee3<double>(Matrix3(so3_exp<double>(psi).transpose() * dR));
    EXPECT_LE((omega - right_jacobian(psi) * dpsi).norm(), 1e-8 * omega.norm());
  }
  std::vector<double> first, second;
  for (double eps = 0.2; eps > 0.01; eps /= 2) {
    auto psi = [&](double t) { return Vector3(eps * (a + b * t + 0.5 * cc * t * t)); };
    auto dpsi = [&](double t) { return Vector3(eps * (b + cc * t)); };
    auto omega = [&](double t) { return Vector3(right_jacobian(psi(t)) * dpsi(t)); };
    const double h = 1e-5;
    const Vector3 W = omega(0), dW = (omega(h) - omega(-h)) / (2 * h);
    const Vector3 exact = ell * right_jacobian(psi(0)).transpose() *
                          (J.cwiseProduct(dW) + W.cross(J.cwiseProduct(W)));
    const Vector3 linear = ell * J.cwiseProduct(Vector3(eps * cc));
    const Vector3 G2 = node_rows(m.inertial_force(place(psi(0)), place(dpsi(0)),
                                                  place(Vector3(eps * cc))));
    first.push_back((exact - linear).norm());
    second.push_back((exact - linear - G2).norm());
  }
  for (double p : orders(first)) EXPECT_NEAR(p, 2, 0.2);
  for (double p : orders(second)) EXPECT_NEAR(p, 3, 0.25);
  EXPECT_LT(second.back(), 0.05 * first.back());
}

TEST(SecondOrder, CubicEnergyIsTheInvariantOfTheEquations) {
  // (1) with f = 0 by classical RK4 from a random state: E₃ is conserved to
  // the integrator's error (order 4 in Δt), while the quadratic energy alone
  // is not (its variation is the cubic terms' share).
  test::Rng rng;
  const Case c = cases()[1];
  const SecondOrderModel m(c.model, RetractionKind::kCayley, c.equilibrium);
  const VectorXd q0 = 3 * random_q(m, c, rng);
  VectorXd v0(m.dofs());
  for (int i = 0; i < m.dofs(); ++i) v0[i] = 5 * rng.uniform(-1, 1) * q0.cwiseAbs().maxCoeff();
  const VectorXd zero = VectorXd::Zero(m.dofs());
  auto run = [&](double dt, int steps, double* quadratic_variation) {
    VectorXd q = q0, v = v0;
    const double E0 = m.energy(q, v);
    auto quadratic = [&](const VectorXd& x, const VectorXd& y) {
      return 0.5 * y.dot(m.linear().mass.cwiseProduct(y)) + 0.5 * x.dot(m.linear().stiffness * x);
    };
    const double Q0 = quadratic(q, v);
    double drift = 0, qvar = 0;
    for (int s = 0; s < steps; ++s) {
      const VectorXd k1q = v, k1v = m.acceleration(q, v, zero);
      const VectorXd k2q = v + 0.5 * dt * k1v, k2v = m.acceleration(q + 0.5 * dt * k1q, k2q, zero);
      const VectorXd k3q = v + 0.5 * dt * k2v, k3v = m.acceleration(q + 0.5 * dt * k2q, k3q, zero);
      const VectorXd k4q = v + dt * k3v, k4v = m.acceleration(q + dt * k3q, k4q, zero);
      q += dt / 6 * (k1q + 2 * k2q + 2 * k3q + k4q);
      v += dt / 6 * (k1v + 2 * k2v + 2 * k3v + k4v);
      drift = std::max(drift, std::abs(m.energy(q, v) - E0) / E0);
      qvar = std::max(qvar, std::abs(quadratic(q, v) - Q0) / Q0);
    }
    if (quadratic_variation) *quadratic_variation = qvar;
    return drift;
  };
  // The fastest mode sets the step: ω_max from the generalised eigenproblem.
  const VectorXd s = m.linear().mass.cwiseSqrt().cwiseInverse();
  const Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> eig(s.asDiagonal() * m.linear().stiffness *
                                                           s.asDiagonal());
  const double omega_max = std::sqrt(eig.eigenvalues().maxCoeff());
  const double dt = 0.05 / omega_max;
  const int steps = 1000;
  double qvar = 0;
  const double coarse = run(dt, steps, &qvar), fine = run(dt / 2, 2 * steps, nullptr);
  EXPECT_LT(coarse, 1e-3 * qvar);
  EXPECT_GT(std::log2(coarse / fine), 3.5);  // RK4's order: E₃ is the invariant
}

/// The flux ∂V₃/∂u′ of the continuum string's cubic energy density about
/// eq. 19 (R = exp(ψ^), r = (1+α)X E₁ + u; docs/design.md §4.3):
///   [ψ^, ℍ_d] u′ + ½(1+α) ℍ_d (ψ×(ψ×E₁)) − (1+α) ψ×ℍ_d(ψ×E₁) + ½T ψ×(ψ×E₁),
/// which is eq. 22's translation terms ([Δψ̂; ℍ_d]Δr′ + ℍ_ψψ Δψ∧(E₁∧Δψ)).
Vector3 continuum_flux(const Vector3& psi, const Vector3& du, const Vector3& Hd, double alpha,
                       double T) {
  const Vector3 E1 = Vector3::UnitX();
  const Vector3 pp = psi.cross(psi.cross(E1));
  return psi.cross(Hd.cwiseProduct(du)) - Hd.cwiseProduct(psi.cross(du)) +
         0.5 * (1 + alpha) * Hd.cwiseProduct(pp) -
         (1 + alpha) * psi.cross(Hd.cwiseProduct(psi.cross(E1))) + 0.5 * T * pp;
}

/// The cubic energy density's shear–stretch part about eq. 19 (no ψ′):
///   S = ε₁ᵀℍ_d ε₂ + ½T E₁·(ψ×(ψ×u′)),  ε₁ = u′ − (1+α)ψ×E₁,
///   ε₂ = −ψ×u′ + ½(1+α)ψ×(ψ×E₁)
/// (ε = exp(−ψ^)((1+α)E₁ + u′) − E₁ = αE₁ + ε₁ + ε₂ + ε₃ + …; the tension's
/// αEA E₁·ε₃ gives the last term).
double shear_stretch_cubic(const Vector3& psi, const Vector3& du, const Vector3& Hd, double alpha,
                           double T) {
  const Vector3 E1 = Vector3::UnitX();
  const Vector3 e1 = du - (1 + alpha) * psi.cross(E1);
  const Vector3 e2 = -psi.cross(du) + 0.5 * (1 + alpha) * psi.cross(psi.cross(E1));
  return e1.dot(Hd.cwiseProduct(e2)) + 0.5 * T * E1.dot(psi.cross(psi.cross(du)));
}

/// δV₃/δψ of the continuum string: ∂S/∂ψ (central differences of the cubic
/// S) plus the bending part −ψ′×ℍ_rψ′ + ½ℍ_r(ψ×ψ″) − ½ψ×ℍ_rψ″, the
/// variational derivative of −½ψ′ᵀℍ_r(ψ×ψ′) (Π = ψ′ − ½ψ×ψ′ + …).
Vector3 continuum_rotation_gradient(const Vector3& psi, const Vector3& dpsi, const Vector3& ddpsi,
                                    const Vector3& du, const Vector3& Hd, const Vector3& Hr,
                                    double alpha, double T) {
  Vector3 g = -dpsi.cross(Hr.cwiseProduct(dpsi)) + 0.5 * Hr.cwiseProduct(psi.cross(ddpsi)) -
              0.5 * psi.cross(Hr.cwiseProduct(ddpsi));
  const double h = 1e-4 * psi.norm();
  for (int i = 0; i < 3; ++i) {
    const Vector3 step = h * Vector3::Unit(i);
    g[i] += (shear_stretch_cubic(psi + step, du, Hd, alpha, T) -
             shear_stretch_cubic(psi - step, du, Hd, alpha, T)) / (2 * h);
  }
  return g;
}

TEST_P(SecondOrderTest, QuadraticTermsConvergeToTheContinuumModel) {
  // Smooth fields on the pinned piano string; at the interior nodes the
  // discrete N₂'s translation rows per node length tend to the continuum
  // −δV₃/δu = d/dX ∂V₃/∂u′ (with the sign of a gradient) at second order in Δs (the discrete strain is a
  // midpoint rule).
  std::vector<double> errors, rotation_errors;
  for (int N : {16, 32, 64}) {
    const SimulationConfig c = parse_config(testing::piano_c4_toml(N), "<piano-c4>", {},
                                            ConfigUse::kStatic);
    const SecondOrderModel m(c.model, GetParam(), c.initial.poses);
    const double L0 = c.string->reference_length, alpha = c.string->stretch,
                 T = c.string->tension;
    const Vector3 Hd = linear(c.model.properties.stiffness);
    const double k = std::numbers::pi / L0;
    // Amplitudes of a loud note: 1 mm, slopes and rotations of 1e-2.
    auto u = [&](double X) {
      return Vector3(2e-4 * std::sin(3 * k * X), 1e-3 * std::sin(k * X),
                     5e-4 * std::sin(2 * k * X));
    };
    auto du = [&](double X) {
      return Vector3(6e-4 * k * std::cos(3 * k * X), 1e-3 * k * std::cos(k * X),
                     1e-3 * k * std::cos(2 * k * X));
    };
    auto psi = [&](double X) {
      return Vector3(4e-3 * std::sin(k * X), -7e-3 * std::cos(2 * k * X),
                     1e-2 * std::cos(k * X));
    };
    auto dpsi = [&](double X) {
      return Vector3(4e-3 * k * std::cos(k * X), 1.4e-2 * k * std::sin(2 * k * X),
                     -1e-2 * k * std::sin(k * X));
    };
    auto ddpsi = [&](double X) {
      return Vector3(-4e-3 * k * k * std::sin(k * X), 2.8e-2 * k * k * std::cos(2 * k * X),
                     -1e-2 * k * k * std::cos(k * X));
    };
    const Vector3 Hr = angular(c.model.properties.stiffness);
    VectorXd q = VectorXd::Zero(m.dofs());
    for (int i = 0; i < m.dofs(); ++i) {
      const double X = L0 * m.linear().dof_node[i] / N;
      const int comp = m.linear().dof_component[i];
      q[i] = comp < 3 ? psi(X)[comp] : u(X)[comp - 3];
    }
    const VectorXd n2 = m.potential_force(q, q);
    const Discretisation d(c.model, GetParam());
    double err = 0, peak = 0, rot_err = 0, rot_peak = 0;
    for (int i = 0; i < m.dofs(); ++i) {
      const int a = m.linear().dof_node[i], comp = m.linear().dof_component[i];
      if (a == 0 || a == N) continue;
      const double X = L0 * a / N, h = 1e-6 * L0;
      if (comp < 3) {  // rotation rows: δV₃/δψ
        const Vector3 g = continuum_rotation_gradient(psi(X), dpsi(X), ddpsi(X), du(X), Hd, Hr,
                                                      alpha, T);
        rot_err = std::max(rot_err, std::abs(n2[i] / d.node_length(a) - g[comp]));
        rot_peak = std::max(rot_peak, std::abs(g[comp]));
        continue;
      }
      // The force per length −δV₃/δu = +d/dX ∂V₃/∂u′.
      const Vector3 force = (continuum_flux(psi(X + h), du(X + h), Hd, alpha, T) -
                              continuum_flux(psi(X - h), du(X - h), Hd, alpha, T)) / (2 * h);
      // N₂ = ∇V₃ = −(the force).
      err = std::max(err, std::abs(-n2[i] / d.node_length(a) - force[comp - 3]));
      peak = std::max(peak, std::abs(force[comp - 3]));
    }
    errors.push_back(err / peak);
    rotation_errors.push_back(rot_err / rot_peak);
  }
  for (double p : orders(errors)) EXPECT_NEAR(p, 2, 0.3);
  EXPECT_LT(errors.back(), 1e-2);
  // Seen at N = 16, 32, 64: translation rows 6.8, 1.7, 0.42 % (Cayley) and
  // 4.9, 1.2, 0.31 % (exp); rotation rows 30, 7.9, 2.0 % and 7.3, 1.9, 0.49 %.
  for (double p : orders(rotation_errors)) EXPECT_NEAR(p, 2, 0.3);
  EXPECT_LT(rotation_errors.back(), 3e-2);
}

INSTANTIATE_TEST_SUITE_P(Maps, SecondOrderTest,
                         ::testing::Values(RetractionKind::kCayley, RetractionKind::kExp),
                         [](const auto& info) {
                           return std::string(info.param == RetractionKind::kCayley ? "cayley"
                                                                                    : "exp");
                         });

}  // namespace
}  // namespace liebeam
