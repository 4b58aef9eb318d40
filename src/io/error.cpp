#include "mfm/io/error.hpp"

#include <utility>

namespace mfm::io {

InputError::InputError(std::string file, std::size_t line, std::string field,
                       const std::string& message)
    : std::runtime_error(file + ":" + std::to_string(line) + ":" +
                         (field.empty() ? std::string() : " field '" + field + "':") + " " + message),
      file_(std::move(file)),
      line_(line),
      field_(std::move(field)),
      message_(message) {}

}  // namespace mfm::io
