#pragma once
/// @file explicit_scheme.hpp
/// Explicit-in-strain multisymplectic Lie-group variational integrator
/// [Demoures et al., Numer. Math. 130 (2015); DESIGN.md §2].
///
/// Discrete action, with m_a = ½(ℓ_{a−1} + ℓ_a) and ℓ_e element lengths:
/// <pre>
///   S_d = Σ_j Δt [ Σ_a m_a K(ξ_a^j) − Σ_e ℓ_e Φ(η_e^j) ] + Lagrange–d'Alembert forcing
/// </pre>
/// Variations δg = g ζ give at every node a and step j the discrete
/// Euler–Poincaré equation (DEP)
/// <pre>
///   m_a [ dτ⁻¹_{−Δt ξ_a^{j−1}}ᵀ μ_a^{j−1} − dτ⁻¹_{Δt ξ_a^j}ᵀ μ_a^j ]
///   − Δt [ dτ⁻¹_{−ℓ η_{a−1}^j}ᵀ λ_{a−1}^j − dτ⁻¹_{ℓ η_a^j}ᵀ λ_a^j ] + Δt f_a^j = 0      (2.1)
/// </pre>
/// μ = 𝕁ξ, λ = ℂ(η − η0), f_a the body-frame load at the node (moment, force).
/// The strain terms are known at step j, so each node solves its own
/// six-dimensional equation
/// <pre>
///   dτ⁻¹_{Δt ξ}ᵀ 𝕁 ξ = p_a,   p_a = π_a^− + (Δt/m_a)[ dτ⁻¹_{ℓη_a}ᵀλ_a − dτ⁻¹_{−ℓη_{a−1}}ᵀλ_{a−1} + f_a ]   (2.2)
/// </pre>
/// with π_a^− = dτ⁻¹_{−Δt ξ^{j−1}}ᵀ 𝕁 ξ^{j−1} (at j = 0: 𝕁 ξ(0), the discrete
/// Legendre transform of the initial velocity), by ceres::TinySolver, then
/// g_a^{j+1} = g_a^j τ(Δt ξ_a^j).
///
/// Boundary nodes: pinned keeps the three rotational rows of (2.2) with v = 0;
/// clamped has ξ = 0.
///
/// Momentum map (exactly conserved without loads):
/// <pre>  J^{j+1} = Σ_a Ad*_{(g_a^{j+1})⁻¹} m_a dτ⁻¹_{−Δt ξ_a^j}ᵀ 𝕁 ξ_a^j </pre>
/// Energy diagnostic (bounded, O(Δt²), no drift), reported after step j+1,
/// every term centred at t_j + Δt/2:
/// <pre>  E = Σ_a m_a K(ξ_a^j) + ½ [V(g^j) + V(g^{j+1})] − ½ [W^j + W^{j+1}] </pre>
/// External work: W^{j+1} = W^j + ½(F^j + F^{j+1})·(r^{j+1} − r^j)
///                                + ½(M^j + M^{j+1})·R^j θ,  θ = log(R^{jᵀ}R^{j+1}),
/// exact for dead forces (their potential −F·r).

#include <vector>

#include "liebeam/integrator.hpp"

namespace liebeam {

/// The residual (2.1) of node a, divided by m_a, as a function of the
/// unknown ξ = ξ_a^j, with its Jacobian ∂r/∂ξ when `jacobian` is non-null:
/// <pre>  r(ξ) = π_a^− − dτ⁻¹_{Δtξ}ᵀ 𝕁 ξ + (Δt/m_a)[ stress terms + f_a ]   </pre>
/// `g_prev`, `g` are the poses at steps j−1 and j. Exposed so that tests can
/// compare it with the generic discrete-Lagrangian path (discrete_lagrangian.hpp).
/// Free nodes only (all six rows).
template <typename Map>
Vector6 explicit_dep_residual(const Discretisation& disc, double dt,
                              const std::vector<Se3>& g_prev, const std::vector<Se3>& g,
                              int a, double t, const Vector6& xi, Matrix6* jacobian);

/// Right-hand side and Jacobian pieces of (2.2) for one retraction.
template <typename Map>
struct ExplicitNodeEquation {
  /// f(ξ) = dτ⁻¹_{Δtξ}ᵀ 𝕁 ξ and, if J non-null, ∂f/∂ξ.
  static Vector6 momentum(const Vector6& xi, const Vector6& inertia, double dt, Matrix6* J);
};

namespace detail {
/// f(ξ) = dτ⁻¹_{Δtξ}ᵀ 𝕁 ξ and ∂f/∂ξ by automatic differentiation (ceres::Jet):
/// the reference the hand-derived Jacobians of both maps are tested against
/// (tests/exp_jacobian_test.cpp). Instantiated for CayleyMap and ExpMap.
template <typename Map>
Vector6 autodiff_momentum(const Vector6& xi, const Vector6& inertia, double dt, Matrix6* J);
}  // namespace detail

/// The explicit scheme for retraction Map.
template <typename Map>
class ExplicitScheme final : public Integrator {
 public:
  ExplicitScheme(Discretisation disc, const InitialConditions& initial,
                 IntegratorOptions options);

  const std::vector<Se3>& poses() const override { return g_; }
  const std::vector<Vector6>& twists() const override { return xi_; }
  Diagnostics diagnostics() const override;

 private:
  StepStatus do_step() override;
  /// Solves (2.2) at node a for ξ (in: initial guess, out: solution).
  bool solve_node(int a, const Vector6& p, Vector6* xi, int* iterations, double* residual) const;
  /// Strains of g → stress_left_, stress_right_ and the stored energy.
  void update_stress(const std::vector<Se3>& g, double* potential);

  std::vector<Se3> g_, g_next_;
  std::vector<Vector6> xi_, xi_next_;
  /// π_a^−: the left discrete momentum of each node (body frame).
  std::vector<Vector6> pi_minus_;
  /// Per-element stress pushed to its two nodes: dτ⁻¹_{ℓη}ᵀλ and dτ⁻¹_{−ℓη}ᵀλ.
  std::vector<Vector6> stress_left_, stress_right_;
  /// Spatial load (moment, force) of each node at time().
  std::vector<Vector6> load_;
  /// 𝕁^{−½}, the scaling of the node residuals.
  Vector6 inv_sqrt_inertia_ = Vector6::Ones();
  double potential_prev_ = 0, potential_ = 0;
  double work_ = 0, work_prev_ = 0;
};

}  // namespace liebeam
