/// @file config_models.cpp
/// The model-level objects a SimulationConfig builds (config.hpp):
/// the nonlinear string and the modal basis of a [string] config.

#include <stdexcept>

#include "liebeam/config.hpp"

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

}  // namespace liebeam
