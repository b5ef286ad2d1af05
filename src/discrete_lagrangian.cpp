// Non-template parts of the generic discrete Hamilton's principle
// (include/liebeam/discrete_lagrangian.hpp).

#include "liebeam/discrete_lagrangian.hpp"

#include <cmath>
#include <sstream>

namespace liebeam {

NodeForcing body_load_forcing(const Discretisation& disc) {
  if (!disc.has_loads()) return {};
  return [disc](int a, const Se3& g, double t) { return disc.body_load(a, g, t); };
}

void GenericSolverOptions::validate() const {
  std::ostringstream os;
  if (!(std::isfinite(tolerance) && tolerance > 0 && tolerance < 1))
    os << "tolerance = " << tolerance << " violates 0 < tolerance < 1";
  else if (max_iterations < 1)
    os << "max_iterations = " << max_iterations << " violates max_iterations >= 1";
  else if (max_solves < 1)
    os << "max_solves = " << max_solves << " violates max_solves >= 1";
  else if (!(function_tolerance >= 0))
    os << "function_tolerance = " << function_tolerance << " violates function_tolerance >= 0";
  else if (!(gradient_tolerance >= 0))
    os << "gradient_tolerance = " << gradient_tolerance << " violates gradient_tolerance >= 0";
  else if (!(parameter_tolerance >= 0))
    os << "parameter_tolerance = " << parameter_tolerance << " violates parameter_tolerance >= 0";
  else if (linear_solver != ceres::DENSE_QR && linear_solver != ceres::DENSE_NORMAL_CHOLESKY &&
           linear_solver != ceres::SPARSE_NORMAL_CHOLESKY)
    os << "linear_solver = " << ceres::LinearSolverTypeToString(linear_solver)
       << " violates linear_solver in {DENSE_QR, DENSE_NORMAL_CHOLESKY, SPARSE_NORMAL_CHOLESKY}";
  const std::string message = os.str();
  if (!message.empty()) throw std::invalid_argument("GenericSolverOptions: " + message);
}

namespace detail {

std::string describe(const ceres::Solver::Summary& summary) {
  return std::string("ceres: ") + ceres::TerminationTypeToString(summary.termination_type) + ": " +
         summary.message;
}

double residual_weight(double magnitude, double max_magnitude, double noise, double tolerance) {
  // A node whose terms are tiny next to the other nodes' (nearly at rest and
  // unstressed) keeps a floor of 1e-10 of the largest: its test stays far
  // below its neighbours' round-off in absolute terms without dividing by 0.
  // The pose round-off ν enters (5) unscaled by the tolerance: the residual
  // stalls at a few ν whatever the tolerance.
  constexpr double kNoiseFactor = 4;
  const double s = std::max(magnitude, 1e-10 * max_magnitude) + kNoiseFactor * noise / tolerance;
  // Every term vanishes exactly, here and everywhere: any scale will do (the
  // residual is computed from zeros).
  return s > 0 ? 1.0 / s : 1.0;
}

}  // namespace detail

}  // namespace liebeam
