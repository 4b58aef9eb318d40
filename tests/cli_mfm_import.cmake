# Command-line behaviour of mfm_import: help, usage errors, one-line input errors with file, line
# and field, no partial output, refusal to overwrite.
include(${CMAKE_CURRENT_LIST_DIR}/cli_common.cmake)
macro(run expect_code)
  expect_exit(${expect_code} ${TOOL} ${ARGN})
endmacro()

file(REMOVE_RECURSE ${WORK})
file(MAKE_DIRECTORY ${WORK})
set(header "% Version 2.21 July 2021\n% Manufacturer:\tacme\n% Model:\tX1\n")
file(WRITE ${WORK}/good.txt "${header}ACCE;0.1;5.10;0.1;8.0;6.0;3\nGYRO;0.1;5.10;0;0;0;3\nMAGN;0.1;5.10;1;2;3;0\nPOSI;0.2;1;49.46115181;11.11114911;0;100\n")
file(WRITE ${WORK}/bad.txt "${header}ACCE;0.1;5.10;0.1;8.0;6.0;3\nACCE;0.2;5.12;0.1;oops;6.0;3\n")

run(0 --help)
if(NOT out MATCHES "getsensordata")
  message(FATAL_ERROR "--help does not list the getsensordata command:\n${out}")
endif()
run(0 getsensordata --help)
if(NOT out MATCHES "--origin")
  message(FATAL_ERROR "getsensordata --help does not document --origin:\n${out}")
endif()
run(2)
run(2 getsensordata ${WORK}/good.txt ${WORK}/rec)  # --origin is required
run(2 getsensordata --origin 49.46 ${WORK}/good.txt ${WORK}/rec)  # needs LAT,LON

# Bad input: exit 1, exactly one line naming file, line and field, and no output directory.
run(1 getsensordata --origin 49.46115181,11.11114911 ${WORK}/bad.txt ${WORK}/rec_bad)
string(STRIP "${err}" err)
if(NOT err MATCHES "^mfm_import: error: .*bad\\.txt:5: field 'Acc_Y': expected a number, got 'oops'$")
  message(FATAL_ERROR "unexpected error message: '${err}'")
endif()
if(err MATCHES "\n")
  message(FATAL_ERROR "error message is more than one line: '${err}'")
endif()
if(EXISTS ${WORK}/rec_bad)
  message(FATAL_ERROR "partial output left behind at ${WORK}/rec_bad")
endif()
file(GLOB leftovers ${WORK}/rec_bad*)
if(leftovers)
  message(FATAL_ERROR "temporary output left behind: ${leftovers}")
endif()

# Success, then refusal to overwrite, then --force.
run(0 getsensordata --origin 49.46115181,11.11114911 ${WORK}/good.txt ${WORK}/rec)
foreach(f meta.json acc.csv gyro.csv mag.csv landmarks.csv)
  if(NOT EXISTS ${WORK}/rec/${f})
    message(FATAL_ERROR "missing ${f} in the imported recording")
  endif()
endforeach()
run(1 getsensordata --origin 49.46115181,11.11114911 ${WORK}/good.txt ${WORK}/rec)
if(NOT err MATCHES "already exists")
  message(FATAL_ERROR "overwrite was not refused clearly: ${err}")
endif()
run(0 getsensordata --force --origin 49.46115181,11.11114911 ${WORK}/good.txt ${WORK}/rec)
run(0 getsensordata --origin 49.46115181,11.11114911 ${WORK}/good.txt ${WORK}/rec --force)  # flag after positionals
run(2 getsensordata --origin 49.46,11.11,3 ${WORK}/good.txt ${WORK}/rec3)
run(2 getsensordata --origin 95,11 ${WORK}/good.txt ${WORK}/rec3)
run(1 getsensordata --origin 49.46115181,11.11114911 ${WORK}/missing-dir/x.txt ${WORK}/rec2)
