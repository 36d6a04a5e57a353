#pragma once
// Atomic file output, shared by every writer of results (metric files, CSV, reports, campaign files).
//
// Why: a process killed while writing (a job-array time limit, Ctrl-C, a full disk) must never leave a
// truncated metric file or CSV behind, because later runs would read it as if it were complete. The
// content goes to a temporary file in the target's own directory; commit() flushes and checks it, then
// renames it over the target. rename(2) within one file system is atomic on POSIX, so a reader sees
// either the previous file or the whole new one. A writer that is destroyed without commit() (an
// exception while producing the content) removes its temporary file and leaves the target untouched.
//
// Host-only code (not included by any __device__ path).

#include <cerrno>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <ostream>
#include <random>
#include <stdexcept>
#include <string>
#include <string_view>
#include <system_error>

#include <unistd.h>

namespace ccmkit {

/// An output file could not be written (missing or read-only directory, full disk, failed rename);
/// the message names the target. The target is then as it was before.
class OutputFileError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

class AtomicOutputFile {
 public:
  /// Opens a temporary file beside `target`; OutputFileError naming the target and the directory when
  /// it cannot be created there (missing or read-only directory).
  explicit AtomicOutputFile(std::filesystem::path target, std::ios::openmode mode = std::ios::out)
      : target_(std::move(target)) {
    if (target_.empty()) throw std::invalid_argument("AtomicOutputFile: empty target path, expected a file name");
    std::random_device rd;
    const auto dir = target_.has_parent_path() ? target_.parent_path() : std::filesystem::path(".");
    // Built with append: GCC 12 reports a false -Wrestrict for `"." + std::string` chains.
    std::string name(1, '.');
    name.append(target_.filename().string());
    name.append(".tmp.");
    name.append(std::to_string(::getpid()));
    name.push_back('.');
    name.append(std::to_string(rd() & 0xffffffu));
    temp_ = dir / name;
    out_.open(temp_, mode | std::ios::out | std::ios::trunc);
    if (!out_)
      throw OutputFileError("cannot write '" + target_.string() + "': cannot create a temporary file in '" +
                               dir.string() + "' (" + std::strerror(errno) + ")");
  }
  AtomicOutputFile(const AtomicOutputFile&) = delete;
  AtomicOutputFile& operator=(const AtomicOutputFile&) = delete;
  ~AtomicOutputFile() {
    if (!committed_) {
      out_.close();
      std::error_code ec;
      std::filesystem::remove(temp_, ec);  // best effort: the target was never touched
    }
  }

  std::ostream& stream() { return out_; }
  const std::filesystem::path& target() const { return target_; }

  /// Flushes, closes and renames the temporary file over the target. An exception naming the
  /// target (OutputFileError) when any write failed (e.g. a full disk) or the rename is refused; the target is then
  /// left as it was and the temporary file is removed.
  void commit() {
    if (committed_) throw std::logic_error("AtomicOutputFile::commit: '" + target_.string() + "' already committed");
    out_.flush();
    const bool ok = static_cast<bool>(out_);
    out_.close();
    if (!ok || out_.fail())
      throw OutputFileError("cannot write '" + target_.string() + "': writing the temporary file '" +
                               temp_.string() + "' failed (disk full or I/O error)");
    std::error_code ec;
    std::filesystem::rename(temp_, target_, ec);
    if (ec) throw OutputFileError("cannot write '" + target_.string() + "': rename failed (" + ec.message() + ")");
    committed_ = true;
  }

 private:
  std::filesystem::path target_;
  std::filesystem::path temp_;
  std::ofstream out_;
  bool committed_ = false;
};

/// Writes `content` to `target` atomically (AtomicOutputFile); throws OutputFileError naming the path.
inline void write_file_atomically(const std::filesystem::path& target, std::string_view content) {
  AtomicOutputFile f(target, std::ios::out | std::ios::binary);
  f.stream().write(content.data(), static_cast<std::streamsize>(content.size()));
  f.commit();
}

}  // namespace ccmkit
