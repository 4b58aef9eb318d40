# Shared by the CLI tests: run a command, require its exit code, leave its stdout/stderr in
# `out` / `err` of the caller (a macro, so no scope is opened).
macro(expect_exit expect_code)
  execute_process(COMMAND ${ARGN} RESULT_VARIABLE _code OUTPUT_VARIABLE out ERROR_VARIABLE err)
  if(NOT _code EQUAL ${expect_code})
    message(FATAL_ERROR "${ARGN}: exit ${_code}, expected ${expect_code}\nstdout: ${out}\nstderr: ${err}")
  endif()
endmacro()
