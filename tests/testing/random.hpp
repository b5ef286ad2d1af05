#pragma once
/// @file testing/random.hpp
/// Shared helpers for liebeam's GoogleTest suites (include as
/// "testing/random.hpp"; the include path has tests/ on it).
///
/// Contents
///  1. Tolerances: `kEps` and the finite-difference step `kFdStep`.
///  2. Seeds: a fixed default seed, overridable with the environment variable
///     LIEBEAM_TEST_SEED, printed once per test binary.
///  3. `Rng`: reproducible random numbers, rotations, poses and twists. Each
///     test gets its own stream (seed ⊕ the test's full name), so running a
///     single test with --gtest_filter draws exactly what the full run drew.
///  4. Matchers: `EXPECT_MATRIX_NEAR(a, b, tol)` (max-abs, NaN fails) and
///     `EXPECT_SE3_NEAR(a, b, tol)` (compares through ‖log(a⁻¹ b)‖_∞).
///  5. Central-difference Jacobians, on R^n and on the tangent space of SE(3).
///  6. ceres::Jet helpers: seed a vector, read values and derivatives.
///
/// Conventions (docs/design.md §1): twists ξ = (ω, v), ANGULAR PART FIRST. The
/// library's tangent maps are RIGHT-TRIVIALISED, δg g⁻¹; see `Trivialisation`.
/// Everything here is independent of the maps under test except where it is
/// stated (log for EXPECT_SE3_NEAR uses ExpMap::tau_inv, which the retraction
/// suite tests on its own).

#include <ceres/jet.h>
#include <gtest/gtest.h>

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <limits>
#include <numbers>
#include <sstream>
#include <string>
#include <string_view>
#include <type_traits>

#include "liebeam/retraction.hpp"
#include "liebeam/se3.hpp"

namespace liebeam::test {

// ----------------------------------------------------------------- 1. tolerances

/// Machine epsilon of double (2.2e-16). Express tolerances as named multiples.
inline constexpr double kEps = std::numeric_limits<double>::epsilon();

/// Central-difference step ε^{1/3} ≈ 6.1e-6: balances the truncation error
/// (h²/6)·|f'''| against the round-off ε|f|/h, leaving ≈ ε^{2/3} ≈ 3.7e-11
/// times the size of f and its third derivative.
inline const double kFdStep = std::cbrt(kEps);

/// The error floor of a central difference taken with kFdStep, ε^{2/3}:
/// multiply it by the scale of f''' (and of f) to get a tolerance.
inline const double kFdFloor = kFdStep * kFdStep;

// ----------------------------------------------------------------- 2. seeds

/// Default seed: fixed, so that every run draws the same numbers.
inline constexpr std::uint64_t kDefaultSeed = 20070917;

/// The seed of this run: LIEBEAM_TEST_SEED if set (decimal or 0x-hex), else
/// kDefaultSeed. An unparsable value aborts: silently ignoring it would let a
/// reproduction attempt run on the wrong numbers.
inline std::uint64_t test_seed() {
  static const std::uint64_t seed = [] {
    const char* env = std::getenv("LIEBEAM_TEST_SEED");
    if (env == nullptr || *env == '\0') return kDefaultSeed;
    char* end = nullptr;
    const unsigned long long v = std::strtoull(env, &end, 0);
    if (end == nullptr || *end != '\0') {
      std::fprintf(stderr, "LIEBEAM_TEST_SEED = \"%s\" violates: must be an unsigned integer\n",
                   env);
      std::abort();
    }
    return static_cast<std::uint64_t>(v);
  }();
  return seed;
}

namespace detail {

/// Prints the seed once, before the first test of the binary.
class SeedPrinter : public ::testing::Environment {
 public:
  void SetUp() override {
    std::printf("[ liebeam  ] random seed %llu (set LIEBEAM_TEST_SEED to override)\n",
                static_cast<unsigned long long>(test_seed()));
    std::fflush(stdout);
  }
};

/// Registered at static initialisation; `inline` makes it one per binary even
/// when several translation units include this header. gtest owns the object.
inline ::testing::Environment* const kSeedPrinter =
    ::testing::AddGlobalTestEnvironment(new SeedPrinter);

/// FNV-1a: a portable string hash (std::hash is implementation-defined).
inline std::uint64_t fnv1a(std::string_view s) {
  std::uint64_t h = 14695981039346656037ull;
  for (const char c : s) {
    h ^= static_cast<unsigned char>(c);
    h *= 1099511628211ull;
  }
  return h;
}

/// SplitMix64 finaliser: decorrelates (seed, stream) pairs.
inline std::uint64_t splitmix64(std::uint64_t z) {
  z += 0x9E3779B97F4A7C15ull;
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
  return z ^ (z >> 31);
}

}  // namespace detail

/// A stream id for the running test: hash of "Suite.Name" (0 outside a test).
inline std::uint64_t current_test_stream() {
  const ::testing::TestInfo* info = ::testing::UnitTest::GetInstance()->current_test_info();
  if (info == nullptr) return 0;
  return detail::fnv1a(std::string(info->test_suite_name()) + "." + info->name());
}

// ----------------------------------------------------------------- 3. random draws

/// Reproducible random draws. Uses its own uniform and normal transforms
/// (std::*_distribution differ between standard libraries), so a seed means
/// the same numbers everywhere. Rotations are built with Eigen (quaternions,
/// AngleAxis), never with the liebeam functions under test.
class Rng {
 public:
  /// Stream of the running test (see current_test_stream()).
  Rng() : Rng(current_test_stream()) {}
  /// An explicit stream id, for helpers that need several independent streams.
  explicit Rng(std::uint64_t stream)
      : state_(detail::splitmix64(test_seed() ^ detail::splitmix64(stream))) {}

  /// 64 random bits (SplitMix64 generator).
  std::uint64_t bits() {
    const std::uint64_t z = state_;
    state_ += 0x9E3779B97F4A7C15ull;
    return detail::splitmix64(z);  // adds the increment itself: standard SplitMix64
  }

  /// Uniform in [0, 1), 53 random bits.
  double uniform() { return static_cast<double>(bits() >> 11) * 0x1.0p-53; }
  /// Uniform in [lo, hi).
  double uniform(double lo, double hi) { return lo + (hi - lo) * uniform(); }
  /// Standard normal (Box–Muller; 1 − u ∈ (0, 1] keeps the log finite).
  double normal() {
    const double u1 = 1.0 - uniform(), u2 = uniform();
    return std::sqrt(-2.0 * std::log(u1)) * std::cos(2.0 * std::numbers::pi * u2);
  }

  /// Uniform on the unit sphere S².
  Vector3 unit_vector() {
    for (;;) {
      const Vector3 g(normal(), normal(), normal());
      const double n = g.norm();
      if (n > 1e-3) return g / n;  // rejection keeps the direction well defined
    }
  }

  /// Components uniform in [−scale, scale].
  Vector3 vector3(double scale) {
    return Vector3(uniform(-scale, scale), uniform(-scale, scale), uniform(-scale, scale));
  }

  /// A twist ξ = (ω, v), angular part first, all six components uniform in
  /// [−scale, scale] (|ξ|_∞ ≤ scale).
  Vector6 twist(double scale) { return twist(scale, scale); }
  /// A twist with ω ∈ [−angular_scale, angular_scale]³, v ∈ [−linear_scale, linear_scale]³.
  Vector6 twist(double angular_scale, double linear_scale) {
    Vector6 xi;
    xi << vector3(angular_scale), vector3(linear_scale);
    return xi;
  }
  /// A twist with the given norms |ω| and |v| and uniform directions.
  Vector6 twist_with_norms(double angular_norm, double linear_norm) {
    Vector6 xi;
    xi << angular_norm * unit_vector(), linear_norm * unit_vector();
    return xi;
  }

  /// A Haar-uniform rotation (normalised Gaussian quaternion).
  Matrix3 rotation() {
    for (;;) {
      Eigen::Quaterniond q(normal(), normal(), normal(), normal());
      const double n = q.norm();
      if (n > 1e-3) {
        q.coeffs() /= n;
        return q.toRotationMatrix();
      }
    }
  }
  /// A rotation about a uniform axis by an angle uniform in [0, max_angle]
  /// (not Haar: it is meant to bound the angle, e.g. for the Cayley map).
  Matrix3 rotation(double max_angle) { return rotation_about(unit_vector(), uniform(0.0, max_angle)); }

  /// A pose with a Haar-uniform rotation and r ∈ [−translation_scale, translation_scale]³.
  Se3 pose(double translation_scale = 1.0) { return Se3(rotation(), vector3(translation_scale)); }
  /// A pose whose rotation angle is at most max_angle.
  Se3 pose(double max_angle, double translation_scale) {
    return Se3(rotation(max_angle), vector3(translation_scale));
  }

  /// exp(angle · â^), â = axis/|axis|, from Eigen's AngleAxis (an independent
  /// reference). Pass a unit-size axis: Eigen leaves an axis whose squared
  /// norm underflows (|axis| ≲ 1e-154) unnormalised, and the result is wrong.
  static Matrix3 rotation_about(const Vector3& axis, double angle) {
    return Eigen::AngleAxisd(angle, axis.normalized()).toRotationMatrix();
  }

 private:
  std::uint64_t state_;
};

// ----------------------------------------------------------------- 4. matchers

/// Max-abs distance between two matrices; +∞ if the shapes differ or either
/// holds a NaN/Inf (so that a NaN can never pass a `<= tol` test).
template <typename A, typename B>
double max_abs_diff(const Eigen::MatrixBase<A>& a, const Eigen::MatrixBase<B>& b) {
  if (a.rows() != b.rows() || a.cols() != b.cols()) return std::numeric_limits<double>::infinity();
  if (!a.allFinite() || !b.allFinite()) return std::numeric_limits<double>::infinity();
  if (a.size() == 0) return 0.0;
  return (a.template cast<double>() - b.template cast<double>()).cwiseAbs().maxCoeff();
}

/// gtest predicate-formatter behind EXPECT_MATRIX_NEAR.
template <typename A, typename B>
::testing::AssertionResult AssertMatrixNear(const char* a_expr, const char* b_expr,
                                            const char* tol_expr, const Eigen::MatrixBase<A>& a,
                                            const Eigen::MatrixBase<B>& b, double tol) {
  const double d = max_abs_diff(a, b);
  if (d <= tol) return ::testing::AssertionSuccess();
  std::ostringstream os;
  os.precision(17);
  os << "max |" << a_expr << " − " << b_expr << "| = " << d << " > " << tol_expr << " = " << tol
     << " (" << d / kEps << " ε)\n";
  if (a.rows() == b.rows() && a.cols() == b.cols()) {
    os << a_expr << " =\n" << a << "\n" << b_expr << " =\n" << b << "\ndifference =\n" << (a - b);
  } else {
    os << "shapes differ: " << a.rows() << "×" << a.cols() << " vs " << b.rows() << "×" << b.cols();
  }
  return ::testing::AssertionFailure() << os.str();
}

/// Increment between two poses on the tangent space, through the SE(3) log
/// (ExpMap::tau_inv), angular part first: b = a exp(log(a⁻¹ b)).
template <typename T>
Vector6T<T> body_log(const Se3T<T>& a, const Se3T<T>& b) {
  return ExpMap::tau_inv<T>(a.inverse() * b);
}

/// gtest predicate-formatter behind EXPECT_SE3_NEAR: ‖log(a⁻¹ b)‖_∞ ≤ tol.
/// The linear part of that log is a length: scale tol with the translations.
inline ::testing::AssertionResult AssertSe3Near(const char* a_expr, const char* b_expr,
                                                const char* tol_expr, const Se3& a, const Se3& b,
                                                double tol) {
  const bool finite = a.R.allFinite() && a.r.allFinite() && b.R.allFinite() && b.r.allFinite();
  const Vector6 d = finite ? body_log(a, b) : Vector6::Constant(std::numeric_limits<double>::infinity());
  const double n = d.allFinite() ? d.cwiseAbs().maxCoeff() : std::numeric_limits<double>::infinity();
  if (n <= tol) return ::testing::AssertionSuccess();
  std::ostringstream os;
  os.precision(17);
  os << "‖log(" << a_expr << "⁻¹ " << b_expr << ")‖_∞ = " << n << " > " << tol_expr << " = " << tol
     << " (" << n / kEps << " ε)\nlog = " << d.transpose() << "\n"
     << a_expr << " =\n" << a.matrix() << "\n" << b_expr << " =\n" << b.matrix();
  return ::testing::AssertionFailure() << os.str();
}

}  // namespace liebeam::test

/// EXPECT/ASSERT that two Eigen matrices agree to tol in max-abs (NaN fails).
/// These are macros: parenthesise an argument that contains a comma, e.g.
/// EXPECT_MATRIX_NEAR((jet_jacobian<6, 6>(y)), J, tol).
#define EXPECT_MATRIX_NEAR(a, b, tol) EXPECT_PRED_FORMAT3(::liebeam::test::AssertMatrixNear, a, b, tol)
#define ASSERT_MATRIX_NEAR(a, b, tol) ASSERT_PRED_FORMAT3(::liebeam::test::AssertMatrixNear, a, b, tol)
/// EXPECT/ASSERT that two poses agree: ‖log(a⁻¹ b)‖_∞ ≤ tol.
#define EXPECT_SE3_NEAR(a, b, tol) EXPECT_PRED_FORMAT3(::liebeam::test::AssertSe3Near, a, b, tol)
#define ASSERT_SE3_NEAR(a, b, tol) ASSERT_PRED_FORMAT3(::liebeam::test::AssertSe3Near, a, b, tol)

namespace liebeam::test {

// ----------------------------------------------------------------- 5. finite differences

/// How a pose is perturbed, i.e. which trivialisation a tangent vector Δ uses:
/// <pre>
///   kRight:  g ⊕ Δ = exp(Δ) g,   Δ = log(b g⁻¹)   (δg g⁻¹: the library's dτ)
///   kLeft:   g ⊕ Δ = g exp(Δ),   Δ = log(g⁻¹ b)   (g⁻¹ δg: manif's/Sophus's
///                                                   "right Jacobian" convention)
/// </pre>
enum class Trivialisation { kRight, kLeft };

/// g ⊕ Δ (see Trivialisation); exp is ExpMap::tau.
template <typename T>
Se3T<T> plus(const Se3T<T>& g, const Vector6T<T>& delta, Trivialisation t) {
  return t == Trivialisation::kRight ? ExpMap::tau<T>(delta) * g : g * ExpMap::tau<T>(delta);
}
/// b ⊖ g: the Δ with b = g ⊕ Δ (see Trivialisation); log is ExpMap::tau_inv.
template <typename T>
Vector6T<T> minus(const Se3T<T>& b, const Se3T<T>& g, Trivialisation t) {
  return t == Trivialisation::kRight ? ExpMap::tau_inv<T>(b * g.inverse()) : body_log(g, b);
}

/// Central-difference Jacobian of f: R^N → R^M at x,
/// J e_i = (f(x + h e_i) − f(x − h e_i)) / 2h. Error O(h²|f'''| + ε|f|/h).
template <typename F, int N>
auto numerical_jacobian(F&& f, const Eigen::Matrix<double, N, 1>& x, double h = kFdStep) {
  using Out = decltype(f(x));
  constexpr int M = std::decay_t<Out>::RowsAtCompileTime;
  Eigen::Matrix<double, M, N> J(f(x).rows(), x.rows());
  for (int i = 0; i < x.rows(); ++i) {
    Eigen::Matrix<double, N, 1> xp = x, xm = x;
    xp(i) += h;
    xm(i) -= h;
    J.col(i) = (f(xp) - f(xm)) / (2 * h);
  }
  return J;
}

/// Central-difference Jacobian of f: R^N → SE(3) at x, on the tangent space
/// of the output: column i is d/ds [f(x + s e_i) ⊖ f(x)] at s = 0. With
/// Trivialisation::kRight it is the right-trivialised derivative, the
/// convention of dτ: δ(f) f⁻¹ = J δx.
template <typename F, int N>
Eigen::Matrix<double, 6, N> numerical_jacobian_to_se3(F&& f, const Eigen::Matrix<double, N, 1>& x,
                                                      Trivialisation t, double h = kFdStep) {
  const Se3 f0 = f(x);
  Eigen::Matrix<double, 6, N> J(6, x.rows());
  for (int i = 0; i < x.rows(); ++i) {
    Eigen::Matrix<double, N, 1> xp = x, xm = x;
    xp(i) += h;
    xm(i) -= h;
    J.col(i) = (minus(Se3(f(xp)), f0, t) - minus(Se3(f(xm)), f0, t)) / (2 * h);
  }
  return J;
}

/// Central-difference Jacobian of f: SE(3) → R^M at g, on the tangent space
/// of the input: column i is d/ds f(g ⊕ s e_i) at s = 0.
template <typename F>
auto numerical_jacobian_from_se3(F&& f, const Se3& g, Trivialisation t, double h = kFdStep) {
  using Out = decltype(f(g));
  constexpr int M = std::decay_t<Out>::RowsAtCompileTime;
  Eigen::Matrix<double, M, 6> J(f(g).rows(), 6);
  for (int i = 0; i < 6; ++i) {
    const Vector6 e = Vector6::Unit(i) * h;
    J.col(i) = (f(plus(g, e, t)) - f(plus(g, Vector6(-e), t))) / (2 * h);
  }
  return J;
}

// ----------------------------------------------------------------- 6. ceres::Jet

/// A Jet with N infinitesimal parts.
template <int N>
using Jet = ceres::Jet<double, N>;

/// x as Jets seeded with the identity: component i is x_i + ε_i.
template <int N>
Eigen::Matrix<Jet<N>, N, 1> jet_seed(const Eigen::Matrix<double, N, 1>& x) {
  Eigen::Matrix<Jet<N>, N, 1> out;
  for (int i = 0; i < N; ++i) out(i) = Jet<N>(x(i), i);
  return out;
}

/// Scalar parts of a matrix of Jets.
template <typename Derived>
auto jet_values(const Eigen::MatrixBase<Derived>& m) {
  using J = typename Derived::Scalar;
  return m.unaryExpr([](const J& x) { return x.a; }).eval();
}

/// Derivative d y / d ε of a vector of Jets (row k = y_k.v).
template <int N, int M>
Eigen::Matrix<double, M, N> jet_jacobian(const Eigen::Matrix<Jet<N>, M, 1>& y) {
  Eigen::Matrix<double, M, N> J;
  for (int k = 0; k < M; ++k) J.row(k) = y(k).v.transpose();
  return J;
}

}  // namespace liebeam::test
