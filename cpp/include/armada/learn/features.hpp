// Input features that the policy and Q networks derive from the 107-float observation element
// (env/observation.hpp) before their LSTM. They add nothing the element does not hold; they make
// the quantities that decide precision explicit, so the network need not learn to compute them.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

namespace armada::features {

/// The target relative to the end effector at time t, in the observing arm's base frame, scaled
/// by 10 (1 cm reads 0.1): the position difference target - ee (3 floats), then the rotation
/// vector of target * ee^-1 (3 floats, rad).
inline constexpr std::uint32_t kRelativeTarget = 1u << 0;
/// sin and cos of the joint positions at time t (6 + 6 floats).
inline constexpr std::uint32_t kJointSinCos = 1u << 1;
/// Every feature bit defined.
inline constexpr std::uint32_t kAll = kRelativeTarget | kJointSinCos;

/// Floats the features `flags` append to each element (0 for none). Throws
/// std::invalid_argument for an undefined bit.
int extra_size(std::uint32_t flags);
/// Writes the features `flags` of one 107-float element to extra[0, extra_size(flags)), in bit
/// order. A zero element (padding) gives zero features.
void compute(const float* element, std::uint32_t flags, float* extra);
/// Writes n elements of `element_size` floats (>= 107) to `out`, each followed by its features:
/// out holds n * (element_size + extra_size(flags)) floats.
void augment(const float* elements, long n, int element_size, std::uint32_t flags, float* out);

/// Flags from feature names ("relative_target", "joint_sincos"); throws std::invalid_argument
/// naming the valid ones for an unknown name.
std::uint32_t parse(const std::vector<std::string>& names);
/// The names of the bits set in `flags`, in bit order.
std::vector<std::string> names(std::uint32_t flags);

}  // namespace armada::features
