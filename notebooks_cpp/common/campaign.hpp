#pragma once
// Campaigns of the comparison programs: many seeds, run by several processes (MPI ranks or the
// parts of a job array), checkpointed per seed and resumable, merged into one set of outputs.
//
// The model: a program's work is a function of one seed index (work(seed) -> a one-line text
// record, the seed's results). Each seed's record depends on the seed index and the settings
// alone, never on which process or thread ran it, so any partition of the seeds gives the same
// records, and outputs computed from the records in seed order are the same bytes.
//
// Records live in <dir> (the program's <out>/campaign), one file per writer:
//   rank<r>-of-<K>.records   process r of a run with K processes (K = 1 without MPI)
//   shard<i>-of-<n>.records  part i of a job array (--shard i/n)
// The first line of a file names the program and a hash of the settings (its fingerprint); then
// one line per finished seed: "<seed>\t<record>\t<checksum>\n", appended with a single write(2) on
// a file opened with O_APPEND, so a process killed at any moment leaves complete lines and at most
// one truncated last line (ignored, and cut off when that file is resumed). A complete line with a
// wrong checksum is corruption outside that model and an error.
//
// MPI stays out of this interface: a process reaches its peers through Communicator, which the
// programs implement with MPI (process_communicator.hpp) when built with CCMKIT_ENABLE_MPI.

#include <cstdint>
#include <filesystem>
#include <functional>
#include <optional>
#include <string>
#include <vector>

namespace ccmkit::notebooks::campaign {

/// Seeds [begin, end).
struct SeedRange {
  long long begin = 0;
  long long end = 0;
  long long size() const { return end - begin; }
  bool contains(long long seed) const { return seed >= begin && seed < end; }
};
/// "a:b" -> [a, b) with 0 <= a < b; std::invalid_argument naming the text otherwise.
SeedRange parse_seed_range(const std::string& text);

/// Part `index` of `count` (0 <= index < count).
struct Shard {
  int index = 0;
  int count = 1;
};
/// "i/n" -> part i of n, 0 <= i < n; std::invalid_argument naming the text otherwise.
Shard parse_shard(const std::string& text);

/// The seeds of `range` that part `part` of `parts` owns: those at positions p (seed - begin) with
/// p % parts == part, increasing. std::invalid_argument unless 0 <= part < parts.
std::vector<long long> seeds_of_part(const SeedRange& range, int part, int parts);

/// How a process reaches the other processes of its run. single_process() is the one-process run.
class Communicator {
 public:
  virtual ~Communicator() = default;
  virtual int rank() const = 0;
  virtual int size() const = 0;
  /// Collective: every rank passes its text; rank 0 gets all of them in rank order, the others an
  /// empty vector.
  virtual std::vector<std::string> gather_to_root(const std::string& text) const = 0;
  /// Collective: returns on every rank once all have called it.
  virtual void barrier() const = 0;
};
const Communicator& single_process();

/// One finished seed.
struct Record {
  long long seed = 0;
  std::string text;  // the program's record (one line: no '\n' or '\t')
};

/// How a program runs its campaign, besides the seeds and threads it has anyway (part of the
/// programs' settings structs; the defaults are a plain single-process run).
struct RunControl {
  std::optional<Shard> shard;  // --shard i/n
  bool merge = false;          // --merge
  bool resume = false;         // --resume
  bool quiet = false;          // -q
  const Communicator* comm = nullptr;  // null: single_process()
};

/// A campaign: its seeds, the threads per process and how it runs (docs/campaigns.md).
struct CampaignSettings {
  SeedRange seeds{0, 20};
  int threads = 1;  // seeds run in parallel inside this process
  RunControl control;
};

struct CampaignResult {
  /// True in the one process that writes the merged outputs: rank 0 of a run, or a merge. False
  /// on the other ranks and in a --shard part (which has written its record file).
  bool writes_outputs = false;
  /// Where writes_outputs: the record of every seed of the range, in seed order.
  std::vector<Record> records;
  long long computed = 0, reused = 0;  // seeds this process ran / found in record files
};

/// Runs `work` for this process's seeds that have no record yet (threads inside the process; work
/// is called concurrently and must be thread-safe; an exception from it is rethrown here after the
/// other threads stop), appends each record to this process's record file as it finishes, then
/// gathers the records to rank 0. `program` and `fingerprint` (a text of every setting that changes
/// a record; the seed range and the partition are not among them) are checked against every record
/// file read: std::runtime_error naming the file on a mismatch, a corrupt line, or (merge) a seed
/// of the range without a record.
CampaignResult run_campaign(const CampaignSettings& settings, const std::filesystem::path& dir, const std::string& program,
                            const std::string& fingerprint, const std::function<std::string(long long seed)>& work);

/// The records of every record file in `dir` (a missing directory: none) written by `program` with
/// `fingerprint`, by seed (duplicates must agree). Truncated last lines are ignored.
std::vector<Record> read_records(const std::filesystem::path& dir, const std::string& program, const std::string& fingerprint);

/// Exact text of a double for records (%.17g: strtod gives the same double back; nan, inf, -inf).
std::string exact(double value);
/// Splits a record into its space-separated fields, and parses one (std::runtime_error naming the
/// field when it is not a number).
std::vector<std::string> fields_of(const std::string& record);
double parse_double(const std::string& field);
long long parse_integer(const std::string& field);

/// Writes `content` to `file` atomically (temporary file beside it, then rename).
void write_output(const std::filesystem::path& file, const std::string& content);

}  // namespace ccmkit::notebooks::campaign
