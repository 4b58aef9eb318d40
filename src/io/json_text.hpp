#pragma once
// The library's reading of JSON text (maps, meta.json, search dumps): nesting bounded, and the
// parser's messages without nlohmann's "[json.exception...]" prefix. Internal to src/.

#include <nlohmann/json.hpp>
#include <exception>
#include <stdexcept>
#include <string>

namespace mfm::io::detail {

/// Deeper nesting is refused: the formats nest 4 levels at most, and a deeply nested file (a
/// hostile one) must not cost the reader its stack.
constexpr int kMaxJsonDepth = 32;

/// An exception's message without nlohmann's "[json.exception.<kind>.<id>] " prefix.
inline std::string json_message(const std::exception& e) {
  std::string m = e.what();
  if (!m.empty() && m.front() == '[') {
    const std::size_t close = m.find("] ");
    if (close != std::string::npos) m.erase(0, close + 2);
  }
  return m;
}

/// Parses `text`; throws std::runtime_error with a message fit for "<file>: not valid JSON: ..."
/// on invalid JSON or nesting deeper than kMaxJsonDepth.
inline nlohmann::json parse_json(const std::string& text) {
  try {
    return nlohmann::json::parse(text, [](int depth, nlohmann::json::parse_event_t, nlohmann::json&) {
      if (depth > kMaxJsonDepth)
        throw std::runtime_error("nested deeper than " + std::to_string(kMaxJsonDepth) + " levels");
      return true;
    });
  } catch (const nlohmann::json::exception& e) {
    throw std::runtime_error(json_message(e));
  }
}

}  // namespace mfm::io::detail
