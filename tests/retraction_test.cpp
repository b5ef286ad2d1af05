/// @file retraction_test.cpp
/// One typed suite for the retractions τ: se(3) → SE(3) (retraction.hpp),
/// instantiated for CayleyMap and ExpMap, plus a few map-specific closed forms.
///
/// Conventions: twists ξ = (ω, v), ANGULAR PART FIRST; tangent maps are
/// right-trivialised, δ(τ(x)) τ(x)⁻¹ = dτ_x δx (docs/design.md §1).
///
/// Regimes (every typed test runs on all of them, see samples()):
///   identity; tiny perturbations |ξ|_∞ ≤ 1e-9 and ≤ 1e-8; random moderate
///   (|ξ|_∞ ≤ 1); curated edge cases: tiny ω with large v, pure rotation and
///   pure translation, the series thresholds of the exp coefficients and of
///   the log, and large angles (|ω| near π for exp; for Cayley, which has no
///   inverse at rotation angle π, angles up to 3 rad, |ω| = 2 tan 1.5 ≈ 28).
/// Each identity also runs with ceres::Jet<double, 6> where the generic
/// discrete-Lagrangian path needs it (derivatives at the identity included).

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <numbers>
#include <sstream>
#include <string>
#include <unsupported/Eigen/MatrixFunctions>
#include <vector>

#include "liebeam/retraction.hpp"
#include "liebeam/se3.hpp"
#include "testing/random.hpp"

namespace liebeam {
namespace {

using test::kEps;
using test::Rng;
using test::Trivialisation;
using J6 = test::Jet<6>;
using Matrix4 = Eigen::Matrix4d;

constexpr double kPi = std::numbers::pi;

// Tolerances, as multiples of ε times the map's conditioning at the sample
// (conditioning() ≥ 1: (1 + |ω|)(1 + |v|), times 1 + |ω|²/4 for Cayley; see
// MapTraits). A wrong sign, factor or transposition is off by O(1), far
// above any of these. Measured worst cases over 20 seeds are quoted.
/// Round trips τ⁻¹∘τ, τ∘τ⁻¹, products of tangent maps, closed forms: a few
/// 3×3 products and one division; measured ≤ 1.6 ε·conditioning.
constexpr double kRoundTripTol = 8 * kEps;
/// Jet values vs double values: the same operations, but Eigen may vectorise
/// (reassociate) the double products and not the Jet ones; measured ≤ 1 ε.
constexpr double kJetValueTol = 4 * kEps;
/// Specified bound on ‖RᵀR − I‖_max of τ(ξ).R (≈ 45 ε).
constexpr double kOrthoTol = 1e-14;
/// Central differences with kFdStep: the error floor ε^{2/3} (kFdFloor) times
/// |F'''|/6 and |F|; measured ≤ 0.9 floor·conditioning, so 10 × the floor
/// (≈ 4e-10) leaves margin for the seed.
const double kFdTol = 10 * test::kFdFloor;

/// A named point of se(3) at which identities are checked.
struct Sample {
  std::string label;
  Vector6 xi;
};

/// A twist with |ω| = angle and |v| = linear, random directions.
Sample sized(Rng& rng, const std::string& label, double angle, double linear) {
  return {label, rng.twist_with_norms(angle, linear)};
}

Matrix4 cayley_4x4(const Vector6& xi) {
  const Matrix4 X = hat6<double>(xi);
  return (Matrix4::Identity() - X / 2).inverse() * (Matrix4::Identity() + X / 2);
}

template <typename Map>
struct MapTraits;

template <>
struct MapTraits<CayleyMap> {
  /// Rotation angle of cay(ω): 2 atan(|ω|/2).
  static double angle(const Vector3& w) { return 2 * std::atan(w.norm() / 2); }
  /// Round-off amplification at ξ. τ⁻¹ divides by 1 + tr R = 2(1 + cos θ)
  /// = 4/(1 + |ω|²/4): relative error ε(1 + |ω|²/4) on ω, times |ω| in
  /// absolute terms, and v = (I − ω^/2) r adds a factor 1 + |ω| and |v|.
  static double conditioning(const Vector6& xi) {
    const double w = xi.head<3>().norm(), v = xi.tail<3>().norm();
    return (1 + w * w / 4) * (1 + w) * (1 + v);
  }
  /// Distance from τ(ξ) to the cut locus of τ⁻¹ (rotation angle π, where
  /// 1 + tr R = 0): a finite difference of τ⁻¹ must not straddle it.
  static double distance_to_cut(const Vector6& xi) { return kPi - angle(xi.head<3>()); }
  /// Closed form: cay(ξ^) = (I − ξ^/2)⁻¹ (I + ξ^/2) as 4×4 matrices.
  static Matrix4 tau_reference(const Vector6& xi) { return cayley_4x4(xi); }
  /// δ(cay X) (cay X)⁻¹ = (I − X/2)⁻¹ δX (I + X/2)⁻¹: column i is that for δX = hat(e_i).
  static Matrix6 dtau_reference(const Vector6& xi) {
    const Matrix4 X = hat6<double>(xi);
    const Matrix4 L = (Matrix4::Identity() - X / 2).inverse();
    const Matrix4 Rinv = (Matrix4::Identity() + X / 2).inverse();
    Matrix6 D;
    for (int i = 0; i < 6; ++i) {
      D.col(i) = vee6<double>(Matrix4(L * hat6<double>(Vector6(Vector6::Unit(i))) * Rinv));
    }
    return D;
  }
  static std::vector<Sample> edge_cases(Rng& rng) {
    return {sized(rng, "cayley |ω| = 3", 3.0, 1.0),
            sized(rng, "cayley |ω| = 10 (angle 2.75)", 10.0, 1.0),
            sized(rng, "cayley angle 3 rad (|ω| = 2 tan 1.5)", 2 * std::tan(1.5), 1.0),
            sized(rng, "cayley angle 3 rad, |v| = 100", 2 * std::tan(1.5), 100.0)};
  }
  /// Group elements for τ∘τ⁻¹: rotation angles up to 3 rad (τ⁻¹ needs < π).
  static std::vector<Se3> group_samples(Rng& rng) {
    std::vector<Se3> gs;
    for (int i = 0; i < 20; ++i) gs.push_back(rng.pose(3.0, 1.0));
    for (int i = 0; i < 5; ++i) gs.push_back(rng.pose(3.0, 100.0));
    gs.emplace_back(Rng::rotation_about(rng.unit_vector(), 3.0), rng.vector3(1.0));
    return gs;
  }
};

template <>
struct MapTraits<ExpMap> {
  /// Rotation angle of exp(ω) for |ω| ≤ π.
  static double angle(const Vector3& w) { return w.norm(); }
  /// Round-off amplification: log's closed-form branch divides by
  /// s = sin θ ≥ 0.14 (else the near-π branch, which is well conditioned)
  /// and J⁻¹ is bounded for θ ≤ π; the linear part scales with |v|.
  static double conditioning(const Vector6& xi) {
    return (1 + xi.head<3>().norm()) * (1 + xi.tail<3>().norm());
  }
  /// Closed form: the matrix exponential of ξ^ (Eigen's Padé implementation).
  /// Its scaling-and-squaring loses ≈ ε‖ξ^‖ per squaring for |v| ≫ 1, so
  /// it is applied to (ω, v/|v|) and the translation, linear in v, rescaled.
  static Matrix4 tau_reference(const Vector6& xi) {
    const double n = std::max(1.0, xi.tail<3>().norm());
    Vector6 unit = xi;
    unit.tail<3>() /= n;
    Matrix4 m = hat6<double>(unit).exp();
    m.topRightCorner<3, 1>() *= n;
    return m;
  }
  /// Distance from τ(ξ) to the cut locus of τ⁻¹ (rotation angle π), where
  /// log jumps from πa to −πa: a finite difference of τ⁻¹ must not straddle it.
  static double distance_to_cut(const Vector6& xi) { return kPi - xi.head<3>().norm(); }
  /// dexp_ξ = Σ_k ad_ξ^k/(k+1)! (right-trivialised). For |ω| ≤ π the terms
  /// fall below 1e-30 by k = 40.
  static Matrix6 dtau_reference(const Vector6& xi) {
    const Matrix6 A = ad<double>(xi);
    Matrix6 term = Matrix6::Identity(), sum = Matrix6::Identity();
    for (int k = 1; k <= 40; ++k) {
      term = term * A / static_cast<double>(k + 1);
      sum += term;
    }
    return sum;
  }
  static std::vector<Sample> edge_cases(Rng& rng) {
    return {sized(rng, "exp log branch cos θ = −0.99", std::acos(-0.99), 1.0),
            sized(rng, "exp |ω| = π − 1e-3", kPi - 1e-3, 1.0),
            sized(rng, "exp |ω| = π − 1e-7", kPi - 1e-7, 1.0),
            sized(rng, "exp |ω| = π − 1e-12", kPi - 1e-12, 1.0),
            sized(rng, "exp |ω| = π − 1e-7, |v| = 100", kPi - 1e-7, 100.0)};
  }
  /// Group elements for τ∘τ⁻¹: Haar rotations (all angles), rotations by
  /// π − 1e-12 and by exactly π (R = 2aaᵀ − I, where log is ±πa).
  static std::vector<Se3> group_samples(Rng& rng) {
    std::vector<Se3> gs;
    for (int i = 0; i < 20; ++i) gs.push_back(rng.pose(1.0));
    for (int i = 0; i < 5; ++i) gs.push_back(rng.pose(100.0));
    gs.emplace_back(Rng::rotation_about(rng.unit_vector(), kPi - 1e-12), rng.vector3(1.0));
    const Vector3 a = rng.unit_vector();
    gs.emplace_back(Matrix3(2 * a * a.transpose() - Matrix3::Identity()), rng.vector3(1.0));
    gs.emplace_back(Matrix3(Vector3(1, -1, -1).asDiagonal()), rng.vector3(1.0));
    return gs;
  }
};

/// All regimes for one map. Random draws come from the running test's stream.
template <typename Map>
std::vector<Sample> samples() {
  Rng rng;
  std::vector<Sample> s = {{"identity", Vector6::Zero()}};
  for (int i = 0; i < 4; ++i) s.push_back({"tiny 1e-9", rng.twist(1e-9)});
  for (int i = 0; i < 4; ++i) s.push_back({"tiny 1e-8", rng.twist(1e-8)});
  for (int i = 0; i < 20; ++i) s.push_back({"random moderate", rng.twist(1.0)});
  // Curated cases common to both maps.
  s.push_back(sized(rng, "tiny ω 1e-9, large v 1e3", 1e-9, 1e3));
  s.push_back(sized(rng, "tiny ω 1e-6, large v 1e3", 1e-6, 1e3));
  s.push_back(sized(rng, "pure translation", 0.0, 10.0));
  s.push_back(sized(rng, "pure rotation", 2.0, 0.0));
  {
    const Vector3 a = rng.unit_vector();
    s.push_back({"screw ω ∥ v", twist<double>(Vector3(1.5 * a), Vector3(-2.0 * a))});
  }
  // Series thresholds of the exp coefficients (θ² = 1; θ² = 0.25 for J⁻¹)
  // and of so3_log (sin²θ = 0.01): both sides of each.
  for (const double theta : {0.5, 1.0, std::asin(0.1)}) {
    s.push_back(sized(rng, "threshold θ = " + std::to_string(theta) + " − 1e-9", theta - 1e-9, 1.0));
    s.push_back(sized(rng, "threshold θ = " + std::to_string(theta) + " + 1e-9", theta + 1e-9, 1.0));
  }
  for (Sample& e : MapTraits<Map>::edge_cases(rng)) s.push_back(std::move(e));
  return s;
}

std::string describe(const Sample& s) {
  std::ostringstream os;
  os.precision(17);
  os << "sample \"" << s.label << "\": ξ = (" << s.xi.transpose() << "), |ω| = " << s.xi.head<3>().norm();
  return os.str();
}

template <typename Map>
class RetractionTest : public ::testing::Test {
 protected:
  using Traits = MapTraits<Map>;
  static double scale(const Vector6& xi) { return Traits::conditioning(xi); }
};

using Maps = ::testing::Types<CayleyMap, ExpMap>;

class MapNames {
 public:
  template <typename Map>
  static std::string GetName(int) {
    return Map::kName;
  }
};

TYPED_TEST_SUITE(RetractionTest, Maps, MapNames);

// ------------------------------------------------------------------ τ and τ⁻¹

TYPED_TEST(RetractionTest, TauInvOfTauIsIdentity) {
  using Map = TypeParam;
  for (const Sample& s : samples<Map>()) {
    const Vector6 back = Map::tau_inv(Map::tau(s.xi));
    EXPECT_MATRIX_NEAR(back, s.xi, kRoundTripTol * this->scale(s.xi)) << describe(s);
  }
}

TYPED_TEST(RetractionTest, TauOfTauInvIsIdentityOnTheGroup) {
  using Map = TypeParam;
  Rng rng;
  std::vector<Se3> gs = MapTraits<Map>::group_samples(rng);
  gs.push_back(Se3::Identity());
  gs.emplace_back(Matrix3::Identity(), Vector3(1e3, -2e3, 5e2));
  gs.emplace_back(Rng::rotation_about(rng.unit_vector(), 1e-9), Vector3(1e3, -2e3, 5e2));
  for (const Se3& g : gs) {
    const Vector6 xi = Map::tau_inv(g);
    EXPECT_SE3_NEAR(Map::tau(xi), g, kRoundTripTol * this->scale(xi))
        << "angle " << rotation_angle(g.R) << ", |r| = " << g.r.norm();
  }
}

TYPED_TEST(RetractionTest, TauIsARigidMotion) {
  using Map = TypeParam;
  for (const Sample& s : samples<Map>()) {
    const Se3 g = Map::tau(s.xi);
    EXPECT_LE(orthonormality_error(g.R), kOrthoTol) << describe(s);
    EXPECT_NEAR(g.R.determinant(), 1.0, kOrthoTol) << describe(s);
  }
  EXPECT_MATRIX_NEAR(Map::tau(Vector6(Vector6::Zero())).matrix(), Matrix4::Identity(), 0.0);
  EXPECT_MATRIX_NEAR(Map::tau_inv(Se3::Identity()), Vector6::Zero(), 0.0);
}

TYPED_TEST(RetractionTest, TauIsOddAndFixesItsTwist) {
  // τ(−ξ) = τ(ξ)⁻¹, and Ad_{τ(ξ)} ξ = ξ (τ(ξ) is a function of ξ^, so it
  // commutes with it; docs/design.md §3 uses this for the exact kinetic energy).
  using Map = TypeParam;
  for (const Sample& s : samples<Map>()) {
    const Se3 g = Map::tau(s.xi);
    EXPECT_SE3_NEAR(Map::tau(Vector6(-s.xi)), g.inverse(), kRoundTripTol * this->scale(s.xi))
        << describe(s);
    EXPECT_MATRIX_NEAR(Vector6(g.Ad() * s.xi), s.xi, kRoundTripTol * this->scale(s.xi) * (1 + s.xi.norm()))
        << describe(s);
  }
}

TYPED_TEST(RetractionTest, TauMatchesClosedForm) {
  // Against an independent formula (Cayley: 4×4 (I − X/2)⁻¹(I + X/2); exp:
  // Eigen's matrix exponential), and the rotation angle against its closed
  // form (Cayley: 2 atan(|ω|/2); exp: |ω|), with ω as the axis: R ω = ω.
  using Map = TypeParam;
  using Traits = MapTraits<Map>;
  for (const Sample& s : samples<Map>()) {
    const Se3 g = Map::tau(s.xi);
    const Vector3 w = s.xi.head<3>();
    EXPECT_MATRIX_NEAR(g.matrix(), Traits::tau_reference(s.xi), kRoundTripTol * this->scale(s.xi))
        << describe(s);
    EXPECT_NEAR(rotation_angle(g.R), Traits::angle(w), kRoundTripTol * (1 + w.norm())) << describe(s);
    EXPECT_MATRIX_NEAR(Vector3(g.R * w), w, kRoundTripTol * (1 + w.norm())) << describe(s);
  }
}

// ------------------------------------------------------------------ tangent maps

TYPED_TEST(RetractionTest, DtauInvIsTheInverseOfDtau) {
  using Map = TypeParam;
  for (const Sample& s : samples<Map>()) {
    const Matrix6 D = Map::dtau(s.xi), Di = Map::dtau_inv(s.xi);
    const double tol = kRoundTripTol * this->scale(s.xi) * (1 + s.xi.norm());
    EXPECT_MATRIX_NEAR(Matrix6(Di * D), Matrix6::Identity(), tol) << describe(s);
    EXPECT_MATRIX_NEAR(Matrix6(D * Di), Matrix6::Identity(), tol) << describe(s);
  }
  EXPECT_MATRIX_NEAR(Map::dtau(Vector6(Vector6::Zero())), Matrix6::Identity(), 0.0);
  EXPECT_MATRIX_NEAR(Map::dtau_inv(Vector6(Vector6::Zero())), Matrix6::Identity(), 0.0);
}

TYPED_TEST(RetractionTest, DtauMatchesFiniteDifferences) {
  // dτ_x e_i = d/ds log(τ(x + s e_i) τ(x)⁻¹) at s = 0 (right-trivialised),
  // by central differences.
  using Map = TypeParam;
  for (const Sample& s : samples<Map>()) {
    const Matrix6 fd = test::numerical_jacobian_to_se3(
        [](const Vector6& x) { return Map::tau(x); }, s.xi, Trivialisation::kRight);
    EXPECT_MATRIX_NEAR(fd, Map::dtau(s.xi), kFdTol * this->scale(s.xi)) << describe(s);
  }
}

TYPED_TEST(RetractionTest, DtauInvMatchesFiniteDifferencesOfTauInv) {
  // dτ⁻¹_x e_i = d/ds τ⁻¹(exp(s e_i) τ(x)) at s = 0: the derivative of τ⁻¹
  // itself, so tau_inv and dtau_inv are checked against each other. Samples
  // within 100 steps of the cut (exp at π − 1e-7, π − 1e-12) are skipped: the
  // steps would cross it. JetDerivativeOfLeftPerturbationIsDtauInv covers them.
  using Map = TypeParam;
  int checked = 0;
  for (const Sample& s : samples<Map>()) {
    if (MapTraits<Map>::distance_to_cut(s.xi) < 100 * test::kFdStep) continue;
    ++checked;
    const Matrix6 fd = test::numerical_jacobian_from_se3(
        [](const Se3& g) { return Map::tau_inv(g); }, Map::tau(s.xi), Trivialisation::kRight);
    EXPECT_MATRIX_NEAR(fd, Map::dtau_inv(s.xi), kFdTol * this->scale(s.xi)) << describe(s);
  }
  EXPECT_GE(checked, 40);  // the skip must not empty the test
}

TYPED_TEST(RetractionTest, DtauMatchesClosedForm) {
  // Cayley: (I − X/2)⁻¹ δX (I + X/2)⁻¹; exp: Σ ad^k/(k+1)!.
  using Map = TypeParam;
  for (const Sample& s : samples<Map>()) {
    EXPECT_MATRIX_NEAR(Map::dtau(s.xi), MapTraits<Map>::dtau_reference(s.xi),
                       kRoundTripTol * this->scale(s.xi))
        << describe(s);
  }
}

TYPED_TEST(RetractionTest, DtauInvTimesAdjointIsDtauInvOfMinus) {
  // dτ⁻¹_x Ad_{τ(x)} = dτ⁻¹_{−x}   [retraction.hpp (1); docs/design.md §1].
  using Map = TypeParam;
  for (const Sample& s : samples<Map>()) {
    const Matrix6 lhs = Map::dtau_inv(s.xi) * Map::tau(s.xi).Ad();
    const double tol = kRoundTripTol * this->scale(s.xi) * (1 + s.xi.norm());
    EXPECT_MATRIX_NEAR(lhs, Map::dtau_inv(Vector6(-s.xi)), tol) << describe(s);
  }
}

TYPED_TEST(RetractionTest, DtauInvTransposeTimesMatchesTheMatrix) {
  using Map = TypeParam;
  Rng rng;
  for (const Sample& s : samples<Map>()) {
    for (int k = 0; k < 3; ++k) {
      const Vector6 mu = rng.twist(1.0, 10.0);
      const Vector6 expected = Map::dtau_inv(s.xi).transpose() * mu;
      EXPECT_MATRIX_NEAR(Map::dtau_inv_transpose_times(s.xi, mu), expected,
                         kRoundTripTol * this->scale(s.xi) * (1 + mu.norm()))
          << describe(s);
    }
  }
}

// dτ_x x, the velocity of the ray s ↦ τ(sx) (the Simpson's rule of the
// energy–momentum scheme's (3.6)): the matrix applied to x, and a central
// difference of τ((1 ± δ)x)τ(x)⁻¹.
TYPED_TEST(RetractionTest, DtauAlongIsTheRaysVelocity) {
  using Map = TypeParam;
  for (const Sample& s : samples<Map>()) {
    const Vector6 expected = Map::dtau(s.xi) * s.xi;
    EXPECT_MATRIX_NEAR(Map::dtau_along(s.xi), expected, kRoundTripTol * this->scale(s.xi))
        << describe(s);
    const double d = 1e-6;
    const Se3 g = Map::tau(s.xi);
    const Vector6 up = Map::tau_inv(Se3(Map::tau(Vector6((1 + d) * s.xi)) * g.inverse()));
    const Vector6 down = Map::tau_inv(Se3(Map::tau(Vector6((1 - d) * s.xi)) * g.inverse()));
    // τ⁻¹ of a near-identity pose is its twist to second order.
    EXPECT_MATRIX_NEAR(Map::dtau_along(s.xi), (up - down) / (2 * d), 1e-7 * (1 + s.xi.norm()))
        << describe(s);
  }
}

// ------------------------------------------------------------------ ceres::Jet

TYPED_TEST(RetractionTest, JetDerivativeOfRightPerturbationIsDtauInvOfMinus) {
  // d/dε τ⁻¹(τ(x0) τ(ε)) at ε = 0 equals dτ⁻¹_{−x0}. This is how the generic
  // discrete-Lagrangian path differentiates, and it must hold at rest
  // (x0 = 0, where a naive √ in log gives NaN) and everywhere else.
  using Map = TypeParam;
  for (const Sample& s : samples<Map>()) {
    const Se3T<J6> g0 = Map::tau(s.xi).template cast<J6>();
    const Vector6T<J6> eps = test::jet_seed<6>(Vector6::Zero());
    const Vector6T<J6> x = Map::template tau_inv<J6>(g0 * Map::template tau<J6>(eps));
    EXPECT_MATRIX_NEAR(test::jet_values(x), s.xi, kRoundTripTol * this->scale(s.xi)) << describe(s);
    EXPECT_MATRIX_NEAR((test::jet_jacobian<6, 6>(x)), Map::dtau_inv(Vector6(-s.xi)),
                       kRoundTripTol * this->scale(s.xi) * (1 + s.xi.norm()))
        << describe(s);
  }
}

TYPED_TEST(RetractionTest, JetDerivativeOfLeftPerturbationIsDtauInv) {
  // d/dε τ⁻¹(τ(ε) τ(x0)) at ε = 0 equals dτ⁻¹_{x0} (definition of dτ⁻¹).
  using Map = TypeParam;
  for (const Sample& s : samples<Map>()) {
    const Se3T<J6> g0 = Map::tau(s.xi).template cast<J6>();
    const Vector6T<J6> eps = test::jet_seed<6>(Vector6::Zero());
    const Vector6T<J6> x = Map::template tau_inv<J6>(Map::template tau<J6>(eps) * g0);
    EXPECT_MATRIX_NEAR((test::jet_jacobian<6, 6>(x)), Map::dtau_inv(s.xi),
                       kRoundTripTol * this->scale(s.xi) * (1 + s.xi.norm()))
        << describe(s);
  }
}

TYPED_TEST(RetractionTest, JetDerivativeOfTauIsDtau) {
  // d/dδ log(τ(x0 + δ) τ(x0)⁻¹) at δ = 0 equals dτ_{x0}: the exact
  // (automatic-differentiation) version of DtauMatchesFiniteDifferences.
  using Map = TypeParam;
  for (const Sample& s : samples<Map>()) {
    const Vector6T<J6> x = test::jet_seed<6>(Vector6(s.xi));
    const Se3T<J6> g0_inv = Map::tau(s.xi).inverse().template cast<J6>();
    const Vector6T<J6> d = ExpMap::tau_inv<J6>(Map::template tau<J6>(x) * g0_inv);
    EXPECT_MATRIX_NEAR((test::jet_jacobian<6, 6>(d)), Map::dtau(s.xi),
                       kRoundTripTol * this->scale(s.xi))
        << describe(s);
  }
}

TYPED_TEST(RetractionTest, JetDerivativesOfTangentMapsMatchFiniteDifferences) {
  // x ↦ dτ⁻¹_xᵀ μ (the explicit scheme's residual) and x ↦ dτ_x μ, through
  // Jets, against central differences: catches series branches whose
  // coefficients are right but whose derivatives are not.
  using Map = TypeParam;
  Rng rng;
  for (const Sample& s : samples<Map>()) {
    const Vector6 mu = rng.twist(1.0);
    const Vector6T<J6> x = test::jet_seed<6>(Vector6(s.xi));
    const Vector6T<J6> muj = mu.cast<J6>();
    const auto f_inv_t = [&](const Vector6& y) { return Vector6(Map::dtau_inv_transpose_times(y, mu)); };
    const auto f_d = [&](const Vector6& y) { return Vector6(Map::dtau(y) * mu); };
    const Vector6T<J6> yi = Map::template dtau_inv_transpose_times<J6>(x, muj);
    const Vector6T<J6> yd = Map::template dtau<J6>(x) * muj;
    const double tol = kFdTol * this->scale(s.xi);
    EXPECT_MATRIX_NEAR((test::jet_jacobian<6, 6>(yi)), test::numerical_jacobian(f_inv_t, s.xi), tol)
        << describe(s);
    EXPECT_MATRIX_NEAR((test::jet_jacobian<6, 6>(yd)), test::numerical_jacobian(f_d, s.xi), tol)
        << describe(s);
  }
}

TYPED_TEST(RetractionTest, JetValuesEqualDoubleValues) {
  // Every function, evaluated on Jets (seeded, so derivative code runs),
  // returns the double result in its scalar part.
  using Map = TypeParam;
  Rng rng;
  for (const Sample& s : samples<Map>()) {
    const Vector6T<J6> x = test::jet_seed<6>(Vector6(s.xi));
    const Vector6 mu = rng.twist(1.0);
    const double tol = kJetValueTol * this->scale(s.xi);
    const Se3 g = Map::tau(s.xi);
    const Se3T<J6> gj = Map::template tau<J6>(x);
    EXPECT_MATRIX_NEAR(test::jet_values(gj.matrix()), g.matrix(), tol) << describe(s);
    EXPECT_MATRIX_NEAR(test::jet_values(Map::template tau_inv<J6>(gj)), Map::tau_inv(g), tol)
        << describe(s);
    EXPECT_MATRIX_NEAR(test::jet_values(Map::template dtau<J6>(x)), Map::dtau(s.xi), tol)
        << describe(s);
    EXPECT_MATRIX_NEAR(test::jet_values(Map::template dtau_inv<J6>(x)), Map::dtau_inv(s.xi), tol)
        << describe(s);
    EXPECT_MATRIX_NEAR(
        test::jet_values(Map::template dtau_inv_transpose_times<J6>(x, Vector6T<J6>(mu.cast<J6>()))),
        Map::dtau_inv_transpose_times(s.xi, mu), tol * (1 + mu.norm()))
        << describe(s);
  }
}

// ------------------------------------------------------------------ map-specific closed forms

TEST(ExpMapClosedForm, RotationAboutZ) {
  for (const double theta : {0.0, 1e-9, 0.5, 1.0, 2.0, kPi - 1e-7}) {
    Matrix3 Rz;
    Rz << std::cos(theta), -std::sin(theta), 0, std::sin(theta), std::cos(theta), 0, 0, 0, 1;
    const Se3 g = ExpMap::tau(twist<double>(Vector3(0, 0, theta), Vector3::Zero()));
    EXPECT_MATRIX_NEAR(g.R, Rz, 4 * kEps) << "θ = " << theta;
    EXPECT_MATRIX_NEAR(g.r, Vector3::Zero(), 0.0) << "θ = " << theta;
  }
}

TEST(ExpMapClosedForm, CircularArcAndScrew) {
  // ξ = (θ e_z, e_x): a unit-speed curve of constant curvature θ about z, the
  // exact static roll-up of a cantilever: r = (sin θ/θ, (1 − cos θ)/θ, 0).
  // ξ = (θ e_z, h e_z): a screw, r = h e_z.
  for (const double theta : {1e-9, 1e-4, 0.5, 1.0, 2.0, 3.0}) {
    const Se3 arc = ExpMap::tau(twist<double>(Vector3(0, 0, theta), Vector3::UnitX()));
    // (1 − cos θ)/θ written as 2 sin²(θ/2)/θ: no cancellation at small θ.
    const Vector3 r(std::sin(theta) / theta, 2 * std::pow(std::sin(theta / 2), 2) / theta, 0);
    EXPECT_MATRIX_NEAR(arc.r, r, kRoundTripTol) << "θ = " << theta;
    const Se3 screw = ExpMap::tau(twist<double>(Vector3(0, 0, theta), Vector3(0, 0, 0.7)));
    EXPECT_MATRIX_NEAR(screw.r, Vector3(0, 0, 0.7), kRoundTripTol) << "θ = " << theta;
  }
}

TEST(CayleyMapClosedForm, RotationAboutZ) {
  // cay(θ e_z) is a rotation about z by 2 atan(θ/2); the translation of
  // (0, v) is v.
  for (const double theta : {0.0, 1e-9, 0.5, 2.0, 10.0, 1e3}) {
    const double phi = 2 * std::atan(theta / 2);
    Matrix3 Rz;
    Rz << std::cos(phi), -std::sin(phi), 0, std::sin(phi), std::cos(phi), 0, 0, 0, 1;
    const Se3 g = CayleyMap::tau(twist<double>(Vector3(0, 0, theta), Vector3::Zero()));
    EXPECT_MATRIX_NEAR(g.R, Rz, 8 * kEps) << "θ = " << theta;
  }
  const Vector3 v(0.3, -2, 5);
  EXPECT_MATRIX_NEAR(CayleyMap::tau(twist<double>(Vector3::Zero(), v)).r, v, 0.0);
}

TEST(CayleyMapComposition, GibbsCompositionIsTauInvOfTheProduct) {
  // cay(ω₁)cay(ω₂) = cay((ω₁ + ω₂ + ½ω₁×ω₂)/(1 − ¼ω₁·ω₂)): tau_inv_of_product
  // with r = R₁t₂ + t₁ (formed by rotate and translation) against τ⁻¹ of the
  // matrix product; near-identity pairs (the energy–momentum kernel's use:
  // increments of 1e-3 and 1e-9 composed with an element's pose) and generic
  // ones (rotation scales 1e-9 … 2).
  Rng rng;
  int checked = 0;
  for (const double s1 : {1e-9, 1e-3, 0.3, 2.0})
    for (const double s2 : {1e-9, 1e-3, 0.3, 2.0})
      for (int i = 0; i < 25; ++i) {
        const Vector6 x1 = rng.twist(s1, 1.0), x2 = rng.twist(s2, 1.0);
        const Se3 g1 = CayleyMap::tau(x1), g2 = CayleyMap::tau(x2);
        EXPECT_MATRIX_NEAR(CayleyMap::translation(x1), g1.r, 2 * kEps * g1.r.norm());
        EXPECT_MATRIX_NEAR(CayleyMap::rotate<double>(angular(x1), linear(x2)),
                           Vector3(g1.R * linear(x2)), 4 * kEps * linear(x2).norm());
        const Vector3 r = CayleyMap::rotate<double>(angular(x1), g2.r) + CayleyMap::translation(x1);
        const Vector6 x = CayleyMap::tau_inv_of_product<double>(angular(x1), angular(x2), r);
        const Vector6 expected = CayleyMap::tau_inv(Se3(g1 * g2));
        // The product's conditioning (1 + |ω|²/4 of each factor and of the result).
        const double cond = (1 + x1.squaredNorm() / 4) * (1 + x2.squaredNorm() / 4) *
                            (1 + expected.squaredNorm() / 4);
        EXPECT_MATRIX_NEAR(x, expected, 16 * kEps * cond * (1 + expected.norm()))
            << "x1 = " << x1.transpose() << ", x2 = " << x2.transpose();
        // Composed with the identity: the other factor's coordinates, ω exactly.
        const Vector6 alone =
            CayleyMap::tau_inv_of_product<double>(angular(x1), Vector3::Zero(), g1.r);
        EXPECT_MATRIX_NEAR(angular(alone), angular(x1), 0.0);
        EXPECT_MATRIX_NEAR(alone, x1, kRoundTripTol * (1 + x1.squaredNorm()) * (1 + x1.norm()));
        ++checked;
      }
  EXPECT_EQ(checked, 400);
}

TEST(Retraction, NamesRoundTrip) {
  for (const RetractionKind k : {RetractionKind::kCayley, RetractionKind::kExp}) {
    RetractionKind parsed{};
    ASSERT_TRUE(parse_retraction(to_string(k), &parsed));
    EXPECT_EQ(parsed, k);
    // with_retraction dispatches to the map of that name.
    EXPECT_STREQ(with_retraction(k, [](auto map) { return decltype(map)::kName; }), to_string(k));
  }
  RetractionKind unused = RetractionKind::kCayley;
  EXPECT_FALSE(parse_retraction("Cayley", &unused));
  EXPECT_FALSE(parse_retraction("", &unused));
}

}  // namespace
}  // namespace liebeam
