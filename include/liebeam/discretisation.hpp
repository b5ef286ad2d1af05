#pragma once
/// @file discretisation.hpp
/// Space discretisation of the beam on SE(3) [docs/design.md §2; Demoures 2015]:
/// <pre>
///   discrete velocity  ξ_a^j = τ⁻¹((g_a^j)⁻¹ g_a^{j+1}) / Δt
///   discrete strain    η_e^j = τ⁻¹((g_e^j)⁻¹ g_{e+1}^j) / ℓ_e,   e = 0..N−1
///   reference strain   η0_e  = τ⁻¹(G_e⁻¹ G_{e+1}) / ℓ_e   (stress-free shape)
///   kinetic            K = Σ_a m_a ½ ξ_aᵀ 𝕁 ξ_a,   m_a = ½(ℓ_{a−1} + ℓ_a)
///   stored             V = Σ_e ℓ_e ½ (η_e − η0_e)ᵀ ℂ (η_e − η0_e)
///   stress             λ_e = ℂ (η_e − η0_e)
/// </pre>
/// With the exponential map, a piecewise-constant strain is exact; with
/// Cayley it is second-order accurate in ℓ_e. The discretisation depends on
/// the retraction through τ⁻¹, hence the Map template parameter.

#include <span>
#include <vector>

#include "liebeam/beam_model.hpp"
#include "liebeam/retraction.hpp"

namespace liebeam {

/// η = τ⁻¹(g_a⁻¹ g_b)/ℓ.
template <typename Map, typename T>
Vector6T<T> discrete_strain(const Se3T<T>& ga, const Se3T<T>& gb, double ell) {
  return Map::tau_inv(Se3T<T>(ga.inverse() * gb)) / T(ell);
}

/// ξ = τ⁻¹(g_j⁻¹ g_{j+1})/Δt.
template <typename Map, typename T>
Vector6T<T> discrete_velocity(const Se3T<T>& g0, const Se3T<T>& g1, double dt) {
  return Map::tau_inv(Se3T<T>(g0.inverse() * g1)) / T(dt);
}

/// The model's discrete constants for one retraction: lumped node lengths,
/// element lengths, reference strains, ℂ, 𝕁, and the load evaluation.
class Discretisation {
 public:
  Discretisation(BeamModel model, RetractionKind map);

  const BeamModel& model() const { return model_; }
  RetractionKind map() const { return map_; }
  int nodes() const { return model_.nodes(); }
  int elements() const { return model_.elements(); }
  double node_length(int a) const { return node_length_[a]; }
  double element_length(int e) const { return model_.reference.element_lengths[e]; }
  const Vector6& reference_strain(int e) const { return reference_strain_[e]; }
  /// diag ℂ and diag 𝕁.
  const Vector6& stiffness() const { return model_.properties.stiffness; }
  const Vector6& inertia() const { return model_.properties.inertia; }
  Support support(int a) const { return model_.support(a); }

  /// λ = ℂ(η − η0_e).
  Vector6 stress(int e, const Vector6& eta) const {
    return stiffness().cwiseProduct(eta - reference_strain_[e]);
  }
  /// ℓ_e Φ(η) = ℓ_e ½ (η − η0)ᵀ ℂ (η − η0).
  double element_energy(int e, const Vector6& eta) const {
    const Vector6 d = eta - reference_strain_[e];
    return 0.5 * element_length(e) * d.dot(stiffness().cwiseProduct(d));
  }

  // The element strain and energy and the node kinetic energy for any
  // scalar (ceres::Jet: residuals, Jacobians, Hessians). These are the one
  // definition the discrete Lagrangians (discrete_lagrangian.hpp, the
  // implicit scheme's), the linearised stiffness (modes.cpp) and the
  // synthesis' pin forces (synthesis.cpp) evaluate; the hand-derived scheme
  // kernels are tested against them.

  /// η_e = τ⁻¹(g_a⁻¹ g_b)/ℓ_e for the poses (g_a, g_b) of element e's nodes.
  template <typename Map, typename T>
  Vector6T<T> element_strain(int e, const Se3T<T>& ga, const Se3T<T>& gb) const {
    return discrete_strain<Map, T>(ga, gb, element_length(e));
  }
  /// ℓ_e Φ(η) = ℓ_e ½ (η − η0_e)ᵀ ℂ (η − η0_e).
  template <typename T>
  T element_energy(int e, const Vector6T<T>& eta) const {
    const Vector6T<T> d = eta - reference_strain_[e].template cast<T>();
    return T(0.5 * element_length(e)) * d.dot(stiffness().template cast<T>().cwiseProduct(d));
  }
  /// R_a n_e: the force part n of element e's stress λ_e = ℂ(η_e − η0_e) at
  /// poses (g_a, g_b), in the spatial frame. −R_{N−1} n_{N−1} is the force
  /// the string exerts on its end pin (the bridge forces of audio.hpp).
  template <typename Map, typename T>
  Vector3T<T> stress_force(int e, const Se3T<T>& ga, const Se3T<T>& gb) const {
    const Vector6T<T> d = element_strain<Map, T>(e, ga, gb) - reference_strain_[e].template cast<T>();
    const Vector6T<T> lambda = stiffness().template cast<T>().cwiseProduct(d);
    return ga.R * Vector3T<T>(lambda.template tail<3>());
  }
  /// m_a ½ ξᵀ 𝕁 ξ, m_a the node's lumped length.
  template <typename T>
  T node_kinetic_energy(int a, const Vector6T<T>& xi) const {
    return T(0.5 * node_length(a)) * xi.dot(inertia().template cast<T>().cwiseProduct(xi));
  }
  /// Σ_a m_a ½ ξ_aᵀ 𝕁 ξ_a.
  double kinetic_energy(const std::vector<Vector6>& xi) const;
  /// Σ_e ℓ_e Φ(η_e(g)).
  double stored_energy(const std::vector<Se3>& g) const;
  /// η_e(g) for every element.
  void strains(const std::vector<Se3>& g, std::vector<Vector6>* eta) const;

  /// Spatial force and moment applied at node a at time t (point loads and
  /// gravity m_a ρA g_acc), as (moment, force).
  Vector6 spatial_load(int a, double t) const;
  /// spatial_load(a, t) of every node a (out.size() = nodes()), in one pass
  /// over the loads: O(nodes + loads), where the per-node call costs
  /// O(loads) each (a string's driven loads number N).
  void spatial_loads(double t, std::span<Vector6> out) const;
  /// The same load as a body-frame wrench at the node: (Rᵀ M, Rᵀ F), the
  /// f_a of docs/design.md §2 already multiplied by the node length.
  Vector6 body_load(int a, const Se3& g, double t) const { return to_body(g, spatial_load(a, t)); }
  /// A spatial (moment, force) applied at the node of pose g, in the body
  /// frame: (Rᵀ M, Rᵀ F).
  static Vector6 to_body(const Se3& g, const Vector6& w) {
    return twist<double>(g.R.transpose() * angular(w), g.R.transpose() * linear(w));
  }
  /// Replaces the vector of load i of the model (Integrator::set_load_vector).
  /// Throws std::out_of_range for a bad index.
  void set_load_vector(int i, const Vector3& v) { model_.loads.at(static_cast<std::size_t>(i)).vector = v; }
  /// True when some load is present (skips the load evaluation otherwise).
  bool has_loads() const { return !model_.loads.empty(); }

 private:
  BeamModel model_;
  RetractionKind map_;
  std::vector<double> node_length_;
  std::vector<Vector6> reference_strain_;
};

/// Discrete momentum map of a set of body momenta at poses g:
/// J = Σ_a Ad*_{g_a⁻¹} π_a = Σ (R π + r × R p, R p), angular about the origin.
Vector6 spatial_momentum(const std::vector<Se3>& g, const std::vector<Vector6>& body_momenta);

}  // namespace liebeam
