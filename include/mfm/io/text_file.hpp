#pragma once
/// @file io/text_file.hpp
/// Whole-file reading (plain or gzip, detected by content) and the tools' outputs: atomic writing,
/// --force that replaces only an output of the same kind, several outputs written all or nothing,
/// and no temporary left behind by an interrupted run (docs/formats.md, "Outputs").

#include <filesystem>
#include <functional>
#include <string>
#include <string_view>
#include <vector>

namespace mfm::io {

/// Whether `s` is well-formed UTF-8 (no overlong forms, surrogates or code points beyond
/// U+10FFFF): text kept from an input and written into JSON must be.
bool valid_utf8(std::string_view s);

/// Reads a whole file into memory. gzip-compressed files are decompressed transparently (zlib),
/// whatever their name. Throws InputError (line 0) if the file cannot be opened or is corrupt.
std::string read_text_file(const std::filesystem::path& path);

/// Writes `content` to `path` atomically: into a temporary file beside it, then renamed, so a
/// reader never sees a partial file. Replaces an existing file without asking (the callers check
/// first: check_can_write). Throws std::runtime_error naming `path` on failure (nothing is left
/// behind).
void write_file_atomic(const std::filesystem::path& path, const std::string& content);

/// What an output of the tools is. `--force` replaces an existing path only when it holds an
/// output of the same kind, recognised by its content (what an mfm tool writes), never another
/// file or folder of the user's.
enum class OutputKind {
  kRecording,   ///< a recording directory: meta.json with "format": "mfm-recording"
  kScenario,    ///< a simulated scenario directory: scenario.json with "format": "mfm-scenario"
  kMap,         ///< a map file: "format": "mfm-map"
  kSearchDump,  ///< a search dump: "format": "mfm-search-dump"
  kTrackCsv,    ///< a trajectory CSV: header t_s,x_m,y_m,...
  kMatchLog,    ///< a match log CSV: header t_s,status,accepted,...
  kCdfCsv,      ///< an error CDF CSV: header error_m,fraction
  kPng,         ///< a PNG image
};

/// "recording directory", "map file", ... (for messages).
const char* output_kind_name(OutputKind kind);

/// True if `path` exists and holds an output of `kind` (by the content test above).
bool is_output_of_kind(const std::filesystem::path& path, OutputKind kind);

/// The tools' check before they write an output of `kind` at `path` (their --force is
/// `overwrite`). Throws std::runtime_error naming `path` if it exists and `overwrite` is false
/// ("already exists (use --force to replace it)"), or if it exists and is not an output of `kind`
/// (never replaced, even with --force). Also removes the temporaries that an interrupted
/// (killed) earlier run left beside `path`.
void check_can_write(const std::filesystem::path& path, bool overwrite, OutputKind kind);

/// Creates directory `dir` (an output of `kind`) atomically: `fill` writes into a fresh temporary
/// directory beside it, which is renamed to `dir` only when `fill` returns. If `fill` throws, the
/// temporary directory is removed and the exception propagates; `dir` is untouched. An existing
/// `dir` is replaced as a whole if check_can_write(dir, overwrite, kind) allows it. Missing parent
/// directories are created.
void write_directory_atomic(const std::filesystem::path& dir, bool overwrite, OutputKind kind,
                            const std::function<void(const std::filesystem::path& tmp_dir)>& fill);

/// The outputs of one command, written all or nothing.
///   OutputSet out(force, {inputs...});
///   out.declare(track_csv, OutputKind::kTrackCsv);      // every output, before the work
///   ... the work ...
///   out.stage(track_csv, [&](const fs::path& tmp) { write_track_csv(..., tmp, ...); });
///   out.commit();                                        // every output moves into place
/// declare() refuses (std::runtime_error naming the path) an output that is one of the inputs, a
/// directory holding one or an existing file inside an input directory, an output declared twice, and an existing path that check_can_write
/// refuses. stage() runs a writer on a fresh temporary path beside the output (errors naming the
/// temporary are re-thrown naming the output). If the command fails before commit(), or is
/// interrupted by SIGINT/SIGTERM/SIGHUP (remove_temporaries_on_signals), no output is touched and
/// every temporary is removed; commit() itself is not interrupted by those signals, and if one of
/// its moves fails it puts back what it has moved.
class OutputSet {
 public:
  explicit OutputSet(bool overwrite, std::vector<std::filesystem::path> inputs = {});
  ~OutputSet();
  OutputSet(const OutputSet&) = delete;
  OutputSet& operator=(const OutputSet&) = delete;

  void declare(const std::filesystem::path& path, OutputKind kind);
  void stage(const std::filesystem::path& path, const std::function<void(const std::filesystem::path& tmp)>& write);
  /// stage() of a file with this content.
  void stage_file(const std::filesystem::path& path, const std::string& content);
  void commit();

 private:
  struct Output {
    std::filesystem::path path, tmp;
    OutputKind kind;
    bool staged = false;
  };
  Output& find(const std::filesystem::path& path);
  void discard() noexcept;

  bool overwrite_;
  std::vector<std::filesystem::path> inputs_;
  std::vector<Output> outputs_;
  std::vector<std::filesystem::path> created_dirs_;  ///< parents this set created (removed on failure)
  bool committed_ = false;
};

/// For the tools' main(): blocks SIGINT, SIGTERM and SIGHUP in the calling thread (call it before
/// any other thread starts, so that all inherit the mask) and starts a thread that, when one of
/// them arrives, removes every temporary file and directory this process has open for its outputs
/// (write_file_atomic, write_directory_atomic, OutputSet), prints "<tool>: interrupted" and ends
/// the process by that signal. Once per process; later calls do nothing.
void remove_temporaries_on_signals(const char* tool);

}  // namespace mfm::io
