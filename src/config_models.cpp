/// @file config_models.cpp
/// The model-level objects a SimulationConfig builds (config.hpp):
/// the nonlinear string and the modal basis of a [string] config.

#include <stdexcept>

#include "liebeam/config.hpp"
#include "liebeam/statics.hpp"

namespace liebeam {

NonlinearString make_nonlinear_string(const SimulationConfig& cfg) {
  if (!cfg.string) throw std::invalid_argument("the nonlinear string needs a [string] config");
  if (!cfg.excitation) throw std::invalid_argument("the nonlinear string needs an [excitation]");
  return make_nonlinear_string(cfg.model, cfg.initial, *cfg.string, *cfg.excitation, cfg.losses,
                               cfg.integrator.dt);
}

ModalBasis modal_basis(const SimulationConfig& cfg) {
  if (!cfg.string) throw std::invalid_argument("synthesis: the config has no [string]");
  if (!cfg.excitation) throw std::invalid_argument("synthesis: the config has no [excitation]");
  if (!cfg.audio) throw std::invalid_argument("synthesis: the config has no [audio] options");
  return modal_basis(cfg.model, *cfg.string, *cfg.excitation, cfg.losses, *cfg.audio,
                     cfg.integrator.map, cfg.synth);
}

ModesResult config_modes(const SimulationConfig& cfg, int count) {
  const RetractionKind map = cfg.integrator.map;
  if (!cfg.model.loads.empty() || cfg.model.start_motion || cfg.model.end_motion)
    linearise(cfg.model, map, cfg.model.reference.poses);  // throws: says why
  StaticOptions so = cfg.statics;
  so.map = map;
  const StaticResult eq = solve_static(cfg.model, so, cfg.initial.poses);
  if (!eq.converged) throw ModesFailure("no static equilibrium to linearise about: " + eq.message);
  ModesResult result = compute_modes(cfg.model, map, eq.poses, count);
  if (result.unstable_modes > 0)
    throw ModesFailure("the equilibrium is unstable: " + std::to_string(result.unstable_modes) +
                       " negative stiffness eigenvalue(s)");
  return result;
}

}  // namespace liebeam
