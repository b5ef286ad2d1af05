// The generic discrete Hamilton's principle (discrete_lagrangian.hpp) against
// the explicit scheme's hand-derived residual and step, and on user-written
// discrete Lagrangians (a midpoint beam, a rigid body) for the discrete
// Noether theorem. One typed suite per retraction (Cayley, exp).

#include "liebeam/discrete_lagrangian.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <memory>
#include <span>
#include <string>
#include <vector>

#include "integrators/explicit_scheme.hpp"
#include "liebeam/integrator.hpp"
#include "testing/random.hpp"

namespace liebeam {
namespace {

using test::kEps;
using test::Rng;

/// Agreement of two ways of computing the same quantity (brief: 1e-10).
constexpr double kAgree = 1e-10;
/// Two converged solves of the same equations, compared.
constexpr double kSolved = 1e-12;

template <typename Map>
class DiscreteLagrangianTest : public ::testing::Test {};
struct MapNames {
  template <typename M>
  static std::string GetName(int) {
    return M::kName;
  }
};
using Maps = ::testing::Types<CayleyMap, ExpMap>;
TYPED_TEST_SUITE(DiscreteLagrangianTest, Maps, MapNames);

template <typename Map>
RetractionKind kind_of() {
  return std::is_same_v<Map, CayleyMap> ? RetractionKind::kCayley : RetractionKind::kExp;
}

/// A random curved free beam: reference poses G_a = G_{a−1} τ(ℓ η0), random
/// stiffness and inertia, optionally loads (point force at the end node, a
/// point moment inside, gravity).
template <typename Map>
BeamModel random_model(Rng& rng, int elements, bool loads) {
  BeamModel model;
  Se3 G = rng.pose(2.0);
  for (int a = 0; a <= elements; ++a) {
    model.reference.poses.push_back(G);
    if (a == elements) break;
    const double ell = rng.uniform(0.5, 1.5);
    Vector6 eta0;
    eta0 << rng.vector3(0.4), 1.0 + rng.uniform(-0.05, 0.05), rng.vector3(0.05).head<2>();
    model.reference.element_lengths.push_back(ell);
    G = G * Map::tau(Vector6(ell * eta0));
  }
  model.properties.stiffness << rng.uniform(50, 150), rng.uniform(50, 150), rng.uniform(50, 150),
      rng.uniform(500, 1500), rng.uniform(500, 1500), rng.uniform(500, 1500);
  const double rhoA = rng.uniform(0.5, 2);
  model.properties.inertia << rng.uniform(0.1, 0.3), rng.uniform(0.05, 0.15),
      rng.uniform(0.05, 0.15), rhoA, rhoA, rhoA;
  if (loads) {
    Load force;
    force.kind = Load::Kind::kForce;
    force.node = -1;  // the end node
    force.vector = rng.vector3(5.0);
    Load moment;
    moment.kind = Load::Kind::kMoment;
    moment.node = elements / 2;
    moment.vector = rng.vector3(2.0);
    moment.profile = TimeProfile::ramp(0.0, 1.0);
    Load gravity;
    gravity.kind = Load::Kind::kGravity;
    gravity.vector = Vector3(0, 0, -9.81);
    model.loads = {force, moment, gravity};
  }
  return model;
}

/// A strained configuration near the reference (strains off by ~0.2, a
/// random rigid motion on top).
template <typename Map>
std::vector<Se3> strained_configuration(Rng& rng, const BeamModel& model,
                                        const Discretisation& disc) {
  const Se3 H = rng.pose(1.0);
  std::vector<Se3> g{H * model.reference.poses[0]};
  for (int e = 0; e < disc.elements(); ++e) {
    const Vector6 eta = disc.reference_strain(e) + rng.twist(0.2, 0.05);
    g.push_back(g.back() * Map::tau(Vector6(disc.element_length(e) * eta)));
  }
  return g;
}

/// Step j of a random state: poses g^{j−1}, g^j and trial unknowns ξ of step
/// j+1, with Δt ξ of moderate size (rotations up to ~0.35 rad).
struct RandomStep {
  std::vector<Se3> g_prev, g;
  std::vector<Vector6> xi;
};

template <typename Map>
RandomStep random_step(Rng& rng, const BeamModel& model, const Discretisation& disc, double dt) {
  RandomStep s;
  s.g = strained_configuration<Map>(rng, model, disc);
  for (const Se3& ga : s.g) {
    s.g_prev.push_back(ga * Map::tau(Vector6(-rng.twist(0.35, 0.3))));
    s.xi.push_back(rng.twist(0.35, 0.3) / dt);
  }
  return s;
}

/// Σ_a ‖Ad*_{g_a⁻¹} p_a‖: the scale of the momentum map's round-off (its
/// terms, lever arms included, before they cancel in the sum).
double momentum_scale(const std::vector<Se3>& g, const std::vector<Vector6>& p) {
  double s = 0;
  for (std::size_t a = 0; a < g.size(); ++a) s += coadjoint_inverse<double>(g[a], p[a]).norm();
  return s;
}

double body_log_norm(const Se3& a, const Se3& b) { return test::body_log(a, b).norm(); }

double rel_diff(const Eigen::MatrixXd& a, const Eigen::MatrixXd& b, double scale) {
  if (!a.allFinite() || !b.allFinite()) return std::numeric_limits<double>::infinity();
  return (a - b).cwiseAbs().maxCoeff() / scale;
}

/// Only the global form of another Lagrangian, with the std::vector signature:
/// exercises the global path (and its vector overload) on the same L_d.
template <typename L>
struct GlobalOnly {
  L ld;
  template <typename T>
  T operator()(const std::vector<Se3T<T>>& g0, const std::vector<Se3T<T>>& g1) const {
    return ld(std::span<const Se3T<T>>(g0), std::span<const Se3T<T>>(g1));
  }
};

/// A user's L_d: the beam with its strain energy at the midpoint
/// configuration g^{j+½} = g^j τ(½ τ⁻¹((g^j)⁻¹ g^{j+1})), global form. It is
/// symmetric, implicit (couples neighbouring unknowns) and left-invariant, so
/// its discrete momentum map is conserved.
template <typename Map>
struct MidpointBeam {
  double dt;
  std::vector<double> m, ell;
  std::vector<Vector6> eta0;
  Vector6 C, J;

  explicit MidpointBeam(const Discretisation& d, double step)
      : dt(step), C(d.stiffness()), J(d.inertia()) {
    for (int a = 0; a < d.nodes(); ++a) m.push_back(d.node_length(a));
    for (int e = 0; e < d.elements(); ++e) {
      ell.push_back(d.element_length(e));
      eta0.push_back(d.reference_strain(e));
    }
  }

  template <typename T>
  static Se3T<T> midpoint(const Se3T<T>& g0, const Se3T<T>& g1) {
    return g0 * Map::tau(Vector6T<T>(T(0.5) * Map::tau_inv(Se3T<T>(g0.inverse() * g1))));
  }

  template <typename T>
  T operator()(std::span<const Se3T<T>> g0, std::span<const Se3T<T>> g1) const {
    T kinetic = T(0), potential = T(0);
    for (std::size_t a = 0; a < g0.size(); ++a) {
      const Vector6T<T> xi = discrete_velocity<Map, T>(g0[a], g1[a], dt);
      kinetic = kinetic + T(0.5 * m[a]) * xi.dot(J.cast<T>().cwiseProduct(xi));
    }
    for (std::size_t e = 0; e + 1 < g0.size(); ++e) {
      const Vector6T<T> d =
          discrete_strain<Map, T>(midpoint(g0[e], g1[e]), midpoint(g0[e + 1], g1[e + 1]), ell[e]) -
          eta0[e].cast<T>();
      potential = potential + T(0.5 * ell[e]) * d.dot(C.cast<T>().cwiseProduct(d));
    }
    return T(dt) * (kinetic - potential);
  }
};

/// The same L_d in local (chain) form: node terms Δt m_a K(ξ_a), element
/// terms −Δt ℓ_e Φ(η_e(g^{j+½})). It couples the unknowns of neighbouring
/// nodes, so it exercises the block-tridiagonal path of the solver.
template <typename Map>
struct MidpointChain : MidpointBeam<Map> {
  using MidpointBeam<Map>::MidpointBeam;
  int nodes() const { return static_cast<int>(this->m.size()); }
  template <typename T>
  T node_term(int a, const Se3T<T>& g0, const Se3T<T>& g1) const {
    const Vector6T<T> xi = discrete_velocity<Map, T>(g0, g1, this->dt);
    return T(0.5 * this->dt * this->m[a]) * xi.dot(this->J.template cast<T>().cwiseProduct(xi));
  }
  template <typename T>
  T element_term(int e, const Se3T<T>& g0a, const Se3T<T>& g0b, const Se3T<T>& g1a,
                 const Se3T<T>& g1b) const {
    const Vector6T<T> d =
        discrete_strain<Map, T>(this->midpoint(g0a, g1a), this->midpoint(g0b, g1b), this->ell[e]) -
        this->eta0[e].template cast<T>();
    return T(-0.5 * this->dt * this->ell[e]) * d.dot(this->C.template cast<T>().cwiseProduct(d));
  }
};

/// A user's L_d: one free rigid body with a full (non-diagonal) 6×6 inertia,
/// L_d = Δt ½ ξᵀ M ξ, ξ = τ⁻¹(g0⁻¹ g1)/Δt, global form with one node.
template <typename Map>
struct RigidBody {
  double dt;
  Matrix6 M;
  template <typename T>
  T operator()(std::span<const Se3T<T>> g0, std::span<const Se3T<T>> g1) const {
    const Vector6T<T> xi = discrete_velocity<Map, T>(g0[0], g1[0], dt);
    return T(0.5 * dt) * xi.dot(M.cast<T>() * xi);
  }
};

// ---------------------------------------------------------------------------
// The AD scalar itself.

TEST(Jet6x6Test, MixedSecondDerivativesOfAKnownFunction) {
  // S(ζ, ξ) = sin(ζ0 ξ1) + ζ2² ξ2 + exp(ζ1) ξ0 / 2, at ζ = z, ξ = x:
  // ∂²S/∂ξ1∂ζ0 = cos(z0 x1) − z0 x1 sin(z0 x1), ∂²S/∂ξ2∂ζ2 = 2 z2, ∂²S/∂ξ0∂ζ1 = exp(z1)/2.
  const Vector3 z(0.3, -0.2, 0.7), x(1.1, 0.4, -0.6);
  Jet6x6 Z[3], X[3];
  for (int i = 0; i < 3; ++i) {
    Z[i] = Jet6x6(Jet6x6::Base(Jet6(z[i], i)));
    X[i] = Jet6x6(Jet6x6::Base(Jet6(x[i]), i));
  }
  using std::exp;
  using std::sin;
  const Jet6x6 S = sin(Z[0] * X[1]) + Z[2] * Z[2] * X[2] + exp(Z[1]) * X[0] / 2;
  EXPECT_NEAR(S.a.a, std::sin(z[0] * x[1]) + z[2] * z[2] * x[2] + std::exp(z[1]) * x[0] / 2,
              4 * kEps);
  EXPECT_NEAR(S.v[1].v[0], std::cos(z[0] * x[1]) - z[0] * x[1] * std::sin(z[0] * x[1]), 4 * kEps);
  EXPECT_NEAR(S.v[2].v[2], 2 * z[2], 4 * kEps);
  EXPECT_NEAR(S.v[0].v[1], std::exp(z[1]) / 2, 4 * kEps);
  EXPECT_EQ(S.v[0].v[0], 0.0);
  // Constants the way liebeam writes them, comparisons, mixed arithmetic.
  const Jet6x6 two(2), half = 0.5 * two / 2.0;
  EXPECT_TRUE(two > half && half < 1 && 2 >= two && two == 2.0);
  EXPECT_EQ(half.a.a, 0.5);
}

// ---------------------------------------------------------------------------
// Generic residual and Jacobian = the hand-derived ones.

TYPED_TEST(DiscreteLagrangianTest, ResidualAndJacobianMatchExplicitScheme) {
  using Map = TypeParam;
  Rng rng;
  for (int trial = 0; trial < 6; ++trial) {
    const bool loads = trial % 2 == 1;
    const int elements = 3 + trial % 3;
    const BeamModel model = random_model<Map>(rng, elements, loads);
    const Discretisation disc(model, kind_of<Map>());
    const double dt = 0.05;
    const double t = rng.uniform(0.0, 2.0);
    const RandomStep s = random_step<Map>(rng, model, disc, dt);
    const GenericDep<BeamDiscreteLagrangian<Map>, Map> dep(BeamDiscreteLagrangian<Map>(disc, dt),
                                                           dt, body_load_forcing(disc));
    const std::vector<Vector6> p = dep.momenta(s.g_prev, s.g);
    const std::vector<Se3> g_next = dep.next_poses(s.g, s.xi);
    for (int a = 0; a <= elements; ++a) {
      SCOPED_TRACE("trial " + std::to_string(trial) + (loads ? " (loads)" : " (no loads)") +
                   ", node " + std::to_string(a) + " of " + std::to_string(elements + 1));
      const double m = disc.node_length(a);
      Matrix6 J_hand;
      const Vector6 r_hand =
          m * explicit_dep_residual<Map>(disc, dt, s.g_prev, s.g, a, t, s.xi[a], &J_hand);
      J_hand *= m;
      std::vector<Matrix6> row;
      const Vector6 r = dep.node_residual_and_jacobian(a, s.g_prev, s.g, s.xi, t, &row);
      Eigen::Vector2d magnitude;
      const Vector6 r_p = dep.node_residual_from_momenta(a, p, s.g, s.xi, t, nullptr, &magnitude);
      const double scale = magnitude.sum();
      ASSERT_GT(scale, 0);
      EXPECT_LE(rel_diff(r, r_hand, scale), kAgree)
          << "generic " << r.transpose() << "\nhand    " << r_hand.transpose();
      // The same residual through the poses and the momentum forms.
      EXPECT_LE(rel_diff(dep.node_residual(a, s.g_prev, s.g, g_next, t), r, scale), 100 * kEps);
      EXPECT_LE(rel_diff(r_p, r, scale), 100 * kEps);
      const double jscale = J_hand.cwiseAbs().maxCoeff();
      EXPECT_LE(rel_diff(row[a], J_hand, jscale), kAgree) << "generic\n"
                                                          << row[a] << "\nhand\n"
                                                          << J_hand;
      for (int b = 0; b <= elements; ++b) {  // the explicit scheme's unknowns do not couple
        if (b != a) {
          EXPECT_EQ(row[b].cwiseAbs().maxCoeff(), 0.0) << "block " << b;
        }
      }
    }
  }
}

TYPED_TEST(DiscreteLagrangianTest, GlobalFormAgreesWithLocalForm) {
  using Map = TypeParam;
  Rng rng;
  const BeamModel model = random_model<Map>(rng, 4, true);
  const Discretisation disc(model, kind_of<Map>());
  const double dt = 0.05;
  const RandomStep s = random_step<Map>(rng, model, disc, dt);
  using Local = BeamDiscreteLagrangian<Map>;
  using Global = GlobalOnly<Local>;
  static_assert(LocalDiscreteLagrangian<Local> && GlobalDiscreteLagrangian<Local>);
  static_assert(GlobalDiscreteLagrangian<Global> && !LocalDiscreteLagrangian<Global>);
  const GenericDep<Local, Map> local(Local(disc, dt), dt, body_load_forcing(disc));
  const GenericDep<Global, Map> global(Global{Local(disc, dt)}, dt, body_load_forcing(disc));
  Eigen::MatrixXd J_local, J_global;
  const Eigen::VectorXd r_local = local.residual_and_jacobian(s.g_prev, s.g, s.xi, 0.3, &J_local);
  const Eigen::VectorXd r_global =
      global.residual_and_jacobian(s.g_prev, s.g, s.xi, 0.3, &J_global);
  EXPECT_LE(rel_diff(r_local, r_global, r_local.cwiseAbs().maxCoeff()), 100 * kEps);
  EXPECT_LE(rel_diff(J_local, J_global, J_local.cwiseAbs().maxCoeff()), 100 * kEps);
  // And the value of L_d itself, three ways.
  const std::vector<Se3> g1 = local.next_poses(s.g, s.xi);
  const double v_local = evaluate_lagrangian<double>(local.lagrangian(), s.g, g1);
  const double v_global = evaluate_lagrangian<double>(global.lagrangian(), s.g, g1);
  EXPECT_NEAR(v_local, v_global, 100 * kEps * std::abs(v_local));
  EXPECT_NEAR(v_local, local.lagrangian()(std::span<const Se3>(s.g), std::span<const Se3>(g1)),
              100 * kEps * std::abs(v_local));
}

TYPED_TEST(DiscreteLagrangianTest, JacobianMatchesCentralDifferences) {
  using Map = TypeParam;
  Rng rng;
  const BeamModel model = random_model<Map>(rng, 3, true);
  const Discretisation disc(model, kind_of<Map>());
  const double dt = 0.05;
  const RandomStep s = random_step<Map>(rng, model, disc, dt);
  const int n = disc.nodes();
  auto check = [&](const auto& dep, const char* name) {
    SCOPED_TRACE(name);
    const std::vector<Vector6> p = dep.momenta(s.g_prev, s.g);
    Eigen::MatrixXd J;
    dep.residual_and_jacobian_from_momenta(p, s.g, s.xi, 0.1, &J);
    Eigen::MatrixXd J_fd(6 * n, 6 * n);
    const double h = test::kFdStep / dt;  // Δt ξ is O(1)
    for (int b = 0; b < n; ++b)
      for (int k = 0; k < 6; ++k) {
        std::vector<Vector6> xp = s.xi, xm = s.xi;
        xp[b][k] += h;
        xm[b][k] -= h;
        J_fd.col(6 * b + k) = (dep.residual_and_jacobian_from_momenta(p, s.g, xp, 0.1) -
                               dep.residual_and_jacobian_from_momenta(p, s.g, xm, 0.1)) /
                              (2 * h);
      }
    EXPECT_LE(rel_diff(J, J_fd, J.cwiseAbs().maxCoeff()), 1e-7) << "AD\n" << J << "\nFD\n" << J_fd;
    return J;
  };
  check(GenericDep<BeamDiscreteLagrangian<Map>, Map>(BeamDiscreteLagrangian<Map>(disc, dt), dt,
                                                     body_load_forcing(disc)),
        "explicit beam L_d");
  const Eigen::MatrixXd J =
      check(GenericDep<MidpointBeam<Map>, Map>(MidpointBeam<Map>(disc, dt), dt), "midpoint L_d");
  // The midpoint L_d couples neighbours (block-tridiagonal), not further.
  EXPECT_GT((J.block<6, 6>(0, 6).cwiseAbs().maxCoeff()), 0.0);
  EXPECT_EQ((J.block<6, 6>(0, 12).cwiseAbs().maxCoeff()), 0.0);
}

TYPED_TEST(DiscreteLagrangianTest, MomentaAndMomentumMapMatchDesign) {
  // docs/design.md §2: p_a = m_a dτ⁻¹_{−Δtξ_a}ᵀ 𝕁 ξ_a and J = Σ Ad*_{(g_a^{j+1})⁻¹} p_a.
  using Map = TypeParam;
  Rng rng;
  const BeamModel model = random_model<Map>(rng, 5, false);
  const Discretisation disc(model, kind_of<Map>());
  const double dt = 0.05;
  const RandomStep s = random_step<Map>(rng, model, disc, dt);
  const GenericDep<BeamDiscreteLagrangian<Map>, Map> dep(BeamDiscreteLagrangian<Map>(disc, dt), dt);
  const std::vector<Se3> g1 = dep.next_poses(s.g, s.xi);
  const std::vector<Vector6> p = dep.momenta(s.g, g1);
  std::vector<Vector6> p_design;
  for (int a = 0; a < disc.nodes(); ++a) {
    p_design.push_back(disc.node_length(a) * Map::dtau_inv(Vector6(-dt * s.xi[a])).transpose() *
                       disc.inertia().cwiseProduct(s.xi[a]));
    EXPECT_LE(rel_diff(p[a], p_design[a], p_design[a].norm()), kAgree) << "node " << a;
  }
  const Vector6 J = dep.momentum_map(s.g, g1), J_design = spatial_momentum(g1, p_design);
  EXPECT_LE(rel_diff(J, J_design, J_design.norm()), kAgree);
}

// ---------------------------------------------------------------------------
// The solver.

/// The explicit scheme and the generic solver on BeamDiscreteLagrangian, from
/// the same initial state, step after step.
template <typename Map>
void compare_with_explicit_scheme(BeamModel model, Rng& rng, int steps) {
  const Discretisation disc(model, kind_of<Map>());
  InitialConditions initial;
  initial.poses = strained_configuration<Map>(rng, model, disc);
  for (int a = 0; a < disc.nodes(); ++a) initial.body_twists.push_back(rng.twist(0.5, 0.3));
  const double dt = 0.5 * stable_time_step(model);
  const IntegratorOptions options{.scheme = Scheme::kExplicit, .map = kind_of<Map>(), .dt = dt};
  std::unique_ptr<Integrator> explicit_scheme = make_integrator(model, initial, options);

  // The explicit scheme's start: p_a = m_a 𝕁 ξ_a(0), with its support rules.
  std::vector<Vector6> xi0 = explicit_scheme->twists(), p0;
  std::vector<Support> supports;
  for (int a = 0; a < disc.nodes(); ++a) {
    p0.push_back(disc.node_length(a) * disc.inertia().cwiseProduct(xi0[a]));
    supports.push_back(disc.support(a));
  }
  GenericStepper<BeamDiscreteLagrangian<Map>, Map> generic(
      GenericDep<BeamDiscreteLagrangian<Map>, Map>(BeamDiscreteLagrangian<Map>(disc, dt), dt,
                                                   body_load_forcing(disc)),
      initial.poses, p0, GenericSolverOptions{}, supports, 0.0, xi0);
  const double size = 1 + disc.model().reference.length();
  for (int j = 1; j <= steps; ++j) {
    SCOPED_TRACE("step " + std::to_string(j));
    explicit_scheme->step();
    const StepStatus& status = generic.step();
    EXPECT_TRUE(status.converged);
    EXPECT_LE(status.max_residual, GenericSolverOptions{}.tolerance);
    for (int a = 0; a < disc.nodes(); ++a)
      EXPECT_SE3_NEAR(generic.poses()[a], explicit_scheme->poses()[a], kSolved * size)
          << "node " << a;
  }
  const Vector6 J_explicit = explicit_scheme->diagnostics().momentum;
  const double scale = momentum_scale(generic.poses(), generic.momenta());
  EXPECT_LE(rel_diff(generic.momentum_map(), J_explicit, scale), kSolved);
}

TYPED_TEST(DiscreteLagrangianTest, StepperReproducesExplicitSchemeFreeUnloaded) {
  Rng rng;
  for (int trial = 0; trial < 2; ++trial) {
    SCOPED_TRACE("trial " + std::to_string(trial));
    compare_with_explicit_scheme<TypeParam>(random_model<TypeParam>(rng, 4 + trial, false), rng, 5);
  }
}

TYPED_TEST(DiscreteLagrangianTest, StepperReproducesExplicitSchemePinnedClampedLoaded) {
  Rng rng;
  BeamModel model = random_model<TypeParam>(rng, 5, true);
  model.start = Support::kPinned;
  model.end = Support::kClamped;
  model.loads[0].node = 4;  // the point force on a free node
  compare_with_explicit_scheme<TypeParam>(model, rng, 5);
}

TYPED_TEST(DiscreteLagrangianTest, MidpointBeamConservesMomentumMap) {
  using Map = TypeParam;
  Rng rng;
  const BeamModel model = random_model<Map>(rng, 4, false);
  const Discretisation disc(model, kind_of<Map>());
  const double dt = 0.02;
  const std::vector<Se3> g0 = strained_configuration<Map>(rng, model, disc);
  std::vector<Vector6> xi0, p0;
  for (int a = 0; a < disc.nodes(); ++a) {
    xi0.push_back(rng.twist(2.0, 1.0));
    p0.push_back(disc.node_length(a) * disc.inertia().cwiseProduct(xi0[a]));
  }
  // Local form (block-tridiagonal solve); the global form takes the same
  // steps (MidpointLocalFormSteppedMatchesGlobalForm).
  using Stepper = GenericStepper<MidpointChain<Map>, Map>;
  Stepper stepper(GenericDep<MidpointChain<Map>, Map>(MidpointChain<Map>(disc, dt), dt), g0, p0,
                  GenericSolverOptions{}, {}, 0.0, xi0);
  const Vector6 J0 = stepper.momentum_map();
  double worst = 0;
  for (int j = 0; j < 10; ++j) {
    const StepStatus& s = stepper.step();
    ASSERT_TRUE(s.converged) << s.message;
    worst = std::max(worst, (stepper.momentum_map() - J0).norm() /
                                momentum_scale(stepper.poses(), stepper.momenta()));
  }
  EXPECT_LE(worst, kSolved);
  // It moved and it strained: the test is not trivial.
  EXPECT_GT(body_log_norm(g0[0], stepper.poses()[0]), 1e-2);
  const std::vector<Vector6> xi = stepper.twists();
  EXPECT_GT((xi[0] - xi0[0]).norm(), 1e-3);
}

TYPED_TEST(DiscreteLagrangianTest, MidpointLocalFormSteppedMatchesGlobalForm) {
  using Map = TypeParam;
  static_assert(LocalDiscreteLagrangian<MidpointChain<Map>> &&
                !LocalDiscreteLagrangian<MidpointBeam<Map>>);
  Rng rng;
  const BeamModel model = random_model<Map>(rng, 5, true);
  const Discretisation disc(model, kind_of<Map>());
  const double dt = 0.02;
  const RandomStep s = random_step<Map>(rng, model, disc, 0.1);
  const GenericDep<MidpointChain<Map>, Map> local(MidpointChain<Map>(disc, dt), dt,
                                                  body_load_forcing(disc));
  const GenericDep<MidpointBeam<Map>, Map> global(MidpointBeam<Map>(disc, dt), dt,
                                                  body_load_forcing(disc));
  Eigen::MatrixXd J_local, J_global;
  const Eigen::VectorXd r_local = local.residual_and_jacobian(s.g_prev, s.g, s.xi, 0.5, &J_local);
  const Eigen::VectorXd r_global =
      global.residual_and_jacobian(s.g_prev, s.g, s.xi, 0.5, &J_global);
  EXPECT_LE(rel_diff(r_local, r_global, r_local.cwiseAbs().maxCoeff()), 100 * kEps);
  EXPECT_LE(rel_diff(J_local, J_global, J_local.cwiseAbs().maxCoeff()), 100 * kEps);
  // Stepped with loads: the block-tridiagonal solve (sparse when Ceres has a
  // sparse library) and the dense global one take the same steps.
  GenericSolverOptions sparse;
  if (ceres::IsSparseLinearAlgebraLibraryTypeAvailable(ceres::SUITE_SPARSE) ||
      ceres::IsSparseLinearAlgebraLibraryTypeAvailable(ceres::EIGEN_SPARSE))
    sparse.linear_solver = ceres::SPARSE_NORMAL_CHOLESKY;
  auto a = GenericStepper<MidpointChain<Map>, Map>::from_poses(local, s.g_prev, s.g, sparse);
  auto b = GenericStepper<MidpointBeam<Map>, Map>::from_poses(global, s.g_prev, s.g);
  const double size = 1 + disc.model().reference.length();
  for (int j = 0; j < 4; ++j) {
    a.step();
    b.step();
  }
  for (int n = 0; n < disc.nodes(); ++n)
    EXPECT_SE3_NEAR(a.poses()[n], b.poses()[n], kSolved * size) << "node " << n;
}

TYPED_TEST(DiscreteLagrangianTest, RigidBodyConservesMomentumMap) {
  using Map = TypeParam;
  Rng rng;
  Eigen::Matrix<double, 6, 6> A;
  for (int i = 0; i < 6; ++i)
    for (int k = 0; k < 6; ++k) A(i, k) = rng.uniform(-1, 1);
  const double dt = 0.1;
  const RigidBody<Map> body{dt, A * A.transpose() + Matrix6::Identity()};
  const std::vector<Se3> g_prev{rng.pose(1.0)};
  const std::vector<Se3> g{g_prev[0] * Map::tau(Vector6(rng.twist(0.5, 0.5)))};
  using Dep = GenericDep<RigidBody<Map>, Map>;
  auto stepper = GenericStepper<RigidBody<Map>, Map>::from_poses(Dep(body, dt), g_prev, g);
  const Vector6 J0 = stepper.momentum_map();
  EXPECT_LE(rel_diff(J0, stepper.dep().momentum_map(g_prev, g), J0.norm()), 100 * kEps);
  for (int j = 0; j < 20; ++j) stepper.step();
  EXPECT_LE(
      (stepper.momentum_map() - J0).norm() / momentum_scale(stepper.poses(), stepper.momenta()),
      kSolved);
  EXPECT_GT(body_log_norm(g[0], stepper.poses()[0]), 0.5);
}

TYPED_TEST(DiscreteLagrangianTest, NonConvergedStepIsAnErrorWithTheResidual) {
  using Map = TypeParam;
  Rng rng;
  const BeamModel model = random_model<Map>(rng, 3, false);
  const Discretisation disc(model, kind_of<Map>());
  const double dt = 0.05;
  const std::vector<Se3> g0 = strained_configuration<Map>(rng, model, disc);
  std::vector<Vector6> p0;
  for (int a = 0; a < disc.nodes(); ++a)
    p0.push_back(disc.node_length(a) * disc.inertia().cwiseProduct(rng.twist(8.0, 4.0)));
  GenericSolverOptions options;
  options.max_iterations = 1;
  options.max_solves = 1;
  GenericStepper<MidpointBeam<Map>, Map> stepper(
      GenericDep<MidpointBeam<Map>, Map>(MidpointBeam<Map>(disc, dt), dt), g0, p0, options);
  try {
    stepper.step();
    FAIL() << "a step solved in one Newton iteration from ξ = 0 should not converge";
  } catch (const StepFailure& e) {
    EXPECT_EQ(e.step(), 0);
    EXPECT_FALSE(e.status().converged);
    EXPECT_GT(e.status().max_residual, options.tolerance);
    EXPECT_GE(e.status().worst_node, 0);
    EXPECT_NE(std::string(e.what()).find("relative residual"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("ceres: "), std::string::npos) << e.what();
  }
  EXPECT_EQ(stepper.steps(), 0);
  for (int a = 0; a < disc.nodes(); ++a) {
    EXPECT_TRUE(stepper.poses()[a].R == g0[a].R && stepper.poses()[a].r == g0[a].r) << "node " << a;
  }
  // With the default options the same step converges.
  GenericStepper<MidpointBeam<Map>, Map> patient(
      GenericDep<MidpointBeam<Map>, Map>(MidpointBeam<Map>(disc, dt), dt), g0, p0);
  EXPECT_TRUE(patient.step().converged);
}

TYPED_TEST(DiscreteLagrangianTest, BadInputThrowsNamingTheCulprit) {
  using Map = TypeParam;
  using Other = std::conditional_t<std::is_same_v<Map, CayleyMap>, ExpMap, CayleyMap>;
  Rng rng;
  const BeamModel model = random_model<Map>(rng, 3, false);
  const Discretisation disc(model, kind_of<Map>());
  auto message = [](auto&& f) {
    try {
      f();
    } catch (const std::invalid_argument& e) {
      return std::string(e.what());
    }
    return std::string("(no exception)");
  };
  EXPECT_NE(message([&] { BeamDiscreteLagrangian<Other>(disc, 0.1); }).find("violates map"),
            std::string::npos);
  EXPECT_NE(message([&] { BeamDiscreteLagrangian<Map>(disc, -1); }).find("dt = -1 violates dt > 0"),
            std::string::npos);
  EXPECT_NE(message([&] {
              GenericDep<BeamDiscreteLagrangian<Map>, Map>(BeamDiscreteLagrangian<Map>(disc, 0.1),
                                                           0.2);
            }).find("violates dt = lagrangian.dt()"),
            std::string::npos);
  const GenericDep<BeamDiscreteLagrangian<Map>, Map> dep(BeamDiscreteLagrangian<Map>(disc, 0.1),
                                                         0.1);
  const std::vector<Se3> g = model.reference.poses, short_g(g.begin(), g.end() - 1);
  EXPECT_NE(
      message([&] { dep.node_residual(0, g, g, short_g, 0.0); }).find("size = 3 violates size = 4"),
      std::string::npos);
  EXPECT_NE(message([&] { dep.momenta(short_g, short_g); }).find("lagrangian.nodes() = 4"),
            std::string::npos);
  EXPECT_NE(message([&] { dep.node_momentum(7, g, g); }).find("node = 7 violates"),
            std::string::npos);
  GenericSolverOptions bad;
  bad.tolerance = 0;
  EXPECT_NE(message([&] { bad.validate(); }).find("tolerance = 0 violates"), std::string::npos);
}

}  // namespace
}  // namespace liebeam
