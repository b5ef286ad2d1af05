#pragma once
/// @file explicit_scheme.hpp
/// Explicit-in-strain multisymplectic Lie-group variational integrator
/// [Demoures et al., Numer. Math. 130 (2015); docs/design.md §2].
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
/// Legendre transform of the initial velocity), then g_a^{j+1} = g_a^j τ(Δt ξ_a^j).
///
/// Node solve (IntegratorOptions::solver). Both solvers run Newton's method
/// to the test ‖𝕁^{−½}(F(ξ) − p)‖ < tol ‖𝕁^{−½}p‖ with F the left side of
/// (2.2) (plus ½cΔt𝕁ξ, (2.4)); a node that has not met it after
/// max_iterations Newton steps fails the step. Below the tolerance the native
/// solver goes on while an iteration still gains tenfold, down to tol/100, as
/// TinySolver's second iteration does in practice: a residual left at the
/// tolerance repeats its direction from step to step and the momentum map
/// integrates it (5e-10 relative over 6000 steps of the 3-D flying
/// spaghetti, against 1e-14 at round-off). kCeres: ceres::TinySolver
/// on the six rows (Levenberg–Marquardt with a 10³⁰ trust region: Newton
/// through the normal equations). kNewton (default): with x = Δtξ = (x_ω, x_v),
/// m = 𝕁ξ = (m_ω, m_v), ĉ = ½cΔt, α = 1 + ĉ, the three linear rows of (2.2)
/// are linear in m_v for a given ω: their block of dτ⁻¹_x is A(x_ω) =
/// I − ½x_ω^ (Cayley), J(x_ω)⁻¹ (exp), so Aᵀ = I + ½X + γX² with X = x_ω^,
/// γ = 0 (Cayley), γ = d(θ²) (exp, the J⁻¹ coefficient), θ = |x_ω|:
/// <pre>
///   (αI + ½X + γX²) m_v = p_v
///   ⇒ m_v(ω) = a₀p_v + a₁ x_ω×p_v + a₂ x_ω×(x_ω×p_v),                          (2.5)
///     a₀ = 1/α, a₁ = −½/D, a₂ = (¼ − γg)/(αD),  g = α − γθ²,  D = g² + ¼θ²
/// </pre>
/// (the eigenvalues of X are 0, ±iθ; exp without damping: a₁ = −(1−cosθ)/θ²,
/// a₂ = (θ − sinθ)/θ³, i.e. m_v = J(x_ω)ᵀp_v). That leaves the three rotational
/// rows in ω alone, R(ω) = F_ω(ω, v(ω)) − p_ω with v = 𝕁_v⁻¹m_v(ω), solved by
/// Newton with a 3×3 direct solve (cofactors):
/// <pre>
///   R'(ω) Δ = −R(ω),   R' = ∂_ωF_ω + ∂_vF_ω G,   G = ∂v/∂ω = −Δt 𝕁_v⁻¹ (αI + ½X + γX²)⁻¹ ∂_{x_ω}(Aᵀm_v)|_{m_v}   (2.6)
/// </pre>
/// Along v(ω) the linear rows hold exactly, Aᵀm_v = p_v − ĉm_v =: q, which
/// makes the coupling terms simple. Cayley, b = ½x_ω, h = ½Δt, u = ½x_v:
/// <pre>
///   F_ω = αm_ω + b×m_ω + b(b·m_ω) + u×q
///   R'  = α𝕁_ω + b^𝕁_ω − h m_ω^ + Δt b m_ωᵀ + h(b·m_ω) I − h²(q^𝕁_v⁻¹ + ĉ v^) C⁻¹m_v^,     (2.7)
///   C⁻¹ = (αI + b^)⁻¹ = (α²I − αb^ + bbᵀ)/(α(α² + |b|²))
/// </pre>
/// Exp (W = x_ω^, V = x_v^, Qᵀ of ExpMap::dtau_inv_transpose_times):
/// <pre>
///   F_ω = J⁻ᵀ(m_ω − Qᵀq) + ĉm_ω
///   R'  = Δt ∂_ω(J⁻ᵀy)|_y + J⁻ᵀ[𝕁_ω − Δt(D_ω + D_v G) + ĉ Qᵀ 𝕁_v G] + ĉ𝕁_ω,   y = m_ω − Qᵀq     (2.8)
/// </pre>
/// with D_ω = ∂_{x_ω}(Qᵀq), D_v = ∂_{x_v}(Qᵀq) at fixed q (the chain rule of
/// exp_momentum's ∂_x(Qᵀa), written through p^r^ = r pᵀ − (p·r)I as a hat,
/// a multiple of I and two outer products; explicit_scheme.cpp). Newton starts
/// from a predictor that costs no evaluation: the last step kept
/// f(ξ^{j−1}) = dτ⁻¹_{Δtξ^{j−1}}ᵀ𝕁ξ^{j−1}, so the residual at the old guess is
/// known, r⁻ = f(ξ^{j−1}) + ĉ𝕁ξ^{j−1} − p, and one step with the leading term
/// (1 + ĉ)𝕁_ω of R' gives
/// <pre>
///   ω₀ = ω^{j−1} − ((1 + ĉ)𝕁_ω)⁻¹ r⁻_ω,                                                     (2.9)
/// </pre>
/// kept when its residual is below that of ξ^{j−1} (else Newton starts from
/// ω^{j−1}, as TinySolver does). Its error is O(Δt|ξ|) times that of ξ^{j−1},
/// so one Newton step usually reaches round-off. The exp node iterates with
/// the Cayley form (2.7) of R' at the same ω, m_v and q, under a third of the
/// cost of (2.8): both maps have dτ⁻¹_x = I − ½ad_x + O(|x|²), so the two differ by
/// O(|x|²) relative and each such step contracts the residual by that factor
/// (tests/exp_jacobian_test.cpp measures the order). From the first iteration
/// that gains less than 100× in the residual on, it uses (2.8); the equations
/// and the stopping test are the same either way. The step's F(ξ), its pose
/// τ(x) and the coefficients of x_ω are computed once and kept for the commit. A pinned node is the same solve with p_v = 0 (then
/// m_v = 0, v = 0: its three rotational rows); a driven pin runs Newton with
/// the 3×3 chained Jacobian of DrivenPinFunction and the same direct solve.
///
/// Boundary nodes: pinned keeps the three rotational rows of (2.2) with v = 0;
/// clamped has ξ = 0 (unless driven, below).
///
/// Momentum map (exactly conserved without loads):
/// <pre>  J^{j+1} = Σ_a Ad*_{(g_a^{j+1})⁻¹} m_a dτ⁻¹_{−Δt ξ_a^j}ᵀ 𝕁 ξ_a^j </pre>
/// Energy diagnostic (bounded, O(Δt²), no drift), reported after step j+1,
/// every term centred at t_j + Δt/2:
/// <pre>  E = Σ_a m_a K(ξ_a^j) + ½ [V(g^j) + V(g^{j+1})] + D − ½ [W^j + W^{j+1}] − W_drv </pre>
/// (D and W_drv, the dissipation and a driven end's work, below).
/// External work: W^{j+1} = W^j + ½(F^j + F^{j+1})·(r^{j+1} − r^j)
///                                + ½(M^j + M^{j+1})·R^j θ,  θ = log(R^{jᵀ}R^{j+1}),
/// exact for dead forces (their potential −F·r).
///
/// Damping (Damping in beam_model.hpp) enters by the discrete Lagrange–d'Alembert
/// principle as forcing terms of (2.1), keeping every node's solve local:
/// <pre>
///   Kelvin–Voigt   λ_e^j ← λ_e^j + λ_v,e^j,   λ_v,e^j = diag(τ) ℂ (η_e^j − η_e^{j−1})/Δt     (2.3)
///   mass-prop.     f_a^j ← f_a^j − m_a c 𝕁 ξ̄_a^j,   ξ̄_a^j = ½(ξ_a^{j−1} + ξ_a^j)           (2.4)
/// </pre>
/// (2.3) is a backward difference of the known strains: explicit, first order
/// in the viscous term (it is the rate at t_j − Δt/2; the lag acts as a
/// stiffness change of relative size τω²Δt/2, a frequency shift, while the
/// decay rate keeps its leading order), and it tightens the stable step to
/// Δt ≤ √(τ² + 4/ω²) − τ per branch (stable_time_step()). (2.4) uses
/// the unknown ξ_a^j, so node a solves dτ⁻¹_{Δtξ}ᵀ𝕁ξ + (cΔt/2)𝕁ξ = p_a − (cΔt/2)𝕁ξ^{j−1}:
/// still local, second order and unconditionally stable. At j = 0,
/// ξ^{−1} = ξ(0) and η^{−1} is the strain of g^0 τ(−Δt ξ(0)).
/// Dissipated energy, each increment the work of the viscous forces over
/// [t_j − Δt/2, t_j + Δt/2] like the centred energy (exact telescoping for a
/// linear chain):
/// <pre>
///   D += Σ_e ℓ_e λ_v,e^j·½(η_e^{j+1} − η_e^{j−1}) + Σ_a Δt m_a c ξ̄_aᵀ𝕁ξ̄_a
/// </pre>
/// The mass-proportional part is ≥ 0 every step; the Kelvin–Voigt part is ≥ 0
/// unless the strain increments alternate in sign from step to step (motion at
/// the step frequency, which the scheme does not resolve anyway).
///
/// Prescribed motion (EndMotion): a driven clamp takes g^{j+1} = g(t_{j+1})
/// (ξ^j = τ⁻¹(g^{j⁻¹}g^{j+1})/Δt); a driven pin has its translation prescribed,
/// ξ^j = (ω, v(ω)) with v(ω) the linear part of τ⁻¹(τ(Δtω, 0)_R, R^{jᵀ}(r^{j+1} − r^j))/Δt,
/// and ω solves the three rotational rows of (2.2). The driver's reaction
/// wrench R_a = (m_a/Δt)(dτ⁻¹_{Δtξ}ᵀ𝕁ξ − p_a) + m_a c𝕁ξ̄ (the residual of the
/// constrained rows) does the work W_drv += Δt R_a·ξ̄_a, added to external_work.
/// A driven node starts at g(0) with ξ(0) = τ⁻¹(g(0)⁻¹g(Δt))/Δt (its linear
/// part only for a pin), so a driver moving at t = 0 gives E(0) its kinetic energy.
/// @note The start π⁻ = 𝕁ξ(0) is first order: a state with a steady
/// acceleration at t = 0 (a spinning, stretched bar, say) starts an O(Δt)
/// oscillation about it. Tests that need the exact relative equilibrium give
/// ξ(0) = 𝕁⁻¹dτ⁻¹_{−Δtξ}ᵀ𝕁ξ instead.

#include <vector>

#include "liebeam/integrator.hpp"

namespace liebeam {

/// The residual (2.1) of node a, divided by m_a, as a function of the
/// unknown ξ = ξ_a^j, with its Jacobian ∂r/∂ξ when `jacobian` is non-null:
/// <pre>  r(ξ) = π_a^− − dτ⁻¹_{Δtξ}ᵀ 𝕁 ξ + (Δt/m_a)[ stress terms + f_a ]   </pre>
/// `g_prev`, `g` are the poses at steps j−1 and j. Exposed so that tests can
/// compare it with the generic discrete-Lagrangian path (discrete_lagrangian.hpp).
/// Free nodes only (all six rows), no damping.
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
/// The native solver's reduced node equation (2.5)–(2.8): R(ω) = F_ω(ω, v(ω)) − p_ω
/// with v(ω) from (2.5) (returned in *v), if `jacobian` is non-null R'(ω), and
/// if `approximate` is non-null the matrix the Newton iteration starts with
/// (exp: (2.7) at this ω; Cayley: R' itself). `damping` is ½cΔt. Exposed for
/// tests/exp_jacobian_test.cpp, which checks R' against the Schur complement
/// of the ceres::Jet Jacobian of (2.2), and the approximation's order.
template <typename Map>
Vector3 reduced_node_residual(const Vector3& w, const Vector6& p, const Vector6& inertia, double dt,
                              double damping, Vector3* v, Matrix3* jacobian,
                              Matrix3* approximate = nullptr);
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
  /// h is always options().dt (no subdivision: the scheme is CFL-bounded).
  StepStatus do_step(double h) override;
  void refresh_loads() override;
  void write_state(detail::ByteWriter& out) const override;
  void read_state(detail::ByteReader& in) override;
  /// What a node solve hands to the commit: f = dτ⁻¹_{Δtξ}ᵀ𝕁ξ at the solution
  /// (without the damping term) and the step τ(Δtξ).
  struct NodeStep {
    Vector6 momentum;
    Se3 step;
  };
  /// Solves (2.2) at node a for ξ (in: initial guess, out: solution) with the
  /// solver of options().solver; p is the right-hand side with the
  /// mass-proportional term of ξ^{j−1} moved to it.
  bool solve_node(int a, const Vector6& p, Vector6* xi, NodeStep* out, int* iterations,
                  double* residual) const;
  /// A driven end node: ξ from the target pose g(t_{j+1}) (clamp) or its
  /// position with the three rotational rows solved (pin).
  bool solve_driven(int a, const Vector6& p, const Se3& target, Vector6* xi, NodeStep* out,
                    int* iterations, double* residual) const;
  /// Strains of g (the poses of the next step) → stress_left_, stress_right_
  /// (elastic + Kelvin–Voigt), the stored energy and the Kelvin–Voigt
  /// dissipation of the step just taken; shifts the strain history.
  void update_stress(const std::vector<Se3>& g, double* potential, double* dissipated);

  std::vector<Se3> g_, g_next_;
  std::vector<Vector6> xi_, xi_next_;
  /// π_a^−: the left discrete momentum of each node (body frame), and the
  /// next step's while it is being solved.
  std::vector<Vector6> pi_minus_, pi_next_;
  /// f = dτ⁻¹_{Δtξ}ᵀ𝕁ξ at each node's last twist (the predictor (2.9)), and the next.
  std::vector<Vector6> momentum_, momentum_next_;
  /// Per-element stress pushed to its two nodes: dτ⁻¹_{ℓη}ᵀλ and dτ⁻¹_{−ℓη}ᵀλ.
  std::vector<Vector6> stress_left_, stress_right_;
  /// Spatial load (moment, force) of each node at time().
  std::vector<Vector6> load_;
  std::vector<Vector6> load_next_;  ///< scratch: the loads at t + Δt
  /// 𝕁^{−½} and 𝕁⁻¹ (the scaling of the node residuals), Δt/m_a, 1/ℓ_e.
  Vector6 inv_sqrt_inertia_ = Vector6::Ones(), inv_inertia_ = Vector6::Ones();
  std::vector<double> dt_over_m_, inv_length_;
  double potential_prev_ = 0, potential_ = 0;
  double work_ = 0, work_prev_ = 0;
  /// Damping: diag(τ)ℂ/Δt of (2.3), ½cΔt of (2.4), and whether each is on.
  Vector6 viscous_ = Vector6::Zero();
  double half_c_dt_ = 0;
  double inv_alpha_ = 1;  ///< 1/(1 + ½cΔt)
  bool kelvin_voigt_ = false;
  /// Strains η^{j−1}, η^j and viscous stress λ_v^j of every element (Kelvin–Voigt only).
  std::vector<Vector6> eta_prev_, eta_, lambda_v_;
  /// Prescribed motion of nodes 0 and N (null when not driven) and their g(0).
  const EndMotion* motion_[2] = {nullptr, nullptr};
  Se3 motion_origin_[2];
  /// Centred accumulators (already at t − Δt/2): dissipation and driver work.
  double dissipated_ = 0, driver_work_ = 0;
};

}  // namespace liebeam
