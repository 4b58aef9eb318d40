#pragma once
/// @file io/text_file.hpp
/// Whole-file reading (plain or gzip, detected by content) and atomic writing.

#include <filesystem>
#include <functional>
#include <string>

namespace mfm::io {

/// Reads a whole file into memory. gzip-compressed files are decompressed transparently (zlib),
/// whatever their name. Throws InputError (line 0) if the file cannot be opened or is corrupt.
std::string read_text_file(const std::filesystem::path& path);

/// Writes `content` to `path` atomically: into a temporary file beside it, then renamed, so a
/// reader never sees a partial file. Throws std::runtime_error on failure (nothing is left behind).
void write_file_atomic(const std::filesystem::path& path, const std::string& content);

/// The tools' check before they write an output: throws std::runtime_error
/// "<path>: already exists (use --force to replace it)" if `path` exists and `overwrite` (their
/// --force) is false. std::filesystem::exists(path) may throw std::filesystem::filesystem_error.
void check_can_write(const std::filesystem::path& path, bool overwrite);

/// Creates directory `dir` atomically: `fill` writes into a fresh temporary directory beside it,
/// which is renamed to `dir` only when `fill` returns. If `fill` throws, the temporary directory is
/// removed and the exception propagates; `dir` is untouched. An existing `dir` is an error (the
/// message of check_can_write) unless `overwrite` is true, in which case it is replaced as a whole.
/// Missing parent directories are created.
void write_directory_atomic(const std::filesystem::path& dir, bool overwrite,
                            const std::function<void(const std::filesystem::path& tmp_dir)>& fill);

}  // namespace mfm::io
