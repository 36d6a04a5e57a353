#include "ccmkit/systems/interrupt.hpp"
#include "campaign.hpp"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <exception>
#include <fstream>
#include <iostream>
#include <map>
#include <mutex>
#include <sstream>
#include <stdexcept>
#include <thread>

#include "ccmkit/systems/atomic_file.hpp"

namespace ccmkit::notebooks::campaign {

namespace {

constexpr const char* kExtension = ".records";

std::uint64_t fnv1a(const std::string& s) {
  std::uint64_t h = 1469598103934665603ull;
  for (unsigned char c : s) h = (h ^ c) * 1099511628211ull;
  return h;
}
std::string hex(std::uint64_t v) {
  char buf[17];
  std::snprintf(buf, sizeof buf, "%016llx", static_cast<unsigned long long>(v));
  return buf;
}
std::string header_of(const std::string& program, const std::string& fingerprint) {
  return "#ccmkit-campaign\t1\t" + program + "\t" + hex(fnv1a(fingerprint)) + "\n";
}
std::string line_of(long long seed, const std::string& text) {
  const std::string body = std::to_string(seed) + "\t" + text;
  return body + "\t" + hex(fnv1a(body)) + "\n";
}

long long parse_ll(const std::string& s, const std::string& what) {
  if (s.empty()) throw std::invalid_argument(what + ": empty number");
  std::size_t used = 0;
  long long v = 0;
  try {
    v = std::stoll(s, &used);
  } catch (const std::exception&) {
    used = 0;
  }
  if (used != s.size()) throw std::invalid_argument(what + ": '" + s + "' is not an integer");
  return v;
}

// Writes all of `line` with one write(2) (a regular file takes it whole; the loop only continues
// after a signal interrupted the call or a short write on a full disk).
void append_line(int fd, const std::string& line, const std::filesystem::path& file) {
  std::size_t done = 0;
  while (done < line.size()) {
    const ssize_t n = ::write(fd, line.data() + done, line.size() - done);
    if (n < 0) {
      if (errno == EINTR) continue;
      throw std::runtime_error("campaign: cannot append to '" + file.string() + "' (" + std::strerror(errno) + ")");
    }
    done += static_cast<std::size_t>(n);
  }
}

std::string read_all(const std::filesystem::path& file) {
  std::ifstream in(file, std::ios::binary);
  if (!in) throw std::runtime_error("campaign: cannot read '" + file.string() + "'");
  std::ostringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

// The record file this process writes: opened for appending; on resume its truncated last line
// (a process killed mid-write) is cut off first, so the next line starts on a line of its own.
class RecordFile {
 public:
  RecordFile(const std::filesystem::path& file, bool resume, const std::string& header) : file_(file) {
    if (resume && std::filesystem::exists(file)) {
      const std::string content = read_all(file);
      const auto last = content.rfind('\n');
      const std::size_t keep = last == std::string::npos ? 0 : last + 1;
      if (keep != content.size() && ::truncate(file.c_str(), static_cast<off_t>(keep)) != 0)
        throw std::runtime_error("campaign: cannot cut the truncated last line of '" + file.string() + "' (" +
                                 std::strerror(errno) + ")");
    }
    fd_ = ::open(file.c_str(), O_WRONLY | O_CREAT | O_APPEND | O_CLOEXEC | (resume ? 0 : O_TRUNC), 0644);
    if (fd_ < 0) throw std::runtime_error("campaign: cannot open '" + file.string() + "' (" + std::strerror(errno) + ")");
    struct stat st {};
    if (::fstat(fd_, &st) == 0 && st.st_size == 0) append(header);
  }
  RecordFile(const RecordFile&) = delete;
  RecordFile& operator=(const RecordFile&) = delete;
  ~RecordFile() {
    if (fd_ >= 0) ::close(fd_);
  }
  void append(const std::string& line) {
    const std::lock_guard<std::mutex> lock(mutex_);
    append_line(fd_, line, file_);
  }

 private:
  std::filesystem::path file_;
  int fd_ = -1;
  std::mutex mutex_;
};

// Progress on stderr: at most one line every two seconds, and the last one.
class Progress {
 public:
  Progress(bool enabled, std::string who, long long total, long long reused)
      : enabled_(enabled), who_(std::move(who)), total_(total), reused_(reused), t0_(std::chrono::steady_clock::now()) {
    if (enabled_ && total_ > 0) print(0, 0.0);
  }
  void seed_done() {
    const std::lock_guard<std::mutex> lock(mutex_);
    ++done_;
    const double t = seconds();
    if (enabled_ && (done_ == total_ || t - last_ >= 2.0)) print(done_, t);
  }

 private:
  double seconds() const { return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0_).count(); }
  static std::string duration(double s) {
    if (!std::isfinite(s)) return "?";
    const long long v = std::llround(s);
    std::ostringstream o;
    if (v >= 3600) o << v / 3600 << "h" << (v % 3600) / 60 << "m";
    else if (v >= 60) o << v / 60 << "m" << v % 60 << "s";
    else o << v << "s";
    return o.str();
  }
  void print(long long done, double t) {
    last_ = t;
    const double rate = t > 0 ? double(done) / t : 0.0;
    std::ostringstream o;
    o << "[" << who_ << "] seeds " << done << "/" << total_;
    if (reused_ > 0) o << " (+" << reused_ << " from records)";
    o << ", " << (rate > 0 ? std::to_string(rate).substr(0, 6) : std::string("-")) << " seeds/s, elapsed " << duration(t)
      << ", ETA " << (rate > 0 ? duration(double(total_ - done) / rate) : std::string("?")) << "\n";
    std::cerr << o.str() << std::flush;
  }

  bool enabled_;
  std::string who_;
  long long total_, reused_, done_ = 0;
  std::chrono::steady_clock::time_point t0_;
  double last_ = 0;
  std::mutex mutex_;
};

class SingleProcess final : public Communicator {
 public:
  int rank() const override { return 0; }
  int size() const override { return 1; }
  std::vector<std::string> gather_to_root(const std::string& text) const override { return {text}; }
  void barrier() const override {}
};

std::string serialize(const std::vector<Record>& records) {
  std::string s;
  for (const auto& r : records) s += std::to_string(r.seed) + "\t" + r.text + "\n";
  return s;
}

void check_record_text(long long seed, const std::string& text) {
  if (text.find_first_of("\t\n\r") != std::string::npos)
    throw std::logic_error("campaign: the record of seed " + std::to_string(seed) + " contains a tab or a line break");
}

}  // namespace

const Communicator& single_process() {
  static const SingleProcess p;
  return p;
}

SeedRange parse_seed_range(const std::string& text) {
  const auto colon = text.find(':');
  if (colon == std::string::npos)
    throw std::invalid_argument("seed range '" + text + "': expected a:b (seeds a, a+1, ..., b-1)");
  SeedRange r{parse_ll(text.substr(0, colon), "seed range '" + text + "'"),
              parse_ll(text.substr(colon + 1), "seed range '" + text + "'")};
  if (r.begin < 0 || r.end <= r.begin)
    throw std::invalid_argument("seed range '" + text + "': expected 0 <= a < b");
  return r;
}

Shard parse_shard(const std::string& text) {
  const auto slash = text.find('/');
  if (slash == std::string::npos) throw std::invalid_argument("shard '" + text + "': expected i/n (part i of n, 0 <= i < n)");
  const long long i = parse_ll(text.substr(0, slash), "shard '" + text + "'");
  const long long n = parse_ll(text.substr(slash + 1), "shard '" + text + "'");
  if (n < 1 || i < 0 || i >= n || n > 1000000) throw std::invalid_argument("shard '" + text + "': expected 0 <= i < n");
  return {static_cast<int>(i), static_cast<int>(n)};
}

std::vector<long long> seeds_of_part(const SeedRange& range, int part, int parts) {
  if (parts < 1 || part < 0 || part >= parts)
    throw std::invalid_argument("seeds_of_part: part " + std::to_string(part) + " of " + std::to_string(parts) +
                                "; expected 0 <= part < parts");
  std::vector<long long> seeds;
  for (long long s = range.begin + part; s < range.end; s += parts) seeds.push_back(s);
  return seeds;
}

std::string exact(double value) {
  char buf[40];
  std::snprintf(buf, sizeof buf, "%.17g", value);
  return buf;
}

std::vector<std::string> fields_of(const std::string& record) {
  std::vector<std::string> f;
  std::istringstream in(record);
  for (std::string s; in >> s;) f.push_back(s);
  return f;
}

double parse_double(const std::string& field) {
  char* end = nullptr;
  const double v = std::strtod(field.c_str(), &end);
  if (field.empty() || end != field.c_str() + field.size())
    throw std::runtime_error("campaign: record field '" + field + "' is not a number");
  return v;
}

long long parse_integer(const std::string& field) {
  try {
    return parse_ll(field, "campaign: record field");
  } catch (const std::invalid_argument& e) {
    throw std::runtime_error(e.what());
  }
}

void write_output(const std::filesystem::path& file, const std::string& content) { write_file_atomically(file, content); }

std::vector<Record> read_records(const std::filesystem::path& dir, const std::string& program, const std::string& fingerprint) {
  std::map<long long, std::string> by_seed;
  if (!std::filesystem::is_directory(dir)) return {};
  std::vector<std::filesystem::path> files;
  for (const auto& e : std::filesystem::directory_iterator(dir))
    if (e.is_regular_file() && e.path().extension() == kExtension) files.push_back(e.path());
  std::sort(files.begin(), files.end());
  const std::string header = header_of(program, fingerprint);
  for (const auto& file : files) {
    const std::string content = read_all(file);
    std::size_t pos = 0, line_no = 0;
    while (pos < content.size()) {
      const auto nl = content.find('\n', pos);
      if (nl == std::string::npos) break;  // truncated last line: a write in flight when the process died
      const std::string line = content.substr(pos, nl - pos);
      pos = nl + 1;
      ++line_no;
      if (line_no == 1) {
        if (line + "\n" != header)
          throw std::runtime_error("campaign: '" + file.string() + "' was not written by " + program +
                                   " with these settings (header '" + line + "', expected '" +
                                   header.substr(0, header.size() - 1) +
                                   "'); remove it, or run with the settings it was written with, or choose another --out");
        continue;
      }
      const auto t1 = line.find('\t'), t2 = line.rfind('\t');
      if (t1 == std::string::npos || t2 == t1 || hex(fnv1a(line.substr(0, t2))) != line.substr(t2 + 1))
        throw std::runtime_error("campaign: '" + file.string() + "' line " + std::to_string(line_no) +
                                 " is corrupt (bad checksum); remove the line to recompute that seed");
      const long long seed = parse_integer(line.substr(0, t1));
      std::string text = line.substr(t1 + 1, t2 - t1 - 1);
      const auto [it, inserted] = by_seed.emplace(seed, text);
      if (!inserted && it->second != text)
        throw std::runtime_error("campaign: seed " + std::to_string(seed) + " has two different records (one in '" +
                                 file.string() + "'); the per-seed work is not deterministic");
    }
  }
  std::vector<Record> out;
  out.reserve(by_seed.size());
  for (auto& [seed, text] : by_seed) out.push_back({seed, std::move(text)});
  return out;
}

namespace {

void check_campaign(const CampaignSettings& cs, const Communicator& comm, const std::string& program) {
  if (cs.seeds.begin < 0 || cs.seeds.size() < 1)
    throw std::invalid_argument(program + ": seed range [" + std::to_string(cs.seeds.begin) + ", " +
                                std::to_string(cs.seeds.end) + "); expected at least one seed >= 0");
  if (cs.threads < 1) throw std::invalid_argument(program + ": threads = " + std::to_string(cs.threads) + "; expected >= 1");
  if (cs.control.shard && cs.control.merge) throw std::invalid_argument(program + ": --shard and --merge together; expected one of them");
  if (cs.control.shard && comm.size() > 1)
    throw std::invalid_argument(program + ": --shard under mpirun (" + std::to_string(comm.size()) +
                                " ranks); expected either --shard (job arrays) or mpirun");
}

// --merge: the records of every seed of the range from the record files (an error naming the first missing seed).
CampaignResult merge_records(const CampaignSettings& cs, const std::filesystem::path& dir, const std::string& program,
                             const std::string& fingerprint) {
  CampaignResult result;
  auto all = read_records(dir, program, fingerprint);
  std::vector<long long> missing;
  for (long long s = cs.seeds.begin; s < cs.seeds.end; ++s) {
    const bool found = std::binary_search(all.begin(), all.end(), Record{s, {}},
                                          [](const Record& a, const Record& b) { return a.seed < b.seed; });
    if (!found) missing.push_back(s);
  }
  if (!missing.empty())
    throw std::runtime_error(program + ": merge of '" + dir.string() + "': " + std::to_string(missing.size()) +
                             " seed(s) of [" + std::to_string(cs.seeds.begin) + ", " + std::to_string(cs.seeds.end) +
                             ") have no record, the first " + std::to_string(missing.front()) +
                             " (a shard not run or not finished: run it, with --resume)");
  for (auto& r : all)
    if (cs.seeds.contains(r.seed)) result.records.push_back(std::move(r));
  result.reused = static_cast<long long>(result.records.size());
  result.writes_outputs = true;
  return result;
}

// Runs `todo` on `threads` threads, appending each record to `file` and adding it to `mine`; an
// exception from `work` stops the other threads and is rethrown here.
void run_seeds(const std::vector<long long>& todo, int threads, const std::function<std::string(long long seed)>& work,
               RecordFile& file, std::map<long long, std::string>& mine, Progress& progress) {
  std::mutex results_mutex;
  std::atomic<std::size_t> next{0};
  std::atomic<bool> stop{false};
  threads = std::max(1, std::min<int>(threads, static_cast<int>(todo.size())));
  std::vector<std::exception_ptr> errors(static_cast<std::size_t>(threads));
  std::vector<std::thread> pool;
  for (int th = 0; th < threads; ++th)
    pool.emplace_back([&, th] {
      try {
        for (std::size_t i = next++; i < todo.size() && !stop; i = next++) {
          throw_if_interrupted("campaign");  // between seeds (the controllers also poll within a step)
          const long long seed = todo[i];
          std::string text = work(seed);
          check_record_text(seed, text);
          file.append(line_of(seed, text));
          {
            const std::lock_guard<std::mutex> lock(results_mutex);
            mine.emplace(seed, std::move(text));
          }
          progress.seed_done();
        }
      } catch (...) {
        errors[static_cast<std::size_t>(th)] = std::current_exception();
        stop = true;
      }
    });
  for (auto& t : pool) t.join();
  for (const auto& e : errors)
    if (e) std::rethrow_exception(e);
}

// Rank 0: every rank's records (serialize()d blocks) in seed order; a seed of the range no rank ran is a logic error.
std::vector<Record> combine_blocks(const std::vector<std::string>& gathered, const SeedRange& seeds, const std::string& program) {
  std::map<long long, std::string> all;
  for (const auto& block : gathered) {
    std::size_t pos = 0;
    while (pos < block.size()) {
      const auto nl = block.find('\n', pos);
      const std::string line = block.substr(pos, nl - pos);
      pos = nl + 1;
      const auto tab = line.find('\t');
      all.emplace(parse_integer(line.substr(0, tab)), line.substr(tab + 1));
    }
  }
  for (long long s = seeds.begin; s < seeds.end; ++s)
    if (!all.count(s)) throw std::logic_error(program + ": seed " + std::to_string(s) + " was not run by any rank");
  std::vector<Record> out;
  for (auto& [seed, text] : all) out.push_back({seed, std::move(text)});
  return out;
}

}  // namespace

CampaignResult run_campaign(const CampaignSettings& cs, const std::filesystem::path& dir, const std::string& program,
                            const std::string& fingerprint, const std::function<std::string(long long seed)>& work) {
  const Communicator& comm = cs.control.comm ? *cs.control.comm : single_process();
  check_campaign(cs, comm, program);
  if (cs.control.merge) return comm.rank() == 0 ? merge_records(cs, dir, program, fingerprint) : CampaignResult{};
  CampaignResult result;
  const int part = cs.control.shard ? cs.control.shard->index : comm.rank();
  const int parts = cs.control.shard ? cs.control.shard->count : comm.size();
  const std::string name = (cs.control.shard ? "shard" : "rank") + std::to_string(part) + "-of-" + std::to_string(parts) + kExtension;
  if (comm.rank() == 0) {
    std::filesystem::create_directories(dir);
    if (!cs.control.resume && !cs.control.shard)  // a fresh run starts over: earlier record files would be merged otherwise
      for (const auto& e : std::filesystem::directory_iterator(dir))
        if (e.is_regular_file() && e.path().extension() == kExtension) std::filesystem::remove(e.path());
  }
  comm.barrier();
  RecordFile file(dir / name, cs.control.resume, header_of(program, fingerprint));
  std::map<long long, std::string> mine;  // this part's records, reused and computed
  if (cs.control.resume) {
    for (auto& r : read_records(dir, program, fingerprint))
      if (cs.seeds.contains(r.seed) && (r.seed - cs.seeds.begin) % parts == part) mine.emplace(r.seed, std::move(r.text));
  }
  std::vector<long long> todo;
  for (long long s : seeds_of_part(cs.seeds, part, parts))
    if (!mine.count(s)) todo.push_back(s);
  result.reused = static_cast<long long>(mine.size());
  const std::string who = program + (parts > 1 ? (cs.control.shard ? " shard " : " rank ") + std::to_string(part) + "/" + std::to_string(parts) : "");
  Progress progress(!cs.control.quiet && (cs.control.shard || comm.rank() == 0), who, static_cast<long long>(todo.size()), result.reused);
  run_seeds(todo, cs.threads, work, file, mine, progress);
  result.computed = static_cast<long long>(todo.size());
  std::vector<Record> own;
  for (auto& [seed, text] : mine) own.push_back({seed, text});
  if (cs.control.shard) {
    result.records = std::move(own);
    return result;
  }
  const auto gathered = comm.gather_to_root(serialize(own));
  if (comm.rank() != 0) return result;
  result.records = combine_blocks(gathered, cs.seeds, program);
  result.writes_outputs = true;
  return result;
}

}  // namespace ccmkit::notebooks::campaign
