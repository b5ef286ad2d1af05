#include "liebeam/beam_model.hpp"

#include <cmath>
#include <numbers>
#include <sstream>
#include <stdexcept>

namespace liebeam {
namespace {

[[noreturn]] void fail(const std::string& m) { throw std::invalid_argument(m); }

void require_positive(const char* name, double v) {
  if (!(std::isfinite(v) && v > 0)) {
    std::ostringstream os;
    os << name << " = " << v << " violates " << name << " > 0";
    fail(os.str());
  }
}

void require_finite(const char* name, const Vector3& v) {
  if (!v.allFinite()) fail(std::string(name) + " must be finite");
}

}  // namespace

Section Section::circle(double radius) {
  require_positive("radius", radius);
  const double r2 = radius * radius, pi = std::numbers::pi;
  Section s;
  s.area = pi * r2;
  s.I2 = s.I3 = pi * r2 * r2 / 4;
  s.polar_moment = s.torsion_constant = pi * r2 * r2 / 2;
  return s;
}

Section Section::rectangle(double width, double height) {
  require_positive("width", width);
  require_positive("height", height);
  Section s;
  s.area = width * height;
  s.I2 = width * height * height * height / 12;
  s.I3 = height * width * width * width / 12;
  s.polar_moment = s.I2 + s.I3;
  const double a = std::max(width, height), c = std::min(width, height);
  const double q = c / a;
  s.torsion_constant = a * c * c * c * (1.0 / 3 - 0.21 * q * (1 - q * q * q * q / 12));
  return s;
}

Section Section::explicit_values(double area, double I2, double I3,
                                 std::optional<double> torsion_constant) {
  require_positive("area", area);
  require_positive("I2", I2);
  require_positive("I3", I3);
  Section s;
  s.area = area;
  s.I2 = I2;
  s.I3 = I3;
  s.polar_moment = I2 + I3;
  s.torsion_constant = torsion_constant.value_or(I2 + I3);
  require_positive("torsion_constant", s.torsion_constant);
  return s;
}

Material Material::from_poisson(double density, double young, double poisson,
                                double shear_coefficient) {
  // ν = 0.5 (incompressible, G = E/3) is admissible: the beam uses E and G
  // only, never the bulk modulus E/(3(1 − 2ν)).
  if (!(poisson > -1 && poisson <= 0.5)) {
    std::ostringstream os;
    os << "poisson = " << poisson << " violates -1 < poisson ≤ 0.5";
    fail(os.str());
  }
  return Material{density, young, young / (2 * (1 + poisson)), shear_coefficient};
}

BeamProperties BeamProperties::from_section(const Section& s, const Material& m) {
  require_positive("density", m.density);
  require_positive("young", m.young);
  require_positive("shear_modulus", m.shear);
  require_positive("shear_coefficient", m.shear_coefficient);
  BeamProperties p;
  const double kGA = m.shear_coefficient * m.shear * s.area;
  p.stiffness << m.shear * s.torsion_constant, m.young * s.I2, m.young * s.I3,
      m.young * s.area, kGA, kGA;
  p.inertia << m.density * s.polar_moment, m.density * s.I2, m.density * s.I3,
      m.density * s.area, m.density * s.area, m.density * s.area;
  p.validate();
  return p;
}

BeamProperties BeamProperties::from_constants(double EA, double GA2, double GA3, double GJ,
                                              double EI2, double EI3, double rhoA,
                                              const Vector3& rhoJ) {
  BeamProperties p;
  p.stiffness << GJ, EI2, EI3, EA, GA2, GA3;
  p.inertia << rhoJ, rhoA, rhoA, rhoA;
  p.validate();
  return p;
}

void BeamProperties::validate() const {
  static const char* kStiff[] = {"GJ", "EI2", "EI3", "EA", "GA2", "GA3"};
  static const char* kInert[] = {"rhoJ[0]", "rhoJ[1]", "rhoJ[2]", "rhoA", "rhoA", "rhoA"};
  for (int i = 0; i < 6; ++i) {
    require_positive(kStiff[i], stiffness[i]);
    require_positive(kInert[i], inertia[i]);
  }
}

const char* to_string(Support s) {
  switch (s) {
    case Support::kFree: return "free";
    case Support::kPinned: return "pinned";
    case Support::kClamped: return "clamped";
  }
  return "?";
}

bool parse_support(const std::string& s, Support* out) {
  if (s == "free") *out = Support::kFree;
  else if (s == "pinned") *out = Support::kPinned;
  else if (s == "clamped") *out = Support::kClamped;
  else return false;
  return true;
}

namespace {
/// The smallest rotation taking E1 to the unit vector d.
/// R = I + K + K²/(1 + c), K = (E₁ × d)^, c = E₁·d, for c ≥ 0; for c < 0 a
/// half turn about E₃ first (E₁ → −E₁), then the same formula from −E₁, so
/// that 1 + c never nears 0.
Matrix3 rotation_from_e1(const Vector3& d) {
  const bool flip = d.x() < 0;
  const Vector3 from = flip ? Vector3(-Vector3::UnitX()) : Vector3(Vector3::UnitX());
  const Matrix3 K = hat3<double>(Vector3(from.cross(d)));
  const Matrix3 R = Matrix3::Identity() + K + K * K / (1 + from.dot(d));
  return flip ? Matrix3(R * Vector3(-1, -1, 1).asDiagonal()) : R;
}
}  // namespace

ReferenceShape ReferenceShape::straight(const Vector3& origin, const Vector3& direction,
                                        double length, int elements) {
  require_finite("origin", origin);
  require_finite("direction", direction);
  require_positive("length", length);
  if (elements < 1) fail("elements = " + std::to_string(elements) + " violates elements >= 1");
  if (!(direction.norm() > 0)) fail("direction must be a non-zero vector");
  const Vector3 d = direction.normalized();
  const Matrix3 R = rotation_from_e1(d);
  ReferenceShape s;
  for (int a = 0; a <= elements; ++a)
    s.poses.emplace_back(R, origin + (length * a / elements) * d);
  s.element_lengths.assign(elements, length / elements);
  return s;
}

ReferenceShape ReferenceShape::arc(const Vector3& origin, const Vector3& tangent,
                                   const Vector3& toward_center, double radius, double angle,
                                   int elements) {
  require_finite("origin", origin);
  require_finite("tangent", tangent);
  require_finite("toward_center", toward_center);
  require_positive("radius", radius);
  require_positive("angle", angle);
  if (elements < 1) fail("elements = " + std::to_string(elements) + " violates elements >= 1");
  if (!(tangent.norm() > 0)) fail("tangent must be a non-zero vector");
  const Vector3 t = tangent.normalized();
  const Vector3 n_raw = toward_center - toward_center.dot(t) * t;
  if (!(n_raw.norm() > 1e-12 * toward_center.norm()) || !(toward_center.norm() > 0))
    fail("toward_center must not be parallel to the tangent");
  const Vector3 n = n_raw.normalized();
  const Vector3 b = t.cross(n);
  ReferenceShape s;
  for (int a = 0; a <= elements; ++a) {
    const double phi = angle * a / elements;
    const Vector3 ta = std::cos(phi) * t + std::sin(phi) * n;
    const Vector3 na = -std::sin(phi) * t + std::cos(phi) * n;
    Matrix3 R;
    R << ta, na, b;
    s.poses.emplace_back(R, origin + radius * std::sin(phi) * t + radius * (1 - std::cos(phi)) * n);
  }
  s.element_lengths.assign(elements, radius * angle / elements);
  return s;
}

ReferenceShape ReferenceShape::from_poses(std::vector<Se3> poses,
                                          std::vector<double> element_lengths) {
  ReferenceShape s;
  s.poses = std::move(poses);
  if (element_lengths.empty()) {
    for (std::size_t a = 0; a + 1 < s.poses.size(); ++a)
      element_lengths.push_back((s.poses[a + 1].r - s.poses[a].r).norm());
  }
  s.element_lengths = std::move(element_lengths);
  s.validate();
  return s;
}

double ReferenceShape::length() const {
  double L = 0;
  for (double l : element_lengths) L += l;
  return L;
}

void ReferenceShape::validate() const {
  if (element_lengths.size() < 1) fail("a beam needs at least 1 element (2 nodes)");
  if (poses.size() != element_lengths.size() + 1)
    fail("reference shape has " + std::to_string(poses.size()) + " poses for " +
         std::to_string(element_lengths.size()) + " elements (needs elements + 1)");
  for (std::size_t e = 0; e < element_lengths.size(); ++e) {
    if (!(std::isfinite(element_lengths[e]) && element_lengths[e] > 0))
      fail("element " + std::to_string(e) + " has length " + std::to_string(element_lengths[e]) +
           " (must be > 0; coincident nodes?)");
  }
  for (std::size_t a = 0; a < poses.size(); ++a) {
    if (!poses[a].R.allFinite() || !poses[a].r.allFinite())
      fail("node " + std::to_string(a) + " pose is not finite");
    if (orthonormality_error(poses[a].R) > 1e-10 || poses[a].R.determinant() < 0)
      fail("node " + std::to_string(a) + " rotation is not a rotation matrix");
  }
}

double BeamModel::node_length(int a) const {
  const auto& l = reference.element_lengths;
  const int N = elements();
  return 0.5 * ((a > 0 ? l[a - 1] : 0.0) + (a < N ? l[a] : 0.0));
}

Support BeamModel::support(int node) const {
  if (node == 0) return start;
  if (node == elements()) return end;
  return Support::kFree;
}

void Damping::validate() const {
  static const char* names[] = {"torsion", "bending2", "bending3", "axial", "shear2", "shear3"};
  for (int i = 0; i < 6; ++i)
    if (!(std::isfinite(kelvin_voigt[i]) && kelvin_voigt[i] >= 0))
      fail("damping.kelvin_voigt[" + std::to_string(i) + "] (" + names[i] + ") = " +
           std::to_string(kelvin_voigt[i]) + " violates >= 0");
  if (!(std::isfinite(mass_proportional) && mass_proportional >= 0))
    fail("damping.mass_proportional = " + std::to_string(mass_proportional) + " violates >= 0");
}

Se3 EndMotion::pose(const Se3& initial, double t) const {
  const Matrix3 Q = so3_exp<double>(Vector3(rotation_profile(t) * rotation));
  return Se3(Q * initial.R, initial.r + displacement_profile(t) * displacement);
}

void EndMotion::validate() const {
  if (!displacement.allFinite()) fail("motion displacement must be finite");
  if (!rotation.allFinite()) fail("motion rotation must be finite");
  try {
    displacement_profile.validate();
    rotation_profile.validate();
  } catch (const std::invalid_argument& e) {
    fail(std::string("motion profile: ") + e.what());
  }
}

const EndMotion* BeamModel::motion(int node) const {
  if (node == 0 && start_motion) return &*start_motion;
  if (node == elements() && end_motion) return &*end_motion;
  return nullptr;
}

void BeamModel::validate() const {
  reference.validate();
  properties.validate();
  damping.validate();
  auto check_motion = [&](const std::optional<EndMotion>& m, Support s, const char* end) {
    if (!m) return;
    if (s == Support::kFree)
      fail(std::string("prescribed motion of the ") + end + " needs it pinned or clamped");
    if (s == Support::kPinned && !m->rotation.isZero())
      fail(std::string("a pinned ") + end + " cannot have a prescribed rotation (clamp it)");
    m->validate();
  };
  check_motion(start_motion, start, "start");
  check_motion(end_motion, end, "end");
  for (std::size_t i = 0; i < loads.size(); ++i) {
    const Load& l = loads[i];
    const std::string name = "loads[" + std::to_string(i) + "]";
    if (!l.vector.allFinite()) fail(name + ".vector must be finite");
    if ((l.kind == Load::Kind::kForce || l.kind == Load::Kind::kMoment) && (l.node < -1 || l.node > elements()))
      fail(name + ".node = " + std::to_string(l.node) + " violates 0 <= node <= " +
           std::to_string(elements()));
    try {
      l.profile.validate();
    } catch (const std::invalid_argument& e) {
      fail(name + ": " + e.what());
    }
  }
}

std::vector<Se3> initial_poses(const BeamModel& model, const std::vector<Se3>& given) {
  std::vector<Se3> g = given.empty() ? model.reference.poses : given;
  if (static_cast<int>(g.size()) != model.nodes())
    fail("initial poses has " + std::to_string(g.size()) + " entries for " +
         std::to_string(model.nodes()) + " nodes");
  for (const Se3& p : g)
    if (!p.R.allFinite() || !p.r.allFinite() || orthonormality_error(p.R) > 1e-10)
      fail("initial poses must be finite rigid motions");
  return g;
}

std::vector<Vector6> InitialConditions::twists(const std::vector<Se3>& poses) const {
  if (!body_twists.empty()) {
    if (body_twists.size() != poses.size())
      fail("initial twists has " + std::to_string(body_twists.size()) + " entries for " +
           std::to_string(poses.size()) + " nodes");
    for (const auto& t : body_twists)
      if (!t.allFinite()) fail("initial twists must be finite");
    return body_twists;
  }
  if (!velocity.allFinite()) fail("initial velocity must be finite");
  if (!angular_velocity.allFinite()) fail("initial angular_velocity must be finite");
  std::vector<Vector6> xi;
  xi.reserve(poses.size());
  for (const Se3& g : poses)
    xi.push_back(twist<double>(g.R.transpose() * angular_velocity, g.R.transpose() * velocity));
  return xi;
}

}  // namespace liebeam
