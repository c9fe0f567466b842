find_package(GTest REQUIRED)
include(GoogleTest)
set(ARMADA_TEST_SOURCES
  test_transform.cpp
  test_fast_sincos.cpp
  test_arm_model.cpp
  test_team.cpp
  test_collision_checker.cpp
  test_native_checker.cpp
  test_team_kinematics.cpp
  test_convex_distance.cpp
  test_self_pair_bounds.cpp
  test_backend_agreement.cpp
  test_task_sampler.cpp
  test_env_config.cpp
  test_curriculum.cpp
  test_multi_arm_env.cpp
  test_task_source.cpp
  test_thread_pool.cpp
  test_batched_env.cpp
  test_jacobian_baseline.cpp
  test_safety_filter.cpp
  test_birrt.cpp
  test_expert_actions.cpp
  test_expert.cpp
  test_clearance.cpp
  test_policy.cpp
  test_features.cpp
  test_replay_buffer.cpp
  test_binary_file.cpp)
add_executable(armada_tests ${ARMADA_TEST_SOURCES})
target_link_libraries(armada_tests PRIVATE armada armada_options GTest::gtest_main)
target_include_directories(armada_tests PRIVATE ${CMAKE_SOURCE_DIR}/cpp/src)
target_compile_definitions(armada_tests PRIVATE
  ARMADA_SHARED_DIR="${CMAKE_SOURCE_DIR}/../shared"
  ARMADA_SOURCE_DIR="${CMAKE_SOURCE_DIR}")
gtest_discover_tests(armada_tests DISCOVERY_TIMEOUT 60)
