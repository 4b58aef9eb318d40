"""mfm: indoor positioning of smartphones by magnetic field matching.

The C++ library's functions (module mfm._mfm): read_recording, read_map, read_trajectory,
build_map, compare_maps, locate, position_errors, error_stats, true_start, simulate_scenario; the
classes Recording, Map and OutputSet; and InputError (a ValueError naming the bad file, line and
field). Figures: mfm.plots (matplotlib), and `python -m mfm` (mfm.cli) drawing them from files.
The paper's protocol over a simulated scenario: mfm.protocol.
"""

from ._mfm import (  # noqa: F401
    InputError,
    Map,
    OutputSet,
    Recording,
    __version__,
    build_map,
    compare_maps,
    error_stats,
    locate,
    position_errors,
    read_map,
    read_recording,
    read_trajectory,
    simulate_scenario,
    true_start,
)

MODES = ("pdr", "mfm", "mfm-pdr", "amfm-pdr")
"""The paper's four modes (Section VI-C), as locate(mode=...) names them."""
