# Fetch Reach domain tests. gym_fetch_model_test compares against gym's mesh model in ../shared and
# skips when it is not there.
dempref_add_test(mujoco_support_test SOURCES mujoco_support_test.cpp LIBS dempref::fetch LABELS fetch)
dempref_add_test(fetch_simulator_test SOURCES fetch_simulator_test.cpp LIBS dempref::fetch LABELS fetch)
dempref_add_test(gym_fetch_model_test SOURCES gym_fetch_model_test.cpp LIBS dempref::fetch LABELS fetch)
dempref_add_test(fetch_domain_test SOURCES fetch_domain_test.cpp LIBS dempref::fetch Threads::Threads LABELS fetch)
dempref_add_test(collision_prefilter_test SOURCES collision_prefilter_test.cpp LIBS dempref::fetch LABELS fetch)
