#include "mfm/io/text_file.hpp"

#include <unistd.h>
#include <zlib.h>

#include <atomic>
#include <cerrno>
#include <cstring>
#include <fstream>
#include <stdexcept>
#include <system_error>

#include "mfm/io/error.hpp"

namespace mfm::io {

namespace fs = std::filesystem;

namespace {
std::runtime_error already_exists(const fs::path& path) {
  return std::runtime_error(path.string() + ": already exists (use --force to replace it)");
}
}  // namespace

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

namespace {

std::string unique_suffix() {
  static std::atomic<unsigned> counter{0};
  return ".tmp." + std::to_string(::getpid()) + "." + std::to_string(counter++);
}

}  // namespace

void write_file_atomic(const fs::path& path, const std::string& content) {
  const fs::path tmp = path.string() + unique_suffix();
  {
    std::ofstream out(tmp, std::ios::binary | std::ios::trunc);
    if (!out) throw std::runtime_error(path.string() + ": cannot create: " + std::strerror(errno));
    out.write(content.data(), static_cast<std::streamsize>(content.size()));
    out.flush();
    if (!out) {
      std::error_code ec;
      fs::remove(tmp, ec);
      throw std::runtime_error(path.string() + ": write failed: " + std::strerror(errno));
    }
  }
  std::error_code ec;
  fs::rename(tmp, path, ec);
  if (ec) {
    fs::remove(tmp, ec);
    throw std::runtime_error(path.string() + ": cannot rename into place: " + ec.message());
  }
}

void check_can_write(const fs::path& path, bool overwrite) {
  if (fs::exists(path) && !overwrite) throw already_exists(path);
}

void write_directory_atomic(const fs::path& dir, bool overwrite,
                            const std::function<void(const fs::path&)>& fill) {
  std::error_code ec;
  const bool exists = fs::exists(dir, ec);
  if (exists && !overwrite) throw already_exists(dir);
  if (exists && !fs::is_directory(dir, ec))
    throw std::runtime_error(dir.string() + ": exists and is not a directory");
  const fs::path parent = dir.parent_path();
  if (!parent.empty() && !fs::is_directory(parent, ec) && !fs::create_directories(parent, ec))
    throw std::runtime_error(dir.string() + ": cannot create the parent directory: " + ec.message());
  const fs::path base = dir.has_filename() ? dir : dir.parent_path();
  const fs::path tmp = base.string() + unique_suffix();
  if (!fs::create_directory(tmp, ec))
    throw std::runtime_error(tmp.string() + ": cannot create directory: " + ec.message());
  try {
    fill(tmp);
  } catch (...) {
    fs::remove_all(tmp, ec);
    throw;
  }
  if (exists) {
    const fs::path old = base.string() + unique_suffix();
    fs::rename(base, old, ec);
    if (ec) {
      fs::remove_all(tmp, ec);
      throw std::runtime_error(dir.string() + ": cannot move the old directory aside");
    }
    fs::rename(tmp, base, ec);
    if (ec) {
      std::error_code ec2;
      fs::rename(old, base, ec2);  // put the old one back
      fs::remove_all(tmp, ec2);
      throw std::runtime_error(dir.string() + ": cannot rename into place: " + ec.message());
    }
    fs::remove_all(old, ec);
  } else {
    fs::rename(tmp, base, ec);
    if (ec) {
      std::error_code ec2;
      fs::remove_all(tmp, ec2);
      throw std::runtime_error(dir.string() + ": cannot rename into place: " + ec.message());
    }
  }
}

}  // namespace mfm::io
