#pragma once
// Shared entry point of the mfm_* tools: one-line errors on stderr and a non-zero exit code.
//   0  success
//   1  bad input or a failure while running (the message names file, line and field)
//   2  command-line usage error (CLI11 prints the reason and the --help hint): an unknown option,
//      a value out of its range, NaN or inf for any number

#include <CLI/CLI.hpp>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <exception>
#include <iostream>
#include <string>

#include "mfm/io/error.hpp"
#include "mfm/io/text_file.hpp"

namespace mfm::app {

/// A number option's range check: [lo, hi], or (lo, hi] when `open_below`. Unlike CLI::Range it
/// refuses NaN.
inline CLI::Validator NumberIn(double lo, double hi, bool open_below) {
  char desc[96];
  std::snprintf(desc, sizeof desc, "%s%g - %g]", open_below ? "(" : "[", lo, hi);
  return CLI::Validator(
      [lo, hi, open_below](std::string& s) -> std::string {
        char* end = nullptr;
        const double v = std::strtod(s.c_str(), &end);
        if (s.empty() || end != s.c_str() + s.size()) return "'" + s + "' is not a number";
        if (!((open_below ? v > lo : v >= lo) && v <= hi)) {
          char buf[128];
          std::snprintf(buf, sizeof buf, "%s is outside %s%g, %g]", s.c_str(), open_below ? "(" : "[", lo, hi);
          return buf;
        }
        return {};
      },
      desc);
}
/// [lo, hi].
inline CLI::Validator Within(double lo, double hi) { return NumberIn(lo, hi, false); }
/// (0, hi]: a positive number up to hi.
inline CLI::Validator PositiveUpTo(double hi) { return NumberIn(0.0, hi, true); }

namespace detail {
// Every floating-point option given (each element of a list too) must be a finite number: NaN and
// inf are usage errors, whatever the option's own check. Returns the error, or "".
inline std::string non_finite_option(const CLI::App& app) {
  for (const CLI::Option* o : app.get_options()) {
    if (o->get_type_name().rfind("FLOAT", 0) != 0) continue;
    for (const std::string& r : o->results()) {
      char* end = nullptr;
      const double v = std::strtod(r.c_str(), &end);
      if (r.empty() || end != r.c_str() + r.size() || !std::isfinite(v))
        return o->get_name() + ": '" + r + "' is not a finite number";
    }
  }
  for (const CLI::App* sub : app.get_subcommands()) {
    std::string e = non_finite_option(*sub);
    if (!e.empty()) return e;
  }
  return {};
}
}  // namespace detail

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
  if (const std::string e = detail::non_finite_option(cli); !e.empty()) {
    std::cerr << tool << ": " << e << "\nRun with --help for more information.\n";
    return 2;
  }
  try {
    run();
    return 0;
  } catch (const CLI::Error& e) {  // a usage error found while reading the options (e.g. --init X,Y)
    std::cerr << tool << ": " << e.what() << "\nRun with --help for more information.\n";
    return 2;
  } catch (const mfm::io::InputError& e) {
    std::cerr << tool << ": error: " << e.what() << '\n';
  } catch (const std::exception& e) {
    std::cerr << tool << ": error: " << e.what() << '\n';
  }
  return 1;
}

}  // namespace mfm::app
