#pragma once
/// @file io/wifi_csv.hpp
/// The recording's Wi-Fi stream, wifi.csv (docs/formats.md): one row per access point heard in a
/// scan, `t_s,bssid,freq_MHz,rss_dBm`. Unlike the numeric streams (io/csv.hpp) a scan's rows share
/// its time, so time only has to be non-decreasing, and the BSSID column is text. An access point
/// heard twice in one scan is an error.

#include <string>
#include <string_view>
#include <vector>

#include "mfm/io/recording.hpp"

namespace mfm::io {

/// Physical ranges of a reading: a value outside them is a broken or foreign file.
inline constexpr double kMinWifiRssDbm = -150, kMaxWifiRssDbm = 20;
inline constexpr double kMaxWifiFreqMHz = 100000;  // 60 GHz Wi-Fi is 58-70 GHz

/// The header row of wifi.csv.
inline constexpr std::string_view kWifiHeader = "t_s,bssid,freq_MHz,rss_dBm";

/// Parses wifi.csv's text (`file_label` names it in errors). Throws InputError naming line and field.
std::vector<WifiReading> parse_wifi_csv(std::string_view text, const std::string& file_label);

/// Formats readings as wifi.csv (numbers in the shortest form that reads back the same).
/// Throws InputError (file "wifi.csv") on readings that would not read back.
std::string format_wifi_csv(const std::vector<WifiReading>& readings);

/// Median interval between successive scans as a rate [Hz] (0 for fewer than two scans).
double wifi_scan_rate_hz(const std::vector<WifiReading>& readings);

}  // namespace mfm::io
