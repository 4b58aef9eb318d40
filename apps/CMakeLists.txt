# Thin command-line front ends: parse options, call mfm::mfm, report. No algorithm here.
function(mfm_app name)
  add_executable(${name} ${name}.cpp)
  target_link_libraries(${name} PRIVATE mfm::mfm CLI11::CLI11)
  target_compile_options(${name} PRIVATE ${MFM_WARNINGS})
  if(MFM_INSTALL)
    install(TARGETS ${name} RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
  endif()
endfunction()

mfm_app(mfm_import)
mfm_app(mfm_sim)
mfm_app(mfm_eval)
mfm_app(mfm_locate)
