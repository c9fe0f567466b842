#include "armada/env/env_config.hpp"

#include <algorithm>

#include "armada/collision/collision_checker.hpp"

#include <yaml-cpp/yaml.h>

#include <cmath>
#include <fstream>
#include <functional>
#include <set>
#include <sstream>
#include <stdexcept>

namespace armada {

namespace {

[[noreturn]] void fail(const std::string& what) { throw std::invalid_argument("env config: " + what); }

// Visits every scalar field of EnvConfig once, with its YAML key: one list serves reading,
// writing and the unknown-key check.
template <typename Config, typename Visitor>
void visit_fields(Config& c, Visitor&& v) {
  v("substeps", c.substeps);
  v("substep_dt", c.substep_dt);
  v("kp", c.kp);
  v("action_limit", c.action_limit);
  v("max_steps", c.max_steps);
  v("collision_penalty", c.collision_penalty);
  v("reach_reward", c.reach_reward);
  v("team_reward", c.team_reward);
  v("position_tolerance", c.position_tolerance);
  v("orientation_tolerance", c.orientation_tolerance);
  v("observation_radius", c.observation_radius);
  v("collision_backend", c.collision_backend);
}

template <typename T>
void read_scalar(const YAML::Node& node, const std::string& key, T& value) {
  try {
    value = node.as<T>();
  } catch (const YAML::Exception&) {
    fail("expected " + key + " to be a " + (std::is_same_v<T, int> ? "whole number" :
                                            std::is_same_v<T, bool> ? "boolean" :
                                            std::is_same_v<T, double> ? "number" : "string"));
  }
}

void check_keys(const YAML::Node& map, const std::set<std::string>& known, const std::string& where) {
  for (const auto& kv : map) {
    const std::string key = kv.first.as<std::string>();
    if (!known.count(key)) {
      std::string list;
      for (const auto& k : known) list += (list.empty() ? "" : ", ") + k;
      fail("unknown key '" + key + "' in " + where + " (expected one of: " + list + ")");
    }
  }
}

}  // namespace

EnvConfig EnvConfig::from_yaml_string(const std::string& text) {
  YAML::Node root;
  try {
    root = YAML::Load(text);
  } catch (const YAML::Exception& e) {
    fail(std::string("invalid YAML: ") + e.what());
  }
  EnvConfig c;
  if (root.IsNull()) return c;
  if (!root.IsMap()) fail("expected a mapping at the top level");
  std::set<std::string> known{"curriculum"};
  visit_fields(c, [&](const char* key, auto& value) {
    known.insert(key);
    if (const YAML::Node n = root[key]) read_scalar(n, key, value);
  });
  check_keys(root, known, "the env config");
  if (const YAML::Node cur = root["curriculum"]) {
    if (!cur.IsMap()) fail("expected curriculum to be a mapping");
    check_keys(cur, {"enabled", "levels", "graduation_success", "window"}, "curriculum");
    if (cur["enabled"]) read_scalar(cur["enabled"], "curriculum.enabled", c.curriculum.enabled);
    if (cur["graduation_success"]) {
      read_scalar(cur["graduation_success"], "curriculum.graduation_success", c.curriculum.graduation_success);
    }
    if (cur["window"]) read_scalar(cur["window"], "curriculum.window", c.curriculum.window);
    if (const YAML::Node levels = cur["levels"]) {
      if (!levels.IsSequence()) fail("expected curriculum.levels to be a list of [position_m, orientation_rad]");
      for (const auto& level : levels) {
        if (!level.IsSequence() || level.size() != 2) {
          fail("expected each curriculum level to be [position_m, orientation_rad]");
        }
        CurriculumLevel l;
        read_scalar(level[0], "a curriculum position tolerance", l.position_tolerance);
        read_scalar(level[1], "a curriculum orientation tolerance", l.orientation_tolerance);
        c.curriculum.levels.push_back(l);
      }
    }
  }
  c.validate();
  return c;
}

EnvConfig EnvConfig::from_yaml_file(const std::string& path) {
  std::ifstream in(path);
  if (!in) fail("cannot open " + path);
  std::stringstream ss;
  ss << in.rdbuf();
  return from_yaml_string(ss.str());
}

std::string EnvConfig::to_yaml() const {
  YAML::Emitter out;
  out.SetDoublePrecision(17);
  out << YAML::BeginMap;
  visit_fields(*this, [&](const char* key, const auto& value) { out << YAML::Key << key << YAML::Value << value; });
  out << YAML::Key << "curriculum" << YAML::Value << YAML::BeginMap;
  out << YAML::Key << "enabled" << YAML::Value << curriculum.enabled;
  out << YAML::Key << "graduation_success" << YAML::Value << curriculum.graduation_success;
  out << YAML::Key << "window" << YAML::Value << curriculum.window;
  out << YAML::Key << "levels" << YAML::Value << YAML::BeginSeq;
  for (const auto& l : curriculum.levels) {
    out << YAML::Flow << YAML::BeginSeq << l.position_tolerance << l.orientation_tolerance << YAML::EndSeq;
  }
  out << YAML::EndSeq << YAML::EndMap << YAML::EndMap;
  return out.c_str();
}

void EnvConfig::validate() const {
  auto positive = [](double x) { return std::isfinite(x) && x > 0; };
  auto finite = [](double x) { return std::isfinite(x); };
  if (substeps < 1) fail("expected substeps >= 1, got " + std::to_string(substeps));
  if (!positive(substep_dt)) fail("expected substep_dt > 0");
  if (!(positive(kp) && kp <= 1)) fail("expected kp in (0, 1], got " + std::to_string(kp));
  if (!positive(action_limit)) fail("expected action_limit > 0");
  if (max_steps < 1) fail("expected max_steps >= 1, got " + std::to_string(max_steps));
  if (!finite(collision_penalty) || !finite(reach_reward) || !finite(team_reward)) fail("expected finite rewards");
  if (!positive(position_tolerance)) fail("expected position_tolerance > 0");
  if (!positive(orientation_tolerance)) fail("expected orientation_tolerance > 0");
  if (!(finite(observation_radius) && observation_radius >= 0)) fail("expected observation_radius >= 0");
  {
    const auto names = available_collision_backends();
    if (std::find(names.begin(), names.end(), collision_backend) == names.end()) {
      std::string list;
      for (const auto& n : names) list += (list.empty() ? "" : ", ") + n;
      fail("expected collision_backend one of " + list + ", got '" + collision_backend + "'");
    }
  }
  if (curriculum.enabled && curriculum.levels.empty()) fail("expected curriculum levels when it is enabled");
  for (const auto& l : curriculum.levels) {
    if (!positive(l.position_tolerance) || !positive(l.orientation_tolerance)) {
      fail("expected positive curriculum tolerances");
    }
  }
  if (!(curriculum.graduation_success >= 0 && curriculum.graduation_success <= 1)) {
    fail("expected curriculum.graduation_success in [0, 1]");
  }
  if (curriculum.window < 1) fail("expected curriculum.window >= 1");
}

}  // namespace armada
