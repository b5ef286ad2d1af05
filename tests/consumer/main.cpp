// A downstream program built against the installed liebeam package (see
// CMakeLists.txt beside it). It integrates a free, straight steel rod thrown
// with a uniform velocity (plus a spin, so that the solves do some work) and
// checks that the discrete linear momentum map is unchanged to 1e-12 relative
// [docs/design.md §2]. Exit code 0 on success, 1 on a violated check, 2 on an
// exception.

#include <cmath>
#include <cstdio>
#include <exception>
#include <memory>

#include "liebeam/beam_model.hpp"
#include "liebeam/integrator.hpp"
#include "liebeam/version.hpp"

namespace {

constexpr double kRelTol = 1e-12;
constexpr int kSteps = 50;

liebeam::BeamModel straight_rod(int elements) {
  liebeam::BeamModel model;
  model.reference = liebeam::ReferenceShape::straight(
      liebeam::Vector3::Zero(), liebeam::Vector3::UnitX(), /*length=*/1.0, elements);
  model.properties = liebeam::BeamProperties::from_section(
      liebeam::Section::circle(0.005),
      liebeam::Material::from_poisson(/*density=*/7850, /*young=*/2.0e11, /*poisson=*/0.3));
  model.start = liebeam::Support::kFree;
  model.end = liebeam::Support::kFree;
  return model;
}

int run() {
  std::printf("liebeam %s consumer\n", LIEBEAM_VERSION_STRING);
  const liebeam::BeamModel model = straight_rod(8);

  liebeam::InitialConditions initial;
  initial.velocity = liebeam::Vector3(0.3, -0.2, 0.5);
  initial.angular_velocity = liebeam::Vector3(0.0, 2.0, -1.0);

  liebeam::IntegratorOptions options;
  options.scheme = liebeam::Scheme::kExplicit;
  options.map = liebeam::RetractionKind::kCayley;
  options.dt = 0.5 * liebeam::stable_time_step(model);

  const std::unique_ptr<liebeam::Integrator> integrator =
      liebeam::make_integrator(model, initial, options);

  // The discrete momentum map is defined from the first step on (it involves
  // ξ^j and g^{j+1}); take the reference after it.
  integrator->step();
  const liebeam::Vector3 p0 = integrator->diagnostics().momentum.tail<3>();
  double worst = 0;
  for (int j = 1; j < kSteps; ++j) {
    integrator->step();
    const liebeam::Vector3 p = integrator->diagnostics().momentum.tail<3>();
    worst = std::fmax(worst, (p - p0).norm() / p0.norm());
  }
  std::printf("%d steps of dt = %.3e s; |p0| = %.6e kg m/s; max relative change %.2e\n",
              kSteps, options.dt, p0.norm(), worst);
  if (!(p0.norm() > 0) || !(worst <= kRelTol)) {
    std::fprintf(stderr, "FAIL: linear momentum changed by %.3e relative (tolerance %.0e)\n",
                 worst, kRelTol);
    return 1;
  }
  return 0;
}

}  // namespace

int main() {
  try {
    return run();
  } catch (const std::exception& e) {
    std::fprintf(stderr, "FAIL: %s\n", e.what());
    return 2;
  }
}
