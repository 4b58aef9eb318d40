# The Python module mfm._mfm (pybind11, python/src/mfm_python.cpp) over mfm::mfm, and the pure-Python
# package python/mfm/. In a build tree (MFM_BUILD_PYTHON, ./build.sh test) the package's files are
# copied beside the module into <build>/python/mfm/, so PYTHONPATH=<build>/python imports it; under
# pip (scikit-build-core, python/pyproject.toml) the module is installed into the wheel's mfm/.
find_package(Python 3.8 COMPONENTS Interpreter Development.Module REQUIRED)
find_package(pybind11 2.10 CONFIG REQUIRED)

# NO_EXTRAS: no link-time optimisation of the whole library into the module (minutes of linking).
pybind11_add_module(mfm_python MODULE NO_EXTRAS src/mfm_python.cpp)
set_target_properties(mfm_python PROPERTIES OUTPUT_NAME _mfm
                      LIBRARY_OUTPUT_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR}/mfm)
target_link_libraries(mfm_python PRIVATE mfm::mfm)
target_compile_options(mfm_python PRIVATE ${MFM_WARNINGS})
target_compile_definitions(mfm_python PRIVATE ${MFM_BUILD_DEFINITIONS})

file(GLOB MFM_PYTHON_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/mfm/*.py)
set(_copied)
foreach(src IN LISTS MFM_PYTHON_SOURCES)
  get_filename_component(name ${src} NAME)
  add_custom_command(OUTPUT ${CMAKE_CURRENT_BINARY_DIR}/mfm/${name}
                     COMMAND ${CMAKE_COMMAND} -E copy_if_different ${src} ${CMAKE_CURRENT_BINARY_DIR}/mfm/${name}
                     DEPENDS ${src} VERBATIM)
  list(APPEND _copied ${CMAKE_CURRENT_BINARY_DIR}/mfm/${name})
endforeach()
add_custom_target(mfm_python_package ALL DEPENDS ${_copied})
add_dependencies(mfm_python mfm_python_package)

if(SKBUILD)
  install(TARGETS mfm_python LIBRARY DESTINATION mfm)
endif()

if(MFM_BUILD_TESTS)
  # The pytest suite (python/tests/) against the build tree's package.
  add_test(NAME python_pytest
           COMMAND ${Python_EXECUTABLE} -m pytest -q -p no:cacheprovider ${CMAKE_CURRENT_SOURCE_DIR}/tests)
  set_tests_properties(python_pytest PROPERTIES
    ENVIRONMENT "PYTHONPATH=${CMAKE_CURRENT_BINARY_DIR};MFM_TEST_DATA_DIR=${MFM_DATA_DIR};MPLBACKEND=Agg;MFM_TEST_APPS_DIR=${PROJECT_BINARY_DIR}/apps"
    TIMEOUT 900)
endif()
