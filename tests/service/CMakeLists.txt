# The protocol pieces every service process shares: the request codec, session tracking and
# following.
foreach(t query_task session_follower session_tracker service_flags)
  dempref_add_test(service_${t}_test SOURCES ${t}_test.cpp LIBS dempref::service LABELS service TIMEOUT 120)
endforeach()
