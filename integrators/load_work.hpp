#pragma once
/// @file load_work.hpp
/// The work of the spatial loads over one step along the discrete path,
/// shared by the explicit and implicit schemes (internal, not installed; the
/// energy–momentum scheme's load work is exact, f̄·ζ, (3.9) of its header).

#include <vector>

#include "liebeam/discretisation.hpp"
#include "liebeam/se3.hpp"

namespace liebeam::detail {

/// Trapezoidal in the load, L̄_a = ½(L_a(t_j) + L_a(t_{j+1})) = (M̄, F̄):
/// <pre>
///   W^{j+1} − W^j = Σ_a F̄_a·(r_a^{j+1} − r_a^j) + M̄_a·R_a^j θ_a,   θ_a = log((R_a^j)ᵀ R_a^{j+1})
/// </pre>
/// `load` holds the spatial loads at t_j on entry and those at t_next on
/// return; `next` is scratch of the same size. Zero (and nothing evaluated)
/// without loads.
inline double trapezoidal_load_work(const Discretisation& d, double t_next,
                                    const std::vector<Se3>& g, const std::vector<Se3>& g_next,
                                    std::vector<Vector6>* load, std::vector<Vector6>* next) {
  if (!d.has_loads()) return 0;
  d.spatial_loads(t_next, *next);
  double work = 0;
  for (int a = 0; a < d.nodes(); ++a) {
    const Vector6 mean = 0.5 * ((*load)[a] + (*next)[a]);
    const Vector3 theta = so3_log<double>(Matrix3(g[a].R.transpose() * g_next[a].R));
    work += linear(mean).dot(g_next[a].r - g[a].r) + angular(mean).dot(g[a].R * theta);
    (*load)[a] = (*next)[a];
  }
  return work;
}

}  // namespace liebeam::detail
