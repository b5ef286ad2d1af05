#pragma once
/// @file beam_model.hpp
/// The continuous model of a Reissner beam: cross-section, material, the
/// stress-free reference shape, supports and loads [Bensoam & Roze 2007, §2].
///
/// <pre>
///   inertia    𝕁 = diag(ρJ₁, ρJ₂, ρJ₃, ρA, ρA, ρA),  J = ∫ ŵ₀ᵀ ŵ₀ dS = diag(I₂+I₃, I₂, I₃)
///   stiffness  ℂ = diag(G I_t, E I₂, E I₃, E A, κ G A, κ G A)         (paper eq. 12)
/// </pre>
/// with I₂ = ∫ x₃² dS (bending about E₂), I₃ = ∫ x₂² dS, I_t the torsion
/// constant (= polar moment for a circle). Six-vectors are ordered as twists:
/// (torsion, bending₂, bending₃, axial, shear₂, shear₃).

#include <optional>
#include <string>
#include <vector>

#include "liebeam/loads.hpp"
#include "liebeam/se3.hpp"

namespace liebeam {

/// Geometric properties of a cross-section.
struct Section {
  double area = 0;              ///< A [m²]
  double I2 = 0;                ///< ∫ x₃² dS [m⁴], bending about E₂
  double I3 = 0;                ///< ∫ x₂² dS [m⁴], bending about E₃
  double torsion_constant = 0;  ///< I_t [m⁴] in GI_t; polar moment for a circle
  double polar_moment = 0;      ///< I₂ + I₃ [m⁴], rotary inertia about E₁

  /// Solid circle of radius r: A = πr², I₂ = I₃ = πr⁴/4, I_t = πr⁴/2.
  static Section circle(double radius);
  /// Solid rectangle, width b along E₂, height h along E₃: I₂ = bh³/12,
  /// I₃ = hb³/12, I_t = Saint-Venant a c³ (1/3 − 0.21 (c/a)(1 − c⁴/(12a⁴)))
  /// with a = max(b, h), c = min(b, h) (Roark, 7th ed., Table 10.7 case 4).
  static Section rectangle(double width, double height);
  /// Explicit values; the torsion constant defaults to the polar moment I₂+I₃.
  static Section explicit_values(double area, double I2, double I3,
                                 std::optional<double> torsion_constant = std::nullopt);
};

/// Isotropic, linearly elastic material.
struct Material {
  double density = 0;            ///< ρ [kg/m³]
  double young = 0;              ///< E [Pa]
  double shear = 0;              ///< G [Pa]
  double shear_coefficient = 1;  ///< κ (paper: 1; Timoshenko's 0.8864 for a circle)

  /// G from Poisson's ratio: G = E / (2(1 + ν)), −1 < ν ≤ 0.5 (0.5: G = E/3,
  /// PyElastica's default).
  static Material from_poisson(double density, double young, double poisson,
                               double shear_coefficient = 1);
};

/// The per-unit-length constants that enter the equations: ℂ and 𝕁 diagonals.
struct BeamProperties {
  /// diag ℂ = (GI_t, EI₂, EI₃, EA, κGA₂, κGA₃).
  Vector6 stiffness = Vector6::Ones();
  /// diag 𝕁 = (ρJ₁, ρJ₂, ρJ₃, ρA, ρA, ρA).
  Vector6 inertia = Vector6::Ones();

  static BeamProperties from_section(const Section& s, const Material& m);
  /// Direct constants (how the classical benchmarks are given). rhoJ are the
  /// three rotary inertias per unit length (torsion first).
  static BeamProperties from_constants(double EA, double GA2, double GA3, double GJ,
                                       double EI2, double EI3, double rhoA,
                                       const Vector3& rhoJ);

  /// Throws std::invalid_argument naming the first non-positive or non-finite
  /// entry ("stiffness[3] (EA) = -1 violates > 0").
  void validate() const;
};

/// How an end node is held.
enum class Support {
  kFree,     ///< no constraint
  kPinned,   ///< position held, rotation free
  kClamped,  ///< position and rotation held
};
const char* to_string(Support s);
bool parse_support(const std::string& s, Support* out);

/// The stress-free reference configuration: node poses G_a (a = 0..N) and the
/// reference length ℓ_e of each element e = (e, e+1).
struct ReferenceShape {
  std::vector<Se3> poses;
  std::vector<double> element_lengths;

  /// Straight beam from `origin` along `direction`; the frame is the smallest
  /// rotation taking E₁ to the direction.
  static ReferenceShape straight(const Vector3& origin, const Vector3& direction,
                                 double length, int elements);
  /// Circular arc starting at `origin` with unit tangent `tangent`, bending
  /// toward `toward_center` (made orthogonal to the tangent), of radius ρ and
  /// angle φ [rad]. Frames: E₁ = tangent, E₂ = toward the centre, E₃ = E₁×E₂;
  /// node a at arc length s_a = aρφ/N: r = o + ρ sin(s/ρ) t + ρ(1 − cos(s/ρ)) n.
  static ReferenceShape arc(const Vector3& origin, const Vector3& tangent,
                            const Vector3& toward_center, double radius, double angle,
                            int elements);
  /// Explicit node poses; element lengths are the chords |r_{a+1} − r_a|
  /// unless given.
  static ReferenceShape from_poses(std::vector<Se3> poses,
                                   std::vector<double> element_lengths = {});

  int elements() const { return static_cast<int>(element_lengths.size()); }
  double length() const;
  /// Throws std::invalid_argument for < 1 element, mismatched sizes,
  /// non-positive lengths or non-orthonormal rotations.
  void validate() const;
};

/// Dissipation, applied through the discrete Lagrange–d'Alembert principle
/// (each scheme's header gives its discrete forcing). Per unit length:
/// <pre>
///   viscous stress   λ_v = diag(kelvin_voigt) ℂ η̇    (Kelvin–Voigt, per strain component)
///   body wrench      f_v = −mass_proportional 𝕁 ξ     (mass-proportional, body frame)
/// </pre>
/// kelvin_voigt are retardation times τ_i [s] (the material's E* = E(1 + iωτ));
/// mass_proportional is a rate c [1/s]. A mode of angular frequency ω then
/// decays at σ ≈ ½(c + τω²) [1/s].
struct Damping {
  Vector6 kelvin_voigt = Vector6::Zero();  ///< τ_i [s], ordered as ℂ
  double mass_proportional = 0;            ///< c [1/s]

  /// Some retardation time is non-zero (exactly: Eigen's isZero() would take
  /// any τ below its 1e-12 precision for none).
  bool has_kelvin_voigt() const { return (kelvin_voigt.array() != 0.0).any(); }
  bool active() const { return mass_proportional != 0 || has_kelvin_voigt(); }
  /// Throws std::invalid_argument for a negative or non-finite coefficient.
  void validate() const;
};

/// Prescribed motion of a supported end node: a moving clamp (Support::kClamped,
/// the whole pose) or a moving pin (Support::kPinned, the position only; the
/// rotation stays free). With g₀ = (R₀, r₀) the node's initial pose,
/// <pre>
///   g(t) = ( exp(s_θ(t) θ̂) R₀ ,  r₀ + s_d(t) d )
/// </pre>
/// d a displacement [m] and θ a spatial rotation vector [rad], each scaled by
/// its own time profile (s(0) ≠ 0 moves the end at t = 0).
struct EndMotion {
  Vector3 displacement = Vector3::Zero();
  TimeProfile displacement_profile;
  Vector3 rotation = Vector3::Zero();
  TimeProfile rotation_profile;

  /// g(t) from the initial pose g₀.
  Se3 pose(const Se3& initial, double t) const;
  /// Throws std::invalid_argument for non-finite vectors or bad profiles.
  void validate() const;
};

/// Everything that defines the continuous problem (no time step, no scheme).
struct BeamModel {
  ReferenceShape reference;
  BeamProperties properties;
  Support start = Support::kFree;
  Support end = Support::kFree;
  std::vector<Load> loads;
  Damping damping;
  /// Prescribed motion of the start / end node (needs that end pinned or clamped).
  std::optional<EndMotion> start_motion, end_motion;

  /// The prescribed motion of node a, or null (interior nodes, free or fixed ends).
  const EndMotion* motion(int node) const;

  int elements() const { return reference.elements(); }
  int nodes() const { return reference.elements() + 1; }
  /// Lumped length of node a: ½(ℓ_{a−1} + ℓ_a) (w_a Δs in docs/design.md §2).
  double node_length(int a) const;
  Support support(int node) const;
  /// Validates shape, properties and load node indices.
  void validate() const;
};

/// The initial node poses: `given`, or the reference shape when empty.
/// Throws std::invalid_argument for a wrong count or a pose that is not a
/// finite rigid motion (R orthonormal to 1e-10).
std::vector<Se3> initial_poses(const BeamModel& model, const std::vector<Se3>& given);

/// Initial state of the beam: poses (default: the stress-free reference)
/// and velocities.
struct InitialConditions {
  /// Initial node poses; empty means the reference shape (at rest in strain).
  std::vector<Se3> poses;
  /// Uniform spatial velocity of every cross-section's centre, ṙ_a = v.
  Vector3 velocity = Vector3::Zero();
  /// Uniform spatial angular velocity of every cross-section, about its own centre.
  Vector3 angular_velocity = Vector3::Zero();
  /// Per-node body twists ξ_a = (Ω, Rᵀṙ); when non-empty it replaces the two
  /// uniform fields (must have one entry per node).
  std::vector<Vector6> body_twists;

  /// The body twist of every node: (Rᵀω, Rᵀv) or body_twists.
  std::vector<Vector6> twists(const std::vector<Se3>& poses) const;
};

}  // namespace liebeam
