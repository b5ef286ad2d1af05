#pragma once
/// @file energy_momentum_scheme.hpp
/// Energy–momentum scheme on SE(3) [docs/design.md §3; in the spirit of
/// Simo, Tarnow & Doblaré 1995 and Gonzalez 1996]: the total energy is
/// conserved to solver tolerance and the momentum map to round-off, for any
/// time step. Not symplectic. Twists and wrenches are (angular, linear).
///
/// Unknowns: the increment ζ_a ∈ se(3) of every node; state (g_a^j, μ_a^j)
/// with body momenta μ_a = M_a ξ_a, M_a = m_a 𝕁:
/// <pre>
///   g_a^{j+1} = g_a^j τ(ζ_a)                                                  (3.1)
///   μ_a^{j+1} = Ad_{τ(ζ_a)}ᵀ (μ_a^j − Δt F̄_a + Δt f̄_a)                         (3.2)
///   ζ_a       = (Δt/2) M_a⁻¹ (μ_a^j + μ_a^{j+1})                              (3.3)
/// </pre>
/// Eliminating μ^{j+1}, every node solves (all nodes coupled through F̄,
/// block-tridiagonally)
/// <pre>
///   r_a(ζ) = M_a ζ_a/Δt − ½ μ_a^j − ½ Ad_{τ(ζ_a)}ᵀ (μ_a^j − Δt F̄_a(ζ) + Δt f̄_a(ζ_a)) = 0   (3.4)
/// </pre>
/// Because Ad_{τ(ζ)} ζ = ζ, (3.2)–(3.3) give exactly
/// ΔK = Σ_a (f̄_a − F̄_a)·ζ_a (K = Σ ½ μ·M⁻¹μ).
///
/// Internal forces, element e = (a, b = a+1), h = (g_a^j)⁻¹ g_b^j, z = (ζ_a, ζ_b):
/// <pre>
///   relative increment   ρ(z) = τ⁻¹(h⁻¹ τ(ζ_a)⁻¹ h τ(ζ_b))  (new relative pose h τ(ρ))   (3.5)
///   element energy       Φ_e(ρ) = ℓ Φ(τ⁻¹(h τ(ρ))/ℓ),   ∇Φ_e(ρ) = dτ_ρᵀ Ad_hᵀ dτ⁻¹_{ℓη}ᵀ λ(η)
///   discrete gradient    ∇̄Φ_e = ∇Φ_e(ρ/2) + c Wρ/(ρ·Wρ),   c = Φ_e(ρ) − Φ_e(0) − ∇Φ_e(ρ/2)·ρ   (3.6)
///   midpoint derivative  D̃ = dτ⁻¹_{ρ_m} [−A, A Ad_h],  A = Ad_{h⁻¹τ(ζ_a/2)⁻¹},  ρ_m = ρ(z/2)     (3.7)
///   discrete derivative  B = D̃ + (ρ − D̃z)(WQz)ᵀ/(Qz·WQz)                                    (3.8)
///   F̄_(a,b) += Bᵀ ∇̄Φ_e
/// </pre>
/// Qz = Q(0, d) and D̃z are computed from d = ζ_b − Ad_{h⁻¹}ζ_a, which is
/// exactly zero on S (no cancellation for nearly rigid z). Both maps commute
/// with conjugation, g τ(x) g⁻¹ = τ(Ad_g x), so the relative increments are
/// formed without products by h: τ(ρ) = τ(−ẑ_a) τ(ζ_b) and, in (3.7),
/// Ad_{h⁻¹τ(ζ_a/2)⁻¹h} = Ad_{τ(−ẑ_a/2)}, ẑ_a = Ad_{h⁻¹}ζ_a. ρ and ρ_m then
/// round at ε|ζ|, not at ε(ℓ + |h.r|). With Cayley the poses are not
/// multiplied at all: τ⁻¹ of a product comes from the factors' rotation
/// coordinates by the Rodrigues–Gibbs composition
/// (CayleyMap::tau_inv_of_product, docs/design.md §3).
/// Q is the W-orthogonal projector along S = range [I; Ad_{h⁻¹}] (the rigid
/// increments ζ_a = Ad_{g_a⁻¹}χ, on which ρ ≡ 0), W = diag(ℓ²I₃, I₃) per node
/// (units of length²). Then
///   B z = ρ   and   B S = 0   exactly,   hence   Σ F̄·ζ = Σ_e Φ_e(ρ) − Φ_e(0) = ΔV
/// (energy) and Σ_a Ad*_{g_a⁻¹} F̄_a = 0 (momentum: J changes by Δt Σ Ad*_{g_a⁻¹} f̄_a).
///
/// @note Departure from docs/design.md §3, which takes D = ∂ρ/∂z at z/2 composed
///       with the projector Q. Here D̃ = (∂ρ/∂z)(z/2)·diag(dτ⁻¹_{ζ_a/2},
///       dτ⁻¹_{ζ_b/2}), so that D̃ᵀ∇Φ is the frame-j wrench of the midpoint
///       force, dτ⁻¹_{ζ/2}ᵀ ∂V/∂ζ(ζ/2). It has the closed form (3.7), needs no
///       derivative of ρ, and annihilates S identically (no projector); the
///       rank-one term of (3.8) corrects ρ − D̃z = O(|z|·|Qz|). Both
///       variants measured second order (tests: 2.005 here, 1.96–1.98 for
///       D(z/2)Q on the same run); this one costs a third of the time.
///
/// Removable singularities. ν = ε(ℓ + |h.r| + |ζ_a|_W + |ζ_b|_W) bounds the
/// absolute rounding of the strains' ℓη (pose products round at ε times their
/// translations), ν_d = ε(1 + |h.r|/ℓ)(|ζ_a|_W + |ζ_b|_W) that of ρ and D̃z
/// (formed by conjugation from ζ_b and Ad_{h⁻¹}ζ_a); κ_c = 4, κ = 64; σ(x) = 0
/// below 1, 1 above 2, 3u² − 2u³ (u = x − 1) between:
///   - (3.6): c = O(|ρ|³) is resolved only above c₀ = κ_c(ε(|Φ_e(ρ)| +
///     |Φ_e(0)|) + |∇Φ_e|_{W⁻¹} ν), which on a string is far above c itself.
///     Below, Simpson's rule on dΦ_e(sρ)/ds = ∇Φ_e(sρ)·ρ gives it from
///     gradients, whose rounding is ε|∇Φ||ρ|:
///       c_S = ρ·(∇Φ_e(0) + ∇Φ_e(ρ) − 2∇Φ_e(ρ/2))/6,   c − c_S = O(|ρ|⁵),
///     and (3.6) takes c̄ = σ(|c|/c₀) c + (1 − σ) γ c_S, γ = σ(|ρ|_W/(10⁻⁸ℓ))
///     (below 10⁻⁸ℓ, c_S < 10⁻²⁴ℓ|∇Φ| and only its rounding is left). The
///     energy error left is (1 − σ)(c − γc_S), of fifth order. Dropping the
///     correction below c₀ would leave c itself, of one sign, which adds up
///     over the steps (a lossless struck piano string drifts by −1.3e-10 of
///     K + V per second so; with c_S its error is 1.5e-13 after 1 s).
///   - (3.8): the rank-one term is multiplied by σ(|ρ − D̃z|_W/(κν_d))
///     (this covers |Qz| → 0, since ρ − D̃z vanishes on S; below, B = D̃).
///     The error in Bz = ρ is then at the rounding of ρ. B S = 0 holds for
///     any σ. ν in place of ν_d, 10³ larger on a string, would drop the term
///     where it is resolved (6e-12 of K + V over 1 s of piano-c4).
///   σ is C¹, so the equations stay continuous in ζ: with a hard switch the
///   force jumped by c₀/|ρ|_W where an element's c crossed c₀ during a run,
///   and Newton stalled on the jump (4.6e-12 > tolerance, a beam thrown
///   against a clamp, spaghetti constants, Δt = 1e-3 s).
///
/// Loads (spatial moment M and force F at node a, averaged over the step
/// ½(L(t_j) + L(t_{j+1})); dead loads and gravity are of this kind):
/// <pre>
///   f̄_a = (R_aᵀM + s × R_aᵀF,  R_aᵀF),   ω_ζ × s = t(ζ) − v_ζ                  (3.9)
///   Cayley: s = ½ t(ζ) = ½ (I − ω^/2)⁻¹ v;    exp: s = b(θ) v + c(θ) ω × v
/// </pre>
/// (t(ζ) the translation of τ(ζ); b, c the coefficients of J(ω) = I + bW + cW²).
/// Then f̄_a·ζ_a = F·(r^{j+1} − r^j) + M·R^j ω_ζ exactly: for a constant dead
/// force the work is the drop of its potential −F·r, and K + V − W is
/// conserved to solver tolerance with W^{j+1} = W^j + Σ f̄·ζ. The linear
/// impulse is exactly Δt F, the angular one Δt (r^j + R^j s) × F + Δt M.
///
/// Damping, by the discrete Lagrange–d'Alembert principle with forces whose
/// work over the step is exact and ≥ 0 (Damping in beam_model.hpp):
/// <pre>
///   Kelvin–Voigt   λ̄_v = diag(τ) ℂ ρ/(ℓΔt)   (η̇ ≈ ρ/(ℓΔt) = ξ' + ad_η ξ at O(ℓ)),
///                  F̄_(a,b) += Bᵀ λ̄_v,   ΔD_e = λ̄_v·Bz = λ̄_v·ρ = Δt ℓ η̇ᵀdiag(τ)ℂη̇   (3.11)
///   mass-prop.     the kick of (3.2) gains −Δt c M_a ξ̄_a, ξ̄_a = ζ_a/Δt,
///                  ΔD_a = Δt c ξ̄_aᵀ M_a ξ̄_a                                        (3.12)
/// </pre>
/// so that, by the identity under (3.3), ΔK + ΔV + ΔD = Σ f̄·ζ and K + V + D − W
/// is conserved to solver tolerance (Diagnostics::dissipated = Σ ΔD). λ̄_v is
/// added to ∇̄Φ_e after (3.6) and goes through the same B, so BS = 0 keeps the
/// momentum map exact under Kelvin–Voigt damping; the mass-proportional
/// wrench, a drag against fixed space, changes J (a rigid translation's μ by
/// (1 − cΔt/2)/(1 + cΔt/2) per step). Both are linear in ζ; on a linear chain
/// the scheme is the trapezoidal rule for ü + (c + τω²)u̇ + ω²u = 0. Zero
/// damping adds no operation (the terms are skipped, results are bit-identical).
///
/// Supports: a pinned node keeps ζ_v = 0, μ_v = 0 and only the rotational rows
/// of (3.4); a clamped node has ζ = 0 and no rows.
///
/// Driven ends (EndMotion, g(t) = pose(g₀, t); node a, target g(t_{j+1})):
/// <pre>
///   clamp:  ζ_a = τ⁻¹((g_a^j)⁻¹ g(t_{j+1})) known, no rows
///   pin:    ζ_a = (ω, v(ω)) with t(ζ_a) = d = (R_a^j)ᵀ(r(t_{j+1}) − r_a^j)
///           (Cayley v = (I − ω^/2)d, exp v = J(ω)⁻¹d), reaction a point force
///           f̄_R = (s × F, F) as in (3.9); eliminating F = (2/Δt) R_τ r_v from
///           (3.4) leaves the three rows  r_ω − R_τᵀ((s − t) × R_τ r_v) = 0
///   both:   μ_a^{j+1} = 2 M_a ζ_a/Δt − μ_a^j   (3.3),
///           W_R = ΔK_a + (F̄_a − f̄_a)·ζ_a + ΔD_a   (= f̄_R·ζ_a = F·t for a pin)   (3.13)
/// </pre>
/// W_R is the reaction's work over the step (part of
/// Diagnostics::external_work); with the identity under (3.3) at every other
/// node and Σ F̄·ζ = ΔV, K + V + D − W stays constant to solver tolerance.
/// The node starts at g(0) with the driver's mean velocity over the first
/// step and lands on g(t_{j+1}) exactly (a pin on its position).
///
/// Solver (coupled_newton.hpp, IntegratorOptions::solver): the rows (3.4)
/// and their 6×6 Jacobian blocks, derived by hand (energy_momentum_element.hpp:
/// the discrete gradient, the discrete derivative, the blends, damping,
/// driven ends and loads), go to the shared coupled solver — native Newton
/// on the block-tridiagonal system, or the Ceres reference — with row
/// weights 𝕁^{−½}/m_a^{½} (the kinetic-energy norm; one global scale for the
/// merit: per-node scales let a node with tiny terms veto the steps that
/// fix the others),
/// stopping on the scaled residual
/// <pre>
///   max_a ‖𝕁^{−½} r_a‖ / Σ_terms ‖𝕁^{−½} term‖ ≤ tolerance                     (3.10)
/// </pre>
/// the terms being those of (3.4) that cancel (M ζ/Δt, μ^j, each element's
/// ½Δt F̄ — its rotational rows counted with the r × F products inside them,
/// |r| ~ ℓ + |h.r|, which set their rounding — and ½Δt f̄; a node whose terms
/// are below 1/10 of the largest node's is measured against that tenth).
/// Initial guess: the previous increments extrapolated
/// linearly (ζ^j ≈ 2ζ^{j−1} − ζ^{j−2}), Δt M⁻¹μ at the first step.
///
/// Round-off acceptance. (3.10) does not see the rounding of the stresses:
/// λ = ℂ(η − η⁰) is formed from strains of size |η| that round at ε|η|, so
/// on stiff steps (small strain changes, large ℂΔt) the residual stalls at
/// ~1e-12 of the terms. Once Newton has stalled (an iteration gains less
/// than 10×), and after at least one iteration, a step above the tolerance
/// is accepted only if at every node
/// <pre>
///   ‖𝕁^{−½} r_a‖ ≤ tolerance · s_a + κ_r (‖𝕁^{−½} Σ_b |∂r_a/∂ζ_b| u_b‖ + ‖𝕁^{−½} Σ_e q_e,a‖),   κ_r = 4,
///   u_b = ε(|ζ_b,i| + ‖ζ_b‖) + ε(ℓ + |h.r|)(1/ℓ, 1/ℓ, 1/ℓ, 1, 1, 1)              (3.14)
///   q_e,a = ½Δt σ ν |∇̄Φ_e|_{W⁻¹} |W Qz|_a / (Qz·WQz)   (componentwise, node a's half of Qz)
/// </pre>
/// (s_a the denominator of (3.10), Jacobians evaluated at the point): the
/// residual is within a few times what one rounding of the state (ζ_b, and
/// the relative poses h, whose rounding acts like a perturbation of ζ of size
/// ν, see (3.8)) changes it by — the iterate is exact to a few ulps, and no
/// further iteration can be told from noise. The second term is the rounding
/// the Jacobian cannot see: the rank-one term of (3.8) divides
/// (ρ − D̃z)·∇̄Φ_e by Qz·WQz, and ρ − D̃z = O(|z||Qz|) is the difference of two
/// O(|z|) quantities that each round at ν, so it carries an absolute error ν
/// while ∂(ρ − D̃z)/∂z = O(|z|) is small. Times |∇̄Φ_e| this is a force error
/// ν|∇̄Φ_e|/|Qz|_W, independent of the motion's size when the element is
/// prestressed (|∇̄Φ_e| ≈ T). Since ρ and D̃z are formed by conjugation
/// ((3.5), (3.7)) they round well below ν, and (3.14) is an upper bound: on
/// the piano C4 string (T = 670 N, 25 elements, Δt = 1/44100 s, mm motion)
/// the q term allows 1e-13 … 1e-12 of s_a, and Newton goes on down to about
/// 5e-17 (with products by h, it stalled at 1.3e-13 … 1.6e-13).
/// The C¹ blend weights of (3.6)/(3.8) and their derivatives round too; their
/// contribution (the blend's σ' times the rounding of its argument, times
/// the difference of the two blended forces) is added to q_e,a.
/// A genuinely unconverged step (residual ≫ that floor) still fails. The
/// solver adds an empirical floor test for a fresh Newton step that does not
/// decrease the merit within 1000× the tolerance (coupled_newton.hpp).
///
/// State: rotations R_a and displacements u_a = r_a − r_a(0) (positions
/// r = r(0) + u; h from Δr = Δr(0) + Δu), so that the rounding of the update
/// does not grow with |r|.
///
/// Rotations are re-orthonormalised after every update by one Newton–Schulz
/// step R ← ½R(3I − RᵀR) (clamped nodes excepted: their R never changes).
/// Without it RᵀR − I random-walks (7e-14 after 1e5 steps), Rᵀ is no longer
/// the inverse that the strains, Ad and the momentum map assume, and it was
/// the largest round-off term: the steel wire's energy error was 8× larger
/// (8e-13 of V after 2000 steps, 1e-12 at tolerances 1e-10 … 1e-15 alike) and
/// the free beam's linear momentum drifted 4× more (1e-12 over 1e5 steps).
///
/// Diagnostics after step j+1: K from μ^{j+1}, V(g^{j+1}), W, and
/// J = Σ_a Ad*_{(g_a)⁻¹} μ_a (all at the same time, not staggered).

#include <memory>
#include <vector>

#include "liebeam/integrator.hpp"

namespace liebeam {

/// What one element contributes at increments z = (ζ_a, ζ_b) (exposed for
/// tests of the discrete derivative's identities).
struct EnergyMomentumElement {
  Vector6 force_a = Vector6::Zero(), force_b = Vector6::Zero();  ///< Bᵀ∇̄Φ_e per node
  Vector6 rho = Vector6::Zero();          ///< ρ(z), (3.5)
  Vector6 gradient = Vector6::Zero();     ///< ∇̄Φ_e, (3.6)
  Eigen::Matrix<double, 6, 12> B = Eigen::Matrix<double, 6, 12>::Zero();  ///< (3.8)
  double energy_new = 0, energy_old = 0;  ///< Φ_e(ρ), Φ_e(0)
  /// c = Φ_e(ρ) − Φ_e(0) − ∇Φ_e(ρ/2)·ρ of (3.6) as evaluated, and Simpson's
  /// c_S = ρ·(∇Φ_e(0) + ∇Φ_e(ρ) − 2∇Φ_e(ρ/2))/6 (0 where |ρ|_W is below
  /// 1e-8 ℓ, under its gate).
  double c = 0, c_simpson = 0;
};

/// Evaluates (3.5)–(3.8) for element e of `disc` with h = (g_a^j)⁻¹ g_b^j
/// (elastic part only: no Kelvin–Voigt term (3.11)).
template <typename Map>
EnergyMomentumElement energy_momentum_element(const Discretisation& disc, int e, const Se3& h,
                                              const Vector6& zeta_a, const Vector6& zeta_b);

/// The body wrench f̄ of (3.9) for a spatial load (M, F) at pose g and
/// increment ζ.
template <typename Map>
Vector6 energy_momentum_load(const Se3& g, const Vector6& spatial_load, const Vector6& zeta);

/// Builds the scheme for options.map (called by make_integrator, which has
/// validated the model and the options). Throws std::invalid_argument for
/// bad initial conditions.
std::unique_ptr<Integrator> make_energy_momentum_scheme(Discretisation disc,
                                                        const InitialConditions& initial,
                                                        const IntegratorOptions& options);

/// The stopping tests at given increments (for tests of (3.14)).
struct EnergyMomentumAcceptance {
  double scaled_residual = 0;  ///< (3.10)
  int worst_node = -1;
  bool within_noise = false;   ///< (3.14) holds
};

/// (3.10) and (3.14) at increments ζ (one per node) for the step from the
/// current state of `integrator`, which is left unchanged. Throws
/// std::invalid_argument if it is not an energy–momentum integrator or the
/// count is wrong.
EnergyMomentumAcceptance energy_momentum_acceptance(Integrator& integrator,
                                                    const std::vector<Vector6>& zeta);
/// The increments ζ of the last accepted step (same throws).
std::vector<Vector6> energy_momentum_increments(Integrator& integrator);

}  // namespace liebeam
