#pragma once
// A stiff steel wire at audio rate
// [docs/validation.md, "Reference problems: Steel wire"]: ρ = 7850, E = 2e11,
// ν = 0.3, radius 0.5 mm, length 0.6 m, pinned–pinned, stretched by α
// (initial poses r = (1+α)X, R = I; reference = the unstretched straight
// wire), plucked by a transverse velocity v_y = v₀ sin(πX/L).

#include <cmath>
#include <numbers>

#include "liebeam/beam_model.hpp"

namespace liebeam::testing {

struct SteelWire {
  BeamModel model;
  InitialConditions initial;
  double alpha = 0, length = 0;
  Section section;
  Material material;

  /// Lowest transverse frequency [Hz] of the linearised Reissner string
  /// (docs/validation.md, "Reference problems: Strings": smaller root of
  /// (κGAk² − ρAω²)(EIk² + (1+α)K_s − ρIω²) − K_s²k² = 0, K_s = A[(1+α)κG − αE]).
  double linear_frequency(int n = 1) const {
    const double A = section.area, I = section.I2, E = material.young, G = material.shear;
    const double kappa = material.shear_coefficient, rho = material.density;
    const double k = n * std::numbers::pi / length;
    const double Ks = A * ((1 + alpha) * kappa * G - alpha * E);
    const double a1 = kappa * G * A * k * k, b1 = E * I * k * k + (1 + alpha) * Ks;
    const double qa = rho * A * rho * I, qb = a1 * rho * I + b1 * rho * A, qc = a1 * b1 - Ks * Ks * k * k;
    const double omega2 = 2 * qc / (qb + std::sqrt(qb * qb - 4 * qa * qc));
    return std::sqrt(omega2) / (2 * std::numbers::pi);
  }
};

inline SteelWire steel_wire(int elements = 8, double alpha = 4e-3, double v0 = 0.1) {
  SteelWire w;
  w.alpha = alpha;
  w.length = 0.6;
  w.section = Section::circle(0.5e-3);
  w.material = Material::from_poisson(7850, 2e11, 0.3);
  w.model.reference = ReferenceShape::straight(Vector3::Zero(), Vector3::UnitX(), w.length, elements);
  w.model.properties = BeamProperties::from_section(w.section, w.material);
  w.model.start = w.model.end = Support::kPinned;
  for (const Se3& G : w.model.reference.poses) {
    w.initial.poses.push_back(Se3(Matrix3::Identity(), (1 + alpha) * G.r));
    Vector6 xi = Vector6::Zero();
    xi[4] = v0 * std::sin(std::numbers::pi * G.r.x() / w.length);
    w.initial.body_twists.push_back(xi);
  }
  return w;
}

}  // namespace liebeam::testing
