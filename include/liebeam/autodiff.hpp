#pragma once
/// @file autodiff.hpp
/// Scalars for automatic differentiation through liebeam's templated
/// formulas (se3.hpp, retraction.hpp, discretisation.hpp): Jet6, a
/// first-order ceres::Jet over one node's six variation components, and the
/// nested Jets of higher order (NestedJet: Jet6x6 of second order, Jet6x6x6
/// of third), with the Eigen traits that let them live in Eigen matrices.
/// Used by the generic discrete Lagrangian (discrete_lagrangian.hpp), the
/// stiffness of the linearised model (modes.cpp), the synthesis' pin forces
/// (synthesis.cpp), the second-order model's cubic terms (second_order.cpp)
/// and the tests that check hand-derived Jacobians. Needs only <ceres/jet.h>
/// (header-only), not the Ceres solver.

#include <ceres/jet.h>

#include <Eigen/Core>
#include <limits>

namespace liebeam {

/// First-order Jet over the six components of one node's variation ζ_a.
using Jet6 = ceres::Jet<double, 6>;

/// A ceres::Jet over N variables whose coefficients are `Inner` (a Jet or a
/// NestedJet): one more order of derivatives than Inner. The value and the
/// derivatives of order k sit k levels down (see Jet6x6 and Jet6x6x6).
/// @note Why a derived type and not plain ceres::Jet<Inner, N>: Ceres 2.1
///       supports nested Jets in its arithmetic and comparisons, but
///       Jet<Jet6, 6>(2) does not compile (the only converting constructor,
///       Jet(const T&), would need the explicit Jet6(double)), and every
///       liebeam formula writes constants as T(2). NestedJet adds exactly
///       that constructor (plus comparisons and mixed arithmetic with plain
///       numbers); Ceres's Jet arithmetic returns the base type, which
///       converts back implicitly.
template <typename Inner, int N>
struct NestedJet : ceres::Jet<Inner, N> {
  using Base = ceres::Jet<Inner, N>;

  NestedJet() = default;
  /// Results of Jet arithmetic (type Base) convert back implicitly.
  NestedJet(const Base& x) : Base(x) {}  // NOLINT(google-explicit-constructor)
  /// A constant: value s, all derivatives zero.
  template <typename S>
    requires std::is_arithmetic_v<S>
  explicit NestedJet(S s) : Base(Inner(static_cast<double>(s))) {}
  /// An Inner constant in the outer variables.
  explicit NestedJet(const Inner& s) : Base(s) {}
};

/// Second-order scalar: an outer Jet over the six components of one node's
/// unknown ξ_b, whose coefficients are Jet6 over ζ_a. For x = S(ζ, ξ):
/// <pre>
///   x.a.a = S,   x.a.v = ∂S/∂ζ,   x.v[k].a = ∂S/∂ξ_k,   x.v[k].v[i] = ∂²S/∂ξ_k∂ζ_i
/// </pre>
using Jet6x6 = NestedJet<Jet6, 6>;

/// Third-order scalar over three sets of six variables (x, y, z), outermost z:
/// x.a.a.a = S, x.v[l].v[k].v[i] = ∂³S/∂z_l∂y_k∂x_i (the second-order model,
/// second_order.cpp).
using Jet6x6x6 = NestedJet<Jet6x6, 6>;

/// The value (order 0) of a plain number or a (nested) Jet.
inline double jet_value(double x) { return x; }
template <typename T, int N>
double jet_value(const ceres::Jet<T, N>& x) {
  return jet_value(x.a);
}

/// Comparisons of NestedJets look at the value only (as Ceres's do).
#define LIEBEAM_NESTED_JET_COMPARISON(op)                                        \
  template <typename I, int N>                                                   \
  bool operator op(const NestedJet<I, N>& x, const NestedJet<I, N>& y) {         \
    return jet_value(x) op jet_value(y);                                         \
  }                                                                              \
  template <typename I, int N, typename S>                                       \
    requires std::is_arithmetic_v<S>                                             \
  bool operator op(const NestedJet<I, N>& x, S s) {                              \
    return jet_value(x) op static_cast<double>(s);                               \
  }                                                                              \
  template <typename I, int N, typename S>                                       \
    requires std::is_arithmetic_v<S>                                             \
  bool operator op(S s, const NestedJet<I, N>& y) {                              \
    return static_cast<double>(s) op jet_value(y);                               \
  }
LIEBEAM_NESTED_JET_COMPARISON(<)
LIEBEAM_NESTED_JET_COMPARISON(<=)
LIEBEAM_NESTED_JET_COMPARISON(>)
LIEBEAM_NESTED_JET_COMPARISON(>=)
LIEBEAM_NESTED_JET_COMPARISON(==)
LIEBEAM_NESTED_JET_COMPARISON(!=)
#undef LIEBEAM_NESTED_JET_COMPARISON

/// Mixed arithmetic with plain numbers (so that a NestedJet accepts what Jet6
/// does). They take the base ceres::Jet<I, N> (I itself a Jet), so that the
/// results of Ceres's arithmetic, which have the base type, accept numbers too.
#define LIEBEAM_NESTED_JET_ARITHMETIC(op)                                          \
  template <typename I, int N, typename S>                                         \
    requires(std::is_arithmetic_v<S> && !std::is_arithmetic_v<I>)                 \
  NestedJet<I, N> operator op(const ceres::Jet<I, N>& x, S s) {                    \
    return NestedJet<I, N>(x op NestedJet<I, N>(s));                               \
  }                                                                                \
  template <typename I, int N, typename S>                                         \
    requires(std::is_arithmetic_v<S> && !std::is_arithmetic_v<I>)                 \
  NestedJet<I, N> operator op(S s, const ceres::Jet<I, N>& x) {                    \
    return NestedJet<I, N>(NestedJet<I, N>(s) op x);                               \
  }
LIEBEAM_NESTED_JET_ARITHMETIC(+)
LIEBEAM_NESTED_JET_ARITHMETIC(-)
LIEBEAM_NESTED_JET_ARITHMETIC(*)
LIEBEAM_NESTED_JET_ARITHMETIC(/)
#undef LIEBEAM_NESTED_JET_ARITHMETIC

}  // namespace liebeam

namespace Eigen {
/// NestedJets in Eigen matrices: the traits of the base, with Real = the NestedJet.
template <typename I, int N>
struct NumTraits<liebeam::NestedJet<I, N>> : NumTraits<typename liebeam::NestedJet<I, N>::Base> {
  using Real = liebeam::NestedJet<I, N>;
  using NonInteger = Real;
  using Nested = Real;
  using Literal = Real;
  static Real dummy_precision() { return Real(1e-12); }
  static Real epsilon() { return Real(std::numeric_limits<double>::epsilon()); }
  static Real highest() { return Real((std::numeric_limits<double>::max)()); }
  static Real lowest() { return Real(-(std::numeric_limits<double>::max)()); }
};
template <typename I, int N, typename Op>
struct ScalarBinaryOpTraits<liebeam::NestedJet<I, N>, ceres::Jet<I, N>, Op> {
  using ReturnType = liebeam::NestedJet<I, N>;
};
template <typename I, int N, typename Op>
struct ScalarBinaryOpTraits<ceres::Jet<I, N>, liebeam::NestedJet<I, N>, Op> {
  using ReturnType = liebeam::NestedJet<I, N>;
};
template <typename I, int N, typename Op>
struct ScalarBinaryOpTraits<liebeam::NestedJet<I, N>, double, Op> {
  using ReturnType = liebeam::NestedJet<I, N>;
};
template <typename I, int N, typename Op>
struct ScalarBinaryOpTraits<double, liebeam::NestedJet<I, N>, Op> {
  using ReturnType = liebeam::NestedJet<I, N>;
};
}  // namespace Eigen

namespace liebeam {

/// Six Jet6x6 variables at 0, seeded as the inner set ζ (x.a.v[i] = 1) when
/// `inner` and as the outer set ξ (x.v[i].a = 1) when `outer`: both for the
/// second derivatives within one node, one of them across two nodes.
inline Eigen::Matrix<Jet6x6, 6, 1> seed_jet6x6(bool inner, bool outer) {
  Eigen::Matrix<Jet6x6, 6, 1> s;
  for (int i = 0; i < 6; ++i) {
    s[i] = Jet6x6(0.0);
    if (inner) s[i].a.v[i] = 1;
    if (outer) s[i].v[i].a = 1;
  }
  return s;
}

}  // namespace liebeam
