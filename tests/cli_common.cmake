# Shared by the CLI tests: run a command, require its exit code, leave its stdout/stderr in
# `out` / `err` of the caller (a macro, so no scope is opened).
macro(expect_exit expect_code)
  execute_process(COMMAND ${ARGN} RESULT_VARIABLE _code OUTPUT_VARIABLE out ERROR_VARIABLE err)
  if(NOT _code EQUAL ${expect_code})
    message(FATAL_ERROR "${ARGN}: exit ${_code}, expected ${expect_code}\nstdout: ${out}\nstderr: ${err}")
  endif()
endmacro()
# The last command's stderr is one line "<ERROR_TOOL>: error: <pattern>..." (set ERROR_TOOL to the
# tool's name first; a function: the pattern's escapes are kept as written).
function(expect_one_line_error pattern)
  string(STRIP "${err}" e)
  if(NOT e MATCHES "^${ERROR_TOOL}: error: ${pattern}" OR e MATCHES "\n")
    message(FATAL_ERROR "unexpected error message: '${e}' (expected '${ERROR_TOOL}: error: ${pattern}')")
  endif()
endfunction()
