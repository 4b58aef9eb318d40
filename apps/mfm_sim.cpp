// mfm_sim: simulated floors, walkers and phones with ground truth, in the recording format.
#include <chrono>
#include <iostream>
#include <sstream>
#include <string>
#include <vector>

#include "app_main.hpp"
#include "mfm/sim/scenario.hpp"
#include "mfm/version.hpp"

int main(int argc, char** argv) {
  CLI::App cli{"Simulate magnetic-field-matching recordings with ground truth (docs/simulation.md)."};
  cli.set_version_flag("--version", mfm::kVersionString);
  cli.require_subcommand(1);

  auto* scen = cli.add_subcommand("scenario", "Write the default scenario: one survey walk and test walks");
  mfm::sim::ScenarioOptions opt;
  std::string out;
  bool force = false;
  scen->add_option("--out", out, "Directory to create (survey/, tests/, scenario.json)")->required();
  scen->add_option("--seed", opt.seed, "Random seed: the same seed gives the same bytes")->capture_default_str();
  scen->add_option("--phones", opt.test_phones, "Phone profiles of the test walks (see 'mfm_sim profiles')")
      ->delimiter(',')
      ->capture_default_str();
  scen->add_option("--tests-per-phone", opt.tests_per_phone, "Test walks per phone")->check(CLI::Range(0, 100))->capture_default_str();
  scen->add_option("--survey-phone", opt.survey_phone, "Phone profile of the survey walk")->capture_default_str();
  scen->add_option("--survey-seed", opt.survey_seed,
                   "Seed of the survey walk only (walker, noise, biases; 0: --seed); the field is --seed's, so "
                   "surveys with different survey seeds map one floor (Table I)")
      ->capture_default_str();
  scen->add_option("--lane-spacing", opt.lane_spacing_m, "Survey lane spacing [m]")->check(CLI::Range(0.5, 5.0))->capture_default_str();
  scen->add_flag("--force", force, "Replace --out if it exists");
  bool no_survey = false;
  scen->add_flag("--no-survey", no_survey, "Only the test walks (and the true-field map)");

  auto* prof = cli.add_subcommand("profiles", "List the phone profiles");

  return mfm::app::guarded_main("mfm_sim", cli, argc, argv, [&] {
    if (*prof) {
      for (const auto& p : mfm::sim::phone_profiles())
        std::cout << p.name << "\t" << p.manufacturer << " " << p.model << "\tIMU " << p.imu.rate_hz << " Hz, mag "
                  << p.mag_rate_hz << " Hz, hard iron " << p.hard_iron_min_uT << "-" << p.hard_iron_max_uT << " uT\n";
      return;
    }
    for (const auto& name : opt.test_phones) (void)mfm::sim::phone_profile(name);  // fail early on a typo
    (void)mfm::sim::phone_profile(opt.survey_phone);
    opt.include_survey = !no_survey;
    const auto t0 = std::chrono::steady_clock::now();
    std::size_t n = 0;
    const std::size_t total = (opt.include_survey ? 1 : 0) + opt.test_phones.size() * static_cast<std::size_t>(opt.tests_per_phone);
    mfm::sim::write_scenario(opt, out, force, [&](const std::string& name) {
      std::cerr << "mfm_sim: [" << ++n << "/" << total << "] " << name << '\n';
    });
    const double secs = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    std::cerr << "mfm_sim: wrote " << total << " recordings to " << out << " in " << secs << " s (seed " << opt.seed << ")\n";
  });
}
