#pragma once
/// @file energy_momentum_element.hpp
/// The element and node terms of the energy–momentum scheme, equations
/// (3.4)–(3.9), (3.11), (3.13) of energy_momentum_scheme.hpp, with their
/// Jacobians derived by hand (internal header, not installed).
///
/// The kernels are templated on the scalar. In `double` they also return the
/// Newton Jacobians, computed alongside the values by the chain rule on the
/// group (below); the values are the same code for every scalar, so
/// instantiating them with ceres::Jet gives the automatic-differentiation
/// reference that tests/energy_momentum_jacobian_test.cpp compares with. The
/// library instantiates them with `double` only.
///
/// Calculus. A pose X(z) is differentiated right-trivialised, 𝒟X = (δX X⁻¹)^∨
/// (6 × 12 for z = (ζ_a, ζ_b)):
/// <pre>
///   𝒟τ(x) = dτ_x δx,   𝒟(X⁻¹) = −Ad_{X⁻¹} 𝒟X,   𝒟(XY) = 𝒟X + Ad_X 𝒟Y,   δτ⁻¹(X) = dτ⁻¹_x 𝒟X
///   δ(Ad_X q) = Ad_X δq − ad_{Ad_X q} 𝒟X,          δ(Ad_Xᵀ m) = Ad_Xᵀ (δm + m̃ 𝒟X)
///   δ(dτ⁻¹_xᵀ m) = P(x, m) δx + dτ⁻¹_xᵀ δm,        δ(dτ_xᵀ m) = −dτ_xᵀ P(x, dτ_xᵀ m) δx + dτ_xᵀ δm
/// </pre>
/// with m̃ ε = ad_εᵀ m, m̃ = [[m_ω^, m_v^], [m_v^, 0]] (coadjoint_matrix), and
/// P = Map::dtau_inv_transpose_jacobian. The defect ρ − D̃z of (3.8) enters
/// the forces only through the two scalars (ρ − D̃z)·W(ρ − D̃z) and
/// (ρ − D̃z)·∇̄Φ, so only its contractions cᵀ ∂(dτ⁻¹_{ρ_m} q)/∂ρ_m = qᵀ P(ρ_m, c)
/// are needed. The noise thresholds ν, ν_d and c₀ (header, removable
/// singularities) are constants of the evaluation (not differentiated), as in
/// the automatic-differentiation reference.

#include <cmath>
#include <limits>
#include <type_traits>

#include "liebeam/discretisation.hpp"
#include "liebeam/retraction.hpp"
#include "liebeam/se3.hpp"

namespace liebeam::detail::em {

inline constexpr double kEps = std::numeric_limits<double>::epsilon();
/// Threshold factor of the removable singularity of (3.8) (header: κ).
inline constexpr double kKappa = 64;
/// Threshold factor of the removable singularity of (3.6) (header: κ_c): the
/// evaluated c replaces Simpson's c_S once |c| exceeds κ_c times its rounding
/// (blended up to twice that). Not below 3: there the rounding of c itself
/// enters the force (the struck piano string's native and Ceres solutions
/// then part by 1e-7 of its length, not 5e-12).
inline constexpr double kKappaEnergy = 4;
/// Simpson's c of (3.6) applies where |ρ|_W > kSimpsonFloor·ℓ (blended in up
/// to twice that). Below, c_S = O(|ρ|³) is under 1e-24 of ℓ|∇Φ| and only its
/// rounding (ε|∇Φ||ρ|) is left, whose Jacobian would grow as 1/|ρ|.
inline constexpr double kSimpsonFloor = 1e-8;

using Vector12 = Eigen::Matrix<double, 12, 1>;
using Matrix12 = Eigen::Matrix<double, 12, 12>;
using Matrix6x12 = Eigen::Matrix<double, 6, 12>;
using Row12 = Eigen::Matrix<double, 1, 12>;

inline double value(double x) { return x; }
inline double value(long double x) { return static_cast<double>(x); }
template <typename J>
double value(const J& x) {
  return x.a;  // ceres::Jet
}
template <typename T>
double abs_value(const T& x) {
  return std::abs(value(x));
}

/// Ad_g ξ = (R ω, R v + r × R ω).
template <typename T>
Vector6T<T> adjoint_action(const Se3T<T>& g, const Vector6T<T>& xi) {
  const Vector3T<T> Rw = g.R * angular(xi);
  return twist<T>(Rw, Vector3T<T>(g.R * linear(xi) + g.r.cross(Rw)));
}

/// m̃ with ad_εᵀ m = m̃ ε: [[m_ω^, m_v^], [m_v^, 0]].
inline Matrix6 coadjoint_matrix(const Vector6& m) {
  Matrix6 out;
  const Matrix3 Mv = hat3<double>(Vector3(linear(m)));
  out.topLeftCorner<3, 3>() = hat3<double>(Vector3(angular(m)));
  out.topRightCorner<3, 3>() = Mv;
  out.bottomLeftCorner<3, 3>() = Mv;
  out.bottomRightCorner<3, 3>().setZero();
  return out;
}

/// σ(x) = 0 for x ≤ 1, 1 for x ≥ 2, 3u² − 2u³ (u = x − 1) between: the C¹
/// switch of the removable-singularity branches of (3.6) and (3.8).
template <typename T>
T smooth_switch(const T& x) {
  if (value(x) >= 2) return T(1);
  if (value(x) <= 1) return T(0);
  const T u = x - T(1);
  return u * u * (T(3) - T(2) * u);
}
/// σ'(x) = 6u(1 − u) between 1 and 2, else 0.
inline double smooth_switch_derivative(double x) {
  if (x >= 2 || x <= 1) return 0;
  const double u = x - 1;
  return 6 * u * (1 - u);
}

/// Per element and step: what depends on g^j only.
struct ElementFrame {
  Se3 h, h_inv;           ///< h = (g_a^j)⁻¹ g_b^j (Ad_h is formed where a Jacobian needs it)
  /// K = G⁻¹ Ad_{h⁻¹}ᵀ W₆, G = W₆ + Ad_{h⁻¹}ᵀ W₆ Ad_{h⁻¹}: k = K d in (3.8) (Q)
  Matrix6 K;
  Vector6 W6, W6_inv;     ///< diag(ℓ², ℓ², ℓ², 1, 1, 1) and its inverse
  Vector6 eta0, stiffness;
  Vector6 viscosity = Vector6::Zero();  ///< diag(τ)ℂ/(ℓΔt), (3.11); zero undamped
  bool viscous = false;
  double ell = 0;
  double hr_norm = 0;     ///< |h.r|
  double energy_old = 0;  ///< Φ_e(0)
  Vector6 x_old = Vector6::Zero();  ///< τ⁻¹(h) = ℓη^j
  /// ∇Φ_e(0) = Ad_hᵀ dτ⁻¹_{x₀}ᵀ λ(x₀), x₀ = τ⁻¹(h) = ℓη^j (Simpson's c of (3.6))
  Vector6 w_old = Vector6::Zero();
};

/// dt > 0 switches on the Kelvin–Voigt term of (3.11) (if the model has one).
template <typename Map>
ElementFrame make_frame(const Discretisation& d, int e, const Se3& h, double dt = 0) {
  ElementFrame f;
  f.h = h;
  f.h_inv = h.inverse();
  f.ell = d.element_length(e);
  f.hr_norm = h.r.norm();
  f.W6 << f.ell * f.ell, f.ell * f.ell, f.ell * f.ell, 1, 1, 1;
  f.W6_inv = f.W6.cwiseInverse();
  // G = [[2ℓ²I − r^², r^], [−r^, 2I]] (h = (R, r)); by its Schur complement
  // S = αI − ½rrᵀ, α = 2ℓ² + ½|r|², S⁻¹ = (I + rrᵀ/(4ℓ²))/α (Sherman–Morrison),
  // K = [[ℓ²S⁻¹R, ½S⁻¹r^R], [½ℓ²r^S⁻¹R, (½I + ¼r^S⁻¹r^)R]].
  {
    const Vector3& r = h.r;
    const double l2 = f.ell * f.ell;
    const double alpha = 2 * l2 + 0.5 * r.squaredNorm();
    const Matrix3 S_inv = (Matrix3::Identity() + r * r.transpose() / (4 * l2)) / alpha;
    const Matrix3 rh = hat3<double>(r);
    const Matrix3 rS = rh * S_inv;
    f.K.topLeftCorner<3, 3>() = l2 * (S_inv * h.R);
    f.K.topRightCorner<3, 3>() = 0.5 * (S_inv * (rh * h.R));
    f.K.bottomLeftCorner<3, 3>() = 0.5 * l2 * (rS * h.R);
    f.K.bottomRightCorner<3, 3>() = (0.5 * Matrix3::Identity() + 0.25 * (rS * rh)) * h.R;
  }
  f.eta0 = d.reference_strain(e);
  f.stiffness = d.stiffness();
  f.x_old = Map::tau_inv(h);
  f.energy_old = d.element_energy(e, Vector6(f.x_old / f.ell));
  const Vector6 lambda_old = f.stiffness.cwiseProduct(Vector6(f.x_old / f.ell - f.eta0));
  f.w_old = coadjoint<double>(h, Map::dtau_inv_transpose_times(f.x_old, lambda_old));
  const Vector6& kv = d.model().damping.kelvin_voigt;
  f.viscous = dt > 0 && d.model().damping.has_kelvin_voigt();
  if (f.viscous) f.viscosity = kv.cwiseProduct(f.stiffness) / (f.ell * dt);
  return f;
}

/// Outputs of the element kernel in scalar T.
template <typename T>
struct ElementTerms {
  Vector6T<T> force_a, force_b;  ///< Bᵀ∇̄Φ_e
  Vector6T<T> rho, gradient;
  T energy_new;
  T dissipation = T(0);  ///< λ̄_v·ρ, (3.11)
  /// (3.14): rounding of force_a, force_b from the rank-one term of (3.8),
  /// |δ(ρ − D̃z)·∇̄Φ| |WQz|/(Qz·WQz) per component, δ(ρ − D̃z) ~ ν_d.
  Vector6 rounding_a = Vector6::Zero(), rounding_b = Vector6::Zero();
  /// Where the removable-singularity blends stand: |c|/c₀ of (3.6) and
  /// |ρ − D̃z|_W/(κν_d) of (3.8) (σ = 0 below 1, 1 above 2).
  double c_ratio = 0, defect_ratio = 0;
  /// (3.6)'s c as evaluated and Simpson's c_S (computed where the blend
  /// weighs it, 1 − σ > 0, or with want_B; 0 otherwise and below
  /// kSimpsonFloor), and where the latter's gate γ stands: |ρ|_W/(kSimpsonFloor ℓ).
  double c = 0, c_simpson = 0, simpson_ratio = 0;
  Eigen::Matrix<double, 6, 12> B;  ///< only when requested (double)
};

/// The maps of one node's increment ζ, shared by its two elements and its
/// node terms (computed once per evaluation): τ(ζ), τ(ζ/2) and, for
/// Jacobians (double), dτ at both.
template <typename T>
struct NodeMaps {
  Se3T<T> tau, tau_half;
  Matrix6 dtau, dtau_half;
};

/// In place (the scheme's buffers: no copy of the 6×6 blocks).
template <typename Map, typename T>
void node_maps(const Vector6T<T>& zeta, bool jacobian, NodeMaps<T>* m) {
  const Vector6T<T> half = zeta / T(2);
  m->tau = Map::tau(zeta);
  m->tau_half = Map::tau(half);
  if constexpr (std::is_same_v<T, double>) {
    if (jacobian) {
      m->dtau = Map::dtau(zeta);
      m->dtau_half = Map::dtau(half);
    }
  }
}
template <typename Map, typename T>
NodeMaps<T> node_maps(const Vector6T<T>& zeta, bool jacobian) {
  NodeMaps<T> m;
  node_maps<Map, T>(zeta, jacobian, &m);
  return m;
}

/// Jacobians of an element's forces in z = (ζ_a, ζ_b) (double only), and
/// the kernel's intermediate Jacobians (workspace).
struct ElementJacobian {
  Matrix6x12 force_a, force_b;
  Matrix6x12 D_hnew, J_rho, J_grad, D_Y, J_rhom, J_q2;
  Row12 J_energy;
  Matrix6 Dinv_m;
};

/// (3.5)–(3.8), (3.11) for one element at z = (ζ_a, ζ_b); with `jac` (T =
/// double only) also ∂F_a/∂z, ∂F_b/∂z by the rules of the file comment.
/// want_B: also B and Simpson's c_S where its weight is 0 (the diagnostic
/// evaluation of energy_momentum_element; the scheme passes false).
template <typename Map, typename T>
void element_kernel(const ElementFrame& f, const Vector6T<T>& za, const Vector6T<T>& zb,
                    const NodeMaps<T>& ma, const NodeMaps<T>& mb, ElementTerms<T>* out,
                    bool want_B, ElementJacobian* jac = nullptr) {
  using std::abs;  // ceres::abs, ceres::sqrt for Jets by ADL
  using std::sqrt;
  constexpr bool kHand = std::is_same_v<T, double>;
  const bool J = kHand && jac != nullptr;
  // Ad_h, Ad_{h⁻¹}: only the Jacobians use them as matrices.
  Matrix6 Ad_h, Ad_h_inv;
  if (J) {
    Ad_h = f.h.Ad();
    Ad_h_inv = f.h_inv.Ad();
  }
  const Se3T<T> h = f.h.cast<T>();
  const Se3T<T> h_inv = f.h_inv.cast<T>();
  const T ell(f.ell);
  const Vector6T<T> W6 = f.W6.cast<T>();
  // (3.5): new relative pose τ_a⁻¹ h τ_b = h τ(ρ). Both maps commute with
  // conjugation, g τ(x) g⁻¹ = τ(Ad_g x), so h⁻¹τ(ζ_a)⁻¹h = τ(−ẑ_a) with
  // ẑ_a = Ad_{h⁻¹}ζ_a, and τ(ρ) = τ(−ẑ_a) τ(ζ_b). ρ then rounds at ε|ζ|,
  // not at ε(ℓ + |h.r|) as h⁻¹τ(ζ_a)⁻¹hτ(ζ_b) does.
  // Cayley composes the poses without forming their products
  // (CayleyMap::tau_inv_of_product): τ(ρ) has the translation
  // r_ρ = cay(−ω̂_a) t_b + t(−ẑ_a), h τ(ρ) the translation h.R r_ρ + h.r, and
  // h's rotation the coordinates of x₀ = τ⁻¹(h) (at ρ = 0, x_new = x₀ exactly).
  // The same for x_mid and ρ_m below. Exp composes the matrices.
  constexpr bool kCayley = std::is_same_v<Map, CayleyMap>;
  const Se3T<T>& tb = mb.tau;
  const Vector6T<T> za_hat = adjoint_action<T>(h_inv, za);
  // Cayley: τ⁻¹(h g) for g with rotation coordinates w and translation t.
  auto through_h = [&](const Vector3T<T>& w, const Vector3T<T>& t) {
    return CayleyMap::tau_inv_of_product<T>(Vector3T<T>(angular(f.x_old).template cast<T>()), w,
                                            Vector3T<T>(h.R * t + h.r));
  };
  Vector6T<T> rho, x_new;
  if constexpr (kCayley) {
    const Vector3T<T> wa = -angular(za_hat);
    const Vector3T<T> r_rho =
        CayleyMap::rotate<T>(wa, tb.r) + CayleyMap::translation<T>(Vector6T<T>(-za_hat));
    rho = CayleyMap::tau_inv_of_product<T>(wa, Vector3T<T>(angular(zb)), r_rho);
    x_new = through_h(Vector3T<T>(angular(rho)), r_rho);
  } else {
    const Se3T<T> tau_rho = Se3T<T>(Map::tau(Vector6T<T>(-za_hat))) * tb;
    rho = Map::tau_inv(tau_rho);
    x_new = Map::tau_inv(Se3T<T>(h * tau_rho));
  }
  const Vector6T<T> strain_new = x_new / ell - f.eta0.cast<T>();
  const Vector6T<T> stress_new = f.stiffness.cast<T>().cwiseProduct(strain_new);
  const T energy_new = T(0.5) * ell * strain_new.dot(stress_new);
  // Hand Jacobians: every quantity q has Jq = ∂q/∂z (rows of q, 12 columns).
  if constexpr (kHand) {
    if (J) {
      const Se3 ta_inv = ma.tau.inverse();
      Matrix6x12& D_hnew = jac->D_hnew;
      D_hnew.leftCols<6>() = -(ta_inv.Ad() * ma.dtau);
      D_hnew.rightCols<6>() = Se3(ta_inv * h).Ad() * mb.dtau;
      jac->J_rho = (Map::dtau_inv(rho) * Ad_h_inv) * D_hnew;
      jac->J_energy = (stress_new.transpose() * Map::dtau_inv(x_new)) * D_hnew;
    }
  }
  // ∇Φ_e(ρ/2) = dτ_{ρ/2}ᵀ Ad_hᵀ dτ⁻¹_{ℓη}ᵀ λ at η = τ⁻¹(h τ(ρ/2))/ℓ.
  const Vector6T<T> rho2 = rho / T(2);
  Vector6T<T> x_mid;
  if constexpr (kCayley)
    x_mid = through_h(Vector3T<T>(angular(rho2)), CayleyMap::translation<T>(rho2));
  else
    x_mid = Map::tau_inv(Se3T<T>(h * Map::tau(rho2)));
  const Vector6T<T> lambda =
      f.stiffness.cast<T>().cwiseProduct(Vector6T<T>(x_mid / ell - f.eta0.cast<T>()));
  const Vector6T<T> y_mid = Map::dtau_inv_transpose_times(x_mid, lambda);
  const Vector6T<T> w_mid = coadjoint<T>(h, y_mid);
  Vector6T<T> grad = Map::dtau_transpose_times(rho2, w_mid);
  if constexpr (kHand) {
    if (J) {
      const Matrix6 dt2 = Map::dtau(rho2);
      const Matrix6 dinv_mid = Map::dtau_inv(x_mid);
      // ∂x_mid/∂ρ = dτ⁻¹_{x_mid} Ad_h dτ_{ρ/2} / 2
      const Matrix6 X = (0.5 * dinv_mid) * (Ad_h * dt2);
      // ∂y/∂x_mid = P(x_mid, λ) + dτ⁻¹ᵀ ℂ/ℓ;  ∂∇Φ/∂ρ = dt2ᵀ(Ad_hᵀ ∂y/∂x_mid X − P(ρ/2, ∇Φ)/2)
      const Matrix6 Y = Map::dtau_inv_transpose_jacobian(x_mid, lambda) +
                        dinv_mid.transpose() * (f.stiffness / f.ell).asDiagonal();
      const Matrix6 G = dt2.transpose() * (Ad_h.transpose() * (Y * X) -
                                           0.5 * Map::dtau_inv_transpose_jacobian(rho2, grad));
      jac->J_grad = G * jac->J_rho;
    }
  }
  // Absolute rounding ν of ℓη (the strains) in the W-norm: pose products
  // round at ε times their translations and ℓ.
  auto w_norm = [&](const Vector6T<T>& x) {
    return std::sqrt(value(T(x.dot(Vector6T<T>(W6.cwiseProduct(x))))));
  };
  auto dual_norm = [&](const Vector6T<T>& y) {
    return std::sqrt(value(T(y.dot(Vector6T<T>(f.W6_inv.cast<T>().cwiseProduct(y))))));
  };
  const double z_norm = w_norm(za) + w_norm(zb);
  const double nu = kEps * (f.ell + f.hr_norm + z_norm);
  // The rounding of ρ and of D̃z (3.8): by conjugation both are formed from
  // ζ_b and ẑ_a = Ad_{h⁻¹}ζ_a, which rounds at ε(1 + |h.r|/ℓ)|ζ_a|_W; the
  // products of near-identity poses add ε|ζ|. Not ε ℓ: on a string |ζ|_W is
  // 1e-3 ℓ, and a threshold at ν would drop (3.8)'s rank-one term where it
  // is resolved, leaving its energy (a struck piano string: 6e-12 of K + V).
  const double nu_d = kEps * (1 + f.hr_norm / f.ell) * z_norm;
  // (3.6) with its removable singularity at ρ → 0. c = Φ_e(ρ) − Φ_e(0) −
  // ∇Φ_e(ρ/2)·ρ rounds at ε|Φ| + |∇Φ|ν (the strains of h τ(ρ) and h round at
  // ε|h.r|), far above its value O(|ρ|³) on a string; there it is taken by
  // Simpson's rule on g(s) = dΦ_e(sρ)/ds = ∇Φ_e(sρ)·ρ,
  //   c_S = (g(0) + g(1) − 2g(½))/6 = ρ·(∇Φ_e(0) + ∇Φ_e(ρ) − 2∇Φ_e(ρ/2))/6,
  // whose terms round at ε|∇Φ||ρ|: the correction c_S Wρ/(ρ·Wρ) then rounds
  // like ∇Φ itself, with no singularity, and c − c_S = O(|ρ|⁵). Blend
  // (smoothstep σ of |c|/c₀; c₀ the rounding of c):
  //   c̄ = σ c + (1 − σ) γ c_S,   γ = σ(|ρ|_W/(kSimpsonFloor ℓ)),
  // C¹ in ζ (a hard switch made the force jump and Newton stall on the jump:
  // 4.6e-12, a beam thrown against a clamp). What σ < 1 leaves of the energy
  // balance is (1 − σ)(c − γc_S), O(|ρ|⁵). Dropping the correction instead
  // would leave c, of one sign (a lossless struck piano string then drifts
  // by 1.3e-10 of K + V per second).
  const T grad_rho = grad.dot(rho);
  const T c = energy_new - T(f.energy_old) - grad_rho;
  const double c_noise =
      kKappaEnergy * (kEps * (abs_value(energy_new) + std::abs(f.energy_old)) +
                      dual_norm(grad) * nu);
  out->c_ratio = abs_value(c) / c_noise;
  out->c = value(c);
  const Vector6T<T> Wrho = W6.cwiseProduct(rho);
  const T den_r = rho.dot(Wrho);
  const double rho_w = std::sqrt(value(den_r));
  const double gate_x = rho_w / (kSimpsonFloor * f.ell);
  out->simpson_ratio = gate_x;
  const T s = abs_value(c) > c_noise ? smooth_switch(T(abs(c) / T(c_noise))) : T(0);
  const bool exact_part = value(s) > 0;
  // Where σ = 1, c_S has no weight: computed then only as a diagnostic.
  const bool simpson_part = gate_x > 1 && (value(s) < 1 || want_B);
  // (3.14): inside the blend, σ(|c|/c₀) follows the rounding of c (c₀/κ_c):
  // the correction then rounds by σ'/κ_c · |c − γc_S|/(ρ·Wρ) |Wρ| (mapped to
  // the nodes below).
  Vector6 c_blend_rounding = Vector6::Zero();
  if (exact_part || simpson_part) {
    T num = exact_part ? T(s * c) : T(0);
    T c_s(0), gamma(0);
    Vector6T<T> w_new = Vector6T<T>::Zero();
    if (simpson_part) {
      // g(1) = ∇Φ_e(ρ)·ρ with ∇Φ_e(ρ) = dτ_ρᵀ w_new, w_new = Ad_hᵀ dτ⁻¹_{x_new}ᵀ λ_new:
      // g(1) = w_new·dτ_ρρ; g(0) = ∇Φ_e(0)·ρ, g(½) = grad_rho.
      w_new = coadjoint<T>(h, Map::dtau_inv_transpose_times(x_new, stress_new));
      c_s = (T(f.w_old.cast<T>().dot(rho)) + T(w_new.dot(Map::dtau_along(rho))) - T(2) * grad_rho) /
            T(6);
      if constexpr (kHand)
        gamma = smooth_switch(gate_x);
      else
        gamma = smooth_switch(T(sqrt(den_r) / T(kSimpsonFloor * f.ell)));
      num += (T(1) - s) * gamma * c_s;
      out->c_simpson = value(c_s);
    }
    const T coef = num / den_r;
    const double ds = smooth_switch_derivative(abs_value(c) / c_noise);
    if (ds > 0)
      for (int i = 0; i < 6; ++i)
        c_blend_rounding[i] = ds / kKappaEnergy * abs_value(T(c - gamma * c_s)) / value(den_r) *
                              abs_value(Wrho[i]);
    if constexpr (kHand) {
      if (J) {
        const Matrix6x12& J_rho = jac->J_rho;
        Matrix6x12& J_grad = jac->J_grad;
        const Row12 J_c = jac->J_energy - (rho.transpose() * J_grad + grad.transpose() * J_rho);
        const double ds_dc = ds * (c > 0 ? 1.0 : -1.0) / c_noise;  // ∂σ/∂c
        // ∂c̄ = (σ + σ_c (c − γ c_S)) ∂c + (1 − σ)(γ ∂c_S + c_S ∂γ)
        Row12 J_num = (s + ds_dc * (c - gamma * c_s)) * J_c;
        if (simpson_part && s < 1) {
          const Matrix6 dinv_new = Map::dtau_inv(x_new);
          const Matrix6 Y_new = Map::dtau_inv_transpose_jacobian(x_new, stress_new) +
                                dinv_new.transpose() * (f.stiffness / f.ell).asDiagonal();
          // ∂x_new/∂z = dτ⁻¹_{x_new} 𝒟h_new; ∇Φ_e(ρ) = dτ_ρᵀ w_new
          const Matrix6x12 J_wnew = Ad_h.transpose() * (Y_new * (dinv_new * jac->D_hnew));
          const Matrix6 dt_rho = Map::dtau(rho);
          const Vector6 grad_new = dt_rho.transpose() * w_new;
          const Vector6 second = f.w_old + grad_new - 2 * grad;  // grad: ∇Φ_e(ρ/2) still
          const Matrix6x12 J_grad_new =
              dt_rho.transpose() *
              (J_wnew - Map::dtau_inv_transpose_jacobian(rho, grad_new) * J_rho);
          const Row12 J_cs =
              (second.transpose() * J_rho + rho.transpose() * (J_grad_new - 2 * J_grad)) / 6;
          const Row12 J_gamma = smooth_switch_derivative(gate_x) / (kSimpsonFloor * f.ell) /
                                rho_w * (Wrho.transpose() * J_rho);
          J_num += (1 - s) * (gamma * J_cs + c_s * J_gamma);
        }
        const Row12 J_den = 2 * Wrho.transpose() * J_rho;
        const Row12 J_coef = (J_num - coef * J_den) / den_r;
        J_grad += Wrho * J_coef + coef * f.W6.asDiagonal() * J_rho;
      }
    }
    grad += coef * Wrho;
  }
  // (3.11): Kelvin–Voigt stress λ̄_v = diag(τ)ℂ ρ/(ℓΔt) joins ∇̄Φ_e, so that
  // F̄ = Bᵀ(∇̄Φ_e + λ̄_v) and its work is λ̄_v·Bz = λ̄_v·ρ ≥ 0.
  if (f.viscous) {
    const Vector6T<T> lambda_v = f.viscosity.cast<T>().cwiseProduct(rho);
    out->dissipation = lambda_v.dot(rho);
    grad += lambda_v;
    if constexpr (kHand) {
      if (J) jac->J_grad += f.viscosity.asDiagonal() * jac->J_rho;
    }
  }
  // (3.7): D̃ = dτ⁻¹_{ρ_m} [−A, A Ad_h], A = Ad_Y, Y = h⁻¹ τ(ζ_a/2)⁻¹, applied
  // as adjoint/coadjoint actions (no 6×6 products in the value path). By
  // conjugation (above) Yh = τ(−ẑ_a/2), so Y = τ(−ẑ_a/2) h⁻¹.
  const Se3T<T>& tb_half = mb.tau_half;
  const Se3T<T> Yh = Map::tau(Vector6T<T>(-za_hat / T(2)));
  Vector6T<T> rho_m;
  if constexpr (kCayley)
    rho_m = CayleyMap::tau_inv_of_product<T>(Vector3T<T>(-angular(za_hat) / T(2)),
                                             Vector3T<T>(angular(zb) / T(2)),
                                             Vector3T<T>(Yh.R * tb_half.r + Yh.r));
  else
    rho_m = Map::tau_inv(Se3T<T>(Yh * tb_half));
  // d = ζ_b − ẑ_a, the non-rigid part of z (zero exactly on S): D̃z and Qz
  // are linear in d, so computing them from d loses nothing to cancellation
  // when z is nearly rigid.
  const Vector6T<T> d = zb - za_hat;
  // D̃z = dτ⁻¹_{ρ_m} Ad_Y (Ad_h ζ_b − ζ_a) = dτ⁻¹_{ρ_m} Ad_{Yh} d
  const Vector6T<T> q2 = adjoint_action<T>(Yh, d);
  const Vector6T<T> Dz = Map::dtau_inv_times(rho_m, q2);
  const Vector6T<T> defect = rho - Dz;  // ρ − D̃z = O(|z|·|Qz|)
  const Vector6T<T> Wdefect = W6.cwiseProduct(defect);
  const double defect_norm = std::sqrt(value(T(defect.dot(Wdefect))));
  out->defect_ratio = defect_norm / (kKappa * nu_d);
  // D̃ᵀ∇̄Φ: node b Ad_hᵀ Ad_Yᵀ dτ⁻¹_{ρ_m}ᵀ∇̄Φ = Ad_{Yh}ᵀ v₁, node a
  // −Ad_Yᵀ v₁ = −Ad_{h⁻¹}ᵀ (node b's): the two cancel in the momentum map to
  // the rounding of one coadjoint action.
  const Vector6T<T> v1 = Map::dtau_inv_transpose_times(rho_m, grad);
  out->force_b = coadjoint<T>(Yh, v1);
  out->force_a = -coadjoint<T>(h_inv, out->force_b);
  if ((c_blend_rounding.array() != 0.0).any()) {
    // |Ad_Yᵀ| |dτ⁻¹_{ρ_m}ᵀ| and |Ad_hᵀ| applied to the c blend's rounding.
    const Matrix6T<T> AdY = Se3T<T>(Yh * h_inv).Ad(), Dinv = Map::dtau_inv(rho_m);
    Matrix6 Ay, Dm;
    for (int i = 0; i < 6; ++i)
      for (int j = 0; j < 6; ++j) {
        Ay(i, j) = abs_value(AdY(i, j));
        Dm(i, j) = abs_value(Dinv(i, j));
      }
    const Vector6 ra = Ay.transpose() * (Dm.transpose() * c_blend_rounding);
    out->rounding_a += ra;
    out->rounding_b += f.h.Ad().cwiseAbs().transpose() * ra;
  }
  if constexpr (kHand) {
    if (J) {
      Matrix6x12& D_Y = jac->D_Y;
      Matrix6x12& J_rhom = jac->J_rhom;
      Matrix6x12& J_q2 = jac->J_q2;
      Matrix6& Dinv_m = jac->Dinv_m;
      const Matrix6 Ad_Y = Se3(Yh * h_inv).Ad();
      D_Y.leftCols<6>() = -0.5 * (Ad_Y * ma.dtau_half);
      D_Y.rightCols<6>().setZero();
      Dinv_m = Map::dtau_inv(rho_m);
      J_rhom.leftCols<6>() = Dinv_m * D_Y.leftCols<6>();
      J_rhom.rightCols<6>() = Dinv_m * (0.5 * (Yh.Ad() * mb.dtau_half));
      // q2 = Ad_Y Ad_h d, ∂d/∂z = [−Ad_{h⁻¹}, I]: Ad_Y Ad_h ∂d = Ad_Y [−I, Ad_h].
      J_q2.leftCols<6>() = -Ad_Y - ad<double>(q2) * D_Y.leftCols<6>();
      J_q2.rightCols<6>() = Ad_Y * Ad_h;
      Matrix6x12 J_v1 = Map::dtau_inv_transpose_jacobian(rho_m, grad) * J_rhom +
                        Dinv_m.transpose() * jac->J_grad;
      J_v1.leftCols<6>() += coadjoint_matrix(v1) * D_Y.leftCols<6>();
      const Matrix6x12 J_pull = Ad_Y.transpose() * J_v1;
      jac->force_a = -J_pull;
      jac->force_b = Ad_h.transpose() * J_pull;
    }
  }
  if (want_B) {
    const Matrix6T<T> Dt = Map::dtau_inv(rho_m);
    const Matrix6T<T> A = Se3T<T>(Yh * h_inv).Ad();
    const Matrix6T<T> Da = -(Dt * A);
    const Matrix6T<T> Db = Dt * (A * f.h.Ad().cast<T>());
    for (int i = 0; i < 6; ++i)
      for (int j = 0; j < 6; ++j) {
        out->B(i, j) = value(Da(i, j));
        out->B(i, 6 + j) = value(Db(i, j));
      }
  }
  // (3.8) with its removable singularity at ρ − D̃z → 0 (|Qz| → 0).
  // Dropped when below the rounding ν_d of ρ and D̃z, blended in up to 2κν_d
  // (as c above: no jump of the force).
  if (defect_norm > kKappa * nu_d) {
    // Qz = Q(0, d) = (−k, d − Ad_{h⁻¹}k),  k = G⁻¹ Ad_{h⁻¹}ᵀ W₆ d.
    const Vector6T<T> k = f.K.cast<T>() * d;
    const Vector6T<T> ua = -k, ub = d - adjoint_action<T>(h_inv, k);
    const Vector6T<T> Wua = W6.cwiseProduct(ua), Wub = W6.cwiseProduct(ub);
    const T den = Wua.dot(ua) + Wub.dot(ub);
    T sd;
    if constexpr (kHand)
      sd = defect_norm;
    else
      sd = sqrt(T(defect.dot(Wdefect)));
    const T blend = smooth_switch(T(sd / T(kKappa * nu_d)));
    const T num = defect.dot(grad);
    const T coef = blend * num / den;
    // (3.14): ρ and D̃z are O(|z|), their difference O(|z||Qz|), so the
    // defect carries their absolute rounding ν_d, amplified by |∇̄Φ|/|Qz|²_W
    // (a prestress: |∇̄Φ| ≈ T however small the motion).
    // Inside the blend (1 < x < 2), σ(x) follows the defect's rounding too
    // (δx = ν_d/(κν_d) = 1/κ): another σ'(x)/κ · |(ρ − D̃z)·∇̄Φ|/(Qz·WQz).
    const double x_blend = value(sd) / (kKappa * nu_d);
    const double coef_rounding = (value(blend) * nu_d * dual_norm(grad) +
                                  smooth_switch_derivative(x_blend) / kKappa * abs_value(num)) /
                                 value(den);
    for (int i = 0; i < 6; ++i) {
      out->rounding_a[i] = coef_rounding * abs_value(Wua[i]);
      out->rounding_b[i] = coef_rounding * abs_value(Wub[i]);
    }
    if constexpr (kHand) {
      if (J) {
        const Matrix6x12& J_rho = jac->J_rho;
        const Matrix6x12& J_grad = jac->J_grad;
        const Matrix6x12& J_rhom = jac->J_rhom;
        const Matrix6x12& J_q2 = jac->J_q2;
        const Matrix6& Dinv_m = jac->Dinv_m;
        // cᵀ ∂(ρ − D̃z)/∂z for a fixed vector c (file comment):
        // cᵀJρ − q2ᵀ P(ρ_m, c) Jρ_m − (dτ⁻¹_{ρ_m}ᵀ c)ᵀ J_q2.
        auto defect_row = [&](const Vector6& cvec) -> Row12 {
          return cvec.transpose() * J_rho -
                 (q2.transpose() * Map::dtau_inv_transpose_jacobian(rho_m, cvec)) * J_rhom -
                 (Dinv_m.transpose() * cvec).transpose() * J_q2;
        };
        Matrix6x12 J_d;
        J_d.leftCols<6>() = -Ad_h_inv;
        J_d.rightCols<6>().setIdentity();
        const Matrix6x12 J_k = f.K * J_d;
        const Matrix6x12 J_ua = -J_k;
        const Matrix6x12 J_ub = J_d - Ad_h_inv * J_k;
        const Row12 J_den = 2 * (Wua.transpose() * J_ua + Wub.transpose() * J_ub);
        const Row12 J_sd = defect_row(Wdefect) / sd;
        const double db = smooth_switch_derivative(sd / (kKappa * nu_d)) / (kKappa * nu_d);
        const Row12 J_num = defect_row(grad) + defect.transpose() * J_grad;
        const Row12 J_coef = (num * db * J_sd + blend * J_num - coef * J_den) / den;
        jac->force_a += Wua * J_coef + coef * f.W6.asDiagonal() * J_ua;
        jac->force_b += Wub * J_coef + coef * f.W6.asDiagonal() * J_ub;
      }
    }
    out->force_a += coef * Wua;
    out->force_b += coef * Wub;
    if (want_B) {
      for (int i = 0; i < 6; ++i)
        for (int j = 0; j < 6; ++j) {
          out->B(i, j) += value(blend) * value(defect[i]) * value(Wua[j]) / value(den);
          out->B(i, 6 + j) += value(blend) * value(defect[i]) * value(Wub[j]) / value(den);
        }
    }
  }
  out->rho = rho;
  out->gradient = grad;
  out->energy_new = energy_new;
}

/// The double kernel with every callee inlined into it (what the scheme
/// runs: fewer calls and better scheduling of the fixed-size products; the
/// scheme's element and node terms are flattened the same way, so that the
/// kernel's and the maps' results are written where they are kept, not
/// returned and copied). The Jet instantiations of the tests go without:
/// flattened, they take many minutes to compile; so does a sanitized build
/// (over 20 minutes for this one function under -fsanitize=address), which
/// therefore goes without too.
#if defined(__SANITIZE_ADDRESS__)
#define LIEBEAM_FLATTEN
#else
#define LIEBEAM_FLATTEN [[gnu::flatten]]
#endif
template <typename Map>
LIEBEAM_FLATTEN inline void element_kernel_inlined(const ElementFrame& f, const Vector6& za,
                                                    const Vector6& zb, const NodeMaps<double>& ma,
                                                    const NodeMaps<double>& mb,
                                                    ElementTerms<double>* out, bool want_B,
                                                    ElementJacobian* jac) {
  element_kernel<Map, double>(f, za, zb, ma, mb, out, want_B, jac);
}

/// The same with the node maps computed here.
template <typename Map, typename T>
void element_kernel(const ElementFrame& f, const Vector6T<T>& za, const Vector6T<T>& zb,
                    ElementTerms<T>* out, bool want_B, ElementJacobian* jac = nullptr) {
  const bool J = jac != nullptr;
  element_kernel<Map, T>(f, za, zb, node_maps<Map, T>(za, J), node_maps<Map, T>(zb, J), out,
                         want_B, jac);
}

/// (3.9): s with ω × s = t(ζ) − v.
template <typename Map, typename T>
Vector3T<T> load_arm(const Vector6T<T>& zeta) {
  if constexpr (std::is_same_v<Map, CayleyMap>) {
    // t − v = (I − ω^/2)⁻¹ v − v = ½ ω × t.
    return T(0.5) * CayleyMap::tau<T>(zeta).r;
  } else {
    // t − v = (b W + c W²) v = ω × (b v + c ω × v).
    const Vector3T<T> w = angular(zeta), v = linear(zeta);
    const auto k = detail::so3_coefficients(T(w.squaredNorm()));
    return k.b * v + k.c * w.cross(v);
  }
}

/// ∂t(ζ)/∂ζ of the translation t of τ(ζ): δt = ε_v − t × ε_ω, ε = dτ_ζ δζ.
inline Eigen::Matrix<double, 3, 6> translation_jacobian(const Vector3& t, const Matrix6& dtau) {
  return -hat3<double>(t) * dtau.topRows<3>() + dtau.bottomRows<3>();
}

/// ∂s/∂ζ of load_arm.
template <typename Map>
Eigen::Matrix<double, 3, 6> load_arm_jacobian(const Vector6& zeta, const Vector3& t,
                                              const Matrix6& dtau) {
  if constexpr (std::is_same_v<Map, CayleyMap>) {
    return 0.5 * translation_jacobian(t, dtau);  // s = ½ t
  } else {
    // s = b v + c ω×v: ∂s/∂ω = 2(b' v + c' ω×v)ωᵀ − c v^, ∂s/∂v = b I + c ω^,
    // b' = q₂ − c/2, c' = −q₃ (derivatives in θ²).
    const Vector3 w = angular(zeta), v = linear(zeta);
    const auto k = detail::so3_coefficients(w.squaredNorm());
    const double db = k.q2 - 0.5 * k.c, dc = -k.q3;
    Eigen::Matrix<double, 3, 6> out;
    out.leftCols<3>() = 2 * (db * v + dc * w.cross(v)) * w.transpose() - k.c * hat3<double>(v);
    out.rightCols<3>() = k.b * Matrix3::Identity() + k.c * hat3<double>(w);
    return out;
  }
}

/// s of (3.9) given τ(ζ) (Cayley: ½t, without a second map).
template <typename Map, typename T>
Vector3T<T> load_arm(const Vector6T<T>& zeta, const Se3T<T>& tau) {
  if constexpr (std::is_same_v<Map, CayleyMap>) {
    return T(0.5) * tau.r;
  } else {
    return load_arm<Map, T>(zeta);
  }
}

/// f̄ of (3.9) for the spatial load (M, F) at pose g and increment ζ, with
/// τ = τ(ζ); exactly zero without a load.
template <typename Map, typename T>
Vector6T<T> body_load_bar(const Se3& g, const Vector6& spatial, const Vector6T<T>& zeta,
                          const Se3T<T>& tau) {
  if ((spatial.array() == 0.0).all()) return Vector6T<T>::Zero();
  const Vector3 M = g.R.transpose() * angular(spatial);
  const Vector3 F = g.R.transpose() * linear(spatial);
  const Vector3T<T> s = load_arm<Map, T>(zeta, tau);
  return twist<T>(Vector3T<T>(M.cast<T>() + s.cross(F.cast<T>())), F.cast<T>());
}
template <typename Map, typename T>
Vector6T<T> body_load_bar(const Se3& g, const Vector6& spatial, const Vector6T<T>& zeta) {
  return body_load_bar<Map, T>(g, spatial, zeta, Se3T<T>(Map::tau(zeta)));
}

/// Node terms of (3.4): M ζ/Δt − ½μ − ½ Ad_{τ(ζ)}ᵀ(μ + Δt f̄ − c M ζ), with
/// (3.12)'s c = mass_damping; f̄ of (3.9) into *load_bar; the Jacobian
/// ∂/∂ζ = diag(M)/Δt − ½ Ad_τᵀ (k̃ dτ_ζ + Δt ∂f̄/∂ζ − c diag(M)) if `jac`.
template <typename Map, typename T>
Vector6T<T> node_residual(const Vector6T<T>& z, const NodeMaps<T>& maps, const Vector6& M,
                          const Vector6& mu, const Se3& g, const Vector6& spatial_load, double dt,
                          double mass_damping, Vector6T<T>* load_bar, Matrix6* jac = nullptr) {
  const Vector6T<T> fbar = body_load_bar<Map, T>(g, spatial_load, z, maps.tau);
  Vector6T<T> kick = mu.cast<T>() + T(dt) * fbar;
  if (mass_damping != 0) kick -= (mass_damping * M).cast<T>().cwiseProduct(z);  // (3.12)
  const Se3T<T>& tau = maps.tau;
  const Vector6T<T> r = (M / dt).cast<T>().cwiseProduct(z) - T(0.5) * mu.cast<T>() -
                        T(0.5) * coadjoint<T>(tau, kick);
  *load_bar = fbar;
  if constexpr (std::is_same_v<T, double>) {
    if (jac) {
      const Matrix6& dtau = maps.dtau;
      Matrix6 inner = coadjoint_matrix(kick) * dtau;
      if (linear(spatial_load).squaredNorm() != 0) {
        const Vector3 F = g.R.transpose() * linear(spatial_load);
        inner.topRows<3>() -= dt * hat3<double>(F) * load_arm_jacobian<Map>(z, tau.r, dtau);
      }
      if (mass_damping != 0) inner -= (mass_damping * M).asDiagonal();
      *jac = Matrix6((M / dt).asDiagonal()) - 0.5 * (tau.Ad().transpose() * inner);
    }
  }
  return r;
}

/// The same with the node maps computed here.
template <typename Map, typename T>
Vector6T<T> node_residual(const Vector6T<T>& z, const Vector6& M, const Vector6& mu, const Se3& g,
                          const Vector6& spatial_load, double dt, double mass_damping,
                          Vector6T<T>* load_bar, Matrix6* jac = nullptr) {
  return node_residual<Map, T>(z, node_maps<Map, T>(z, jac != nullptr), M, mu, g, spatial_load,
                               dt, mass_damping, load_bar, jac);
}

/// (3.13) driven pin: X(ζ) r_v = R_τᵀ((s − t) × R_τ r_v), the rotational rows
/// of Ad_τᵀ (s × F, F) for the reaction F = R_τ r_v (τ = τ(ζ) = (R_τ, t), s of (3.9)).
template <typename Map, typename T>
Vector3T<T> pin_arm_times(const Vector6T<T>& zeta, const Vector3T<T>& rv) {
  const Se3T<T> tau = Map::tau(zeta);
  const Vector3T<T> arm = load_arm<Map, T>(zeta) - tau.r;
  return tau.R.transpose() * Vector3T<T>(arm.cross(Vector3T<T>(tau.R * rv)));
}

/// ∂(X(ζ) r_v)/∂ζ at fixed r_v: with ε = dτ_ζ δζ, q = R_τ r_v, p = (s − t) × q,
/// δ(X r_v) = R_τᵀ[−q^ (∂s − ∂t) δζ + (p^ − (s − t)^ q^) ε_ω].
template <typename Map>
Eigen::Matrix<double, 3, 6> pin_arm_jacobian(const Vector6& zeta, const Vector3& rv) {
  const Se3 tau = Map::tau(zeta);
  const Matrix6 dtau = Map::dtau(zeta);
  const Vector3 arm = load_arm<Map, double>(zeta) - tau.r;
  const Vector3 q = tau.R * rv;
  const Vector3 p = arm.cross(q);
  const Matrix3 Q = hat3<double>(q);
  const Eigen::Matrix<double, 3, 6> J_arm =
      load_arm_jacobian<Map>(zeta, tau.r, dtau) - translation_jacobian(tau.r, dtau);
  return tau.R.transpose() *
         (-Q * J_arm + (hat3<double>(p) - hat3<double>(arm) * Q) * dtau.topRows<3>());
}

}  // namespace liebeam::detail::em
