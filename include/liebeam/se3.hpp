#pragma once
/// @file se3.hpp
/// The special Euclidean group SE(3) and its Lie algebra se(3).
///
/// Conventions (docs/design.md §1):
/// <pre>
///   pose   g = (R, r),   (R1, r1)(R2, r2) = (R1 R2, r1 + R1 r2)
///   twist  ξ = (ω, v) ∈ R⁶, ANGULAR PART FIRST
///   hat(ξ) = [[ω^, v], [0, 0]],   ω^ u = ω × u
///   Ad_g   = [[R, 0], [r^ R, R]],  ad_ξ = [[ω^, 0], [v^, ω^]],  Ad*_g = Ad_gᵀ
/// </pre>
/// @note manif and Sophus order twists (v, ω); compare with them only through
///       an explicit permutation.
///
/// Everything is templated on the scalar so that ceres::Jet flows through
/// (automatic differentiation of discrete Lagrangians).

#include <Eigen/Core>
#include <Eigen/Geometry>

namespace liebeam {

template <typename T> using Vector3T = Eigen::Matrix<T, 3, 1>;
template <typename T> using Matrix3T = Eigen::Matrix<T, 3, 3>;
template <typename T> using Vector6T = Eigen::Matrix<T, 6, 1>;
template <typename T> using Matrix6T = Eigen::Matrix<T, 6, 6>;

using Vector3 = Vector3T<double>;
using Matrix3 = Matrix3T<double>;
/// A twist, wrench or momentum: (angular, linear).
using Vector6 = Vector6T<double>;
using Matrix6 = Matrix6T<double>;

/// ω^ : the skew matrix with ω^ u = ω × u.
template <typename T>
Matrix3T<T> hat3(const Vector3T<T>& w) {
  Matrix3T<T> m;
  m << T(0), -w.z(), w.y(),  //
      w.z(), T(0), -w.x(),   //
      -w.y(), w.x(), T(0);
  return m;
}

/// (ω^)² = ω ωᵀ − |ω|² I, without the 3×3 product.
template <typename T>
Matrix3T<T> hat3_squared(const Vector3T<T>& w) {
  Matrix3T<T> m = w * w.transpose();
  m.diagonal().array() -= w.squaredNorm();
  return m;
}

/// Inverse of hat3 (reads the skew-symmetric part's entries).
template <typename T>
Vector3T<T> vee3(const Matrix3T<T>& m) {
  return Vector3T<T>(m(2, 1), m(0, 2), m(1, 0));
}

/// Angular part ω of a twist ξ = (ω, v) (also of a wrench or momentum,
/// and of any 6-vector in (angular, linear) order: 𝕁, ℂ, row scales).
template <typename Derived>
auto angular(const Eigen::MatrixBase<Derived>& xi) {
  return xi.template head<3>();
}
/// Linear part v of a twist ξ = (ω, v).
template <typename Derived>
auto linear(const Eigen::MatrixBase<Derived>& xi) {
  return xi.template tail<3>();
}
/// The same, writable: angular(xi) = w, linear(xi).setZero().
template <typename Derived>
auto angular(Eigen::MatrixBase<Derived>& xi) {
  return xi.template head<3>();
}
template <typename Derived>
auto linear(Eigen::MatrixBase<Derived>& xi) {
  return xi.template tail<3>();
}

/// Builds (ω, v).
template <typename T>
Vector6T<T> twist(const Vector3T<T>& w, const Vector3T<T>& v) {
  Vector6T<T> xi;
  xi << w, v;
  return xi;
}

/// hat(ξ) ∈ se(3) as a 4×4 matrix.
template <typename T>
Eigen::Matrix<T, 4, 4> hat6(const Vector6T<T>& xi) {
  Eigen::Matrix<T, 4, 4> m = Eigen::Matrix<T, 4, 4>::Zero();
  m.template topLeftCorner<3, 3>() = hat3<T>(angular(xi));
  m.template topRightCorner<3, 1>() = linear(xi);
  return m;
}

/// Inverse of hat6.
template <typename T>
Vector6T<T> vee6(const Eigen::Matrix<T, 4, 4>& m) {
  return twist<T>(vee3<T>(m.template topLeftCorner<3, 3>()),
                  m.template topRightCorner<3, 1>());
}

/// ad_ξ = [[ω^, 0], [v^, ω^]]: ad_ξ η = [ξ, η].
template <typename T>
Matrix6T<T> ad(const Vector6T<T>& xi) {
  Matrix6T<T> m = Matrix6T<T>::Zero();
  const Matrix3T<T> wh = hat3<T>(angular(xi));
  m.template topLeftCorner<3, 3>() = wh;
  m.template bottomRightCorner<3, 3>() = wh;
  m.template bottomLeftCorner<3, 3>() = hat3<T>(linear(xi));
  return m;
}

/// A pose g = (R, r) ∈ SE(3): rotation R ∈ SO(3), position r ∈ R³.
template <typename T>
struct Se3T {
  Matrix3T<T> R = Matrix3T<T>::Identity();
  Vector3T<T> r = Vector3T<T>::Zero();

  Se3T() = default;
  Se3T(const Matrix3T<T>& rotation, const Vector3T<T>& position)
      : R(rotation), r(position) {}

  static Se3T Identity() { return Se3T(); }

  /// Converts the scalar type (double → Jet, say).
  template <typename U>
  Se3T<U> cast() const {
    return Se3T<U>(R.template cast<U>(), r.template cast<U>());
  }

  /// g⁻¹ = (Rᵀ, −Rᵀ r).
  Se3T inverse() const { return Se3T(R.transpose(), -(R.transpose() * r)); }

  /// Group product (R1 R2, r1 + R1 r2).
  Se3T operator*(const Se3T& o) const { return Se3T(R * o.R, r + R * o.r); }

  /// Action on a point: g·p = R p + r.
  Vector3T<T> act(const Vector3T<T>& p) const { return R * p + r; }

  /// Ad_g = [[R, 0], [r^ R, R]].
  Matrix6T<T> Ad() const {
    Matrix6T<T> m = Matrix6T<T>::Zero();
    m.template topLeftCorner<3, 3>() = R;
    m.template bottomRightCorner<3, 3>() = R;
    m.template bottomLeftCorner<3, 3>() = hat3<T>(r) * R;
    return m;
  }

  /// Homogeneous 4×4 matrix.
  Eigen::Matrix<T, 4, 4> matrix() const {
    Eigen::Matrix<T, 4, 4> m = Eigen::Matrix<T, 4, 4>::Identity();
    m.template topLeftCorner<3, 3>() = R;
    m.template topRightCorner<3, 1>() = r;
    return m;
  }
};

using Se3 = Se3T<double>;

/// Ad*_{g⁻¹} μ = Ad_{g⁻¹}ᵀ μ = (R π + r × R p, R p) for μ = (π, p): maps a
/// body momentum (or wrench) to the spatial frame, about the origin.
template <typename T>
Vector6T<T> coadjoint_inverse(const Se3T<T>& g, const Vector6T<T>& mu) {
  const Vector3T<T> Rp = g.R * linear(mu);
  return twist<T>(g.R * angular(mu) + g.r.cross(Rp), Rp);
}

/// Ad*_g μ = Ad_gᵀ μ = (Rᵀ(π − r × p), Rᵀ p) for μ = (π, p) (spatial → body
/// for g the body pose).
template <typename T>
Vector6T<T> coadjoint(const Se3T<T>& g, const Vector6T<T>& mu) {
  const Vector3T<T> p = linear(mu);
  return twist<T>(g.R.transpose() * (angular(mu) - g.r.cross(p)), g.R.transpose() * p);
}

/// Rotation vector θ a of R (inverse of Rodrigues), robust near 0 and π.
/// For |θ| < ~1e-2 it uses the series θ/sin θ = asin(s)/s in s² = sin²θ
/// (no square root, so automatic differentiation at R = I is exact).
template <typename T>
Vector3T<T> so3_log(const Matrix3T<T>& R);

/// Rodrigues: exp(ω^) ∈ SO(3).
template <typename T>
Matrix3T<T> so3_exp(const Vector3T<T>& w);

/// Rotation angle |θ| ∈ [0, π] of R.
inline double rotation_angle(const Matrix3& R);

/// ‖RᵀR − I‖_max: how far R is from orthonormal.
inline double orthonormality_error(const Matrix3& R);

}  // namespace liebeam

#include "liebeam/detail/se3_impl.hpp"
