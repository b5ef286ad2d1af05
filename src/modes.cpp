#include "liebeam/modes.hpp"
#include "liebeam/statics.hpp"

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <numbers>
#include <stdexcept>
#include <string>

#include <Eigen/Eigenvalues>

#include "liebeam/autodiff.hpp"  // Jet6x6
#include "liebeam/discretisation.hpp"

namespace liebeam {
namespace {

using Matrix12 = Eigen::Matrix<double, 12, 12>;

/// Seeds of a Jet6x6 x = S(ζ, ξ): x.a.v = ∂/∂ζ (inner), x.v[k].a = ∂/∂ξ (outer).
Vector6T<Jet6x6> seed(bool inner, bool outer) { return seed_jet6x6(inner, outer); }

/// Hessian of ℓ_e Φ(η_e) in (ε_e, ε_{e+1}) at ε = 0, for g_a → g_a τ(ε_a):
/// three nested-Jet passes (blocks (a,a), (b,b), (a,b)).
template <typename Map>
Matrix12 element_hessian(const Discretisation& d, int e, const Se3& ga, const Se3& gb) {
  auto energy = [&](const Se3T<Jet6x6>& A, const Se3T<Jet6x6>& B) {
    return d.element_energy<Jet6x6>(e, d.element_strain<Map, Jet6x6>(e, A, B));
  };
  const Se3T<Jet6x6> A0 = ga.cast<Jet6x6>(), B0 = gb.cast<Jet6x6>();
  auto perturbed = [](const Se3T<Jet6x6>& g, const Vector6T<Jet6x6>& eps) {
    return Se3T<Jet6x6>(g * Map::template tau<Jet6x6>(eps));
  };
  Matrix12 H;
  const Jet6x6 Vaa = energy(perturbed(A0, seed(true, true)), B0);
  const Jet6x6 Vbb = energy(A0, perturbed(B0, seed(true, true)));
  const Jet6x6 Vab = energy(perturbed(A0, seed(true, false)), perturbed(B0, seed(false, true)));
  for (int i = 0; i < 6; ++i)
    for (int k = 0; k < 6; ++k) {
      H(i, k) = Vaa.v[k].v[i];
      H(6 + i, 6 + k) = Vbb.v[k].v[i];
      H(i, 6 + k) = H(6 + k, i) = Vab.v[k].v[i];
    }
  // The two orders of a mixed derivative agree to round-off; symmetrise.
  return 0.5 * (H + H.transpose());
}

int sign_changes(const std::vector<double>& x) {
  double peak = 0;
  for (double v : x) peak = std::max(peak, std::abs(v));
  int changes = 0, last = 0;
  for (double v : x) {
    if (std::abs(v) <= 1e-6 * peak) continue;  // nodes of the shape (and pins)
    const int s = v > 0 ? 1 : -1;
    if (last != 0 && s != last) ++changes;
    last = s;
  }
  return changes;
}

void classify(const Linearisation& lin, const Eigen::VectorXd& phi, Mode* m) {
  double share[6] = {0, 0, 0, 0, 0, 0};
  for (Eigen::Index i = 0; i < phi.size(); ++i)
    share[lin.dof_component[i]] += lin.mass[i] * phi[i] * phi[i];
  const double total = share[0] + share[1] + share[2] + share[3] + share[4] + share[5];
  m->share_torsion = share[0] / total;
  m->share_axial = share[3] / total;
  m->share_plane2 = (share[4] + share[2]) / total;
  m->share_plane3 = (share[5] + share[1]) / total;
  const double best = std::max({m->share_torsion, m->share_axial, m->share_plane2, m->share_plane3});
  int component = 0;  // the dominant component, for n
  if (best == m->share_torsion) {
    m->kind = ModeKind::kTorsional;
    component = 0;
  } else if (best == m->share_axial) {
    m->kind = ModeKind::kAxial;
    component = 3;
  } else {
    m->plane = best == m->share_plane2 ? 2 : 3;
    const int v = m->plane == 2 ? 4 : 5, w = m->plane == 2 ? 2 : 1;
    const bool translation = share[v] >= share[w];
    m->kind = translation ? ModeKind::kTransverse : ModeKind::kShear;
    component = translation ? v : w;
  }
  std::vector<double> along;
  for (const Vector6& t : m->shape) along.push_back(t[component]);
  // sin(nπX/L0) has n − 1 interior sign changes, cos(nπX/L0) n.
  m->n = sign_changes(along) + (component >= 3 ? 1 : 0);
}

}  // namespace

const char* to_string(ModeKind k) {
  switch (k) {
    case ModeKind::kTransverse: return "transverse";
    case ModeKind::kAxial: return "axial";
    case ModeKind::kTorsional: return "torsional";
    case ModeKind::kShear: return "shear";
  }
  return "?";
}

Linearisation linearise(const BeamModel& model, RetractionKind map, const std::vector<Se3>& g) {
  model.validate();
  check_dense_size(model.elements(), "the linearised modes");
  if (!model.loads.empty())
    throw std::invalid_argument("modes: the model has " + std::to_string(model.loads.size()) +
                                " load(s); the linearisation is about an unloaded equilibrium");
  if (model.start_motion || model.end_motion)
    throw std::invalid_argument("modes: a prescribed end motion is not an equilibrium");
  if (static_cast<int>(g.size()) != model.nodes())
    throw std::invalid_argument("modes: " + std::to_string(g.size()) + " poses for " +
                                std::to_string(model.nodes()) + " nodes");
  const Discretisation d(model, map);
  Linearisation lin;
  lin.nodes = model.nodes();
  // dof numbering: node by node, the free components.
  std::vector<std::array<int, 6>> index(lin.nodes);
  for (int a = 0; a < lin.nodes; ++a) {
    const Support s = model.support(a);
    for (int c = 0; c < 6; ++c) {
      const bool held = s == Support::kClamped || (s == Support::kPinned && c >= 3);
      index[a][c] = held ? -1 : static_cast<int>(lin.dof_node.size());
      if (!held) {
        lin.dof_node.push_back(a);
        lin.dof_component.push_back(c);
      }
    }
  }
  const int n = static_cast<int>(lin.dof_node.size());
  lin.stiffness = Eigen::MatrixXd::Zero(n, n);
  lin.mass.resize(n);
  for (int i = 0; i < n; ++i)
    lin.mass[i] = d.node_length(lin.dof_node[i]) * d.inertia()[lin.dof_component[i]];
  with_retraction(map, [&](auto m) {
    using Map = decltype(m);
    for (int e = 0; e < model.elements(); ++e) {
      const Matrix12 H = element_hessian<Map>(d, e, g[e], g[e + 1]);
      for (int i = 0; i < 12; ++i) {
        const int I = index[e + i / 6][i % 6];
        if (I < 0) continue;
        for (int k = 0; k < 12; ++k) {
          const int J = index[e + k / 6][k % 6];
          if (J >= 0) lin.stiffness(I, J) += H(i, k);
        }
      }
    }
  });
  return lin;
}

ModesResult compute_modes(const BeamModel& model, RetractionKind map, const std::vector<Se3>& g,
                          int count) {
  const auto start = std::chrono::steady_clock::now();
  const Linearisation lin = linearise(model, map, g);
  ModesResult out;
  out.dofs = static_cast<int>(lin.mass.size());
  if (out.dofs == 0) return out;
  if (!lin.mass.allFinite() || !lin.stiffness.allFinite())
    throw ModesFailure(std::string("the linearised ") +
                       (lin.mass.allFinite() ? "stiffness" : "mass") +
                       " matrix is not finite (an input's magnitude overflows double precision)");
  const Eigen::VectorXd s = lin.mass.cwiseSqrt().cwiseInverse();  // M^{-1/2}
  const Eigen::MatrixXd A = s.asDiagonal() * lin.stiffness * s.asDiagonal();
  // Independent blocks: connected components of A's exact non-zeros (the
  // straight string's groups (ω₁), (v₁), (v₂, ω₃), (v₃, ω₂) are exactly
  // uncoupled, R = I): each solved on its own, O(Σ n_c³) instead of O(n³).
  const int n = out.dofs;
  std::vector<int> parent(n);
  for (int i = 0; i < n; ++i) parent[i] = i;
  auto root = [&](int i) {
    while (parent[i] != i) i = parent[i] = parent[parent[i]];
    return i;
  };
  for (int j = 0; j < n; ++j)
    for (int i = j + 1; i < n; ++i)
      if (A(i, j) != 0) parent[root(i)] = root(j);
  std::vector<std::vector<int>> blocks;
  std::vector<int> block_of(n, -1);
  for (int i = 0; i < n; ++i) {
    int& b = block_of[root(i)];
    if (b < 0) {
      b = static_cast<int>(blocks.size());
      blocks.emplace_back();
    }
    blocks[b].push_back(i);
  }
  Eigen::VectorXd lambda(n);
  Eigen::MatrixXd Phi = Eigen::MatrixXd::Zero(n, n);  // M-orthonormal columns
  int col = 0;
  for (const std::vector<int>& dofs : blocks) {
    const int m = static_cast<int>(dofs.size());
    Eigen::MatrixXd Ab(m, m);
    for (int i = 0; i < m; ++i)
      for (int j = 0; j < m; ++j) Ab(i, j) = A(dofs[i], dofs[j]);
    const Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> eig(Ab);
    if (eig.info() != Eigen::Success)
      throw ModesFailure("the eigen-solver did not converge on a block of " + std::to_string(m) +
                         " coupled dofs");
    for (int k = 0; k < m; ++k, ++col) {
      lambda[col] = eig.eigenvalues()[k];
      for (int i = 0; i < m; ++i) Phi(dofs[i], col) = s[dofs[i]] * eig.eigenvectors()(i, k);
    }
  }
  // Ascending over all blocks.
  std::vector<int> order(n);
  for (int i = 0; i < n; ++i) order[i] = i;
  std::stable_sort(order.begin(), order.end(), [&](int a, int b) { return lambda[a] < lambda[b]; });
  {
    Eigen::VectorXd l2(n);
    Eigen::MatrixXd P2(n, n);
    for (int i = 0; i < n; ++i) {
      l2[i] = lambda[order[i]];
      P2.col(i) = Phi.col(order[i]);
    }
    lambda.swap(l2);
    Phi.swap(P2);
  }
  const double scale = lambda.cwiseAbs().maxCoeff();
  const double zero = 1e-12 * scale;
  std::vector<int> keep;
  for (int i = 0; i < out.dofs; ++i) {
    if (lambda[i] < -zero)
      ++out.unstable_modes;
    else if (lambda[i] <= zero)
      ++out.rigid_modes;
    else
      keep.push_back(i);
  }
  if (out.unstable_modes > 0) return out;

  // Degenerate clusters (relative gap ≤ 1e-6): rotate each within its
  // eigenspace to diagonalise the plane-2 mass share P = Φᵀ M₂ Φ, so that
  // each mode lies in one plane.
  Eigen::VectorXd m2 = Eigen::VectorXd::Zero(out.dofs);
  for (int i = 0; i < out.dofs; ++i)
    if (lin.dof_component[i] == 4 || lin.dof_component[i] == 2) m2[i] = lin.mass[i];
  for (std::size_t b = 0; b < keep.size();) {
    std::size_t e = b + 1;
    while (e < keep.size() && lambda[keep[e]] - lambda[keep[b]] <= 1e-6 * lambda[keep[b]]) ++e;
    if (e - b > 1) {
      Eigen::MatrixXd C(out.dofs, static_cast<Eigen::Index>(e - b));
      for (std::size_t j = b; j < e; ++j) C.col(static_cast<Eigen::Index>(j - b)) = Phi.col(keep[j]);
      const Eigen::MatrixXd P = C.transpose() * m2.asDiagonal() * C;
      const Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> rot(P);
      // Descending share: the plane-2 member first.
      const Eigen::MatrixXd Q = rot.eigenvectors().rowwise().reverse();
      const Eigen::MatrixXd R = C * Q;
      for (std::size_t j = b; j < e; ++j) Phi.col(keep[j]) = R.col(static_cast<Eigen::Index>(j - b));
    }
    b = e;
  }

  const int wanted = count > 0 ? std::min<int>(count, static_cast<int>(keep.size()))
                               : static_cast<int>(keep.size());
  for (int j = 0; j < wanted; ++j) {
    const int i = keep[j];
    Mode m;
    m.omega = std::sqrt(lambda[i]);
    m.frequency_hz = m.omega / (2 * std::numbers::pi);
    m.shape.assign(lin.nodes, Vector6::Zero());
    for (int k = 0; k < out.dofs; ++k) m.shape[lin.dof_node[k]][lin.dof_component[k]] = Phi(k, i);
    classify(lin, Phi.col(i), &m);
    out.modes.push_back(std::move(m));
  }
  out.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return out;
}

double StringClosedForms::frequency_hz(ModeKind kind, int n, int plane) const {
  const Vector6& C = properties.stiffness;
  const Vector6& J = properties.inertia;
  const double k = n * std::numbers::pi / reference_length;
  double w2 = 0;  // ω²
  switch (kind) {
    case ModeKind::kAxial: w2 = k * k * C[3] / J[3]; break;
    case ModeKind::kTorsional: w2 = k * k * C[0] / J[0]; break;
    case ModeKind::kTransverse:
    case ModeKind::kShear: {
      const double EI = plane == 2 ? C[2] : C[1], rhoI = plane == 2 ? J[2] : J[1];
      const double kGA = plane == 2 ? C[4] : C[5], rhoA = J[3], EA = C[3];
      const double Ks = (1 + stretch) * kGA - stretch * EA;
      const double a = kGA * k * k, b = EI * k * k + (1 + stretch) * Ks;
      // ρAρI w² − (aρI + bρA) w + (ab − K_s²k²) = 0; the smaller root by Vieta.
      const double p = a * rhoI + b * rhoA, q = a * b - Ks * Ks * k * k;
      const double large = (p + std::sqrt(p * p - 4 * rhoA * rhoI * q)) / (2 * rhoA * rhoI);
      w2 = kind == ModeKind::kShear ? large : q / (rhoA * rhoI * large);
      break;
    }
  }
  return std::sqrt(w2) / (2 * std::numbers::pi);
}

double StringClosedForms::stiff_string_hz(int n, int plane) const {
  const Vector6& C = properties.stiffness;
  const double T = stretch * C[3];
  const double L = (1 + stretch) * reference_length;
  const double mu = properties.inertia[3] / (1 + stretch);  // stretched linear density
  const double EI = plane == 2 ? C[2] : C[1];
  const double B = std::numbers::pi * std::numbers::pi * EI / (T * L * L);
  return n * std::sqrt(T / mu) / (2 * L) * std::sqrt(1 + (1 + stretch) * B * n * n);
}

}  // namespace liebeam
