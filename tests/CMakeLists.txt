# GoogleTest: the installed package, or (cross builds: ./build.sh aarch64) compiled from its
# sources, e.g. Debian's /usr/src/googletest.
set(MFM_GTEST_SOURCE_DIR "" CACHE PATH "GoogleTest sources to compile instead of find_package(GTest)")
if(MFM_GTEST_SOURCE_DIR)
  set(INSTALL_GTEST OFF CACHE BOOL "" FORCE)
  add_subdirectory(${MFM_GTEST_SOURCE_DIR} ${CMAKE_CURRENT_BINARY_DIR}/googletest EXCLUDE_FROM_ALL)
else()
  find_package(GTest REQUIRED)
endif()
include(GoogleTest)

# The test programs carry no debug info in the optimised builds, RelWithDebInfo included (it is a
# large part of their compile time; the library and the tools keep the build type's). The sanitizer build keeps the
# line tables its reports need (build.sh sanitize: -g1). Configure a Debug build to debug a test.
set(MFM_TEST_DEBUG_INFO)
if(NOT MFM_SANITIZE AND NOT CMAKE_BUILD_TYPE STREQUAL "Debug")
  set(MFM_TEST_DEBUG_INFO -g0)
endif()

# GoogleTest's TYPED_TEST_SUITE(Name, Types) leaves its macro's variadic part empty, which clang's
# -Wpedantic reports in every typed test (the fuzz and sanitizer stages build with clang).
set(MFM_TEST_WARNINGS ${MFM_WARNINGS})
if(CMAKE_CXX_COMPILER_ID MATCHES "Clang")
  list(APPEND MFM_TEST_WARNINGS -Wno-gnu-zero-variadic-macro-arguments)
endif()

# Core: header-only and templated; float and double are both instantiated by typed tests.
# tests/core/: tests of mfm::core alone; tests/lib/: tests of mfm::mfm. Every test_*.cpp is picked up.
# core/instances_*.cpp compile the heavy templates once for the whole program (instances.hpp).
file(GLOB MFM_CORE_TEST_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/core/test_*.cpp)
set(MFM_CORE_INSTANCE_SOURCES)
if(MFM_EXTERN_TEMPLATES)
  file(GLOB MFM_CORE_INSTANCE_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/core/instances_*.cpp)
endif()
add_executable(mfm_core_tests ${MFM_CORE_INSTANCE_SOURCES} ${MFM_CORE_TEST_SOURCES})
target_compile_definitions(mfm_core_tests PRIVATE ${MFM_BUILD_DEFINITIONS})
target_include_directories(mfm_core_tests PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
# Every translation unit sees the same allocation guard before Eigen (see the header): first in
# the precompiled header, or force-included.
if(MFM_PRECOMPILED_HEADERS)
  target_precompile_headers(mfm_core_tests PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/core/eigen_malloc_guard.hpp
                            <gtest/gtest.h> <Eigen/Core> <Eigen/Geometry> <Eigen/Eigenvalues> <Eigen/Cholesky>
                            <cmath> <random> <vector>)
else()
  target_compile_options(mfm_core_tests PRIVATE -include ${CMAKE_CURRENT_SOURCE_DIR}/core/eigen_malloc_guard.hpp)
endif()
target_link_libraries(mfm_core_tests PRIVATE mfm::core GTest::gtest_main)
target_compile_options(mfm_core_tests PRIVATE ${MFM_TEST_WARNINGS} ${MFM_TEST_DEBUG_INFO})
if(MFM_TEST_ONE_SCALAR)
  target_compile_definitions(mfm_core_tests PRIVATE MFM_TEST_ONE_SCALAR)
endif()
gtest_discover_tests(mfm_core_tests DISCOVERY_TIMEOUT 60)

# Every core header compiles on its own with Eigen only and without exceptions (a compile-time
# check: not repeated in the sanitizer build).
if(NOT MFM_SANITIZE)
  file(GLOB MFM_CORE_HEADERS RELATIVE ${PROJECT_SOURCE_DIR}/include ${PROJECT_SOURCE_DIR}/include/mfm/*.hpp)
  set(_standalone_sources)
  foreach(h ${MFM_CORE_HEADERS})
    string(MAKE_C_IDENTIFIER ${h} id)
    set(src ${CMAKE_CURRENT_BINARY_DIR}/standalone/${id}.cpp)
    file(WRITE ${src}.in "#include \"${h}\"\n#include \"${h}\"\nint ${id}_anchor() { return 0; }\n")
    configure_file(${src}.in ${src} COPYONLY)
    list(APPEND _standalone_sources ${src})
  endforeach()
  add_library(mfm_core_standalone OBJECT ${_standalone_sources})
  target_link_libraries(mfm_core_standalone PRIVATE mfm::core)
  target_compile_options(mfm_core_standalone PRIVATE -fno-exceptions ${MFM_WARNINGS} ${MFM_TEST_DEBUG_INFO})
endif()

add_test(NAME core_headers_have_no_io
         COMMAND ${CMAKE_COMMAND} -DINCLUDE_DIR=${PROJECT_SOURCE_DIR}/include/mfm
                 -P ${CMAKE_CURRENT_SOURCE_DIR}/check_core_headers.cmake)

if(MFM_BUILD_LIBRARY)
  file(GLOB MFM_LIB_TEST_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/lib/test_*.cpp)
  add_executable(mfm_tests ${MFM_LIB_TEST_SOURCES})
  target_include_directories(mfm_tests PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
  target_link_libraries(mfm_tests PRIVATE mfm::mfm GTest::gtest_main ZLIB::ZLIB nlohmann_json::nlohmann_json)
  target_compile_options(mfm_tests PRIVATE ${MFM_TEST_WARNINGS} ${MFM_TEST_DEBUG_INFO})
  target_compile_definitions(mfm_tests PRIVATE MFM_TEST_DATA_DIR="${MFM_DATA_DIR}" ${MFM_BUILD_DEFINITIONS})
  if(MFM_PRECOMPILED_HEADERS)
    target_precompile_headers(mfm_tests PRIVATE <gtest/gtest.h> <Eigen/Core> <Eigen/Geometry> <cmath> <string> <vector>)
  endif()
  gtest_discover_tests(mfm_tests DISCOVERY_TIMEOUT 60
                       PROPERTIES ENVIRONMENT "MFM_TEST_TMP=${CMAKE_CURRENT_BINARY_DIR}/tmp")
endif()

# The C API (include/mfm/mfm.h): a C99 program, compiled -pedantic -Werror, drives it over a
# simulated walk and compares its epochs bit for bit with the C++ run's (sdk/c_api.cmake).
if(MFM_BUILD_LIBRARY)
  enable_language(C)
  add_executable(mfm_c_api_reference sdk/c_api_reference.cpp)
  target_include_directories(mfm_c_api_reference PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
  target_link_libraries(mfm_c_api_reference PRIVATE mfm::mfm)
  target_compile_options(mfm_c_api_reference PRIVATE ${MFM_WARNINGS} ${MFM_TEST_DEBUG_INFO})
  target_compile_definitions(mfm_c_api_reference PRIVATE ${MFM_BUILD_DEFINITIONS})
  add_executable(mfm_c_api_test sdk/test_c_api.c)
  set_target_properties(mfm_c_api_test PROPERTIES C_STANDARD 99 C_STANDARD_REQUIRED ON C_EXTENSIONS OFF
                        LINKER_LANGUAGE CXX)
  target_compile_options(mfm_c_api_test PRIVATE -Wall -Wextra -pedantic -Werror)
  target_link_libraries(mfm_c_api_test PRIVATE mfm::mfm m)
  add_test(NAME c_api
           COMMAND ${CMAKE_COMMAND} -DREFERENCE=$<TARGET_FILE:mfm_c_api_reference> -DTEST=$<TARGET_FILE:mfm_c_api_test>
                   -DWORK=${CMAKE_CURRENT_BINARY_DIR}/c_api -DSANITIZED=${MFM_SANITIZE} -P ${CMAKE_CURRENT_SOURCE_DIR}/sdk/c_api.cmake)
endif()

if(MFM_BUILD_APPS AND MFM_BUILD_LIBRARY)
  add_test(NAME cli_mfm_import
           COMMAND ${CMAKE_COMMAND} -DTOOL=$<TARGET_FILE:mfm_import> -DWORK=${CMAKE_CURRENT_BINARY_DIR}/cli_import
                   -DDATA_DIR=${MFM_DATA_DIR} -P ${CMAKE_CURRENT_SOURCE_DIR}/cli_mfm_import.cmake)
endif()

if(MFM_BUILD_APPS AND MFM_BUILD_LIBRARY)
  add_test(NAME cli_mfm_eval
           COMMAND ${CMAKE_COMMAND} -DTOOL=$<TARGET_FILE:mfm_eval> -DWORK=${CMAKE_CURRENT_BINARY_DIR}/cli_eval
                   -P ${CMAKE_CURRENT_SOURCE_DIR}/cli_mfm_eval.cmake)
  add_test(NAME cli_mfm_sim
           COMMAND ${CMAKE_COMMAND} -DSIM=$<TARGET_FILE:mfm_sim> -DEVAL=$<TARGET_FILE:mfm_eval>
                   -DMAP=$<TARGET_FILE:mfm_map> -DWORK=${CMAKE_CURRENT_BINARY_DIR}/cli_sim
                   -DSANITIZED=${MFM_SANITIZE} -P ${CMAKE_CURRENT_SOURCE_DIR}/cli_mfm_sim.cmake)
  # COST: the two longest tests start first, so that a parallel run does not end on them alone.
  set_tests_properties(cli_mfm_sim PROPERTIES TIMEOUT 900 COST 200)
  add_test(NAME cli_mfm_locate
           COMMAND ${CMAKE_COMMAND} -DSIM=$<TARGET_FILE:mfm_sim> -DLOCATE=$<TARGET_FILE:mfm_locate>
                   -DEVAL=$<TARGET_FILE:mfm_eval> -DWORK=${CMAKE_CURRENT_BINARY_DIR}/cli_locate
                   -DSANITIZED=${MFM_SANITIZE} -P ${CMAKE_CURRENT_SOURCE_DIR}/cli_mfm_locate.cmake)
  set_tests_properties(cli_mfm_locate PROPERTIES TIMEOUT 600 COST 300)
endif()

if(MFM_BUILD_APPS AND MFM_BUILD_LIBRARY)
  add_test(NAME cli_mfm_map
           COMMAND ${CMAKE_COMMAND} -DTOOL=$<TARGET_FILE:mfm_map> -DWORK=${CMAKE_CURRENT_BINARY_DIR}/cli_map
                   -DDATA_DIR=${MFM_DATA_DIR} -DSANITIZED=${MFM_SANITIZE} -P ${CMAKE_CURRENT_SOURCE_DIR}/cli_mfm_map.cmake)
endif()

# ThreadSanitizer over the threaded search: the library's thread pool driving the core's search,
# a Locator and a seeded bank, against the serial result (tests/tsan/). Only in a tree configured
# with MFM_TSAN, where `./build.sh tsan` builds and runs this target alone.
if(MFM_TSAN AND MFM_BUILD_LIBRARY)
  add_executable(mfm_tsan_tests ${CMAKE_CURRENT_SOURCE_DIR}/tsan/test_threaded_search.cpp
                                ${PROJECT_SOURCE_DIR}/src/match/thread_pool.cpp)
  target_include_directories(mfm_tsan_tests PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
  target_link_libraries(mfm_tsan_tests PRIVATE mfm::core GTest::gtest_main Threads::Threads)
  target_compile_options(mfm_tsan_tests PRIVATE ${MFM_TEST_WARNINGS} -g1)
endif()

# An outside project finds the installed package and links mfm::core and mfm::mfm.
# (Not in sanitizer builds: the consumer would have to repeat the sanitizer flags.)
if(MFM_INSTALL AND MFM_BUILD_LIBRARY AND NOT MFM_SANITIZE)
  add_test(NAME install_and_consume
           COMMAND ${CMAKE_COMMAND} -DBUILD_DIR=${PROJECT_BINARY_DIR}
                   -DCONSUMER_SRC=${CMAKE_CURRENT_SOURCE_DIR}/consumer
                   -DWORK=${CMAKE_CURRENT_BINARY_DIR}/install_consumer
                   -DCONFIG=$<CONFIG>
                   -P ${CMAKE_CURRENT_SOURCE_DIR}/install_consumer.cmake)
  set_tests_properties(install_and_consume PROPERTIES TIMEOUT 600)
endif()

# The script tests are among the longest (10-100 s under the sanitizers): with no timings of an
# earlier run (a fresh clone in CI), `ctest -j` starts tests by this cost, so they go first and
# do not leave one core running alone at the end.
foreach(t c_api cli_mfm_import cli_mfm_eval cli_mfm_sim cli_mfm_locate cli_mfm_map install_and_consume)
  if(TEST ${t})
    set_tests_properties(${t} PROPERTIES COST 1000)
  endif()
endforeach()
