#pragma once
/// @file io/aalto.hpp
/// Reader of the Aalto robot-mapped magnetic field data (Solin et al., IEEE T-RO 34(4), 2018; the
/// authors' repository AaltoML/magnetic-data; see ../shared/data/README.md).
///
/// One sensor folder (e.g. `invensense/`, `nexus/`) holds sequences N = 1, 2, ... as three files
/// without header rows, one sample per line, comma-separated, every line ending in '\n' (a CR
/// before it is tolerated):
///   N-time.csv  t            seconds since the start; must increase strictly
///   N-loc.csv   x, y         position [m] (Vicon), in the data set's horizontal world frame
///   N-mag.csv   bx, by, bz   field [uT], calibrated and rotated into the world frame by the authors
/// The three files must have the same number of lines. Fields are decimal numbers (spaces around
/// them ignored); an empty line, an empty, non-numeric or non-finite field, a missing or extra
/// field, a last line without its newline and differing line counts are errors naming file, line
/// and field (`t_s`; `x_m`, `y_m`; `bx_uT`, `by_uT`, `bz_uT`). Files may be gzip-compressed.
///
/// Frames: x, y are taken as the map's x, y and the field's components as the map's (x, y, z)
/// components, which need not be east, north, up: the data set's world frame is its own.

#include <filesystem>
#include <string>
#include <vector>

#include "mfm/io/field_samples.hpp"

namespace mfm::io {

/// Paths of sequence `sequence` in a sensor folder: {N-time.csv, N-loc.csv, N-mag.csv}.
struct AaltoSequenceFiles {
  std::filesystem::path time, loc, mag;
};
AaltoSequenceFiles aalto_sequence_files(const std::filesystem::path& sensor_dir, int sequence);

/// Parses one sequence's three file texts (labels name them in errors). Throws InputError.
std::vector<FieldSample> parse_aalto_sequence(const std::string& time_text, const std::string& loc_text,
                                              const std::string& mag_text, const std::string& time_label,
                                              const std::string& loc_label, const std::string& mag_label);

/// Reads sequence `sequence` of a sensor folder. Throws InputError (a missing file is line 0).
std::vector<FieldSample> read_aalto_sequence(const std::filesystem::path& sensor_dir, int sequence);

}  // namespace mfm::io
