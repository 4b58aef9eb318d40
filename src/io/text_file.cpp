#include "mfm/io/text_file.hpp"

#include <pthread.h>
#include <signal.h>
#include <unistd.h>
#include <zlib.h>

#include <algorithm>
#include <atomic>
#include <cctype>
#include <cerrno>
#include <csignal>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <mutex>
#include <stdexcept>
#include <system_error>
#include <thread>
#include <utility>
#include <vector>

#include "mfm/io/error.hpp"

namespace mfm::io {

namespace fs = std::filesystem;

std::string read_text_file(const fs::path& path) {
  const std::string label = path.string();
  std::error_code ec;
  if (fs::is_directory(path, ec)) throw InputError(label, 0, "", "is a directory, expected a file");
  // gzread reads gzip streams and passes any other content through unchanged.
  gzFile f = gzopen(label.c_str(), "rb");
  if (!f) throw InputError(label, 0, "", std::string("cannot open: ") + std::strerror(errno));
  gzbuffer(f, 1 << 17);
  std::string out;
  char buf[1 << 16];
  for (;;) {
    const int n = gzread(f, buf, sizeof buf);
    if (n < 0) {
      int err = 0;
      const std::string what = gzerror(f, &err);
      gzclose(f);
      throw InputError(label, 0, "", "corrupt or truncated compressed file (" + what + ")");
    }
    if (n == 0) break;
    out.append(buf, static_cast<std::size_t>(n));
  }
  // A gzip file cut short reads as end of file with Z_BUF_ERROR pending.
  int err = 0;
  gzerror(f, &err);
  gzclose(f);
  if (err != Z_OK && err != Z_STREAM_END)
    throw InputError(label, 0, "", "corrupt or truncated compressed file");
  return out;
}

// --- temporaries ---------------------------------------------------------------------------
// Every temporary made for an output is registered here, so that remove_temporaries_on_signals()
// can remove them; commit() holds the lock while it moves outputs into place, so a signal waits.

namespace {

struct Temporaries {
  std::recursive_mutex mu;
  std::vector<std::string> paths;
};

Temporaries& temporaries() {
  static auto* t = new Temporaries;  // never destroyed: the signal thread may use it at exit
  return *t;
}

/// `target` + ".<tag>.<pid>.<n>", registered. tag "tmp": a new output being written; "old": an
/// output being replaced, moved aside until the new one is in place.
fs::path new_temporary(const fs::path& target, const char* tag) {
  static std::atomic<unsigned> counter{0};
  const fs::path p = target.string() + "." + tag + "." + std::to_string(::getpid()) + "." + std::to_string(counter++);
  std::lock_guard<std::recursive_mutex> lock(temporaries().mu);
  temporaries().paths.push_back(p.string());
  return p;
}

void forget_temporary(const fs::path& p) {
  std::lock_guard<std::recursive_mutex> lock(temporaries().mu);
  auto& v = temporaries().paths;
  v.erase(std::remove(v.begin(), v.end(), p.string()), v.end());
}

/// Removes (unless released) and unregisters a temporary.
struct TemporaryGuard {
  fs::path path;
  bool keep = false;
  ~TemporaryGuard() {
    std::error_code ec;
    if (!keep) fs::remove_all(path, ec);
    forget_temporary(path);
  }
};

/// "dir/" -> "dir", "a/./b" -> "a/b".
fs::path clean(const fs::path& p) {
  fs::path q = p.lexically_normal();
  if (!q.has_filename() && q.has_parent_path()) q = q.parent_path();
  return q;
}

bool process_is_gone(long pid) { return pid > 0 && ::kill(static_cast<pid_t>(pid), 0) == -1 && errno == ESRCH; }

/// Removes what a killed run left beside `target`: "<name>.tmp.<pid>.<n>" of a process that is
/// gone; "<name>.old.<pid>.<n>" (an output moved aside while being replaced) is put back if
/// `target` is missing, else removed.
void remove_stale_temporaries(const fs::path& target) {
  const fs::path t = clean(target);
  const std::string name = t.filename().string();
  if (name.empty() || name == "." || name == "..") return;
  const fs::path parent = t.has_parent_path() ? t.parent_path() : fs::path(".");
  std::error_code ec;
  fs::directory_iterator it(parent, fs::directory_options::skip_permission_denied, ec);
  if (ec) return;
  std::vector<std::pair<fs::path, bool>> stale;  // (path, is "old")
  for (; it != fs::directory_iterator(); it.increment(ec)) {
    if (ec) return;
    const std::string f = it->path().filename().string();
    for (const char* tag : {".tmp.", ".old."}) {
      const std::string prefix = name + tag;
      if (f.compare(0, prefix.size(), prefix) != 0) continue;
      const std::string rest = f.substr(prefix.size());
      const std::size_t dot = rest.find('.');
      if (dot == 0 || dot == std::string::npos) continue;
      char* end = nullptr;
      const long pid = std::strtol(rest.c_str(), &end, 10);
      if (end != rest.c_str() + dot || pid == static_cast<long>(::getpid()) || !process_is_gone(pid)) continue;
      stale.emplace_back(it->path(), tag[1] == 'o');
    }
  }
  for (const auto& [p, old] : stale) {
    std::error_code e2;
    if (old && !fs::exists(t, e2)) {
      fs::rename(p, t, e2);
      if (!e2) continue;
    }
    fs::remove_all(p, e2);
  }
}

std::string replace_all(std::string s, const std::string& from, const std::string& to) {
  if (from.empty()) return s;
  for (std::size_t i = s.find(from); i != std::string::npos; i = s.find(from, i + to.size())) s.replace(i, from.size(), to);
  return s;
}

std::string file_head(const fs::path& p, std::size_t n) {
  std::ifstream f(p, std::ios::binary);
  std::string s(n, '\0');
  f.read(s.data(), static_cast<std::streamsize>(n));
  s.resize(static_cast<std::size_t>(std::max<std::streamsize>(0, f.gcount())));
  return s;
}

/// The JSON file's head has "format": "<format>" (any spacing).
bool has_json_format(const fs::path& file, const std::string& format) {
  std::error_code ec;
  if (!fs::is_regular_file(file, ec)) return false;
  const std::string h = file_head(file, 1 << 16);
  for (std::size_t i = h.find("\"format\""); i != std::string::npos; i = h.find("\"format\"", i + 1)) {
    std::size_t k = i + 8;
    while (k < h.size() && std::isspace(static_cast<unsigned char>(h[k]))) ++k;
    if (k >= h.size() || h[k] != ':') continue;
    ++k;
    while (k < h.size() && std::isspace(static_cast<unsigned char>(h[k]))) ++k;
    if (h.compare(k, format.size() + 2, "\"" + format + "\"") == 0) return true;
  }
  return false;
}

bool starts_with_file(const fs::path& file, const std::string& prefix) {
  std::error_code ec;
  return fs::is_regular_file(file, ec) && file_head(file, prefix.size()) == prefix;
}

bool is_same_or_inside(const fs::path& inner, const fs::path& outer) {
  auto i = inner.begin();
  for (auto o = outer.begin(); o != outer.end(); ++o, ++i) {
    if (o->empty()) continue;
    if (i == inner.end() || *i != *o) return false;
  }
  return true;
}

fs::path resolved(const fs::path& p) {
  std::error_code ec;
  fs::path a = fs::absolute(p, ec);
  if (ec) return clean(p);
  fs::path c = fs::weakly_canonical(a, ec);
  return clean(ec ? a : c);
}

std::runtime_error already_exists(const fs::path& path) {
  return std::runtime_error(path.string() + ": already exists (use --force to replace it)");
}

}  // namespace

void write_file_atomic(const fs::path& path, const std::string& content) {
  TemporaryGuard tmp{new_temporary(path, "tmp")};
  {
    std::ofstream out(tmp.path, std::ios::binary | std::ios::trunc);
    if (!out) throw std::runtime_error(path.string() + ": cannot create: " + std::strerror(errno));
    out.write(content.data(), static_cast<std::streamsize>(content.size()));
    out.flush();
    if (!out) throw std::runtime_error(path.string() + ": write failed: " + std::strerror(errno));
  }
  std::error_code ec;
  fs::rename(tmp.path, path, ec);
  if (ec) throw std::runtime_error(path.string() + ": cannot rename into place: " + ec.message());
  tmp.keep = true;
}

const char* output_kind_name(OutputKind kind) {
  switch (kind) {
    case OutputKind::kRecording: return "recording directory";
    case OutputKind::kScenario: return "scenario directory";
    case OutputKind::kMap: return "map file";
    case OutputKind::kSearchDump: return "search dump";
    case OutputKind::kTrackCsv: return "trajectory CSV";
    case OutputKind::kMatchLog: return "match log CSV";
    case OutputKind::kCdfCsv: return "error CDF CSV";
    case OutputKind::kPng: return "PNG image";
  }
  return "output";
}

bool is_output_of_kind(const fs::path& path, OutputKind kind) {
  std::error_code ec;
  switch (kind) {
    case OutputKind::kRecording:
      return fs::is_directory(path, ec) && has_json_format(path / "meta.json", "mfm-recording");
    case OutputKind::kScenario:
      return fs::is_directory(path, ec) && has_json_format(path / "scenario.json", "mfm-scenario");
    case OutputKind::kMap: return has_json_format(path, "mfm-map");
    case OutputKind::kSearchDump: return has_json_format(path, "mfm-search-dump");
    case OutputKind::kTrackCsv: return starts_with_file(path, "t_s,x_m,y_m,");
    case OutputKind::kMatchLog: return starts_with_file(path, "t_s,status,accepted,");
    case OutputKind::kCdfCsv: return starts_with_file(path, "error_m,fraction\n");
    case OutputKind::kPng: return starts_with_file(path, "\x89PNG\r\n\x1a\n");
  }
  return false;
}

void check_can_write(const fs::path& path, bool overwrite, OutputKind kind) {
  remove_stale_temporaries(path);
  std::error_code ec;
  const bool exists = fs::exists(path, ec);
  if (ec) throw std::runtime_error(path.string() + ": cannot check: " + ec.message());
  if (!exists) return;
  if (!overwrite) throw already_exists(path);
  if (!is_output_of_kind(path, kind))
    throw std::runtime_error(path.string() + ": exists and is not a " + output_kind_name(kind) +
                             " (--force replaces only an output of the same kind; not replaced)");
}

void write_directory_atomic(const fs::path& dir, bool overwrite, OutputKind kind,
                            const std::function<void(const fs::path&)>& fill) {
  OutputSet out(overwrite);
  out.declare(dir, kind);
  out.stage(dir, [&](const fs::path& tmp) {
    std::error_code ec;
    if (!fs::create_directory(tmp, ec)) throw std::runtime_error(tmp.string() + ": cannot create directory: " + ec.message());
    fill(tmp);
  });
  out.commit();
}

// --- OutputSet -------------------------------------------------------------------------------

OutputSet::OutputSet(bool overwrite, std::vector<fs::path> inputs) : overwrite_(overwrite), inputs_(std::move(inputs)) {}

OutputSet::~OutputSet() { discard(); }

void OutputSet::discard() noexcept {
  if (committed_) return;
  std::error_code ec;
  for (Output& o : outputs_)
    if (!o.tmp.empty()) {
      fs::remove_all(o.tmp, ec);
      forget_temporary(o.tmp);
      o.tmp.clear();
      o.staged = false;
    }
  for (auto it = created_dirs_.rbegin(); it != created_dirs_.rend(); ++it) fs::remove(*it, ec);  // only if empty
  created_dirs_.clear();
}

OutputSet::Output& OutputSet::find(const fs::path& path) {
  const fs::path p = clean(path);
  for (Output& o : outputs_)
    if (o.path == p) return o;
  throw std::logic_error(path.string() + ": not declared as an output");
}

void OutputSet::declare(const fs::path& path, OutputKind kind) {
  const fs::path p = clean(path);
  if (p.empty()) throw std::runtime_error("an output path is empty");
  const fs::path rp = resolved(p);
  for (const Output& o : outputs_)
    if (resolved(o.path) == rp) throw std::runtime_error(p.string() + ": given for two outputs");
  std::error_code ec;
  for (const fs::path& in : inputs_) {
    const fs::path ri = resolved(in);
    if (ri == rp || (fs::exists(p, ec) && fs::exists(in, ec) && fs::equivalent(p, in, ec)))
      throw std::runtime_error(p.string() + ": is an input of this command (an output may not replace an input)");
    if (is_same_or_inside(ri, rp))
      throw std::runtime_error(p.string() + ": holds the input " + in.string() + " (an output may not replace an input)");
    if (is_same_or_inside(rp, ri) && fs::exists(p, ec))
      throw std::runtime_error(p.string() + ": is part of the input " + in.string() + " (an output may not replace an input)");
  }
  check_can_write(p, overwrite_, kind);
  outputs_.push_back({p, {}, kind});
}

void OutputSet::stage(const fs::path& path, const std::function<void(const fs::path&)>& write) {
  Output& o = find(path);
  if (o.staged) throw std::logic_error(path.string() + ": staged twice");
  std::error_code ec;
  // Missing parents are made now (and removed again if the set is not committed).
  std::vector<fs::path> missing;
  for (fs::path d = o.path.parent_path(); !d.empty() && !fs::exists(d, ec); d = d.parent_path()) {
    missing.push_back(d);
    if (d == d.parent_path()) break;
  }
  for (auto it = missing.rbegin(); it != missing.rend(); ++it) {
    if (!fs::create_directory(*it, ec) && !fs::is_directory(*it))
      throw std::runtime_error(o.path.string() + ": cannot create the directory " + it->string() + ": " + ec.message());
    created_dirs_.push_back(*it);
  }
  o.tmp = new_temporary(o.path, "tmp");
  try {
    write(o.tmp);
  } catch (const std::exception& e) {
    fs::remove_all(o.tmp, ec);
    forget_temporary(o.tmp);
    const std::string tmp = o.tmp.string();
    o.tmp.clear();
    throw std::runtime_error(replace_all(e.what(), tmp, o.path.string()));
  }
  if (!fs::exists(o.tmp, ec)) throw std::logic_error(o.path.string() + ": the writer wrote nothing");
  o.staged = true;
}

void OutputSet::stage_file(const fs::path& path, const std::string& content) {
  stage(path, [&](const fs::path& tmp) { write_file_atomic(tmp, content); });
}

void OutputSet::commit() {
  for (const Output& o : outputs_)
    if (!o.staged) throw std::logic_error(o.path.string() + ": declared as an output but not written");
  std::lock_guard<std::recursive_mutex> lock(temporaries().mu);  // a signal waits for the moves
  struct Moved {
    fs::path path, aside;
  };
  std::vector<Moved> moved;
  auto roll_back = [&] {
    std::error_code e2;
    for (auto it = moved.rbegin(); it != moved.rend(); ++it) {
      fs::remove_all(it->path, e2);
      if (!it->aside.empty()) {
        fs::rename(it->aside, it->path, e2);
        forget_temporary(it->aside);
      }
    }
  };
  for (Output& o : outputs_) {
    std::error_code ec;
    fs::path aside;
    if (fs::exists(o.path, ec)) {
      aside = new_temporary(o.path, "old");
      fs::rename(o.path, aside, ec);
      if (ec) {
        forget_temporary(aside);
        roll_back();
        throw std::runtime_error(o.path.string() + ": cannot move the old output aside: " + ec.message());
      }
    }
    fs::rename(o.tmp, o.path, ec);
    if (ec) {
      std::error_code e2;
      if (!aside.empty()) {
        fs::rename(aside, o.path, e2);
        forget_temporary(aside);
      }
      roll_back();
      throw std::runtime_error(o.path.string() + ": cannot rename into place: " + ec.message());
    }
    moved.push_back({o.path, aside});
  }
  std::error_code ec;
  for (Output& o : outputs_) {
    forget_temporary(o.tmp);
    o.tmp.clear();
  }
  for (const Moved& m : moved)
    if (!m.aside.empty()) {
      fs::remove_all(m.aside, ec);
      forget_temporary(m.aside);
    }
  committed_ = true;
}

// --- signals ---------------------------------------------------------------------------------

void remove_temporaries_on_signals(const char* tool) {
  static std::once_flag once;
  std::call_once(once, [tool] {
    sigset_t set;
    sigemptyset(&set);
    for (int s : {SIGINT, SIGTERM, SIGHUP}) sigaddset(&set, s);
    pthread_sigmask(SIG_BLOCK, &set, nullptr);
    std::thread([set, name = std::string(tool)] {
      int sig = 0;
      while (sigwait(&set, &sig) != 0) {
      }
      temporaries().mu.lock();  // held until the end: a commit in progress finishes first
      std::error_code ec;
      for (const std::string& p : temporaries().paths) fs::remove_all(p, ec);
      temporaries().paths.clear();
      std::fprintf(stderr, "%s: interrupted (%s); temporary files removed\n", name.c_str(), strsignal(sig));
      std::signal(sig, SIG_DFL);
      sigset_t one;
      sigemptyset(&one);
      sigaddset(&one, sig);
      pthread_sigmask(SIG_UNBLOCK, &one, nullptr);
      ::raise(sig);
      std::_Exit(128 + sig);
    }).detach();
  });
}

bool valid_utf8(std::string_view s) {
  std::size_t i = 0;
  while (i < s.size()) {
    const auto c = static_cast<unsigned char>(s[i]);
    int n = 0;
    std::uint32_t cp = 0;
    if (c < 0x80) {
      ++i;
      continue;
    } else if (c >= 0xC2 && c <= 0xDF) {
      n = 1;
      cp = c & 0x1Fu;
    } else if (c >= 0xE0 && c <= 0xEF) {
      n = 2;
      cp = c & 0x0Fu;
    } else if (c >= 0xF0 && c <= 0xF4) {
      n = 3;
      cp = c & 0x07u;
    } else {
      return false;  // a continuation byte first, C0/C1 (overlong), or F5-FF
    }
    if (i + static_cast<std::size_t>(n) >= s.size()) return false;  // cut short
    for (int k = 1; k <= n; ++k) {
      const auto d = static_cast<unsigned char>(s[i + static_cast<std::size_t>(k)]);
      if ((d & 0xC0u) != 0x80u) return false;
      cp = (cp << 6) | (d & 0x3Fu);
    }
    if ((n == 2 && cp < 0x800) || (n == 3 && cp < 0x10000) || cp > 0x10FFFF || (cp >= 0xD800 && cp <= 0xDFFF))
      return false;
    i += static_cast<std::size_t>(n) + 1;
  }
  return true;
}

}  // namespace mfm::io
