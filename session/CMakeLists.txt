# dempref::session: the learning session (demonstrations, queries, answers, posterior updates) as
# an in-process loop behind the QueryGenerator and AnswerSource interfaces; `dempref simulate`
# runs it alone, the LCM coordinator plugs its generator and answer source into it.
add_library(dempref_session session.cpp session_journal.cpp demonstration_quality.cpp)
add_library(dempref::session ALIAS dempref_session)
target_link_libraries(dempref_session PUBLIC dempref::optimisation)
