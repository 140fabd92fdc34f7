# libFuzzer targets (DEMPREF_BUILD_FUZZERS=ON, clang; scripts/sanitize.sh asan builds them with
# AddressSanitizer + UBSan): one per decoder/validator and JSON input. Each target also becomes a
# ctest case (label fuzz) that runs it once over its seed corpus in corpus/<target>/;
# scripts/fuzz.sh runs each for a bounded time. See docs/robustness.md.
set(corpus ${CMAKE_CURRENT_SOURCE_DIR}/corpus)

function(dempref_add_fuzzer name)
  cmake_parse_arguments(ARG "" "" "SOURCES;LIBS;DEFINITIONS" ${ARGN})
  add_executable(${name} ${ARG_SOURCES})
  target_include_directories(${name} PRIVATE ${DEMPREF_SOURCE_DIR})
  target_compile_definitions(${name} PRIVATE ${ARG_DEFINITIONS})
  target_link_libraries(${name} PRIVATE ${ARG_LIBS})
  target_link_options(${name} PRIVATE -fsanitize=fuzzer)
  add_test(NAME ${name}_corpus COMMAND ${name} -runs=0 ${corpus}/${name})
  set_tests_properties(${name}_corpus PROPERTIES LABELS "fuzz" TIMEOUT 120)
  set_property(GLOBAL APPEND PROPERTY DEMPREF_FUZZERS ${name})
endfunction()

# Every LCM message: the bus's decode, IsValid and the encode round trip.
foreach(type worker_heartbeat_t sample_chunk_t sample_resend_t query_request_t work_request_t
             work_grant_t candidate_t query_t answer_t answer_ack_t session_status_t)
  dempref_add_fuzzer(${type}_fuzz SOURCES lcm_message_fuzz.cpp LIBS dempref::bus
                     DEFINITIONS DEMPREF_FUZZ_MESSAGE=${type})
endforeach()
dempref_add_fuzzer(sample_set_fuzz SOURCES sample_set_fuzz.cpp LIBS dempref::bus)
dempref_add_fuzzer(query_request_fuzz SOURCES query_request_fuzz.cpp LIBS dempref::service)
# What a client sends the tcpq hub.
dempref_add_fuzzer(tcpq_stream_fuzz SOURCES tcpq_stream_fuzz.cpp LIBS dempref::hub)
# The JSON inputs and what a person sends.
dempref_add_fuzzer(session_config_fuzz SOURCES session_config_fuzz.cpp LIBS dempref::session)
dempref_add_fuzzer(trajectory_fuzz SOURCES trajectory_fuzz.cpp LIBS dempref::domains)
dempref_add_fuzzer(demonstrations_fuzz SOURCES demonstrations_fuzz.cpp LIBS dempref::domains)
dempref_add_fuzzer(query_spec_fuzz SOURCES query_spec_fuzz.cpp LIBS dempref_cli_json)
dempref_add_fuzzer(web_answer_fuzz SOURCES web_answer_fuzz.cpp LIBS dempref::web)
dempref_add_fuzzer(terminal_answer_fuzz SOURCES terminal_answer_fuzz.cpp LIBS dempref::interface)

# Writes the LCM targets' seeds (run once; its output is corpus/).
add_executable(fuzz_write_corpus write_corpus.cpp)
target_include_directories(fuzz_write_corpus PRIVATE ${DEMPREF_SOURCE_DIR})
target_link_libraries(fuzz_write_corpus PRIVATE dempref::service)
