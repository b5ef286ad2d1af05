#include "liebeam/discretisation.hpp"

namespace liebeam {

Discretisation::Discretisation(BeamModel model, RetractionKind map)
    : model_(std::move(model)), map_(map) {
  model_.validate();
  const int N = model_.elements();
  node_length_.resize(N + 1);
  for (int a = 0; a <= N; ++a) node_length_[a] = model_.node_length(a);
  // Normalise "last node" (−1) once so the hot path indexes directly.
  for (Load& l : model_.loads)
    if (l.node == -1) l.node = N;
  reference_strain_.resize(N);
  const auto& G = model_.reference.poses;
  with_retraction(map_, [&](auto m) {
    using Map = decltype(m);
    for (int e = 0; e < N; ++e)
      reference_strain_[e] = discrete_strain<Map, double>(G[e], G[e + 1], element_length(e));
  });
}

double Discretisation::kinetic_energy(const std::vector<Vector6>& xi) const {
  double K = 0;
  for (int a = 0; a < nodes(); ++a) K += 0.5 * node_length_[a] * xi[a].dot(inertia().cwiseProduct(xi[a]));
  return K;
}

void Discretisation::strains(const std::vector<Se3>& g, std::vector<Vector6>* eta) const {
  eta->resize(elements());
  with_retraction(map_, [&](auto m) {
    using Map = decltype(m);
    for (int e = 0; e < elements(); ++e)
      (*eta)[e] = discrete_strain<Map, double>(g[e], g[e + 1], element_length(e));
  });
}

double Discretisation::stored_energy(const std::vector<Se3>& g) const {
  double V = 0;
  with_retraction(map_, [&](auto m) {
    using Map = decltype(m);
    for (int e = 0; e < elements(); ++e)
      V += element_energy(e, discrete_strain<Map, double>(g[e], g[e + 1], element_length(e)));
  });
  return V;
}

Vector6 Discretisation::spatial_load(int a, double t) const {
  Vector6 w = Vector6::Zero();
  for (const Load& l : model_.loads) {
    switch (l.kind) {
      case Load::Kind::kForce:
        if (l.node == a) linear(w) += l.profile(t) * l.vector;
        break;
      case Load::Kind::kMoment:
        if (l.node == a) angular(w) += l.profile(t) * l.vector;
        break;
      case Load::Kind::kGravity:
        linear(w) += (l.profile(t) * node_length_[a] * inertia()[3]) * l.vector;
        break;
      case Load::Kind::kDistributedForce:  // lumped: m_a q
        linear(w) += (l.profile(t) * node_length_[a]) * l.vector;
        break;
      case Load::Kind::kDistributedMoment:
        angular(w) += (l.profile(t) * node_length_[a]) * l.vector;
        break;
    }
  }
  return w;
}

void Discretisation::spatial_loads(double t, std::span<Vector6> out) const {
  for (Vector6& w : out) w.setZero();
  const int n = static_cast<int>(out.size());
  for (const Load& l : model_.loads) {
    const double s = l.profile(t);
    switch (l.kind) {
      case Load::Kind::kForce:
        if (l.node >= 0 && l.node < n) linear(out[l.node]) += s * l.vector;
        break;
      case Load::Kind::kMoment:
        if (l.node >= 0 && l.node < n) angular(out[l.node]) += s * l.vector;
        break;
      case Load::Kind::kGravity:
        for (int a = 0; a < n; ++a) linear(out[a]) += (s * node_length_[a] * inertia()[3]) * l.vector;
        break;
      case Load::Kind::kDistributedForce:
        for (int a = 0; a < n; ++a) linear(out[a]) += (s * node_length_[a]) * l.vector;
        break;
      case Load::Kind::kDistributedMoment:
        for (int a = 0; a < n; ++a) angular(out[a]) += (s * node_length_[a]) * l.vector;
        break;
    }
  }
}

Vector6 spatial_momentum(const std::vector<Se3>& g, const std::vector<Vector6>& body_momenta) {
  Vector6 J = Vector6::Zero();
  for (std::size_t a = 0; a < g.size(); ++a) J += coadjoint_inverse<double>(g[a], body_momenta[a]);
  return J;
}

}  // namespace liebeam
