#pragma once
// The session journal: an append-only file of the session's records (settings and seed,
// demonstrations, every query shown, every answer, every posterior version), each flushed to disk
// (fsync) before Append returns, so that an answer is on disk before anyone is told it was
// stored. A session can be resumed from it after a crash (Session::Resume); docs/journal.md has
// the format.
//
// Each record is one line: "@ <length> <crc32> <payload>\n", the payload a compact JSON object
// with a "type". A record cut short by a crash mid-write (the file ends inside it) is torn: it is
// reported and ignored, never read. Any other damage (a bad checksum, a malformed frame, an
// unknown record type, a wrong version) is an error naming the record and its byte offset.

#include <cstdint>
#include <functional>
#include <map>
#include <nlohmann/json.hpp>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

#include "session/session.hpp"

namespace dempref {

// The journal format this build writes and reads.
constexpr int kJournalVersion = 1;

// A journal that cannot be read: what is wrong, with the file, record number and byte offset.
struct JournalError : std::runtime_error {
  using std::runtime_error::runtime_error;
};

// CRC-32 (IEEE 802.3, the zlib/PNG one) of `size` bytes: each record's checksum.
uint32_t Crc32(const char* data, std::size_t size);

// One record as read: its payload and where it was.
struct JournalRecord {
  nlohmann::json payload;   // an object with a "type"
  int index = 0;            // 0-based record number
  std::int64_t offset = 0;  // byte offset of its frame
};

struct JournalFile {
  std::vector<JournalRecord> records;  // the whole, checked records, header first
  std::int64_t valid_bytes = 0;        // where the whole records end
  std::string torn;  // empty, or what was torn at the end (ignored: the crash was mid-write)
};

// Reads and checks every record's frame and checksum and the header (format and version).
// Throws JournalError naming the record for anything but a torn last record.
JournalFile ReadJournalFile(const std::string& path);

// Appends records to a journal, each fsync'ed before Append returns. Not thread-safe.
class JournalWriter {
 public:
  // Creates a new journal with its header; refuses an existing file (it may hold a session).
  static JournalWriter Create(const std::string& path);
  // Opens a journal read by ReadJournalFile to append to it: the torn end (if any) is cut off at
  // `valid_bytes` first, so the next record follows the last whole one.
  static JournalWriter Reopen(const std::string& path, std::int64_t valid_bytes);
  JournalWriter(JournalWriter&& other) noexcept;
  JournalWriter& operator=(JournalWriter&& other) noexcept;
  ~JournalWriter();

  // Writes one record and fsyncs; throws std::runtime_error naming the file on any failure.
  // `midway` (tests: a crash hook) runs when half of the record's bytes are written and synced.
  void Append(const nlohmann::json& payload, const std::function<void()>& midway = {});

  const std::string& path() const { return path_; }

 private:
  JournalWriter(std::string path, int fd) : path_(std::move(path)), fd_(fd) {}
  void WriteAll(const char* data, std::size_t size);
  void Sync();

  std::string path_;
  int fd_ = -1;
};

// A query as journaled: what was shown, the IC slot it used, the optimiser's figures, and the
// answer once it was given.
struct JournaledQuery {
  ShownQuery shown;
  int incumbent_slot = -1;  // the IC slot of option 0; -1 = no stored option
  double query_seconds = 0.0;
  double objective = 0.0;
  long evaluations = 0;
  int starts_done = 0;
  std::optional<Answer> answer;
};

// A journal read back as a session: what Session::Resume needs.
struct SessionJournal {
  std::string path;
  SessionOptions options;
  nlohmann::json meta;  // the owner's (the coordinator's session id): the latest run's
  std::vector<Trajectory> demonstrations;
  std::vector<JournaledQuery> queries;        // in order, query_index 1, 2, ...
  std::map<int, IterationRecord> posteriors;  // by posterior version (= answers learned from)
  int resumes = 0;                            // how many times it was resumed before
  bool stopped = false;  // the last run ended on purpose (said "stopped"), not by a crash
  std::int64_t valid_bytes = 0;
  std::string torn;  // ReadJournalFile's

  int answers() const;  // queries answered
};

// Reads a session journal; every inconsistency (a query out of order, an answer to no open
// query, an answer that does not fit its query, bad options) is a JournalError naming the record.
SessionJournal ReadSessionJournal(const std::string& path);

// What `--resume PATH` reads (nothing when `resume_path` is empty): the settings come from the
// journal, so session flags given as well (`session_flags_given`) are an error.
std::optional<SessionJournal> ReadJournalToResume(const std::string& resume_path,
                                                  bool session_flags_given);

// The journal's JSON of an iteration record (every field, exactly: doubles round-trip).
nlohmann::json IterationRecordToJson(const IterationRecord& record);
IterationRecord IterationRecordFromJson(const nlohmann::json& json, const std::string& where);

}  // namespace dempref
