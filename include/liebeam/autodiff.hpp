#pragma once
/// @file autodiff.hpp
/// Scalars for automatic differentiation through liebeam's templated
/// formulas (se3.hpp, retraction.hpp, discretisation.hpp): Jet6, a
/// first-order ceres::Jet over one node's six variation components, and
/// Jet6x6, the nested second-order Jet whose coefficients are Jet6, with the
/// Eigen traits that let both live in Eigen matrices. Used by the generic
/// discrete Lagrangian (discrete_lagrangian.hpp), the stiffness of the
/// linearised model (modes.cpp), the synthesis' pin forces (synthesis.cpp)
/// and the tests that check hand-derived Jacobians. Needs only <ceres/jet.h>
/// (header-only), not the Ceres solver.

#include <ceres/jet.h>

#include <Eigen/Core>
#include <limits>

namespace liebeam {

/// First-order Jet over the six components of one node's variation ζ_a.
using Jet6 = ceres::Jet<double, 6>;

/// Second-order scalar: an outer Jet over the six components of one node's
/// unknown ξ_b, whose coefficients are Jet6 over ζ_a. For x = S(ζ, ξ):
/// <pre>
///   x.a.a = S,   x.a.v = ∂S/∂ζ,   x.v[k].a = ∂S/∂ξ_k,   x.v[k].v[i] = ∂²S/∂ξ_k∂ζ_i
/// </pre>
/// @note Why a derived type and not plain ceres::Jet<Jet6, 6>: Ceres 2.1
///       supports nested Jets in its arithmetic and comparisons, but
///       Jet<Jet6, 6>(2) does not compile (the only converting constructor,
///       Jet(const T&), would need the explicit Jet6(double)), and every
///       liebeam formula writes constants as T(2). Jet6x6 adds exactly that
///       constructor (plus comparisons and mixed arithmetic with plain
///       numbers); Ceres's Jet arithmetic returns the base type, which
///       converts back implicitly.
struct Jet6x6 : ceres::Jet<Jet6, 6> {
  using Base = ceres::Jet<Jet6, 6>;

  Jet6x6() = default;
  /// Results of Jet arithmetic (type Base) convert back implicitly.
  Jet6x6(const Base& x) : Base(x) {}  // NOLINT(google-explicit-constructor)
  /// A constant: value s, all derivatives zero.
  template <typename S>
    requires std::is_arithmetic_v<S>
  explicit Jet6x6(S s) : Base(Jet6(static_cast<double>(s))) {}
  /// A Jet6 constant in ξ.
  explicit Jet6x6(const Jet6& s) : Base(s) {}
};

/// Comparisons of Jet6x6 look at the value only (as Ceres's do).
#define LIEBEAM_JET6X6_COMPARISON(op)                                              \
  inline bool operator op(const Jet6x6& x, const Jet6x6& y) { return x.a.a op y.a.a; } \
  template <typename S>                                                            \
    requires std::is_arithmetic_v<S>                                               \
  bool operator op(const Jet6x6& x, S s) {                                         \
    return x.a.a op static_cast<double>(s);                                        \
  }                                                                                \
  template <typename S>                                                            \
    requires std::is_arithmetic_v<S>                                               \
  bool operator op(S s, const Jet6x6& y) {                                         \
    return static_cast<double>(s) op y.a.a;                                        \
  }
LIEBEAM_JET6X6_COMPARISON(<)
LIEBEAM_JET6X6_COMPARISON(<=)
LIEBEAM_JET6X6_COMPARISON(>)
LIEBEAM_JET6X6_COMPARISON(>=)
LIEBEAM_JET6X6_COMPARISON(==)
LIEBEAM_JET6X6_COMPARISON(!=)
#undef LIEBEAM_JET6X6_COMPARISON

/// Mixed arithmetic with plain numbers (so that Jet6x6 accepts what Jet6 does).
#define LIEBEAM_JET6X6_ARITHMETIC(op)                                  \
  template <typename S>                                                \
    requires std::is_arithmetic_v<S>                                   \
  Jet6x6 operator op(const Jet6x6& x, S s) {                           \
    return Jet6x6(static_cast<const Jet6x6::Base&>(x) op Jet6x6(s));   \
  }                                                                    \
  template <typename S>                                                \
    requires std::is_arithmetic_v<S>                                   \
  Jet6x6 operator op(S s, const Jet6x6& x) {                           \
    return Jet6x6(Jet6x6(s) op static_cast<const Jet6x6::Base&>(x));   \
  }
LIEBEAM_JET6X6_ARITHMETIC(+)
LIEBEAM_JET6X6_ARITHMETIC(-)
LIEBEAM_JET6X6_ARITHMETIC(*)
LIEBEAM_JET6X6_ARITHMETIC(/)
#undef LIEBEAM_JET6X6_ARITHMETIC

}  // namespace liebeam

namespace Eigen {
/// Jet6x6 in Eigen matrices: the traits of its base, with Real = Jet6x6.
template <>
struct NumTraits<liebeam::Jet6x6> : NumTraits<liebeam::Jet6x6::Base> {
  using Real = liebeam::Jet6x6;
  using NonInteger = liebeam::Jet6x6;
  using Nested = liebeam::Jet6x6;
  using Literal = liebeam::Jet6x6;
  static Real dummy_precision() { return Real(1e-12); }
  static Real epsilon() { return Real(std::numeric_limits<double>::epsilon()); }
  static Real highest() { return Real((std::numeric_limits<double>::max)()); }
  static Real lowest() { return Real(-(std::numeric_limits<double>::max)()); }
};
template <typename Op>
struct ScalarBinaryOpTraits<liebeam::Jet6x6, liebeam::Jet6x6::Base, Op> {
  using ReturnType = liebeam::Jet6x6;
};
template <typename Op>
struct ScalarBinaryOpTraits<liebeam::Jet6x6::Base, liebeam::Jet6x6, Op> {
  using ReturnType = liebeam::Jet6x6;
};
template <typename Op>
struct ScalarBinaryOpTraits<liebeam::Jet6x6, double, Op> {
  using ReturnType = liebeam::Jet6x6;
};
template <typename Op>
struct ScalarBinaryOpTraits<double, liebeam::Jet6x6, Op> {
  using ReturnType = liebeam::Jet6x6;
};
}  // namespace Eigen
