#pragma once
/// @file second_order.hpp
/// The second-order model about a static equilibrium [paper eq. 22;
/// docs/design.md §4]: the discrete beam's equations of motion expanded to
/// second order in the displacement from the equilibrium.
///
/// Coordinates (paper eq. 20). Node a of the equilibrium g⁰_a = (R⁰_a, r⁰_a)
/// moves to
/// <pre>
///   R_a = R⁰_a exp(ψ_a^),   r_a = r⁰_a + R⁰_a u_a,   q_a = (ψ_a, u_a)   (angular first)
/// </pre>
/// with the free components of linearise() (a pinned node keeps ψ_a, a
/// clamped node none). To first order q_a is linearise()'s body
/// perturbation ε_a, so K and M below are its matrices. Why not
/// g⁰ exp(q) on SE(3): with this split the translation, a spatial point
/// force and the end-pin force are exactly linear in u, and the
/// translational kinetic energy is exactly ½ρA|u̇|²; the paper's eq. 22 is
/// written in the same variables, so its terms compare one to one.
///
/// Model. The lumped discrete Lagrangian (Discretisation) expanded to cubic
/// order, L₃ = T₂ + T₃ − V₂ − V₃:
/// <pre>
///   V(q) = Σ_e ℓ_e Φ(η_e(g(q))) = V(0) + ½ qᵀK q + V₃(q) + O(q⁴),  V₃(q) = ⅙ D³V[q, q, q]
///   T(q, q̇) = Σ_a ½ℓ_a (Ωᵀ𝕁_ω Ω + ρA|u̇|²),  Ω = J_r(ψ)ψ̇ = ψ̇ − ½ψ×ψ̇ + O(ψ²ψ̇)
///          = ½ q̇ᵀM q̇ + T₃ + O(4),   T₃ = −½ Σ_a ℓ_a ψ̇_aᵀ 𝕁_ω (ψ_a × ψ̇_a)
/// </pre>
/// (𝕁_ω = diag(ρJ), the rotational part of the section inertia). Its
/// Euler–Lagrange equations are exactly quadratic beyond the linear part:
/// <pre>
///   M q̈ + K q + N₂(q, q) + G₂(q, q̇, q̈) = f                                 (1)
///   N₂(u, v)_i = ½ Σ_jk ∂³V/∂q_i∂q_j∂q_k u_j v_k        (∇V₃(q) = N₂(q, q))
///   G₂ on node a's rotation rows: ℓ_a [ψ̇ × 𝕁_ω ψ̇ + ½ ψ × 𝕁_ω ψ̈ − ½ 𝕁_ω (ψ × ψ̈)],
///   zero on the translation rows
/// </pre>
/// (G₂ is J_rᵀ(𝕁_ω Ω̇ + Ω × 𝕁_ω Ω) to second order). The cubic energy
/// E₃ = ½q̇ᵀMq̇ + T₃ + ½qᵀKq + V₃ is an exact invariant of (1) when f = 0.
/// N₂ depends on the map of the discrete strain (`map`); the node
/// coordinates are always those of eq. 20 (another parametrisation
/// q → q + O(q²) would change N₂ by K times its second-order part).
///
/// Evaluation. ∂³V is exact to round-off: each element's 12×12×12 tensor of
/// third derivatives of ℓ_e Φ(η_e) in (q_e, q_{e+1}) comes from nested
/// automatic differentiation (Jet6x6x6: four passes, one per block of node
/// multiplicities), symmetrised over the six orders of differentiation. An
/// element tensor is 1728 numbers; N₂(u, v) costs 1728 multiply-adds per
/// element.

#include <array>
#include <vector>

#include <Eigen/Core>

#include "liebeam/beam_model.hpp"
#include "liebeam/modes.hpp"
#include "liebeam/retraction.hpp"
#include "liebeam/se3.hpp"

namespace liebeam {

/// g(q) of eq. 20 for one node: (R⁰ exp(ψ^), r⁰ + R⁰ u), q = (ψ, u).
template <typename T>
Se3T<T> displaced_pose(const Se3& g0, const Vector6T<T>& q) {
  const Matrix3T<T> R0 = g0.R.cast<T>();
  return Se3T<T>(Matrix3T<T>(R0 * so3_exp<T>(Vector3T<T>(angular(q)))),
                 Vector3T<T>(g0.r.cast<T>() + R0 * linear(q)));
}

/// Per-node twists (Mode::shape, body twists) as a vector over the free dofs
/// of `lin`: entry i is component lin.dof_component[i] of node lin.dof_node[i].
Eigen::VectorXd dof_vector(const std::vector<Vector6>& per_node, const Linearisation& lin);

class SecondOrderModel {
 public:
  /// The model of `model` about poses g (an unloaded equilibrium). Throws
  /// like linearise() (an invalid model, a pose count that does not match,
  /// loads, a prescribed end motion).
  SecondOrderModel(const BeamModel& model, RetractionKind map, const std::vector<Se3>& g);

  /// K, M and the numbering of the free dofs (as linearise()).
  const Linearisation& linear() const { return linear_; }
  /// Number of free dofs n (the length of every q below).
  int dofs() const { return static_cast<int>(linear_.mass.size()); }

  /// N₂(u, v) of (1) (symmetric in u and v).
  Eigen::VectorXd potential_force(const Eigen::VectorXd& u, const Eigen::VectorXd& v) const;
  /// N₂(u, v) on the dofs i with rows[i] != 0 only, the others 0: what a
  /// projection onto modes supported on those dofs needs (modal coupling
  /// coefficients, synthesis.hpp), at a fraction of the cost.
  Eigen::VectorXd potential_force(const Eigen::VectorXd& u, const Eigen::VectorXd& v,
                                  const std::vector<char>& rows) const;
  /// G₂(q, q̇, q̈) of (1).
  Eigen::VectorXd inertial_force(const Eigen::VectorXd& q, const Eigen::VectorXd& qdot,
                                 const Eigen::VectorXd& qddot) const;
  /// V₃(q) = ⅙ D³V[q, q, q] = ⅓ qᵀN₂(q, q).
  double cubic_potential(const Eigen::VectorXd& q) const;
  /// T₃(q, q̇) = −½ Σ_a ℓ_a ψ̇_aᵀ 𝕁_ω (ψ_a × ψ̇_a).
  double cubic_kinetic(const Eigen::VectorXd& q, const Eigen::VectorXd& qdot) const;
  /// E₃ = ½q̇ᵀMq̇ + T₃ + ½qᵀKq + V₃, measured from the equilibrium's V(0).
  double energy(const Eigen::VectorXd& q, const Eigen::VectorXd& qdot) const;
  /// The accelerations of (1) for a generalised force f: (M + ∂G₂/∂q̈) q̈ =
  /// f − Kq − N₂(q, q) − G₂(q, q̇, 0), solved node by node (the q̈ term is
  /// block diagonal).
  Eigen::VectorXd acceleration(const Eigen::VectorXd& q, const Eigen::VectorXd& qdot,
                               const Eigen::VectorXd& f) const;

  /// The poses g(q) of eq. 20 (for comparisons with the full model).
  std::vector<Se3> poses(const Eigen::VectorXd& q) const;
  /// The equilibrium poses g⁰.
  const std::vector<Se3>& equilibrium() const { return g0_; }

 private:
  using Tensor12 = std::vector<double>;  // 12 × 12 × 12, index (i·12 + j)·12 + k
  /// Node a's six coordinates out of q (held components 0).
  Vector6 node(const Eigen::VectorXd& q, int a) const;
  void check_size(const Eigen::VectorXd& x, const char* name) const;
  Eigen::VectorXd potential_force_rows(const Eigen::VectorXd& u, const Eigen::VectorXd& v,
                                       const std::vector<char>* rows) const;

  Linearisation linear_;
  std::vector<Se3> g0_;
  std::vector<double> node_length_;    // ℓ_a of the lumped mass
  Vector3 rotational_inertia_;         // 𝕁_ω = diag(ρJ)
  std::vector<std::array<int, 6>> index_;  // dof of (node, component), −1 if held
  std::vector<Tensor12> third_;        // per element, ∂³(ℓ_e Φ_e)
};

}  // namespace liebeam
