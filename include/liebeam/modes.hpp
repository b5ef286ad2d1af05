#pragma once
/// @file modes.hpp
/// Linearised model about a static equilibrium and its modes [paper eq. 21;
/// docs/design.md §4].
///
/// Perturb every node on the right, g_a → g_a τ(ε_a), ε_a = (ω_a, v_a) in
/// the node's body frame (a pinned node keeps ω_a only, a clamped node has
/// no unknown). About an equilibrium g* of the discrete potential
/// V(g) = Σ_e ℓ_e Φ(η_e(g)) (Discretisation::stored_energy) the linear model
/// is
/// <pre>
///   M ε̈ + K ε = 0,   K = ∂²V(g* τ(ε))/∂ε² |_{ε=0},   M = diag(m_a 𝕁)  (lumped)
/// </pre>
/// K is exact to round-off: each element's 12×12 block is the Hessian of
/// ℓ_e Φ(η_e) by nested automatic differentiation (Jet6x6). At an
/// equilibrium K does not depend on the retraction of the perturbation (its
/// second-order term meets a zero gradient; pinned translations are not
/// perturbed), only on the retraction `map` of the discrete strain. For the
/// prestressed string (paper eq. 19) the continuum limit of K is eq. 21, with
/// the couplings ℍ_c = A[(α+1)G − αE] Ê₁ and ℍ_ψ = (α+1) ℍ_c Ê₁.
///
/// Modes: K φ = ω² M φ, solved as the standard symmetric problem
/// M^{-1/2} K M^{-1/2} y = ω² y, split into the connected components of its
/// exact non-zeros (the straight string: four, (ω₁), (v₁), (v₂, ω₃), (v₃, ω₂))
/// and each solved dense (Eigen's SelfAdjointEigenSolver; O(Σ n_c³), n =
/// 6(N+1) − constrained dofs; the string at N = 400, 2400 dofs: 1.7 s, all
/// modes). Eigenvalues below
/// 1e-12 · max eigenvalue in magnitude are rigid motions (for pinned–pinned:
/// the uniform spin about the axis) and are not reported as modes; one
/// below −1e-12 · max marks an unstable equilibrium.
///
/// Kinds, from the share of the mode's kinetic energy φᵀMφ (body frame):
/// torsional (ω₁), axial (v₁), and per plane — "e2": v₂ with ω₃, "e3": v₃
/// with ω₂ — "transverse" when the translation carries at least half of the
/// plane's share, else "shear" (the shear–rotation branch, rotation
/// dominated). A degenerate pair (a round section's two planes) is rotated
/// within its eigenspace so that each mode lies in one plane.

#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "liebeam/beam_model.hpp"
#include "liebeam/retraction.hpp"
#include "liebeam/se3.hpp"

namespace liebeam {

/// The linear model: K and the lumped M on the free dofs.
struct Linearisation {
  Eigen::MatrixXd stiffness;  ///< K (symmetric), n × n
  Eigen::VectorXd mass;       ///< diag M, n
  /// dof i is component dof_component[i] (0..5: ω₁ ω₂ ω₃ v₁ v₂ v₃) of node dof_node[i].
  std::vector<int> dof_node, dof_component;
  int nodes = 0;
};

/// K and M of `model` about poses g (an equilibrium; see the file comment).
/// Throws std::invalid_argument for an invalid model, a pose count that does
/// not match, or a model with loads or a prescribed end motion (not an
/// unloaded equilibrium: the load's own second derivative is not modelled).
Linearisation linearise(const BeamModel& model, RetractionKind map, const std::vector<Se3>& g);

enum class ModeKind { kTransverse, kAxial, kTorsional, kShear };
/// "transverse", "axial", "torsional", "shear".
const char* to_string(ModeKind k);

struct Mode {
  double omega = 0;         ///< ω [rad/s]
  double frequency_hz = 0;  ///< ω / 2π
  ModeKind kind = ModeKind::kTransverse;
  /// Transverse and shear: 2 (displacement along E₂, rotation about E₃) or
  /// 3 (along E₃, about E₂); 0 otherwise.
  int plane = 0;
  /// Wavenumber index: sign changes of the dominant component along the
  /// nodes, + 1 for v (zero at pinned ends), + 0 for rotations (ψ ∝ cos).
  int n = 0;
  /// Kinetic-energy shares (sum 1): torsion ω₁, axial v₁, plane 2 (v₂, ω₃),
  /// plane 3 (v₃, ω₂).
  double share_torsion = 0, share_axial = 0, share_plane2 = 0, share_plane3 = 0;
  /// Shape: one body twist (ω, v) per node (constrained components 0),
  /// M-normalised (φᵀ M φ = 1).
  std::vector<Vector6> shape;
};

struct ModesResult {
  std::vector<Mode> modes;  ///< ascending in ω
  int rigid_modes = 0;      ///< eigenvalues treated as 0
  int unstable_modes = 0;   ///< negative eigenvalues (K not positive): then modes is empty
  int dofs = 0;
  double seconds = 0;       ///< linearisation + eigen-solve wall time
};

/// The modes cannot be computed: no equilibrium to linearise about or an
/// unstable one (config_modes), a linearisation that is not finite (inputs
/// whose magnitudes overflow), an eigen-solve that does not converge.
class ModesFailure : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// The `count` lowest modes (all when count ≤ 0) of `model` about poses g.
/// Throws like linearise(), and ModesFailure when the linearised mass or
/// stiffness is not finite or the eigen-solver fails.
ModesResult compute_modes(const BeamModel& model, RetractionKind map, const std::vector<Se3>& g,
                          int count);

/// The prestressed string of paper eq. 19, beyond the model it builds
/// (a [string] config): the reference is the unstretched straight beam of
/// length L0 along E₁, the initial poses the prestressed equilibrium
/// r = (1+α) X E₁, R = I.
struct StringSetup {
  double length = 0;            ///< L [m], physical (stretched) length between the pins
  double reference_length = 0;  ///< L0 = L / (1+α) [m]
  double stretch = 0;           ///< α = T / EA
  double tension = 0;           ///< T = α EA [N]
};

/// Closed forms of the pinned–pinned prestressed string linearised about eq. 19
/// [docs/validation.md, "Reference problems: Strings"], k = nπ/L0,
/// K_s = (1+α)κGA − αEA (the plane's κGA and EI, ρA and ρI of the
/// unstretched section):
/// <pre>
///   transverse / shear: smaller / larger root of
///     (κGA k² − ρAω²)(EI k² + (1+α)K_s − ρIω²) − K_s² k² = 0
///   axial ω = k √(EA/ρA),  torsional ω = k √(GI_t/ρJ₁)
///   shear-rigid limit f = n f0 √(1 + (1+α) B n²),  f0 = √(T/μ)/(2L),  B = π²EI/(TL²),
///     μ = ρA/(1+α) the stretched linear density
/// </pre>
/// (L = (1+α)L0; the torsional form is free–free, n ≥ 1, as pinned ends leave
/// the rotation free.)
struct StringClosedForms {
  BeamProperties properties;
  double stretch = 0;           ///< α
  double reference_length = 0;  ///< L0

  /// Frequency [Hz] of mode n of `kind` (plane 2 or 3 for transverse/shear).
  double frequency_hz(ModeKind kind, int n, int plane = 2) const;
  /// Fletcher's stiff string with (1+α)B (the shear-rigid limit).
  double stiff_string_hz(int n, int plane = 2) const;
};

}  // namespace liebeam
