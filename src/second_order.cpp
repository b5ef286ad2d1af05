// The second-order model (second_order.hpp): the element tensors of third
// derivatives by nested automatic differentiation, and equation (1).

#include "liebeam/second_order.hpp"

#include <stdexcept>
#include <string>

#include <Eigen/Dense>

#include "liebeam/autodiff.hpp"  // Jet6x6x6
#include "liebeam/discretisation.hpp"

namespace liebeam {
namespace {

/// Seeds of node coordinates q for a Jet6x6x6: variable i of the innermost
/// level (x) when `x`, of the middle level (y) when `y`, of the outer level
/// (z) when `z` (see autodiff.hpp).
Vector6T<Jet6x6x6> seed(bool x, bool y, bool z) {
  Vector6T<Jet6x6x6> s;
  for (int i = 0; i < 6; ++i) {
    s[i] = Jet6x6x6(0.0);
    if (x) s[i].a.a.v[i] = 1;
    if (y) s[i].a.v[i].a = 1;
    if (z) s[i].v[i].a.a = 1;
  }
  return s;
}

/// ∂³(ℓ_e Φ(η_e)) in (q_a, q_b) at q = 0, index (i·12 + j)·12 + k, symmetric.
template <typename Map>
std::vector<double> element_third_derivatives(const Discretisation& d, int e, const Se3& ga,
                                              const Se3& gb) {
  std::vector<double> t(12 * 12 * 12, 0.0);
  auto at = [&](int i, int j, int k) -> double& { return t[(i * 12 + j) * 12 + k]; };
  // One pass per multiset of nodes: which levels (x, y, z) seed node b.
  const bool passes[4][3] = {{false, false, false},
                             {false, false, true},
                             {false, true, true},
                             {true, true, true}};
  for (const auto& p : passes) {
    const Vector6T<Jet6x6x6> qa = seed(!p[0], !p[1], !p[2]);
    const Vector6T<Jet6x6x6> qb = seed(p[0], p[1], p[2]);
    const Jet6x6x6 E = d.element_energy<Jet6x6x6>(
        e, d.element_strain<Map, Jet6x6x6>(e, displaced_pose(ga, qa), displaced_pose(gb, qb)));
    const int ox = p[0] ? 6 : 0, oy = p[1] ? 6 : 0, oz = p[2] ? 6 : 0;
    for (int l = 0; l < 6; ++l)
      for (int k = 0; k < 6; ++k)
        for (int i = 0; i < 6; ++i) {
          const double v = E.v[l].v[k].v[i];  // ∂³E / ∂z_l ∂y_k ∂x_i
          const int I = ox + i, J = oy + k, K = oz + l;
          at(I, J, K) = at(I, K, J) = at(J, I, K) = at(J, K, I) = at(K, I, J) = at(K, J, I) = v;
        }
  }
  // Within a block of repeated nodes the orders of differentiation differ in
  // rounding only: average them, so that the tensor is exactly symmetric.
  for (int i = 0; i < 12; ++i)
    for (int j = i; j < 12; ++j)
      for (int k = j; k < 12; ++k) {
        const double m = (at(i, j, k) + at(i, k, j) + at(j, i, k) + at(j, k, i) + at(k, i, j) +
                          at(k, j, i)) / 6;
        at(i, j, k) = at(i, k, j) = at(j, i, k) = at(j, k, i) = at(k, i, j) = at(k, j, i) = m;
      }
  return t;
}

}  // namespace

Eigen::VectorXd dof_vector(const std::vector<Vector6>& per_node, const Linearisation& lin) {
  Eigen::VectorXd x(static_cast<Eigen::Index>(lin.dof_node.size()));
  for (Eigen::Index i = 0; i < x.size(); ++i) x[i] = per_node.at(lin.dof_node[i])[lin.dof_component[i]];
  return x;
}

SecondOrderModel::SecondOrderModel(const BeamModel& model, RetractionKind map,
                                   const std::vector<Se3>& g)
    : linear_(linearise(model, map, g)), g0_(g) {
  const Discretisation d(model, map);
  node_length_.resize(d.nodes());
  for (int a = 0; a < d.nodes(); ++a) node_length_[a] = d.node_length(a);
  rotational_inertia_ = angular(d.inertia());
  index_.assign(d.nodes(), {-1, -1, -1, -1, -1, -1});
  for (int i = 0; i < dofs(); ++i) index_[linear_.dof_node[i]][linear_.dof_component[i]] = i;
  third_.resize(d.elements());
  with_retraction(map, [&](auto m) {
    using Map = decltype(m);
    for (int e = 0; e < d.elements(); ++e)
      third_[e] = element_third_derivatives<Map>(d, e, g[e], g[e + 1]);
  });
}

void SecondOrderModel::check_size(const Eigen::VectorXd& x, const char* name) const {
  if (x.size() != dofs())
    throw std::invalid_argument(std::string("second-order model: ") + name + " has " +
                                std::to_string(x.size()) + " entries for " +
                                std::to_string(dofs()) + " dofs");
}

Vector6 SecondOrderModel::node(const Eigen::VectorXd& q, int a) const {
  Vector6 out = Vector6::Zero();
  for (int c = 0; c < 6; ++c)
    if (index_[a][c] >= 0) out[c] = q[index_[a][c]];
  return out;
}

Eigen::VectorXd SecondOrderModel::potential_force(const Eigen::VectorXd& u,
                                                  const Eigen::VectorXd& v) const {
  return potential_force_rows(u, v, nullptr);
}

Eigen::VectorXd SecondOrderModel::potential_force(const Eigen::VectorXd& u,
                                                  const Eigen::VectorXd& v,
                                                  const std::vector<char>& rows) const {
  if (static_cast<int>(rows.size()) != dofs())
    throw std::invalid_argument("second-order model: rows has " + std::to_string(rows.size()) +
                                " entries for " + std::to_string(dofs()) + " dofs");
  return potential_force_rows(u, v, &rows);
}

Eigen::VectorXd SecondOrderModel::potential_force_rows(const Eigen::VectorXd& u,
                                                       const Eigen::VectorXd& v,
                                                       const std::vector<char>* rows) const {
  check_size(u, "u");
  check_size(v, "v");
  Eigen::VectorXd out = Eigen::VectorXd::Zero(dofs());
  Eigen::Matrix<double, 12, 1> ue, ve;
  for (std::size_t e = 0; e < third_.size(); ++e) {
    const int a = static_cast<int>(e);
    ue << node(u, a), node(u, a + 1);
    ve << node(v, a), node(v, a + 1);
    const double* t = third_[e].data();
    for (int i = 0; i < 12; ++i) {
      const int I = index_[a + i / 6][i % 6];
      if (I < 0 || (rows && !(*rows)[I])) continue;
      double s = 0;
      for (int j = 0; j < 12; ++j) {
        const double* row = t + (i * 12 + j) * 12;
        double r = 0;
        for (int k = 0; k < 12; ++k) r += row[k] * ve[k];
        s += ue[j] * r;
      }
      out[I] += 0.5 * s;
    }
  }
  return out;
}

Eigen::VectorXd SecondOrderModel::inertial_force(const Eigen::VectorXd& q,
                                                 const Eigen::VectorXd& qdot,
                                                 const Eigen::VectorXd& qddot) const {
  check_size(q, "q");
  check_size(qdot, "qdot");
  check_size(qddot, "qddot");
  Eigen::VectorXd out = Eigen::VectorXd::Zero(dofs());
  const Vector3& J = rotational_inertia_;
  for (int a = 0; a < static_cast<int>(index_.size()); ++a) {
    const Vector3 psi = angular(node(q, a)), w = angular(node(qdot, a)),
                  dw = angular(node(qddot, a));
    const Vector3 f = node_length_[a] * (w.cross(J.cwiseProduct(w)) +
                                         0.5 * psi.cross(J.cwiseProduct(dw)) -
                                         0.5 * J.cwiseProduct(psi.cross(dw)));
    for (int c = 0; c < 3; ++c)
      if (index_[a][c] >= 0) out[index_[a][c]] += f[c];
  }
  return out;
}

double SecondOrderModel::cubic_potential(const Eigen::VectorXd& q) const {
  return q.dot(potential_force(q, q)) / 3;
}

double SecondOrderModel::cubic_kinetic(const Eigen::VectorXd& q,
                                       const Eigen::VectorXd& qdot) const {
  check_size(q, "q");
  check_size(qdot, "qdot");
  double out = 0;
  for (int a = 0; a < static_cast<int>(index_.size()); ++a) {
    const Vector3 psi = angular(node(q, a)), w = angular(node(qdot, a));
    out -= 0.5 * node_length_[a] * w.dot(rotational_inertia_.cwiseProduct(psi.cross(w)));
  }
  return out;
}

double SecondOrderModel::energy(const Eigen::VectorXd& q, const Eigen::VectorXd& qdot) const {
  return 0.5 * qdot.dot(linear_.mass.cwiseProduct(qdot)) + cubic_kinetic(q, qdot) +
         0.5 * q.dot(linear_.stiffness * q) + cubic_potential(q);
}

Eigen::VectorXd SecondOrderModel::acceleration(const Eigen::VectorXd& q,
                                               const Eigen::VectorXd& qdot,
                                               const Eigen::VectorXd& f) const {
  check_size(f, "f");
  Eigen::VectorXd rhs = f - linear_.stiffness * q - potential_force(q, q) -
                        inertial_force(q, qdot, Eigen::VectorXd::Zero(dofs()));
  Eigen::VectorXd out = rhs.cwiseQuotient(linear_.mass);
  const Vector3& J = rotational_inertia_;
  for (int a = 0; a < static_cast<int>(index_.size()); ++a) {
    // The rotation rows: ℓ_a (𝕁_ω + ½(ψ^𝕁_ω − 𝕁_ωψ^)) ψ̈ = rhs. A node keeps
    // all three rotations (free, pinned) or none (clamped).
    if (index_[a][0] < 0) continue;
    const Vector3 psi = angular(node(q, a));
    const Matrix3 P = hat3<double>(psi);
    const Matrix3 A = node_length_[a] * (Matrix3(J.asDiagonal()) +
                                         0.5 * (P * J.asDiagonal() - J.asDiagonal() * P));
    const Vector3 b(rhs[index_[a][0]], rhs[index_[a][1]], rhs[index_[a][2]]);
    const Vector3 x = A.partialPivLu().solve(b);
    for (int c = 0; c < 3; ++c) out[index_[a][c]] = x[c];
  }
  return out;
}

std::vector<Se3> SecondOrderModel::poses(const Eigen::VectorXd& q) const {
  check_size(q, "q");
  std::vector<Se3> out(g0_.size());
  for (int a = 0; a < static_cast<int>(g0_.size()); ++a) out[a] = displaced_pose(g0_[a], node(q, a));
  return out;
}

}  // namespace liebeam
