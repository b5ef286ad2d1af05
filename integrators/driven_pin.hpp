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
/// The manifold's tangent is ω; Ceres chains the residual's x-Jacobian with
/// [I; ∂v/∂ω].

#include <ceres/jet.h>
#include <ceres/manifold.h>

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

/// (ω, v(ω)) of the file comment.
template <typename Map>
Vector6 driven_pin_unknown(const Vector3& w, const Vector3& d, double h) {
  return twist<double>(w, Vector3(translation_inverse<Map, double>(Vector3(h * w), d) / h));
}

/// The manifold x = (ω, v(ω)). `d` points at the scheme's per-step d of this
/// node (read at every call; the scheme keeps it at a fixed address).
template <typename Map>
class DrivenPinManifold final : public ceres::Manifold {
 public:
  DrivenPinManifold(const Vector3* d, double h) : d_(d), h_(h) {}
  int AmbientSize() const override { return 6; }
  int TangentSize() const override { return 3; }
  bool Plus(const double* x, const double* delta, double* x_plus_delta) const override {
    Eigen::Map<Vector6> out(x_plus_delta);
    out = driven_pin_unknown<Map>(
        Vector3(Eigen::Map<const Vector3>(x) + Eigen::Map<const Vector3>(delta)), *d_, h_);
    return true;
  }
  bool PlusJacobian(const double* x, double* jacobian) const override {
    using Jet3 = ceres::Jet<double, 3>;
    Vector3T<Jet3> w;
    for (int i = 0; i < 3; ++i) w[i] = Jet3(h_ * x[i], i);
    const Vector3T<Jet3> v = translation_inverse<Map, Jet3>(w, *d_);
    Eigen::Map<Eigen::Matrix<double, 6, 3, Eigen::RowMajor>> J(jacobian);
    J.topRows<3>().setIdentity();
    for (int i = 0; i < 3; ++i) J.row(3 + i) = v[i].v.transpose();  // ∂(hv)/∂(hω) = ∂v/∂ω
    return true;
  }
  bool RightMultiplyByPlusJacobian(const double* x, const int num_rows, const double* ambient_matrix,
                                   double* tangent_matrix) const override {
    Eigen::Matrix<double, 6, 3, Eigen::RowMajor> J;
    PlusJacobian(x, J.data());
    using RowMajor = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
    Eigen::Map<const RowMajor> A(ambient_matrix, num_rows, 6);
    Eigen::Map<RowMajor> T(tangent_matrix, num_rows, 3);
    T = A * J;
    return true;
  }
  bool Minus(const double* y, const double* x, double* y_minus_x) const override {
    Eigen::Map<Vector3> out(y_minus_x);
    out = Eigen::Map<const Vector3>(y) - Eigen::Map<const Vector3>(x);
    return true;
  }
  bool MinusJacobian(const double*, double* jacobian) const override {
    Eigen::Map<Eigen::Matrix<double, 3, 6, Eigen::RowMajor>> J(jacobian);
    J.setZero();
    J.leftCols<3>().setIdentity();
    return true;
  }

 private:
  const Vector3* d_;
  double h_;
};

}  // namespace liebeam::detail
