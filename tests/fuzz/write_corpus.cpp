// Writes the seed corpus of the LCM fuzz targets into DIR/<target>/ (tests/fuzz/corpus is its
// output, kept in the repository): one valid message of each type, encoded, plus a query request
// made by the real codec and a two-chunk sample set. The JSON targets' seeds are written by hand.
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <string>
#include <vector>

#include "bus/sample_set.hpp"
#include "service/query_task.hpp"
#include "tests/bus/valid_messages.hpp"
#include "tests/service/service_fixtures.hpp"

namespace {

namespace fs = std::filesystem;

template <class T>
std::vector<uint8_t> Encoded(T msg) {
  dempref::bus::SetLengths(&msg);
  std::vector<uint8_t> bytes(static_cast<std::size_t>(msg.getEncodedSize()));
  msg.encode(bytes.data(), 0, static_cast<int>(bytes.size()));
  return bytes;
}
std::vector<uint8_t> Encoded(const dempref_lcm::work_request_t& msg) {
  std::vector<uint8_t> bytes(static_cast<std::size_t>(msg.getEncodedSize()));
  msg.encode(bytes.data(), 0, static_cast<int>(bytes.size()));
  return bytes;
}
std::vector<uint8_t> Encoded(const dempref_lcm::answer_ack_t& msg) {
  std::vector<uint8_t> bytes(static_cast<std::size_t>(msg.getEncodedSize()));
  msg.encode(bytes.data(), 0, static_cast<int>(bytes.size()));
  return bytes;
}
std::vector<uint8_t> Encoded(const dempref_lcm::session_status_t& msg) {
  std::vector<uint8_t> bytes(static_cast<std::size_t>(msg.getEncodedSize()));
  msg.encode(bytes.data(), 0, static_cast<int>(bytes.size()));
  return bytes;
}

void Write(const fs::path& dir, const std::string& target, const std::string& name,
           const std::vector<uint8_t>& bytes) {
  fs::create_directories(dir / target);
  std::ofstream(dir / target / name, std::ios::binary)
      .write(reinterpret_cast<const char*>(bytes.data()),
             static_cast<std::streamsize>(bytes.size()));
}

}  // namespace

int main(int argc, char** argv) {
  if (argc != 2) {
    std::cerr << "usage: fuzz_write_corpus DIR\n";
    return 2;
  }
  using namespace dempref::bus::testing;
  const fs::path dir = argv[1];
  Write(dir, "worker_heartbeat_t_fuzz", "valid", Encoded(ValidHeartbeat()));
  Write(dir, "worker_heartbeat_t_fuzz", "busy", Encoded(ValidBusyHeartbeat()));
  Write(dir, "sample_resend_t_fuzz", "valid", Encoded(ValidResend()));
  Write(dir, "query_request_t_fuzz", "valid", Encoded(ValidQueryRequest()));
  Write(dir, "work_request_t_fuzz", "valid", Encoded(ValidWorkRequest()));
  Write(dir, "work_grant_t_fuzz", "valid", Encoded(ValidWorkGrant()));
  Write(dir, "candidate_t_fuzz", "valid", Encoded(ValidCandidate()));
  Write(dir, "query_t_fuzz", "valid", Encoded(ValidQuery()));
  Write(dir, "answer_t_fuzz", "valid", Encoded(ValidAnswer()));
  Write(dir, "answer_ack_t_fuzz", "valid", Encoded(ValidAnswerAck()));
  Write(dir, "session_status_t_fuzz", "valid", Encoded(ValidSessionStatus()));

  // A 3 x 2 set in two chunks: the chunk target gets one, the reassembly target the pair.
  const std::vector<double> values = {0.6, 0.8, -1.0, 0.0, 0.0, 1.0};
  const auto chunks = dempref::bus::MakeSampleChunks(kSession, 2, 3, 2, values, 4);
  Write(dir, "sample_chunk_t_fuzz", "valid", Encoded(chunks[0]));
  std::vector<uint8_t> records;
  for (const auto& c : chunks) {
    const auto bytes = Encoded(c);
    records.push_back(static_cast<uint8_t>(bytes.size() & 0xff));
    records.push_back(static_cast<uint8_t>(bytes.size() >> 8));
    records.insert(records.end(), bytes.begin(), bytes.end());
  }
  Write(dir, "sample_set_fuzz", "two_chunks", records);

  // A request as the coordinator makes it (with its settings JSON).
  dempref::testing::DriverProblem p;
  Write(dir, "query_request_fuzz", "driver",
        Encoded(dempref::MakeQueryRequest(p.problem, p.options, kSession, 9, 3, 0x1234, 2000, 0)));
  Write(dir, "query_request_fuzz", "valid", Encoded(ValidQueryRequest()));
  return 0;
}
