cmake_minimum_required(VERSION 3.20)
project(armada VERSION 0.1.0 LANGUAGES CXX
        DESCRIPTION "Decentralized multi-arm motion planning: fast C++ core with Python bindings")

option(ARMADA_BUILD_PYTHON "Build the pybind11 extension armada._core" OFF)
option(ARMADA_BUILD_TESTS "Build the GoogleTest suite" OFF)
option(ARMADA_BUILD_BENCHMARKS "Build the Google Benchmark programs" OFF)
option(ARMADA_WITH_TORCH "Build the libtorch learning kernels (armada._learn) when libtorch is found" ON)
option(ARMADA_WITH_FCL "Build the FCL collision backend when libfcl is found" ON)
option(ARMADA_WITH_BULLET "Build the Bullet collision backend when Bullet is found" ON)
option(ARMADA_WITH_OMPL "Build the OMPL planner backend when OMPL is found" ON)
option(ARMADA_NATIVE_ARCH "Compile for this machine's instruction set (-march=native)" ON)
# A portable Python extension: armada._core built once per instruction set listed (GCC -march
# names, for example "x86-64;x86-64-v3;x86-64-v4"), each into armada/_isa/<name>, and the best
# one this CPU runs picked when armada is imported (python/armada/_isa.py). Needs
# ARMADA_NATIVE_ARCH=OFF; the library, armada._learn, tests and benchmarks are built for the
# compiler's default target.
set(ARMADA_ISA_VARIANTS "" CACHE STRING "Instruction sets of the Python extension's variants (';'-separated -march names)")
option(ARMADA_SANITIZE "Build with AddressSanitizer and UndefinedBehaviorSanitizer" OFF)
option(ARMADA_WERROR "Treat warnings in armada's own code as errors (CI)" OFF)

if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()
set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_POSITION_INDEPENDENT_CODE ON)

include(GNUInstallDirs)
include(CMakePackageConfigHelpers)
include(cmake/ArmadaDependencies.cmake)

# Warnings for our code only; -fopenmp-simd enables the `#pragma omp simd` kernels without OpenMP.
add_library(armada_options INTERFACE)
target_compile_options(armada_options INTERFACE -Wall -Wextra -Wpedantic -fopenmp-simd)
if(ARMADA_WERROR)
  target_compile_options(armada_options INTERFACE -Werror)
endif()
# GCC 12 reports false -Wmaybe-uninitialized inside its own AVX-512 intrinsics when Eigen is
# inlined with -march=native or x86-64-v4 (GCC bug 105593); the warning is silenced for the
# -march builds (native, the extension's variants) only.
set(ARMADA_NO_GCC105593 $<$<AND:$<CXX_COMPILER_ID:GNU>,$<VERSION_LESS:$<CXX_COMPILER_VERSION>,13>>:-Wno-maybe-uninitialized>)
if(ARMADA_NATIVE_ARCH)
  target_compile_options(armada_options INTERFACE -march=native ${ARMADA_NO_GCC105593})
endif()
# The checker's kernels loop over eight arms of doubles: GCC's default on AVX-512 machines
# (256-bit vectors preferred) splits each of them in two.
include(CheckCXXCompilerFlag)
if(ARMADA_NATIVE_ARCH OR ARMADA_ISA_VARIANTS)
  check_cxx_compiler_flag(-mprefer-vector-width=512 ARMADA_HAS_PREFER_512)
endif()
if(ARMADA_NATIVE_ARCH AND ARMADA_ISA_VARIANTS)
  message(FATAL_ERROR "ARMADA_ISA_VARIANTS (${ARMADA_ISA_VARIANTS}) builds a portable extension: "
                      "configure it with -DARMADA_NATIVE_ARCH=OFF")
endif()
if(ARMADA_SANITIZE)
  target_compile_options(armada_options INTERFACE -fsanitize=address,undefined -fno-omit-frame-pointer
                                                  -fno-sanitize-recover=undefined)
  # Under the sanitizers GCC 12 also reports Eigen's 512-bit tanh (its own _mm512_undefined_ps) as
  # uninitialized (GCC bug 105593, as above): silenced for that compiler in that build only.
  if(ARMADA_NATIVE_ARCH)
    target_compile_options(armada_options INTERFACE
      $<$<AND:$<CXX_COMPILER_ID:GNU>,$<VERSION_LESS:$<CXX_COMPILER_VERSION>,13>>:-Wno-uninitialized>)
  endif()
  target_link_options(armada_options INTERFACE -fsanitize=address,undefined)
endif()

# The shipped UR5 model is compiled in, so ArmModel::ur5() needs no file at run time.
set(ARMADA_UR5_YAML_FILE ${CMAKE_CURRENT_SOURCE_DIR}/configs/robot/ur5.yaml)
set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS ${ARMADA_UR5_YAML_FILE})
file(READ ${ARMADA_UR5_YAML_FILE} ARMADA_UR5_YAML)
configure_file(cmake/ur5_model_text.cpp.in ${CMAKE_CURRENT_BINARY_DIR}/generated/ur5_model_text.cpp @ONLY)

# The core library's sources; armada_add_core_library makes a library of them (the library
# itself, and the Python extension's per-instruction-set copies).
set(ARMADA_CORE_SOURCES
  cpp/src/robot/transform.cpp
  cpp/src/robot/arm_model.cpp
  cpp/src/collision/team.cpp
  cpp/src/collision/collision_checker.cpp
  cpp/src/collision/native_checker.cpp
  cpp/src/collision/convex_distance.cpp
  cpp/src/collision/self_pair_bounds.cpp
  cpp/src/collision/team_kinematics.cpp
  cpp/src/task/task_sampler.cpp
  cpp/src/env/env_config.cpp
  cpp/src/env/curriculum.cpp
  cpp/src/env/multi_arm_env.cpp
  cpp/src/env/task_source.cpp
  cpp/src/env/thread_pool.cpp
  cpp/src/env/batched_env.cpp
  cpp/src/planning/jacobian_baseline.cpp
  cpp/src/planning/safety_filter.cpp
  cpp/src/planning/birrt.cpp
  cpp/src/planning/native_birrt.cpp
  cpp/src/planning/expert_actions.cpp
  cpp/src/planning/expert.cpp
  cpp/src/learn/binary_file.cpp
  cpp/src/learn/features.cpp
  cpp/src/learn/policy.cpp
  cpp/src/learn/replay_buffer.cpp
  cpp/src/learn/demonstrations.cpp
  ${CMAKE_CURRENT_BINARY_DIR}/generated/ur5_model_text.cpp)
if(ARMADA_HAS_PREFER_512)
  set_source_files_properties(cpp/src/collision/native_checker.cpp cpp/src/collision/team_kinematics.cpp
                              cpp/src/learn/policy.cpp PROPERTIES COMPILE_OPTIONS -mprefer-vector-width=512)
endif()

# The optional backends' sources and libraries (each built where ARMADA_HAVE_<NAME>, with
# ARMADA_WITH_<NAME> defined).
set(ARMADA_FCL_SOURCES cpp/src/collision/fcl_checker.cpp)
set(ARMADA_FCL_LIBRARY fcl)
set(ARMADA_BULLET_SOURCES cpp/src/collision/bullet_checker.cpp cpp/src/collision/exact_checker.cpp)
set(ARMADA_BULLET_LIBRARY armada_bullet)
set(ARMADA_OMPL_SOURCES cpp/src/planning/ompl_birrt.cpp)
set(ARMADA_OMPL_LIBRARY armada_ompl)

function(armada_add_core_library name)
  add_library(${name} ${ARGN} ${ARMADA_CORE_SOURCES})
  target_include_directories(${name}
    PUBLIC $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/cpp/include> $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>
    PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/cpp/src)
  target_link_libraries(${name} PUBLIC Eigen3::Eigen PRIVATE yaml-cpp $<BUILD_INTERFACE:armada_options>)
  # Eigen's alignment is part of the ABI: a library built with -march=native (AVX-512: 64-byte
  # aligned heap blocks from Eigen's own allocator) and a consumer built without it would free
  # each other's matrices with different allocators. Fixing the maximum alignment for the library
  # and everything that links it keeps them compatible whatever each is compiled for.
  target_compile_definitions(${name} PUBLIC EIGEN_MAX_ALIGN_BYTES=64)
  if(ARMADA_SANITIZE)
    target_link_options(${name} PUBLIC -fsanitize=address,undefined)
  endif()
  foreach(backend FCL BULLET OMPL)
    if(ARMADA_HAVE_${backend})
      target_sources(${name} PRIVATE ${ARMADA_${backend}_SOURCES})
      target_compile_definitions(${name} PUBLIC ARMADA_WITH_${backend})
      target_link_libraries(${name} PRIVATE ${ARMADA_${backend}_LIBRARY})
    endif()
  endforeach()
endfunction()

armada_add_core_library(armada)
add_library(armada::armada ALIAS armada)

# armada::learn: the libtorch kernels (networks, SAC, behaviour cloning), a library of its own so
# that armada::armada (and importing armada in Python) never needs libtorch.
set(ARMADA_HAVE_TORCH OFF)
if(ARMADA_WITH_TORCH)
  find_package(Torch QUIET)
  if(Torch_FOUND OR TORCH_FOUND)
    set(ARMADA_HAVE_TORCH ON)
    add_library(armada_learn cpp/src/learn/networks.cpp cpp/src/learn/sac.cpp)
    add_library(armada::learn ALIAS armada_learn)
    set_target_properties(armada_learn PROPERTIES EXPORT_NAME learn)
    target_include_directories(armada_learn PUBLIC $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/cpp/include>
                                                   $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
    target_link_libraries(armada_learn PUBLIC armada ${TORCH_LIBRARIES} PRIVATE $<BUILD_INTERFACE:armada_options>)
  else()
    message(STATUS "armada: libtorch not found, armada::learn (and armada._learn) is not built")
  endif()
endif()

if(ARMADA_BUILD_PYTHON)
  find_package(Python COMPONENTS Interpreter Development.Module REQUIRED)
  find_package(pybind11 CONFIG REQUIRED)
  set(ARMADA_BINDING_SOURCES bindings/module.cpp bindings/robot.cpp bindings/collision.cpp bindings/task.cpp
                             bindings/env.cpp bindings/planning.cpp bindings/learn.cpp)
  if(NOT ARMADA_ISA_VARIANTS)
    pybind11_add_module(_core MODULE ${ARMADA_BINDING_SOURCES})
    target_link_libraries(_core PRIVATE armada armada_options)
    install(TARGETS _core LIBRARY DESTINATION armada)
  endif()
  # One armada._core per instruction set, each with a copy of the library compiled for it, in
  # armada/_isa/<name> (a name's '-' as '_'); python/armada/_isa.py loads one. The bindings
  # (marshalling; the hot loops are the library's) are compiled once, for the default target,
  # and linked into each: a module holds no code above its own level, so it runs wherever its
  # level does. The x86-64 baseline is the library itself where CMAKE_CXX_FLAGS names no -march.
  if(ARMADA_ISA_VARIANTS)
    add_library(armada_bindings OBJECT ${ARMADA_BINDING_SOURCES})
    target_link_libraries(armada_bindings PRIVATE pybind11::module armada armada_options)
    set_target_properties(armada_bindings PROPERTIES CXX_VISIBILITY_PRESET hidden VISIBILITY_INLINES_HIDDEN ON)
  endif()
  foreach(isa IN LISTS ARMADA_ISA_VARIANTS)
    string(MAKE_C_IDENTIFIER "${isa}" tag)
    if(isa STREQUAL "x86-64" AND NOT CMAKE_CXX_FLAGS MATCHES "-march")
      set(core_library armada)
    else()
      check_cxx_compiler_flag(-march=${isa} ARMADA_HAS_MARCH_${tag})
      if(NOT ARMADA_HAS_MARCH_${tag})
        message(FATAL_ERROR "ARMADA_ISA_VARIANTS: the compiler does not take -march=${isa}")
      endif()
      armada_add_core_library(armada_${tag} STATIC)
      target_compile_options(armada_${tag} PRIVATE -march=${isa} ${ARMADA_NO_GCC105593})
      set(core_library armada_${tag})
    endif()
    pybind11_add_module(_core_${tag} MODULE $<TARGET_OBJECTS:armada_bindings>)
    target_link_libraries(_core_${tag} PRIVATE ${core_library} armada_options)
    set_target_properties(_core_${tag} PROPERTIES OUTPUT_NAME _core
                          LIBRARY_OUTPUT_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR}/isa/${tag})
    install(TARGETS _core_${tag} LIBRARY DESTINATION armada/_isa/${tag})
  endforeach()
  # The YAML presets travel inside the wheel (armada/configs), found by armada.envs.config_dir().
  install(DIRECTORY configs/ DESTINATION armada/configs FILES_MATCHING PATTERN "*.yaml")
  # armada._learn: the libtorch kernels, a module of its own so that importing armada (and its
  # env) never loads libtorch.
  if(ARMADA_HAVE_TORCH)
    pybind11_add_module(_learn MODULE bindings/learn_torch.cpp)
    target_link_libraries(_learn PRIVATE armada_learn armada_options)
    install(TARGETS _learn LIBRARY DESTINATION armada)
  endif()
endif()

if(ARMADA_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests/cpp)
endif()

if(ARMADA_BUILD_BENCHMARKS)
  add_subdirectory(bench)
endif()

# Installation of the C++ library for find_package(armada) (not part of Python wheels).
if(NOT SKBUILD)
  install(DIRECTORY cpp/include/armada DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
  install(TARGETS armada armada_bullet armada_ompl EXPORT armadaTargets
          ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR} LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR})
  install(EXPORT armadaTargets NAMESPACE armada:: DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/armada)
  if(ARMADA_HAVE_TORCH)  # the learn component: find_package(armada CONFIG REQUIRED COMPONENTS learn)
    install(TARGETS armada_learn EXPORT armadaLearnTargets
            ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR} LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR})
    install(EXPORT armadaLearnTargets NAMESPACE armada:: DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/armada)
  endif()
  configure_package_config_file(cmake/armadaConfig.cmake.in ${CMAKE_CURRENT_BINARY_DIR}/armadaConfig.cmake
                                INSTALL_DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/armada)
  write_basic_package_version_file(${CMAKE_CURRENT_BINARY_DIR}/armadaConfigVersion.cmake
                                   COMPATIBILITY SameMajorVersion)
  install(FILES ${CMAKE_CURRENT_BINARY_DIR}/armadaConfig.cmake ${CMAKE_CURRENT_BINARY_DIR}/armadaConfigVersion.cmake
          DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/armada)
endif()
