#pragma once
// The library's reading of JSON text (maps, meta.json, search dumps): nesting bounded, and the
// parser's messages without nlohmann's "[json.exception...]" prefix. Internal to src/.

#include <nlohmann/json.hpp>
#include <cstddef>
#include <cstdint>
#include <exception>
#include <stdexcept>
#include <string>
#include <vector>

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

/// One element of a numeric array read outside the tree (parse_json_columns()).
struct JsonScalar {
  enum class Kind : std::uint8_t { kNull, kFloat, kUnsigned, kInteger, kOther };
  double value = 0;
  Kind kind = Kind::kNull;
  /// The element as a tree value, for the readers' checks and their messages: null, the number
  /// (an integer as an integer), or a string standing for anything else (a string, a boolean,
  /// an array or an object: none of them a number).
  nlohmann::json to_json() const {
    switch (kind) {
      case Kind::kNull: return nullptr;
      case Kind::kFloat: return value;
      case Kind::kUnsigned:  // 2^64 - 1 rounds up to 2^64 as a double, beyond the type
        return value >= 18446744073709551615.0 ? ~std::uint64_t(0) : static_cast<std::uint64_t>(value);
      case Kind::kInteger: return static_cast<std::int64_t>(value);
      case Kind::kOther: break;
    }
    return "not a number";
  }
};

/// Parses `text` as parse_json() does, except that the elements of the arrays at
/// `object_key`.`names[c]` (members of the root object's member `object_key`) go into
/// (*columns)[c] instead of the tree, where those arrays stay empty. For a file whose bulk is a few
/// long numeric arrays (a map's layers: 3 x 10^5 values and more), no tree node per number: about
/// a third of the time and memory of the tree. A member given twice keeps the last, as in the tree.
inline nlohmann::json parse_json_columns(const std::string& text, const char* object_key,
                                         const std::vector<std::string>& names,
                                         std::vector<std::vector<JsonScalar>>* columns) {
  using json = nlohmann::json;
  struct Handler : nlohmann::json_sax<json> {
    json root;
    nlohmann::detail::json_sax_dom_parser<json> dom{root, true};
    const char* object_key;
    const std::vector<std::string>* names;
    std::vector<std::vector<JsonScalar>>* columns;
    int depth = 0;              // open arrays and objects
    bool in_key_object = false;  // inside root.object_key (depth 2)
    std::string key1, key2;      // the current member's key at depth 1 and 2
    int column = -1;             // the column being read (its array open at depth 3), or -1
    int skip = 0;                // inside an element of that array that is an array or object

    // Opens an array or object. Inside a column it is one element (kOther) whose content is
    // skipped: true, handled here.
    bool open_in_column() {
      if (++depth > kMaxJsonDepth)
        throw std::runtime_error("nested deeper than " + std::to_string(kMaxJsonDepth) + " levels");
      if (column < 0) return false;
      if (skip == 0) add(JsonScalar::Kind::kOther, 0);
      ++skip;
      return true;
    }
    bool add(JsonScalar::Kind kind, double v) {
      if (skip == 0) (*columns)[static_cast<std::size_t>(column)].push_back({v, kind});
      return true;
    }
    bool null() override { return column >= 0 ? add(JsonScalar::Kind::kNull, 0) : dom.null(); }
    bool boolean(bool b) override { return column >= 0 ? add(JsonScalar::Kind::kOther, 0) : dom.boolean(b); }
    bool number_integer(number_integer_t v) override {
      return column >= 0 ? add(JsonScalar::Kind::kInteger, static_cast<double>(v)) : dom.number_integer(v);
    }
    bool number_unsigned(number_unsigned_t v) override {
      return column >= 0 ? add(JsonScalar::Kind::kUnsigned, static_cast<double>(v)) : dom.number_unsigned(v);
    }
    bool number_float(number_float_t v, const string_t& s) override {
      return column >= 0 ? add(JsonScalar::Kind::kFloat, v) : dom.number_float(v, s);
    }
    bool string(string_t& s) override { return column >= 0 ? add(JsonScalar::Kind::kOther, 0) : dom.string(s); }
    bool binary(binary_t& b) override { return column >= 0 ? add(JsonScalar::Kind::kOther, 0) : dom.binary(b); }
    bool start_object(std::size_t n) override {
      if (open_in_column()) return true;
      in_key_object = depth == 2 && key1 == object_key;
      return dom.start_object(n);
    }
    bool key(string_t& k) override {
      if (column >= 0) return true;
      if (depth == 1) key1 = k;
      if (depth == 2) key2 = k;
      return dom.key(k);
    }
    bool end_object() override {
      --depth;
      if (column >= 0) {
        --skip;
        return true;
      }
      if (depth == 1) in_key_object = false;
      return dom.end_object();
    }
    bool start_array(std::size_t n) override {
      if (open_in_column()) return true;
      if (depth == 3 && in_key_object)
        for (std::size_t c = 0; c < names->size(); ++c)
          if ((*names)[c] == key2) {
            column = static_cast<int>(c);
            (*columns)[c].clear();
          }
      return dom.start_array(n);
    }
    bool end_array() override {
      --depth;
      if (column >= 0) {
        if (skip > 0) {
          --skip;
          return true;
        }
        column = -1;
      }
      return dom.end_array();
    }
    bool parse_error(std::size_t, const std::string&, const nlohmann::detail::exception& e) override {
      throw std::runtime_error(json_message(e));
    }
  };
  columns->assign(names.size(), {});
  Handler h;
  h.object_key = object_key;
  h.names = &names;
  h.columns = columns;
  json::sax_parse(text, &h);
  return std::move(h.root);
}

}  // namespace mfm::io::detail
