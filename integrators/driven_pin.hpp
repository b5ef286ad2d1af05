#pragma once
/// @file driven_pin.hpp
/// A pinned node whose position is prescribed, shared by the coupled schemes
/// (implicit_scheme.cpp, energy_momentum_scheme.cpp; internal, not installed).
///
/// The node's unknown x = (ω, v) is restricted to x = (ω, v(ω)) such that
/// τ(h x) translates it by d = Rᵀ(r_target − r) (in its body frame):
/// <pre>
///   h v(ω) = translation_inverse(h ω, d),  Cayley (I − hω^/2) d,  exp J(hω)⁻¹ d,
/// </pre>
/// h the step scale of x: Δt for the implicit scheme's body twist ξ, 1 for
/// the energy–momentum scheme's increment ζ = Δt ξ ((3.13) in its header).
/// The solvers' tangent coordinate is ω; a residual's x-Jacobian is chained
/// with [I; ∂v/∂ω] (coupled_newton.hpp, driven_pin_columns).

#include <type_traits>

#include <Eigen/Core>

#include "liebeam/retraction.hpp"
#include "liebeam/se3.hpp"

namespace liebeam::detail {

/// x_v with τ(x_ω, x_v).r = d: Cayley (I − x_ω^/2) d, exp J(x_ω)⁻¹ d.
template <typename Map, typename T>
Vector3T<T> translation_inverse(const Vector3T<T>& x_w, const Vector3& d) {
  const Vector3T<T> dt = d.cast<T>();
  if constexpr (std::is_same_v<Map, CayleyMap>) {
    return dt - x_w.cross(dt) / T(2);
  } else {
    return ExpMap::J_inv<T>(x_w) * dt;
  }
}

/// ∂x_v/∂x_ω of translation_inverse at fixed d:
/// <pre>
///   Cayley  ½ d^,     exp  ½ d^ − c((x_ω×d)^ + x_ω^ d^) + 2c' (x_ω×(x_ω×d)) x_ωᵀ
/// </pre>
/// (J⁻¹ = I − ½x_ω^ + c x_ω^², c = so3_dinv_coefficient, c' = dc/dθ²).
template <typename Map>
Matrix3 translation_inverse_jacobian(const Vector3& x_w, const Vector3& d) {
  const Matrix3 D = hat3<double>(d);
  if constexpr (std::is_same_v<Map, CayleyMap>) {
    return 0.5 * D;
  } else {
    const double theta2 = x_w.squaredNorm();
    const auto k = so3_coefficients(theta2);
    const double c = so3_dinv_coefficient(theta2);
    const double dc = so3_coefficient_derivatives(theta2, k).d;
    const Vector3 wd = x_w.cross(d);
    return 0.5 * D - c * (hat3<double>(wd) + hat3<double>(x_w) * D) +
           (2 * dc) * x_w.cross(wd) * x_w.transpose();
  }
}

/// (ω, v(ω)) of the file comment.
template <typename Map>
Vector6 driven_pin_unknown(const Vector3& w, const Vector3& d, double h) {
  return twist<double>(w, Vector3(translation_inverse<Map, double>(Vector3(h * w), d) / h));
}

}  // namespace liebeam::detail
