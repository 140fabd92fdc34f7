# dempref::hub: the client stream reader; the tcpq hub against LCM's own tcpq client and against
# clients that break the protocol (every socket on 127.0.0.1).
dempref_add_test(hub_tcpq_stream_test SOURCES tcpq_stream_test.cpp LIBS dempref::hub LABELS bus
                 TIMEOUT 60)
dempref_add_test(hub_tcpq_hub_test SOURCES tcpq_hub_test.cpp LIBS dempref::hub PkgConfig::LCM
                 LABELS bus TIMEOUT 120)
