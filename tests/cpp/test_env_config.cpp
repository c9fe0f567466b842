#include "armada/env/env_config.hpp"

#include <gtest/gtest.h>

#include <stdexcept>

using namespace armada;

TEST(EnvConfig, DefaultYamlEqualsTheStructDefaults) {
  const EnvConfig file = EnvConfig::from_yaml_file(std::string(ARMADA_SOURCE_DIR) + "/configs/env/default.yaml");
  EXPECT_EQ(file.to_yaml(), EnvConfig{}.to_yaml());
  EXPECT_EQ(file.substeps, 12);
  EXPECT_DOUBLE_EQ(file.substeps * file.substep_dt, 0.05);
  EXPECT_DOUBLE_EQ(file.kp, 0.02);
  EXPECT_EQ(file.max_steps, 500);
}

TEST(EnvConfig, CurriculumYamlHoldsThePapersTwentyTwoLevels) {
  const EnvConfig c = EnvConfig::from_yaml_file(std::string(ARMADA_SOURCE_DIR) + "/configs/env/curriculum.yaml");
  ASSERT_TRUE(c.curriculum.enabled);
  ASSERT_EQ(c.curriculum.levels.size(), 22u);
  EXPECT_DOUBLE_EQ(c.curriculum.levels.front().position_tolerance, 0.10);
  EXPECT_DOUBLE_EQ(c.curriculum.levels.front().orientation_tolerance, 0.20);
  EXPECT_DOUBLE_EQ(c.curriculum.levels[3].position_tolerance, 0.04);
  EXPECT_DOUBLE_EQ(c.curriculum.levels.back().position_tolerance, 0.01);
  EXPECT_DOUBLE_EQ(c.curriculum.levels.back().orientation_tolerance, 0.05);
  EXPECT_DOUBLE_EQ(c.curriculum.graduation_success, 0.7);
  EXPECT_EQ(c.curriculum.window, 100);
}

TEST(EnvConfig, ToYamlRoundTrips) {
  EnvConfig c;
  c.kp = 0.05;
  c.max_steps = 7;
  c.collision_backend = "fcl";
  c.curriculum.enabled = true;
  c.curriculum.levels = {{0.1, 0.2}, {0.05, 0.1}};
  const EnvConfig back = EnvConfig::from_yaml_string(c.to_yaml());
  EXPECT_EQ(back.to_yaml(), c.to_yaml());
  EXPECT_EQ(back.curriculum.levels.size(), 2u);
}

TEST(EnvConfig, LeftOutKeysKeepDefaults) {
  const EnvConfig c = EnvConfig::from_yaml_string("max_steps: 50\n");
  EXPECT_EQ(c.max_steps, 50);
  EXPECT_EQ(c.substeps, 12);
  EXPECT_EQ(EnvConfig::from_yaml_string("").to_yaml(), EnvConfig{}.to_yaml());
}

TEST(EnvConfig, BadInputIsRejectedWithTheKeyNamed) {
  auto message = [](const std::string& yaml) {
    try {
      EnvConfig::from_yaml_string(yaml);
    } catch (const std::invalid_argument& e) {
      return std::string(e.what());
    }
    return std::string("no error");
  };
  EXPECT_NE(message("max_step: 3").find("unknown key 'max_step'"), std::string::npos);
  EXPECT_NE(message("kp: fast").find("kp"), std::string::npos);
  EXPECT_NE(message("kp: 2").find("kp"), std::string::npos);
  EXPECT_NE(message("substeps: 0").find("substeps"), std::string::npos);
  EXPECT_NE(message("observation_radius: -0.5").find("observation_radius"), std::string::npos);
  EXPECT_EQ(message("observation_radius: 0"), "no error");  // each arm observes itself alone
  EXPECT_NE(message("collision_backend: ode").find("collision_backend"), std::string::npos);
  EXPECT_NE(message("curriculum: {enabled: true}").find("levels"), std::string::npos);
  EXPECT_NE(message("curriculum: {levels: [[0.1]]}").find("level"), std::string::npos);
  EXPECT_NE(message("[1, 2]").find("mapping"), std::string::npos);
  EXPECT_THROW(EnvConfig::from_yaml_file("/nonexistent/env.yaml"), std::invalid_argument);
}
