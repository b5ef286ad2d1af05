/// @file se3_test.cpp
/// Group identities of SE(3) / se(3) and the SO(3) exp/log (se3.hpp).
/// Twists are ξ = (ω, v), angular part first (docs/design.md §1).
///
/// Every test asserts an identity on random inputs from testing::Rng (seed
/// printed at start; LIEBEAM_TEST_SEED overrides) plus curated edge cases.

#include <gtest/gtest.h>

#include <cmath>
#include <numbers>
#include <vector>

#include "liebeam/se3.hpp"
#include "testing/random.hpp"

namespace liebeam {
namespace {

using test::kEps;
using test::Rng;
using Matrix4 = Eigen::Matrix4d;

constexpr double kPi = std::numbers::pi;
/// Random draws per identity: enough to cover axes and signs, still < 10 ms.
constexpr int kTrials = 200;

// Tolerances. Inputs have unit-size entries (translations in [−1, 1]³ unless
// stated), so errors are absolute, in units of ε.
/// Exact copies / sign flips (hat, vee, transposes): no arithmetic at all.
constexpr double kExact = 0.0;
/// A few chained 3×3 products/sums of unit-size numbers: each entry is a dot
/// product of 3 terms, ~3 roundings per product; 3 chained products and a
/// translation of size ≤ 3 give ≲ 30 ε. 64 ε leaves a margin and still fails
/// for any wrong sign or transposition (errors O(1)).
constexpr double kProductTol = 64 * kEps;
/// Specified bound on ‖RᵀR − I‖_max for every rotation we produce (≈ 45 ε).
constexpr double kOrthoTol = 1e-14;
/// so3_log(so3_exp(ω)) = ω for θ ≤ π − 0.1: the closed-form branch divides
/// an ε-accurate sinθ·a by s = sinθ ≥ 0.1 (c > −0.99 gives s > 0.14) and
/// multiplies by θ ≤ π, so ≈ ε·π/0.14 ≈ 22 ε per rounding of R; 128 ε margin.
constexpr double kLogTol = 128 * kEps;
/// Relative accuracy of log/exp near 0 (series branches, no cancellation).
constexpr double kSeriesRelTol = 8 * kEps;
/// Near π the angle comes from atan2(s, c) with s, c accurate to ~ε
/// absolutely and the axis from the symmetric part (1 − c)aaᵀ ≈ 2aaᵀ, so θa
/// is accurate to a few ε·π absolutely, whatever π − θ is.
constexpr double kNearPiTol = 32 * kEps;

Matrix3 skew_part(const Matrix3& m) { return (m - m.transpose()) / 2; }

// ------------------------------------------------------------------ hat / vee

TEST(Hat3, IsTheCrossProduct) {
  Rng rng;
  for (int i = 0; i < kTrials; ++i) {
    const Vector3 w = rng.vector3(2.0), u = rng.vector3(2.0);
    EXPECT_MATRIX_NEAR(hat3<double>(w) * u, w.cross(u), kProductTol);
    EXPECT_MATRIX_NEAR(hat3<double>(w).transpose(), Matrix3(-hat3<double>(w)), kExact);
  }
}

TEST(HatVee, RoundTripsAreExact) {
  Rng rng;
  for (int i = 0; i < kTrials; ++i) {
    const Vector3 w = rng.vector3(3.0);
    EXPECT_MATRIX_NEAR(vee3<double>(hat3<double>(w)), w, kExact);
    const Vector6 xi = rng.twist(3.0);
    EXPECT_MATRIX_NEAR(vee6<double>(hat6<double>(xi)), xi, kExact);
    // An arbitrary element of se(3): skew block, any translation, zero last row.
    Matrix4 X = Matrix4::Zero();
    X.topLeftCorner<3, 3>() = skew_part(Matrix3(hat3<double>(rng.vector3(3.0)) + rng.vector3(1.0) * rng.vector3(1.0).transpose()));
    X.topRightCorner<3, 1>() = rng.vector3(3.0);
    EXPECT_MATRIX_NEAR(hat6<double>(vee6<double>(X)), X, kExact);
    EXPECT_MATRIX_NEAR(hat3<double>(vee3<double>(Matrix3(X.topLeftCorner<3, 3>()))),
                       Matrix3(X.topLeftCorner<3, 3>()), kExact);
  }
}

TEST(HatVee, AngularPartFirst) {
  const Vector3 w(1, 2, 3), v(4, 5, 6);
  const Vector6 xi = twist<double>(w, v);
  EXPECT_MATRIX_NEAR(Vector3(angular(xi)), w, kExact);
  EXPECT_MATRIX_NEAR(Vector3(linear(xi)), v, kExact);
  EXPECT_MATRIX_NEAR(Vector3(xi.head<3>()), w, kExact);
  const Matrix4 X = hat6<double>(xi);
  EXPECT_MATRIX_NEAR(Matrix3(X.topLeftCorner<3, 3>()), hat3<double>(w), kExact);
  EXPECT_MATRIX_NEAR(Vector3(X.topRightCorner<3, 1>()), v, kExact);
  EXPECT_MATRIX_NEAR(X.row(3), Eigen::RowVector4d::Zero(), kExact);
}

// ------------------------------------------------------------------ group

TEST(Se3Group, IdentityIsNeutral) {
  Rng rng;
  for (int i = 0; i < kTrials; ++i) {
    const Se3 g = rng.pose();
    EXPECT_MATRIX_NEAR((g * Se3::Identity()).matrix(), g.matrix(), kExact);
    EXPECT_MATRIX_NEAR((Se3::Identity() * g).matrix(), g.matrix(), kExact);
  }
  EXPECT_MATRIX_NEAR(Se3::Identity().matrix(), Matrix4::Identity(), kExact);
}

TEST(Se3Group, ProductIsAssociative) {
  Rng rng;
  for (int i = 0; i < kTrials; ++i) {
    const Se3 a = rng.pose(), b = rng.pose(), c = rng.pose();
    EXPECT_SE3_NEAR((a * b) * c, a * (b * c), kProductTol);
    EXPECT_MATRIX_NEAR(((a * b) * c).matrix(), (a * (b * c)).matrix(), kProductTol);
  }
}

TEST(Se3Group, ProductIsTheMatrixProduct) {
  Rng rng;
  for (int i = 0; i < kTrials; ++i) {
    const Se3 a = rng.pose(), b = rng.pose();
    EXPECT_MATRIX_NEAR((a * b).matrix(), Matrix4(a.matrix() * b.matrix()), kProductTol);
  }
}

TEST(Se3Group, Inverse) {
  Rng rng;
  for (int i = 0; i < kTrials; ++i) {
    const Se3 g = rng.pose(), h = rng.pose();
    EXPECT_SE3_NEAR(g * g.inverse(), Se3::Identity(), kProductTol);
    EXPECT_SE3_NEAR(g.inverse() * g, Se3::Identity(), kProductTol);
    EXPECT_SE3_NEAR((g * h).inverse(), h.inverse() * g.inverse(), kProductTol);
    EXPECT_MATRIX_NEAR(g.inverse().matrix(), Matrix4(g.matrix().inverse()), kProductTol);
    EXPECT_MATRIX_NEAR(g.inverse().inverse().matrix(), g.matrix(), kProductTol);
  }
}

TEST(Se3Group, ActionOnPoints) {
  Rng rng;
  for (int i = 0; i < kTrials; ++i) {
    const Se3 g = rng.pose(), h = rng.pose();
    const Vector3 p = rng.vector3(2.0), q = rng.vector3(2.0);
    // g·p is the homogeneous product.
    const Eigen::Vector4d ph(p.x(), p.y(), p.z(), 1.0);
    EXPECT_MATRIX_NEAR(g.act(p), Vector3((g.matrix() * ph).head<3>()), kProductTol);
    // It is a (left) action: (gh)·p = g·(h·p), I·p = p, g⁻¹·(g·p) = p.
    EXPECT_MATRIX_NEAR((g * h).act(p), g.act(h.act(p)), kProductTol);
    EXPECT_MATRIX_NEAR(Se3::Identity().act(p), p, kExact);
    EXPECT_MATRIX_NEAR(g.inverse().act(g.act(p)), p, kProductTol);
    // Rigid: distances are preserved.
    EXPECT_NEAR((g.act(p) - g.act(q)).norm(), (p - q).norm(), kProductTol);
  }
}

// ------------------------------------------------------------------ adjoints

TEST(Adjoint, IsAHomomorphism) {
  Rng rng;
  for (int i = 0; i < kTrials; ++i) {
    const Se3 g = rng.pose(), h = rng.pose();
    EXPECT_MATRIX_NEAR((g * h).Ad(), Matrix6(g.Ad() * h.Ad()), kProductTol);
    EXPECT_MATRIX_NEAR(Matrix6(g.inverse().Ad() * g.Ad()), Matrix6::Identity(), kProductTol);
  }
  EXPECT_MATRIX_NEAR(Se3::Identity().Ad(), Matrix6::Identity(), kExact);
}

TEST(Adjoint, ConjugatesTwists) {
  // g hat(ξ) g⁻¹ = hat(Ad_g ξ).
  Rng rng;
  for (int i = 0; i < kTrials; ++i) {
    const Se3 g = rng.pose();
    const Vector6 xi = rng.twist(1.0);
    const Matrix4 lhs = g.matrix() * hat6<double>(xi) * g.inverse().matrix();
    EXPECT_MATRIX_NEAR(lhs, hat6<double>(Vector6(g.Ad() * xi)), kProductTol);
  }
}

TEST(Adjoint, SmallAdjointIsTheBracket) {
  // ad_ξ η = vee([hat ξ, hat η]); ad_ξ ξ = 0; Jacobi; Ad_g ad_ξ Ad_g⁻¹ = ad_{Ad_g ξ}.
  Rng rng;
  for (int i = 0; i < kTrials; ++i) {
    const Vector6 xi = rng.twist(1.0), eta = rng.twist(1.0), zeta = rng.twist(1.0);
    const Matrix4 X = hat6<double>(xi), Y = hat6<double>(eta);
    EXPECT_MATRIX_NEAR(Vector6(ad<double>(xi) * eta), vee6<double>(Matrix4(X * Y - Y * X)),
                       kProductTol);
    EXPECT_MATRIX_NEAR(Vector6(ad<double>(xi) * xi), Vector6::Zero(), kProductTol);
    const Vector6 jacobi = ad<double>(xi) * (ad<double>(eta) * zeta) +
                           ad<double>(eta) * (ad<double>(zeta) * xi) +
                           ad<double>(zeta) * (ad<double>(xi) * eta);
    EXPECT_MATRIX_NEAR(jacobi, Vector6::Zero(), kProductTol);
    const Se3 g = rng.pose();
    EXPECT_MATRIX_NEAR(Matrix6(g.Ad() * ad<double>(xi) * g.inverse().Ad()),
                       ad<double>(Vector6(g.Ad() * xi)), kProductTol);
  }
}

TEST(Coadjoint, MatchesTransposedAdjoints) {
  Rng rng;
  for (int i = 0; i < kTrials; ++i) {
    const Se3 g = rng.pose();
    const Vector6 mu = rng.twist(1.0), xi = rng.twist(1.0);
    // Ad*_{g⁻¹} μ = Ad_{g⁻¹}ᵀ μ and Ad*_g μ = Ad_gᵀ μ.
    EXPECT_MATRIX_NEAR(coadjoint_inverse<double>(g, mu),
                       Vector6(g.inverse().Ad().transpose() * mu), kProductTol);
    EXPECT_MATRIX_NEAR(coadjoint<double>(g, mu), Vector6(g.Ad().transpose() * mu), kProductTol);
    // They are mutually inverse, and the pairing is invariant:
    // ⟨Ad*_{g⁻¹} μ, Ad_g ξ⟩ = ⟨μ, ξ⟩.
    EXPECT_MATRIX_NEAR(coadjoint_inverse<double>(g, coadjoint<double>(g, mu)), mu, kProductTol);
    EXPECT_NEAR(coadjoint_inverse<double>(g, mu).dot(g.Ad() * xi), mu.dot(xi), kProductTol);
  }
}

TEST(Coadjoint, InverseHasTheDocumentedForm) {
  // Ad*_{g⁻¹}(π, p) = (R π + r × R p, R p) [docs/design.md §2]: pure translation
  // r = e_x, pure force p = e_y gives the moment r × p = e_z about the origin.
  const Se3 g(Matrix3::Identity(), Vector3::UnitX());
  const Vector6 mu = twist<double>(Vector3::Zero(), Vector3::UnitY());
  EXPECT_MATRIX_NEAR(coadjoint_inverse<double>(g, mu),
                     twist<double>(Vector3::UnitZ(), Vector3::UnitY()), kExact);
}

// ------------------------------------------------------------------ SO(3) exp

TEST(So3Exp, RotationAboutZClosedForm) {
  for (const double theta : {0.0, 1e-9, 0.3, 1.0, 2.0, kPi - 1e-7, kPi, 4.0, -2.5}) {
    Matrix3 Rz;
    Rz << std::cos(theta), -std::sin(theta), 0, std::sin(theta), std::cos(theta), 0, 0, 0, 1;
    EXPECT_MATRIX_NEAR(so3_exp<double>(theta * Vector3::UnitZ()), Rz, 4 * kEps) << "θ = " << theta;
  }
}

TEST(So3Exp, MatchesAngleAxis) {
  // Rodrigues against Eigen's AngleAxis, an independent implementation;
  // angles over several turns and across the series threshold θ = 1.
  Rng rng;
  for (int i = 0; i < kTrials; ++i) {
    const Vector3 a = rng.unit_vector();
    const double theta = rng.uniform(0.0, 10.0);
    EXPECT_MATRIX_NEAR(so3_exp<double>(Vector3(theta * a)), Rng::rotation_about(a, theta),
                       kProductTol)
        << "θ = " << theta;
  }
  for (const double theta : {1.0 - 1e-12, 1.0, 1.0 + 1e-12, 1e-5, 1e-9, 1e-300}) {
    const Vector3 a = rng.unit_vector();
    EXPECT_MATRIX_NEAR(so3_exp<double>(Vector3(theta * a)), Rng::rotation_about(a, theta),
                       4 * kEps)
        << "θ = " << theta;
  }
}

TEST(So3Exp, ResultsAreRotations) {
  Rng rng;
  std::vector<Vector3> ws = {Vector3::Zero(), Vector3(1e-9, 0, 0), kPi * Vector3::UnitY()};
  for (int i = 0; i < kTrials; ++i) ws.push_back(rng.vector3(std::pow(10.0, rng.uniform(-9, 2))));
  for (const Vector3& w : ws) {
    const Matrix3 R = so3_exp<double>(w);
    EXPECT_LE(orthonormality_error(R), kOrthoTol) << "ω = " << w.transpose();
    EXPECT_NEAR(R.determinant(), 1.0, kOrthoTol) << "ω = " << w.transpose();
    // ω is the axis: R ω = ω.
    EXPECT_MATRIX_NEAR(Vector3(R * w), w, kProductTol * (1 + w.norm()));
  }
}

TEST(So3Exp, IsAOneParameterGroup) {
  // exp((s+t)ω) = exp(sω) exp(tω) and exp(−ω) = exp(ω)ᵀ.
  Rng rng;
  for (int i = 0; i < kTrials; ++i) {
    const Vector3 w = rng.vector3(2.0);
    const double s = rng.uniform(-1, 1), t = rng.uniform(-1, 1);
    EXPECT_MATRIX_NEAR(so3_exp<double>(Vector3((s + t) * w)),
                       Matrix3(so3_exp<double>(Vector3(s * w)) * so3_exp<double>(Vector3(t * w))),
                       kProductTol);
    EXPECT_MATRIX_NEAR(so3_exp<double>(Vector3(-w)), Matrix3(so3_exp<double>(w).transpose()),
                       kProductTol);
  }
}

// ------------------------------------------------------------------ SO(3) log

TEST(So3Log, RoundTripModerateAngles) {
  Rng rng;
  for (int i = 0; i < kTrials; ++i) {
    const Vector3 w = rng.uniform(0.0, kPi - 0.1) * rng.unit_vector();
    EXPECT_MATRIX_NEAR(so3_log<double>(so3_exp<double>(w)), w, kLogTol) << "|ω| = " << w.norm();
  }
}

TEST(So3Log, ExpOfLogIsIdentityForHaarRotations) {
  // Covers every angle in [0, π] with its natural density (near π included).
  Rng rng;
  for (int i = 0; i < kTrials; ++i) {
    const Matrix3 R = rng.rotation();
    const Vector3 w = so3_log<double>(R);
    EXPECT_LE(w.norm(), kPi + kNearPiTol);
    EXPECT_MATRIX_NEAR(so3_exp<double>(w), R, kLogTol) << "|log R| = " << w.norm();
  }
}

TEST(So3Log, NearZero) {
  Rng rng;
  EXPECT_MATRIX_NEAR(so3_log<double>(Matrix3::Identity()), Vector3::Zero(), kExact);
  for (const double theta : {1e-300, 1e-12, 1e-9, 1e-8, 1e-5, 1e-3}) {
    for (int i = 0; i < 10; ++i) {
      const Vector3 a = rng.unit_vector();
      const Vector3 w = theta * a;
      // Relative accuracy: the series branch has no cancellation.
      EXPECT_MATRIX_NEAR(so3_log<double>(so3_exp<double>(w)), w, kSeriesRelTol * theta)
          << "θ = " << theta;
      // Against an independently built rotation.
      EXPECT_MATRIX_NEAR(so3_log<double>(Rng::rotation_about(a, theta)), w, kSeriesRelTol * theta)
          << "θ = " << theta;
    }
  }
}

TEST(So3Series, ShortSumsAgreeWithTheWholeSeries) {
  // Small θ² takes 3, 4 or 5 terms of each series table (with_series_length):
  // at and just below each switch the short sum must be the whole one to
  // rounding (the dropped tail is < 2⁻⁵⁷ of the leading term). One term too
  // few at any switch is off by ≥ 1e-13 relative.
  auto rel = [](double a, double b) { return std::abs(a - b) / std::abs(b); };
  constexpr double kTol = 4 * kEps;
  for (const double bound :
       {detail::kThreeTermsTheta2, detail::kFourTermsTheta2, detail::kFiveTermsTheta2}) {
    for (const double s : {std::nextafter(bound, 0.0), 0.999 * bound, 0.5 * bound, bound}) {
      const auto k = detail::so3_coefficients(s);
      const auto dk = detail::so3_coefficient_derivatives(s, k);
      const double d = detail::so3_dinv_coefficient(s);
      EXPECT_LE(rel(k.a, detail::horner(s, detail::kSinc)), kTol) << "a, θ² = " << s;
      EXPECT_LE(rel(k.b, detail::horner(s, detail::kCosc)), kTol) << "b, θ² = " << s;
      EXPECT_LE(rel(k.c, detail::horner(s, detail::kSinc3)), kTol) << "c, θ² = " << s;
      EXPECT_LE(rel(k.q2, detail::horner(s, detail::kQ2)), kTol) << "q2, θ² = " << s;
      EXPECT_LE(rel(k.q3, detail::horner(s, detail::kQ3)), kTol) << "q3, θ² = " << s;
      EXPECT_LE(rel(d, detail::horner(s, detail::kDinv)), kTol) << "d, θ² = " << s;
      EXPECT_LE(rel(dk.q2, detail::horner(s, detail::kQ2Prime)), kTol) << "q2', θ² = " << s;
      EXPECT_LE(rel(dk.q3, detail::horner(s, detail::kQ3Prime)), kTol) << "q3', θ² = " << s;
      EXPECT_LE(rel(dk.d, detail::horner(s, detail::kDinvPrime)), kTol) << "d', θ² = " << s;
    }
  }
}

TEST(So3Log, AcrossBranchThresholds) {
  // so3_log switches branch at s² = sin²θ = 0.01 (θ = asin 0.1) and at
  // cos θ = −0.99; c = 0 (θ = π/2) is where the series branch is refused.
  Rng rng;
  for (const double theta0 : {std::asin(0.1), kPi / 2, std::acos(-0.99)}) {
    for (const double d : {-1e-9, -1e-14, 0.0, 1e-14, 1e-9}) {
      const Vector3 w = (theta0 + d) * rng.unit_vector();
      EXPECT_MATRIX_NEAR(so3_log<double>(so3_exp<double>(w)), w, kLogTol) << "θ = " << theta0 + d;
    }
  }
}

TEST(So3Log, NearPi) {
  Rng rng;
  for (const double gap : {1e-3, 1e-5, 1e-7, 1e-9, 1e-12}) {
    for (int i = 0; i < 20; ++i) {
      const Vector3 a = rng.unit_vector();
      const Vector3 w = (kPi - gap) * a;
      EXPECT_MATRIX_NEAR(so3_log<double>(so3_exp<double>(w)), w, kNearPiTol)
          << "π − θ = " << gap;
      EXPECT_MATRIX_NEAR(so3_log<double>(Rng::rotation_about(a, kPi - gap)), w, kNearPiTol)
          << "π − θ = " << gap;
      EXPECT_NEAR(rotation_angle(so3_exp<double>(w)), kPi - gap, kNearPiTol);
    }
  }
}

TEST(So3Log, ExactlyPi) {
  // R = 2aaᵀ − I. log R = ±π a (both are logarithms); exp(log R) = R.
  Rng rng;
  std::vector<Vector3> axes = {Vector3::UnitX(), Vector3::UnitY(), Vector3::UnitZ(),
                               Vector3(1, 1, 0).normalized(), Vector3(1, 1, 1).normalized()};
  for (int i = 0; i < 20; ++i) axes.push_back(rng.unit_vector());
  for (const Vector3& a : axes) {
    const Matrix3 R = 2 * a * a.transpose() - Matrix3::Identity();
    const Vector3 w = so3_log<double>(R);
    EXPECT_NEAR(w.norm(), kPi, kNearPiTol) << "a = " << a.transpose();
    const double sign = w.dot(a) >= 0 ? 1.0 : -1.0;
    EXPECT_MATRIX_NEAR(w, Vector3(sign * kPi * a), kNearPiTol) << "a = " << a.transpose();
    EXPECT_MATRIX_NEAR(so3_exp<double>(w), R, kLogTol) << "a = " << a.transpose();
    EXPECT_LE(orthonormality_error(so3_exp<double>(w)), kOrthoTol);
  }
  // Coordinate axes: R is exact, so is the result.
  EXPECT_MATRIX_NEAR(so3_log<double>(Matrix3(Eigen::Vector3d(1, -1, -1).asDiagonal())),
                     Vector3(kPi, 0, 0), kNearPiTol);
}

TEST(So3Log, JetDerivativeIsInverseDexp) {
  // d/dδ log(exp(δ^) R0) at δ = 0 is J⁻¹(log R0) (right-trivialised dexp⁻¹
  // of SO(3)), computed by automatic differentiation through every branch of
  // so3_log: the series at R0 = I (where √ would give NaN), the closed form,
  // and the near-π axis branch.
  using J3 = test::Jet<3>;
  Rng rng;
  std::vector<Vector3> w0s = {Vector3::Zero(), 1e-9 * rng.unit_vector(), 0.05 * rng.unit_vector(),
                              1.0 * rng.unit_vector(), 2.9 * rng.unit_vector(),
                              3.1 * rng.unit_vector(), (kPi - 1e-5) * rng.unit_vector(),
                              (kPi - 1e-7) * rng.unit_vector(), (kPi - 1e-12) * rng.unit_vector()};
  for (int i = 0; i < 20; ++i) w0s.push_back(rng.uniform(0, kPi - 0.01) * rng.unit_vector());
  for (const Vector3& w0 : w0s) {
    const Matrix3T<J3> R0 = so3_exp<double>(w0).cast<J3>();
    const Vector3T<J3> delta = test::jet_seed<3>(Vector3::Zero());
    const Vector3T<J3> w = so3_log<J3>(Matrix3T<J3>(so3_exp<J3>(delta) * R0));
    EXPECT_MATRIX_NEAR(test::jet_values(w), w0, kNearPiTol) << "|ω0| = " << w0.norm();
    // J⁻¹ grows like 1/(2π − θ); the Jet derivative is as accurate as the
    // value of R's entries (≈ ε) relative to that.
    EXPECT_MATRIX_NEAR((test::jet_jacobian<3, 3>(w)), ExpMap::J_inv<double>(w0), kLogTol)
        << "|ω0| = " << w0.norm();
  }
}

TEST(So3Helpers, RotationAngleAndOrthonormalityError) {
  EXPECT_EQ(orthonormality_error(Matrix3::Identity()), 0.0);
  // diag(1, 1, 1 + d): RᵀR − I = diag(0, 0, 2d + d²).
  const double d = 1e-10;
  EXPECT_NEAR(orthonormality_error(Matrix3(Vector3(1, 1, 1 + d).asDiagonal())), 2 * d + d * d,
              kEps);
  Rng rng;
  for (int i = 0; i < kTrials; ++i) {
    const double theta = rng.uniform(0, kPi);
    EXPECT_NEAR(rotation_angle(Rng::rotation_about(rng.unit_vector(), theta)), theta, kLogTol);
  }
}

}  // namespace
}  // namespace liebeam
