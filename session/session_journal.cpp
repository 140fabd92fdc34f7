#include "session/session_journal.hpp"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <array>
#include <cerrno>
#include <cstring>
#include <fstream>
#include <iterator>
#include <set>

#include "domains/trajectory_io.hpp"

namespace dempref {
namespace {

constexpr const char* kFormat = "dempref-session-journal";

std::string Errno() { return std::strerror(errno); }

// "journal.dj: record 3 (byte 1234): ..."
std::string Where(const std::string& path, int index, std::int64_t offset) {
  return path + ": record " + std::to_string(index) + " (byte " + std::to_string(offset) + ")";
}

const std::array<uint32_t, 256>& CrcTable() {
  static const std::array<uint32_t, 256> table = [] {
    std::array<uint32_t, 256> t{};
    for (uint32_t i = 0; i < 256; ++i) {
      uint32_t c = i;
      for (int k = 0; k < 8; ++k) c = (c & 1u) ? 0xEDB88320u ^ (c >> 1) : c >> 1;
      t[i] = c;
    }
    return t;
  }();
  return table;
}

std::string Hex8(uint32_t x) {
  char buf[16];
  std::snprintf(buf, sizeof buf, "%08x", x);
  return buf;
}

}  // namespace

uint32_t Crc32(const char* data, std::size_t size) {
  const auto& table = CrcTable();
  uint32_t c = 0xFFFFFFFFu;
  for (std::size_t i = 0; i < size; ++i)
    c = table[(c ^ static_cast<unsigned char>(data[i])) & 0xFFu] ^ (c >> 8);
  return c ^ 0xFFFFFFFFu;
}

JournalFile ReadJournalFile(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw JournalError(path + ": cannot open the journal");
  const std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  JournalFile file;
  std::size_t pos = 0;
  int index = 0;
  // The frame "@ <length> <crc32> " then length bytes then "\n". The file ending anywhere inside
  // a frame is a torn last record; anything else that does not fit is damage.
  while (pos < bytes.size()) {
    const std::string where = Where(path, index, static_cast<std::int64_t>(pos));
    // A write cut short leaves a prefix of one record, which holds no newline (the payload is
    // compact JSON): a cut-off frame with lines after it was damaged, not torn.
    auto torn = [&](const std::string& what) {
      if (bytes.find('\n', pos) != std::string::npos)
        throw JournalError(where + ": " + what + ", and more lines follow: the journal is damaged");
      file.torn = where + ": " + what + " (the last record was cut short by a crash; ignored)";
    };
    std::size_t p = pos;
    if (bytes[p] != '@') throw JournalError(where + ": not a record frame (expected '@')");
    ++p;
    if (p >= bytes.size()) {
      torn("the frame ends after '@'");
      break;
    }
    if (bytes[p] != ' ') throw JournalError(where + ": malformed frame (expected ' ' after '@')");
    ++p;
    std::size_t length = 0;
    const std::size_t digits_at = p;
    while (p < bytes.size() && bytes[p] >= '0' && bytes[p] <= '9' && p - digits_at < 10) {
      length = length * 10 + static_cast<std::size_t>(bytes[p] - '0');
      ++p;
    }
    if (p >= bytes.size()) {
      torn("the file ends in the record's length");
      break;
    }
    if (p == digits_at || bytes[p] != ' ')
      throw JournalError(where + ": malformed frame (the length is not a number)");
    ++p;
    const std::size_t crc_at = p;
    if (bytes.size() - crc_at < 9) {
      torn("the file ends in the record's checksum");
      break;
    }
    uint32_t crc = 0;
    for (std::size_t i = 0; i < 8; ++i) {
      const char c = bytes[crc_at + i];
      const int v = c >= '0' && c <= '9' ? c - '0' : c >= 'a' && c <= 'f' ? c - 'a' + 10 : -1;
      if (v < 0) throw JournalError(where + ": malformed frame (the checksum is not 8 hex digits)");
      crc = crc << 4 | static_cast<uint32_t>(v);
    }
    p = crc_at + 8;
    if (bytes[p] != ' ')
      throw JournalError(where + ": malformed frame (expected ' ' after the checksum)");
    ++p;
    if (bytes.size() - p < length + 1) {
      torn("the file ends " + std::to_string(length + 1 - (bytes.size() - p)) +
           " byte(s) before the record does");
      break;
    }
    const char* payload = bytes.data() + p;
    if (bytes[p + length] != '\n')
      throw JournalError(where + ": the record does not end where its length says");
    const uint32_t actual = Crc32(payload, length);
    if (actual != crc) {
      throw JournalError(where + ": checksum mismatch (frame says " + Hex8(crc) + ", the " +
                         std::to_string(length) + " bytes give " + Hex8(actual) +
                         "): the journal is damaged");
    }
    JournalRecord record;
    record.index = index;
    record.offset = static_cast<std::int64_t>(pos);
    record.payload = nlohmann::json::parse(payload, payload + length, nullptr, false);
    if (record.payload.is_discarded() || !record.payload.is_object() ||
        !record.payload.contains("type") || !record.payload["type"].is_string()) {
      throw JournalError(where + ": the payload is not a JSON object with a \"type\"");
    }
    if (index == 0) {
      const auto& h = record.payload;
      if (h["type"] != "journal" || h.value("format", "") != kFormat)
        throw JournalError(where + ": not a session journal (no \"journal\" header record)");
      if (!h.contains("version") || !h["version"].is_number_integer() ||
          h["version"].get<int>() != kJournalVersion) {
        throw JournalError(where + ": journal version " +
                           (h.contains("version") ? h["version"].dump() : std::string("(none)")) +
                           ", this build reads version " + std::to_string(kJournalVersion));
      }
    }
    file.records.push_back(std::move(record));
    pos = p + length + 1;
    file.valid_bytes = static_cast<std::int64_t>(pos);
    ++index;
  }
  if (file.records.empty())
    throw JournalError(path + ": empty journal (not even its header record is whole)");
  return file;
}

JournalWriter JournalWriter::Create(const std::string& path) {
  const int fd = ::open(path.c_str(), O_WRONLY | O_CREAT | O_EXCL | O_APPEND | O_CLOEXEC, 0644);
  if (fd < 0) {
    if (errno == EEXIST) {
      throw std::runtime_error(path +
                               ": a journal exists already (resume it with --resume, or remove "
                               "it to start a new session)");
    }
    throw std::runtime_error(path + ": cannot create the journal: " + Errno());
  }
  JournalWriter writer(path, fd);
  writer.Append({{"type", "journal"}, {"format", kFormat}, {"version", kJournalVersion}});
  // The new file's name must survive a crash too: sync its folder.
  const auto slash = path.rfind('/');
  const std::string dir = slash == std::string::npos ? "." : path.substr(0, slash + 1);
  const int dfd = ::open(dir.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC);
  if (dfd >= 0) {
    ::fsync(dfd);
    ::close(dfd);
  }
  return writer;
}

JournalWriter JournalWriter::Reopen(const std::string& path, std::int64_t valid_bytes) {
  const int fd = ::open(path.c_str(), O_WRONLY | O_APPEND | O_CLOEXEC);
  if (fd < 0) throw std::runtime_error(path + ": cannot open the journal to append: " + Errno());
  JournalWriter writer(path, fd);
  struct stat st {};
  if (::fstat(fd, &st) != 0) throw std::runtime_error(path + ": fstat failed: " + Errno());
  if (st.st_size != valid_bytes) {
    if (::ftruncate(fd, static_cast<off_t>(valid_bytes)) != 0)
      throw std::runtime_error(path + ": cannot cut off the torn last record: " + Errno());
    writer.Sync();
  }
  return writer;
}

JournalWriter::JournalWriter(JournalWriter&& other) noexcept
    : path_(std::move(other.path_)), fd_(other.fd_) {
  other.fd_ = -1;
}

JournalWriter& JournalWriter::operator=(JournalWriter&& other) noexcept {
  if (this != &other) {
    if (fd_ >= 0) ::close(fd_);
    path_ = std::move(other.path_);
    fd_ = other.fd_;
    other.fd_ = -1;
  }
  return *this;
}

JournalWriter::~JournalWriter() {
  if (fd_ >= 0) ::close(fd_);
}

void JournalWriter::WriteAll(const char* data, std::size_t size) {
  while (size > 0) {
    const ssize_t n = ::write(fd_, data, size);
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) throw std::runtime_error(path_ + ": journal write failed: " + Errno());
    data += n;
    size -= static_cast<std::size_t>(n);
  }
}

void JournalWriter::Sync() {
  while (::fsync(fd_) != 0) {
    if (errno != EINTR) throw std::runtime_error(path_ + ": journal fsync failed: " + Errno());
  }
}

void JournalWriter::Append(const nlohmann::json& payload, const std::function<void()>& midway) {
  if (fd_ < 0) throw std::logic_error("journal writer: not open");
  const std::string body = payload.dump();
  const std::string frame = "@ " + std::to_string(body.size()) + " " +
                            Hex8(Crc32(body.data(), body.size())) + " " + body + "\n";
  if (midway) {
    const std::size_t half = frame.size() / 2;
    WriteAll(frame.data(), half);
    Sync();
    midway();
    WriteAll(frame.data() + half, frame.size() - half);
  } else {
    WriteAll(frame.data(), frame.size());
  }
  Sync();
}

nlohmann::json IterationRecordToJson(const IterationRecord& r) {
  return {{"iteration", r.iteration},
          {"m", r.m},
          {"mean", VectorToJson(r.mean)},
          {"variance", VectorToJson(r.variance)},
          {"acceptance_rate", r.acceptance_rate},
          {"effective_sample_size", r.effective_sample_size},
          {"sample_seconds", r.sample_seconds},
          {"query_seconds", r.query_seconds},
          {"objective", r.objective},
          {"evaluations", r.evaluations},
          {"starts_done", r.starts_done},
          {"answer", r.answer}};
}

namespace {

const nlohmann::json& Field(const nlohmann::json& json, const char* key, const std::string& where) {
  if (!json.is_object() || !json.contains(key))
    throw std::invalid_argument(where + ": missing \"" + key + "\"");
  return json[key];
}

double NumberField(const nlohmann::json& json, const char* key, const std::string& where) {
  const auto& v = Field(json, key, where);
  if (!v.is_number()) throw std::invalid_argument(JsonPath(where, key) + " must be a number");
  return v.get<double>();
}

long IntegerField(const nlohmann::json& json, const char* key, const std::string& where) {
  const auto& v = Field(json, key, where);
  if (!v.is_number_integer())
    throw std::invalid_argument(JsonPath(where, key) + " must be an integer");
  return v.get<long>();
}

Answer AnswerField(const nlohmann::json& json, const char* key, const std::string& where) {
  const auto& v = Field(json, key, where);
  Answer a;
  if (!v.is_array()) throw std::invalid_argument(JsonPath(where, key) + " must be an array");
  for (const auto& x : v) {
    if (!x.is_number_integer())
      throw std::invalid_argument(JsonPath(where, key) + " must hold option indices");
    a.push_back(x.get<int>());
  }
  return a;
}

}  // namespace

IterationRecord IterationRecordFromJson(const nlohmann::json& json, const std::string& where) {
  IterationRecord r;
  r.iteration = static_cast<int>(IntegerField(json, "iteration", where));
  r.m = NumberField(json, "m", where);
  r.mean = VectorFromJson(Field(json, "mean", where), JsonPath(where, "mean"));
  r.variance = VectorFromJson(Field(json, "variance", where), JsonPath(where, "variance"));
  r.acceptance_rate = NumberField(json, "acceptance_rate", where);
  r.effective_sample_size = NumberField(json, "effective_sample_size", where);
  r.sample_seconds = NumberField(json, "sample_seconds", where);
  r.query_seconds = NumberField(json, "query_seconds", where);
  r.objective = NumberField(json, "objective", where);
  r.evaluations = IntegerField(json, "evaluations", where);
  r.starts_done = static_cast<int>(IntegerField(json, "starts_done", where));
  r.answer = AnswerField(json, "answer", where);
  return r;
}

int SessionJournal::answers() const {
  int n = 0;
  for (const auto& q : queries) n += q.answer ? 1 : 0;
  return n;
}

std::optional<SessionJournal> ReadJournalToResume(const std::string& resume_path,
                                                  bool session_flags_given) {
  if (resume_path.empty()) return std::nullopt;
  if (session_flags_given) {
    throw std::invalid_argument(
        "--resume takes the session's settings from the journal: drop -c and the session flags");
  }
  return ReadSessionJournal(resume_path);
}

SessionJournal ReadSessionJournal(const std::string& path) {
  const JournalFile file = ReadJournalFile(path);
  SessionJournal journal;
  journal.path = path;
  journal.valid_bytes = file.valid_bytes;
  journal.torn = file.torn;
  bool have_session = false;
  std::unique_ptr<Domain> domain;
  for (const JournalRecord& record : file.records) {
    const std::string where = Where(path, record.index, record.offset);
    const nlohmann::json& p = record.payload;
    const std::string type = p["type"].get<std::string>();
    try {
      if (type == "journal") {
        if (record.index != 0) throw std::invalid_argument("a second header record");
      } else if (type == "session") {
        if (have_session) throw std::invalid_argument("a second \"session\" record");
        journal.options = SessionOptions::FromJson(Field(p, "options", where));
        journal.meta = p.value("meta", nlohmann::json::object());
        domain = MakeDomain(journal.options.domain, journal.options.domain_options);
        const auto& list = Field(p, "demonstrations", where);
        if (!list.is_array()) throw std::invalid_argument("demonstrations must be an array");
        for (std::size_t i = 0; i < list.size(); ++i) {
          const std::string w = JsonPath("demonstrations", i);
          Trajectory t = TrajectoryFromJson(list[i], w);
          // Demonstrations may have another horizon than queries (their own domain options):
          // only what the posterior and IC use is checked.
          if (t.domain != domain->Name() || t.features.size() != domain->FeatureDim() ||
              !t.features.allFinite()) {
            throw std::invalid_argument(w + ": not a " + domain->Name() + " trajectory with " +
                                        std::to_string(domain->FeatureDim()) + " finite features");
          }
          journal.demonstrations.push_back(std::move(t));
        }
        have_session = true;
      } else if (!have_session) {
        throw std::invalid_argument("a \"" + type + "\" record before the \"session\" record");
      } else if (type == "posterior") {
        const int version = static_cast<int>(IntegerField(p, "version", where));
        if (version != journal.answers())
          throw std::invalid_argument("posterior version " + std::to_string(version) + " after " +
                                      std::to_string(journal.answers()) + " answer(s)");
        if (journal.posteriors.count(version))
          throw std::invalid_argument("posterior version " + std::to_string(version) + " twice");
        journal.posteriors[version] = IterationRecordFromJson(Field(p, "record", where), "record");
      } else if (type == "query") {
        JournaledQuery q;
        q.shown.query_index = static_cast<int>(IntegerField(p, "query_index", where));
        const int expected = static_cast<int>(journal.queries.size()) + 1;
        if (q.shown.query_index != expected)
          throw std::invalid_argument("query " + std::to_string(q.shown.query_index) +
                                      ", expected query " + std::to_string(expected));
        if (!journal.queries.empty() && !journal.queries.back().answer)
          throw std::invalid_argument("a query while query " +
                                      std::to_string(journal.queries.back().shown.query_index) +
                                      " is unanswered");
        q.shown.posterior_version = static_cast<int>(IntegerField(p, "posterior_version", where));
        if (q.shown.posterior_version != journal.answers()) {
          throw std::invalid_argument("query on posterior version " +
                                      std::to_string(q.shown.posterior_version) + " after " +
                                      std::to_string(journal.answers()) + " answer(s)");
        }
        q.shown.model = journal.options.answer_model;
        const auto& options = Field(p, "options", where);
        if (!options.is_array() ||
            options.size() != static_cast<std::size_t>(journal.options.num_options))
          throw std::invalid_argument("options must be an array of " +
                                      std::to_string(journal.options.num_options) +
                                      " trajectories");
        q.shown.features.resize(static_cast<Eigen::Index>(options.size()), domain->FeatureDim());
        for (std::size_t i = 0; i < options.size(); ++i) {
          const std::string w = JsonPath("options", i);
          Trajectory t = TrajectoryFromJson(options[i], w);
          ValidateTrajectory(*domain, t, w);
          q.shown.features.row(static_cast<Eigen::Index>(i)) = t.features.transpose();
          q.shown.options.push_back(std::move(t));
        }
        q.incumbent_slot = static_cast<int>(IntegerField(p, "incumbent_slot", where));
        q.query_seconds = NumberField(p, "query_seconds", where);
        q.objective = NumberField(p, "objective", where);
        q.evaluations = IntegerField(p, "evaluations", where);
        q.starts_done = static_cast<int>(IntegerField(p, "starts_done", where));
        journal.queries.push_back(std::move(q));
      } else if (type == "answer") {
        const int index = static_cast<int>(IntegerField(p, "query_index", where));
        if (journal.queries.empty() || journal.queries.back().shown.query_index != index ||
            journal.queries.back().answer) {
          throw std::invalid_argument("an answer to query " + std::to_string(index) +
                                      ", which is not the open query");
        }
        const Answer answer = AnswerField(p, "answer", where);
        ValidateAnswer(journal.options.answer_model, journal.options.num_options, answer);
        journal.queries.back().answer = answer;
      } else if (type == "resume") {
        ++journal.resumes;
        journal.stopped = false;
        // The latest run's meta (its session id) is the one a next run follows on from.
        if (p.contains("meta") && p["meta"].is_object()) journal.meta = p["meta"];
      } else if (type == "stopped") {
        journal.stopped = true;
      } else {
        throw std::invalid_argument("unknown record type \"" + type +
                                    "\" (known: journal, session, posterior, query, "
                                    "answer, resume, stopped)");
      }
    } catch (const JournalError&) {
      throw;
    } catch (const std::exception& e) {
      throw JournalError(where + " (" + type + "): " + e.what());
    }
  }
  if (!have_session) {
    throw JournalError(path +
                       ": no \"session\" record: the session had not started (nothing to resume; "
                       "remove the file to start again)");
  }
  if (journal.answers() > journal.options.num_queries) {
    throw JournalError(path + ": " + std::to_string(journal.answers()) +
                       " answers for a session of " + std::to_string(journal.options.num_queries) +
                       " queries");
  }
  return journal;
}

}  // namespace dempref
