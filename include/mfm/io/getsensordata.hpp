#pragma once
/// @file io/getsensordata.hpp
/// Importer of GetSensorData (LOPSI, CAR-CSIC) Android logfiles, v2.x, as used by the IPIN
/// competition's smartphone tracks.

#include <cstddef>
#include <filesystem>
#include <map>
#include <string>

#include "mfm/io/recording.hpp"

namespace mfm::io {

struct GetSensorDataOptions {
  GeodeticOrigin origin;  ///< origin of the local ENU frame (required by the format's users)
};

/// What the importer did, for the user's summary and the recording's provenance.
struct GetSensorDataReport {
  std::size_t lines = 0;
  std::map<std::string, std::size_t> skipped_records;  ///< record type -> count (BLE4, GNSS, PRES, ...)
  std::map<std::string, double> clock_offset_s;        ///< stream -> AppTimestamp - SensorTimestamp
  std::map<std::string, double> max_gap_s;              ///< stream -> largest sample spacing
  std::map<std::string, std::size_t> duplicates;       ///< stream -> byte-identical repeated records dropped
  std::map<std::string, std::size_t> clock_outliers;   ///< stream -> samples left out of the clock offset
};

/// Imports a GetSensorData logfile (plain or gzip). ACCE, GYRO, MAGN and AHRS samples are put on
/// the common AppTimestamp clock through their accurate SensorTimestamp: t = SensorTimestamp +
/// offset, with the per-stream offset = min(AppTimestamp - SensorTimestamp) (delivery latency is
/// never negative) over the samples within 0.5 s below the median difference (a glitched App time
/// is left out and counted). A record byte-identical to its stream's previous one is dropped and
/// counted (provenance `duplicate_records_dropped`); a value beyond the physical range of its
/// quantity (io/csv.hpp physical_limit) is an error. POSI landmarks keep their AppTimestamp and are converted from WGS-84 to the
/// local ENU frame about `options.origin` (GeographicLib::LocalCartesian); their floor is kept.
/// WIFI readings keep their AppTimestamp (the scan's time; every reading of a scan shares it) and
/// become the recording's wifi stream; SSIDs are not kept. Other record types are skipped and counted. Throws InputError naming file, line and field.
Recording import_getsensordata(const std::filesystem::path& logfile,
                               const GetSensorDataOptions& options,
                               GetSensorDataReport* report = nullptr);

/// The same on the log's text (already decompressed): `label` names it in errors, `source_file`
/// goes into the provenance.
Recording parse_getsensordata(const std::string& text, const std::string& label, const std::string& source_file,
                              const GetSensorDataOptions& options, GetSensorDataReport* report = nullptr);

}  // namespace mfm::io
