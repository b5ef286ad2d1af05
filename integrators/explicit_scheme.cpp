// Explicit-in-strain Lie-group variational integrator: the discrete
// Euler–Poincaré equations (2.1)–(2.2) of explicit_scheme.hpp.

#include "integrators/explicit_scheme.hpp"

#include <ceres/tiny_solver.h>

#include "integrators/driven_pin.hpp"
#include "integrators/load_work.hpp"

#include <chrono>
#include <cmath>
#include <sstream>

namespace liebeam {

// ---------------------------------------------------------------------------
// f(ξ) = dτ⁻¹_{Δtξ}ᵀ 𝕁 ξ and ∂f/∂ξ.

namespace {

/// Cayley, by hand: with x = Δt ξ = (ω, v) and m = 𝕁ξ = (m_ω, m_v),
/// <pre>
///   ∂f/∂ξ = dcay⁻¹_xᵀ 𝕁 + Δt ∂_x(dcay⁻¹_xᵀ m)|_m,
///   ∂top/∂ω = −½ m_ω^ + ¼(ω m_ωᵀ + (ω·m_ω) I) − ¼ v^ m_v^,
///   ∂top/∂v = −½ m_v^ − ¼ (ω×m_v)^,   ∂bot/∂ω = −½ m_v^,   ∂bot/∂v = 0.
/// </pre>
Vector6 cayley_momentum(const Vector6& xi, const Vector6& inertia, double dt, Matrix6* J) {
  const Vector6 x = dt * xi;
  const Vector6 m = inertia.cwiseProduct(xi);
  const Vector6 f = CayleyMap::dtau_inv_transpose_times<double>(x, m);
  if (J) {
    const Vector3 w = angular(x), v = linear(x);
    const Vector3 mw = angular(m), mv = linear(m);
    const Matrix3 I = Matrix3::Identity();
    Matrix6 dx;
    dx.topLeftCorner<3, 3>() = -0.5 * hat3<double>(mw) + 0.25 * (w * mw.transpose() + w.dot(mw) * I) -
                               0.25 * hat3<double>(v) * hat3<double>(mv);
    dx.topRightCorner<3, 3>() = -0.5 * hat3<double>(mv) - 0.25 * hat3<double>(Vector3(w.cross(mv)));
    dx.bottomLeftCorner<3, 3>() = -0.5 * hat3<double>(mv);
    dx.bottomRightCorner<3, 3>().setZero();
    *J = CayleyMap::dtau_inv<double>(x).transpose() * inertia.asDiagonal();
    *J += dt * dx;
  }
  return f;
}

/// Exponential map, by hand. With x = Δt ξ = (ω, v), m = 𝕁ξ, W = ω^, V = v^,
/// A = a^ and the cross-product form of ExpMap::dtau_inv_transpose_times,
/// <pre>
///   a = J⁻ᵀ m_v,  u = m_ω − Qᵀa,  f = (J⁻ᵀ u, a),  J⁻ᵀ = I + ½W + d W²,
///   ∂_ω(J⁻ᵀu)|_u = −½û − d((ω×u)^ + W û) + 2d' (ω×(ω×u)) ωᵀ       (primes: d/dθ²)
///   ∂_x(Qᵀa)|_a: every chain X₁⋯X_n a (X ∈ {W, V}) differentiates, in the
///     factor X_i, to −X₁⋯X_{i−1} (X_{i+1}⋯X_n a)^, plus 2(c'S₁ + q₂'S₂ + q₃'S₃) ωᵀ,
///     S_i the three cross-product groups of Qᵀa;
///   ∂f/∂ξ = dexp⁻¹_xᵀ 𝕁 + Δt [[∂_ω(J⁻ᵀu) − J⁻ᵀ(∂_ω(Qᵀa) + Qᵀ ∂_ω a), −J⁻ᵀ ∂_v(Qᵀa)],
///                              [∂_ω(J⁻ᵀm_v), 0]].
/// </pre>
/// The value is ExpMap::dtau_inv_transpose_times itself (bit-identical with
/// and without J).
Vector6 exp_momentum(const Vector6& xi, const Vector6& inertia, double dt, Matrix6* J) {
  const Vector6 x = dt * xi;
  const Vector6 m = inertia.cwiseProduct(xi);
  const Vector6 f = ExpMap::dtau_inv_transpose_times<double>(x, m);
  if (!J) return f;
  const Vector3 w = angular(x), v = linear(x);
  const Vector3 mw = angular(m), mv = linear(m);
  const double theta2 = w.squaredNorm();
  const auto k = detail::so3_coefficients(theta2);
  const double d = detail::so3_dinv_coefficient(theta2);
  const auto dk = detail::so3_coefficient_derivatives(theta2, k);
  const Matrix3 I = Matrix3::Identity();
  const Matrix3 W = hat3<double>(w), V = hat3<double>(v);
  const Matrix3 WW = W * W;
  const Matrix3 JiT = I + 0.5 * W + d * WW;  // J⁻ᵀ
  // ∂_ω(J⁻ᵀu) at fixed u.
  auto dJiT = [&](const Vector3& u) -> Matrix3 {
    const Vector3 wu = w.cross(u);
    const Matrix3 U = hat3<double>(u);
    return -0.5 * U - d * (hat3<double>(wu) + W * U) + (2 * dk.d) * w.cross(wu) * w.transpose();
  };
  const Vector3 a = linear(f);
  const Vector3 Wa = w.cross(a), Va = v.cross(a);
  const Vector3 VWa = v.cross(Wa), WVa = w.cross(Va), WWa = w.cross(Wa);
  const Vector3 WVWa = w.cross(VWa), VWWa = v.cross(WWa), WWVa = w.cross(WVa);
  const Vector3 S1 = VWa + WVa - WVWa;
  const Vector3 S2 = 3 * WVWa - VWWa - WWVa;
  const Vector3 S3 = w.cross(WVWa) + w.cross(VWWa);
  const Vector3 QTa = -0.5 * Va + k.c * S1 + k.q2 * S2 + k.q3 * S3;
  // Qᵀ = −½V + c(VW + WV − WVW) + q₂(3WVW − VWW − WWV) + q₃(WWVW + WVWW).
  const Matrix3 VW = V * W, WV = W * V;
  const Matrix3 WVW = WV * W;
  const Matrix3 QT = -0.5 * V + k.c * (VW + WV - WVW) + k.q2 * (3 * WVW - VW * W - W * WV) +
                     k.q3 * (W * WVW + WVW * W);
  const Matrix3 A = hat3<double>(a), hWa = hat3<double>(Wa), hVa = hat3<double>(Va);
  const Matrix3 hVWa = hat3<double>(VWa), hWWa = hat3<double>(WWa);
  const Matrix3 VA = V * A, WA = W * A, VhWa = V * hWa, VWA = V * WA;
  // ∂_ω(Qᵀa) and ∂_v(Qᵀa) at fixed a, the terms with a leading W factored out.
  Matrix3 Dw = -k.c * (VA + hVa - hVWa) +
               k.q2 * (-3 * hVWa + VhWa + VWA + hat3<double>(WVa)) -
               k.q3 * (hat3<double>(WVWa) + hat3<double>(VWWa)) +
               W * Matrix3((k.c - 3 * k.q2) * VA + k.q2 * hVa -
                           k.q3 * (hVWa + W * VA + VhWa + VWA)) +
               2 * (dk.c * S1 + dk.q2 * S2 + dk.q3 * S3) * w.transpose();
  const Matrix3 Dv = 0.5 * A - k.c * hWa + k.q2 * hWWa +
                     W * Matrix3(-k.c * A + (k.c - 3 * k.q2) * hWa + k.q2 * WA -
                                 k.q3 * (W * hWa + hWWa));
  const Matrix3 da_w = dJiT(mv);
  Dw += QT * da_w;
  const Vector3 u = mw - QTa;
  const Vector3 Iw = angular(inertia), Iv = linear(inertia);
  J->topLeftCorner<3, 3>() = JiT * Iw.asDiagonal() + dt * (dJiT(u) - JiT * Dw);
  J->topRightCorner<3, 3>() = -(JiT * (QT * JiT * Iv.asDiagonal() + dt * Dv));
  J->bottomLeftCorner<3, 3>() = dt * da_w;
  J->bottomRightCorner<3, 3>() = JiT * Iv.asDiagonal();
  return f;
}

}  // namespace

template <>
Vector6 ExplicitNodeEquation<CayleyMap>::momentum(const Vector6& xi, const Vector6& inertia,
                                                  double dt, Matrix6* J) {
  return cayley_momentum(xi, inertia, dt, J);
}

template <>
Vector6 ExplicitNodeEquation<ExpMap>::momentum(const Vector6& xi, const Vector6& inertia,
                                               double dt, Matrix6* J) {
  return exp_momentum(xi, inertia, dt, J);
}

// ---------------------------------------------------------------------------
// Node equations as TinySolver functions. Residuals are scaled to the
// kinetic-energy norm relative to the right-hand side,
//   r̃ = 𝕁^{−½} (f(ξ) − p) / ‖p‖_{𝕁⁻¹},
// so that one tolerance serves angular and linear rows alike.

namespace {

template <typename Map>
struct FreeNodeFunction {
  using Scalar = double;
  enum { NUM_RESIDUALS = 6, NUM_PARAMETERS = 6 };
  Vector6 p, inertia, inv_sqrt_inertia;
  double dt = 0, inv_scale = 0;
  double damping = 0;  ///< ½cΔt of (2.4): f(ξ) + ½cΔt 𝕁ξ

  bool operator()(const double* xi_in, double* res, double* jac) const {
    const Eigen::Map<const Vector6> xi(xi_in);
    Matrix6 J;
    Vector6 f = ExplicitNodeEquation<Map>::momentum(xi, inertia, dt, jac ? &J : nullptr);
    if (damping != 0) f += damping * inertia.cwiseProduct(xi);
    Eigen::Map<Vector6> r(res);
    r = inv_scale * inv_sqrt_inertia.cwiseProduct(f - p);
    if (jac) {
      if (damping != 0) J.diagonal() += damping * inertia;
      Eigen::Map<Matrix6> jm(jac);
      jm = inv_scale * inv_sqrt_inertia.asDiagonal() * J;
    }
    return true;
  }
};

/// Pinned node: ξ = (ω, 0), the three rotational rows.
template <typename Map>
struct PinnedNodeFunction {
  using Scalar = double;
  enum { NUM_RESIDUALS = 3, NUM_PARAMETERS = 3 };
  Vector3 p, inv_sqrt_inertia;
  Vector6 inertia;
  double dt = 0, inv_scale = 0;
  double damping = 0;  ///< ½cΔt of (2.4)

  bool operator()(const double* w_in, double* res, double* jac) const {
    Vector6 xi = Vector6::Zero();
    angular(xi) = Eigen::Map<const Vector3>(w_in);
    Matrix6 J;
    Vector6 f = ExplicitNodeEquation<Map>::momentum(xi, inertia, dt, jac ? &J : nullptr);
    if (damping != 0) f += damping * inertia.cwiseProduct(xi);
    Eigen::Map<Vector3> r(res);
    r = inv_scale * inv_sqrt_inertia.cwiseProduct(angular(f) - p);
    if (jac) {
      if (damping != 0) J.diagonal() += damping * inertia;
      Eigen::Map<Matrix3> jm(jac);
      jm = inv_scale * inv_sqrt_inertia.asDiagonal() * J.topLeftCorner<3, 3>();
    }
    return true;
  }
};

/// The linear part v(ω) of a driven pin's twist: with x = Δt(ω, v), the step
/// τ(x) must translate by t (body frame), whatever its rotation τ(Δtω, 0)_R,
/// so Δt v = translation_inverse(Δtω, t) (driven_pin.hpp; the rotational
/// part of τ⁻¹ depends on R only, for both maps). Returns v and, if dv
/// non-null, ∂v/∂ω = ∂(Δt v)/∂(Δt ω).
template <typename Map>
Vector3 driven_pin_velocity(const Vector3& w, const Vector3& t, double dt, Matrix3* dv) {
  const Vector3 x_w = dt * w;
  if (dv) *dv = detail::translation_inverse_jacobian<Map>(x_w, t);
  return detail::translation_inverse<Map, double>(x_w, t) / dt;
}

/// Driven pin: ξ = (ω, v(ω)), the three rotational rows of (2.2).
template <typename Map>
struct DrivenPinFunction {
  using Scalar = double;
  enum { NUM_RESIDUALS = 3, NUM_PARAMETERS = 3 };
  Vector3 p, inv_sqrt_inertia, translation;
  Vector6 inertia;
  double dt = 0, inv_scale = 0, damping = 0;

  bool operator()(const double* w_in, double* res, double* jac) const {
    const Vector3 w = Eigen::Map<const Vector3>(w_in);
    Matrix3 dv;
    const Vector6 xi = twist<double>(w, driven_pin_velocity<Map>(w, translation, dt, jac ? &dv : nullptr));
    Matrix6 J;
    Vector6 f = ExplicitNodeEquation<Map>::momentum(xi, inertia, dt, jac ? &J : nullptr);
    if (damping != 0) f += damping * inertia.cwiseProduct(xi);
    Eigen::Map<Vector3> r(res);
    r = inv_scale * inv_sqrt_inertia.cwiseProduct(angular(f) - p);
    if (jac) {
      if (damping != 0) J.diagonal() += damping * inertia;
      Eigen::Map<Matrix3> jm(jac);
      jm = inv_scale * inv_sqrt_inertia.asDiagonal() *
           (J.topLeftCorner<3, 3>() + J.topRightCorner<3, 3>() * dv);
    }
    return true;
  }
};

/// Runs TinySolver as a Newton method (huge trust region) that stops on the
/// scaled residual only: Ceres's default tolerances stop far above round-off.
template <typename Function, typename Params>
bool newton_solve(const Function& f, Params* x, double tolerance, int max_iterations,
                  int* iterations, double* residual) {
  ceres::TinySolver<Function> solver;
  solver.options.max_num_iterations = max_iterations + 1;  // TinySolver counts from 1
  solver.options.gradient_tolerance = 0;
  solver.options.parameter_tolerance = 0;
  solver.options.function_tolerance = 0;
  solver.options.cost_threshold = 0.5 * tolerance * tolerance;
  solver.options.initial_trust_region_radius = 1e30;
  const auto& summary = solver.Solve(f, x);
  // TinySolver counts loop passes from 1 and exits a capped run one past the
  // last step taken: report the number of Newton steps.
  *iterations = std::min(summary.iterations, max_iterations);
  *residual = std::sqrt(2 * summary.final_cost);
  return x->allFinite() && *residual <= tolerance;
}

}  // namespace

// ---------------------------------------------------------------------------
// The native node solver (kNewton): Newton on the reduced rotational rows
// (2.5)–(2.8) of explicit_scheme.hpp, a 3×3 direct solve per iteration.

namespace {

/// x = A⁻¹b by cofactors: the rows of A⁻¹ are the cross products of A's
/// columns over det A (no pivoting needed for the well-conditioned Newton
/// matrices here, ≈ 𝕁_ω + O(Δt); a singular A gives a non-finite step, which
/// fails the node like any non-converged solve).
Vector3 solve3(const Matrix3& A, const Vector3& b) {
  const Vector3 c0 = A.col(1).cross(A.col(2));
  const Vector3 c1 = A.col(2).cross(A.col(0));
  const Vector3 c2 = A.col(0).cross(A.col(1));
  return Vector3(c0.dot(b), c1.dot(b), c2.dot(b)) / A.col(0).dot(c0);
}

/// s I + h^ (every derivative below is this plus outer products).
inline Matrix3 hat_plus(const Vector3& h, double s) {
  Matrix3 m;  // entry by entry (the comma initializer does not inline well)
  m(0, 0) = s;
  m(1, 0) = h.z();
  m(2, 0) = -h.y();
  m(0, 1) = -h.z();
  m(1, 1) = s;
  m(2, 1) = h.x();
  m(0, 2) = h.y();
  m(1, 2) = -h.x();
  m(2, 2) = s;
  return m;
}

/// Constants of a node solve (the scheme's, referenced, not copied per node).
struct NodeConstants {
  const Vector6& inertia;      ///< diag 𝕁
  const Vector6& inv_inertia;  ///< diag 𝕁⁻¹
  double dt;
  double damping;    ///< ĉ = ½cΔt of (2.4)
  double inv_alpha;  ///< 1/α = 1/(1 + ĉ)
};

/// Cross-product form of dexp⁻¹_xᵀm (ExpMap::dtau_inv_transpose_times) from
/// precomputed coefficients, keeping what the Jacobian (2.8) reuses. W = x_ω^,
/// V = x_v^; with x×(y×z) = y(x·z) − z(x·y) and W²z = x_ω(x_ω·z) − θ²z every
/// chain of Qᵀa is a combination of a, x_ω, x_v, Wa, Va and x_v×x_ω, with
/// wa = x_ω·a, va = x_v·a, wv = x_ω·x_v, t = x_ω·(Va):
/// <pre>
///   Qᵀa = −½Va + c S₁ + q₂ S₂ + q₃ S₃,   J⁻ᵀu = u + ½x_ω×u + d W²u
///   S₁ = VWa + WVa − WVWa    = va x_ω + wa x_v − 2wv a + wv Wa
///   S₂ = 3WVWa − VWWa − WWVa = 2θ² Va − 3wv Wa − wa x_v×x_ω − t x_ω
///   S₃ = WWVWa + WVWWa       = 2wv(θ²a − wa x_ω)
/// </pre>
/// (WVWa = −wv Wa: x_ω·(x_ω×a) = 0). Three cross products instead of ten.
struct ExpCoTangent {
  Vector3 a, Wa, Va, vw, y;  ///< vw = x_v×x_ω
  double wa = 0, va = 0, wv = 0, t = 0;

  Vector6 evaluate(const Vector3& w, const Vector3& v, const detail::So3Coefficients<double>& k,
                   double d, const Vector3& m_w, const Vector3& m_v) {
    const double theta2 = w.squaredNorm();
    auto JinvT = [&](const Vector3& u) -> Vector3 {
      return u + w.cross(u) / 2 + d * (w.dot(u) * w - theta2 * u);
    };
    a = JinvT(m_v);
    Wa = w.cross(a);
    Va = v.cross(a);
    vw = v.cross(w);
    wa = w.dot(a);
    va = v.dot(a);
    wv = w.dot(v);
    t = w.dot(Va);
    // Qᵀa collected on a, x_ω, x_v, Wa, Va, x_v×x_ω.
    const Vector3 QTa = (2 * wv * (k.q3 * theta2 - k.c)) * a +
                        (k.c * va - k.q2 * t - 2 * k.q3 * wv * wa) * w + (k.c * wa) * v +
                        ((k.c - 3 * k.q2) * wv) * Wa + (2 * k.q2 * theta2 - 0.5) * Va -
                        (k.q2 * wa) * vw;
    y = m_w - QTa;
    Vector6 f;
    angular(f) = JinvT(y);
    linear(f) = a;
    return f;
  }
};

/// Qᵀz for a column z (the damped term of (2.8)).
Vector3 exp_qt_times(const Vector3& w, const Vector3& v, const detail::So3Coefficients<double>& k,
                     const Vector3& z) {
  const Vector3 Wz = w.cross(z), Vz = v.cross(z);
  const Vector3 VWz = v.cross(Wz), WVz = w.cross(Vz), WWz = w.cross(Wz);
  const Vector3 WVWz = w.cross(VWz), VWWz = v.cross(WWz), WWVz = w.cross(WVz);
  return -Vz / 2 + k.c * (VWz + WVz - WVWz) + k.q2 * (3 * WVWz - VWWz - WWVz) +
         k.q3 * (Vector3(w.cross(WVWz)) + Vector3(w.cross(VWWz)));
}

/// ∂_{x_ω}(J⁻ᵀu)|_u = −½u^ − d((x_ω×u)^ + x_ω^u^) + 2d'(x_ω×(x_ω×u))x_ωᵀ, with
/// x_ω^u^ = u x_ωᵀ − (x_ω·u)I.
Matrix3 exp_dJinvT(const Vector3& w, double d, double dd, const Vector3& u) {
  const double wu_dot = w.dot(u);
  Matrix3 m = hat_plus(Vector3(-0.5 * u - d * w.cross(u)), d * wu_dot);
  // x_ω×(x_ω×u) = (x_ω·u)x_ω − θ²u
  m.noalias() += (2 * dd * (wu_dot * w - w.squaredNorm() * u) - d * u) * w.transpose();
  return m;
}

/// dcay⁻¹_xᵀm in b = ½x_ω, u = ½x_v (halving is exact; CayleyMap::
/// dtau_inv_transpose_times with its two u terms in one), for the node solve
/// and the element stresses:
/// <pre>
///   (m_ω + b×m_ω + b(b·m_ω) + u×f_v, f_v),   f_v = m_v + b×m_v = m_v + bxm_v
/// </pre>
inline Vector6 cayley_co_tangent_half(const Vector3& b, const Vector3& u, const Vector3& mw,
                                      const Vector3& mv, const Vector3& bxmv) {
  const Vector3 fv = mv + bxmv;
  Vector6 f;
  angular(f) = mw + b.cross(mw) + b.dot(mw) * b + u.cross(fv);
  linear(f) = fv;
  return f;
}

/// (2.7), entry by entry: b^𝕁_ω − h m_ω^ + Δt b m_ωᵀ + (α𝕁_ω + h(b·m_ω))I − h²κ L K with
/// K = κ⁻¹C⁻¹m_v^ = α²m_v^ − α m_v bᵀ + α(b·m_v)I + b(b×m_v)ᵀ  (b^m_v^ = m_v bᵀ − (b·m_v)I)
/// and L = q^𝕁_v⁻¹ + ĉv^, q = p_v − ĉm_v, κ = 1/(α(α² + |b|²)); b = ½x_ω, m = 𝕁ξ,
/// v the linear velocity, bxmv = b×m_v.
Matrix3 cayley_reduced_jacobian(const Vector3& b, const Vector3& mw, const Vector3& mv,
                                const Vector3& bxmv, double kappa, const Vector3& v,
                                const Vector3& pv, const NodeConstants& c) {
  const double h = 0.5 * c.dt, alpha = 1 + c.damping, dt = c.dt;
  const double* I = c.inertia.data();
  const double* Ii = c.inv_inertia.data();
  const double hb = h * b.dot(mw);
  const double m0 = h * mw[0], m1 = h * mw[1], m2 = h * mw[2];
  Matrix3 J;
  J(0, 0) = alpha * I[0] + hb + dt * b[0] * mw[0];
  J(1, 0) = I[0] * b[2] - m2 + dt * b[1] * mw[0];
  J(2, 0) = -I[0] * b[1] + m1 + dt * b[2] * mw[0];
  J(0, 1) = -I[1] * b[2] + m2 + dt * b[0] * mw[1];
  J(1, 1) = alpha * I[1] + hb + dt * b[1] * mw[1];
  J(2, 1) = I[1] * b[0] - m0 + dt * b[2] * mw[1];
  J(0, 2) = I[2] * b[1] - m1 + dt * b[0] * mw[2];
  J(1, 2) = -I[2] * b[0] + m0 + dt * b[1] * mw[2];
  J(2, 2) = alpha * I[2] + hb + dt * b[2] * mw[2];
  const double a2 = alpha * alpha, s = alpha * b.dot(mv);
  const Vector3 n = a2 * mv, am = alpha * mv;
  Matrix3 K;
  K(0, 0) = s - am[0] * b[0] + b[0] * bxmv[0];
  K(1, 0) = n[2] - am[1] * b[0] + b[1] * bxmv[0];
  K(2, 0) = -n[1] - am[2] * b[0] + b[2] * bxmv[0];
  K(0, 1) = -n[2] - am[0] * b[1] + b[0] * bxmv[1];
  K(1, 1) = s - am[1] * b[1] + b[1] * bxmv[1];
  K(2, 1) = n[0] - am[2] * b[1] + b[2] * bxmv[1];
  K(0, 2) = n[1] - am[0] * b[2] + b[0] * bxmv[2];
  K(1, 2) = -n[0] - am[1] * b[2] + b[1] * bxmv[2];
  K(2, 2) = s - am[2] * b[2] + b[2] * bxmv[2];
  const Vector3 q = pv - c.damping * mv;
  Matrix3 L;  // q^𝕁_v⁻¹ (column j: q×e_j/𝕁_j) + ĉv^
  L.diagonal().setZero();
  L(1, 0) = q[2] * Ii[3];
  L(2, 0) = -q[1] * Ii[3];
  L(0, 1) = -q[2] * Ii[4];
  L(2, 1) = q[0] * Ii[4];
  L(0, 2) = q[1] * Ii[5];
  L(1, 2) = -q[0] * Ii[5];
  if (c.damping != 0) {
    const Vector3 cv = c.damping * v;
    L(1, 0) += cv[2];
    L(2, 0) -= cv[1];
    L(0, 1) -= cv[2];
    L(2, 1) += cv[0];
    L(0, 2) += cv[1];
    L(1, 2) -= cv[0];
  }
  J.noalias() -= (h * h * kappa) * L.lazyProduct(K);
  return J;
}

/// The free node of map Map reduced to ω: evaluate() at ω returns
/// ‖𝕁^{−½}(F − p)‖² with F the full six rows at ξ = (ω, v(ω)) and writes R(ω);
/// jacobian() is R' at the last evaluated ω; xi(), momentum() (f = F − ĉ𝕁ξ)
/// and step() = τ(Δtξ) are those of the last evaluated ω.
template <typename Map>
class ReducedNode;

template <>
class ReducedNode<CayleyMap> {
 public:
  ReducedNode(const Vector6& p, const NodeConstants& c) : p_(p), c_(c) {}

  /// With b = ½x_ω, u = ½x_v: (2.5) with γ = 0 gives m_v = C⁻¹p_v, then
  /// f = dcay⁻¹_xᵀm (cayley_co_tangent_half).
  double evaluate(const Vector3& w, Vector3* r) {
    const double alpha = 1 + c_.damping, h = 0.5 * c_.dt;
    const Vector3 pv = linear(p_);
    b_ = h * w;
    kappa_ = 1 / (alpha * (alpha * alpha + b_.squaredNorm()));
    // (2.5) with γ = 0: m_v = C⁻¹p_v, C = αI + b^.
    mv_ = kappa_ * (alpha * alpha * pv - alpha * b_.cross(pv) + b_.dot(pv) * b_);
    const Vector3 v = mv_.cwiseProduct(linear(c_.inv_inertia));
    u_ = h * v;
    mw_ = angular(c_.inertia).cwiseProduct(w);
    bxmv_ = b_.cross(mv_);  // kept for the Jacobian
    momentum_ = cayley_co_tangent_half(b_, u_, mw_, mv_, bxmv_);
    angular(xi_) = w;
    linear(xi_) = v;
    // Residual F − p, F = f + ĉ𝕁ξ (2.4).
    const Vector3 rw = angular(momentum_) + c_.damping * mw_ - angular(p_);
    const Vector3 rv = linear(momentum_) + c_.damping * mv_ - pv;
    *r = rw;
    return rw.cwiseAbs2().dot(angular(c_.inv_inertia)) +
           rv.cwiseAbs2().dot(linear(c_.inv_inertia));
  }

  /// (2.7) at this evaluation (cayley_reduced_jacobian).
  Matrix3 jacobian() const {
    return cayley_reduced_jacobian(b_, mw_, mv_, bxmv_, kappa_, linear(xi_), linear(p_), c_);
  }

  /// Exact and cheap: Newton needs no other.
  Matrix3 approximate_jacobian() const { return jacobian(); }

  const Vector6& xi() const { return xi_; }
  const Vector6& momentum() const { return momentum_; }

  /// cay(Δtξ) = (I + k(X + ½X²), (I − X/2)⁻¹x_v) with X = 2b^, k = 1/(1 + |b|²):
  /// R = I + 2k(b^ + b^²), b^² = bbᵀ − |b|²I, translation 2(u + k(b×u + b×(b×u))).
  /// CayleyMap::tau in the b, u this node already has (the same values: only
  /// powers of two differ), without forming Δtξ again: 50 instructions less
  /// per node-step (callgrind at N = 64: 2102 against 2166).
  Se3 step() const {
    const double bb = b_.squaredNorm(), k = 1 / (1 + bb), k2 = 2 * k;
    const Vector3 kb = k2 * b_;
    Matrix3 R = hat_plus(kb, 1 - k2 * bb);
    for (int j = 0; j < 3; ++j)
      for (int i = 0; i < 3; ++i) R(i, j) += kb[i] * b_[j];  // 2k bbᵀ
    const Vector3 bu = b_.cross(u_);
    return Se3(R, 2 * (u_ + k * (bu + b_.cross(bu))));
  }

 private:
  Vector6 p_;
  const NodeConstants& c_;
  Vector3 b_, u_, mv_, mw_, bxmv_;
  double kappa_ = 0;
  Vector6 xi_, momentum_;
};

template <>
class ReducedNode<ExpMap> {
 public:
  ReducedNode(const Vector6& p, const NodeConstants& c) : p_(p), c_(c) {}

  double evaluate(const Vector3& w, Vector3* r) {
    const double alpha = 1 + c_.damping;
    xw_ = c_.dt * w;
    theta2_ = xw_.squaredNorm();
    k_ = detail::so3_coefficients(theta2_);
    d_ = detail::so3_dinv_coefficient(theta2_);
    // (2.5) with γ = d.
    const double g = alpha - d_ * theta2_, inv_D = 1 / (g * g + 0.25 * theta2_);
    a0_ = c_.inv_alpha;
    a1_ = -0.5 * inv_D;
    a2_ = (0.25 - d_ * g) * inv_D * a0_;  // one division (1/α is the scheme's)
    const Vector3 pv = linear(p_), wp = xw_.cross(pv);
    mv_ = a0_ * pv + a1_ * wp + a2_ * xw_.cross(wp);
    const Vector3 v = mv_.cwiseProduct(linear(c_.inv_inertia));
    angular(xi_) = w;
    linear(xi_) = v;
    xv_ = c_.dt * v;
    const Vector3 mw = angular(c_.inertia).cwiseProduct(w);
    momentum_ = ct_.evaluate(xw_, xv_, k_, d_, mw, mv_);
    // Residual F − p, F = f + ĉ𝕁ξ (2.4).
    const Vector3 rw = angular(momentum_) + c_.damping * mw - angular(p_);
    const Vector3 rv = linear(momentum_) + c_.damping * mv_ - pv;
    *r = rw;
    return rw.cwiseAbs2().dot(angular(c_.inv_inertia)) +
           rv.cwiseAbs2().dot(linear(c_.inv_inertia));
  }

  /// (2.8). In the terms of ExpCoTangent (a the kept J⁻ᵀm_v, wa, va, wv, t):
  /// <pre>
  ///   D_ω = H^ + σI + e₁x_vᵀ + e₂x_ωᵀ,   D_v = ((½ − q₂θ²)a − c Wa)^ + c wa I + e₁x_ωᵀ
  ///   e₁ = (2q₃θ² − c)a + (c − 2q₂)Wa − 2q₃ wa x_ω,   σ = c va − 2q₃ wv wa,
  ///   e₂ = 2q₂Va + 2q₃ wv a + 2(c'S₁ + q₂'S₂ + q₃'S₃),
  ///   H  = (q₃θ² − c)Va − q₃t x_ω − (c − 2q₂)wv a + q₃wv Wa − q₃wa x_v×x_ω
  /// </pre>
  /// (the chain rule of exp_momentum's ∂_x(Qᵀa) with every chain reduced as in
  /// ExpCoTangent).
  Matrix3 jacobian() const {
    const Vector3& w = xw_;
    const Vector3& v = xv_;
    const double dt = c_.dt, th2 = theta2_;
    const auto& k = k_;
    const auto dk = detail::so3_coefficient_derivatives(theta2_, k);
    const ExpCoTangent& t = ct_;
    const Vector3& a = t.a;
    const double wa = t.wa, va = t.va, wv = t.wv;
    const Vector3 S1 = va * w + wa * v - (2 * wv) * a + wv * t.Wa;
    const Vector3 S2 = (2 * th2) * t.Va - (3 * wv) * t.Wa - wa * t.vw - t.t * w;
    const Vector3 S3 = (2 * wv) * (th2 * a - wa * w);
    const Vector3 e1 =
        (2 * k.q3 * th2 - k.c) * a + (k.c - 2 * k.q2) * t.Wa - (2 * k.q3 * wa) * w;
    const Vector3 e2 = (2 * k.q2) * t.Va + (2 * k.q3 * wv) * a +
                       2 * (dk.c * S1 + dk.q2 * S2 + dk.q3 * S3);
    const Vector3 H = (k.q3 * th2 - k.c) * t.Va - (k.q3 * t.t) * w - ((k.c - 2 * k.q2) * wv) * a +
                      (k.q3 * wv) * t.Wa - (k.q3 * wa) * t.vw;
    Matrix3 Dw = hat_plus(H, k.c * va - 2 * k.q3 * wv * wa);
    Dw.noalias() += e1 * v.transpose();
    Dw.noalias() += e2 * w.transpose();
    Matrix3 Dv = hat_plus(Vector3((0.5 - k.q2 * th2) * a - k.c * t.Wa), k.c * wa);
    Dv.noalias() += e1 * w.transpose();
    // G_m = 𝕁_v G = −Δt (αI + ½W + dW²)⁻¹ ∂_{x_ω}(J⁻ᵀm_v), the inverse of (2.5) as
    // (a₀ − a₂θ²)I + a₁W + a₂x_ωx_ωᵀ.
    Matrix3 Pinv = hat_plus(Vector3(a1_ * w), a0_ - a2_ * theta2_);
    Pinv.noalias() += a2_ * w * w.transpose();
    const Matrix3 Gm = -dt * Pinv.lazyProduct(exp_dJinvT(w, d_, dk.d, mv_));
    Matrix3 inner = -dt * Dw;
    const Matrix3 G = linear(c_.inv_inertia).asDiagonal() * Gm;
    inner.noalias() -= dt * Dv.lazyProduct(G);
    inner.diagonal() += angular(c_.inertia);
    if (c_.damping != 0)
      for (int j = 0; j < 3; ++j)
        inner.col(j) += c_.damping * exp_qt_times(w, v, k, Vector3(Gm.col(j)));
    // J⁻ᵀ = (1 − dθ²)I + ½W + d x_ωx_ωᵀ.
    Matrix3 JiT = hat_plus(Vector3(0.5 * w), 1 - d_ * theta2_);
    JiT.noalias() += d_ * w * w.transpose();
    Matrix3 J = dt * exp_dJinvT(w, d_, dk.d, t.y);
    J.noalias() += JiT.lazyProduct(inner);
    J.diagonal() += c_.damping * angular(c_.inertia);
    return J;
  }

  /// The Cayley node's R' (2.7) at this evaluation's ω, m_v and q: both maps
  /// have dτ⁻¹_x = I − ½ad_x + O(|x|²), so it is R' (2.8) to O(|x|²) relative
  /// (a Newton step with it contracts the residual by that factor) at under
  /// a third of the cost.
  /// (κ = 1/α³ there: its |b|² is of the order dropped.)
  Matrix3 approximate_jacobian() const {
    const Vector3 b = 0.5 * xw_;
    const double kappa = c_.inv_alpha * c_.inv_alpha * c_.inv_alpha;
    const Vector3 mw = angular(c_.inertia).cwiseProduct(angular(xi_));
    return cayley_reduced_jacobian(b, mw, mv_, Vector3(b.cross(mv_)), kappa, linear(xi_),
                                   linear(p_), c_);
  }

  const Vector6& xi() const { return xi_; }
  const Vector6& momentum() const { return momentum_; }

  /// exp(x) = (I + aW + bW², J x_v), J x_v = x_v + b x_ω×x_v + c x_ω×(x_ω×x_v),
  /// with the coefficients of the last evaluation (x_ω is the same).
  Se3 step() const {
    Matrix3 R = hat_plus(Vector3(k_.a * xw_), 1 - k_.b * theta2_);
    R.noalias() += k_.b * xw_ * xw_.transpose();
    const Vector3 wv = xw_.cross(xv_);
    return Se3(R, xv_ + k_.b * wv + k_.c * xw_.cross(wv));
  }

 private:
  Vector6 p_;
  const NodeConstants& c_;
  Vector3 xw_, xv_, mv_;
  double theta2_ = 0, d_ = 0, a0_ = 0, a1_ = 0, a2_ = 0;
  detail::So3Coefficients<double> k_{};
  ExpCoTangent ct_;
  Vector6 xi_, momentum_;
};

/// Newton with 3×3 direct solves from *x, *r and *e the residual and its
/// scaled square norm there; `evaluate(x, &r)` returns that norm at x,
/// `correction(x, r)` the Newton step J(x)⁻¹r. Stops when e < (tol/100)², or
/// within the tolerance (e < tol²) once an iteration gained less than tenfold
/// (its rounding floor), or after max_iterations or a non-finite e. Going on
/// below the tolerance matters: a residual left at the tolerance has a
/// direction that repeats from step to step, and the momentum map integrates
/// it (5e-10 relative over 6000 flying-spaghetti steps against 1e-14 at
/// round-off). Returns the iterations taken.
template <typename Evaluate, typename Correction>
int newton3(Vector3* x, Vector3* r, double* e, double tolerance, int max_iterations,
            Evaluate&& evaluate, Correction&& correction) {
  const double bound = tolerance * tolerance, strict = 1e-4 * bound;
  int k = 0;
  while (!(*e < strict) && k < max_iterations && std::isfinite(*e)) {
    *x -= correction(*x, *r);
    ++k;
    const double e_new = evaluate(*x, r);
    const bool stalled = !(e_new < 1e-2 * *e);  // the norm gained less than 10×
    *e = e_new;
    if (stalled && *e < bound) break;  // at its rounding floor, within the tolerance
  }
  return k;
}

/// Newton (2.6) on a reduced node: starts from the predictor w_pred of (2.9)
/// if its residual is below e_prev, the one at ξ^{j−1} (w_prev), else from
/// w_prev; then newton3 on e = ‖𝕁^{−½}(F − p)‖²/scale2 (scale2 = ‖𝕁^{−½}p‖² > 0),
/// with node.approximate_jacobian() until an iteration gains less than 100×.
/// *residual is the relative residual, as TinySolver's.
template <typename Node>
bool reduced_newton(Node& node, const Vector3& w_pred, const Vector3& w_prev, double e_prev,
                    double tolerance, double scale2, int max_iterations, int* iterations,
                    double* residual) {
  const double inv_scale2 = 1 / scale2;
  Vector3 r;
  Vector3 w = w_pred;
  double e = node.evaluate(w, &r);
  if (!(e < e_prev)) {  // the predictor did not help (or is not finite)
    w = w_prev;
    e = node.evaluate(w, &r);
  }
  e *= inv_scale2;
  // Quasi-Newton with node.approximate_jacobian() while every iteration gains
  // at least 100× in the residual (1e-4 in e), Newton with R' from the first
  // poorer one on: which equations are solved, and to what test, is the same.
  bool exact = false;
  double e_before = e;
  *iterations = newton3(
      &w, &r, &e, tolerance, max_iterations,
      [&](const Vector3& x, Vector3* rx) {
        const double e_new = node.evaluate(x, rx) * inv_scale2;
        if (!(e_new < 1e-4 * e_before)) exact = true;
        e_before = e_new;
        return e_new;
      },
      [&](const Vector3&, const Vector3& rx) {
        return solve3(exact ? node.jacobian() : node.approximate_jacobian(), rx);
      });
  *residual = std::sqrt(e);
  return *residual <= tolerance;  // false for NaN (a non-finite ξ gives a non-finite residual)
}

/// Newton with a 3×3 direct solve on a TinySolver functor of three scaled
/// residuals and parameters (the driven pin): same stopping rule.
template <typename Function>
bool functor_newton(const Function& f, Vector3* x, double tolerance, int max_iterations,
                    int* iterations, double* residual) {
  auto evaluate = [&](const Vector3& p, Vector3* rp) {
    f(p.data(), rp->data(), nullptr);
    return rp->squaredNorm();
  };
  Vector3 r;
  double e = evaluate(*x, &r);
  *iterations = newton3(x, &r, &e, tolerance, max_iterations, evaluate,
                        [&](const Vector3& p, const Vector3&) {
                          Vector3 rp;
                          Matrix3 J;
                          f(p.data(), rp.data(), J.data());
                          return solve3(J, rp);
                        });
  *residual = std::sqrt(e);
  return x->allFinite() && *residual <= tolerance;
}

}  // namespace

namespace detail {

template <typename Map>
Vector3 reduced_node_residual(const Vector3& w, const Vector6& p, const Vector6& inertia, double dt,
                              double damping, Vector3* v, Matrix3* jacobian,
                              Matrix3* approximate) {
  const Vector6 inv_inertia = inertia.cwiseInverse();
  const NodeConstants c{inertia, inv_inertia, dt, damping, 1 / (1 + damping)};
  ReducedNode<Map> node(p, c);
  Vector3 r;
  node.evaluate(w, &r);
  if (v) *v = linear(node.xi());
  if (jacobian) *jacobian = node.jacobian();
  if (approximate) *approximate = node.approximate_jacobian();
  return r;
}

template Vector3 reduced_node_residual<CayleyMap>(const Vector3&, const Vector6&, const Vector6&,
                                                  double, double, Vector3*, Matrix3*, Matrix3*);
template Vector3 reduced_node_residual<ExpMap>(const Vector3&, const Vector6&, const Vector6&,
                                               double, double, Vector3*, Matrix3*, Matrix3*);

}  // namespace detail

// ---------------------------------------------------------------------------
// One element's strain and stress transport: x = τ⁻¹(g_e⁻¹g_{e+1}) = ℓη and
// dτ⁻¹_xᵀλ, the exp map's coefficients of x_ω computed once for both.

namespace {

template <typename Map>
struct ElementMap;

template <>
struct ElementMap<CayleyMap> {
  Vector3 b, u;  ///< ½x_ω, ½x_v of the last log()
  /// CayleyMap::tau_inv in b = ½x_ω = vee(R − Rᵀ)/(1 + tr R): x = (2b, r − b×r).
  Vector6 log(const Se3& h) {
    const Matrix3& R = h.R;
    const double s = 1 / (1 + R.trace());
    b = Vector3(s * (R(2, 1) - R(1, 2)), s * (R(0, 2) - R(2, 0)), s * (R(1, 0) - R(0, 1)));
    const Vector3 v = h.r - b.cross(h.r);
    u = 0.5 * v;
    Vector6 x;
    angular(x) = 2 * b;
    linear(x) = v;
    return x;
  }
  /// dcay⁻¹_xᵀλ at the x of the last log(), as in the node solve.
  Vector6 co_tangent(const Vector6&, const Vector6& lambda) const {
    const Vector3 lv = linear(lambda);
    return cayley_co_tangent_half(b, u, Vector3(angular(lambda)), lv, Vector3(b.cross(lv)));
  }
};

template <>
struct ElementMap<ExpMap> {
  double theta2 = 0, d = 0;
  /// (log R, J⁻¹r), J⁻¹r = r − ½ω×r + d ω×(ω×r).
  Vector6 log(const Se3& h) {
    const Vector3 w = so3_log<double>(h.R);
    theta2 = w.squaredNorm();
    d = detail::so3_dinv_coefficient(theta2);
    const Vector3 wr = w.cross(h.r);
    Vector6 x;
    angular(x) = w;
    linear(x) = h.r - wr / 2 + d * w.cross(wr);
    return x;
  }
  /// At the x of the last log().
  Vector6 co_tangent(const Vector6& x, const Vector6& lambda) const {
    ExpCoTangent ct;
    return ct.evaluate(angular(x), linear(x), detail::so3_coefficients(theta2), d,
                       Vector3(angular(lambda)), Vector3(linear(lambda)));
  }
};

}  // namespace

// ---------------------------------------------------------------------------

template <typename Map>
Vector6 explicit_dep_residual(const Discretisation& disc, double dt,
                              const std::vector<Se3>& g_prev, const std::vector<Se3>& g, int a,
                              double t, const Vector6& xi, Matrix6* jacobian) {
  const int N = disc.elements();
  const double m = disc.node_length(a);
  const Vector6& inertia = disc.inertia();
  const Vector6 xi_prev = discrete_velocity<Map, double>(g_prev[a], g[a], dt);
  const Vector6 pi_minus =
      Map::dtau_inv_transpose_times(Vector6(-dt * xi_prev), Vector6(inertia.cwiseProduct(xi_prev)));
  Vector6 load = disc.body_load(a, g[a], t);
  if (a < N) {
    const double l = disc.element_length(a);
    const Vector6 eta = discrete_strain<Map, double>(g[a], g[a + 1], l);
    load += Map::dtau_inv_transpose_times(Vector6(l * eta), disc.stress(a, eta));
  }
  if (a > 0) {
    const double l = disc.element_length(a - 1);
    const Vector6 eta = discrete_strain<Map, double>(g[a - 1], g[a], l);
    load -= Map::dtau_inv_transpose_times(Vector6(-l * eta), disc.stress(a - 1, eta));
  }
  Matrix6 J;
  const Vector6 f = ExplicitNodeEquation<Map>::momentum(xi, inertia, dt, jacobian ? &J : nullptr);
  if (jacobian) *jacobian = -J;
  return pi_minus - f + (dt / m) * load;
}


template <typename Map>
ExplicitScheme<Map>::ExplicitScheme(Discretisation disc, const InitialConditions& initial,
                                    IntegratorOptions options)
    : Integrator(std::move(disc), options) {
  const Discretisation& d = discretisation();
  const int n = d.nodes();
  g_ = initial_poses(d.model(), initial.poses);
  xi_ = initial.twists(g_);
  // Supports hold their constrained velocity components at zero.
  for (int a = 0; a < n; ++a) {
    if (d.support(a) == Support::kClamped) xi_[a].setZero();
    if (d.support(a) == Support::kPinned) linear(xi_[a]).setZero();
  }
  // Driven ends start at g(0) = EndMotion::pose(g₀, 0), with the driver's
  // velocity over the first step (the rotation of a driven pin stays free).
  const double dt = options.dt;
  for (int k = 0; k < 2; ++k) {
    const int a = k == 0 ? 0 : n - 1;
    motion_[k] = d.model().motion(a);
    if (!motion_[k]) continue;
    motion_origin_[k] = g_[a];
    g_[a] = motion_[k]->pose(motion_origin_[k], 0.0);
    const Se3 next = motion_[k]->pose(motion_origin_[k], dt);
    if (d.support(a) == Support::kClamped)
      xi_[a] = Map::tau_inv(Se3(g_[a].inverse() * next)) / dt;
    else
      linear(xi_[a]) = g_[a].R.transpose() * (next.r - g_[a].r) / dt;
  }
  g_next_ = g_;
  xi_next_ = xi_;
  // Discrete Legendre transform of the initial velocity: π^− = 𝕁 ξ(0).
  pi_minus_.resize(n);
  for (int a = 0; a < n; ++a) pi_minus_[a] = d.inertia().cwiseProduct(xi_[a]);
  pi_next_ = pi_minus_;
  // f = dτ⁻¹_{Δtξ}ᵀ𝕁ξ at ξ(0), for the first predictor (2.9).
  momentum_.resize(n);
  for (int a = 0; a < n; ++a)
    momentum_[a] = ExplicitNodeEquation<Map>::momentum(xi_[a], d.inertia(), dt, nullptr);
  momentum_next_ = momentum_;
  stress_left_.assign(d.elements(), Vector6::Zero());
  stress_right_.assign(d.elements(), Vector6::Zero());
  load_.assign(n, Vector6::Zero());
  inv_sqrt_inertia_ = d.inertia().cwiseSqrt().cwiseInverse();
  inv_inertia_ = d.inertia().cwiseInverse();
  dt_over_m_.resize(n);
  for (int a = 0; a < n; ++a) dt_over_m_[a] = dt / d.node_length(a);
  inv_length_.resize(d.elements());
  for (int e = 0; e < d.elements(); ++e) inv_length_[e] = 1 / d.element_length(e);
  // Damping constants of (2.3), (2.4).
  const Damping& damping = d.model().damping;
  kelvin_voigt_ = damping.has_kelvin_voigt();
  viscous_ = damping.kelvin_voigt.cwiseProduct(d.stiffness()) / dt;
  half_c_dt_ = 0.5 * damping.mass_proportional * dt;
  inv_alpha_ = 1 / (1 + half_c_dt_);
  if (kelvin_voigt_) {
    // η^{−1}: strains of g^{−1} = g^0 τ(−Δt ξ(0)); update_stress below then
    // forms λ_v^0 from η^0 − η^{−1} and keeps both.
    std::vector<Se3> g_before(n);
    for (int a = 0; a < n; ++a) g_before[a] = g_[a] * Map::tau(Vector6(-dt * xi_[a]));
    eta_.resize(d.elements());
    for (int e = 0; e < d.elements(); ++e)
      eta_[e] = discrete_strain<Map, double>(g_before[e], g_before[e + 1], d.element_length(e));
    eta_prev_ = eta_;
    lambda_v_.assign(d.elements(), Vector6::Zero());
  }
  double unused = 0;
  update_stress(g_, &potential_, &unused);
  potential_prev_ = potential_;
  load_next_.assign(n, Vector6::Zero());
  d.spatial_loads(0.0, load_);
}

template <typename Map>
void ExplicitScheme<Map>::update_stress(const std::vector<Se3>& g, double* potential,
                                        double* dissipated) {
  const Discretisation& d = discretisation();
  const Vector6& stiffness = d.stiffness();
  double V = 0, D = 0;
  ElementMap<Map> map;
  for (int e = 0; e < d.elements(); ++e) {
    const double l = d.element_length(e);
    // h = g_e⁻¹g_{e+1} = (R_eᵀR_{e+1}, R_eᵀ(r_{e+1} − r_e)), x = τ⁻¹(h) = ℓη.
    const Se3 h(g[e].R.transpose() * g[e + 1].R, g[e].R.transpose() * (g[e + 1].r - g[e].r));
    const Vector6 x = map.log(h);
    const Vector6 eta = inv_length_[e] * x;
    const Vector6 strain = eta - d.reference_strain(e);
    Vector6 lambda = stiffness.cwiseProduct(strain);  // ℂ(η − η0)
    V += 0.5 * l * strain.dot(lambda);
    if (kelvin_voigt_) {
      // Work of λ_v^j over [t_j − Δt/2, t_j + Δt/2]: ℓ λ_v^j·½(η^{j+1} − η^{j−1}).
      D += 0.5 * l * lambda_v_[e].dot(eta - eta_prev_[e]);
      // (2.3) for the next step: λ_v^{j+1} = diag(τ)ℂ(η^{j+1} − η^j)/Δt.
      lambda_v_[e] = viscous_.cwiseProduct(eta - eta_[e]);
      eta_prev_[e] = eta_[e];
      eta_[e] = eta;
      lambda += lambda_v_[e];
    }
    stress_left_[e] = map.co_tangent(x, lambda);
    // dτ⁻¹_{−x}ᵀλ = Ad_{τ(x)}ᵀ dτ⁻¹_xᵀλ (identity (1) of retraction.hpp), with
    // τ(x) = h: the two nodes' terms then cancel in the momentum balance to
    // round-off of one product, whatever the accuracy of τ⁻¹.
    stress_right_[e] = coadjoint<double>(h, stress_left_[e]);
  }
  *potential = V;
  *dissipated = D;
}

template <typename Map>
bool ExplicitScheme<Map>::solve_node(int a, const Vector6& p, Vector6* xi, NodeStep* out,
                                     int* iterations, double* residual) const {
  const Discretisation& d = discretisation();
  const IntegratorOptions& o = options();
  const Vector6& inertia = d.inertia();
  const Vector6& inv_sqrt = inv_sqrt_inertia_;
  const Support support = d.support(a);
  *iterations = 0;
  *residual = 0;
  auto at_rest = [&] {  // p = 0 (clamped, or nothing moves the node): ξ = 0 solves (2.2)
    xi->setZero();
    out->momentum.setZero();
    out->step = Se3();
    return true;
  };
  if (support == Support::kClamped) return at_rest();
  if (o.solver == NonlinearSolver::kNewton) {
    // (2.5)–(2.8); a pinned node is the same solve with p_v = 0, hence v = 0.
    Vector6 rhs = p;
    if (support == Support::kPinned) linear(rhs).setZero();
    const double scale2 = rhs.cwiseAbs2().dot(inv_inertia_);
    if (scale2 == 0) return at_rest();
    // (2.9): the residual at ξ^{j−1} from the f kept by the last step, and the
    // predictor ω₀ = ω^{j−1} − ((1+ĉ)𝕁_ω)⁻¹ r_ω.
    const Vector6 r_prev = momentum_[a] + half_c_dt_ * inertia.cwiseProduct(*xi) - rhs;
    const Vector3 w_prev = angular(*xi);
    const Vector3 w_pred =
        w_prev - inv_alpha_ * angular(r_prev).cwiseProduct(angular(inv_inertia_));
    const NodeConstants c{inertia, inv_inertia_, o.dt, half_c_dt_, inv_alpha_};
    ReducedNode<Map> node(rhs, c);
    const bool ok = reduced_newton(node, w_pred, w_prev, r_prev.cwiseAbs2().dot(inv_inertia_),
                                   o.tolerance, scale2, o.max_iterations, iterations, residual);
    *xi = node.xi();
    out->momentum = node.momentum();
    out->step = node.step();
    return ok;
  }
  bool ok = false;
  if (support == Support::kPinned) {
    PinnedNodeFunction<Map> f;
    f.p = angular(p);
    f.inertia = inertia;
    f.inv_sqrt_inertia = angular(inv_sqrt);
    f.dt = o.dt;
    f.damping = half_c_dt_;
    const double scale = f.inv_sqrt_inertia.cwiseProduct(f.p).norm();
    linear(*xi).setZero();
    if (scale == 0) return at_rest();
    f.inv_scale = 1 / scale;
    Vector3 w = angular(*xi);
    ok = newton_solve(f, &w, o.tolerance, o.max_iterations, iterations, residual);
    angular(*xi) = w;
  } else {
    FreeNodeFunction<Map> f;
    f.p = p;
    f.inertia = inertia;
    f.inv_sqrt_inertia = inv_sqrt;
    f.dt = o.dt;
    f.damping = half_c_dt_;
    const double scale = inv_sqrt.cwiseProduct(p).norm();
    if (scale == 0) return at_rest();
    f.inv_scale = 1 / scale;
    ok = newton_solve(f, xi, o.tolerance, o.max_iterations, iterations, residual);
  }
  out->momentum = ExplicitNodeEquation<Map>::momentum(*xi, inertia, o.dt, nullptr);
  out->step = Map::tau(Vector6(o.dt * *xi));
  return ok;
}

template <typename Map>
bool ExplicitScheme<Map>::solve_driven(int a, const Vector6& p, const Se3& target, Vector6* xi,
                                       NodeStep* out, int* iterations, double* residual) const {
  const Discretisation& d = discretisation();
  const IntegratorOptions& o = options();
  const Se3& g = g_[a];
  *iterations = 0;
  *residual = 0;
  auto finish = [&](bool ok) {
    out->momentum = ExplicitNodeEquation<Map>::momentum(*xi, d.inertia(), o.dt, nullptr);
    out->step = Map::tau(Vector6(o.dt * *xi));
    return ok;
  };
  if (d.support(a) == Support::kClamped) {
    *xi = Map::tau_inv(Se3(g.inverse() * target)) / o.dt;
    return finish(xi->allFinite());
  }
  DrivenPinFunction<Map> f;
  f.p = angular(p);
  f.inertia = d.inertia();
  f.inv_sqrt_inertia = angular(inv_sqrt_inertia_);
  f.translation = g.R.transpose() * (target.r - g.r);
  f.dt = o.dt;
  f.damping = half_c_dt_;
  // Scale: the rotational right-hand side and the driven linear momentum, in
  // the kinetic-energy norm.
  const Vector3 pv = linear(d.inertia()).cwiseProduct(f.translation) / o.dt;
  const double scale = std::sqrt(f.inv_sqrt_inertia.cwiseProduct(f.p).squaredNorm() +
                                 linear(inv_sqrt_inertia_).cwiseProduct(pv).squaredNorm());
  if (scale == 0) {  // at rest and not moved: ξ = 0 solves it exactly
    xi->setZero();
    return finish(true);
  }
  f.inv_scale = 1 / scale;
  Vector3 w = angular(*xi);
  const bool ok =
      o.solver == NonlinearSolver::kNewton
          ? functor_newton(f, &w, o.tolerance, o.max_iterations, iterations, residual)
          : newton_solve(f, &w, o.tolerance, o.max_iterations, iterations, residual);
  *xi = twist<double>(w, driven_pin_velocity<Map>(w, f.translation, o.dt, nullptr));
  return finish(ok && xi->allFinite());
}

template <typename Map>
StepStatus ExplicitScheme<Map>::do_step(double) {
  const Discretisation& d = discretisation();
  const Vector6& inertia = d.inertia();
  const double dt = options().dt;
  const double t = time();
  const int N = d.elements();
  const bool loads = d.has_loads();
  StepStatus status;
  double dissipated = 0, driver_work = 0;
  const auto solve_start = std::chrono::steady_clock::now();
  for (int a = 0; a <= N; ++a) {
    // (2.2): p_a = π_a^− + (Δt/m_a)[dτ⁻¹_{ℓη_a}ᵀλ_a − dτ⁻¹_{−ℓη_{a−1}}ᵀλ_{a−1} + f_a]
    // load_[a] is the spatial load at t, kept from the previous step's work.
    Vector6 force = loads ? Discretisation::to_body(g_[a], load_[a]) : Vector6::Zero();
    if (a < N) force += stress_left_[a];
    if (a > 0) force -= stress_right_[a - 1];
    Vector6 p = pi_minus_[a] + dt_over_m_[a] * force;
    // (2.4): the ξ^{j−1} half of −½cΔt𝕁(ξ^{j−1} + ξ^j) is known.
    if (half_c_dt_ != 0) p -= half_c_dt_ * inertia.cwiseProduct(xi_[a]);
    const int end = a == 0 ? 0 : (a == N ? 1 : -1);
    const EndMotion* drive = end >= 0 ? motion_[end] : nullptr;
    Se3 target;
    if (drive) target = drive->pose(motion_origin_[end], t + dt);
    xi_next_[a] = xi_[a];  // initial guess: the previous step's twist
    NodeStep node;
    int iterations = 0;
    double residual = 0;
    const bool ok = drive ? solve_driven(a, p, target, &xi_next_[a], &node, &iterations, &residual)
                          : solve_node(a, p, &xi_next_[a], &node, &iterations, &residual);
    status.max_iterations = std::max(status.max_iterations, iterations);
    if (residual >= status.max_residual || !std::isfinite(residual)) {
      status.max_residual = residual;
      status.worst_node = a;
    }
    if (!ok) {
      std::ostringstream os;
      os.precision(3);
      os << "node " << a << " residual " << residual << " > tolerance " << options().tolerance
         << " after " << iterations << " iterations (t = " << t << " s)";
      status.converged = false;
      status.worst_node = a;
      status.max_residual = residual;
      status.message = os.str();
      return status;  // state unchanged (g_next_, xi_next_, pi_next_ are scratch)
    }
    // Centred work over [t − Δt/2, t + Δt/2] along ξ̄ = ½(ξ^{j−1} + ξ^j).
    const double m = d.node_length(a);
    const Vector6 xi_mean = 0.5 * (xi_[a] + xi_next_[a]);
    if (half_c_dt_ != 0)
      dissipated += 2 * half_c_dt_ * m * xi_mean.dot(inertia.cwiseProduct(xi_mean));
    // g^{j+1} = g^j τ(Δtξ^j); π^− = dτ⁻¹_{−x}ᵀ𝕁ξ = Ad_{τ(x)}ᵀ dτ⁻¹_xᵀ𝕁ξ (identity (1)):
    // the second form makes Ad*_{g^{j+1}⁻¹} π^− = Ad*_{g^j⁻¹} dτ⁻¹_xᵀ𝕁ξ hold to one rounding.
    g_next_[a] = g_[a] * node.step;
    pi_next_[a] = coadjoint<double>(node.step, node.momentum);
    momentum_next_[a] = node.momentum;
    if (drive) {
      // Reaction of the driver: the residual of the constrained rows.
      Vector6 f = node.momentum;
      if (half_c_dt_ != 0) f += half_c_dt_ * inertia.cwiseProduct(xi_next_[a]);
      driver_work += m * (f - p).dot(xi_mean);
      // Driven ends land exactly on the prescribed pose / position.
      if (d.support(a) == Support::kClamped)
        g_next_[a] = target;
      else
        g_next_[a].r = target.r;
    }
  }
  status.solve_seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - solve_start).count();
  // External work, trapezoidal in the load along the discrete path.
  work_prev_ = work_;
  work_ += detail::trapezoidal_load_work(d, t + dt, g_, g_next_, &load_, &load_next_);
  std::swap(g_, g_next_);
  std::swap(xi_, xi_next_);
  std::swap(pi_minus_, pi_next_);
  std::swap(momentum_, momentum_next_);
  potential_prev_ = potential_;
  double viscous = 0;
  update_stress(g_, &potential_, &viscous);
  dissipated_ += dissipated + viscous;
  driver_work_ += driver_work;
  return status;
}

template <typename Map>
Diagnostics ExplicitScheme<Map>::diagnostics() const {
  const Discretisation& d = discretisation();
  Diagnostics out;
  out.time = time();
  out.kinetic = d.kinetic_energy(xi_);
  out.potential = 0.5 * (potential_prev_ + potential_);
  // Centred like the rest of the diagnostic (at t − Δt/2): ½(W^{k−1} + W^k).
  out.external_work = 0.5 * (work_prev_ + work_) + driver_work_;
  out.dissipated = dissipated_;
  for (int a = 0; a < d.nodes(); ++a)
    out.momentum += coadjoint_inverse<double>(g_[a], Vector6(d.node_length(a) * pi_minus_[a]));
  return out;
}

// The state a step reads: the poses and twists, the left momenta π⁻ and the
// predictor's f, the element stresses and strain history (Kelvin–Voigt:
// update_stress shifts it, so it is kept, not recomputed), the loads at t,
// and the centred accumulators.
template <typename Map>
void ExplicitScheme<Map>::write_state(detail::ByteWriter& out) const {
  out.put(g_);
  out.put(xi_);
  out.put(pi_minus_);
  out.put(momentum_);
  out.put(stress_left_);
  out.put(stress_right_);
  out.put(load_);
  out.put(eta_prev_);
  out.put(eta_);
  out.put(lambda_v_);
  for (double x : {potential_prev_, potential_, work_, work_prev_, dissipated_, driver_work_}) out.put(x);
}

template <typename Map>
void ExplicitScheme<Map>::read_state(detail::ByteReader& in) {
  in.get(&g_);
  in.get(&xi_);
  in.get(&pi_minus_);
  in.get(&momentum_);
  in.get(&stress_left_);
  in.get(&stress_right_);
  in.get(&load_);
  in.get(&eta_prev_);
  in.get(&eta_);
  in.get(&lambda_v_);
  for (double* x : {&potential_prev_, &potential_, &work_, &work_prev_, &dissipated_, &driver_work_})
    in.get(x);
}

template <typename Map>
void ExplicitScheme<Map>::refresh_loads() {
  const Discretisation& d = discretisation();
  d.spatial_loads(time(), load_);
}

template class ExplicitScheme<CayleyMap>;
template class ExplicitScheme<ExpMap>;
template Vector6 explicit_dep_residual<CayleyMap>(const Discretisation&, double,
                                                  const std::vector<Se3>&, const std::vector<Se3>&,
                                                  int, double, const Vector6&, Matrix6*);
template Vector6 explicit_dep_residual<ExpMap>(const Discretisation&, double,
                                               const std::vector<Se3>&, const std::vector<Se3>&,
                                               int, double, const Vector6&, Matrix6*);

}  // namespace liebeam
