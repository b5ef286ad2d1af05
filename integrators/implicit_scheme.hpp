#pragma once
/// @file implicit_scheme.hpp
/// Implicit (average-strain) Lie-group variational integrator [docs/design.md §3;
/// Marsden & West, Acta Numerica 10 (2001), §2.3 (symmetric L_d); Demoures
/// et al., Numer. Math. 130 (2015) for the space discretisation].
///
/// Discrete Lagrangian (symmetric, hence second order), with m_a = ½(ℓ_{a−1} + ℓ_a):
/// <pre>
///   L_d(g^j, g^{j+1}) = Δt Σ_a m_a K(ξ_a^j) − Δt Σ_e ℓ_e Φ(η̄_e^{j+½}),   η̄_e^{j+½} = ½(η_e^j + η_e^{j+1})   (3.1)
/// </pre>
/// ξ_a^j = τ⁻¹((g_a^j)⁻¹ g_a^{j+1})/Δt, η_e^j = τ⁻¹((g_e^j)⁻¹ g_{e+1}^j)/ℓ_e.
/// Why this L_d: swapping its arguments and Δt → −Δt leaves it unchanged
/// (τ(−x) = τ(x)⁻¹ for both maps), so the scheme is self-adjoint and second
/// order; the potential on the step couples all nodes' ξ^j through η^{j+1};
/// its DEP stress, ½(λ̄^{j−½} + λ̄^{j+½}) = ℂ((η^{j−1} + 2η^j + η^{j+1})/4 − η0),
/// is exactly docs/design.md §3's prototype (a Newmark β = ¼ average for a linear
/// system, where the energy (3.5) is exactly conserved).
///
/// Variations δg = g ζ (A_e = dτ⁻¹_{ℓη_e^j}ᵀ, B_e = dτ⁻¹_{−ℓη_e^j}ᵀ = Ad_{h_e}ᵀ A_e
/// by identity (1) of retraction.hpp, h_e = (g_e^j)⁻¹ g_{e+1}^j) give at node a, step j,
/// the discrete Euler–Poincaré equation (DEP)
/// <pre>
///   R_a(ξ^j) = p_a^j − m_a dτ⁻¹_{Δt ξ_a^j}ᵀ 𝕁 ξ_a^j
///              + (Δt/2) [ A_a λ̄_a^{j+½} − B_{a−1} λ̄_{a−1}^{j+½} ] + Δt f_a^j = 0                     (3.2)
///   p_a^j    = m_a dτ⁻¹_{−Δt ξ_a^{j−1}}ᵀ 𝕁 ξ_a^{j−1} + (Δt/2) [ A_a λ̄_a^{j−½} − B_{a−1} λ̄_{a−1}^{j−½} ]  (3.3)
/// </pre>
/// λ̄_e^{j±½} = ℂ(η̄_e^{j±½} − η0_e), terms with a−1 < 0 or a ≥ N absent, f_a^j the
/// body-frame load at (g_a^j, t_j) (dead loads, left rectangle as in the explicit
/// scheme). p^j = D2 L_d(g^{j−1}, g^j) is the discrete Legendre transform F⁺L_d
/// (the body momentum at g^j); at j = 0, p_a^0 = m_a 𝕁 ξ_a(0), which is the
/// Newmark velocity's momentum (for linear systems p^j = M v^j exactly).
///
/// Unknowns ξ^j: six per free node, (ω, 0) at a pinned node (its three
/// rotational rows of (3.2)), none at a clamped one; g^{j+1} = g^j τ(Δt ξ^j).
/// η^{j+1} enters (3.2) through the relative pose, computed without the poses
/// (so the solve has no ε‖r‖/Δt floor):
/// <pre>
///   ℓ_e η_e^{j+1} = τ⁻¹(H_e),  H_e = τ(−Δt ξ_e) h_e τ(Δt ξ_{e+1})
///   ∂(ℓ_e η_e^{j+1})/∂ξ_e     = −Δt dτ⁻¹_{ℓη_e^{j+1}} dτ_{−Δt ξ_e}
///   ∂(ℓ_e η_e^{j+1})/∂ξ_{e+1} =  Δt dτ⁻¹_{−ℓη_e^{j+1}} dτ_{−Δt ξ_{e+1}}                              (3.4)
/// </pre>
/// (from δH H⁻¹ and dτ⁻¹_x Ad_{τ(x)} = dτ⁻¹_{−x}). The Jacobian of (3.2) is
/// block-tridiagonal; all nodes are solved together by the shared coupled
/// solver (coupled_newton.hpp: native block-tridiagonal Newton, or the Ceres
/// reference), with analytic Jacobians. It stops when, at every node,
/// <pre>  ‖𝕁^{−½} R_a‖ ≤ tolerance · Σ_terms ‖𝕁^{−½} |M| |v|‖                        </pre>
/// over the terms M v that add up to R_a in (3.2)–(3.3) (|·| elementwise; the
/// stress terms can be far larger than their sum, and a product of large
/// factors can be small, e.g. ℓη × λ for a tensioned string; docs/design.md §3,
/// "Solver tolerance"), |λ| taken as ℂ(|η̄| + |η0|), and Newton has stalled
/// or is 100× below that. If Newton stalls above it, the step still converges
/// when every residual is within the change one ulp of the unknowns makes
/// (within_noise()); otherwise it fails.
///
/// Momentum map (Noether; exactly conserved without loads and supports):
/// <pre>  J^j = Σ_a Ad*_{(g_a^j)⁻¹} p_a^j </pre>
/// (the stress parts of p cancel element by element: Ad*_{g_e⁻¹}A_eλ = Ad*_{g_{e+1}⁻¹}B_eλ).
///
/// Energy diagnostic, reported after step j+1, every term centred at t_j + Δt/2:
/// <pre>  E = Σ_a m_a K(ξ_a^j) + Σ_e ℓ_e Φ(η̄_e^{j+½}) − ½ [W^j + W^{j+1}]                           (3.5) </pre>
/// exactly conserved for a linear system (multiply the linearised (3.2) by
/// ½(ξ^j + ξ^{j−1})), bounded with O(Δt²) amplitude otherwise. Before any step:
/// K(ξ(0)) + V(g^0). External work W trapezoidal along the discrete path, as in
/// the explicit scheme (exact for dead forces).
///
/// Stability: unconditionally stable for a linear system, not for the
/// geometrically exact one. A_e, B_e (the dτ⁻¹ᵀ factor of the stress) are taken
/// at step j, so the torque that a tension T exerts on a rotating section is
/// explicit. Measured on a prestressed steel wire (tests/implicit_scheme_test.cpp,
/// ImplicitStability), for any mesh:
/// <pre>  Δt ≤ 2 √(ρJ₂/T)  (Cayley),   Δt ≤ 2 √(3 ρJ₂/T)  (exp),   T = EAα              </pre>
/// to 0.2 % (0.5 mm wire, α = 4e-3: 1.56 µs and 2.71 µs); above it, exponential
/// growth within ~50 steps.
///
/// Damping (BeamModel::damping) by the discrete Lagrange–d'Alembert principle,
/// each dissipative force averaged over the two steps around t_j like the
/// elastic stress (so the scheme stays symmetric and second order):
/// <pre>
///   Kelvin–Voigt:  λ̄_e^{j+½} → σ_e^{j+½} = λ̄_e^{j+½} + diag(τ)ℂ η̇_e^{j+½},  η̇_e^{j+½} = (η_e^{j+1} − η_e^j)/Δt
///   mass-prop.:    m_a dτ⁻¹_{Δtξ^j}ᵀ𝕁ξ^j → (1 + cΔt/2)(…),   kinetic part of p^{j+1} × (1 − cΔt/2)   (3.6)
/// </pre>
/// (the second is −(Δt/2) c [𝕁-momenta of the steps j−1 and j]: f_v = −c𝕁ξ).
/// Kelvin–Voigt depends on relative poses only and keeps the momentum map.
/// Dissipated energy (Diagnostics::dissipated), centred like (3.5); exact for
/// a linear system:
/// <pre>
///   ΔD^j = Δt Σ_e ℓ_e ¼ (η̇^{j−½} + η̇^{j+½})ᵀ diag(τ)ℂ (η̇^{j−½} + η̇^{j+½})
///        + Δt c Σ_a m_a ¼ (ξ^{j−1} + ξ^j)ᵀ 𝕁 (ξ^{j−1} + ξ^j)                                      (3.7)
/// </pre>
/// (first step: ½Δt Σ ℓ η̇ᵀdiag(τ)ℂη̇ + ½Δt c Σ m ξᵀ𝕁ξ), so K + V + D − W is bounded.
///
/// Prescribed end motion (BeamModel::start_motion/end_motion, g(t) =
/// EndMotion::pose(g(0), t)): a driven clamp has the known unknown
/// ξ = τ⁻¹((g^j)⁻¹ g(t_{j+1}))/Δt; a driven pin keeps ω unknown and
/// v(ω) such that g^j τ(Δtξ) lands on the prescribed position (its
/// unknown is ω alone, v(ω) and its derivative from driven_pin.hpp). The supports' work, Σ_j (support wrench)·½(ξ^{j−1} + ξ^j)Δt
/// with the wrench from the dropped rows of (3.2), is included in
/// Diagnostics::external_work, so that K + V + D − W stays bounded.
///
/// Cost: bench/coupled_step_bench (docs/benchmarks.md). A step allocates
/// nothing with the native solver; the Ceres solver allocates its workspace
/// in every Solve (the CLI sets glibc's mmap and trim thresholds for it).

#include <array>
#include <memory>
#include <span>
#include <vector>

#include "integrators/coupled_newton.hpp"
#include "liebeam/integrator.hpp"

namespace liebeam {

/// The discrete Lagrangian (3.1) in the local (chain) form of
/// discrete_lagrangian.hpp: the reference the hand-derived residual (3.2) and
/// Jacobian are tested against (and a starting point for variants).
template <typename Map>
class ImplicitBeamLagrangian {
 public:
  ImplicitBeamLagrangian(const Discretisation& disc, double dt) : dt_(dt), disc_(disc) {}
  int nodes() const { return disc_.nodes(); }
  double dt() const { return dt_; }

  /// Δt m_a ½ ξ_aᵀ 𝕁 ξ_a.
  template <typename T>
  T node_term(int a, const Se3T<T>& g0, const Se3T<T>& g1) const {
    return T(dt_) * disc_.node_kinetic_energy<T>(a, discrete_velocity<Map, T>(g0, g1, dt_));
  }
  /// −Δt ℓ_e Φ(½(η_e(g0) + η_e(g1))).
  template <typename T>
  T element_term(int e, const Se3T<T>& g0a, const Se3T<T>& g0b, const Se3T<T>& g1a,
                 const Se3T<T>& g1b) const {
    const Vector6T<T> eta = T(0.5) * (disc_.element_strain<Map, T>(e, g0a, g0b) +
                                      disc_.element_strain<Map, T>(e, g1a, g1b));
    return T(-dt_) * disc_.element_energy<T>(e, eta);
  }

 private:
  double dt_;
  Discretisation disc_;  // the one definition of strains and energies
};

/// The implicit scheme for retraction Map.
template <typename Map>
class ImplicitScheme final : public Integrator, private detail::CoupledSystem {
 public:
  ImplicitScheme(Discretisation disc, const InitialConditions& initial, IntegratorOptions options);
  ~ImplicitScheme() override;

  const std::vector<Se3>& poses() const override { return g_; }
  const std::vector<Vector6>& twists() const override { return xi_; }
  Diagnostics diagnostics() const override;
  /// p^j of (3.3): body momenta at poses() (F⁺L_d).
  const std::vector<Vector6>& momenta() const { return p_; }

  /// The residuals (3.2) of every node at unknowns ξ (6 rows per node, rows of
  /// constrained components zero), un-normalised (momentum units), and, if
  /// `jacobian` is non-null, the dense ∂R/∂ξ (columns of constrained
  /// components zero). For tests against the generic path; allocates.
  Eigen::VectorXd residual_and_jacobian(std::span<const Vector6> xi,
                                        Eigen::MatrixXd* jacobian = nullptr) const;


 private:
  /// Node a's residual (3.2) with known part p_a + Δt f_a (`known`, its terms'
  /// 𝕁^{−½}-norm sum `known_scale`), the sum of all its terms' 𝕁^{−½}-norms
  /// (its round-off scale) and, if `jac` is non-null, ∂R_a/∂ξ_{a−1}, ∂R_a/∂ξ_a,
  /// ∂R_a/∂ξ_{a+1} (missing neighbours: zero). Constrained rows and columns
  /// are zeroed. With `left`/`right` (element a−1 / a at these ξ), their terms are reused.
  struct ElementTerms;
  Vector6 node_residual(int a, const Vector6& known, double known_scale, const Vector6& xi_left,
                        const Vector6& xi, const Vector6& xi_right, double* scale,
                        std::array<Matrix6, 3>* jac, Vector6* reaction = nullptr,
                        const ElementTerms* left = nullptr, const ElementTerms* right = nullptr) const;
  /// Element e's stress σ_e^{j+½} (3.6), its round-off scale and, with `jac`,
  /// ∂(ℓη^{j+1})/∂ξ_e, ∂/∂ξ_{e+1} (3.4), for ξ_e = xa, ξ_{e+1} = xb.
  void element_terms(int e, const Vector6& xa, const Vector6& xb, bool jac, ElementTerms* out) const;
  /// (ω, v(ω)) of a pinned node with prescribed position (driven_pin.hpp).
  Vector6 driven_twist(int a, const Vector3& w) const;
  /// Which components of node b's ξ the Jacobian blocks keep: the support
  /// mask, except that a driven pin's v follows its ω (all six, before the
  /// chain to its tangent coordinate ω).
  Vector6 column_mask(int b) const;

  // Integrator.
  StepStatus do_step(double h) override;
  void refresh_loads() override;
  bool supports_subdivision() const override { return true; }
  void save_state() override;
  void restore_state() override;
  /// The Snapshot of save_state (restore_state also recomputes the strains
  /// and drops the kept Jacobian).
  void write_state(detail::ByteWriter& out) const override;
  void read_state(detail::ByteReader& in) override;
  void forget_solver_state() override;

  // detail::CoupledSystem: the rows (3.2) in the tangent coordinates u_a of
  // ξ_a = ξ⁰_a + u_a (free), (ω⁰ + u_ω, 0) (pinned), (ω⁰ + u_ω, v(ω⁰ + u_ω))
  // (driven pin), none (clamped).
  int nodes() const override { return discretisation().nodes(); }
  const Vector6& free_components(int a) const override { return free_[a]; }
  void set_point(std::span<const Vector6> u) override;
  bool evaluate(std::span<Vector6> r, detail::BlockTridiagonal* J) override;
  const Vector6& row_weight(int a) const override { return weight_[a]; }
  double residual_scale() const override { return max_known_scale_; }
  std::pair<double, int> relative_residual() const override;
  bool within_noise() override { return noise_test(); }

  /// ‖𝕁^{−½}R_a‖ / max(scale_a, 1e-10 max_known_scale_) (∞ for 0/0 ≠ 0 and NaN).
  double node_relative(const Vector6& r, double scale) const;
  /// σ_e^{j+½} of (3.6) (λ̄ + Kelvin–Voigt) for ℓ_e η_e^{j+1} = ell_eta_next;
  /// its round-off scale in *magnitude if non-null.
  Vector6 element_stress(int e, const Vector6& ell_eta_next, Vector6* magnitude) const;
  /// ℂ(|η| + |η0_e|): the round-off scale of λ = ℂ(η − η0_e).
  Vector6 stress_magnitude(int e, const Vector6& eta) const;
  /// The round-off test once Newton has stalled above tolerance: at every node
  /// ‖𝕁^{−½}R_a‖ ≤ tolerance · scale_a + 4 ν_a, ν_a = ‖𝕁^{−½} Σ_b |∂R_a/∂ξ_b| δξ_b‖,
  /// δξ_b = ε(|ξ_b| + ‖ξ_b‖): what one ulp of the unknowns changes (on a stiff
  /// wire at large Δt the coupling Δt²ℂ/ℓ² makes it the floor).
  bool noise_test() const;
  /// The tangent-coordinate blocks of node a from node_residual's blocks.
  void tangent_blocks(int a, std::array<Matrix6, 3>* jac) const;
  /// From g_: h_e, ℓη_e, A_e, B_e.
  void update_strains();

  std::vector<Se3> g_, g_next_;
  std::vector<Vector6> xi_;
  /// p^j (3.3) and the 𝕁^{−½}-norm sum of its terms.
  std::vector<Vector6> p_;
  std::vector<double> p_scale_;
  /// p^j + Δt f^j and its scale, for the current step.
  std::vector<Vector6> known_;
  std::vector<double> known_scale_;
  /// max_a known_scale_[a] (the floor of the relative residual), this step.
  double max_known_scale_ = 0;
  /// Relative residual of each node at the last evaluate() and its scale.
  std::vector<double> node_rel_;
  /// Every element's terms at the current iterate: each element enters two
  /// nodes' rows, computed once.
  std::vector<ElementTerms> element_terms_;
  /// Row weights 𝕁^{−½}/m_a (the kinetic-energy norm) and tangent components.
  std::vector<Vector6> weight_, free_;
  /// Per element at step j: h_e, ℓ_e η_e^j, A_e, B_e.
  std::vector<Se3> h_;
  std::vector<Vector6> ell_eta_;
  std::vector<Matrix6> A_, B_;
  /// λ̄_e^{j+½} of the last solve (for p^{j+1}).
  std::vector<Vector6> stress_mid_;
  /// Its round-off scale, stress_magnitude(e, η̄^{j+½}).
  std::vector<Vector6> stress_mag_;
  /// Damping: diag(τ)ℂ, whether it is non-zero, c; η̇^{j−½} per element; D.
  Vector6 viscous_ = Vector6::Zero();
  bool damped_ = false;
  double mass_damping_ = 0;
  std::vector<Vector6> strain_rate_;
  double dissipated_ = 0;
  /// Prescribed motion: initial poses g(0), this step's targets g(t_{j+1}),
  /// the body-frame displacement d of driven pins; the supports' work.
  std::vector<Se3> initial_pose_, drive_target_;
  std::vector<Vector3> drive_d_;
  double support_work_ = 0;
  /// Spatial load (moment, force) of each node at time().
  std::vector<Vector6> load_;
  std::vector<Vector6> load_next_;  ///< scratch: the loads at t + Δt
  Vector6 inv_sqrt_inertia_ = Vector6::Ones();
  double potential_ = 0;
  double work_ = 0, work_prev_ = 0;
  /// Size of the step being solved (options().dt, or a part of it).
  double step_ = 0;
  /// No step taken yet (the first step's centred sums take half a step).
  bool first_ = true;

  /// The iterate ξ, its initial guess ξ⁰, and the zero twist standing for an
  /// end node's missing neighbour.
  std::vector<Vector6> unknown_, unknown0_;
  Vector6 zero_ = Vector6::Zero();

  /// What save_state keeps (a subdivided step that fails is rolled back).
  struct Snapshot;
  std::unique_ptr<Snapshot> snapshot_;
  std::unique_ptr<detail::CoupledSolver> solver_;
};

/// Builds the scheme for options.map (called by make_integrator, which has
/// validated the model and the options).
std::unique_ptr<Integrator> make_implicit_scheme(Discretisation disc, const InitialConditions& initial,
                                                 const IntegratorOptions& options);

}  // namespace liebeam
