// The journal file format: records read back as written, a torn last record ignored (at every
// byte it can be cut at), and every other damage an error naming the record.

#include "session/session_journal.hpp"

#include <gtest/gtest.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <iterator>

#include "../error_of.hpp"

namespace dempref {
namespace {

using testing::ErrorOf;

std::string TempPath(const std::string& name) {
  return (std::filesystem::temp_directory_path() /
          ("dempref-journal-" + name + "-" + std::to_string(::getpid())))
      .string();
}

std::string ReadBytes(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  return std::string((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
}

void WriteBytes(const std::string& path, const std::string& bytes) {
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  out << bytes;
}

// A frame as the writer makes it, for hand-made journals.
std::string Frame(const nlohmann::json& payload) {
  const std::string body = payload.dump();
  char crc[16];
  std::snprintf(crc, sizeof crc, "%08x", Crc32(body.data(), body.size()));
  return "@ " + std::to_string(body.size()) + " " + crc + " " + body + "\n";
}

const nlohmann::json kHeader = {
    {"type", "journal"}, {"format", "dempref-session-journal"}, {"version", kJournalVersion}};

class JournalFileTest : public ::testing::Test {
 protected:
  void SetUp() override {
    path_ = TempPath(::testing::UnitTest::GetInstance()->current_test_info()->name());
    std::filesystem::remove(path_);
  }
  void TearDown() override { std::filesystem::remove(path_); }
  std::string path_;
};

TEST(Crc32, MatchesTheStandardCheckValue) {
  const std::string check = "123456789";
  EXPECT_EQ(Crc32(check.data(), check.size()), 0xCBF43926u);  // CRC-32/ISO-HDLC's check value
}

TEST_F(JournalFileTest, RecordsReadBackAsWrittenAfterTheHeader) {
  {
    JournalWriter writer = JournalWriter::Create(path_);
    writer.Append({{"type", "a"}, {"x", 0.1 + 0.2}});
    writer.Append({{"type", "b"}, {"text", "line\nbreak \"quoted\""}});
  }
  const JournalFile file = ReadJournalFile(path_);
  ASSERT_EQ(file.records.size(), 3u);
  EXPECT_EQ(file.records[0].payload, kHeader);
  EXPECT_EQ(file.records[1].payload.at("x").get<double>(), 0.1 + 0.2);  // bit for bit
  EXPECT_EQ(file.records[2].payload.at("text"), "line\nbreak \"quoted\"");
  EXPECT_EQ(file.records[2].index, 2);
  EXPECT_TRUE(file.torn.empty());
  EXPECT_EQ(file.valid_bytes, static_cast<std::int64_t>(ReadBytes(path_).size()));
}

TEST_F(JournalFileTest, CreateRefusesAnExistingFile) {
  WriteBytes(path_, "someone's session");
  EXPECT_NE(ErrorOf([&] { JournalWriter::Create(path_); }).find("a journal exists already"),
            std::string::npos);
  EXPECT_EQ(ReadBytes(path_), "someone's session");
}

TEST_F(JournalFileTest, ATornLastRecordIsIgnoredWhereverItIsCut) {
  {
    JournalWriter writer = JournalWriter::Create(path_);
    writer.Append({{"type", "answer"}, {"query_index", 1}, {"answer", {2, 0, 1}}});
    writer.Append({{"type", "answer"}, {"query_index", 2}, {"answer", {1, 2, 0}}});
  }
  const std::string whole = ReadBytes(path_);
  const JournalFile all = ReadJournalFile(path_);
  const auto last = static_cast<std::size_t>(all.records.back().offset);
  // Cut exactly between records: a clean end. Anywhere inside the last one: torn, ignored.
  for (std::size_t cut = last; cut < whole.size(); ++cut) {
    WriteBytes(path_, whole.substr(0, cut));
    const JournalFile file = ReadJournalFile(path_);
    ASSERT_EQ(file.records.size(), 2u) << "cut at byte " << cut;
    EXPECT_EQ(file.records[1].payload.at("answer"), nlohmann::json({2, 0, 1}));
    EXPECT_EQ(file.valid_bytes, static_cast<std::int64_t>(last));
    EXPECT_EQ(file.torn.empty(), cut == last) << "cut at byte " << cut;
    if (cut > last) {
      EXPECT_NE(file.torn.find("record 2 (byte " + std::to_string(last) + ")"), std::string::npos)
          << file.torn;
    }
  }
}

TEST_F(JournalFileTest, ReopeningCutsTheTornEndOffSoTheNextRecordFollowsTheLastWholeOne) {
  {
    JournalWriter writer = JournalWriter::Create(path_);
    writer.Append({{"type", "a"}});
    writer.Append({{"type", "b"}, {"pad", std::string(40, 'x')}});
  }
  const std::string whole = ReadBytes(path_);
  WriteBytes(path_, whole.substr(0, whole.size() - 7));
  const JournalFile torn = ReadJournalFile(path_);
  ASSERT_FALSE(torn.torn.empty());
  {
    JournalWriter writer = JournalWriter::Reopen(path_, torn.valid_bytes);
    writer.Append({{"type", "c"}});
  }
  const JournalFile file = ReadJournalFile(path_);
  EXPECT_TRUE(file.torn.empty());
  ASSERT_EQ(file.records.size(), 3u);
  EXPECT_EQ(file.records[1].payload.at("type"), "a");
  EXPECT_EQ(file.records[2].payload.at("type"), "c");
}

TEST_F(JournalFileTest, AWriteInterruptedMidwayLeavesATornRecordNotAMisreadOne) {
  {
    JournalWriter writer = JournalWriter::Create(path_);
    writer.Append({{"type", "a"}});
    struct Crash {};
    EXPECT_THROW(writer.Append({{"type", "b"}}, [] { throw Crash(); }), Crash);
  }
  const JournalFile file = ReadJournalFile(path_);
  EXPECT_EQ(file.records.size(), 2u);
  EXPECT_FALSE(file.torn.empty());
}

TEST_F(JournalFileTest, ABadChecksumIsAnErrorNamingTheRecordEvenAtTheEnd) {
  {
    JournalWriter writer = JournalWriter::Create(path_);
    writer.Append({{"type", "answer"}, {"answer", {0, 1, 2}}});
    writer.Append({{"type", "answer"}, {"answer", {2, 1, 0}}});
  }
  const std::string whole = ReadBytes(path_);
  const JournalFile all = ReadJournalFile(path_);
  for (int record : {1, 2}) {
    std::string damaged = whole;
    const std::size_t at = damaged.find("[", static_cast<std::size_t>(all.records[record].offset));
    damaged[at + 1] = damaged[at + 1] == '0' ? '1' : '0';  // one digit of the answer
    WriteBytes(path_, damaged);
    const std::string error = ErrorOf([&] { ReadJournalFile(path_); });
    EXPECT_NE(error.find("record " + std::to_string(record) + " (byte " +
                         std::to_string(all.records[record].offset) + "): checksum mismatch"),
              std::string::npos)
        << error;
  }
}

TEST_F(JournalFileTest, AMalformedFrameOrALengthThatLiesIsAnError) {
  WriteBytes(path_, Frame(kHeader) + "garbage\n" + Frame({{"type", "a"}}));
  EXPECT_NE(ErrorOf([&] { ReadJournalFile(path_); }).find("record 1 (byte "), std::string::npos);
  // A length running past the end of the file with whole lines after it is damage, not a tear
  // (a torn record holds no newline); so is one that ends before its newline.
  for (const std::string length : {"99", "10"}) {
    std::string lying = Frame({{"type", "a"}});
    lying.replace(2, 2, length);
    WriteBytes(path_, Frame(kHeader) + lying + Frame({{"type", "b"}}) + Frame({{"type", "c"}}));
    const std::string error = ErrorOf([&] { ReadJournalFile(path_); });
    EXPECT_NE(error.find("record 1 (byte " + std::to_string(Frame(kHeader).size()) + ")"),
              std::string::npos)
        << length << ": " << error;
  }
}

TEST_F(JournalFileTest, AnotherVersionOrAFileThatIsNoJournalIsRefused) {
  nlohmann::json v2 = kHeader;
  v2["version"] = 2;
  WriteBytes(path_, Frame(v2));
  EXPECT_NE(ErrorOf([&] {
              ReadJournalFile(path_);
            }).find("record 0 (byte 0): journal version 2, this build reads version 1"),
            std::string::npos);
  WriteBytes(path_, Frame({{"type", "answer"}}));
  EXPECT_NE(ErrorOf([&] { ReadJournalFile(path_); }).find("not a session journal"),
            std::string::npos);
  WriteBytes(path_, "");
  EXPECT_NE(ErrorOf([&] { ReadJournalFile(path_); }).find("empty journal"), std::string::npos);
  EXPECT_NE(ErrorOf([&] { ReadJournalFile(path_ + ".missing"); }).find("cannot open"),
            std::string::npos);
}

TEST_F(JournalFileTest, AnUnknownRecordTypeIsAnErrorNamingTheRecord) {
  SessionOptions options;
  options.num_queries = 2;
  WriteBytes(path_, Frame(kHeader) +
                        Frame({{"type", "session"},
                               {"options", options.ToJson()},
                               {"demonstrations", nlohmann::json::array()}}) +
                        Frame({{"type", "bogus"}}));
  const std::string error = ErrorOf([&] { ReadSessionJournal(path_); });
  EXPECT_NE(error.find("record 2 (byte "), std::string::npos) << error;
  EXPECT_NE(error.find("unknown record type \"bogus\""), std::string::npos) << error;
}

TEST_F(JournalFileTest, RecordsOutOfOrderAreErrorsNamingTheRecord) {
  SessionOptions options;
  options.num_queries = 2;
  const std::string session = Frame({{"type", "session"},
                                     {"options", options.ToJson()},
                                     {"demonstrations", nlohmann::json::array()}});
  WriteBytes(path_, Frame(kHeader) + session +
                        Frame({{"type", "answer"}, {"query_index", 1}, {"answer", {0, 1, 2}}}));
  EXPECT_NE(ErrorOf([&] { ReadSessionJournal(path_); })
                .find("record 2 (byte " + std::to_string(Frame(kHeader).size() + session.size()) +
                      ") (answer): an answer to query 1, which is not the open query"),
            std::string::npos);
  WriteBytes(path_, Frame(kHeader) + Frame({{"type", "answer"}}));
  EXPECT_NE(ErrorOf([&] {
              ReadSessionJournal(path_);
            }).find("a \"answer\" record before the \"session\" record"),
            std::string::npos);
  nlohmann::json bad_options = options.ToJson();
  bad_options["num_querys"] = 3;
  WriteBytes(path_, Frame(kHeader) + Frame({{"type", "session"},
                                            {"options", bad_options},
                                            {"demonstrations", nlohmann::json::array()}}));
  EXPECT_NE(ErrorOf([&] { ReadSessionJournal(path_); }).find("unknown key \"num_querys\""),
            std::string::npos);
}

}  // namespace
}  // namespace dempref
