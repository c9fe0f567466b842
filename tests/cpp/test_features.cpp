#include "armada/learn/features.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <random>
#include <stdexcept>
#include <vector>

#include "armada/env/observation.hpp"
#include "armada/learn/policy.hpp"

using namespace armada;

namespace {

// A 107-float element with random joints, end-effector and target poses (unit quaternions with
// w >= 0) and link positions.
std::vector<float> random_element(std::mt19937& rng) {
  std::uniform_real_distribution<float> u(-1, 1);
  std::vector<float> e(obs::kElementSize);
  for (float& v : e) v = u(rng);
  for (int off : {obs::kEndEffectorPrev, obs::kEndEffector, obs::kTargetPrev, obs::kTarget, obs::kBase}) {
    float* q = e.data() + off + 3;
    const float n = std::sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]);
    const float s = q[3] < 0 ? -1.0f : 1.0f;
    for (int k = 0; k < 4; ++k) q[k] *= s / n;
  }
  return e;
}

}  // namespace

TEST(Features, SizesNamesAndBadInput) {
  EXPECT_EQ(features::extra_size(0), 0);
  EXPECT_EQ(features::extra_size(features::kRelativeTarget), 6);
  EXPECT_EQ(features::extra_size(features::kJointSinCos), 12);
  EXPECT_EQ(features::extra_size(features::kAll), 18);
  EXPECT_THROW(features::extra_size(1u << 7), std::invalid_argument);
  EXPECT_EQ(features::parse({"joint_sincos", "relative_target"}), features::kAll);
  EXPECT_EQ(features::names(features::kAll), (std::vector<std::string>{"relative_target", "joint_sincos"}));
  try {
    features::parse({"relative_goal"});
    FAIL() << "expected an unknown name to throw";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("relative_target"), std::string::npos) << e.what();
  }
}

TEST(Features, RelativeTargetIsTheScaledPositionAndRotationError) {
  std::mt19937 rng(5);
  std::vector<float> e = random_element(rng);
  // Target = end effector moved by (1, -2, 3) cm and turned 0.3 rad about z (in the base frame).
  const float* ee = e.data() + obs::kEndEffector;
  float* target = e.data() + obs::kTarget;
  const float d[3] = {0.01f, -0.02f, 0.03f};
  for (int k = 0; k < 3; ++k) target[k] = ee[k] + d[k];
  const double h = 0.15, cz = std::cos(h), sz = std::sin(h);  // r = (0, 0, sin h, cos h)
  const double x = ee[3], y = ee[4], z = ee[5], w = ee[6];
  double qx = cz * x - sz * y, qy = cz * y + sz * x, qz = cz * z + sz * w, qw = cz * w - sz * z;  // r * ee
  if (qw < 0) qx = -qx, qy = -qy, qz = -qz, qw = -qw;
  target[3] = static_cast<float>(qx), target[4] = static_cast<float>(qy), target[5] = static_cast<float>(qz);
  target[6] = static_cast<float>(qw);
  float out[6];
  features::compute(e.data(), features::kRelativeTarget, out);
  for (int k = 0; k < 3; ++k) EXPECT_NEAR(out[k], 10.0f * d[k], 1e-5f);
  EXPECT_NEAR(out[3], 0.0f, 1e-4f);
  EXPECT_NEAR(out[4], 0.0f, 1e-4f);
  EXPECT_NEAR(out[5], 3.0f, 1e-4f);  // 0.3 rad x 10
  // At the target both parts vanish; the quaternion's sign does not matter.
  for (int k = 0; k < 7; ++k) target[k] = ee[k];
  for (int k = 3; k < 7; ++k) target[k] = -target[k];
  features::compute(e.data(), features::kRelativeTarget, out);
  for (float v : out) EXPECT_NEAR(v, 0.0f, 1e-5f);
}

TEST(Features, JointSinCosAndPaddingGivesZeros) {
  std::mt19937 rng(6);
  std::vector<float> e = random_element(rng);
  float out[18];
  features::compute(e.data(), features::kAll, out);
  for (int k = 0; k < 6; ++k) {
    EXPECT_NEAR(out[6 + k], std::sin(e[obs::kJoints + k]), 1e-6f);
    EXPECT_NEAR(out[12 + k], std::cos(e[obs::kJoints + k]), 1e-6f);
  }
  const std::vector<float> pad(obs::kElementSize, 0.0f);
  features::compute(pad.data(), features::kAll, out);
  for (float v : out) EXPECT_EQ(v, 0.0f);
}

TEST(Features, PolicyWithFeaturesEqualsTheRawPolicyOnAugmentedElements) {
  // The same weights, once reading 107-float elements with features and once reading elements
  // augmented beforehand: the forward passes must agree exactly.
  const PolicyWeights w = PolicyWeights::random(24, {16}, 7, features::kAll);
  ASSERT_EQ(w.input_size, 107 + 18);
  ASSERT_EQ(w.element_size(), 107);
  PolicyWeights raw = w;
  raw.features = 0;
  Policy with(w), without(raw);
  EXPECT_EQ(with.element_size(), 107);
  EXPECT_EQ(without.element_size(), 125);
  const int count = 4, S = 3;
  std::mt19937 rng(8);
  std::vector<float> obs(static_cast<size_t>(count) * S * 107, 0.0f);
  const std::vector<std::int32_t> len{3, 1, 0, 2};
  for (int a = 0; a < count; ++a) {
    for (int t = 0; t < len[a]; ++t) {
      const std::vector<float> e = random_element(rng);
      std::copy(e.begin(), e.end(), obs.begin() + (static_cast<long>(a) * S + t) * 107);
    }
  }
  std::vector<float> augmented(static_cast<size_t>(count) * S * 125);
  features::augment(obs.data(), count * S, 107, features::kAll, augmented.data());
  std::vector<float> a(count * 12), b(count * 12);
  with.forward(obs.data(), len.data(), count, S, a.data());
  without.forward(augmented.data(), len.data(), count, S, b.data());
  for (int k = 0; k < count * 12; ++k) EXPECT_EQ(a[k], b[k]) << k;
  // The features are really there: the tail of every augmented element is not padding.
  for (int k = 0; k < 18; ++k) EXPECT_EQ(augmented[107 + k] != 0.0f, true) << k;

  const std::string path = ::testing::TempDir() + "/armada_features_policy.policy";
  save_policy_weights(w, path);
  const PolicyWeights back = load_policy_weights(path);
  EXPECT_EQ(back.features, features::kAll);
  EXPECT_EQ(back.input_size, 125);
  std::remove(path.c_str());
  PolicyWeights bad = w;
  bad.features = 1u << 9;
  EXPECT_THROW(Policy{bad}, std::invalid_argument);
  bad = w;
  bad.input_size = 100;  // too narrow for 107 + 18
  bad.weight_ih.resize(4 * 24, 100);
  EXPECT_THROW(Policy{bad}, std::invalid_argument);
}
