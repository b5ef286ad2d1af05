// Explicit-in-strain Lie-group variational integrator: the discrete
// Euler–Poincaré equations (2.1)–(2.2) of explicit_scheme.hpp.

#include "integrators/explicit_scheme.hpp"

#include <ceres/jet.h>
#include <ceres/tiny_solver.h>

#include "integrators/driven_pin.hpp"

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
    const Vector3 w = x.head<3>(), v = x.tail<3>();
    const Vector3 mw = m.head<3>(), mv = m.tail<3>();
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
  const Vector3 w = x.head<3>(), v = x.tail<3>();
  const Vector3 mw = m.head<3>(), mv = m.tail<3>();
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
  const Vector3 a = f.tail<3>();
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
  const Vector3 Iw = inertia.head<3>(), Iv = inertia.tail<3>();
  J->topLeftCorner<3, 3>() = JiT * Iw.asDiagonal() + dt * (dJiT(u) - JiT * Dw);
  J->topRightCorner<3, 3>() = -(JiT * (QT * JiT * Iv.asDiagonal() + dt * Dv));
  J->bottomLeftCorner<3, 3>() = dt * da_w;
  J->bottomRightCorner<3, 3>() = JiT * Iv.asDiagonal();
  return f;
}

}  // namespace

namespace detail {

/// Any map: automatic differentiation of dτ⁻¹_{Δtξ}ᵀ 𝕁ξ with a 6-Jet. No longer
/// on the hot path (both maps have hand-derived Jacobians above); kept, with
/// external linkage and instantiated for both maps, as the reference that
/// tests/exp_jacobian_test.cpp checks exp_momentum against.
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

template Vector6 autodiff_momentum<CayleyMap>(const Vector6&, const Vector6&, double, Matrix6*);
template Vector6 autodiff_momentum<ExpMap>(const Vector6&, const Vector6&, double, Matrix6*);

}  // namespace detail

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
    xi.head<3>() = Eigen::Map<const Vector3>(w_in);
    Matrix6 J;
    Vector6 f = ExplicitNodeEquation<Map>::momentum(xi, inertia, dt, jac ? &J : nullptr);
    if (damping != 0) f += damping * inertia.cwiseProduct(xi);
    Eigen::Map<Vector3> r(res);
    r = inv_scale * inv_sqrt_inertia.cwiseProduct(f.head<3>() - p);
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
    r = inv_scale * inv_sqrt_inertia.cwiseProduct(f.head<3>() - p);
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
    if (d.support(a) == Support::kPinned) xi_[a].tail<3>().setZero();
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
      xi_[a].tail<3>() = g_[a].R.transpose() * (next.r - g_[a].r) / dt;
  }
  g_next_ = g_;
  xi_next_ = xi_;
  // Discrete Legendre transform of the initial velocity: π^− = 𝕁 ξ(0).
  pi_minus_.resize(n);
  for (int a = 0; a < n; ++a) pi_minus_[a] = d.inertia().cwiseProduct(xi_[a]);
  stress_left_.assign(d.elements(), Vector6::Zero());
  stress_right_.assign(d.elements(), Vector6::Zero());
  load_.assign(n, Vector6::Zero());
  inv_sqrt_inertia_ = d.inertia().cwiseSqrt().cwiseInverse();
  // Damping constants of (2.3), (2.4).
  const Damping& damping = d.model().damping;
  kelvin_voigt_ = !damping.kelvin_voigt.isZero();
  viscous_ = damping.kelvin_voigt.cwiseProduct(d.stiffness()) / dt;
  half_c_dt_ = 0.5 * damping.mass_proportional * dt;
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
  for (int a = 0; a < n; ++a) load_[a] = d.spatial_load(a, 0.0);
}

template <typename Map>
void ExplicitScheme<Map>::update_stress(const std::vector<Se3>& g, double* potential,
                                        double* dissipated) {
  const Discretisation& d = discretisation();
  double V = 0, D = 0;
  for (int e = 0; e < d.elements(); ++e) {
    const double l = d.element_length(e);
    const Se3 h = g[e].inverse() * g[e + 1];
    const Vector6 eta = Map::tau_inv(h) / l;
    Vector6 lambda = d.stress(e, eta);
    V += d.element_energy(e, eta);
    if (kelvin_voigt_) {
      // Work of λ_v^j over [t_j − Δt/2, t_j + Δt/2]: ℓ λ_v^j·½(η^{j+1} − η^{j−1}).
      D += 0.5 * l * lambda_v_[e].dot(eta - eta_prev_[e]);
      // (2.3) for the next step: λ_v^{j+1} = diag(τ)ℂ(η^{j+1} − η^j)/Δt.
      lambda_v_[e] = viscous_.cwiseProduct(eta - eta_[e]);
      eta_prev_[e] = eta_[e];
      eta_[e] = eta;
      lambda += lambda_v_[e];
    }
    stress_left_[e] = Map::dtau_inv_transpose_times(Vector6(l * eta), lambda);
    // dτ⁻¹_{−x}ᵀλ = Ad_{τ(x)}ᵀ dτ⁻¹_xᵀλ (identity (1) of retraction.hpp), with
    // τ(x) = h: the two nodes' terms then cancel in the momentum balance to
    // round-off of one product, whatever the accuracy of τ⁻¹.
    stress_right_[e] = coadjoint<double>(h, stress_left_[e]);
  }
  *potential = V;
  *dissipated = D;
}

template <typename Map>
bool ExplicitScheme<Map>::solve_node(int a, const Vector6& p, Vector6* xi, int* iterations,
                                     double* residual) const {
  const Discretisation& d = discretisation();
  const IntegratorOptions& o = options();
  const Vector6& inertia = d.inertia();
  const Vector6& inv_sqrt = inv_sqrt_inertia_;
  switch (d.support(a)) {
    case Support::kClamped:
      xi->setZero();
      *iterations = 0;
      *residual = 0;
      return true;
    case Support::kPinned: {
      PinnedNodeFunction<Map> f;
      f.p = p.head<3>();
      f.inertia = inertia;
      f.inv_sqrt_inertia = inv_sqrt.head<3>();
      f.dt = o.dt;
      f.damping = half_c_dt_;
      const double scale = f.inv_sqrt_inertia.cwiseProduct(f.p).norm();
      xi->tail<3>().setZero();
      if (scale == 0) {
        xi->setZero();
        *iterations = 0;
        *residual = 0;
        return true;
      }
      f.inv_scale = 1 / scale;
      Vector3 w = xi->head<3>();
      const bool ok = newton_solve(f, &w, o.tolerance, o.max_iterations, iterations, residual);
      xi->head<3>() = w;
      return ok;
    }
    case Support::kFree:
      break;
  }
  FreeNodeFunction<Map> f;
  f.p = p;
  f.inertia = inertia;
  f.inv_sqrt_inertia = inv_sqrt;
  f.dt = o.dt;
  f.damping = half_c_dt_;
  const double scale = inv_sqrt.cwiseProduct(p).norm();
  if (scale == 0) {  // p = 0: ξ = 0 solves (2.2) exactly
    xi->setZero();
    *iterations = 0;
    *residual = 0;
    return true;
  }
  f.inv_scale = 1 / scale;
  return newton_solve(f, xi, o.tolerance, o.max_iterations, iterations, residual);
}

template <typename Map>
bool ExplicitScheme<Map>::solve_driven(int a, const Vector6& p, const Se3& target, Vector6* xi,
                                       int* iterations, double* residual) const {
  const Discretisation& d = discretisation();
  const IntegratorOptions& o = options();
  const Se3& g = g_[a];
  *iterations = 0;
  *residual = 0;
  if (d.support(a) == Support::kClamped) {
    *xi = Map::tau_inv(Se3(g.inverse() * target)) / o.dt;
    return xi->allFinite();
  }
  DrivenPinFunction<Map> f;
  f.p = p.head<3>();
  f.inertia = d.inertia();
  f.inv_sqrt_inertia = inv_sqrt_inertia_.head<3>();
  f.translation = g.R.transpose() * (target.r - g.r);
  f.dt = o.dt;
  f.damping = half_c_dt_;
  // Scale: the rotational right-hand side and the driven linear momentum, in
  // the kinetic-energy norm.
  const Vector3 pv = d.inertia().tail<3>().cwiseProduct(f.translation) / o.dt;
  const double scale = std::sqrt(f.inv_sqrt_inertia.cwiseProduct(f.p).squaredNorm() +
                                 inv_sqrt_inertia_.tail<3>().cwiseProduct(pv).squaredNorm());
  if (scale == 0) {  // at rest and not moved: ξ = 0 solves it exactly
    xi->setZero();
    return true;
  }
  f.inv_scale = 1 / scale;
  Vector3 w = xi->head<3>();
  const bool ok = newton_solve(f, &w, o.tolerance, o.max_iterations, iterations, residual);
  *xi = twist<double>(w, driven_pin_velocity<Map>(w, f.translation, o.dt, nullptr));
  return ok && xi->allFinite();
}

template <typename Map>
StepStatus ExplicitScheme<Map>::do_step(double) {
  const Discretisation& d = discretisation();
  const double dt = options().dt;
  const double t = time();
  const int N = d.elements();
  StepStatus status;
  double dissipated = 0, driver_work = 0;
  const auto solve_start = std::chrono::steady_clock::now();
  for (int a = 0; a <= N; ++a) {
    // (2.2): p_a = π_a^− + (Δt/m_a)[dτ⁻¹_{ℓη_a}ᵀλ_a − dτ⁻¹_{−ℓη_{a−1}}ᵀλ_{a−1} + f_a]
    // load_[a] is the spatial load at t, kept from the previous step's work.
    Vector6 force = Discretisation::to_body(g_[a], load_[a]);
    if (a < N) force += stress_left_[a];
    if (a > 0) force -= stress_right_[a - 1];
    const double m = d.node_length(a);
    Vector6 p = pi_minus_[a] + (dt / m) * force;
    // (2.4): the ξ^{j−1} half of −½cΔt𝕁(ξ^{j−1} + ξ^j) is known.
    if (half_c_dt_ != 0) p -= half_c_dt_ * d.inertia().cwiseProduct(xi_[a]);
    const EndMotion* drive = a == 0 ? motion_[0] : (a == N ? motion_[1] : nullptr);
    Se3 target;
    if (drive) target = drive->pose(motion_origin_[a == 0 ? 0 : 1], t + dt);
    xi_next_[a] = xi_[a];  // initial guess: the previous step's twist
    int iterations = 0;
    double residual = 0;
    const bool ok = drive ? solve_driven(a, p, target, &xi_next_[a], &iterations, &residual)
                          : solve_node(a, p, &xi_next_[a], &iterations, &residual);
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
      return status;  // state unchanged
    }
    // Centred work over [t − Δt/2, t + Δt/2] along ξ̄ = ½(ξ^{j−1} + ξ^j).
    const Vector6 xi_mean = 0.5 * (xi_[a] + xi_next_[a]);
    if (half_c_dt_ != 0)
      dissipated += 2 * half_c_dt_ * m * xi_mean.dot(d.inertia().cwiseProduct(xi_mean));
    if (drive) {
      // Reaction of the driver: the residual of the constrained rows.
      Vector6 f = ExplicitNodeEquation<Map>::momentum(xi_next_[a], d.inertia(), dt, nullptr);
      if (half_c_dt_ != 0) f += half_c_dt_ * d.inertia().cwiseProduct(xi_next_[a]);
      driver_work += m * (f - p).dot(xi_mean);
    }
  }
  status.solve_seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - solve_start).count();
  // Commit: g^{j+1} = g^j τ(Δt ξ^j), π^− = dτ⁻¹_{−Δtξ}ᵀ 𝕁ξ, strains of g^{j+1}.
  for (int a = 0; a <= N; ++a) {
    const Vector6 x = dt * xi_next_[a];
    const Se3 step = Map::tau(x);
    g_next_[a] = g_[a] * step;
    // Driven ends land exactly on the prescribed pose / position.
    if (const EndMotion* drive = a == 0 ? motion_[0] : (a == N ? motion_[1] : nullptr)) {
      const Se3 target = drive->pose(motion_origin_[a == 0 ? 0 : 1], t + dt);
      if (d.support(a) == Support::kClamped)
        g_next_[a] = target;
      else
        g_next_[a].r = target.r;
    }
    // π^− = dτ⁻¹_{−x}ᵀ𝕁ξ = Ad_{τ(x)}ᵀ dτ⁻¹_xᵀ𝕁ξ (identity (1)); the second form
    // makes Ad*_{g^{j+1}⁻¹} π^− = Ad*_{g^j⁻¹} dτ⁻¹_xᵀ𝕁ξ hold to one rounding.
    pi_minus_[a] = coadjoint<double>(
        step, Map::dtau_inv_transpose_times(x, Vector6(d.inertia().cwiseProduct(xi_next_[a]))));
  }
  // External work, trapezoidal in the load along the discrete path.
  work_prev_ = work_;
  if (d.has_loads()) {
    for (int a = 0; a <= N; ++a) {
      const Vector6 next = d.spatial_load(a, t + dt);
      const Vector6 mean = 0.5 * (load_[a] + next);
      const Vector3 theta = so3_log<double>(Matrix3(g_[a].R.transpose() * g_next_[a].R));
      work_ += mean.tail<3>().dot(g_next_[a].r - g_[a].r) + mean.head<3>().dot(g_[a].R * theta);
      load_[a] = next;
    }
  }
  std::swap(g_, g_next_);
  std::swap(xi_, xi_next_);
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

template <typename Map>
void ExplicitScheme<Map>::refresh_loads() {
  const Discretisation& d = discretisation();
  for (int a = 0; a < d.nodes(); ++a) load_[a] = d.spatial_load(a, time());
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
