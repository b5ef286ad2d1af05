#pragma once
/// @file retraction.hpp
/// Retractions τ: se(3) → SE(3) (Cayley and exponential), their inverses and
/// their right-trivialised tangent maps.
///
/// Twists are ξ = (ω, v), angular part first. The tangent map is
/// right-trivialised [Demoures 2015, §2; docs/design.md §1]:
/// <pre>
///   δ(τ(x)) τ(x)⁻¹ = dτ_x δx,          dτ⁻¹_x := (dτ_x)⁻¹
///   identity used everywhere:          dτ⁻¹_x Ad_{τ(x)} = dτ⁻¹_{−x}     (1)
/// </pre>
/// Each map is a struct of static, scalar-templated functions so that the
/// integrators are compiled once per map (no dispatch inside a step) and
/// ceres::Jet flows through them. `Retraction` selects one at run time.
///
/// @note Barfoot's "left Jacobian" of SE(3) is our right-trivialised dexp,
///       after permuting (ρ, φ) → (ω, v).

#include <string>
#include <string_view>

#include "liebeam/se3.hpp"

namespace liebeam {

/// The Cayley map [docs/design.md §1, (checked)]:
/// <pre>
///   cay(ξ) = (cay(ω), (I − ω^/2)⁻¹ v),  cay(ω) = I + 4/(4+|ω|²) (ω^ + ω^²/2)
///   (I − ω^/2)⁻¹ = I + (2ω^ + ω^²)/(4+|ω|²)
///   dcay⁻¹_ξ = [[I − ω^/2 + ω ωᵀ/4, 0], [−½ (I − ω^/2) v^, I − ω^/2]]
/// </pre>
/// Rational in ξ: no branches, exact under automatic differentiation. Its
/// inverse exists for rotation angles < π.
struct CayleyMap {
  static constexpr const char* kName = "cayley";

  /// R = I + k(ω^ + ½ω^²), t = (I − ω^/2)⁻¹ v = v + ¼k(2 ω×v + ω×(ω×v)),
  /// k = 4/(4 + |ω|²), with ω^² = ωωᵀ − |ω|²I (no 3×3 products: the coupled
  /// schemes evaluate it twice per node and iteration).
  template <typename T>
  static Se3T<T> tau(const Vector6T<T>& xi) {
    const Vector3T<T> w = angular(xi);
    const T w2 = w.squaredNorm();
    const T k = T(4) / (T(4) + w2);
    const T kh = k / T(2);
    Matrix3T<T> R = kh * (w * w.transpose());
    R.diagonal().array() += T(1) - kh * w2;
    const Vector3T<T> kw = k * w;
    R(0, 1) -= kw.z();
    R(1, 0) += kw.z();
    R(0, 2) += kw.y();
    R(2, 0) -= kw.y();
    R(1, 2) -= kw.x();
    R(2, 1) += kw.x();
    return Se3T<T>(R, translation(xi));
  }

  /// The translation t of τ(ξ) alone (no rotation matrix).
  template <typename T>
  static Vector3T<T> translation(const Vector6T<T>& xi) {
    const Vector3T<T> w = angular(xi), v = linear(xi);
    const T k = T(4) / (T(4) + w.squaredNorm());
    const Vector3T<T> wv = w.cross(v);
    return v + (k / T(4)) * (T(2) * wv + w.cross(wv));
  }

  /// cay(ω) x without the matrix: x + k(ω×x + ½ ω×(ω×x)).
  template <typename T>
  static Vector3T<T> rotate(const Vector3T<T>& w, const Vector3T<T>& x) {
    const T k = T(4) / (T(4) + w.squaredNorm());
    const Vector3T<T> wx = w.cross(x);
    return x + k * (wx + T(0.5) * w.cross(wx));
  }

  /// τ⁻¹(g₁g₂) from the Cayley coordinates ω₁, ω₂ of the two rotations and
  /// the product's translation r = R₁t₂ + t₁: the rotations compose as
  /// Rodrigues–Gibbs vectors (ω/2), cay(ω₁)cay(ω₂) = cay(ω) with
  /// <pre>
  ///   ω = (ω₁ + ω₂ + ½ ω₁×ω₂)/(1 − ¼ ω₁·ω₂),   v = r − ½ ω×r,
  /// </pre>
  /// no 3×3 product, and ω rounds at ε(|ω₁| + |ω₂|) (from the matrix, at ε).
  template <typename T>
  static Vector6T<T> tau_inv_of_product(const Vector3T<T>& w1, const Vector3T<T>& w2,
                                        const Vector3T<T>& r) {
    const Vector3T<T> w = (w1 + w2 + T(0.5) * w1.cross(w2)) / (T(1) - T(0.25) * w1.dot(w2));
    return twist<T>(w, Vector3T<T>(r - w.cross(r) / T(2)));
  }

  /// ω = 2 vee(R − Rᵀ)/(1 + tr R),  v = (I − ω^/2) r.
  template <typename T>
  static Vector6T<T> tau_inv(const Se3T<T>& g) {
    const Vector3T<T> w =
        T(2) * vee3<T>(Matrix3T<T>(g.R - g.R.transpose())) / (T(1) + g.R.trace());
    const Vector3T<T> v = g.r - w.cross(g.r) / T(2);
    return twist<T>(w, v);
  }

  template <typename T>
  static Matrix6T<T> dtau_inv(const Vector6T<T>& xi) {
    const Vector3T<T> w = angular(xi);
    const Matrix3T<T> I = Matrix3T<T>::Identity();
    const Matrix3T<T> C = I - hat3<T>(w) / T(2);
    Matrix6T<T> m = Matrix6T<T>::Zero();
    m.template topLeftCorner<3, 3>() = C + w * w.transpose() / T(4);
    m.template bottomLeftCorner<3, 3>() = -(C * hat3<T>(linear(xi))) / T(2);
    m.template bottomRightCorner<3, 3>() = C;
    return m;
  }

  /// dcay⁻¹_x u without forming the matrix: with C q = q − ½ ω×q,
  /// (C u_ω + ¼ ω(ω·u_ω),  C(u_v − ½ v×u_ω)).
  template <typename T>
  static Vector6T<T> dtau_inv_times(const Vector6T<T>& x, const Vector6T<T>& u) {
    const Vector3T<T> w = angular(x), v = linear(x);
    const Vector3T<T> uw = angular(u);
    const Vector3T<T> b = linear(u) - v.cross(uw) / T(2);
    return twist<T>(Vector3T<T>(uw - w.cross(uw) / T(2) + w * (w.dot(uw) / T(4))),
                    Vector3T<T>(b - w.cross(b) / T(2)));
  }

  /// dcay_x x, the right-trivialised velocity of s ↦ τ(sx) at s = 1:
  /// (k ω,  v + ¼k ω×(ω×v)),  k = 4/(4 + |ω|²)  (not x, as for exp).
  template <typename T>
  static Vector6T<T> dtau_along(const Vector6T<T>& x) {
    const Vector3T<T> w = angular(x), v = linear(x);
    const T k = T(4) / (T(4) + w.squaredNorm());
    return twist<T>(Vector3T<T>(k * w), Vector3T<T>(v + (k / T(4)) * w.cross(w.cross(v))));
  }

  /// dcay_ξ, the block inverse of dcay⁻¹_ξ:
  /// A⁻¹ = 4/(4+|ω|²)(I + ω^/2), C⁻¹ = (I − ω^/2)⁻¹, lower-left −C⁻¹ B A⁻¹.
  template <typename T>
  static Matrix6T<T> dtau(const Vector6T<T>& xi) {
    const Vector3T<T> w = angular(xi);
    const Matrix3T<T> W = hat3<T>(w);
    const T k = T(4) / (T(4) + w.squaredNorm());
    const Matrix3T<T> I = Matrix3T<T>::Identity();
    const Matrix3T<T> A_inv = k * (I + W / T(2));
    const Matrix3T<T> C_inv = I + (k / T(4)) * (T(2) * W + hat3_squared<T>(w));
    const Matrix3T<T> B = -((I - W / T(2)) * hat3<T>(linear(xi))) / T(2);
    Matrix6T<T> m = Matrix6T<T>::Zero();
    m.template topLeftCorner<3, 3>() = A_inv;
    m.template bottomLeftCorner<3, 3>() = -(C_inv * B * A_inv);
    m.template bottomRightCorner<3, 3>() = C_inv;
    return m;
  }

  /// dcay⁻¹_ξᵀ μ without forming the matrix (the explicit scheme's hot path):
  /// <pre>
  ///   top    = m_ω + ½ ω×m_ω + ¼ ω(ω·m_ω) + ½ v×m_v + ¼ v×(ω×m_v)
  ///   bottom = m_v + ½ ω×m_v
  /// </pre>
  template <typename T>
  static Vector6T<T> dtau_inv_transpose_times(const Vector6T<T>& xi, const Vector6T<T>& mu) {
    const Vector3T<T> w = angular(xi), v = linear(xi);
    const Vector3T<T> mw = angular(mu), mv = linear(mu);
    const Vector3T<T> wxmv = w.cross(mv);
    return twist<T>(Vector3T<T>(mw + w.cross(mw) / T(2) + w * (w.dot(mw) / T(4)) +
                                v.cross(mv) / T(2) + v.cross(wxmv) / T(4)),
                    Vector3T<T>(mv + wxmv / T(2)));
  }

  /// dcay_xᵀ m without forming the matrix: with A⁻¹, B, C⁻¹ of dtau,
  /// <pre>
  ///   c = C⁻ᵀ m_v = m_v + k/4 (−2 ω×m_v + ω×(ω×m_v)),   b = Bᵀc = ½ v × (c + ½ ω×c)
  ///   top = A⁻ᵀ(m_ω − b) = k (y − ½ ω×y),  y = m_ω − b;     bottom = c
  /// </pre>
  template <typename T>
  static Vector6T<T> dtau_transpose_times(const Vector6T<T>& x, const Vector6T<T>& m) {
    const Vector3T<T> w = angular(x), v = linear(x);
    const Vector3T<T> mv = linear(m);
    const T k = T(4) / (T(4) + w.squaredNorm());
    const Vector3T<T> wm = w.cross(mv);
    const Vector3T<T> c = mv + (k / T(4)) * (-T(2) * wm + w.cross(wm));
    const Vector3T<T> b = v.cross(Vector3T<T>(c + w.cross(c) / T(2))) / T(2);
    const Vector3T<T> y = angular(m) - b;
    return twist<T>(Vector3T<T>(k * (y - w.cross(y) / T(2))), c);
  }

  /// P(x, m) = ∂_x(dcay⁻¹_xᵀ m) at fixed m (the second derivative the
  /// coupled schemes' Newton Jacobians need), x = (ω, v), m = (m_ω, m_v):
  /// <pre>
  ///   ∂top/∂ω = −½ m_ω^ + ¼(ω m_ωᵀ + (ω·m_ω) I) − ¼ v^ m_v^,   ∂top/∂v = −½ m_v^ − ¼ (ω×m_v)^
  ///   ∂bot/∂ω = −½ m_v^,                                      ∂bot/∂v = 0
  /// </pre>
  template <typename T>
  static Matrix6T<T> dtau_inv_transpose_jacobian(const Vector6T<T>& x, const Vector6T<T>& m) {
    const Vector3T<T> w = angular(x), v = linear(x);
    const Vector3T<T> mw = angular(m), mv = linear(m);
    const Matrix3T<T> Mv = hat3<T>(mv);
    Matrix6T<T> P;
    P.template topLeftCorner<3, 3>() = -hat3<T>(mw) / T(2) +
                                       (w * mw.transpose() + w.dot(mw) * Matrix3T<T>::Identity()) / T(4) -
                                       hat3<T>(v) * Mv / T(4);
    P.template topRightCorner<3, 3>() = -Mv / T(2) - hat3<T>(Vector3T<T>(w.cross(mv))) / T(4);
    P.template bottomLeftCorner<3, 3>() = -Mv / T(2);
    P.template bottomRightCorner<3, 3>().setZero();
    return P;
  }
};

/// The exponential map of SE(3):
/// <pre>
///   exp(ω, v) = (exp(ω^), J(ω) v),  J(ω) = I + (1−cosθ)/θ² ω^ + (θ−sinθ)/θ³ ω^²
///   dexp_ξ   = [[J, 0], [Q, J]],    dexp⁻¹_ξ = [[J⁻¹, 0], [−J⁻¹ Q J⁻¹, J⁻¹]]
///   J⁻¹      = I − ω^/2 + (1 − θ sinθ / (2(1−cosθ)))/θ² ω^²
/// </pre>
/// Q(ω, v) is Barfoot's (State Estimation for Robotics, eq. 7.86). All
/// coefficients switch to Taylor series (in θ², to θ¹⁶, fewer terms below
/// θ² = 1e-2: detail::with_series_length) for θ < 1 (θ < 0.5
/// for J⁻¹), where the closed forms lose digits to cancellation; log reads
/// the axis from the symmetric part of R near θ = π.
struct ExpMap {
  static constexpr const char* kName = "exp";

  template <typename T>
  static Se3T<T> tau(const Vector6T<T>& xi) {
    const Vector3T<T> w = angular(xi);
    const auto k = detail::so3_coefficients(T(w.squaredNorm()));
    const Matrix3T<T> W = hat3<T>(w);
    const Matrix3T<T> W2 = hat3_squared<T>(w);
    const Matrix3T<T> I = Matrix3T<T>::Identity();
    const Matrix3T<T> R = I + k.a * W + k.b * W2;
    const Matrix3T<T> J = I + k.b * W + k.c * W2;
    return Se3T<T>(R, J * linear(xi));
  }

  template <typename T>
  static Vector6T<T> tau_inv(const Se3T<T>& g) {
    const Vector3T<T> w = so3_log<T>(g.R);
    return twist<T>(w, Vector3T<T>(J_inv(w) * g.r));
  }

  /// dexp_x x = x: s ↦ exp(sx) is a one-parameter subgroup.
  template <typename T>
  static Vector6T<T> dtau_along(const Vector6T<T>& x) {
    return x;
  }

  template <typename T>
  static Matrix6T<T> dtau(const Vector6T<T>& xi) {
    const Vector3T<T> w = angular(xi);
    const auto k = detail::so3_coefficients(T(w.squaredNorm()));
    const Matrix3T<T> W = hat3<T>(w);
    const Matrix3T<T> J = Matrix3T<T>::Identity() + k.b * W + k.c * hat3_squared<T>(w);
    Matrix6T<T> m = Matrix6T<T>::Zero();
    m.template topLeftCorner<3, 3>() = J;
    m.template bottomRightCorner<3, 3>() = J;
    m.template bottomLeftCorner<3, 3>() = Q(xi, k);
    return m;
  }

  template <typename T>
  static Matrix6T<T> dtau_inv(const Vector6T<T>& xi) {
    const Vector3T<T> w = angular(xi);
    const auto k = detail::so3_coefficients(T(w.squaredNorm()));
    const Matrix3T<T> Ji = J_inv(w);
    Matrix6T<T> m = Matrix6T<T>::Zero();
    m.template topLeftCorner<3, 3>() = Ji;
    m.template bottomRightCorner<3, 3>() = Ji;
    m.template bottomLeftCorner<3, 3>() = -(Ji * Q(xi, k) * Ji);
    return m;
  }

  /// dexp⁻¹_ξᵀ μ by cross products only (no 3×3 products; the hot path):
  /// <pre>
  ///   bottom = J⁻ᵀ m_v,   top = J⁻ᵀ (m_ω − Qᵀ J⁻ᵀ m_v),   J⁻ᵀ u = u + ½ ω×u + d ω×(ω×u)
  ///   Qᵀ = −½V + c(VW + WV − WVW) + q₂(3WVW − VWW − WWV) + q₃(WWVW + WVWW)
  /// </pre>
  /// (W = ω^, V = v^; transposes flip the sign of every odd product).
  template <typename T>
  static Vector6T<T> dtau_inv_transpose_times(const Vector6T<T>& xi, const Vector6T<T>& mu) {
    const Vector3T<T> w = angular(xi), v = linear(xi);
    const T theta2 = w.squaredNorm();
    const auto k = detail::so3_coefficients(theta2);
    const T d = detail::so3_dinv_coefficient(theta2);
    auto JinvT = [&](const Vector3T<T>& u) -> Vector3T<T> {
      const Vector3T<T> wu = w.cross(u);
      return u + wu / T(2) + d * w.cross(wu);
    };
    const Vector3T<T> a = JinvT(Vector3T<T>(linear(mu)));
    const Vector3T<T> Wa = w.cross(a), Va = v.cross(a);
    const Vector3T<T> VWa = v.cross(Wa), WVa = w.cross(Va), WWa = w.cross(Wa);
    const Vector3T<T> WVWa = w.cross(VWa), VWWa = v.cross(WWa), WWVa = w.cross(WVa);
    const Vector3T<T> QTa = -Va / T(2) + k.c * (VWa + WVa - WVWa) +
                            k.q2 * (T(3) * WVWa - VWWa - WWVa) +
                            k.q3 * (Vector3T<T>(w.cross(WVWa)) + Vector3T<T>(w.cross(VWWa)));
    return twist<T>(JinvT(Vector3T<T>(angular(mu) - QTa)), a);
  }

  /// dexp⁻¹_x u (through the matrix).
  template <typename T>
  static Vector6T<T> dtau_inv_times(const Vector6T<T>& x, const Vector6T<T>& u) {
    return dtau_inv(x) * u;
  }

  /// dexp_xᵀ m (through the matrix).
  template <typename T>
  static Vector6T<T> dtau_transpose_times(const Vector6T<T>& x, const Vector6T<T>& m) {
    return dtau(x).transpose() * m;
  }

  /// P(x, m) = ∂_x(dexp⁻¹_xᵀ m) at fixed m, from the cross-product form of
  /// dtau_inv_transpose_times (W = ω^, V = v^, A = a^, primes d/dθ²):
  /// <pre>
  ///   a = J⁻ᵀ m_v,  u = m_ω − Qᵀa,  dexp⁻¹ᵀm = (J⁻ᵀ u, a),  J⁻ᵀ = I + ½W + d W²
  ///   ∂_ω(J⁻ᵀu)|_u = −½û − d((ω×u)^ + W û) + 2d' (ω×(ω×u)) ωᵀ
  ///   ∂_x(Qᵀa)|_a: every chain X₁⋯X_n a (X ∈ {W, V}) differentiates, in the
  ///     factor X_i, to −X₁⋯X_{i−1} (X_{i+1}⋯X_n a)^, plus 2(c'S₁ + q₂'S₂ + q₃'S₃) ωᵀ,
  ///     S_i the three cross-product groups of Qᵀa;
  ///   P = [[∂_ω(J⁻ᵀu) − J⁻ᵀ(∂_ω(Qᵀa) + Qᵀ ∂_ω a), −J⁻ᵀ ∂_v(Qᵀa)], [∂_ω(J⁻ᵀm_v), 0]].
  /// </pre>
  template <typename T>
  static Matrix6T<T> dtau_inv_transpose_jacobian(const Vector6T<T>& x, const Vector6T<T>& m) {
    const Vector3T<T> w = angular(x), v = linear(x);
    const Vector3T<T> mw = angular(m), mv = linear(m);
    const T theta2 = w.squaredNorm();
    const auto k = detail::so3_coefficients(theta2);
    const T d = detail::so3_dinv_coefficient(theta2);
    const auto dk = detail::so3_coefficient_derivatives(theta2, k);
    const Matrix3T<T> I = Matrix3T<T>::Identity();
    const Matrix3T<T> W = hat3<T>(w), V = hat3<T>(v);
    const Matrix3T<T> JiT = I + W / T(2) + d * (W * W);  // J⁻ᵀ
    // ∂_ω(J⁻ᵀu) at fixed u.
    auto dJiT = [&](const Vector3T<T>& u) -> Matrix3T<T> {
      const Vector3T<T> wu = w.cross(u);
      const Matrix3T<T> U = hat3<T>(u);
      return -U / T(2) - d * (hat3<T>(wu) + W * U) + (T(2) * dk.d) * w.cross(wu) * w.transpose();
    };
    const Vector3T<T> a = JiT * mv;
    const Vector3T<T> Wa = w.cross(a), Va = v.cross(a);
    const Vector3T<T> VWa = v.cross(Wa), WVa = w.cross(Va), WWa = w.cross(Wa);
    const Vector3T<T> WVWa = w.cross(VWa), VWWa = v.cross(WWa), WWVa = w.cross(WVa);
    const Vector3T<T> S1 = VWa + WVa - WVWa;
    const Vector3T<T> S2 = T(3) * WVWa - VWWa - WWVa;
    const Vector3T<T> S3 = w.cross(WVWa) + w.cross(VWWa);
    const Vector3T<T> QTa = -Va / T(2) + k.c * S1 + k.q2 * S2 + k.q3 * S3;
    // Qᵀ = −½V + c(VW + WV − WVW) + q₂(3WVW − VWW − WWV) + q₃(WWVW + WVWW).
    const Matrix3T<T> VW = V * W, WV = W * V;
    const Matrix3T<T> WVW = WV * W;
    const Matrix3T<T> QT = -V / T(2) + k.c * (VW + WV - WVW) +
                           k.q2 * (T(3) * WVW - VW * W - W * WV) + k.q3 * (W * WVW + WVW * W);
    const Matrix3T<T> A = hat3<T>(a), hWa = hat3<T>(Wa), hVa = hat3<T>(Va);
    const Matrix3T<T> hVWa = hat3<T>(VWa), hWWa = hat3<T>(WWa);
    const Matrix3T<T> VA = V * A, WA = W * A, VhWa = V * hWa, VWA = V * WA;
    // ∂_ω(Qᵀa) and ∂_v(Qᵀa) at fixed a, the terms with a leading W factored out.
    Matrix3T<T> Dw = -k.c * (VA + hVa - hVWa) +
                     k.q2 * (-T(3) * hVWa + VhWa + VWA + hat3<T>(WVa)) -
                     k.q3 * (hat3<T>(WVWa) + hat3<T>(VWWa)) +
                     W * Matrix3T<T>((k.c - T(3) * k.q2) * VA + k.q2 * hVa -
                                     k.q3 * (hVWa + W * VA + VhWa + VWA)) +
                     T(2) * (dk.c * S1 + dk.q2 * S2 + dk.q3 * S3) * w.transpose();
    const Matrix3T<T> Dv = A / T(2) - k.c * hWa + k.q2 * hWWa +
                           W * Matrix3T<T>(-k.c * A + (k.c - T(3) * k.q2) * hWa + k.q2 * WA -
                                           k.q3 * (W * hWa + hWWa));
    const Matrix3T<T> da_w = dJiT(mv);
    Dw += QT * da_w;
    const Vector3T<T> u = mw - QTa;
    Matrix6T<T> P;
    P.template topLeftCorner<3, 3>() = dJiT(u) - JiT * Dw;
    P.template topRightCorner<3, 3>() = -(JiT * Dv);
    P.template bottomLeftCorner<3, 3>() = da_w;
    P.template bottomRightCorner<3, 3>().setZero();
    return P;
  }

  /// J(ω)⁻¹, the inverse of SO(3)'s right-trivialised dexp.
  template <typename T>
  static Matrix3T<T> J_inv(const Vector3T<T>& w) {
    const Matrix3T<T> W = hat3<T>(w);
    const T d = detail::so3_dinv_coefficient(T(w.squaredNorm()));
    return Matrix3T<T>::Identity() - W / T(2) + d * hat3_squared<T>(w);
  }

 private:
  template <typename T>
  static Matrix3T<T> Q(const Vector6T<T>& xi, const detail::So3Coefficients<T>& k) {
    const Matrix3T<T> W = hat3<T>(Vector3T<T>(angular(xi)));
    const Matrix3T<T> V = hat3<T>(Vector3T<T>(linear(xi)));
    const Matrix3T<T> WV = W * V, VW = V * W, WW = W * W;
    const Matrix3T<T> WVW = WV * W;
    return V / T(2) + k.c * (WV + VW + WVW) + k.q2 * (WW * V + V * WW - T(3) * WVW) +
           k.q3 * (WVW * W + W * WVW);
  }
};

/// S(x, m) = ∂_x(dτ_xᵀ m) at fixed m, for either map: dτᵀ = (dτ⁻¹ᵀ)⁻¹, so
/// δ(dτᵀm) = −dτᵀ δ(dτ⁻¹ᵀ) dτᵀm = −dτ_xᵀ P(x, dτ_xᵀ m) δx.
template <typename Map, typename T>
Matrix6T<T> dtau_transpose_jacobian(const Vector6T<T>& x, const Vector6T<T>& m) {
  const Matrix6T<T> dT = Map::dtau(x).transpose();
  return -(dT * Map::dtau_inv_transpose_jacobian(x, Vector6T<T>(dT * m)));
}

/// Which retraction to use, chosen at run time (config key integrator.map).
enum class RetractionKind { kCayley, kExp };

/// "cayley" or "exp".
inline const char* to_string(RetractionKind k) {
  return k == RetractionKind::kCayley ? CayleyMap::kName : ExpMap::kName;
}

/// Parses "cayley" | "exp"; returns false on anything else.
inline bool parse_retraction(std::string_view s, RetractionKind* out) {
  if (s == CayleyMap::kName) {
    *out = RetractionKind::kCayley;
    return true;
  }
  if (s == ExpMap::kName) {
    *out = RetractionKind::kExp;
    return true;
  }
  return false;
}

/// Calls f(CayleyMap{}) or f(ExpMap{}): the one place a run-time choice of map
/// becomes a compile-time one.
template <typename F>
decltype(auto) with_retraction(RetractionKind k, F&& f) {
  if (k == RetractionKind::kCayley) return f(CayleyMap{});
  return f(ExpMap{});
}

}  // namespace liebeam
