#pragma once
/// @file statics.hpp
/// Static equilibrium of the discrete beam [docs/design.md §2, the DEP with the
/// inertial terms removed]. Twists and wrenches are ordered (angular, linear).
/// At every node a the body-frame balance
/// <pre>
///   R_a(g) = dτ⁻¹_{ℓη_a}ᵀ λ_a − dτ⁻¹_{−ℓη_{a−1}}ᵀ λ_{a−1} + f_a(g_a) = 0      (1)
/// </pre>
/// holds (terms with a−1 < 0 or a ≥ N absent; f_a = Discretisation::body_load,
/// the dead spatial loads seen in the node's frame; λ_e = ℂ(η_e − η0_e)). It is
/// the stationarity condition of the discrete potential Σ_e ℓ_e Φ(η_e) − work
/// of the dead forces (dead moments are not conservative in 3-D; the
/// equations are solved all the same).
///
/// Formulation: the unknowns are the element strains η_e themselves, the
/// poses follow by g_{e+1} = g_e τ(ℓ_e η_e) from a root node (the start, or
/// the end when only the end is supported), and (1) is summed from the far
/// end. With S_e = Ad*_{g_e⁻¹} dτ⁻¹_{ℓη_e}ᵀ λ_e the spatial wrench carried by
/// element e and W_b = (M_b + r_b × F_b, F_b) the spatial load at node b
/// (about the origin), (1) reads S_{a−1} = S_a + W_a, so
/// <pre>
///   E_e(η) = dτ⁻¹_{ℓη_e}ᵀ ℂ(η_e − η0_e) − Ad_{g_e}ᵀ Σ_{b>e} W_b = 0            (2)
/// </pre>
/// (6 rows per element). A pinned root adds its rotation (3 unknowns) and the
/// rows "moment of all loads about the pin = 0", Rᵀ Σ_b (M_b + (r_b − r_0) ×
/// F_b). A supported far end adds its reaction Λ as an unknown load at node N
/// (6 clamped, 3 pinned) and its constraint rows (r_N = r̄ / L; clamped also
/// log(R̄ᵀR_N) / N). A beam without supports is held by a pin at its start as
/// a gauge (its net force is zero, checked first); a singular Newton matrix
/// (rotations that keep the net moment zero) gets the minimum-norm step.
/// (2) is a row transformation of (1); its Jacobian is ℂ plus the geometric
/// stiffness of the loads, far better conditioned for a slender beam
/// (EA L²/EI ≫ 1) than node increments, whose residual floor ε EA drowns the
/// bending response of a stiff beam under small loads. Residual rows are
/// scaled to strain errors:
/// <pre>
///   ρ = max_{e,i} |D ℂ⁻¹ E_e|_i / max(1, max_e |D η_e|),  D = diag(ℓ̄ I, I)
/// </pre>
/// (ℓ̄ the mean element length: curvature → rotation per element; the pin
/// and constraint rows alike). The tolerance is thus a strain: responses
/// whose strains are below it are not resolved. The Jacobian is dense
/// (every strain moves all outboard nodes) and computed by automatic
/// differentiation: O(N²) per Newton iteration plus an O(N³) LU.
///
/// Load stepping: the loads, each taken at its FINAL value (time profile at
/// t = +∞: 1 for constant and ramp, the last table value), are applied in
/// load_steps equal increments. Each increment is a Newton solve (Jacobians
/// by automatic differentiation, ceres::Jet) to ρ ≤ tolerance. An increment
/// that fails (no convergence in max_iterations, a non-finite residual, or a
/// line search that cannot decrease the residual) is retried from the last
/// converged state with half the increment, down to 1/(load_steps ·
/// 2^max_bisections); after a success the increment doubles back towards the
/// nominal one. The load factors actually used are reported.
///
/// Supports: a clamped node keeps its initial pose; a pinned node keeps its
/// initial position, its rotation is free.
///
/// Stability: Newton finds stationary points, stable or not (a pinned rod
/// started above the horizontal converges to the inverted equilibrium). For
/// conservative loads (dead forces, gravity) the result says which, from the
/// signs of the eigenvalues of the tangent stiffness −∂R/∂ζ at the solution
/// (the Hessian of the potential there); dead moments are not conservative
/// in 3-D and are not checked.

#include <limits>
#include <string>
#include <vector>

#include "liebeam/beam_model.hpp"
#include "liebeam/retraction.hpp"
#include "liebeam/se3.hpp"

namespace liebeam {

struct StaticOptions {
  /// Retraction of the discrete strain. exp makes piecewise-constant strains
  /// exact (the roll-up is exact for any mesh); Cayley is second order in ℓ.
  RetractionKind map = RetractionKind::kExp;
  int load_steps = 10;       ///< nominal number of equal load increments, ≥ 1
  double tolerance = 1e-12;  ///< relative residual ρ (file comment), in (0, 1)
  int max_iterations = 50;   ///< Newton iterations per increment, ≥ 1
  /// A failing increment is halved down to 1/(load_steps · 2^max_bisections)
  /// before giving up; 0..30 (0: no halving).
  int max_bisections = 10;

  /// Throws std::invalid_argument "field = value violates constraint".
  void validate() const;
};

struct StaticResult {
  bool converged = false;
  /// Node poses: the equilibrium when converged; otherwise the last converged
  /// load step's (or the initial poses), never a partially solved step.
  std::vector<Se3> poses;
  /// One entry per converged increment: its load factor (the last is 1 when
  /// converged), its Newton iterations and its final relative residual ρ.
  std::vector<double> load_factors;
  std::vector<int> iterations_per_step;
  std::vector<double> residual_per_step;
  /// Increments that failed and were halved.
  int rejected_steps = 0;
  /// Largest ρ over the converged increments.
  double max_residual = 0;
  /// When not converged because an increment failed: its target load factor,
  /// its iterations and its last ρ (also in `message`).
  double failed_load_factor = 0;
  int failed_iterations = 0;
  double failed_residual = 0;
  /// Stress λ_e = ℂ(η_e − η0_e) of every element at `poses`, body frame,
  /// (moment, force): λ_e[3] is the tension.
  std::vector<Vector6> stresses;
  /// Wrench applied by the support at the start / end node, spatial frame,
  /// (moment about the node's centre, force); zero at a free end. Computed
  /// from the balance (1) at the node with the full loads.
  Vector6 reaction_start = Vector6::Zero();
  Vector6 reaction_end = Vector6::Zero();
  /// Stability of the equilibrium found (Newton finds stationary points, an
  /// inverted pendulum as readily as a hanging one): "stable" | "unstable"
  /// from the signs of the tangent stiffness eigenvalues at `poses` (node
  /// increments; zero modes, e.g. rigid motions of a free beam, count as
  /// stable), or "not checked: <why>" (dead moments, which are not
  /// conservative; more than 201 nodes; not converged).
  std::string stability = "not checked: not converged";
  /// Smallest / largest |eigenvalue| of the symmetrised, row-scaled tangent
  /// stiffness (NaN when not checked); "unstable" when < −1e3 ε.
  double stiffness_ratio = std::numeric_limits<double>::quiet_NaN();
  std::string message;
};

/// The most elements of the dense solvers: solve_static's Jacobian and the
/// modes' matrices (linearise) are dense, 6(N+1) × 6(N+1) doubles (289 MB
/// each at 1000 elements, 7.2 GB at 5000), factorised in O(N³).
inline constexpr int kDenseMaxElements = 1000;

/// Throws std::invalid_argument "N = 5000 elements exceed the 1000 of <what>
/// (…)" above kDenseMaxElements: refused before any memory is taken.
void check_dense_size(int elements, const char* what);

/// Static equilibrium of `model` under its loads (see the file comment).
/// `initial`: starting poses (empty: the reference shape); supported nodes are
/// held at their initial poses. Throws std::invalid_argument for an invalid
/// model, options or initial poses, or a model with a prescribed end motion
/// (not a static notion; damping is ignored: it vanishes at rest). An equilibrium that cannot exist (no supports and a
/// non-zero net force, or a net moment of pure moments) or an increment that
/// does not converge returns converged = false with the reason in `message`.
StaticResult solve_static(const BeamModel& model, const StaticOptions& options,
                          std::vector<Se3> initial = {});

/// The balance (1) at every node of poses g (body frame, moment rows first),
/// with the loads scaled by `load_factor`, for a library user or a test to
/// check an equilibrium. Supported nodes included (their residual is the
/// negated support reaction).
std::vector<Vector6> static_residuals(const BeamModel& model, RetractionKind map,
                                      const std::vector<Se3>& g, double load_factor = 1);

}  // namespace liebeam
