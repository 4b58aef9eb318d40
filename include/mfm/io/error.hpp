#pragma once
/// @file io/error.hpp
/// The one error type of mfm's readers and tools: a bad input names file, line and field.

#include <cstddef>
#include <stdexcept>
#include <string>

namespace mfm::io {

/// Thrown by readers on bad input. what() is one line: "FILE:LINE: field 'F': MESSAGE"
/// (line 0 means the whole file, an empty field means the whole line).
class InputError : public std::runtime_error {
 public:
  InputError(std::string file, std::size_t line, std::string field, const std::string& message);
  const std::string& file() const { return file_; }
  std::size_t line() const { return line_; }
  const std::string& field() const { return field_; }
  /// The message without the location prefix.
  const std::string& message() const { return message_; }

 private:
  std::string file_;
  std::size_t line_;
  std::string field_;
  std::string message_;
};

}  // namespace mfm::io
