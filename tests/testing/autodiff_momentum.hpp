#pragma once
// f(ξ) = dτ⁻¹_{Δtξ}ᵀ 𝕁 ξ and ∂f/∂ξ by automatic differentiation (ceres::Jet):
// the reference the hand-derived Jacobians of the explicit scheme's node
// equation (2.2) are tested against (exp_jacobian_test.cpp). Lives on the test
// side so that the library's explicit scheme needs no Jet.

#include <ceres/jet.h>

#include "liebeam/retraction.hpp"

namespace liebeam::testing {

/// f(ξ) = dτ⁻¹_{Δtξ}ᵀ𝕁ξ through Map::dtau_inv_transpose_times on a 6-Jet, and
/// ∂f/∂ξ in *J when non-null (the value alone is the double evaluation).
template <typename Map>
Vector6 autodiff_momentum(const Vector6& xi, const Vector6& inertia, double dt, Matrix6* J) {
  if (!J) return Map::dtau_inv_transpose_times(Vector6(dt * xi), Vector6(inertia.cwiseProduct(xi)));
  using Jet = ceres::Jet<double, 6>;
  Vector6T<Jet> xj;
  for (int i = 0; i < 6; ++i) xj[i] = Jet(xi[i], i);
  const Vector6T<Jet> x = Jet(dt) * xj;
  const Vector6T<Jet> m = inertia.cast<Jet>().cwiseProduct(xj);
  const Vector6T<Jet> f = Map::dtau_inv_transpose_times(x, m);
  Vector6 out;
  for (int i = 0; i < 6; ++i) {
    out[i] = f[i].a;
    J->row(i) = f[i].v.transpose();
  }
  return out;
}

}  // namespace liebeam::testing
