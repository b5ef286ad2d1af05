#pragma once
/// @file discrete_lagrangian.hpp
/// Discrete Hamilton's principle, directly [docs/design.md §3, "Generic discrete
/// Hamilton's principle"; Marsden & West, Acta Numerica 10 (2001), §1.2 and
/// §3.2 (forcing)]: a discrete Lagrangian L_d(g^j, g^{j+1}) written once,
/// templated on the scalar; its discrete Euler–Poincaré (DEP) residual and the
/// residual's Jacobian by automatic differentiation (ceres::Jet); a Ceres
/// solver that advances one step. This is the reference against which every
/// hand-derived residual is tested, and the door through which other
/// integrator studies plug in their own L_d.
///
/// Twists, momenta and wrenches are ordered (angular, linear), ANGULAR PART
/// FIRST (docs/design.md §1). Variations are right-translated body variations,
/// δg = g ζ, realised as g → g τ(ζ); to first order this does not depend on
/// the retraction (dτ_0 = I).
///
/// <pre>
///   DEP residual of node a at step j (forced, Lagrange–d'Alembert):
///     R_a = ∂/∂ζ_a [ L_d(g^{j−1}, g^j) + L_d(g^j, g^{j+1}) ]|_{g_a^j → g_a^j τ(ζ_a), ζ=0} + Δt f_a   (1)
///         =  p_a^j + D1_a L_d(g^j, g^{j+1}) + Δt f_a
///   discrete Legendre transform (body momentum of node a at g^{j+1}):
///     p_a^{j+1} = D2_a L_d(g^j, g^{j+1}) := ∂/∂ζ L_d(g^j, g^{j+1})|_{g_a^{j+1} → g_a^{j+1} τ(ζ)}       (2)
///   discrete momentum map (Noether; exact for a left-invariant L_d without loads):
///     J^{j+1} = Σ_a Ad*_{(g_a^{j+1})⁻¹} p_a^{j+1}                                                        (3)
///   unknown of step j+1 (what the solver and the Jacobian use):
///     g_a^{j+1} = g_a^j τ(Δt ξ_a),   J_ab = ∂R_a/∂ξ_b                                                     (4)
/// </pre>
/// f_a is the body-frame wrench at node a (a NodeForcing; for a beam,
/// Discretisation::body_load, already multiplied by the node length), taken
/// at (g_a^j, t_j): the same left-rectangle forcing as the explicit scheme.
///
/// For BeamDiscreteLagrangian, (1) is m_a times the explicit scheme's
/// residual explicit_dep_residual (which is divided by m_a).
///
/// Plugging in a discrete Lagrangian (section 2 says what it may look like):
/// <pre>
///   struct MyLd {                                  // global form
///     double dt;  Matrix6 M;
///     template <typename T>
///     T operator()(std::span<const Se3T<T>> g0, std::span<const Se3T<T>> g1) const {
///       const Vector6T<T> xi = discrete_velocity<CayleyMap, T>(g0[0], g1[0], dt);
///       return T(0.5 * dt) * xi.dot(M.cast<T>() * xi);
///     }
///   };
///   GenericDep<MyLd, CayleyMap> dep(MyLd{dt, M}, dt);          // + optional NodeForcing
///   auto stepper = GenericStepper<MyLd, CayleyMap>::from_poses(dep, g_prev, g);
///   stepper.step();                      // throws StepFailure if not converged
///   stepper.poses(); stepper.momenta(); stepper.momentum_map();
/// </pre>
/// dep.node_residual_and_jacobian(a, g_prev, g, xi, t, &row) gives R_a and
/// ∂R_a/∂ξ_b: what a hand-derived residual is tested against.
///
/// @note Scalars. L_d is evaluated with three scalars: double (values), Jet6
///       (gradients in ζ_a: residuals, momenta) and Jet6x6 (second derivative
///       ∂²/∂ξ_b∂ζ_a: Jacobians). Write every constant as T(c) — T(0.5) * x,
///       not 0.5 * x — and branch only through comparisons (Jets compare by
///       value). Avoid √ and norms at exactly zero (their derivative is NaN).

#include <ceres/ceres.h>

#include <Eigen/Core>
#include <algorithm>
#include <array>
#include <cmath>
#include <concepts>
#include <cstddef>
#include <functional>
#include <limits>
#include <span>
#include <sstream>
#include <stdexcept>
#include <string>
#include <tuple>
#include <type_traits>
#include <utility>
#include <vector>

#include "liebeam/autodiff.hpp"
#include "liebeam/beam_model.hpp"
#include "liebeam/discretisation.hpp"
#include "liebeam/integrator.hpp"
#include "liebeam/retraction.hpp"
#include "liebeam/se3.hpp"

namespace liebeam {

// 1. Scalars for automatic differentiation: Jet6, Jet6x6 (autodiff.hpp).

// ============================================================================
// 2. What a discrete Lagrangian is
// ============================================================================
//
// Two forms; a type may provide both (the local one is then used).
//
//  * Global form: the whole configuration at once,
//
//      template <typename T>
//      T operator()(std::span<const Se3T<T>> g0, std::span<const Se3T<T>> g1) const;
//
//    (a `const std::vector<Se3T<T>>&` signature is accepted too). g0 = g^j,
//    g1 = g^{j+1}, one pose per node. Most general (any coupling), but each
//    evaluation costs O(N) and the residual needs one per node: O(N²) per
//    residual, O(N³) per Jacobian. The poses are passed from buffers that
//    GenericDep allocates once per call and reuses for every evaluation, so
//    no evaluation allocates (spans rather than vectors for that reason).
//
//  * Local (chain) form: L_d = Σ_a node_term + Σ_e element_term for an open
//    chain of nodes 0..N, element e joining nodes e and e+1:
//
//      int nodes() const;                                   // N + 1
//      template <typename T>
//      T node_term(int a, const Se3T<T>& g0_a, const Se3T<T>& g1_a) const;
//      template <typename T>
//      T element_term(int e, const Se3T<T>& g0_e, const Se3T<T>& g0_e1,
//                     const Se3T<T>& g1_e, const Se3T<T>& g1_e1) const;
//
//    Every beam L_d with nearest-neighbour coupling has this form (kinetic
//    energy per node; strain energy per element, at g^j, g^{j+1}, a midpoint
//    or any average). A node's residual then touches three terms: O(1) per
//    node, a block-tridiagonal Jacobian, and a sharper stopping test (each
//    term's contribution is known separately, so the round-off floor of the
//    residual is known; docs/design.md §3, "Solver tolerance").
//
// Both must compile for T = double, Jet6 and Jet6x6 (see the file's @note).

namespace detail {

template <typename L, typename T>
concept SpanLagrangianFor = requires(const L& ld, std::span<const Se3T<T>> g) {
  { ld(g, g) } -> std::convertible_to<T>;
};
template <typename L, typename T>
concept VectorLagrangianFor = requires(const L& ld, const std::vector<Se3T<T>>& g) {
  { ld(g, g) } -> std::convertible_to<T>;
};
template <typename L, typename T>
concept GlobalLagrangianFor = SpanLagrangianFor<L, T> || VectorLagrangianFor<L, T>;

template <typename L, typename T>
concept LocalLagrangianFor = requires(const L& ld, int i, const Se3T<T>& g) {
  { ld.node_term(i, g, g) } -> std::convertible_to<T>;
  { ld.element_term(i, g, g, g, g) } -> std::convertible_to<T>;
};

}  // namespace detail

/// L_d(g^j, g^{j+1}) over the whole configuration (global form, see above).
template <typename L>
concept GlobalDiscreteLagrangian =
    detail::GlobalLagrangianFor<L, double> && detail::GlobalLagrangianFor<L, Jet6> &&
    detail::GlobalLagrangianFor<L, Jet6x6>;

/// L_d as node and element terms of an open chain (local form, see above).
template <typename L>
concept LocalDiscreteLagrangian =
    requires(const L& ld) {
      { ld.nodes() } -> std::convertible_to<int>;
    } && detail::LocalLagrangianFor<L, double> && detail::LocalLagrangianFor<L, Jet6> &&
    detail::LocalLagrangianFor<L, Jet6x6>;

/// Anything GenericDep accepts.
template <typename L>
concept DiscreteLagrangian = GlobalDiscreteLagrangian<L> || LocalDiscreteLagrangian<L>;

/// L_d(g0, g1) in scalar T, whichever form L provides (local: the sum of its
/// terms). Allocates only for a global form called with vectors.
template <typename T, typename L>
  requires DiscreteLagrangian<L>
T evaluate_lagrangian(const L& ld, std::span<const Se3T<T>> g0, std::span<const Se3T<T>> g1) {
  if constexpr (LocalDiscreteLagrangian<L>) {
    const int n = static_cast<int>(g0.size());
    T sum = T(0);
    for (int a = 0; a < n; ++a) sum = sum + T(ld.node_term(a, g0[a], g1[a]));
    for (int e = 0; e + 1 < n; ++e)
      sum = sum + T(ld.element_term(e, g0[e], g0[e + 1], g1[e], g1[e + 1]));
    return sum;
  } else if constexpr (detail::SpanLagrangianFor<L, T>) {
    return T(ld(g0, g1));
  } else {
    const std::vector<Se3T<T>> v0(g0.begin(), g0.end()), v1(g1.begin(), g1.end());
    return T(ld(v0, v1));
  }
}

// ============================================================================
// 3. The explicit scheme's discrete Lagrangian
// ============================================================================

/// L_d of the explicit-in-strain scheme [docs/design.md §2; Demoures 2015]:
/// <pre>
///   L_d(g^j, g^{j+1}) = Δt [ Σ_a m_a ½ ξ_aᵀ 𝕁 ξ_a − Σ_e ℓ_e ½ (η_e − η0_e)ᵀ ℂ (η_e − η0_e) ]
///   ξ_a = τ⁻¹((g_a^j)⁻¹ g_a^{j+1}) / Δt,   η_e = τ⁻¹((g_e^j)⁻¹ g_{e+1}^j) / ℓ_e
/// </pre>
/// in local form: node_term = Δt m_a K(ξ_a), element_term = −Δt ℓ_e Φ(η_e)
/// (it does not depend on g^{j+1}, which makes the scheme explicit). The
/// global operator() is their sum. The terms are the Discretisation's
/// (element_strain, element_energy, node_kinetic_energy); it is held by
/// copy, so the one passed in need not outlive this object.
template <typename Map>
class BeamDiscreteLagrangian {
 public:
  /// Throws std::invalid_argument if dt ≤ 0 or if the discretisation was
  /// built for another retraction (its η0 would be inconsistent with Map).
  BeamDiscreteLagrangian(const Discretisation& disc, double dt) : dt_(dt), disc_(disc) {
    if (!(std::isfinite(dt) && dt > 0)) {
      std::ostringstream os;
      os << "BeamDiscreteLagrangian: dt = " << dt << " violates dt > 0";
      throw std::invalid_argument(os.str());
    }
    if (std::string(to_string(disc.map())) != Map::kName)
      throw std::invalid_argument(std::string("BeamDiscreteLagrangian<") + Map::kName +
                                  ">: discretisation map = " + to_string(disc.map()) +
                                  " violates map = " + Map::kName);
  }

  int nodes() const { return disc_.nodes(); }
  double dt() const { return dt_; }

  /// Δt m_a ½ ξ_aᵀ 𝕁 ξ_a.
  template <typename T>
  T node_term(int a, const Se3T<T>& g0, const Se3T<T>& g1) const {
    return T(dt_) * disc_.node_kinetic_energy<T>(a, discrete_velocity<Map, T>(g0, g1, dt_));
  }

  /// −Δt ℓ_e ½ (η_e − η0_e)ᵀ ℂ (η_e − η0_e), η_e from g^j only.
  template <typename T>
  T element_term(int e, const Se3T<T>& g0a, const Se3T<T>& g0b, const Se3T<T>& /*g1a*/,
                 const Se3T<T>& /*g1b*/) const {
    return T(-dt_) * disc_.element_energy<T>(e, disc_.element_strain<Map, T>(e, g0a, g0b));
  }

  /// The whole L_d (global form): Σ node_term + Σ element_term.
  template <typename T>
  T operator()(std::span<const Se3T<T>> g0, std::span<const Se3T<T>> g1) const {
    T sum = T(0);
    for (int a = 0; a < nodes(); ++a) sum = sum + node_term<T>(a, g0[a], g1[a]);
    for (int e = 0; e + 1 < nodes(); ++e)
      sum = sum + element_term<T>(e, g0[e], g0[e + 1], g1[e], g1[e + 1]);
    return sum;
  }

 private:
  double dt_;
  Discretisation disc_;  // the one definition of strains and energies
};

// ============================================================================
// 4. The DEP residual and its Jacobian, by automatic differentiation
// ============================================================================

/// Body-frame wrench (moment, force) at node a, pose g_a, time t; f_a in (1).
/// For a beam it is the load already multiplied by the node length.
using NodeForcing = std::function<Vector6(int a, const Se3& g_a, double t)>;

/// The loads of a discretised beam as a NodeForcing: Discretisation::body_load
/// (point forces and moments, gravity). Holds a copy of `disc`.
NodeForcing body_load_forcing(const Discretisation& disc);

/// The generic DEP residual (1) of a discrete Lagrangian `Ld` (any type
/// satisfying DiscreteLagrangian), with ξ-Jacobians for the parametrisation
/// (4) through retraction `Map`. All residuals are un-normalised (no division
/// by m_a), in the units of momentum.
///
/// Thread-safety: const member functions do not share mutable state.
template <typename Ld, typename Map>
  requires DiscreteLagrangian<Ld>
class GenericDep {
 public:
  using Poses = std::span<const Se3>;
  using Twists = std::span<const Vector6>;
  /// True when Ld provides the local (chain) form, which is then used.
  static constexpr bool kLocal = LocalDiscreteLagrangian<Ld>;

  /// `dt` is the step of the parametrisation (4) and of the forcing Δt f_a.
  /// If Ld has a dt() member it must equal `dt`. Throws std::invalid_argument.
  GenericDep(Ld lagrangian, double dt, NodeForcing forcing = {})
      : ld_(std::move(lagrangian)), dt_(dt), forcing_(std::move(forcing)) {
    if (!(std::isfinite(dt) && dt > 0)) {
      std::ostringstream os;
      os << "GenericDep: dt = " << dt << " violates dt > 0";
      throw std::invalid_argument(os.str());
    }
    if constexpr (requires { double(ld_.dt()); }) {
      if (double(ld_.dt()) != dt) {
        std::ostringstream os;
        os.precision(17);
        os << "GenericDep: dt = " << dt << " violates dt = lagrangian.dt() = " << ld_.dt();
        throw std::invalid_argument(os.str());
      }
    }
  }

  const Ld& lagrangian() const { return ld_; }
  double dt() const { return dt_; }
  const NodeForcing& forcing() const { return forcing_; }

  /// The nodes b whose ξ_b enter R_a, as [first, last]: a−1..a+1 (clipped)
  /// for the local form, all nodes for the global form.
  std::pair<int, int> stencil(int a, int n) const {
    if constexpr (kLocal) return {std::max(0, a - 1), std::min(n - 1, a + 1)};
    return {0, n - 1};
  }

  /// Δt f_a(g_a, t); zero without forcing.
  Vector6 force(int a, const Se3& g_a, double t) const {
    return forcing_ ? Vector6(dt_ * forcing_(a, g_a, t)) : Vector6::Zero();
  }

  /// g_a τ(Δt ξ_a) for every node: the poses of step j+1 in (4).
  std::vector<Se3> next_poses(Poses g, Twists xi) const {
    check_sizes("next_poses", g.size(), xi.size(), "xi");
    std::vector<Se3> out(g.size());
    for (std::size_t a = 0; a < g.size(); ++a) out[a] = g[a] * Map::tau(Vector6(dt_ * xi[a]));
    return out;
  }

  // ---------------------------------------------------------------- momenta

  /// p_a = D2_a L_d(g0, g1), (2): the body momentum of node a at g1.
  Vector6 node_momentum(int a, Poses g0, Poses g1) const {
    const int n = check_pair("node_momentum", g0, g1);
    check_node("node_momentum", a, n);
    Scratch<Jet6> scratch;
    return d2(a, n, g0, g1, &scratch);
  }
  /// F⁺L_d: p_a for every node.
  std::vector<Vector6> momenta(Poses g0, Poses g1) const {
    const int n = check_pair("momenta", g0, g1);
    std::vector<Vector6> p(n);
    Scratch<Jet6> scratch;
    for (int a = 0; a < n; ++a) p[a] = d2(a, n, g0, g1, &scratch);
    return p;
  }
  /// F⁻L_d = −D1 L_d(g0, g1): body momenta at g0 (equal to F⁺L_d(g^{j−1}, g^j)
  /// exactly when the unforced DEP equations hold).
  std::vector<Vector6> momenta_minus(Poses g0, Poses g1) const {
    const int n = check_pair("momenta_minus", g0, g1);
    std::vector<Vector6> p(n);
    Scratch<Jet6> scratch;
    auto next = [&](int i) { return g1[i]; };
    for (int a = 0; a < n; ++a) p[a] = -d1_value(a, n, g0, next, nullptr, &scratch);
    return p;
  }
  /// J = Σ_a Ad*_{(g1_a)⁻¹} D2_a L_d(g0, g1), (3): spatial (angular about the
  /// origin, linear).
  Vector6 momentum_map(Poses g0, Poses g1) const {
    const std::vector<Vector6> p = momenta(g0, g1);
    Vector6 J = Vector6::Zero();
    for (std::size_t a = 0; a < p.size(); ++a) J += coadjoint_inverse<double>(g1[a], p[a]);
    return J;
  }

  // ---------------------------------------------------------------- residual at given poses

  /// R_a, (1), with g^{j+1} given as poses.
  Vector6 node_residual(int a, Poses g_prev, Poses g, Poses g_next, double t) const {
    const int n = check_triple("node_residual", g_prev, g, g_next);
    check_node("node_residual", a, n);
    Scratch<Jet6> scratch;
    auto next = [&](int i) { return g_next[i]; };
    return d2(a, n, g_prev, g, &scratch) + force(a, g[a], t) +
           d1_value(a, n, g, next, nullptr, &scratch);
  }
  /// R for every node, 6(N+1) rows (node a in rows 6a..6a+5).
  Eigen::VectorXd residual(Poses g_prev, Poses g, Poses g_next, double t) const {
    const int n = check_triple("residual", g_prev, g, g_next);
    Eigen::VectorXd r(6 * n);
    Scratch<Jet6> scratch;
    auto next = [&](int i) { return g_next[i]; };
    for (int a = 0; a < n; ++a)
      r.segment<6>(6 * a) = d2(a, n, g_prev, g, &scratch) + force(a, g[a], t) +
                            d1_value(a, n, g, next, nullptr, &scratch);
    return r;
  }

  // ---------------------------------------------------------------- residual in the unknown ξ

  /// R_a as a function of the unknowns ξ of (4), and, if `jacobian_row` is
  /// non-null, its blocks ∂R_a/∂ξ_b for b = 0..N (zero outside stencil()).
  Vector6 node_residual_and_jacobian(int a, Poses g_prev, Poses g, Twists xi, double t,
                                     std::vector<Matrix6>* jacobian_row = nullptr) const {
    const int n = check_pair("node_residual_and_jacobian", g_prev, g);
    check_sizes("node_residual_and_jacobian", g.size(), xi.size(), "xi");
    check_node("node_residual_and_jacobian", a, n);
    Scratch<Jet6> scratch;
    const Vector6 known = d2(a, n, g_prev, g, &scratch) + force(a, g[a], t);
    return known + d1_of_xi(a, n, g, xi, jacobian_row);
  }
  /// R for every node and, if `jacobian` is non-null, the dense 6(N+1)×6(N+1)
  /// Jacobian J(6a+i, 6b+k) = ∂R_{a,i}/∂ξ_{b,k}.
  Eigen::VectorXd residual_and_jacobian(Poses g_prev, Poses g, Twists xi, double t,
                                        Eigen::MatrixXd* jacobian = nullptr) const {
    return residual_and_jacobian_from_momenta(momenta(g_prev, g), g, xi, t, jacobian);
  }

  /// Momentum form: R_a = p_a + D1_a L_d(g, g τ(Δt ξ)) + Δt f_a with p given
  /// (p = F⁺L_d(g^{j−1}, g^j), or at j = 0 the Legendre transform of the
  /// initial velocity). `magnitude`, if non-null, receives the sums of the
  /// norms of the terms that add up to R_a, (angular rows, linear rows): the
  /// scale of its round-off floor.
  Vector6 node_residual_from_momenta(int a, Twists p, Poses g, Twists xi, double t,
                                     std::vector<Matrix6>* jacobian_row = nullptr,
                                     Eigen::Vector2d* magnitude = nullptr) const {
    const int n = static_cast<int>(g.size());
    check_sizes("node_residual_from_momenta", g.size(), p.size(), "p");
    check_sizes("node_residual_from_momenta", g.size(), xi.size(), "xi");
    check_node("node_residual_from_momenta", a, n);
    const Vector6 f = force(a, g[a], t);
    Eigen::Vector2d mag = kind_norms(p[a]) + kind_norms(f);
    Vector6 r;
    if (jacobian_row) {
      r = p[a] + f + d1_of_xi(a, n, g, xi, jacobian_row, &mag);
    } else {
      Scratch<Jet6> scratch;
      auto next = [&](int i) { return Se3(g[i] * Map::tau(Vector6(dt_ * xi[i]))); };
      r = p[a] + f + d1_value(a, n, g, next, &mag, &scratch);
    }
    if (magnitude) *magnitude = mag;
    return r;
  }
  /// Momentum form for every node, with the dense Jacobian if requested.
  Eigen::VectorXd residual_and_jacobian_from_momenta(Twists p, Poses g, Twists xi, double t,
                                                     Eigen::MatrixXd* jacobian = nullptr) const {
    const int n = static_cast<int>(g.size());
    check_sizes("residual_and_jacobian_from_momenta", g.size(), p.size(), "p");
    check_sizes("residual_and_jacobian_from_momenta", g.size(), xi.size(), "xi");
    Eigen::VectorXd r(6 * n);
    if (jacobian) jacobian->setZero(6 * n, 6 * n);
    std::vector<Matrix6> row;
    for (int a = 0; a < n; ++a) {
      r.segment<6>(6 * a) = node_residual_from_momenta(a, p, g, xi, t, jacobian ? &row : nullptr);
      if (jacobian)
        for (int b = 0; b < n; ++b) jacobian->block<6, 6>(6 * a, 6 * b) = row[b];
    }
    return r;
  }

  // ---------------------------------------------------------------- used by the solver

  /// D1_a L_d(g, g τ(Δt ξ)) with ξ_i = xi_at(i) (called only for i in
  /// stencil(a, n)); if `blocks` is non-null it receives ∂/∂ξ_b for b in the
  /// stencil (blocks->at(b − first)); `magnitude` accumulates the per-term
  /// norms (see node_residual_from_momenta).
  template <typename XiAt>
  Vector6 d1(int a, int n, Poses g, const XiAt& xi_at, std::vector<Matrix6>* blocks,
             Eigen::Vector2d* magnitude) const {
    if (!blocks) {
      Scratch<Jet6> scratch;
      auto next = [&](int i) { return Se3(g[i] * Map::tau(Vector6(dt_ * Vector6(xi_at(i))))); };
      return d1_value(a, n, g, next, magnitude, &scratch);
    }
    return d1_jacobian(a, n, g, xi_at, blocks, magnitude);
  }

  /// (‖angular part‖, ‖linear part‖).
  static Eigen::Vector2d kind_norms(const Vector6& x) {
    return Eigen::Vector2d(angular(x).norm(), linear(x).norm());
  }

 private:
  /// Pose buffers of the global form, allocated once per call.
  template <typename S>
  struct Scratch {
    std::vector<Se3T<S>> g0, g1;
  };

  /// Evaluates, in scalar S, the terms of L_d(G0, G1) that touch node a,
  /// G0_i = pose0(i), G1_i = pose1(i): local form, node term a and elements
  /// a−1, a (one entry each); global form, the whole L_d (one entry).
  template <typename S, typename P0, typename P1>
  int terms(int a, int n, const P0& pose0, const P1& pose1, std::array<S, 3>* out,
            Scratch<S>* scratch) const {
    if constexpr (kLocal) {
      int k = 0;
      (*out)[k++] = S(ld_.node_term(a, pose0(a), pose1(a)));
      if (a > 0)
        (*out)[k++] = S(ld_.element_term(a - 1, pose0(a - 1), pose0(a), pose1(a - 1), pose1(a)));
      if (a + 1 < n)
        (*out)[k++] = S(ld_.element_term(a, pose0(a), pose0(a + 1), pose1(a), pose1(a + 1)));
      return k;
    } else {
      scratch->g0.resize(n);
      scratch->g1.resize(n);
      for (int i = 0; i < n; ++i) {
        scratch->g0[i] = pose0(i);
        scratch->g1[i] = pose1(i);
      }
      if constexpr (detail::SpanLagrangianFor<Ld, S>)
        (*out)[0] = S(ld_(std::span<const Se3T<S>>(scratch->g0),
                          std::span<const Se3T<S>>(scratch->g1)));
      else
        (*out)[0] = S(ld_(scratch->g0, scratch->g1));
      return 1;
    }
  }

  /// ζ seeded as the Jet6 infinitesimals (inner layer for Jet6x6).
  template <typename S>
  static Vector6T<S> zeta_seed() {
    Vector6T<S> z;
    for (int i = 0; i < 6; ++i) {
      if constexpr (std::is_same_v<S, Jet6>)
        z[i] = Jet6(0.0, i);
      else
        z[i] = Jet6x6(Jet6x6::Base(Jet6(0.0, i)));
    }
    return z;
  }
  /// ξ seeded as the outer infinitesimals of Jet6x6.
  static Vector6T<Jet6x6> xi_seed(const Vector6& xi) {
    Vector6T<Jet6x6> x;
    for (int k = 0; k < 6; ++k) x[k] = Jet6x6(Jet6x6::Base(Jet6(xi[k]), k));
    return x;
  }

  /// D2_a L_d(g0, g1): perturb g1_a.
  Vector6 d2(int a, int n, Poses g0, Poses g1, Scratch<Jet6>* scratch) const {
    const Se3T<Jet6> ga = g1[a].cast<Jet6>() * Map::template tau<Jet6>(zeta_seed<Jet6>());
    auto pose0 = [&](int i) { return g0[i].cast<Jet6>(); };
    auto pose1 = [&](int i) { return i == a ? ga : g1[i].cast<Jet6>(); };
    std::array<Jet6, 3> t;
    const int k = terms<Jet6>(a, n, pose0, pose1, &t, scratch);
    Vector6 out = Vector6::Zero();
    for (int m = 0; m < k; ++m) out += t[m].v;
    return out;
  }

  /// D1_a L_d(g, G1), G1_i = next(i) (double poses): perturb g_a.
  template <typename Next>
  Vector6 d1_value(int a, int n, Poses g, const Next& next, Eigen::Vector2d* magnitude,
                   Scratch<Jet6>* scratch) const {
    const Se3T<Jet6> ga = g[a].cast<Jet6>() * Map::template tau<Jet6>(zeta_seed<Jet6>());
    auto pose0 = [&](int i) { return i == a ? ga : g[i].cast<Jet6>(); };
    auto pose1 = [&](int i) { return Se3(next(i)).template cast<Jet6>(); };
    std::array<Jet6, 3> t;
    const int k = terms<Jet6>(a, n, pose0, pose1, &t, scratch);
    Vector6 out = Vector6::Zero();
    for (int m = 0; m < k; ++m) {
      out += t[m].v;
      if (magnitude) *magnitude += kind_norms(t[m].v);
    }
    return out;
  }

  /// D1_a and its ξ-blocks, one Jet6x6 pass per column node b.
  template <typename XiAt>
  Vector6 d1_jacobian(int a, int n, Poses g, const XiAt& xi_at, std::vector<Matrix6>* blocks,
                      Eigen::Vector2d* magnitude) const {
    const auto [lo, hi] = stencil(a, n);
    blocks->assign(hi - lo + 1, Matrix6::Zero());
    const Se3T<Jet6x6> ga = g[a].cast<Jet6x6>() * Map::template tau<Jet6x6>(zeta_seed<Jet6x6>());
    auto pose0 = [&](int i) { return i == a ? ga : g[i].cast<Jet6x6>(); };
    Scratch<Jet6x6> scratch;
    Vector6 out = Vector6::Zero();
    for (int b = lo; b <= hi; ++b) {
      const Vector6T<Jet6x6> step_b = Jet6x6(dt_) * xi_seed(xi_at(b));
      const Se3T<Jet6x6> gb = g[b].cast<Jet6x6>() * Map::template tau<Jet6x6>(step_b);
      auto pose1 = [&](int i) {
        if (i == b) return gb;
        return Se3(g[i] * Map::tau(Vector6(dt_ * Vector6(xi_at(i))))).template cast<Jet6x6>();
      };
      std::array<Jet6x6, 3> t;
      const int k = terms<Jet6x6>(a, n, pose0, pose1, &t, &scratch);
      Matrix6& B = (*blocks)[b - lo];
      for (int m = 0; m < k; ++m) {
        for (int kk = 0; kk < 6; ++kk) B.col(kk) += t[m].v[kk].v;
        if (b == a) {
          out += t[m].a.v;
          if (magnitude) *magnitude += kind_norms(t[m].a.v);
        }
      }
    }
    return out;
  }

  /// D1_a from the full ξ, the blocks spread over the whole row.
  Vector6 d1_of_xi(int a, int n, Poses g, Twists xi, std::vector<Matrix6>* row,
                   Eigen::Vector2d* magnitude = nullptr) const {
    auto xi_at = [&](int i) { return xi[i]; };
    if (!row) return d1(a, n, g, xi_at, nullptr, magnitude);
    std::vector<Matrix6> blocks;
    const Vector6 r = d1_jacobian(a, n, g, xi_at, &blocks, magnitude);
    const int lo = stencil(a, n).first;
    row->assign(n, Matrix6::Zero());
    for (std::size_t k = 0; k < blocks.size(); ++k) (*row)[lo + k] = blocks[k];
    return r;
  }

  // ---------------------------------------------------------------- input checks

  int check_pair(const char* what, Poses g0, Poses g1) const {
    check_sizes(what, g0.size(), g1.size(), "the second configuration");
    if constexpr (kLocal) {
      if (static_cast<int>(g0.size()) != ld_.nodes()) {
        std::ostringstream os;
        os << "GenericDep::" << what << ": configuration size = " << g0.size()
           << " violates size = lagrangian.nodes() = " << ld_.nodes();
        throw std::invalid_argument(os.str());
      }
    }
    if (g0.empty()) throw std::invalid_argument(std::string("GenericDep::") + what + ": no nodes");
    return static_cast<int>(g0.size());
  }
  int check_triple(const char* what, Poses g0, Poses g1, Poses g2) const {
    check_sizes(what, g1.size(), g2.size(), "g_next");
    return check_pair(what, g0, g1);
  }
  static void check_sizes(const char* what, std::size_t n, std::size_t m, const char* name) {
    if (n != m) {
      std::ostringstream os;
      os << "GenericDep::" << what << ": " << name << " size = " << m << " violates size = " << n
         << " (one entry per node)";
      throw std::invalid_argument(os.str());
    }
  }
  static void check_node(const char* what, int a, int n) {
    if (a < 0 || a >= n) {
      std::ostringstream os;
      os << "GenericDep::" << what << ": node = " << a << " violates 0 <= node < " << n;
      throw std::invalid_argument(os.str());
    }
  }

  Ld ld_;
  double dt_;
  NodeForcing forcing_;
};

// ============================================================================
// 5. Advancing one step with Ceres
// ============================================================================

/// Options of the generic step solver. The decision is always this library's
/// own residual test; Ceres's tolerances are set near round-off so that they
/// do not stop it early.
struct GenericSolverOptions {
  /// Converged when, at every node and for each kind of rows (angular,
  /// linear),
  /// <pre>
  ///   ‖R_a‖ ≤ tolerance · Σ_terms ‖term‖ + 4 ν_a,                                  (5)
  ///   ν_a = Σ_b ‖ |∂R_a/∂ξ_b| δξ_b ‖,  δξ_b = (ε/Δt) (1, 1, 1, s_b, s_b, s_b),
  ///   s_b = ‖r_b^{j+1}‖ + Δt ‖v_b‖
  /// </pre>
  /// The terms are those that add up to R_a (p_a, Δt f_a and each term's
  /// ζ-derivative; the whole D1_a for a global-form L_d): the round-off of
  /// their sum. ν_a is the change of R_a when the poses g^{j+1} move by one
  /// unit in the last place: L_d sees ξ only through (g^j)⁻¹ g^{j+1}, whose
  /// translation loses ε‖r‖ to cancellation, so no solve can do better
  /// (a beam 5 m from the origin at Δt = 4 ms: ν/‖p‖ ≈ 1e-13).
  /// 1e-13 keeps solver error invisible in long runs. For a global-form L_d
  /// whose D1 hides large cancelling terms (stiff prestressed beams), the
  /// first floor is higher: use the local form or raise this.
  double tolerance = 1e-13;
  /// Cap on the Ceres iterations of one solve (one Ceres iteration is one
  /// Newton step when the trust region is inactive).
  int max_iterations = 30;
  /// The residual weights (1 over the right-hand side of (5)) are fixed
  /// during a Ceres solve (at its initial guess); if the test at the
  /// solution's own weights fails, the solve is repeated from there, at most
  /// this many solves in all.
  int max_solves = 3;
  /// Ceres linear solver. DENSE_QR works on J itself (no squaring of its
  /// condition number) and suits small beams; SPARSE_NORMAL_CHOLESKY exploits
  /// the block-tridiagonal structure of a local-form L_d for long beams.
  ceres::LinearSolverType linear_solver = ceres::DENSE_QR;
  /// Ceres: |Δcost|/cost below which it stops. Near round-off.
  double function_tolerance = 1e-16;
  /// Ceres: max-norm of the gradient of ½‖r̃‖² below which it stops
  /// (r̃ the weighted residual, ~ε at round-off; effectively disabled).
  double gradient_tolerance = 1e-32;
  /// Ceres: ‖Δξ‖ ≤ tol (‖ξ‖ + tol) stops it (a Newton step at round-off).
  double parameter_tolerance = 1e-16;

  /// Throws std::invalid_argument "tolerance = -1 violates 0 < tolerance < 1".
  void validate() const;
};

namespace detail {
/// "ceres: <termination>: <message>" for failure messages.
std::string describe(const ceres::Solver::Summary& summary);
/// Weight 1/s of one (node, kind) residual, s = the right-hand side of (5)
/// divided by the tolerance: `magnitude` = Σ‖term‖ (floored at 1e-10 of the
/// largest over the nodes, `max_magnitude`), `noise` = ν. 1 if s = 0.
double residual_weight(double magnitude, double max_magnitude, double noise, double tolerance);
}  // namespace detail

/// Advances a discrete Lagrangian system in time with the generic DEP
/// residual: the position–momentum form of the variational integrator,
/// <pre>
///   given (g^j, p^j):  solve  p^j + D1 L_d(g^j, g^j τ(Δt ξ)) + Δt f(g^j, t_j) = 0  for ξ,
///                      g^{j+1} = g^j τ(Δt ξ),   p^{j+1} = D2 L_d(g^j, g^{j+1}).
/// </pre>
/// The state (g^j, p^j) starts either from poses g^{−1}, g^0 (p^0 =
/// F⁺L_d(g^{−1}, g^0)) or from given body momenta (e.g. m_a 𝕁 ξ_a(0) for a
/// beam: the explicit scheme's start).
///
/// Supports (optional, one per node): a clamped node keeps ξ = 0 and drops
/// its six rows; a pinned node keeps v = 0 (its position held) and only its
/// three rotational rows, as the explicit scheme does. Without them every
/// node is free.
///
/// As the library's integrators do, step() refuses to go past a step that did
/// not converge: it throws StepFailure with the node and the residual, and
/// leaves the state unchanged.
template <typename Ld, typename Map>
  requires DiscreteLagrangian<Ld>
class GenericStepper {
 public:
  using Dep = GenericDep<Ld, Map>;
  using Poses = std::span<const Se3>;
  using Twists = std::span<const Vector6>;

  /// From poses g^j and body momenta p^j; `xi_guess` (optional) is the first
  /// step's initial guess (default 0; for a beam, its initial body twists).
  GenericStepper(Dep dep, std::vector<Se3> g, std::vector<Vector6> p,
                 GenericSolverOptions options = {}, std::vector<Support> supports = {},
                 double t0 = 0, std::vector<Vector6> xi_guess = {})
      : dep_(std::move(dep)),
        options_(std::move(options)),
        supports_(std::move(supports)),
        g_(std::move(g)),
        p_(std::move(p)),
        xi_(std::move(xi_guess)),
        t0_(t0) {
    options_.validate();
    const std::size_t n = g_.size();
    if (n == 0) throw std::invalid_argument("GenericStepper: no nodes");
    auto check = [n](std::size_t m, const char* name) {
      if (m != n) {
        std::ostringstream os;
        os << "GenericStepper: " << name << " size = " << m << " violates size = " << n
           << " (one entry per node)";
        throw std::invalid_argument(os.str());
      }
    };
    check(p_.size(), "momenta");
    if (xi_.empty()) xi_.assign(n, Vector6::Zero());
    check(xi_.size(), "xi_guess");
    if (supports_.empty()) supports_.assign(n, Support::kFree);
    check(supports_.size(), "supports");
  }

  /// From the poses of two consecutive steps: p^0 = F⁺L_d(g^{−1}, g^0), and
  /// the first guess is the previous discrete velocity τ⁻¹(g^{−1}⁻¹ g^0)/Δt.
  static GenericStepper from_poses(Dep dep, const std::vector<Se3>& g_prev, std::vector<Se3> g,
                                   GenericSolverOptions options = {},
                                   std::vector<Support> supports = {}, double t0 = 0) {
    std::vector<Vector6> p = dep.momenta(g_prev, g);
    std::vector<Vector6> xi(g.size());
    for (std::size_t a = 0; a < g.size(); ++a)
      xi[a] = discrete_velocity<Map, double>(g_prev[a], g[a], dep.dt());
    return GenericStepper(std::move(dep), std::move(g), std::move(p), std::move(options),
                          std::move(supports), t0, std::move(xi));
  }

  /// Advances one step. Throws StepFailure (state unchanged) if the solve did
  /// not converge.
  const StepStatus& step() {
    StepStatus s = do_step();
    if (!s.converged) throw StepFailure(steps_, std::move(s));
    ++steps_;
    last_status_ = std::move(s);
    return last_status_;
  }

  /// Solves the DEP equations of one step for ξ from the guess in *xi (in:
  /// guess, out: solution). Never throws on non-convergence: the status says.
  StepStatus solve(Twists p, Poses g, double t, std::vector<Vector6>* xi) const;

  const Dep& dep() const { return dep_; }
  const GenericSolverOptions& options() const { return options_; }
  const std::vector<Support>& supports() const { return supports_; }
  /// Poses g^j.
  const std::vector<Se3>& poses() const { return g_; }
  /// Body momenta p^j = F⁺L_d(g^{j−1}, g^j).
  const std::vector<Vector6>& momenta() const { return p_; }
  /// ξ of the last step (g^j = g^{j−1} τ(Δt ξ)), or the initial guess.
  const std::vector<Vector6>& twists() const { return xi_; }
  long steps() const { return steps_; }
  double time() const { return t0_ + static_cast<double>(steps_) * dep_.dt(); }
  const StepStatus& last_status() const { return last_status_; }
  /// J^j = Σ_a Ad*_{(g_a^j)⁻¹} p_a^j, (3).
  Vector6 momentum_map() const { return spatial_momentum(g_, p_); }

 private:
  StepStatus do_step() {
    std::vector<Vector6> xi = xi_;
    StepStatus s = solve(p_, g_, time(), &xi);
    if (!s.converged) return s;
    std::vector<Se3> g_next = dep_.next_poses(g_, xi);
    p_ = dep_.momenta(g_, g_next);
    g_ = std::move(g_next);
    xi_ = std::move(xi);
    return s;
  }

  /// What the Ceres cost functions read.
  struct Context {
    const Dep* dep;
    Poses g;
    std::vector<Vector6> known;   ///< p_a + Δt f_a
    std::vector<Vector6> weight;  ///< 1/scale per row; 0 for dropped rows
    int n;
  };

  /// Rows of node a (local form) or of all nodes (global form, a == -1).
  class Cost final : public ceres::CostFunction {
   public:
    Cost(const Context* c, int a) : c_(c), a_(a) {
      if (a_ >= 0) {
        std::tie(lo_, hi_) = c_->dep->stencil(a_, c_->n);
        set_num_residuals(6);
      } else {
        lo_ = 0;
        hi_ = c_->n - 1;
        set_num_residuals(6 * c_->n);
      }
      for (int b = lo_; b <= hi_; ++b) mutable_parameter_block_sizes()->push_back(6);
    }
    int first() const { return lo_; }
    int last() const { return hi_; }

    bool Evaluate(double const* const* parameters, double* residuals,
                  double** jacobians) const override {
      auto xi_at = [&](int i) { return Vector6(Eigen::Map<const Vector6>(parameters[i - lo_])); };
      const int first_row_node = a_ >= 0 ? a_ : 0;
      const int last_row_node = a_ >= 0 ? a_ : c_->n - 1;
      std::vector<Matrix6> blocks;
      bool finite = true;
      for (int a = first_row_node; a <= last_row_node; ++a) {
        const int row = 6 * (a - first_row_node);
        const Vector6 r = c_->known[a] + c_->dep->d1(a, c_->n, c_->g, xi_at,
                                                     jacobians ? &blocks : nullptr, nullptr);
        const Vector6& w = c_->weight[a];
        Eigen::Map<Eigen::VectorXd>(residuals + row, 6) = w.cwiseProduct(r);
        finite = finite && r.allFinite();
        if (!jacobians) continue;
        const int b_lo = c_->dep->stencil(a, c_->n).first;
        for (int b = lo_; b <= hi_; ++b) {
          double* jb = jacobians[b - lo_];
          if (!jb) continue;
          // Row-major (num_residuals × 6) block of parameter b.
          Eigen::Map<Eigen::Matrix<double, Eigen::Dynamic, 6, Eigen::RowMajor>> J(
              jb, num_residuals(), 6);
          const int k = b - b_lo;
          if (k >= 0 && k < static_cast<int>(blocks.size())) {
            J.block<6, 6>(row, 0) = w.asDiagonal() * blocks[k];
            finite = finite && blocks[k].allFinite();
          } else {
            J.block<6, 6>(row, 0).setZero();
          }
        }
      }
      return finite;
    }

   private:
    const Context* c_;
    int a_, lo_ = 0, hi_ = 0;
  };

  /// Stops Ceres as soon as test (5) holds with the solve's fixed weights:
  /// a max-norm test, evaluated on the state Ceres writes back every
  /// iteration (its own cost is a 2-norm over all nodes).
  class ResidualStop final : public ceres::IterationCallback {
   public:
    ResidualStop(const GenericStepper* stepper, const Context* ctx, const std::vector<Vector6>* xi,
                 double tolerance)
        : stepper_(stepper), ctx_(ctx), xi_(xi), tolerance_(tolerance) {}
    ceres::CallbackReturnType operator()(const ceres::IterationSummary&) override {
      return stepper_->max_weighted(*ctx_, *xi_).first <= tolerance_
                 ? ceres::SOLVER_TERMINATE_SUCCESSFULLY
                 : ceres::SOLVER_CONTINUE;
    }

   private:
    const GenericStepper* stepper_;
    const Context* ctx_;
    const std::vector<Vector6>* xi_;
    double tolerance_;
  };

  /// Sets ctx->weight from test (5) at ξ (magnitudes, and ν from the
  /// Jacobian) and returns (max over nodes and kinds of the weighted
  /// residual norm, that node).
  std::pair<double, int> weigh(Context* ctx, const std::vector<Eigen::Vector2d>& fixed_magnitude,
                               const std::vector<Vector6>& xi) const;
  /// (max over nodes and kinds of ‖w ⊙ R_a‖, that node) with ctx's weights.
  std::pair<double, int> max_weighted(const Context& ctx, const std::vector<Vector6>& xi) const;

  Dep dep_;
  GenericSolverOptions options_;
  std::vector<Support> supports_;
  std::vector<Se3> g_;
  std::vector<Vector6> p_, xi_;
  double t0_ = 0;
  long steps_ = 0;
  StepStatus last_status_;
};

template <typename Ld, typename Map>
  requires DiscreteLagrangian<Ld>
std::pair<double, int> GenericStepper<Ld, Map>::weigh(
    Context* ctx, const std::vector<Eigen::Vector2d>& fixed_magnitude,
    const std::vector<Vector6>& xi) const {
  const int n = ctx->n;
  const double dt = dep_.dt();
  constexpr double eps = std::numeric_limits<double>::epsilon();
  // δξ_b of (5): one ulp of g_b^{j+1}, pulled back to ξ.
  std::vector<Vector6> ulp(n);
  for (int b = 0; b < n; ++b) {
    const Se3 next = ctx->g[b] * Map::tau(Vector6(dt * xi[b]));
    const double s = next.r.norm() + dt * linear(xi[b]).norm();
    ulp[b] << Vector3::Constant(eps / dt), Vector3::Constant(eps * s / dt);
  }
  std::vector<Eigen::Vector2d> mag(n), noise(n, Eigen::Vector2d::Zero());
  std::vector<Matrix6> blocks;
  auto xi_at = [&](int i) { return xi[i]; };
  for (int a = 0; a < n; ++a) {
    mag[a] = fixed_magnitude[a];
    dep_.d1(a, n, ctx->g, xi_at, &blocks, &mag[a]);
    const int lo = dep_.stencil(a, n).first;
    for (std::size_t k = 0; k < blocks.size(); ++k) {
      const Vector6 change = blocks[k].cwiseAbs() * ulp[lo + k];
      noise[a] += Dep::kind_norms(change);
    }
  }
  Eigen::Vector2d max_mag = Eigen::Vector2d::Zero();
  for (int a = 0; a < n; ++a) max_mag = max_mag.cwiseMax(mag[a]);
  ctx->weight.assign(n, Vector6::Zero());
  for (int a = 0; a < n; ++a) {
    const Support s = supports_[a];
    const double tol = options_.tolerance;
    const double w_ang = detail::residual_weight(mag[a][0], max_mag[0], noise[a][0], tol);
    const double w_lin = detail::residual_weight(mag[a][1], max_mag[1], noise[a][1], tol);
    if (s != Support::kClamped) angular(ctx->weight[a]).setConstant(w_ang);
    if (s == Support::kFree) linear(ctx->weight[a]).setConstant(w_lin);
  }
  return max_weighted(*ctx, xi);
}

template <typename Ld, typename Map>
  requires DiscreteLagrangian<Ld>
std::pair<double, int> GenericStepper<Ld, Map>::max_weighted(const Context& ctx,
                                                             const std::vector<Vector6>& xi) const {
  auto xi_at = [&](int i) { return xi[i]; };
  double worst = 0;
  int worst_node = -1;
  for (int a = 0; a < ctx.n; ++a) {
    const Vector6 r = ctx.known[a] + dep_.d1(a, ctx.n, ctx.g, xi_at, nullptr, nullptr);
    const Vector6 rw = ctx.weight[a].cwiseProduct(r);
    const double e = std::max(angular(rw).norm(), linear(rw).norm());
    if (!(e <= worst)) {  // also catches NaN
      worst = std::isfinite(e) ? e : std::numeric_limits<double>::infinity();
      worst_node = a;
    }
  }
  return {worst, worst_node};
}

template <typename Ld, typename Map>
  requires DiscreteLagrangian<Ld>
StepStatus GenericStepper<Ld, Map>::solve(Twists p, Poses g, double t,
                                          std::vector<Vector6>* xi) const {
  const int n = static_cast<int>(g.size());
  if (static_cast<int>(p.size()) != n || static_cast<int>(xi->size()) != n ||
      static_cast<int>(supports_.size()) != n) {
    std::ostringstream os;
    os << "GenericStepper::solve: p, xi, supports sizes = " << p.size() << ", " << xi->size()
       << ", " << supports_.size() << " violate size = " << n << " (one entry per node)";
    throw std::invalid_argument(os.str());
  }
  if constexpr (Dep::kLocal) {
    if (n != dep_.lagrangian().nodes()) {
      std::ostringstream os;
      os << "GenericStepper::solve: configuration size = " << n
         << " violates size = lagrangian.nodes() = " << dep_.lagrangian().nodes();
      throw std::invalid_argument(os.str());
    }
  }
  Context ctx{&dep_, g, std::vector<Vector6>(n), {}, n};
  std::vector<Eigen::Vector2d> fixed_magnitude(n);
  for (int a = 0; a < n; ++a) {
    const Vector6 f = dep_.force(a, g[a], t);
    ctx.known[a] = p[a] + f;
    fixed_magnitude[a] = Dep::kind_norms(p[a]) + Dep::kind_norms(f);
    if (supports_[a] == Support::kClamped) (*xi)[a].setZero();
    if (supports_[a] == Support::kPinned) linear((*xi)[a]).setZero();
  }
  bool any_unknown = false;
  for (Support s : supports_) any_unknown = any_unknown || s != Support::kClamped;

  StepStatus status;
  std::string ceres_report;
  int iterations = 0;
  for (int round = 0;; ++round) {
    const auto [worst, worst_node] = weigh(&ctx, fixed_magnitude, *xi);
    status.max_residual = worst;
    status.worst_node = worst_node;
    if (worst <= options_.tolerance || !any_unknown) break;
    if (round == options_.max_solves || !std::isfinite(worst)) {
      std::ostringstream os;
      os.precision(3);
      os << "generic DEP solve: node " << worst_node << " relative residual " << worst
         << " > tolerance " << options_.tolerance << " after " << iterations
         << " iterations (t = " << t << " s; " << ceres_report << ")";
      status.converged = false;
      status.message = os.str();
      break;
    }
    ceres::Problem::Options problem_options;
    ceres::Problem problem(problem_options);
    if constexpr (Dep::kLocal) {
      for (int a = 0; a < n; ++a) {
        if (supports_[a] == Support::kClamped) continue;  // no rows
        auto* cost = new Cost(&ctx, a);
        std::vector<double*> blocks;
        for (int b = cost->first(); b <= cost->last(); ++b) blocks.push_back((*xi)[b].data());
        problem.AddResidualBlock(cost, nullptr, blocks);
      }
    } else {
      auto* cost = new Cost(&ctx, -1);
      std::vector<double*> blocks;
      for (int b = 0; b < n; ++b) blocks.push_back((*xi)[b].data());
      problem.AddResidualBlock(cost, nullptr, blocks);
    }
    for (int a = 0; a < n; ++a) {
      double* x = (*xi)[a].data();
      if (!problem.HasParameterBlock(x)) continue;
      if (supports_[a] == Support::kClamped) problem.SetParameterBlockConstant(x);
      if (supports_[a] == Support::kPinned)
        problem.SetManifold(x, new ceres::SubsetManifold(6, {3, 4, 5}));
    }
    ceres::Solver::Options so;
    so.minimizer_type = ceres::TRUST_REGION;
    so.trust_region_strategy_type = ceres::LEVENBERG_MARQUARDT;
    so.initial_trust_region_radius = 1e16;  // μ ≈ 0: Newton steps
    so.max_trust_region_radius = 1e16;
    so.linear_solver_type = options_.linear_solver;
    so.max_num_iterations = options_.max_iterations;
    so.function_tolerance = options_.function_tolerance;
    so.gradient_tolerance = options_.gradient_tolerance;
    so.parameter_tolerance = options_.parameter_tolerance;
    so.logging_type = ceres::SILENT;
    so.minimizer_progress_to_stdout = false;
    so.num_threads = 1;
    so.update_state_every_iteration = true;  // ResidualStop reads *xi
    ResidualStop stop(this, &ctx, xi, options_.tolerance);
    so.callbacks.push_back(&stop);
    ceres::Solver::Summary summary;
    ceres::Solve(so, &problem, &summary);
    iterations += std::max(0, summary.num_successful_steps) +
                  std::max(0, summary.num_unsuccessful_steps);
    ceres_report = detail::describe(summary);
  }
  status.max_iterations = iterations;
  return status;
}

}  // namespace liebeam
