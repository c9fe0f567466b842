#include "armada/learn/features.hpp"

#include <cmath>
#include <cstring>
#include <stdexcept>

#include "armada/env/observation.hpp"

namespace armada::features {

namespace {

struct Named {
  std::uint32_t bit;
  const char* name;
  int size;
};
constexpr Named kFeatures[] = {{kRelativeTarget, "relative_target", 6}, {kJointSinCos, "joint_sincos", 12}};

// Rotation vector of a * b^-1 for unit quaternions (x, y, z, w), the shorter way round.
void rotation_error(const float* a, const float* b, float* out) {
  const double ax = a[0], ay = a[1], az = a[2], aw = a[3];
  const double bx = -b[0], by = -b[1], bz = -b[2], bw = b[3];  // conjugate of b
  double x = aw * bx + ax * bw + ay * bz - az * by;
  double y = aw * by - ax * bz + ay * bw + az * bx;
  double z = aw * bz + ax * by - ay * bx + az * bw;
  double w = aw * bw - ax * bx - ay * by - az * bz;
  if (w < 0) x = -x, y = -y, z = -z, w = -w;
  const double s = std::sqrt(x * x + y * y + z * z);
  // angle / sin(angle / 2) with angle = 2 atan2(s, w); its limit at s -> 0 is 2 / w (2 for a unit
  // quaternion, 0 for the zero quaternion of padding, where w = 0 too).
  const double k = s > 1e-12 ? 2.0 * std::atan2(s, w) / s : (w > 0 ? 2.0 / w : 0.0);
  out[0] = static_cast<float>(k * x);
  out[1] = static_cast<float>(k * y);
  out[2] = static_cast<float>(k * z);
}

}  // namespace

int extra_size(std::uint32_t flags) {
  if (flags & ~kAll) throw std::invalid_argument("features: undefined feature bits " + std::to_string(flags & ~kAll));
  int n = 0;
  for (const auto& f : kFeatures) n += (flags & f.bit) ? f.size : 0;
  return n;
}

void compute(const float* e, std::uint32_t flags, float* extra) {
  if (flags & kRelativeTarget) {
    const float* ee = e + obs::kEndEffector;
    const float* target = e + obs::kTarget;
    for (int k = 0; k < 3; ++k) extra[k] = 10.0f * (target[k] - ee[k]);
    rotation_error(target + 3, ee + 3, extra + 3);
    for (int k = 3; k < 6; ++k) extra[k] *= 10.0f;
    extra += 6;
  }
  if (flags & kJointSinCos) {
    // Padding (an all-zero element, told by its zero end-effector quaternion) gives zeros, not
    // cos 0 = 1.
    const float* quat = e + obs::kEndEffector + 3;
    const bool pad = quat[0] == 0.0f && quat[1] == 0.0f && quat[2] == 0.0f && quat[3] == 0.0f;
    for (int k = 0; k < 6; ++k) {
      const float q = e[obs::kJoints + k];
      extra[k] = pad ? 0.0f : std::sin(q);
      extra[6 + k] = pad ? 0.0f : std::cos(q);
    }
  }
}

void augment(const float* elements, long n, int element_size, std::uint32_t flags, float* out) {
  if (element_size < obs::kElementSize) throw std::invalid_argument("features: elements must hold 107 floats");
  const int extra = extra_size(flags), stride = element_size + extra;
  for (long i = 0; i < n; ++i) {
    const float* e = elements + i * element_size;
    float* o = out + i * stride;
    std::memcpy(o, e, sizeof(float) * element_size);
    compute(e, flags, o + element_size);
  }
}

std::uint32_t parse(const std::vector<std::string>& list) {
  std::uint32_t flags = 0;
  for (const auto& name : list) {
    bool found = false;
    for (const auto& f : kFeatures) {
      if (name == f.name) flags |= f.bit, found = true;
    }
    if (!found) {
      std::string valid;
      for (const auto& f : kFeatures) valid += std::string(valid.empty() ? "" : ", ") + f.name;
      throw std::invalid_argument("unknown input feature '" + name + "': expected one of " + valid);
    }
  }
  return flags;
}

std::vector<std::string> names(std::uint32_t flags) {
  std::vector<std::string> out;
  for (const auto& f : kFeatures) {
    if (flags & f.bit) out.emplace_back(f.name);
  }
  return out;
}

}  // namespace armada::features
