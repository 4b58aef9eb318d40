cmake_minimum_required(VERSION 3.16)
project(mfm VERSION 0.1.0
        DESCRIPTION "Indoor positioning by magnetic field matching with consumer-grade IMUs"
        LANGUAGES CXX)

if(CMAKE_SOURCE_DIR STREQUAL PROJECT_SOURCE_DIR)
  set(MFM_TOP_LEVEL ON)
else()
  set(MFM_TOP_LEVEL OFF)
endif()

option(MFM_BUILD_LIBRARY "Build the compiled library mfm::mfm (needs zlib, GeographicLib, nlohmann-json)" ON)
option(MFM_BUILD_APPS    "Build the command-line tools (mfm_import, ...)" ${MFM_TOP_LEVEL})
option(MFM_BUILD_TESTS   "Build the GoogleTest suite" ${MFM_TOP_LEVEL})
option(MFM_BUILD_BENCH   "Build the Google Benchmark programs in bench/" ${MFM_TOP_LEVEL})
option(MFM_INSTALL       "Generate install rules" ${MFM_TOP_LEVEL})
option(MFM_SANITIZE      "Build with AddressSanitizer and UndefinedBehaviorSanitizer" OFF)
option(MFM_TSAN          "Build with ThreadSanitizer (./build.sh tsan: only the threaded-search tests, mfm_tsan_tests)" OFF)
option(MFM_FUZZ          "Build the libFuzzer targets in fuzz/ (clang; ./build.sh fuzz)" OFF)
option(MFM_EXTERN_TEMPLATES "Compile the heavy core templates (filter, PDR, foot INS, matcher, Locator) once per scalar, in src/instances/ and tests/core/instances_*.cpp, not in every unit using them" ON)
option(MFM_PRECOMPILED_HEADERS "Precompile the Eigen, standard library and GoogleTest headers once per library and test target (build time only)" ${MFM_TOP_LEVEL})
option(MFM_BUILD_PYTHON  "Build the Python module (pybind11) and run its pytest suite (python/; ./build.sh test)" OFF)
option(MFM_TEST_ONE_SCALAR "Typed core tests on double only (every core test, half the compiling; CI's sanitizer stage)" OFF)
set(MFM_DATA_DIR "${PROJECT_SOURCE_DIR}/../shared/data" CACHE PATH
    "Folder holding the real data sets (ipin2023_track3/, aalto_magnetic/); tests may use it")

# Release by default: what an SDK ships and what the figures are measured with. Debug info is
# most of the compile time of the template-heavy units (an instance unit: 77 s and 62 MB at
# -O2 -g, 58 s and 0.2 MB at -O3); configure RelWithDebInfo or Debug to debug.
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

list(APPEND CMAKE_MODULE_PATH "${PROJECT_SOURCE_DIR}/cmake")
include(GNUInstallDirs)
include(CMakePackageConfigHelpers)

if(MFM_SANITIZE AND MFM_TSAN)
  message(FATAL_ERROR "MFM_SANITIZE and MFM_TSAN need separate build trees")
endif()
if(MFM_SANITIZE)
  add_compile_options(-fsanitize=address,undefined,float-cast-overflow -fno-omit-frame-pointer -fno-sanitize-recover=all)
  add_link_options(-fsanitize=address,undefined,float-cast-overflow)
endif()
if(MFM_TSAN)
  add_compile_options(-fsanitize=thread -fno-omit-frame-pointer)
  add_link_options(-fsanitize=thread)
endif()

find_package(Eigen3 3.3 REQUIRED NO_MODULE)

# ---------------------------------------------------------------------------------------------
# mfm::core: header-only, Eigen only, templated on the scalar. No files, streams or threads.
add_library(mfm_core INTERFACE)
add_library(mfm::core ALIAS mfm_core)
set_target_properties(mfm_core PROPERTIES EXPORT_NAME core)
target_compile_features(mfm_core INTERFACE cxx_std_17)
configure_file(cmake/version.hpp.in ${PROJECT_BINARY_DIR}/include/mfm/version.hpp @ONLY)
target_include_directories(mfm_core INTERFACE
  $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}/include>
  $<BUILD_INTERFACE:${PROJECT_BINARY_DIR}/include>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_link_libraries(mfm_core INTERFACE Eigen3::Eigen)
# An unset matrix shows up as NaN at once in debug builds.
target_compile_definitions(mfm_core INTERFACE $<$<CONFIG:Debug>:EIGEN_INITIALIZE_MATRICES_BY_NAN>)

set(MFM_WARNINGS -Wall -Wextra -Wpedantic -Wshadow -Wconversion -Wno-sign-conversion)
# Compile definitions of this project's own targets (PRIVATE: an SDK including the core headers
# instantiates the templates where it uses them, as usual).
set(MFM_BUILD_DEFINITIONS)
if(MFM_EXTERN_TEMPLATES)
  list(APPEND MFM_BUILD_DEFINITIONS MFM_EXTERN_TEMPLATES)
endif()

# ---------------------------------------------------------------------------------------------
# mfm::mfm: the compiled library (file I/O, importers, later Ceres problems and threads).
if(MFM_BUILD_LIBRARY)
  find_package(ZLIB REQUIRED)
  find_package(GeographicLib REQUIRED)
  find_package(nlohmann_json 3.2 REQUIRED)
  find_package(Threads REQUIRED)
  find_package(Ceres REQUIRED)   # Debian libceres-dev: the batch smoother (map/pdr_smoother.cpp)

  # One folder per area under src/ (io/, sim/, eval/, map/, ...); every .cpp there belongs here.
  file(GLOB_RECURSE MFM_LIBRARY_SOURCES CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/src/*.cpp)
  add_library(mfm_mfm ${MFM_LIBRARY_SOURCES})
  add_library(mfm::mfm ALIAS mfm_mfm)
  set_target_properties(mfm_mfm PROPERTIES EXPORT_NAME mfm OUTPUT_NAME mfm
                        VERSION ${PROJECT_VERSION} SOVERSION ${PROJECT_VERSION_MAJOR})
  target_compile_options(mfm_mfm PRIVATE ${MFM_WARNINGS})
  target_compile_definitions(mfm_mfm PRIVATE ${MFM_BUILD_DEFINITIONS})
  if(MFM_PRECOMPILED_HEADERS)  # about 2.5 s of parsing per unit otherwise
    target_precompile_headers(mfm_mfm PRIVATE <algorithm> <cmath> <cstdint> <memory> <string> <vector>
                              <Eigen/Core> <Eigen/Geometry>)
  endif()
  target_link_libraries(mfm_mfm
    PUBLIC mfm::core
    PRIVATE ZLIB::ZLIB GeographicLib::GeographicLib Threads::Threads Ceres::ceres
            $<BUILD_INTERFACE:nlohmann_json::nlohmann_json>)
endif()

if(MFM_BUILD_APPS AND MFM_BUILD_LIBRARY)
  find_package(CLI11 REQUIRED)
  add_subdirectory(apps)
endif()

if(MFM_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()

if(MFM_BUILD_PYTHON AND MFM_BUILD_LIBRARY)
  # The module is a shared object: the static library it links must be position-independent.
  set_target_properties(mfm_mfm PROPERTIES POSITION_INDEPENDENT_CODE ON)
  add_subdirectory(python)
endif()

if(MFM_FUZZ)
  add_subdirectory(fuzz)
endif()

if(MFM_BUILD_BENCH AND MFM_BUILD_LIBRARY)
  add_subdirectory(bench)
endif()

# ---------------------------------------------------------------------------------------------
if(MFM_INSTALL)
  set(MFM_CMAKE_DIR ${CMAKE_INSTALL_LIBDIR}/cmake/mfm)
  install(DIRECTORY include/mfm DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
  install(FILES ${PROJECT_BINARY_DIR}/include/mfm/version.hpp DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}/mfm)
  set(_targets mfm_core)
  if(MFM_BUILD_LIBRARY)
    list(APPEND _targets mfm_mfm)
  endif()
  install(TARGETS ${_targets} EXPORT mfmTargets
          ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR}
          LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR}
          RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR}
          INCLUDES DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
  install(EXPORT mfmTargets NAMESPACE mfm:: DESTINATION ${MFM_CMAKE_DIR})
  set(MFM_CONFIG_HAS_LIBRARY ${MFM_BUILD_LIBRARY})
  configure_package_config_file(cmake/mfmConfig.cmake.in
    ${PROJECT_BINARY_DIR}/mfmConfig.cmake INSTALL_DESTINATION ${MFM_CMAKE_DIR})
  write_basic_package_version_file(${PROJECT_BINARY_DIR}/mfmConfigVersion.cmake
    COMPATIBILITY SameMinorVersion)
  install(FILES ${PROJECT_BINARY_DIR}/mfmConfig.cmake ${PROJECT_BINARY_DIR}/mfmConfigVersion.cmake
                cmake/FindGeographicLib.cmake
          DESTINATION ${MFM_CMAKE_DIR})
endif()
