#pragma once
// Shared entry point of the mfm_* tools: one-line errors on stderr and a non-zero exit code.
//   0  success
//   1  bad input or a failure while running (the message names file, line and field)
//   2  command-line usage error (CLI11 prints the reason and the --help hint)

#include <CLI/CLI.hpp>
#include <exception>
#include <iostream>
#include <string>

#include "mfm/io/error.hpp"
#include "mfm/io/text_file.hpp"

namespace mfm::app {

// SIGINT, SIGTERM and SIGHUP remove the run's temporaries before the tool ends (outputs are all
// or nothing: io::OutputSet).
template <class Run>
int guarded_main(const char* tool, CLI::App& cli, int argc, char** argv, Run&& run) {
  mfm::io::remove_temporaries_on_signals(tool);
  try {
    cli.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    const int code = cli.exit(e);
    return code == 0 ? 0 : 2;
  }
  try {
    run();
    return 0;
  } catch (const mfm::io::InputError& e) {
    std::cerr << tool << ": error: " << e.what() << '\n';
  } catch (const std::exception& e) {
    std::cerr << tool << ": error: " << e.what() << '\n';
  }
  return 1;
}

}  // namespace mfm::app
