#include "mfm/io/wifi_csv.hpp"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <unordered_set>

#include "mfm/io/error.hpp"

namespace mfm::io {

namespace {

double number_field(std::string_view s, const std::string& file, std::size_t line, const char* field) {
  double v = 0;
  const auto [ptr, ec] = std::from_chars(s.data(), s.data() + s.size(), v);
  if (s.empty() || ec != std::errc() || ptr != s.data() + s.size())
    throw InputError(file, line, field, "expected a number, got '" + std::string(s.substr(0, 40)) + "'");
  if (!std::isfinite(v)) throw InputError(file, line, field, "expected a finite number");
  return v;
}

void append_number(std::string& out, double v) {
  char buf[32];
  const auto res = std::to_chars(buf, buf + sizeof buf, v);
  out.append(buf, res.ptr);
}

}  // namespace

std::string format_bssid(std::uint64_t bssid) {
  char buf[18];
  std::snprintf(buf, sizeof buf, "%02x:%02x:%02x:%02x:%02x:%02x", unsigned(bssid >> 40 & 0xff),
                unsigned(bssid >> 32 & 0xff), unsigned(bssid >> 24 & 0xff), unsigned(bssid >> 16 & 0xff),
                unsigned(bssid >> 8 & 0xff), unsigned(bssid & 0xff));
  return buf;
}

std::optional<std::uint64_t> parse_bssid(std::string_view s) {
  if (s.size() != 17) return std::nullopt;
  std::uint64_t v = 0;
  for (std::size_t i = 0; i < 17; ++i) {
    const char c = s[i];
    if (i % 3 == 2) {
      if (c != ':') return std::nullopt;
      continue;
    }
    int d = -1;
    if (c >= '0' && c <= '9') d = c - '0';
    else if (c >= 'a' && c <= 'f') d = c - 'a' + 10;
    else if (c >= 'A' && c <= 'F') d = c - 'A' + 10;
    if (d < 0) return std::nullopt;
    v = v << 4 | static_cast<std::uint64_t>(d);
  }
  return v;
}

std::vector<WifiReading> parse_wifi_csv(std::string_view text, const std::string& file) {
  std::vector<WifiReading> out;
  std::size_t line = 0, start = 0;
  bool header = false;
  std::unordered_set<std::uint64_t> scan;  // BSSIDs of the current scan
  std::size_t scan_line = 0;
  while (start < text.size()) {
    std::size_t end = text.find('\n', start);
    if (end == std::string_view::npos)
      throw InputError(file, line + 1, "", "truncated last line (no newline at end of file)");
    std::string_view row = text.substr(start, end - start);
    start = end + 1;
    ++line;
    if (!row.empty() && row.back() == '\r') row.remove_suffix(1);
    if (!header) {
      if (row != kWifiHeader)
        throw InputError(file, line, "", "expected the header '" + std::string(kWifiHeader) + "', got '" +
                                             std::string(row.substr(0, 60)) + "'");
      header = true;
      continue;
    }
    std::string_view f[4];
    std::size_t n = 0, pos = 0;
    for (;;) {
      const std::size_t comma = row.find(',', pos);
      if (n == 4) throw InputError(file, line, "", "more than 4 fields");
      f[n++] = row.substr(pos, comma == std::string_view::npos ? std::string_view::npos : comma - pos);
      if (comma == std::string_view::npos) break;
      pos = comma + 1;
    }
    if (n != 4) throw InputError(file, line, "", "expected 4 fields (t_s,bssid,freq_MHz,rss_dBm), got " + std::to_string(n));
    WifiReading r;
    r.t_s = number_field(f[0], file, line, "t_s");
    const auto b = parse_bssid(f[1]);
    if (!b) throw InputError(file, line, "bssid", "expected six hex pairs separated by ':', got '" + std::string(f[1].substr(0, 40)) + "'");
    r.bssid = *b;
    r.freq_MHz = number_field(f[2], file, line, "freq_MHz");
    if (!(r.freq_MHz > 0 && r.freq_MHz <= kMaxWifiFreqMHz))
      throw InputError(file, line, "freq_MHz", "outside (0, 100000] MHz");
    r.rss_dBm = number_field(f[3], file, line, "rss_dBm");
    if (r.rss_dBm < kMinWifiRssDbm || r.rss_dBm > kMaxWifiRssDbm)
      throw InputError(file, line, "rss_dBm", "outside [-150, 20] dBm");
    if (!out.empty() && r.t_s < out.back().t_s)
      throw InputError(file, line, "t_s", "time goes backwards (previous row " + std::to_string(line - 1) + ")");
    if (out.empty() || r.t_s != out.back().t_s) {
      scan.clear();
      scan_line = line;
    }
    if (!scan.insert(r.bssid).second)
      throw InputError(file, line, "bssid", format_bssid(r.bssid) + " heard twice in the scan of line " + std::to_string(scan_line));
    out.push_back(r);
  }
  if (!header) throw InputError(file, 0, "", "empty file (expected the header '" + std::string(kWifiHeader) + "')");
  if (out.empty()) throw InputError(file, line, "", "no readings (an empty stream is left out of the recording)");
  return out;
}

std::string format_wifi_csv(const std::vector<WifiReading>& readings) {
  std::string out(kWifiHeader);
  out += '\n';
  for (const WifiReading& r : readings) {
    append_number(out, r.t_s);
    out += ',';
    out += format_bssid(r.bssid);
    out += ',';
    append_number(out, r.freq_MHz);
    out += ',';
    append_number(out, r.rss_dBm);
    out += '\n';
  }
  parse_wifi_csv(out, "wifi.csv");  // everything written must read back
  return out;
}

double wifi_scan_rate_hz(const std::vector<WifiReading>& readings) {
  std::vector<double> t;
  for (const WifiReading& r : readings)
    if (t.empty() || r.t_s != t.back()) t.push_back(r.t_s);
  return median_rate_hz(t);
}

}  // namespace mfm::io
