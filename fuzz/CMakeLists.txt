# libFuzzer targets (./build.sh fuzz; clang only): the GetSensorData importer, the recording
# reader, the map reader and the core Locator's push API, each with AddressSanitizer and UBSan
# (float-cast-overflow included). They compile the sources they read with themselves, so that a
# fuzz build does not compile the whole library.
if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
  message(FATAL_ERROR "MFM_FUZZ needs clang (libFuzzer): configure with CXX=clang++")
endif()
find_package(ZLIB REQUIRED)
find_package(GeographicLib REQUIRED)
find_package(nlohmann_json 3.2 REQUIRED)
find_package(Threads REQUIRED)

# The sanitizers beside libFuzzer's coverage: ASan + UBSan by default (./build.sh fuzz, CI); a
# long run of the slow Locator target may take undefined,float-cast-overflow alone (no ASan shadow
# memory and no leak check: clang 14 links LeakSanitizer with UBSan only through ASan;
# docs/results.md 4/6, session 17).
set(MFM_FUZZ_SANITIZERS "address,undefined,float-cast-overflow" CACHE STRING "Sanitizers of the fuzz targets")
set(MFM_FUZZ_FLAGS -fsanitize=fuzzer-no-link,${MFM_FUZZ_SANITIZERS} -fno-sanitize-recover=all
                   -fno-omit-frame-pointer -g1)
set(MFM_FUZZ_IO_SOURCES
    ${PROJECT_SOURCE_DIR}/src/io/csv.cpp ${PROJECT_SOURCE_DIR}/src/io/error.cpp
    ${PROJECT_SOURCE_DIR}/src/io/getsensordata.cpp ${PROJECT_SOURCE_DIR}/src/io/recording.cpp
    ${PROJECT_SOURCE_DIR}/src/io/text_file.cpp ${PROJECT_SOURCE_DIR}/src/io/wifi_csv.cpp
    ${PROJECT_SOURCE_DIR}/src/map/magnetic_map.cpp)
add_library(mfm_fuzz_io STATIC ${MFM_FUZZ_IO_SOURCES})
target_compile_options(mfm_fuzz_io PRIVATE ${MFM_FUZZ_FLAGS})
target_link_libraries(mfm_fuzz_io PUBLIC mfm::core ZLIB::ZLIB GeographicLib::GeographicLib Threads::Threads
                                         nlohmann_json::nlohmann_json)

foreach(target getsensordata recording map locator)
  add_executable(mfm_fuzz_${target} ${CMAKE_CURRENT_SOURCE_DIR}/fuzz_${target}.cpp)
  if(target STREQUAL "locator")  # one unit per scalar: the whole Locator twice compiles side by side
    target_sources(mfm_fuzz_${target} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/fuzz_locator_float.cpp
                                              ${CMAKE_CURRENT_SOURCE_DIR}/fuzz_locator_double.cpp)
  endif()
  target_compile_options(mfm_fuzz_${target} PRIVATE ${MFM_FUZZ_FLAGS})
  target_link_options(mfm_fuzz_${target} PRIVATE -fsanitize=fuzzer,${MFM_FUZZ_SANITIZERS})
  target_include_directories(mfm_fuzz_${target} PRIVATE ${PROJECT_SOURCE_DIR}/tests)
  if(target STREQUAL "locator")
    target_link_libraries(mfm_fuzz_${target} PRIVATE mfm::core)
  else()
    target_link_libraries(mfm_fuzz_${target} PRIVATE mfm_fuzz_io)
  endif()
endforeach()
