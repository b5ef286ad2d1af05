#pragma once
// Implementation details of se3.hpp: SO(3) exp/log and the series
// coefficients shared with the exponential retraction. Jet-safe: every branch
// that would take √0 at the identity is replaced by a series in θ².

#include <cmath>
#include <cstddef>
#include <type_traits>

namespace liebeam {
namespace detail {

/// Horner evaluation of Σ_{k<M} c_k x^k (M = N: the whole table).
template <std::size_t M, typename T, std::size_t N>
T horner(const T& x, const double (&c)[N]) {
  static_assert(M >= 1 && M <= N);
  T acc = T(c[M - 1]);
  for (std::size_t k = M - 1; k-- > 0;) acc = acc * x + T(c[k]);
  return acc;
}
template <typename T, std::size_t N>
T horner(const T& x, const double (&c)[N]) {
  return horner<N>(x, c);
}

// Taylor coefficients in θ² (generated with sympy, terms up to θ¹⁶).
// Truncation is below 1e-19 relative wherever the series branch is taken.
inline constexpr double kSinc[] = {1.0, -1.0 / 6, 1.0 / 120, -1.0 / 5040, 1.0 / 362880,
                                  -1.0 / 39916800, 1.0 / 6227020800.0,
                                  -1.0 / 1307674368000.0, 1.0 / 355687428096000.0};
// (1 − cos θ)/θ²
inline constexpr double kCosc[] = {0.5, -1.0 / 24, 1.0 / 720, -1.0 / 40320, 1.0 / 3628800,
                                  -1.0 / 479001600, 1.0 / 87178291200.0,
                                  -1.0 / 20922789888000.0, 1.0 / 6402373705728000.0};
// (θ − sin θ)/θ³
inline constexpr double kSinc3[] = {1.0 / 6, -1.0 / 120, 1.0 / 5040, -1.0 / 362880,
                                   1.0 / 39916800, -1.0 / 6227020800.0,
                                   1.0 / 1307674368000.0, -1.0 / 355687428096000.0,
                                   1.0 / 121645100408832000.0};
// (θ² + 2 cos θ − 2)/(2θ⁴)
inline constexpr double kQ2[] = {1.0 / 24, -1.0 / 720, 1.0 / 40320, -1.0 / 3628800,
                                1.0 / 479001600, -1.0 / 87178291200.0,
                                1.0 / 20922789888000.0, -1.0 / 6402373705728000.0,
                                1.0 / 2432902008176640000.0};
// (2θ − 3 sin θ + θ cos θ)/(2θ⁵)
inline constexpr double kQ3[] = {1.0 / 120, -1.0 / 2520, 1.0 / 120960, -1.0 / 9979200,
                                1.0 / 1245404160, -1.0 / 217945728000.0,
                                1.0 / 50812489728000.0, -1.0 / 15205637551104000.0,
                                1.0 / 5676771352412160000.0};
// (1 − θ sin θ / (2(1 − cos θ)))/θ²  (Bernoulli numbers; radius of convergence 2π)
inline constexpr double kDinv[] = {1.0 / 12, 1.0 / 720, 1.0 / 30240, 1.0 / 1209600,
                                  1.0 / 47900160, 691.0 / 1307674368000.0,
                                  1.0 / 74724249600.0, 3617.0 / 10670622842880000.0,
                                  43867.0 / 5109094217170944000.0};
// Derivatives with respect to θ² (sympy; the first two to θ¹⁶, used for θ² < 1;
// the third to θ¹⁸, used for θ² < 0.25). Truncation is below 1e-19 relative.
// dc/dθ² = −q₃ exactly, so c needs no series of its own.
// dq₂/dθ² = (c − 4q₂)/(2θ²)
inline constexpr double kQ2Prime[] = {-1.0 / 720, 1.0 / 20160, -1.0 / 1209600, 1.0 / 119750400,
                                      -1.0 / 17435658240, 1.0 / 3487131648000,
                                      -1.0 / 914624815104000, 1.0 / 304112751022080000.0,
                                      -1.0 / 124888969753067520000.0};
// dq₃/dθ² = (c/2 − q₂ − 5q₃)/(2θ²)
inline constexpr double kQ3Prime[] = {-1.0 / 2520, 1.0 / 60480, -1.0 / 3326400, 1.0 / 311351040,
                                      -1.0 / 43589145600, 1.0 / 8468748288000,
                                      -1.0 / 2172233935872000, 1.0 / 709596419051520000.0,
                                      -1.0 / 287244630432055296000.0};
// dd/dθ² = (4q₂ − c)/(4bθ²)  (d the J⁻¹ coefficient below, b = (1 − cosθ)/θ²)
inline constexpr double kDinvPrime[] = {1.0 / 720, 1.0 / 15120, 1.0 / 403200, 1.0 / 11975040,
                                        691.0 / 261534873600, 1.0 / 12454041600,
                                        3617.0 / 1524374691840000,
                                        43867.0 / 638636777146368000.0,
                                        174611.0 / 89206406966476800000.0,
                                        77683.0 / 1410110003939180544000.0};
// asin(s)/s in s²
inline constexpr double kAsinc[] = {1.0, 1.0 / 6, 3.0 / 40, 5.0 / 112, 35.0 / 1152,
                                   63.0 / 2816, 231.0 / 13312, 143.0 / 10240,
                                   6435.0 / 557056, 12155.0 / 1245184, 46189.0 / 5505024};

/// Series branch threshold on θ² for kSinc, kCosc, kSinc3, kQ2, kQ3: below it
/// the closed forms lose up to ε·120/θ⁴ to cancellation.
inline constexpr double kSeriesTheta2 = 1.0;
/// Series threshold on θ² for kDinv (the closed form loses ε/θ²).
inline constexpr double kDinvTheta2 = 0.25;
/// Series threshold on s² = sin²θ for asin(s)/s in so3_log.
inline constexpr double kAsinS2 = 0.01;

/// Below these θ² every series table here needs only its first 3, 4 (resp. 5)
/// terms: the rest sum to < 2⁻⁵⁷ of the leading one (checked for each table
/// in se3_test). The small angles of a time step (θ = Δt|ω|) and of a fine
/// element (θ = ℓ|κ|) take the short sums.
inline constexpr double kThreeTermsTheta2 = 1e-6;
inline constexpr double kFourTermsTheta2 = 1e-3;
inline constexpr double kFiveTermsTheta2 = 1e-2;

/// f(std::integral_constant<std::size_t, M>{}) with M the number of series
/// terms θ² needs: 3, 4, 5, or `Full` (every term of the table).
template <std::size_t Full, typename T, typename F>
decltype(auto) with_series_length(const T& theta2, F&& f) {
  if (theta2 < T(kThreeTermsTheta2)) return f(std::integral_constant<std::size_t, 3>{});
  if (theta2 < T(kFourTermsTheta2)) return f(std::integral_constant<std::size_t, 4>{});
  if (theta2 < T(kFiveTermsTheta2)) return f(std::integral_constant<std::size_t, 5>{});
  return f(std::integral_constant<std::size_t, Full>{});
}

/// Coefficients of J_l(ω) = I + b ω^ + c ω^² and of Barfoot's Q.
template <typename T>
struct So3Coefficients {
  T a, b, c, q2, q3;  // sinθ/θ, (1−cosθ)/θ², (θ−sinθ)/θ³, Q's two higher terms
};

template <typename T>
So3Coefficients<T> so3_coefficients(const T& theta2) {
  using std::cos;
  using std::sin;
  using std::sqrt;
  So3Coefficients<T> k;
  if (theta2 < T(kSeriesTheta2)) {
    with_series_length<9>(theta2, [&](auto m) {
      constexpr std::size_t M = decltype(m)::value;
      k.a = horner<M>(theta2, kSinc);
      k.b = horner<M>(theta2, kCosc);
      k.c = horner<M>(theta2, kSinc3);
      k.q2 = horner<M>(theta2, kQ2);
      k.q3 = horner<M>(theta2, kQ3);
    });
  } else {
    const T th = sqrt(theta2);
    const T s = sin(th), co = cos(th);
    k.a = s / th;
    k.b = (T(1) - co) / theta2;
    k.c = (th - s) / (theta2 * th);
    k.q2 = (theta2 + T(2) * co - T(2)) / (T(2) * theta2 * theta2);
    k.q3 = (T(2) * th - T(3) * s + th * co) / (T(2) * theta2 * theta2 * th);
  }
  return k;
}

/// d(θ) = (1 − θ sinθ / (2(1 − cosθ)))/θ², the ω^² coefficient of J_l⁻¹.
template <typename T>
T so3_dinv_coefficient(const T& theta2) {
  using std::cos;
  using std::sin;
  using std::sqrt;
  if (theta2 < T(kDinvTheta2))
    return with_series_length<9>(
        theta2, [&](auto m) { return horner<decltype(m)::value>(theta2, kDinv); });
  const T th = sqrt(theta2);
  return (T(1) - th * sin(th) / (T(2) * (T(1) - cos(th)))) / theta2;
}


/// Derivatives with respect to θ² of c, q₂, q₃ (of So3Coefficients) and of d
/// (so3_dinv_coefficient), for the exponential map's analytic Jacobians.
template <typename T>
struct So3CoefficientDerivatives {
  T c, q2, q3, d;
};

/// Above the series thresholds the closed forms are written through the
/// coefficients themselves (identities checked with sympy):
/// <pre>
///   c' = −q₃,  q₂' = (c − 4q₂)/(2θ²),  q₃' = (c/2 − q₂ − 5q₃)/(2θ²),  d' = (4q₂ − c)/(4bθ²)
/// </pre>
/// which cancel only ~60 (q₂', d') and ~200 (q₃') ulps at θ² = 1 (d' ~240 at
/// θ² = 0.25), against ~10⁴ for the expanded trigonometric forms. `k` must be
/// so3_coefficients(theta2).
template <typename T>
So3CoefficientDerivatives<T> so3_coefficient_derivatives(const T& theta2,
                                                         const So3Coefficients<T>& k) {
  So3CoefficientDerivatives<T> dk;
  dk.c = -k.q3;
  if (theta2 < T(kSeriesTheta2)) {
    with_series_length<9>(theta2, [&](auto m) {
      dk.q2 = horner<decltype(m)::value>(theta2, kQ2Prime);
      dk.q3 = horner<decltype(m)::value>(theta2, kQ3Prime);
    });
  } else {
    dk.q2 = (k.c - T(4) * k.q2) / (T(2) * theta2);
    dk.q3 = (k.c / T(2) - k.q2 - T(5) * k.q3) / (T(2) * theta2);
  }
  if (theta2 < T(kDinvTheta2))
    dk.d = with_series_length<10>(
        theta2, [&](auto m) { return horner<decltype(m)::value>(theta2, kDinvPrime); });
  else
    dk.d = (T(4) * k.q2 - k.c) / (T(4) * k.b * theta2);
  return dk;
}

}  // namespace detail

template <typename T>
Matrix3T<T> so3_exp(const Vector3T<T>& w) {
  const T theta2 = w.squaredNorm();
  const auto k = detail::so3_coefficients(theta2);
  const Matrix3T<T> W = hat3<T>(w);
  return Matrix3T<T>::Identity() + k.a * W + k.b * hat3_squared<T>(w);
}

template <typename T>
Vector3T<T> so3_log(const Matrix3T<T>& R) {
  using std::atan2;
  using std::sqrt;
  const T c = (R.trace() - T(1)) / T(2);
  const Vector3T<T> s_axis = vee3<T>(Matrix3T<T>(R - R.transpose())) / T(2);  // sinθ · a
  const T s2 = s_axis.squaredNorm();
  if (c > T(0) && s2 < T(detail::kAsinS2)) {
    // θ < ~0.1: θ/sinθ = asin(s)/s, a series in s².
    return detail::horner(s2, detail::kAsinc) * s_axis;
  }
  if (c > T(-0.99)) {
    const T s = sqrt(s2);
    return (atan2(s, c) / s) * s_axis;
  }
  // Near π: sinθ is small and inaccurate as a direction; read the axis from
  // the symmetric part (R + Rᵀ)/2 − c I = (1 − c) a aᵀ.
  const Matrix3T<T> B = (R + R.transpose()) / T(2) - c * Matrix3T<T>::Identity();
  int k = 0;
  if (B(1, 1) > B(k, k)) k = 1;
  if (B(2, 2) > B(k, k)) k = 2;
  Vector3T<T> a = B.col(k) / sqrt(B(k, k) * (T(1) - c));
  T sin_theta = a.dot(s_axis);
  if (sin_theta < T(0)) {
    a = -a;
    sin_theta = -sin_theta;
  }
  // sinθ as the projection a·(sinθ a), not |sinθ a|: the direction of s_axis
  // carries an O(ε/sinθ) error, which made the Jet derivative of θ lose
  // accuracy like (ε/(π−θ))² (4e-9 at π − θ = 1e-12, 3e-5 at 1e-14; found
  // by tests/se3_test.cpp, So3Log.JetDerivativeIsInverseDexp). The value is
  // unchanged to round-off.
  return atan2(sin_theta, c) * a;
}

inline double rotation_angle(const Matrix3& R) { return so3_log<double>(R).norm(); }

inline double orthonormality_error(const Matrix3& R) {
  return (R.transpose() * R - Matrix3::Identity()).cwiseAbs().maxCoeff();
}

}  // namespace liebeam
